"""``painanim.import_bvh`` with Target: Active Armature, on an armature built in Blender.

The rig is Rigify-like (DEF- bones, A-pose arms, face and twist bones, random bone
rolls), made with edit bones as a user would have it.  The CMU walk and the boxing
clip are retargeted onto it; the evaluated pose passes the same on-every-frame checks
as the core's retarget tests; unmatched bones are reported, never fatal; the rig's rest
pose, its own action and its NLA track are untouched.
"""

import numpy as np
import pytest
from conftest import mocap
from evaluated import evaluated_heads
from test_retarget import check
from test_roles import rigify_like

from painanim import bvh, space


def _build_rig(bl, seed=7):
    bpy = bl.bpy
    skel = rigify_like(45.0)
    rigs = bl.sub("operators.rig")
    keys = bl.sub("operators.keys")
    ob, _ = rigs.build_armature(bpy.context, skel, "Rig")
    rng = np.random.default_rng(seed)
    bpy.ops.object.mode_set(mode="EDIT")
    for eb in ob.data.edit_bones:
        eb.roll = float(rng.uniform(-np.pi, np.pi))
    # A face bone no clip has.
    jaw = ob.data.edit_bones.new("jaw")
    head = ob.data.edit_bones[[n for n in skel.names if "spine.006" in n or n.endswith("head")][0]]
    jaw.head = head.head
    jaw.tail = head.head + (head.tail - head.head) * 0.3 + type(head.head)((0.0, -0.05, 0.0))
    jaw.parent = head
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in ob.pose.bones:
        pb.rotation_mode = "XYZ"     # the user's rig animates in Euler: it must stay so
    # The user's own animation: an action and an NLA track.
    ad = ob.animation_data_create()
    act, slot, cb = keys.new_action("My pose", ob.name, owned=False)
    keys.write_curves(cb, [('pose.bones["jaw"].rotation_euler', 0)], np.array([1.0, 10.0]), np.array([[0.0], [0.3]]))
    ad.action, ad.action_slot = act, slot
    t = ad.nla_tracks.new()
    t.name = "My track"
    t.strips.new("mine", 1, act)
    return ob


def _state(ob):
    ad = ob.animation_data
    return ([(b.name, tuple(np.round(np.array(b.matrix_local).ravel(), 6))) for b in ob.data.bones],
            [pb.rotation_mode for pb in ob.pose.bones],
            ad.action.name, ad.action_slot.handle, [(t.name, [s.name for s in t.strips]) for t in ad.nla_tracks],
            len(ad.action.layers[0].strips[0].channelbags[0].fcurves))


@pytest.mark.parametrize("clip", ["cmu/cmu_131_01_start_walk_stop.bvh", "assimp/boxing_hit_stagger_fall_getup.bvh"])
def test_retarget_onto_active_armature(bl, capfd, clip):
    bpy = bl.bpy
    rigs = bl.sub("operators.rig")
    readback = bl.sub("operators.readback")
    ob = _build_rig(bl)
    before = _state(ob)
    path = mocap(clip)
    res = bpy.ops.painanim.import_bvh(filepath=str(path), target="ACTIVE", action_name="clip", fps_mode="KEEP")
    assert res == {"FINISHED"}
    assert bpy.context.view_layer.objects.active == ob and len([o for o in bpy.data.objects]) == 1
    assert _state(ob) == before, "the rig's rest pose, rotation modes, action or NLA changed"
    out = capfd.readouterr().out
    assert "face and finger bones" in out and "keep their rest pose" in out   # unmatched bones: one line
    act = bpy.data.actions["clip"]
    rig = rigs.rig_from_armature(ob)
    motion = readback.read_motion(ob, act, rig=rig)
    src = space.to_blender(bvh.read(path))
    motion = motion.replace(fps=src.fps)
    # Same checks as the core retarget: feet on the floor, head above the pelvis, ground
    # speed, left foot on the left, facing (both in Blender space: 100 cm per unit).
    check(src, motion.frames(0, src.num_frames), 100.0, 100.0)
    # And the action as Blender evaluates it (through the user's Euler bones) matches.
    ob.animation_data.action = act
    ob.animation_data.action_slot = act.slots[0]
    frames = np.arange(0, motion.num_frames, 25)
    heads = evaluated_heads(bpy.context, ob, frames + 1)
    order = [ob.pose.bones.find(n) for n in rig.skeleton.names]
    assert np.abs(heads[:, order] - motion.world_positions()[frames]).max() < 1e-4 * 1.8


def test_roles_are_reported_and_can_be_overridden(bl, capfd):
    bpy = bl.bpy
    ob = _build_rig(bl)
    path = mocap("cmu/cmu_131_01_start_walk_stop.bvh")
    before = _state(ob)
    with pytest.raises(RuntimeError, match="role override.*no_such_bone"):
        bpy.ops.painanim.import_bvh(filepath=str(path), target="ACTIVE", target_roles="head=no_such_bone")
    with pytest.raises(RuntimeError, match="expected role=bone"):
        bpy.ops.painanim.import_bvh(filepath=str(path), target="ACTIVE", source_roles="head")
    assert _state(ob) == before and "clip" not in bpy.data.actions
    capfd.readouterr()
    # A valid override (here one that agrees with the detection) imports as usual.
    res = bpy.ops.painanim.import_bvh(filepath=str(path), target="ACTIVE", action_name="clip",
                                      source_roles="head=Head")
    assert res == {"FINISHED"}
    out = capfd.readouterr().out
    assert "matched the cmu map" in out and "the rigify map" in out
