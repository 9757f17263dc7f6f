"""Speed in real Blender: PainAnim's importer vs Blender's own, and a re-bake.

Run inside Blender (``blender -b --python bench_import.py``) with the extension
installed: the same 10,000-frame, 31-joint clip as ``make bench`` (the CMU walk's
motion lines repeated), both importers timed and the poses compared; then the
interactive case of ``make bench``, a re-bake of a 600-frame result on the samples.
Exits non-zero if an importer fails or the poses differ (the speed is reported, not
enforced).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import bpy

FRAMES = 10_000


def long_bvh(walk: Path, out_dir: Path) -> Path:
    head, _, body = walk.read_text().partition("MOTION")
    lines = [ln for ln in body.splitlines()[3:] if ln.strip()]
    data = (lines * ((FRAMES + len(lines) - 1) // len(lines)))[:FRAMES]
    out = out_dir / f"long_{FRAMES}.bvh"
    out.write_text(head + f"MOTION\nFrames: {FRAMES}\nFrame Time: 0.0083333\n" + "\n".join(data) + "\n")
    return out


def best_of(fn, n):
    best = None
    for _ in range(n):
        bpy.ops.wm.read_homefile(use_empty=True)
        t = time.perf_counter()
        fn()
        dt = time.perf_counter() - t
        best = dt if best is None else min(best, dt)
    return best


def main() -> int:
    walk = Path(os.environ["PAINANIM_SAMPLES"]) / "walk_cmu_131_01.bvh"
    path = long_bvh(walk, Path(tempfile.mkdtemp()))
    ours = best_of(lambda: bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0,
                                                       fps_mode="KEEP"), 3)
    theirs = best_of(lambda: bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0), 2)
    # Same poses on a few frames: bone heads of both armatures.
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ref = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP")
    mine = bpy.context.view_layer.objects.active
    err = 0.0
    for frame in range(1, FRAMES + 1, 1000):
        bpy.context.scene.frame_set(frame)
        for pb in ref.pose.bones:
            a = ref.matrix_world @ pb.head
            b = mine.matrix_world @ mine.pose.bones[pb.name].head
            err = max(err, (a - b).length)
    print(f"Blender {bpy.app.version_string}: import {FRAMES:,} frames x {len(ref.pose.bones)} joints: "
          f"ours {ours:.3f} s, import_anim.bvh {theirs:.3f} s, ratio {theirs / ours:.1f}x; "
          f"max bone-head difference {err:.2e} (file units)")
    rebake()
    return 0 if err < 1e-3 else 1


def rebake(frames_wanted=600):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.painanim.load_samples()
    p = bpy.context.view_layer.objects.active.painanim
    p.use_stationary_time = True
    p.stationary_seconds = 1.0
    for _ in range(3):   # the loop time that gives the wanted length
        bpy.ops.painanim.bake_pain()
        p.stationary_seconds += (frames_wanted - max(s.frame_end for s in p.stages)) / 30.0
    times = []
    for _ in range(5):
        t = time.perf_counter()
        bpy.ops.painanim.bake_pain()
        times.append(time.perf_counter() - t)
    times.sort()
    print(f"Blender {bpy.app.version_string}: re-bake of {max(s.frame_end for s in p.stages)} frames: "
          f"best {times[0] * 1000:.0f} ms of 5, median {times[2] * 1000:.0f} ms (make bench target < 150 ms)")


if __name__ == "__main__":
    sys.exit(main())
