"""Bench of the Blender workflow (called by tools/bench.py; also runs standalone).

  1. ``bpy.ops.painanim.bake_pain`` end to end on a 2,400-frame result (sample clips),
     the hurt loop's cache emptied first.
  2. A re-bake of a 600-frame result, the interactive case: target < 150 ms (nothing
     changed, so the hurt loop comes from its cache); then re-bakes with a new loop seed
     (the hurt loop made again), for what a change of the loop's settings costs.
  3. The same hand reach done the way a user otherwise would: Blender's IK constraint
     (chain of 2, a goal empty on the same path, a pole empty at the source elbow, the
     influence keyed to the reach profile, all keyed per frame) baked with
     ``bpy.ops.nla.bake``, against ours (the core's IK plus writing the hand track).
     Target: Blender's way >= 100x slower.
"""

from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import blender_env  # noqa: E402  (before bpy)
import numpy as np  # noqa: E402


def _fresh_samples():
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.painanim.load_samples()
    return bpy.context.view_layer.objects.active


def _bake_with_length(ob, frames_wanted):
    """Set the loop time so the result has ``frames_wanted`` frames; returns (seconds, frames)."""
    import bpy

    p = ob.painanim
    p.use_stationary_time = True
    p.stationary_seconds = 1.0
    for _ in range(3):   # the return stages depend on the loop's length a little
        bpy.ops.painanim.bake_pain()
        n = max(s.frame_end for s in p.stages)
        p.stationary_seconds += (frames_wanted - n) / 30.0
    blender_env.sub("painanim.pipeline.hurt_loop").CACHE.clear()   # timed from scratch
    t = time.perf_counter()
    bpy.ops.painanim.bake_pain()
    dt = time.perf_counter() - t
    return dt, max(s.frame_end for s in p.stages)


def _stage_costs(seconds: dict) -> str:
    """The report's ``seconds`` (the core's steps, posture and quality included, and the
    bake's writing) in milliseconds."""
    return ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in seconds.items())


def bench_bake() -> bool:
    import bpy

    ob = _fresh_samples()
    dt, n = _bake_with_length(ob, 2400)
    rep = ob.painanim.last_bake().seconds
    print(f"bake_pain end to end, {n:,} frames: {dt:.3f} s "
          f"(core {rep.get('total', 0):.3f} s, writing tracks {rep.get('bake_write', 0):.3f} s)")
    print("  by stage: " + _stage_costs(rep))
    ob = _fresh_samples()
    _bake_with_length(ob, 600)
    cache = blender_env.sub("painanim.pipeline.hurt_loop").CACHE
    hits = cache.hits
    times, cpus = [], []
    for _ in range(5):
        t, c = time.perf_counter(), time.process_time()
        bpy.ops.painanim.bake_pain()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    best = min(times)
    n = max(s.frame_end for s in ob.painanim.stages)
    ok = best < 0.150
    print(f"re-bake of {n} frames (interactive): best {best * 1000:.0f} ms of 5, median "
          f"{np.median(times) * 1000:.0f} ms, CPU of the best {cpus[int(np.argmin(times))] * 1000:.0f} ms "
          f"(target < 150 ms: {'ok' if ok else 'BELOW TARGET'})")
    print("  by stage (last re-bake): " + _stage_costs(ob.painanim.last_bake().seconds)
          + f"; the hurt loop came from its cache in {cache.hits - hits} of 5")
    _rebake_new_loop(ob)
    return ok


def _rebake_new_loop(ob) -> None:
    """Re-bakes that change the loop's seed, so the hurt loop is made again (the re-bakes
    above change nothing it reads, so it comes from its cache, pipeline.memo)."""
    import bpy

    times = []
    for _ in range(3):
        ob.painanim.seed += 1
        t = time.perf_counter()
        bpy.ops.painanim.bake_pain()
        times.append(time.perf_counter() - t)
    n = max(s.frame_end for s in ob.painanim.stages)
    print(f"re-bake of {n} frames with a new loop seed (the hurt loop made again): best {min(times) * 1000:.0f} ms "
          f"of 3, median {np.median(times) * 1000:.0f} ms")
    print("  by stage (last of these): " + _stage_costs(ob.painanim.last_bake().seconds))


def bench_ik_baseline(frames_wanted: int, target: bool = True) -> bool:
    """Our hand reach vs Blender's IK constraint + nla.bake on the same frames, in a
    result of ``frames_wanted`` frames."""
    import bpy

    rigs = blender_env.sub("operators.rig")
    keys = blender_env.sub("operators.keys")
    nla = blender_env.sub("operators.nla")
    bake = blender_env.sub("operators.bake")
    reach_mod = blender_env.sub("painanim.reach")
    ob = _fresh_samples()
    _bake_with_length(ob, frames_wanted)
    p = ob.painanim
    stages = {s.name: (s.frame_start, s.frame_end) for s in p.stages}
    f0, f1 = stages["hand_reach"][0], stages["hand_release"][1]
    rig = rigs.rig_from_armature(ob)
    from_props = blender_env.sub("operators.props")
    rf0 = int(round(p.reaction_action.frame_range[0]))
    settings = from_props.to_pain_settings(p, 30.0, reaction_frame0=rf0)
    _, walk = bake.read_clip(ob, p.walk_action, rig, bpy.context)
    _, reac = bake.read_clip(ob, p.reaction_action, rig, bpy.context)
    pipeline = blender_env.sub("painanim.pipeline")
    result = pipeline.make_it_hurt(walk, reac, settings)
    reach = result.extras["reach"]
    base = result.base_motion

    # Ours: the IK on the whole timeline, then writing the hand track.
    def ours():
        r = reach_mod.reach_hand(base, reach.target, reach.weight, hand=reach.side, bump=reach.bump)
        layer = nla.Layer("hand", r.motion, f0 - 1, f1 - 1, joints=list(result.hand_joints),
                          locations=[], hold=False)
        act, _ = keys.write_motion(ob, layer.motion.frames(layer.first, layer.last + 1), rig,
                                   action_name="bench hand", frame_start=f0, rotation_mode="KEEP",
                                   assign=False, joints=layer.joints, locations=[])
        bpy.data.actions.remove(act)

    t = time.perf_counter()
    ours()
    t_ours = time.perf_counter() - t

    # Blender's way, for the same reach: an IK constraint (chain of 2) on the forearm
    # towards an empty that follows the same goal (the impact point plus the arc), a pole
    # empty at the source elbow (to keep its swivel plane), the influence following the
    # reach profile, each keyed per frame as a script would, then bpy.ops.nla.bake.
    names = rig.skeleton.names
    upper, fore, hand = reach.joints
    world = base.world_positions()
    mid = 0.5 * (world[:, upper] + world[:, hand])
    pole_pos = world[:, fore] + 2.0 * (world[:, fore] - mid)
    goal_empty = bpy.data.objects.new("impact goal", None)
    pole_empty = bpy.data.objects.new("elbow pole", None)
    for o in (goal_empty, pole_empty):
        bpy.context.collection.objects.link(o)
    pb = ob.pose.bones[names[fore]]
    con = pb.constraints.new("IK")
    con.target = goal_empty
    con.pole_target = pole_empty
    con.chain_count = 2
    ob.animation_data.action = None

    def theirs():
        for f in range(f0, f1 + 1):
            i = f - 1
            goal_empty.location = tuple(reach.goal[i])
            goal_empty.keyframe_insert("location", frame=f)
            pole_empty.location = tuple(pole_pos[i])
            pole_empty.keyframe_insert("location", frame=f)
            con.influence = float(reach.weight[i])
            con.keyframe_insert("influence", frame=f)
        bpy.context.view_layer.objects.active = ob
        ob.select_set(True)
        bpy.ops.nla.bake(frame_start=f0, frame_end=f1, only_selected=False, visual_keying=True,
                         bake_types={"POSE"}, use_current_action=False)

    t = time.perf_counter()
    theirs()
    t_theirs = time.perf_counter() - t
    ratio = t_theirs / t_ours
    ok = ratio >= 100
    verdict = f"(target 100x: {'ok' if ok else 'BELOW TARGET'})" if target else "(for scale: a short reach)"
    print(f"hand reach over {f1 - f0 + 1} frames of a {frames_wanted:,}-frame bake: ours {t_ours * 1000:.1f} ms, "
          f"IK constraint + nla.bake {t_theirs:.3f} s, ratio {ratio:.0f}x {verdict}")
    return ok


def run() -> bool:
    blender_env.enable()
    ok = bench_bake()
    # The hand of the 2,400-frame bake above (the case), and of a 600-frame one.
    ok &= bench_ik_baseline(2400)
    bench_ik_baseline(600, target=False)
    return ok


if __name__ == "__main__":
    code = 0 if run() else 1
    blender_env.disable()
    sys.stdout.flush()
    os._exit(code)
