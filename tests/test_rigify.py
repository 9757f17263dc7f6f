"""Rigify rigs as PainAnim targets, in headless bpy (Rigify ships with Blender).

* The human meta-rig (Add > Armature > Human): the shipped walk and reaction imported
  onto it (Target: Active Armature, real-time) bake with the automatic settings at 24,
  25, 30 and 60 fps.  Its 100 face bones and the fingers, at rest under clips that have
  none, are left out of the bake (docs/design.md §10): kept, they outweighed the body in
  the hurt loop's posture distances and its motion graph found no cycle at any rate.
"""

import numpy as np
import pytest
from clips import SAMPLES
from evaluated import evaluated_heads

WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"


def _rigify(bl):
    import addon_utils

    mod = addon_utils.enable("rigify", default_set=True)
    if mod is None:
        pytest.skip("Rigify is not in this bpy module")
    return mod


def _metarig(bl, fps):
    bpy = bl.bpy
    _rigify(bl)
    bpy.context.scene.render.fps = fps
    bpy.context.scene.render.fps_base = 1.0
    bpy.ops.object.armature_human_metarig_add()
    ob = bpy.context.active_object
    for path, name in ((WALK, "walk"), (REACTION, "reaction")):
        assert bpy.ops.painanim.import_bvh(filepath=str(path), target="ACTIVE", fps_mode="RESAMPLE",
                                           action_name=name) == {"FINISHED"}
    ob.painanim.walk_action = bpy.data.actions["walk"]
    ob.painanim.reaction_action = bpy.data.actions["reaction"]
    return ob


def _keyed_bones(ob) -> set:
    out = set()
    for track in ob.animation_data.nla_tracks:
        for strip in track.strips:
            for bag in strip.action.layers[0].strips[0].channelbags:
                out |= {fc.data_path.split('"')[1] for fc in bag.fcurves}
    return out


@pytest.mark.parametrize("fps", [24, 25, 30, 60])
def test_metarig_bakes_with_the_automatic_settings(bl, fps):
    ob = _metarig(bl, fps)
    assert bl.bpy.ops.painanim.bake_pain() == {"FINISHED"}
    stages = {st.name: (st.frame_start, st.frame_end) for st in ob.painanim.stages}
    first, last = stages["hurt_loop"]
    assert last - first >= fps, "the hurt loop should last a second or more"
    keyed = _keyed_bones(ob)
    assert {"spine", "spine.006", "hand.R", "foot.L", "spine.005"} <= keyed
    assert not keyed & {"face", "jaw", "f_index.01.L", "thumb.01.R", "breast.L"}


def test_metarig_bake_is_what_blender_evaluates(bl):
    """The baked NLA as Blender evaluates it is the core's result, face bones at rest."""
    bpy = bl.bpy
    ob = _metarig(bl, 30)
    props, bake, rigs = bl.sub("operators.props"), bl.sub("operators.bake"), bl.sub("operators.rig")
    settings = props.to_pain_settings(ob.painanim, 30.0)
    result = bake.bake_pain(bpy.context, ob, ob.painanim.walk_action, ob.painanim.reaction_action, settings)
    names = result.motion.skeleton.names
    assert "face" not in names and "spine.006" in names
    frames = np.linspace(0, result.motion.num_frames - 1, 7).astype(int)
    heads = evaluated_heads(bpy.context, ob, frames + 1)
    order = [ob.pose.bones.find(n) for n in names]
    want = result.motion.world_positions()[frames]
    assert np.abs(heads[:, order] - want).max() < 1e-4
    # The face rides on the head as at rest.
    rig = rigs.rig_from_armature(ob, single_root=False)
    rest = {n: np.array(ob.data.bones[n].matrix_local) for n in ("spine.006", "face")}
    bpy.context.scene.frame_set(int(frames[3]) + 1)
    head, face = (np.array(ob.pose.bones[n].matrix) for n in ("spine.006", "face"))
    assert np.allclose(np.linalg.inv(head) @ face, np.linalg.inv(rest["spine.006"]) @ rest["face"], atol=1e-5)
    assert len(rig.skeleton) == len(ob.data.bones)
