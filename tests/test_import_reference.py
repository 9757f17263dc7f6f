"""The core's poses equal Blender's own BVH importer, on every real clip we have.

For each BVH in tests/data/ and sample_bvh/: the world positions from
``painanim.bvh.read`` (converted to Blender space with the importer's default axes,
scale 1) equal the evaluated bone heads of the armature ``bpy.ops.import_anim.bvh``
builds from the same file, on every 10th frame, within 1e-4 of the skeleton's height.
Then the same through our operator ``painanim.import_bvh`` with One Key per Frame (the
default of Blender's importer; ours resamples to the scene's rate by default).
"""

import numpy as np
import pytest
from conftest import all_bvh_files
from evaluated import evaluated_heads

from painanim import bvh, quat, space
from painanim.motion import reorder_joints

FILES = all_bvh_files()
TOL = 1e-4


def _core_positions(path, scale=1.0):
    m = space.to_blender(bvh.read(path), scale)
    return m, m.world_positions()


def _heads_by_name(bl, ob, names, frames):
    heads = evaluated_heads(bl.bpy.context, ob, frames)
    order = [ob.pose.bones.find(n) for n in names]
    assert min(order) >= 0, "a joint has no bone of the same name"
    return heads[:, order]


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_blender_importer_matches_core(bl, path):
    bpy = bl.bpy
    motion, pos = _core_positions(path)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ob = bpy.context.view_layer.objects.active
    assert ob is not None and ob.type == "ARMATURE"
    frames = np.arange(0, motion.num_frames, 10)
    heads = _heads_by_name(bl, ob, motion.skeleton.names, frames + 1)
    height = motion.figure_height()
    err = np.abs(heads - pos[frames]).max()
    assert err <= TOL * height, f"{path.name}: max error {err:.3g} > {TOL * height:.3g}"


@pytest.mark.parametrize("rotation_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_our_operator_matches_core(bl, path, rotation_mode):
    bpy = bl.bpy
    motion, pos = _core_positions(path)
    res = bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP",
                                      rotation_mode=rotation_mode)
    assert res == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert ob.type == "ARMATURE" and ob.animation_data.action is not None
    ad = ob.animation_data
    assert ad.action_slot is not None and ad.action.is_action_layered
    frames = np.arange(0, motion.num_frames, 10)
    heads = _heads_by_name(bl, ob, motion.skeleton.names, frames + 1)
    err = np.abs(heads - pos[frames]).max()
    assert err <= TOL * motion.figure_height(), f"{path.name}: max error {err:.3g}"


def _curve_arrays(keys, action, slot):
    out = {}
    for fc in keys.channelbag_for(action, slot).fcurves:
        kp = fc.keyframe_points
        co = np.empty(2 * len(kp), dtype=np.float32)
        kp.foreach_get("co", co)
        out[(fc.data_path, fc.array_index)] = co.reshape(-1, 2).astype(float)
    return out


@pytest.mark.parametrize("rotation_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_import_writes_what_the_motion_route_writes(bl, path, rotation_mode):
    """The operator keys a new armature straight from the channel values (painanim.pose,
    float32); writing the same clip through the general route (core Motion ->
    keys.write_motion, float64) onto the same armature gives the same curves: same
    paths and key times, rotations within 2e-5 rad, locations within 1e-6 relative."""
    bpy = bl.bpy
    rigs = bl.sub("operators.rig")
    keys = bl.sub("operators.keys")
    importer = bl.sub("operators.bvh_import")
    assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP",
                                       rotation_mode=rotation_mode) == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    ad = ob.animation_data
    ours = _curve_arrays(keys, ad.action, ad.action_slot)
    motion, _, _ = importer.read_blender_motion(path, scale=1.0, report=lambda *a: None)
    rig = rigs.rig_from_armature(ob)
    # The file's exact offsets (as the importer's own Rig has), not matrix_local's float32.
    rig.skeleton = reorder_joints(motion, rig.skeleton.names).skeleton
    names = rig.skeleton.names
    locations = [names.index(motion.skeleton.names[j]) for j in range(len(motion.skeleton))
                 if motion.skeleton.position_channels[j]]
    action, slot = keys.write_motion(ob, motion, rig, action_name="reference", rotation_mode="KEEP",
                                          assign=False, locations=locations)
    ref = _curve_arrays(keys, action, slot)
    assert sorted(ours) == sorted(ref)
    for key in ours:
        assert np.array_equal(ours[key][:, 0], ref[key][:, 0])
        if key[0].endswith(".location"):
            scale = max(1.0, np.abs(ref[key][:, 1]).max())
            assert np.abs(ours[key][:, 1] - ref[key][:, 1]).max() <= 1e-6 * scale, key
    for pb in ob.pose.bones:
        if pb.rotation_mode == "QUATERNION":
            prop, n = "rotation_quaternion", 4
        else:
            prop, n = "rotation_euler", 3
        path_ = f'pose.bones["{pb.name}"].{prop}'
        a = np.stack([ours[(path_, i)][:, 1] for i in range(n)], axis=-1)
        b = np.stack([ref[(path_, i)][:, 1] for i in range(n)], axis=-1)
        if n == 4:
            qa, qb = a, b
            assert (np.sum(a[1:] * a[:-1], axis=-1) >= 0.0).all()
        else:
            order = pb.rotation_mode[::-1]
            idx = ["XYZ".index(c) for c in order]
            qa, qb = quat.from_euler(a[:, idx], order), quat.from_euler(b[:, idx], order)
            # Same continuity choices as the general route, up to float32 near gimbal lock.
            assert np.abs(a - b).max() < 5e-3, (pb.name, np.abs(a - b).max())
        err = quat.angle(quat.mul(quat.conjugate(qa), qb)).max()
        assert err < 2e-5, (pb.name, err)


@pytest.mark.parametrize("seed", [0, 1])
def test_an_odd_skeleton_matches_blenders_importer(bl, tmp_path, seed):
    """A generated skeleton not in tests/data (every rotation order, position channels
    on a child in Z X Y order, a joint without channels, zero-length bones, a root
    spinning three turns): Blender's importer, the core and our operator (both rotation
    modes) put every joint in the same place on every 10th frame."""
    from bvh_fixtures import odd_skeleton

    bpy = bl.bpy
    path = tmp_path / f"odd_{seed}.bvh"
    path.write_text(odd_skeleton(seed=seed))
    motion, pos = _core_positions(path)
    frames = np.arange(0, motion.num_frames, 10)
    height = motion.figure_height()
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ref = bpy.context.view_layer.objects.active
    err = np.abs(_heads_by_name(bl, ref, motion.skeleton.names, frames + 1) - pos[frames]).max()
    assert err <= TOL * height, f"Blender's importer vs the core: {err:.3g}"
    for mode in ("NATIVE", "QUATERNION"):
        assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP",
                                           rotation_mode=mode) == {"FINISHED"}
        ob = bpy.context.view_layer.objects.active
        err = np.abs(_heads_by_name(bl, ob, motion.skeleton.names, frames + 1) - pos[frames]).max()
        assert err <= TOL * height, f"our operator ({mode}) vs the core: {err:.3g}"


def test_a_joint_with_two_rotation_channels_imports(bl, tmp_path):
    """Blender's importer cannot read a joint with two rotation channels; ours reads the
    missing axis as 0 and still matches the core."""
    from bvh_fixtures import odd_skeleton

    bpy = bl.bpy
    path = tmp_path / "two_axes.bvh"
    path.write_text(odd_skeleton(seed=2, with_two_axis_joint=True))
    motion, pos = _core_positions(path)
    assert motion.skeleton.rot_orders[motion.skeleton.names.index("Hinge")] == "ZXY"
    assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0,
                                       fps_mode="KEEP") == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    frames = np.arange(0, motion.num_frames, 10)
    err = np.abs(_heads_by_name(bl, ob, motion.skeleton.names, frames + 1) - pos[frames]).max()
    assert err <= TOL * motion.figure_height()


def test_joint_names_too_long_for_blender_are_clipped_like_blenders_importer(bl, tmp_path):
    """Bone names hold 63 bytes: two joints whose names only differ past that import
    under the names Blender's importer gives them, with a warning, in the same places on
    every 10th frame.  A multi-byte name is clipped between characters (Blender 4.5's
    own importer clips inside one and fails on it)."""
    from clips import SAMPLES

    bpy = bl.bpy
    rigs = bl.sub("operators.rig")
    walk = (SAMPLES / "walk_cmu_131_01.bvh").read_text()
    long_ascii = (walk.replace("JOINT LeftKnee", "JOINT " + "N" * 70 + "_left")
                      .replace("JOINT RightKnee", "JOINT " + "N" * 70 + "_right"))
    for text, blender_too in ((long_ascii, True), (walk.replace("JOINT Head", "JOINT " + "\u00e9" * 40), False)):
        path = tmp_path / "long_names.bvh"
        path.write_text(text, encoding="utf-8")
        motion, pos = _core_positions(path)
        frames = np.arange(0, motion.num_frames, 10)
        names = rigs.blender_names(motion.skeleton.names)
        assert all(len(n.encode("utf-8")) <= 63 for n in names)
        assert sum(a != b for a, b in zip(names, motion.skeleton.names)) == (2 if blender_too else 1)
        bpy.ops.wm.read_homefile(use_empty=True)
        assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0,
                                       fps_mode="KEEP") == {"FINISHED"}
        armatures = [bpy.context.view_layer.objects.active]
        assert sorted(b.name for b in armatures[0].data.bones) == sorted(names)
        if blender_too:
            bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
            armatures.append(bpy.context.view_layer.objects.active)
            assert sorted(b.name for b in armatures[1].data.bones) == sorted(names)
        for arm in armatures:
            err = np.abs(_heads_by_name(bl, arm, names, frames + 1) - pos[frames]).max()
            assert err <= TOL * motion.figure_height()


def test_two_figures_import_as_blenders_importer_does(bl, tmp_path):
    """A file with two ROOT blocks: one armature with two root bones, as Blender's
    importer builds it, every joint where the core puts it; the bake, which needs one
    figure, says so and changes nothing."""
    from bvh_fixtures import two_figures

    bpy = bl.bpy
    path = tmp_path / "two.bvh"
    path.write_text(two_figures())
    motion, pos = _core_positions(path)
    frames = np.arange(motion.num_frames)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ref = bpy.context.view_layer.objects.active
    err = np.abs(_heads_by_name(bl, ref, motion.skeleton.names, frames + 1) - pos[frames]).max()
    assert err <= TOL * motion.figure_height()
    for mode in ("NATIVE", "QUATERNION"):
        assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP",
                                           rotation_mode=mode) == {"FINISHED"}
        ob = bpy.context.view_layer.objects.active
        assert sorted(b.name for b in ob.data.bones if b.parent is None) == ["Hips", "Hips2"]
        err = np.abs(_heads_by_name(bl, ob, motion.skeleton.names, frames + 1) - pos[frames]).max()
        assert err <= TOL * motion.figure_height(), (mode, err)
    rigs = bl.sub("operators.rig")
    with pytest.raises(ValueError, match="2 root bones"):
        rigs.rig_from_armature(ob)
    action = ob.animation_data.action
    ob.painanim.walk_action = ob.painanim.reaction_action = action
    tracks, actions = len(ob.animation_data.nla_tracks), len(bpy.data.actions)
    with pytest.raises(RuntimeError, match="root bones"):
        bpy.ops.painanim.bake_pain()
    assert (len(ob.animation_data.nla_tracks), len(bpy.data.actions)) == (tracks, actions)
    assert ob.animation_data.action == action


@pytest.mark.parametrize("axes", [("Y", "Z"), ("X", "-Y"), ("-Z", "-X")])
def test_axis_options_match_blenders_importer(bl, axes):
    """Forward/up options other than the default: our operator and Blender's importer,
    given the same ones, put every joint in the same place."""
    from clips import SAMPLES

    bpy = bl.bpy
    path = SAMPLES / "walk_cmu_131_01.bvh"
    fwd, up = axes
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0, axis_forward=fwd, axis_up=up)
    ref = bpy.context.view_layer.objects.active
    assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0, fps_mode="KEEP",
                                       axis_forward=fwd, axis_up=up) == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    motion = bvh.read(path)
    names = motion.skeleton.names
    frames = np.arange(1, 995, 30)
    a = _heads_by_name(bl, ref, names, frames)
    b = _heads_by_name(bl, ob, names, frames)
    assert np.abs(a - b).max() <= TOL * motion.figure_height()
    # And not the default axes' result: the option took effect.
    c = _core_positions(path)[1][frames - 1]
    assert np.abs(b - c).max() > 1.0
