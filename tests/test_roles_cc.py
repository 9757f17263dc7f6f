"""Bone roles of Character Creator / ActorCore rigs (``CC_Base_*``).

A CC3-like skeleton with the names of a real CC3 export: a ground root
(``CC_Base_BoneRoot``), the hip joint above both the pelvis (legs) and the waist
(spine), a neck made of two "twist" bones, twist and share bones along the limbs, and
face bones under ``CC_Base_FacialBone``.  Z up, metres, facing -Y, as Blender shows it.
"""

import numpy as np
import pytest
from test_retarget import BOXING, CM_PER_UNIT, CMU, check
from test_roles import build, real

from painanim import retarget as rt
from painanim import roles
from painanim.motion import Skeleton


def cc_spec(prefix="CC_Base_"):
    """Rows ``(name, parent, head[, End Site tip])`` of a CC3-like rig (Y up, cm, facing +Z)."""
    p = prefix
    spec = [(p + "BoneRoot", None, (0, 0, 0)),
            (p + "Hip", p + "BoneRoot", (0, 100, 0)),
            (p + "Pelvis", p + "Hip", (0, 100, 0)),
            (p + "Waist", p + "Hip", (0, 104, -1)),
            (p + "Spine01", p + "Waist", (0, 114, -1.5)),
            (p + "Spine02", p + "Spine01", (0, 128, -1.5)),
            (p + "NeckTwist01", p + "Spine02", (0, 150, -1.5)),
            (p + "NeckTwist02", p + "NeckTwist01", (0, 155, -0.5)),
            (p + "Head", p + "NeckTwist02", (0, 161, 0), (0, 178, 0)),
            (p + "FacialBone", p + "Head", (0, 166, 2)),
            (p + "JawRoot", p + "FacialBone", (0, 164, 2), (0, 158, 9)),
            (p + "Tongue01", p + "JawRoot", (0, 162, 5)),
            (p + "Teeth02", p + "JawRoot", (0, 161, 8)),
            (p + "Teeth01", p + "FacialBone", (0, 164, 8)),
            (p + "L_Eye", p + "FacialBone", (3, 169, 8), (3, 169, 10)),
            (p + "R_Eye", p + "FacialBone", (-3, 169, 8), (-3, 169, 10)),
            (p + "L_Breast", p + "Spine02", (10, 132, 5), (10, 132, 14)),
            (p + "R_Breast", p + "Spine02", (-10, 132, 5), (-10, 132, 14)),
            (p + "L_RibsTwist", p + "Spine02", (8, 128, 0), (9, 120, 0)),
            (p + "R_RibsTwist", p + "Spine02", (-8, 128, 0), (-9, 120, 0))]
    for s, x in (("L", 1.0), ("R", -1.0)):
        sh, ua, el, wr = (np.array(v, float) for v in ((2 * x, 145, -1), (17 * x, 144, -2), (45 * x, 144, -2),
                                                        (70 * x, 144, -2)))
        spec += [(f"{p}{s}_Clavicle", p + "Spine02", sh),
                 (f"{p}{s}_Upperarm", f"{p}{s}_Clavicle", ua),
                 (f"{p}{s}_UpperarmTwist01", f"{p}{s}_Upperarm", ua),
                 (f"{p}{s}_UpperarmTwist02", f"{p}{s}_Upperarm", (ua + el) / 2),
                 (f"{p}{s}_Forearm", f"{p}{s}_Upperarm", el),
                 (f"{p}{s}_ElbowShareBone", f"{p}{s}_Forearm", el, el + (0, 0, -3)),
                 (f"{p}{s}_ForearmTwist01", f"{p}{s}_Forearm", el),
                 (f"{p}{s}_ForearmTwist02", f"{p}{s}_Forearm", (el + wr) / 2),
                 (f"{p}{s}_Hand", f"{p}{s}_Forearm", wr),
                 (f"{p}{s}_Index1", f"{p}{s}_Hand", wr + (9 * x, 0, 2)),
                 (f"{p}{s}_Index2", f"{p}{s}_Index1", wr + (13 * x, 0, 2), wr + (16 * x, 0, 2)),
                 (f"{p}{s}_Thumb1", f"{p}{s}_Hand", wr + (2 * x, -1, 3), wr + (6 * x, -1, 6))]
        spec += [(f"{p}{s}_Thigh", p + "Pelvis", (9 * x, 95, 0)),
                 (f"{p}{s}_ThighTwist01", f"{p}{s}_Thigh", (9 * x, 95, 0)),
                 (f"{p}{s}_ThighTwist02", f"{p}{s}_Thigh", (9 * x, 73, 0.5)),
                 (f"{p}{s}_Calf", f"{p}{s}_Thigh", (9 * x, 52, 1.5)),
                 (f"{p}{s}_KneeShareBone", f"{p}{s}_Calf", (9 * x, 52, 1.5), (9 * x, 52, 5)),
                 (f"{p}{s}_CalfTwist01", f"{p}{s}_Calf", (9 * x, 52, 1.5)),
                 (f"{p}{s}_CalfTwist02", f"{p}{s}_Calf", (9 * x, 30, 0.5)),
                 (f"{p}{s}_Foot", f"{p}{s}_Calf", (9 * x, 9, -3)),
                 (f"{p}{s}_ToeBase", f"{p}{s}_Foot", (9 * x, 2, 10)),
                 (f"{p}{s}_ToeBaseShareBone", f"{p}{s}_ToeBase", (9 * x, 2, 10), (9 * x, 2, 16)),
                 (f"{p}{s}_BigToe1", f"{p}{s}_ToeBase", (7 * x, 2, 12), (7 * x, 2, 15))]
    return spec


EXPECTED = {"pelvis": "Hip", "spine_lower": "Waist", "spine_mid": "Spine01", "chest": "Spine02",
            "neck": "NeckTwist01", "head": "Head",
            **{f"{role}_{s.lower()}": f"{s}_{name}" for s in "LR" for role, name in (
                ("clavicle", "Clavicle"), ("upper_arm", "Upperarm"), ("forearm", "Forearm"), ("hand", "Hand"),
                ("thigh", "Thigh"), ("shin", "Calf"), ("foot", "Foot"), ("toe", "ToeBase"))}}


def cc_like(prefix="CC_Base_"):
    return build(cc_spec(prefix))


@pytest.mark.parametrize("prefix", ["CC_Base_", "cc_base_", "Armature|CC_Base_", ""])
def test_cc_rig_roles(prefix):
    rows = cc_spec(prefix)
    if prefix.startswith("Armature|"):
        rows = [(r[0], r[1]) + r[2:] for r in rows]
    rm = roles.detect(build(rows))
    assert rm.rig == "character_creator"
    want = {r: prefix + n for r, n in EXPECTED.items()}
    assert rm.roles == want, {r: (rm.roles.get(r), want[r]) for r in want if rm.roles.get(r) != want[r]}
    # Twist, share, face, breast and finger bones keep no role.
    for name in rm.unmapped:
        assert not any(name.endswith(prefix + n) for n in EXPECTED.values())


def test_cc_generic_guess_keeps_the_head_off_the_neck():
    """The structure alone (no map) puts the head on CC_Base_Head, not on the first neck
    "twist" bone: the chain goes on through NeckTwist02, the only way to the head."""
    skel = cc_like()
    guess = {r: skel.names[j] for r, j in roles.guess_roles(skel).items()}
    assert guess["head"] == "CC_Base_Head" and guess["neck"] == "CC_Base_NeckTwist01"
    # With the family words gone ("Cervical" for the neck) the same.
    names = [n.replace("CC_Base_", "").replace("NeckTwist", "Cervical") for n in skel.names]
    renamed = Skeleton(names, skel.parents, skel.offsets, skel.end_sites, position_channels=skel.position_channels)
    guess = roles.guess_roles(renamed)
    assert names[guess["head"]] == "Head" and names[guess["neck"]] == "Cervical01"


@pytest.mark.parametrize("clip", [CMU, BOXING])
def test_clips_retarget_onto_the_cc_rig(clip):
    """The CMU walk and the boxing clip onto the CC rig pass the core retarget's
    on-every-frame checks (feet on the floor, facing, speed, left on the left)."""
    src, rig = real(clip), cc_like()
    out = rt.retarget(src, rig)
    check(src, out, 1.0, CM_PER_UNIT["cmu"] if clip == CMU else 1.0)
    # The face, twist and share bones keep their rest rotation relative to their parents.
    names = out.skeleton.names
    for n in ("CC_Base_FacialBone", "CC_Base_L_UpperarmTwist02", "CC_Base_R_KneeShareBone"):
        assert np.allclose(np.abs(out.rotations[:, names.index(n), 0]), 1.0, atol=1e-9), n


# -- in Blender: a CC rig with roots of its own beside the body --------------------------------------------------
def _blender_rows():
    def blender(p):
        p = np.asarray(p, float)
        return np.array([p[0], -p[2], p[1]]) * 0.01
    return [(r[0], r[1], blender(r[2])) + ((blender(r[3]),) if len(r) > 3 else ()) for r in cc_spec()]


def _cc_armature(bl):
    """The CC rig as a Blender armature, plus two roots of its own: an IK target at the
    left foot and a prop bone (what game and production rigs carry)."""
    bpy = bl.bpy
    ob, _ = bl.sub("operators.rig").build_armature(bpy.context, build(_blender_rows()), "CC")
    bpy.ops.object.mode_set(mode="EDIT")
    for name, head, tail in (("IK_Foot_L", (0.09, 0.03, 0.09), (0.09, 0.13, 0.09)),
                             ("Prop", (0.5, 0.0, 1.0), (0.5, 0.0, 1.2))):
        eb = ob.data.edit_bones.new(name)
        eb.head, eb.tail = head, tail
    bpy.ops.object.mode_set(mode="OBJECT")
    return ob


def test_cc_armature_with_several_roots_imports_and_bakes(bl, capfd):
    from clips import SAMPLES

    bpy = bl.bpy
    rigs = bl.sub("operators.rig")
    ob = _cc_armature(bl)
    assert sorted(b.name for b in ob.data.bones if b.parent is None) == ["CC_Base_BoneRoot", "IK_Foot_L", "Prop"]
    rig = rigs.rig_from_armature(ob)
    assert rig.bone_names[0] == "CC_Base_BoneRoot" and len(rig.bone_names) == len(ob.data.bones) - 2
    for clip, name in (("walk_cmu_131_01.bvh", "walk"), ("reaction_boxing_hit_fall_getup.bvh", "reaction")):
        assert bpy.ops.painanim.import_bvh(filepath=str(SAMPLES / clip), target="ACTIVE", fps_mode="RESAMPLE",
                                           action_name=name) == {"FINISHED"}
    out = capfd.readouterr().out
    assert "CC matched the character_creator map" in out.replace("CC the", "CC matched the") or \
        "the character_creator map" in out
    walk, reaction = bpy.data.actions["walk"], bpy.data.actions["reaction"]
    keyed = {fc.data_path.split('"')[1] for fc in walk.layers[0].strips[0].channelbags[0].fcurves}
    assert "CC_Base_Head" in keyed and not keyed & {"IK_Foot_L", "Prop"}
    ob.painanim.walk_action, ob.painanim.reaction_action = walk, reaction
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    for track in ob.animation_data.nla_tracks:
        for strip in track.strips:
            for bag in strip.action.layers[0].strips[0].channelbags:
                assert not {fc.data_path.split('"')[1] for fc in bag.fcurves} & {"IK_Foot_L", "Prop"}
    # The other roots are where they were.
    bpy.context.scene.frame_set(100)
    for name in ("IK_Foot_L", "Prop"):
        assert np.allclose(np.array(ob.pose.bones[name].matrix), np.array(ob.data.bones[name].matrix_local))


def test_armature_without_a_body_among_its_roots_is_refused(bl):
    bpy = bl.bpy
    ob = _cc_armature(bl)
    bpy.ops.object.mode_set(mode="EDIT")
    ob.data.edit_bones["CC_Base_Hip"].parent = None   # the legs and the spine: two bodies? no, one body, ...
    ob.data.edit_bones.remove(ob.data.edit_bones["CC_Base_L_Thigh"])  # ... without its left leg
    bpy.ops.object.mode_set(mode="OBJECT")
    with pytest.raises(ValueError, match="4 root bones holds a body"):
        bl.sub("operators.rig").rig_from_armature(ob)
