"""Bench of the numpy core (called by tools/bench.py; also runs standalone).

``python tools/bench_core.py`` (numpy only, no bpy; the core is imported from the repo
root).  Everything printed is measured in this run, on this machine:

  1. ``pipeline.make_it_hurt`` producing a 2,400-frame result at 30 fps on a 31-joint
     skeleton: the CMU walk and the boxing clip retargeted onto the walk's skeleton
     (``settings.skeleton = "walk"``), ``stationary_seconds`` chosen (by trial runs,
     not timed) so that the result has exactly 2,400 frames.  The call itself is timed
     (best of 3: other work on the machine only adds time), retargeting included, the
     hurt loop's cache emptied before each run, and the breakdown of
     ``result.report.seconds`` printed.  Target: < 1 s (wall time, best
     of 5; the run's CPU time is printed too).
  2. The hurt loop's motion graph (``motiongraph.build_graph`` + ``random_walk``) on
     5,000 frames: the boxing clip sampled at 5,000 evenly spaced times (real motion,
     no two frames alike), every frame a node, default threshold, and a walk as long
     as the result of 1 (2,400 frames).  Target: build + walk < 3 s ("a few seconds",
     docs/design.md §5), and the build's peak traced memory below one n x n float matrix
     (so no n x n x J array either).  For scale, a 2,400-frame hurt loop on the
     boxer's real seated stretch is timed too.
  3. The n-scaling of the graph step (``build_graph``) at 1k, 2k and 5k frames, with
     the exponent fitted by least squares to log(time) against log(n).  Target: at
     most 2.2 (the all-pairs posture distances it has to compute scale as n^2).

``run()`` prints the figures and returns True when every target holds.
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
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from painanim import bvh, pipeline, resample  # noqa: E402
from painanim import motiongraph as mg  # noqa: E402
from painanim.pipeline import hurt_loop  # noqa: E402
from painanim.settings import PainSettings  # noqa: E402

MOCAP = ROOT / "tests" / "data"
WALK = MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh"
BOXING = MOCAP / "assimp" / "boxing_hit_stagger_fall_getup.bvh"

FRAMES = 2400
PIPELINE_TARGET_S = 1.0
GRAPH_FRAMES = 5000
WALK_FRAMES = 2400
GRAPH_TARGET_S = 3.0
SIZES = (1000, 2000, 5000)
EXPONENT_TARGET = 2.2


def _read(path: Path):
    if not path.exists():
        raise FileNotFoundError(f"missing test clip {path}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the boxing file's header miscounts its frames by one
        return bvh.read(path)


def best_of(runs: int, fn):
    best, result = math.inf, None
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t
        if dt < best:
            best, result = dt, out
    return best, result


def best_with_cpu(runs: int, fn):
    """``(wall, cpu, result)`` of the run of ``fn`` with the least wall time of ``runs``;
    ``cpu`` is that run's process time (on a loaded machine wall time grows, CPU time
    much less: both say how loaded the figure is)."""
    best, cpu, result = math.inf, math.inf, None
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        dt, dc = time.perf_counter() - t, time.process_time() - c
        if dt < best:
            best, cpu, result = dt, dc, out
    return best, cpu, result


def _settings_for(walk, boxing, frames: int) -> PainSettings:
    """Settings whose result has ``frames`` frames (trial runs: the recovery's length
    depends a little on where the loop ends, so the loop time is searched)."""
    fps = 30.0
    loop = 60.0
    tried = {}
    for _ in range(12):
        s = PainSettings(skeleton="walk", fps=fps, stationary_seconds=loop)
        n = pipeline.make_it_hurt(walk, boxing, s).motion.num_frames
        tried[round(loop * fps)] = n
        if n == frames:
            return s
        loop += (frames - n) / fps
        if round(loop * fps) in tried:
            # Two loop lengths bracket the length: step one frame at a time from the closer.
            k = min(tried, key=lambda m: abs(tried[m] - frames))
            step = 1 if tried[k] < frames else -1
            loop = (k + step) / fps
            while round(loop * fps) in tried:
                loop += step / fps
    raise RuntimeError(f"no loop time gives {frames} frames (tried {tried})")


def bench_pipeline() -> bool:
    walk, boxing = _read(WALK), _read(BOXING)
    s = _settings_for(walk, boxing, FRAMES)

    def bake():
        hurt_loop.CACHE.clear()    # a bake from scratch: no hurt loop of an earlier run
        return pipeline.make_it_hurt(walk, boxing, s)

    dt, cpu, result = best_with_cpu(5, bake)
    m = result.motion
    rep = result.report
    ok = m.num_frames == FRAMES and len(m.skeleton) == 31 and dt < PIPELINE_TARGET_S
    print(f"make_it_hurt: {m.num_frames:,} frames x {len(m.skeleton)} joints at {m.fps:g} fps "
          f"(CMU skeleton, boxing retargeted onto it, stationary_seconds {s.stationary_seconds:.3f}): "
          f"{dt:.3f} s, CPU {cpu:.3f} s, best of 5 (target < {PIPELINE_TARGET_S:g} s: "
          f"{'ok' if dt < PIPELINE_TARGET_S else 'MISSED'})")
    secs = rep.seconds
    print("  " + ", ".join(f"{k} {v:.3f}" for k, v in secs.items()))
    stages = ", ".join(f"{n} {(b - a + 1) / m.fps:.1f} s" for n, a, b in result.stages if n in pipeline.BODY_STAGES)
    print(f"  stages: {stages}")
    print(f"  worst pop {rep.worst_pop_ratio:.2f}x (limit {rep.pop_limit:g}), palm error "
          f"{rep.palm_error_max:.3g} units, bone length error {rep.bone_length_error:.1e}, "
          f"loop repeats {rep.loop_back_to_back_repeats}, final walk error {rep.final_walk_error:.1e}; "
          f"loop graph {rep.loop.nodes} nodes, {rep.loop.transitions_used} transitions used")
    return ok


def _sampled(box, n: int):
    return resample.sample(box, np.linspace(0.0, box.num_frames - 1, n))


def bench_graph() -> bool:
    box = _read(BOXING)
    n = GRAPH_FRAMES
    motion = _sampled(box, n)
    world = motion.forward_kinematics()
    frames = np.arange(n)
    t_build, graph = best_of(3, lambda: mg.build_graph(motion, frames, world=world))
    # One run when it is slow: more only add minutes, not information.
    t_walk, walk = best_of(1, lambda: mg.random_walk(graph, WALK_FRAMES, seed=0, return_info=True))
    if t_walk < 1.0:
        t_walk, walk = best_of(3, lambda: mg.random_walk(graph, WALK_FRAMES, seed=0, return_info=True))
    steps, info = walk
    tracemalloc.start()
    mg.build_graph(motion, frames, world=world)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    total = t_build + t_walk
    nn = n * n * 8
    ok = total < GRAPH_TARGET_S and peak < nn
    jumps = int(np.count_nonzero(steps[1:] != steps[:-1] + 1))
    print(f"motion graph on {n:,} frames ({len(mg.body_joints(motion))} joints): build {t_build:.3f} s + walk of "
          f"{len(steps):,} frames {t_walk:.3f} s = {total:.3f} s (target < {GRAPH_TARGET_S:g} s: "
          f"{'ok' if total < GRAPH_TARGET_S else 'MISSED'})")
    print(f"  graph {graph.num_nodes:,} nodes, {graph.num_edges:,} edges, d_threshold {graph.d_threshold:.1f}; "
          f"walk {jumps} transitions, {info['tabu_violations']} tabu violations, {info['backtracks']} roll-backs, "
          f"end planned over {info['planned_steps']:,} steps (end tolerance {info.get('end_tolerance', 0):.3g})")
    print("  build: " + ", ".join(f"{k} {v:.3f}" for k, v in graph.seconds.items()))
    print(f"  peak traced memory of the build {peak / 2 ** 20:.1f} MB (one n x n float matrix: "
          f"{nn / 2 ** 20:.0f} MB; n x n x J: {nn * len(mg.body_joints(motion)) / 2 ** 30:.1f} GB): "
          f"{'ok' if peak < nn else 'MISSED'}")
    # For scale: the walk on the graph of a real hurt loop (the boxer's seated stretch).
    first, last = mg.longest_stationary_stretch(box, search_seconds=(20.0, None))
    t_loop, (_, rep) = best_of(3, lambda: mg.synthesize_loop(box, WALK_FRAMES, first, last, seed=0))
    print(f"  for scale, a {WALK_FRAMES:,}-frame hurt loop on the seated stretch ({rep.nodes} nodes, {rep.edges:,} "
          f"edges): {t_loop:.3f} s, of which the walk {rep.seconds['walk']:.3f} s")
    return ok


def bench_scaling() -> bool:
    box = _read(BOXING)
    times = {}
    for n in SIZES:
        motion = _sampled(box, n)
        world = motion.forward_kinematics()
        def build(motion=motion, n=n, world=world):
            return mg.build_graph(motion, np.arange(n), world=world)

        times[n], _ = best_of(3, build)
    x = np.log(np.asarray(SIZES, dtype=float))
    y = np.log(np.asarray([times[n] for n in SIZES]))
    exponent = float(np.polyfit(x, y, 1)[0])
    ok = exponent <= EXPONENT_TARGET
    print("graph step (build_graph) n-scaling: " + ", ".join(f"{n // 1000}k {times[n]:.3f} s" for n in SIZES)
          + f"; fitted exponent {exponent:.2f} (target <= {EXPONENT_TARGET:g}: {'ok' if ok else 'MISSED'})")
    return ok


def run() -> bool:
    """Print the core's bench figures; True when every target holds."""
    print(f"PainAnim core bench (numpy {np.__version__})")
    ok = bench_pipeline()
    ok &= bench_graph()
    ok &= bench_scaling()
    print("core: all targets met" if ok else "core: SOME TARGETS MISSED")
    return bool(ok)


if __name__ == "__main__":
    sys.exit(0 if run() else 1)
