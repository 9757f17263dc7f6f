"""`make bench`: PainAnim's speed, measured side by side with Blender's own tools.

Prints ratios measured in this run on this machine (no stored numbers), and the machine's
load average when it starts and ends (times are best of several runs: load only adds):
  1. BVH import (parse + armature + action) of a 10,000-frame, 31-joint clip built by
     repeating the motion lines of the real CMU walk, at 120 fps, with One Key per Frame
     (``fps_mode="KEEP"``: 10,000 keys a curve, as Blender's importer writes), vs
     ``bpy.ops.import_anim.bvh``, each into an empty scene (emptying it is not timed); the two armatures' evaluated
     poses are compared too, and our import's phases are timed.  Target: >= 10x.
  2. Writing 10,000 frames x 31 bones (quaternions + root location) with our bulk
     writer vs one ``keyframe_insert`` per bone and frame.  The per-key baseline is
     timed on a 500-frame prefix and scaled linearly to 10,000 frames, which flatters
     it (it grows faster than linearly).  Target: >= 50x.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import blender_env  # noqa: F401  (sets up the throw-away user dir before bpy)
import numpy as np

REPO = blender_env.REPO
WALK = REPO / "sample_bvh" / "walk_cmu_131_01.bvh"
sys.path.insert(0, str(REPO / "tests"))  # evaluated.py: the tests' evaluated bone heads


# Like with like: Blender's importer keys every file frame, so ours does too ("One Key per
# Frame"; the operator's default resamples the 120 fps file to the scene's 24 fps).
OURS = {"scale_mode": "FACTOR", "scale": 1.0, "fps_mode": "KEEP"}


def long_bvh(path: Path, frames: int) -> Path:
    text = WALK.read_text()
    head, _, body = text.partition("MOTION")
    lines = [ln for ln in body.splitlines()[3:] if ln.strip()]
    reps = (frames + len(lines) - 1) // len(lines)
    data = (lines * reps)[:frames]
    out = path / f"long_{frames}.bvh"
    out.write_text(head + "MOTION\nFrames: %d\nFrame Time: 0.0083333\n" % frames + "\n".join(data) + "\n")
    return out


def best_of(fn, n=3, setup=None, cpu=None):
    """Best time of ``n`` calls of ``fn``; ``setup`` runs untimed before each.  ``cpu``,
    a list, gets the process time of the best call appended (other work on the machine
    adds wall time, much less CPU time)."""
    best = None
    result = None
    for _ in range(n):
        if setup is not None:
            setup()
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        dt, dc = time.perf_counter() - t, time.process_time() - c
        if best is None or dt < best:
            best, best_cpu = dt, dc
    if cpu is not None:
        cpu.append(best_cpu)
    return best, result


def row(name, ours, theirs, target):
    ratio = theirs / ours
    status = "ok" if ratio >= target else "BELOW TARGET"
    print(f"{name:<48} ours {ours:8.3f} s   blender {theirs:9.3f} s   ratio {ratio:7.1f}x"
          f"  (target {target}x: {status})")
    return ratio >= target


def bench_import(tmp: Path) -> bool:
    import bpy

    from evaluated import evaluated_heads

    path = long_bvh(tmp, 10_000)
    print(f"Blender {bpy.app.version_string} (bpy module), numpy {np.__version__}")

    # Each import starts from an empty scene; emptying it (freeing the last import's
    # 10,000-frame action) is the harness's cost, not either importer's, so it is not timed.
    def empty():
        bpy.ops.wm.read_homefile(use_empty=True)

    def ours():
        bpy.ops.painanim.import_bvh(filepath=str(path), **OURS)
        return bpy.context.view_layer.objects.active

    def theirs():
        bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
        return bpy.context.view_layer.objects.active

    cpu = []
    t_ours, _ = best_of(ours, setup=empty, cpu=cpu)
    t_theirs, _ = best_of(theirs, 2, setup=empty, cpu=cpu)
    # Same poses: both into one scene, compared on every 500th frame.
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ref = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(path), **OURS)
    mine = bpy.context.view_layer.objects.active
    frames = list(range(1, 10_001, 500))
    a = evaluated_heads(bpy.context, ref, frames)
    b = evaluated_heads(bpy.context, mine, frames)
    order = [mine.pose.bones.find(pb.name) for pb in ref.pose.bones]
    err = float(np.abs(a - b[:, order]).max())
    print(f"  same poses: max bone-head difference {err:.2e} (file units)")
    print(f"  CPU time of those runs: ours {cpu[0]:.3f} s, blender {cpu[1]:.3f} s, ratio {cpu[1] / cpu[0]:.1f}x "
          "(a loaded machine adds wall time to both, CPU time much less)")
    print("  where our import's time goes (three more imports, best of each phase): " + _import_phases(path))
    return row("import 10,000 frames x 31 joints", t_ours, t_theirs, 10) and err < 1e-3


def _import_phases(path: Path) -> str:
    """One more import with the phases timed (the best of three runs per phase)."""
    import bpy

    bvh_import = blender_env.sub("operators.bvh_import")
    # The functions ``bvh_import.load_files`` / ``load`` call on a One Key per Frame import.
    phases = {"parse": (bvh_import.bvh, "read_channels"), "armature": (bvh_import, "build_armature"),
              "pose": (bvh_import.pose, "bone_channels"), "curves": (bvh_import.keys, "pose_curves"),
              "check": (bvh_import, "check_keys"), "keys": (bvh_import.keys, "write_pose_curves")}
    best = {}
    originals = {name: getattr(mod, fn) for name, (mod, fn) in phases.items()}

    def timed(name, fn):
        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t
                best[name] = min(best.get(name, dt), dt)
        return wrapper

    try:
        for name, (mod, fn) in phases.items():
            setattr(mod, fn, timed(name, originals[name]))
        for _ in range(3):
            bpy.ops.wm.read_homefile(use_empty=True)
            t = time.perf_counter()
            bpy.ops.painanim.import_bvh(filepath=str(path), **OURS)
            dt = time.perf_counter() - t
            best["total"] = min(best.get("total", dt), dt)
    finally:
        for name, (mod, fn) in phases.items():
            setattr(mod, fn, originals[name])
    missing = [k for k in phases if k not in best]
    if missing:
        raise RuntimeError(f"the import no longer calls {', '.join(missing)}: update the bench's phases")
    rest = best["total"] - sum(best[k] for k in phases)
    return (f"total {best['total']:.3f} s = " + ", ".join(f"{k} {best[k]:.3f}" for k in phases)
            + f", the rest (scene update, operator) {rest:.3f}")


def bench_bake() -> bool:
    import bpy

    from painanim import bvh, space

    rigs = blender_env.sub("operators.rig")
    keys = blender_env.sub("operators.keys")
    m = space.to_blender(bvh.read(WALK))
    reps = -(-10_000 // m.num_frames)
    m = m.replace(translations=np.concatenate([m.translations] * reps)[:10_000],
                  rotations=np.concatenate([m.rotations] * reps)[:10_000])
    bpy.ops.wm.read_homefile(use_empty=True)
    ob, rig = rigs.build_armature(bpy.context, m.skeleton, "Bench")

    def ours():
        act, _ = keys.write_motion(ob, m, rig, action_name="bench", rotation_mode="QUATERNION")
        return act

    t_ours, _ = best_of(ours)
    n_prefix = 500
    pbs = [ob.pose.bones[n] for n in m.skeleton.names]
    B = rig.rest_q
    from painanim import quat
    basis = quat.mul(quat.mul(quat.conjugate(B)[None], m.rotations[:n_prefix]), B[None])
    root_loc = quat.rotate(quat.conjugate(B[0]), m.translations[:n_prefix, 0] - m.skeleton.offsets[0])
    ob.animation_data_clear()

    def theirs():
        for f in range(n_prefix):
            for j, pb in enumerate(pbs):
                pb.rotation_quaternion = basis[f, j]
                pb.keyframe_insert("rotation_quaternion", frame=f + 1)
            pbs[0].location = root_loc[f]
            pbs[0].keyframe_insert("location", frame=f + 1)

    t = time.perf_counter()
    theirs()
    t_theirs = (time.perf_counter() - t) * (10_000 / n_prefix)
    return row("bake 10,000 frames x 31 bones", t_ours, t_theirs, 50)


def _load() -> str:
    """The machine's load (other work only adds time to every figure: read them with it)."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} CPUs"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.parse_args(argv)
    import bpy

    blender_env.enable()
    print(f"PainAnim bench on bpy {bpy.app.version_string}, numpy {np.__version__}; {_load()}")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        ok &= bench_import(Path(tmp))
    ok &= bench_bake()
    for extra in ("bench_core", "bench_events", "bench_workflow", "bench_motiongraph"):
        try:
            mod = __import__(extra)
        except ImportError:
            continue
        ok &= bool(mod.run())
    print(("all targets met" if ok else "SOME TARGETS MISSED") + f"; {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
