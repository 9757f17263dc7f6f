"""Bench of the reaction analysis (called by tools/bench.py; also runs standalone).

``python tools/bench_events.py`` (numpy only).  ``events.analyze`` on the longest
LaFAN1 take in tests/data (102 s at 30 fps, 22 joints) and on a 165 s take made of it
and its first 63 s (the length the reaction issue names), best of 3.  Target: < 1 s
for the 165 s take.  Then ``make_it_hurt`` on the 165 s take with the CMU walk and the
event chosen automatically (analysis, ranges, loop, hand: the whole call), best of 3.
Target: < 2 s.  ``run()`` prints the figures and returns True when both hold.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TAKE = ROOT / "tests" / "data" / "lafan1" / "fallAndGetUp3_subject1.bvh"
TARGET_S = 1.0
PIPELINE_TARGET_S = 2.0
WALK = ROOT / "tests" / "data" / "cmu" / "cmu_131_01_start_walk_stop.bvh"


def _best(fn, n=3):
    """``(wall, cpu, result)``: the least wall time of ``n`` runs and that run's CPU time."""
    best, cpu, out = None, None, None
    for _ in range(n):
        t, c = time.perf_counter(), time.process_time()
        res = fn()
        dt, dc = time.perf_counter() - t, time.process_time() - c
        if best is None or dt < best:
            best, cpu, out = dt, dc, res
    return best, cpu, out


def run() -> bool:
    from painanim import bvh, events, pipeline, space
    from painanim.motion import concat

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)
        take = space.to_blender(bvh.read(TAKE))
    long_take = concat([take, take.frames(0, int(63 * take.fps))])
    ok = True
    for name, m in (("102 s LaFAN1 take", take), ("165 s take", long_take)):
        dt, cpu, evs = _best(lambda m=m: events.analyze(m))
        kinds = {k: sum(e.kind == k for e in evs) for k in events.KINDS}
        met = dt < TARGET_S or name != "165 s take"
        ok &= met
        print(f"events.analyze, {name} ({m.num_frames:,} frames x {len(m.skeleton)} joints): {dt:.3f} s, "
              f"CPU {cpu:.3f} s "
              f"(target < {TARGET_S:g} s for 165 s: {'ok' if met else 'MISSED'}); "
              + ", ".join(f"{v} {k}" for k, v in kinds.items()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)
        walk = space.to_blender(bvh.read(WALK))
    dt, cpu, result = _best(lambda: pipeline.make_it_hurt(walk, long_take))
    rep = result.report
    met = dt < PIPELINE_TARGET_S
    ok &= met
    print(f"make_it_hurt, 165 s take, event chosen automatically: {dt:.3f} s, CPU {cpu:.3f} s "
          f"(target < {PIPELINE_TARGET_S:g} s: "
          f"{'ok' if met else 'MISSED'}); {rep.event.kind} at {rep.event.peak / rep.fps:.1f} s, "
          f"{result.motion.num_frames} frames; " + ", ".join(f"{k} {v:.3f}" for k, v in rep.seconds.items()))
    return ok


if __name__ == "__main__":
    sys.exit(0 if run() else 1)
