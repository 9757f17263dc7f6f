"""Timings of the hurt loop's motion graph (paper §8.2): graph building at 1k, 2k, 5k frames.

Run by ``make bench`` (tools/bench.py calls :func:`run`); standalone:
``python3 tools/bench_motiongraph.py``.  The inputs are built from the boxing
clip (``tests/data/assimp/boxing_hit_stagger_fall_getup.bvh``, 3,070 frames):

* resampled: the whole clip sampled at n evenly spaced times (real motion, no two frames
  alike), default threshold (:func:`painanim.motiongraph.coverage_threshold`);
* tiled: its frames repeated (frame ``k % 3070``), with a fixed threshold of 2 % of the
  figure height per joint, since exact duplicates make any data-derived threshold ~0.

Each figure is the best of three runs (other work on the machine only adds time).  The
n-scaling exponent is ``log(t_5k / t_1k) / log 5`` (2 for a pure all-pairs cost).  Also
printed: the peak traced memory of the 5k build and one 2,400-frame hurt loop on the
boxer's seated stretch.  Target: the resampled 5,000-frame build under 5 s (a timing,
so a bench figure and not a unit test: tests/test_motiongraph.py checks what the build
computes and its memory).
"""

from __future__ import annotations

import math
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from painanim import bvh, resample  # noqa: E402
from painanim import motiongraph as mg  # noqa: E402

BOXING = ROOT / "tests" / "data" / "assimp" / "boxing_hit_stagger_fall_getup.bvh"
SIZES = (1000, 2000, 5000)
BUILD_TARGET_S = 5.0  # the resampled 5,000-frame build


def best_of(runs: int, fn):
    best, result = math.inf, None
    for _ in range(runs):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def bench_graph(label: str, make_input, threshold=None) -> dict:
    seconds = {}
    print(f"\n{label}")
    print(f"{'frames':>7} {'total s':>8} {'distances':>10} {'threshold':>10} {'graph':>7} "
          f"{'nodes':>6} {'transitions':>12} {'candidates':>11}")
    for n in SIZES:
        motion = make_input(n)
        world = motion.forward_kinematics()
        thr = None if threshold is None else threshold(motion)
        def build(motion=motion, n=n, thr=thr, world=world):
            return mg.build_graph(motion, np.arange(n), thr, world=world)

        t, graph = best_of(3, build)
        seconds[n] = t
        s = graph.seconds
        print(f"{n:>7} {t:>8.3f} {s['distances']:>10.3f} {s['threshold']:>10.3f} {s['graph']:>7.3f} "
              f"{graph.num_nodes:>6} {graph.num_transitions:>12} {graph.candidates:>11}")
    exponent = math.log(seconds[SIZES[-1]] / seconds[SIZES[0]]) / math.log(SIZES[-1] / SIZES[0])
    ratios = ", ".join(f"{n // 1000}k: {seconds[n] / seconds[SIZES[0]]:.1f}x" for n in SIZES)
    print(f"n-scaling: {ratios}; exponent {exponent:.2f}")
    return seconds


def main() -> bool:
    """Print every figure; True when the 5,000-frame build meets :data:`BUILD_TARGET_S`."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the file's header miscounts its frames by one
        box = bvh.read(BOXING)
    F = box.num_frames

    def resampled(n):
        return resample.sample(box, np.linspace(0.0, F - 1, n))

    def tiled(n):
        return box.take(np.arange(n) % F)

    def two_percent(motion):
        return 0.02 * motion.figure_height() * len(mg.body_joints(motion))

    print(f"motion graph build, boxing clip ({F} frames, {len(box.skeleton)} joints, {box.fps:g} fps)")
    build = bench_graph("resampled clip, default threshold", resampled)[SIZES[-1]]
    bench_graph("tiled frames, threshold 2 % of height per joint", tiled, two_percent)

    big = resampled(SIZES[-1])
    world = big.forward_kinematics()
    tracemalloc.start()
    mg.build_graph(big, np.arange(SIZES[-1]), world=world)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    n, J = SIZES[-1], len(mg.body_joints(big))
    print(f"\npeak traced memory of the {n}-frame build: {peak / 2 ** 20:.1f} MB "
          f"(an n x n float matrix: {n * n * 8 / 2 ** 20:.0f} MB; n x n x J: {n * n * J * 8 / 2 ** 30:.1f} GB)")

    first, last = mg.longest_stationary_stretch(box, search_seconds=(20.0, None))
    t, (loop, report) = best_of(3, lambda: mg.synthesize_loop(box, 2400, first, last, seed=0))
    print(f"\nhurt loop, 2,400 frames from the seated stretch {first / box.fps:.2f}-{last / box.fps:.2f} s: "
          f"{t:.3f} s; graph {report.nodes} nodes, {report.edges} edges; "
          f"{report.transitions_used} transitions, worst cost {report.worst_transition_cost:.1f} "
          f"(d_threshold {report.d_threshold:.1f}, motion units)")
    print("  " + ", ".join(f"{k} {v:.3f}" for k, v in report.seconds.items()))
    ok = build < BUILD_TARGET_S
    print(f"\n{SIZES[-1]:,}-frame build {build:.3f} s (target < {BUILD_TARGET_S:g} s: "
          f"{'ok' if ok else 'BELOW TARGET'})")
    return ok


def run() -> bool:
    """``make bench``'s hook (tools/bench.py): the figures above; True when the target holds."""
    return main()


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
