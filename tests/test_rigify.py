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


@pytest.fixture(scope="module", autouse=True)
def _rigify_off_afterwards(_blender_session):
    """Rigify is disabled once this module is done: bpy 4.5 hangs at exit with an
    add-on's classes still registered."""
    yield
    import addon_utils

    addon_utils.disable("rigify", default_set=True)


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


# -- the generated control rig -----------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def generated_rig(_blender_session, tmp_path_factory):
    """A .blend holding the rig Rigify generates from the human meta-rig (built once per
    session: about 30 s), and the file it came from is left as it was."""
    bpy = _blender_session.bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    import addon_utils

    if addon_utils.enable("rigify", default_set=True) is None:
        pytest.skip("Rigify is not in this bpy module")
    bpy.ops.object.armature_human_metarig_add()
    bpy.ops.pose.rigify_generate()
    rig = bpy.context.active_object
    assert rig.name == "rig" and "rig_id" in rig.data
    # The generation ran the rig's UI script, registering classes named after its
    # rig_id: unregister them (bpy 4.5 hangs at exit with classes still registered).
    for name in [n for n in dir(bpy.types) if rig.data["rig_id"] in n]:
        bpy.utils.unregister_class(getattr(bpy.types, name))
    path = tmp_path_factory.mktemp("rigify") / "generated.blend"
    bpy.data.libraries.write(str(path), {rig})
    return path


def _append_rig(bl, path, fps=30):
    bpy = bl.bpy
    _rigify(bl)
    bpy.context.scene.render.fps = fps
    with bpy.data.libraries.load(str(path), link=False) as (_src, dst):
        dst.objects = ["rig"]
    ob = dst.objects[0]
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def _state(ob):
    """What keying must not change: bones, constraints (and their drivers), rotation modes."""
    pbs = ob.pose.bones
    return ([(b.name, b.parent.name if b.parent else None, tuple(np.round(np.array(b.matrix_local).ravel(), 6)))
             for b in ob.data.bones],
            [(pb.name, pb.rotation_mode, [(c.type, getattr(c, "subtarget", "")) for c in pb.constraints])
             for pb in pbs],
            sorted(d.data_path for d in ob.animation_data.drivers))


def _def_error(bl, ob, path, fps, frames=None):
    """Largest distance, as a share of the body height, between the DEF- joints as the
    depsgraph evaluates the imported action and the core's retarget of the clip."""
    from painanim import resample, retarget

    bpy = bl.bpy
    cr, bi = bl.sub("operators.control_rig"), bl.sub("operators.bvh_import")
    rig = cr.deform_rig(ob)
    motion = resample.resample(bi.read_blender_motion(str(path), report=lambda *a: None)[0], fps)
    want = cr.straight_neck(retarget.retarget(motion, rig.skeleton, target_up="Z", target_unit="m"))
    pos = want.world_positions()
    frames = np.arange(want.num_frames) if frames is None else frames
    body = [j for j, n in enumerate(rig.skeleton.names)
            if n.split("-", 1)[1].split(".")[0] in ("spine", "shoulder", "upper_arm", "forearm", "hand", "thigh",
                                                     "shin", "foot", "toe")]
    names = [rig.skeleton.names[j] for j in body]
    worst = np.zeros(len(body))
    scene = bpy.context.scene
    for f in frames:
        scene.frame_set(int(f) + 1)
        ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        heads = np.array([ev.pose.bones[n].head for n in names])
        worst = np.maximum(worst, np.linalg.norm(heads - pos[f, body], axis=1))
    height = want.figure_height()
    return float(worst.max() / height), dict(zip(names, worst / height))


def _import(bl, ob, clip, name):
    bpy = bl.bpy
    assert bpy.ops.painanim.import_bvh(filepath=str(clip), target="ACTIVE", fps_mode="RESAMPLE",
                                       action_name=name) == {"FINISHED"}
    return bpy.data.actions[name]


def _use(ob, action):
    ob.animation_data.action = action
    ob.animation_data.action_slot = action.slots[0]
    return int(round(action.frame_range[1] - action.frame_range[0])) + 1


def test_generated_rig_import_keys_the_fk_controls(bl, generated_rig, capfd):
    """Import onto the generated rig keys its FK controls (never DEF-, ORG- or MCH-
    bones), switches the limbs to FK, changes nothing of the rig, and the evaluated DEF-
    joints follow the walk within 1 % of the body height on every frame; the rig's own
    controls still pose it."""
    bpy = bl.bpy
    ob = _append_rig(bl, generated_rig)
    cr = bl.sub("operators.control_rig")
    assert cr.is_control_rig(ob)
    before = _state(ob)
    act = _import(bl, ob, WALK, "walk")
    assert "keying its FK controls" in capfd.readouterr().out
    assert _state(ob) == before
    paths = [fc.data_path for fc in act.layers[0].strips[0].channelbags[0].fcurves]
    assert {p.split('"')[1] for p in paths} == set(cr.CONTROLS) | set(cr.SWITCHES)
    assert all(ob.pose.bones[n]["IK_FK"] == 1.0 for n in cr.SWITCHES)
    assert sum(p.endswith('["IK_FK"]') for p in paths) == 4
    n = _use(ob, act)
    err, per_bone = _def_error(bl, ob, WALK, 30, np.arange(n))
    print(f"\nwalk import: DEF joint error max {err * 100:.4f} % of the height "
          f"(worst {max(per_bone, key=per_bone.get)})")
    assert err < 0.01, per_bone
    # Still the user's rig: an FK control posed by hand moves its limb.
    ob.animation_data.action = None
    bpy.context.scene.frame_set(1)
    hand = np.array(ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).pose.bones["DEF-hand.L"].head)
    ob.pose.bones["forearm_fk.L"].rotation_quaternion = (0.9, 0.3, 0.0, 0.0)
    bpy.context.view_layer.update()
    moved = np.array(ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).pose.bones["DEF-hand.L"].head)
    assert np.linalg.norm(moved - hand) > 0.05


def test_generated_rig_bakes_onto_its_fk_controls(bl, generated_rig):
    """The reaction imports within 1 % too (every 10th frame); the bake reads the clips
    back through the controls, keys only controls and switches in its NLA tracks, and
    the evaluated DEF- joints are the core's result (every 5th frame); Clear removes it."""
    bpy = bl.bpy
    ob = _append_rig(bl, generated_rig)
    cr, bake, props = bl.sub("operators.control_rig"), bl.sub("operators.bake"), bl.sub("operators.props")
    walk, reaction = _import(bl, ob, WALK, "walk"), _import(bl, ob, REACTION, "reaction")
    n = _use(ob, reaction)
    err, per_bone = _def_error(bl, ob, REACTION, 30, np.arange(0, n, 10))
    print(f"\nreaction import: DEF joint error max {err * 100:.4f} % of the height "
          f"(worst {max(per_bone, key=per_bone.get)})")
    assert err < 0.01, per_bone
    ob.animation_data.action = None
    ob.painanim.walk_action, ob.painanim.reaction_action = walk, reaction
    result = bake.bake_pain(bpy.context, ob, walk, reaction, props.to_pain_settings(ob.painanim, 30.0))
    keyed = _keyed_bones(ob)
    assert keyed <= set(cr.CONTROLS) | set(cr.SWITCHES) and {"torso", "hand_fk.R", "foot_fk.L"} <= keyed
    names = result.motion.skeleton.names
    assert all(nm.startswith("DEF-") for nm in names) and "DEF-spine.006" in names
    pos = result.motion.world_positions()
    frames = np.arange(0, result.motion.num_frames, 5)
    heads = evaluated_heads(bpy.context, ob, frames + 1)
    order = [ob.pose.bones.find(nm) for nm in names]
    err = np.linalg.norm(heads[:, order] - pos[frames], axis=-1).max() / result.motion.figure_height()
    print(f"bake: DEF joint error max {err * 100:.4f} % of the height over {len(frames)} frames")
    assert err < 0.01
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    assert not [t for t in ob.animation_data.nla_tracks if t.name.startswith("PainAnim")]



def test_batch_bakes_onto_a_saved_generated_rig(bl, generated_rig, tmp_path):
    """``painanim bake --onto`` a saved file with the generated rig: the FK controls are
    baked in the output file's NLA tracks."""
    bpy = bl.bpy
    _append_rig(bl, generated_rig, fps=24)
    src, out = tmp_path / "rigify.blend", tmp_path / "baked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    cli = bl.sub("operators.cli").cli_main
    assert cli(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--onto", str(src), "--armature", "rig",
                "--out", str(out)]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(out))
    ob = bpy.data.objects["rig"]
    keyed = _keyed_bones(ob)
    cr = bl.sub("operators.control_rig")
    assert "PainAnim: hurt_loop" in [t.name for t in ob.animation_data.nla_tracks]
    assert keyed <= set(cr.CONTROLS) | set(cr.SWITCHES) and "thigh_fk.L" in keyed

# -- the core's control posing (numpy only) ----------------------------------------------------------------------
def _rigid(rng, n=None):
    from painanim import quat

    shape = () if n is None else (n,)
    q = quat.normalize(rng.normal(size=shape + (4,)))
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = quat.to_matrix(q)
    m[..., :3, 3] = rng.normal(size=shape + (3,))
    m[..., 3, 3] = 1.0
    return m


def _mechanism(rng):
    """A root, a torso control, a mechanism bone turning half with the torso (world copy
    rotation), a neck control on it, a bone copying the neck's local transform by 0.3,
    an arm control on that, an armature-bound bone, a hand control on it."""
    from painanim.controls import Constraint, ControlBone

    C = Constraint
    return [ControlBone("root", -1, _rigid(rng)),
            ControlBone("torso", 0, _rigid(rng)),
            ControlBone("mch_neck", 1, _rigid(rng), (C("COPY_ROTATION", ((0, 1.0),), 0.5),
                                                     C("COPY_SCALE", ((1, 1.0),), 1.0))),
            ControlBone("neck", 2, _rigid(rng)),
            ControlBone("mch_arm", 3, _rigid(rng), (C("COPY_TRANSFORMS", ((3, 1.0),), 0.3, "LOCAL"),)),
            ControlBone("arm", 4, _rigid(rng)),
            ControlBone("mch_hand", -1, _rigid(rng), (C("ARMATURE", ((5, 1.0),), 1.0),
                                                      C("COPY_TRANSFORMS", ((3, 1.0),), 0.25))),
            ControlBone("hand", 6, _rigid(rng))]


def test_pose_controls_inverts_the_forward_evaluation():
    from painanim import controls

    rng = np.random.default_rng(5)
    bones = _mechanism(rng)
    F, keyed = 12, (1, 3, 5, 7)
    given = {i: _rigid(rng, F) for i in keyed}
    _, worlds = controls.pose_controls(bones, {}, F, given=given)
    # The mechanism moved: the neck's parent is neither rigid on the torso nor still.
    rigid = worlds[1] @ (controls.rigid_inverse(bones[1].rest) @ bones[2].rest)
    assert np.abs(worlds[2] - rigid).max() > 1e-3
    bases, again = controls.pose_controls(bones, {i: worlds[i] for i in keyed}, F)
    for i in keyed:
        assert np.allclose(bases[i], given[i], atol=1e-9), bones[i].name
    for i in range(len(bones)):
        assert np.allclose(again[i], worlds[i], atol=1e-9), bones[i].name
    # Rigid inverse = inverse.
    assert np.allclose(controls.rigid_inverse(worlds[5]) @ worlds[5], np.eye(4), atol=1e-12)


def test_pose_controls_refuses_what_it_cannot_follow():
    from painanim import controls
    from painanim.controls import Constraint, ControlBone

    rng = np.random.default_rng(1)
    bones = _mechanism(rng)
    bones[2] = ControlBone("mch_neck", 1, bones[2].rest, (Constraint("DAMPED_TRACK", ((0, 1.0),), 1.0),))
    with pytest.raises(ValueError, match="DAMPED_TRACK"):
        controls.pose_controls(bones, {3: _rigid(rng, 2)}, 2)
    bones = _mechanism(rng)
    with pytest.raises(ValueError, match="'mch_neck' has constraints"):
        controls.pose_controls(bones, {2: _rigid(rng, 2)}, 2)
    loop = [ControlBone("a", -1, np.eye(4), (Constraint("COPY_TRANSFORMS", ((1, 1.0),), 1.0),)),
            ControlBone("b", 0, np.eye(4))]
    with pytest.raises(ValueError, match="depends on itself"):
        controls.pose_controls(loop, {}, 1)


def test_straighten_keeps_the_head_and_puts_the_middle_on_the_line():
    from test_roles import rigify_like

    from painanim import controls, quat
    from painanim.motion import Motion

    rng = np.random.default_rng(2)
    skel = rigify_like(45.0)
    F, J = 20, len(skel)
    rot = quat.normalize(np.array([1.0, 0, 0, 0]) + 0.3 * rng.normal(size=(F, J, 4)))
    m = Motion(skel, np.broadcast_to(skel.offsets, (F, J, 3)).copy(), rot, fps=30.0)
    a, b, c = (skel.index(n) for n in ("DEF-spine.004", "DEF-spine.005", "DEF-spine.006"))
    out = controls.straighten(m, a, b, c)
    p0, g0 = m.forward_kinematics()
    p1, g1 = out.forward_kinematics()
    assert np.allclose(quat.mul(quat.conjugate(g0[:, c]), g1[:, c])[..., 0] ** 2, 1.0, atol=1e-9)
    assert np.allclose(p1[:, a], p0[:, a]) and np.allclose(out.rotations[:, b, 0] ** 2, 1.0)
    line = (p1[:, c] - p1[:, a]) / np.linalg.norm(p1[:, c] - p1[:, a], axis=-1, keepdims=True)
    rest = skel.rest_positions()
    at_rest = np.linalg.norm(np.cross(rest[b] - rest[a], rest[c] - rest[a])) / np.linalg.norm(rest[c] - rest[a])
    off_line = np.linalg.norm(np.cross(p1[:, b] - p1[:, a], line), axis=-1)
    assert np.allclose(off_line, at_rest, atol=1e-9)    # as far off the line as at rest
    # The head moves only along the line, by the change in the chain's length.
    moved = np.linalg.norm(p1[:, c] - p0[:, c], axis=-1)
    shorter = np.abs(np.linalg.norm(p0[:, c] - p0[:, a], axis=-1) - np.linalg.norm(skel.offsets[b] + skel.offsets[c]))
    assert np.allclose(moved, shorter, atol=1e-9)
    others = [j for j in range(J) if j not in (a, b, c)]
    assert np.array_equal(out.rotations[:, others], m.rotations[:, others])
