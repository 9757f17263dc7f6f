"""``painanim.import_bvh`` on hard input: every file that cannot be imported is reported
as an ERROR and CANCELLED with the scene exactly as it was (objects, data, frame rate
and range, active object, selection, mode); no NaN or inf ever reaches an action; a
resampled result stays within the frame budget.  The files are made here; the
operator runs through ``bpy.ops``."""

import numpy as np
import pytest
from conftest import SAMPLES

from painanim import resample, retarget
from painanim.motion import Motion, Skeleton

WALK = SAMPLES / "walk_cmu_131_01.bvh"


def _chain(joints=2, frames=2, frame_time="0.033333", offset="0 10 0", root_offset="0 0 0", end="0 5 0",
           row=None):
    """A BVH text: a chain of ``joints`` (root with 6 channels, the rest 3), ``frames``
    rows of ``row`` (default: a small motion), the given Frame Time and offsets."""
    lines = ["HIERARCHY", "ROOT Hips", "{", f"OFFSET {root_offset}",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for j in range(1, joints):
        lines += [f"JOINT J{j}", "{", f"OFFSET {offset}", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", f"OFFSET {end}", "}"] + ["}"] * joints
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    cols = 6 + 3 * (joints - 1)
    for f in range(frames):
        lines.append(row if row is not None else " ".join(["1", "90", "0"] + [str(f % 7)] * (cols - 3)))
    return "\n".join(lines) + "\n"


def _snapshot(bpy):
    ctx = bpy.context
    sc = ctx.scene
    objs = sorted(bpy.data.objects, key=lambda o: o.name)
    return {
        "objects": [(o.name, o.type, tuple(round(v, 6) for v in o.matrix_world.translation), o.mode,
                     o.animation_data.action.name if o.animation_data and o.animation_data.action else None,
                     len(o.animation_data.nla_tracks) if o.animation_data else 0) for o in objs],
        "actions": sorted((a.name, a.users) for a in bpy.data.actions),
        "armatures": sorted((a.name, len(a.bones)) for a in bpy.data.armatures),
        "meshes": sorted(m.name for m in bpy.data.meshes),
        "collections": sorted(c.name for c in bpy.data.collections),
        "scene": (sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end, sc.frame_current),
        "active": ctx.view_layer.objects.active.name if ctx.view_layer.objects.active else None,
        "selected": sorted(o.name for o in ctx.view_layer.objects if o.select_get()),
        "mode": ctx.mode,
    }


@pytest.fixture(params=["OBJECT", "POSE"])
def users_scene(request, bl):
    """A user's scene: an armature 'Hero' with its action, an empty, both selected, Hero
    active (in Object or Pose mode), a frame range and rate of their own."""
    bpy = bl.bpy
    bpy.ops.painanim.import_bvh(filepath=str(WALK), action_name="theirs")
    hero = bpy.context.view_layer.objects.active
    hero.name = "Hero"
    bpy.ops.object.empty_add(location=(1.0, 2.0, 3.0))
    hero.select_set(True)
    bpy.context.view_layer.objects.active = hero
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = 24, 1.0
    sc.frame_start, sc.frame_end, sc.frame_current = 5, 77, 9
    if request.param == "POSE":
        bpy.ops.object.mode_set(mode="POSE")
    assert bpy.context.mode == request.param
    return bl


def _refused(bpy, path, message=None, **options):
    """Import ``path``; assert ERROR/CANCELLED (bpy.ops raises RuntimeError with the
    report), no traceback, the file named, ``message`` in the reason, scene unchanged."""
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError) as err:
        bpy.ops.painanim.import_bvh(filepath=str(path), **options)
    text = str(err.value)
    assert "Traceback" not in text and text.startswith("Error: "), text
    assert path.stem in text, text
    if message is not None:
        assert message in text, text
    assert _snapshot(bpy) == before
    return text


# ------------------------------------------------------------------------------------
# Frame rates and frame counts
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("case, text, options, message", [
    # A 299-byte kind of file that made 2,400,001 keys per curve at 24 fps.
    ("2 frames 1e5 s apart, resampled", _chain(frame_time="1e5"), {"fps_mode": "RESAMPLE"}, None),
    ("2 frames 1e9 s apart, resampled", _chain(frame_time="1e9"), {"fps_mode": "RESAMPLE"}, None),
    ("5,000 frames 10 s apart, resampled", _chain(frames=5000, frame_time="10"), {"fps_mode": "RESAMPLE"},
     "at most 1,000,000 frames"),
    ("10 joints, 900 frames 10 s apart, resampled", _chain(joints=10, frames=900, frame_time="10"),
     {"fps_mode": "RESAMPLE"}, "at most 2,000,000"),
    ("frame time 1e-300, scene rate set", _chain(frame_time="1e-300"), {"fps_mode": "SET_SCENE"}, None),
    ("frame time 1e-5, scene rate set", _chain(frame_time="1e-5"), {"fps_mode": "SET_SCENE"}, None),
    ("a denormal frame time", _chain(frame_time="1e-310"), {}, None),
    ("frames past Blender's last frame", _chain(frames=1000), {"frame_start": 1_048_000},
     "after Blender's last frame 1,048,574"),
])
def test_frame_rates_and_counts_that_cannot_be_imported(users_scene, tmp_path, case, text, options, message):
    path = tmp_path / "clip.bvh"
    path.write_text(text)
    _refused(users_scene.bpy, path, message, **options)
    # ... and onto the user's armature too (the file has no legs to retarget, or fails first).
    _refused(users_scene.bpy, path, None, target="ACTIVE", **options)


# ------------------------------------------------------------------------------------
# Coordinates and scales
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("case, text, options, message", [
    ("a position of 1e300", _chain(row="1e300 90 0 0 0 0 0 0 0"), {}, None),
    ("a rotation of 1e300 degrees", _chain(row="0 90 0 1e300 0 0 0 0 0"), {}, None),
    ("an OFFSET of 1e308", _chain(offset="0 1e308 0"), {"scale_mode": "FACTOR", "scale": 0.01}, None),
    ("tiny offsets: automatic scale 1.7e30", _chain(root_offset="0 0 0", offset="0 1e-30 0", end="0 1e-30 0"),
     {}, "coordinates must stay within 1e+05 m"),
    ("denormal offsets: automatic scale inf", _chain(offset="0 5e-324 0", end="0 5e-324 0",
                                                     row="0 0 0 0 0 0 0 0 0"), {}, None),
    ("positions of 1e4 at Factor 1000", _chain(row="1e4 90 0 0 0 0 0 0 0"), {"scale_mode": "FACTOR", "scale": 1e3},
     "a position channel of 1e+04 file units at scale 1000 (given) is 1e+07 m; coordinates must stay within"),
])
@pytest.mark.parametrize("fps_mode", ["KEEP", "RESAMPLE"])
def test_coordinates_that_would_not_be_finite(users_scene, tmp_path, case, text, options, message, fps_mode):
    path = tmp_path / "clip.bvh"
    path.write_text(text)
    _refused(users_scene.bpy, path, message, fps_mode=fps_mode, **options)


def _zero_offsets_walk(tmp_path):
    """The sample walk with every OFFSET zero: a skeleton whose legs have no length."""
    import re

    text = re.sub(r"OFFSET[^\n]*", "OFFSET 0 0 0", WALK.read_text())
    path = tmp_path / "flat.bvh"
    path.write_text(text)
    return path


def test_onto_the_armature_with_no_leg_length(users_scene, tmp_path):
    _refused(users_scene.bpy, _zero_offsets_walk(tmp_path), "leg lengths 0 (source)", target="ACTIVE")


def test_onto_the_armature_with_huge_offsets(users_scene, tmp_path):
    import re

    text = re.sub(r"OFFSET[^\n]*", "OFFSET 0 1e308 0", WALK.read_text())
    path = tmp_path / "huge.bvh"
    path.write_text(text)
    _refused(users_scene.bpy, path, None, target="ACTIVE")
    _refused(users_scene.bpy, path, None, target="ACTIVE", fps_mode="RESAMPLE")


def test_devices_pipes_and_folders_are_not_read(users_scene, tmp_path):
    import os
    from pathlib import Path

    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    (tmp_path / "folder.bvh").mkdir()
    for path in (Path("/dev/zero"), fifo, tmp_path / "folder.bvh"):
        _refused(users_scene.bpy, path, "not a file")


def test_a_failing_file_after_a_good_one_puts_everything_back(users_scene, tmp_path):
    """Several files: the first imports (a new armature, active and selected, Object
    mode), the second is refused; the first is taken back and the user's active object,
    selection and mode return."""
    bpy = users_scene.bpy
    good, bad = tmp_path / "good.bvh", tmp_path / "bad.bvh"
    good.write_text(_chain())
    bad.write_text(_chain(offset="0 1e-30 0", end="0 1e-30 0"))
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match="bad: .* coordinates must stay within") as err:
        bpy.ops.painanim.import_bvh(directory=str(tmp_path), files=[{"name": "good.bvh"}, {"name": "bad.bvh"}],
                                    fps_mode="SET_SCENE")
    assert "Traceback" not in str(err.value)
    assert _snapshot(bpy) == before


# ------------------------------------------------------------------------------------
# What is written is finite; the guards themselves
# ------------------------------------------------------------------------------------

def _all_keys(bpy, action):
    values = []
    for layer in action.layers:
        for strip in layer.strips:
            for cb in strip.channelbags:
                for fc in cb.fcurves:
                    co = np.empty(len(fc.keyframe_points) * 2, dtype=np.float32)
                    fc.keyframe_points.foreach_get("co", co)
                    values.append(co)
    return np.concatenate(values)


@pytest.mark.parametrize("options", [{}, {"fps_mode": "RESAMPLE"}, {"target": "ACTIVE"},
                                     {"rotation_mode": "QUATERNION", "fps_mode": "RESAMPLE"}])
def test_large_allowed_values_import_with_finite_keys(users_scene, tmp_path, options):
    """A position of 1e5 file units (kilometres at the walk's scale) and an angle of 1e6
    degrees are allowed, and every key written is finite."""
    bpy = users_scene.bpy
    path = tmp_path / "far.bvh"
    text = WALK.read_text().split("Frame Time:")
    rows = text[1].splitlines()
    first = rows[1].split()
    rows[1] = " ".join(["1e5"] + first[1:3] + ["1e6"] + first[4:])
    path.write_text(text[0] + "Frame Time:" + "\n".join(rows) + "\n")
    bpy.ops.painanim.import_bvh(filepath=str(path), action_name="far", **options)
    keys = _all_keys(bpy, bpy.data.actions["far"])
    assert keys.size and np.isfinite(keys).all()


def test_check_keys_refuses_non_finite_values(bl):
    check = bl.sub("operators.bvh_import").check_keys
    curves = [('pose.bones["Hips"].location', 0), ('pose.bones["Hips"].location', 1)]
    check("clip", curves, [np.zeros(3), np.ones(3)])
    for bad in (np.inf, -np.inf, np.nan, 3e7):
        with pytest.raises(ValueError, match=r'clip: the import would key pose.bones\["Hips"\].location\[1\]'):
            check("clip", curves, [np.zeros(3), np.array([0.0, bad, 1.0])])


def _motion(frames=2, fps=30.0, joints=2):
    skel = Skeleton([f"j{i}" for i in range(joints)], np.arange(-1, joints - 1), np.ones((joints, 3)),
                    np.full((joints, 3), np.nan), ["ZXY"] * joints, [True] + [False] * (joints - 1))
    return Motion(skel, np.zeros((frames, joints, 3)), np.tile([1.0, 0, 0, 0], (frames, joints, 1)), fps=fps)


@pytest.mark.parametrize("source_fps, fps, message", [
    (1e-5, 24.0, "at most 1,000,000 frames"),              # 2 frames 1e5 s apart
    (1e-9, 30.0, "at most 1,000,000 frames"),              # the 179 GiB allocation
    (5e-324, 30.0, "at most 1,000,000 frames"),            # a span of inf seconds
    (np.inf, 30.0, "source frame rate must be a positive"),
    (30.0, np.inf, "frame rate must be a positive"),
    (30.0, np.nan, "fps must be positive"),
])
def test_resample_budget_and_rates(source_fps, fps, message):
    m = _motion(fps=source_fps)
    with pytest.raises(ValueError, match=message):
        resample.resample(m, fps)


@pytest.mark.parametrize("source_fps", [0.0, -30.0, np.nan, np.inf, "30"])
def test_resampled_frames_refuses_bad_source_rates(source_fps):
    with pytest.raises(ValueError, match="source frame rate must be a positive"):
        resample.resampled_frames(10, source_fps, 30.0)


def test_resample_joint_frame_budget():
    m = _motion(frames=1001, fps=1.0, joints=70)          # 1,000 s at 30 fps: 30,001 x 70 joint-frames
    with pytest.raises(ValueError, match="2,100,070 joint-frames; at most 2,000,000"):
        resample.resample(m, 30.0)
    assert resample.resampled_frames(1001, 1.0, 30.0, joints=66) == 30_001      # 1,980,066: allowed


def test_retarget_a_source_with_no_leg_length_is_a_value_error():
    from painanim import bvh

    walk = bvh.read(WALK)
    flat = walk.replace(skeleton=walk.skeleton.copy())
    flat.skeleton.offsets[:] = 0.0
    flat = flat.replace(translations=np.zeros_like(walk.translations))
    with pytest.raises(ValueError, match=r"leg lengths 0 \(source\)"):
        retarget.retarget(flat, walk)
