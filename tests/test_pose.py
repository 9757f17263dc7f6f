"""painanim.pose: BVH channel values straight to pose-bone channels (the importer's path),
and a Motion to pose-bone channels and back (the general route).

The importer's path is checked against the float64 quaternion route the rest of the
core uses (Channels -> Motion -> to_blender -> B^-1 q B per bone) on synthetic files
with every rotation order, missing channels, position channels on a child, a spinning
root and random rest orientations, and on every real clip; plus the Euler continuity
rules on their own.  The general route reads back to the Motion it was given in every
rotation mode, equals the importer's channels, and keeps its keys continuous.
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import MOCAP, SAMPLES

from painanim import bvh, pose, quat, space

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
REAL_FILES = sorted(MOCAP.glob("*/*.bvh")) + sorted(SAMPLES.glob("*.bvh"))


def _synthetic(F=400, seed=0):
    """A chain with one joint per rotation order, a joint with one position and two
    rotation channels, a 0-channel joint and a child with all six channels; smooth random angles, the root yaw spinning
    three turns."""
    rng = np.random.default_rng(seed)
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 1 90 -2",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    depth = 1
    cols = 6
    for k, order in enumerate(ORDERS):
        lines += [f"JOINT J{order}", "{", f"OFFSET {k + 1} 10 {-k}",
                  "CHANNELS 3 " + " ".join(f"{a}rotation" for a in order)]
        cols += 3
        depth += 1
    lines += ["JOINT Two", "{", "OFFSET 0 5 0", "CHANNELS 3 Zrotation Xposition Xrotation"]
    lines += ["JOINT Still", "{", "OFFSET 0 5 1", "CHANNELS 0"]
    lines += ["JOINT Slide", "{", "OFFSET 2 3 0",
              "CHANNELS 6 Zposition Xposition Yposition Yrotation Xrotation Zrotation",
              "End Site", "{", "OFFSET 0 4 0", "}", "}"]
    cols += 3 + 6
    lines += ["}"] * (depth + 2)
    t = np.linspace(0.0, 1.0, F)[:, None]
    walk = np.cumsum(rng.normal(0.0, 4.0, (F, cols)), axis=0)
    values = np.clip(walk, -175.0, 175.0) + 20.0 * np.sin(7.0 * t + rng.uniform(0, 6, cols))
    values[:, :3] = rng.normal(0.0, 5.0, 3) + 30.0 * t          # root position
    values[:, 3] = 1080.0 * t[:, 0] - 540.0                      # root Z rotation: 3 turns
    lines += ["MOTION", f"Frames: {F}", "Frame Time: 0.0333333"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return bvh.parse_channels("\n".join(lines) + "\n", path="synthetic.bvh")


def _reference(ch, rot, scale, rest_q):
    """Bone-space rotations (F, J, 4) and locations via the float64 quaternion route."""
    m = space.transform(ch.to_motion(), rot, scale)
    Binv = quat.conjugate(rest_q)
    basis = quat.mul(quat.mul(Binv[None], m.rotations), rest_q[None])
    loc = quat.rotate(Binv[None], m.translations - m.skeleton.offsets[None])
    return basis, loc


def _angle_between(qa, qb):
    """Rotation angle between quaternions: ``quat.angle`` of the difference (atan2, so
    accurate for small angles and unaffected by float32 norm errors, which arccos of the
    dot product reads as 1e-3 rad)."""
    return quat.angle(quat.mul(quat.conjugate(qa), qb))


def _rotation_error(euler_xyz, mode, q):
    order = mode[::-1]
    e = np.asarray(euler_xyz, dtype=float)[..., ["XYZ".index(a) for a in order]]
    return _angle_between(quat.from_euler(e, order), q)


def _random_rest(J, seed):
    rng = np.random.default_rng(seed)
    return quat.normalize(rng.normal(size=(J, 4)))


@pytest.mark.parametrize("axes", [("-Z", "Y"), ("Y", "Z"), ("X", "-Y")])
@pytest.mark.parametrize("modes", ["NATIVE", "MIXED", "QUATERNION"])
def test_synthetic_channels_match_the_quaternion_route(axes, modes):
    ch = _synthetic()
    J = len(ch.skeleton)
    rot = space.axis_conversion(axes[0], axes[1], "Y", "Z")
    rest_q = _random_rest(J, 1)
    if modes == "NATIVE":
        mode_list = [o or "XYZ" for o in ch.skeleton.rot_orders]
    elif modes == "MIXED":
        mode_list = [ORDERS[(j * 5) % 6] for j in range(J)]
    else:
        mode_list = ["QUATERNION"] * J
    locs, rots = pose.bone_channels(ch, rot, 0.01, rest_q, mode_list)
    basis, loc = _reference(ch, rot, 0.01, rest_q)
    assert [j for j, _ in rots] == list(range(J))
    assert [j for j, _ in locs] == [j for j in range(J) if ch.skeleton.position_channels[j]] == [0, J - 3, J - 1]
    for j, v in locs:
        assert v.dtype == np.float32 and v.shape == (ch.num_frames, 3)
        assert np.abs(v - loc[:, j]).max() < 1e-6 * max(1.0, np.abs(loc[:, j]).max())
    for j, v in rots:
        assert v.dtype == np.float32
        if mode_list[j] == "QUATERNION":
            assert v.shape == (ch.num_frames, 4)
            err = _angle_between(v.astype(float), basis[:, j])
            # Continuous in sign: consecutive keys on the same hemisphere.
            assert (np.sum(v[1:] * v[:-1], axis=-1) >= 0.0).all()
        else:
            assert v.shape == (ch.num_frames, 3)
            err = _rotation_error(v, mode_list[j], basis[:, j])
        assert err.max() < 2e-5, (ch.skeleton.names[j], mode_list[j], err.max())


def test_joints_without_rotation_channels_stay_at_rest():
    ch = _synthetic(F=50)
    J = len(ch.skeleton)
    still = ch.skeleton.names.index("Still")
    _, rots = pose.bone_channels(ch, np.eye(3), 1.0, _random_rest(J, 2), ["XYZ"] * J)
    assert np.array_equal(rots[still][1], np.zeros((50, 3), np.float32))
    _, rots = pose.bone_channels(ch, np.eye(3), 1.0, _random_rest(J, 2), ["QUATERNION"] * J)
    assert np.array_equal(rots[still][1], np.tile(np.float32([1, 0, 0, 0]), (50, 1)))


def test_spinning_root_is_unwrapped_in_whole_turns():
    """Three turns of yaw come out as one rising curve (no 2 pi jumps), and the
    whole-turn unwrapping does not drift: the angle at the end is still exact."""
    ch = _synthetic(F=3000)
    J = len(ch.skeleton)
    rest = np.tile([1.0, 0.0, 0.0, 0.0], (J, 1))
    _, rots = pose.bone_channels(ch, np.eye(3), 1.0, rest, ["YXZ"] + ["XYZ"] * (J - 1))
    yaw = rots[0][1][:, 2].astype(float)         # file order ZXY = Blender mode YXZ, Z last applied
    assert np.abs(np.diff(yaw)).max() < 0.05
    assert np.ptp(yaw) > 5.9 * np.pi
    assert abs(yaw[-1] - yaw[0] - np.radians(1080.0)) < 1e-4


def _nearest_choice_holds(euler, mode):
    """Each frame's Euler triple is the one (of its two solutions, modulo whole turns)
    nearest the previous frame's, and frame 0 the one nearest zero."""
    e = euler.astype(float)
    order = mode[::-1]
    idx = ["XYZ".index(a) for a in order]
    ang = e[..., idx]
    alt = np.stack((ang[..., 0] + np.pi, np.pi - ang[..., 1], ang[..., 2] + np.pi), axis=-1)

    def dist(x, y):
        d = x - y
        return np.abs(d - 2 * np.pi * np.round(d / (2 * np.pi))).sum(axis=-1)

    prev = ang[:-1]
    ok = dist(ang[1:], prev) <= dist(alt[1:], prev) + 1e-4
    return ok.all() and np.abs(np.diff(ang, axis=0)).max() <= np.pi + 1e-4


@pytest.mark.parametrize("mode", ORDERS)
def test_euler_takes_the_solution_nearest_the_previous_frame(mode):
    """Rotations that swing through gimbal lock (middle angle through +-90 degrees),
    where Blender's compat conversion switches between the two Euler solutions."""
    rng = np.random.default_rng(3)
    F, G = 600, 5
    order = mode[::-1]
    t = np.linspace(0.0, 1.0, F)[:, None]
    ang = np.empty((F, G, 3))
    ang[..., 0] = 3.0 * np.sin(5.0 * t + rng.uniform(0, 6, G))
    ang[..., 1] = 1.7 * np.sin(3.0 * t + rng.uniform(0, 6, G))      # through +-pi/2
    ang[..., 2] = 6.0 * t + rng.uniform(-1, 1, G)
    ang[F // 2, 0, 1] = np.pi / 2                                     # exactly at gimbal lock
    q = quat.from_euler(ang, order).astype(np.float32)
    out = pose.euler_from_quat(q[..., 0], q[..., 1], q[..., 2], q[..., 3], mode)
    assert out.dtype == np.float32 and out.shape == (F, G, 3)
    assert _rotation_error(out, mode, q.astype(float)).max() < 2e-5
    for g in range(G):
        assert _nearest_choice_holds(out[:, g], mode)


@pytest.mark.parametrize("path", REAL_FILES, ids=[p.name for p in REAL_FILES])
def test_real_clips_match_the_quaternion_route(path):
    ch = bvh.read_channels(path, report=lambda *a: None)
    J = len(ch.skeleton)
    rot = space.axis_conversion("-Z", "Y", "Y", "Z")
    rest_q = _random_rest(J, 4)
    modes = [o or "XYZ" for o in ch.skeleton.rot_orders]
    locs, rots = pose.bone_channels(ch, rot, 1.0, rest_q, modes)
    basis, loc = _reference(ch, rot, 1.0, rest_q)
    for j, v in rots:
        assert _rotation_error(v, modes[j], basis[:, j]).max() < 2e-5
        assert _nearest_choice_holds(v, modes[j])
    for j, v in locs:
        assert np.abs(v - loc[:, j]).max() < 1e-6 * max(1.0, np.abs(loc[:, j]).max())


# ------------------------------------------------------------------------------------
# The general route: motion_channels and motion_from_channels
# ------------------------------------------------------------------------------------

MIXED_MODES = ["QUATERNION", "AXIS_ANGLE"] + ORDERS


def _blender_motion(F=300):
    ch = _synthetic(F=F, seed=5)
    rot = space.axis_conversion("-Z", "Y", "Y", "Z")
    return ch, space.transform(ch.to_motion(), rot, 0.01), rot


def _read_back(motion, rest_q, modes, locs, rots):
    """motion_from_channels fed what motion_channels wrote, laid out as read-back does."""
    F, J = motion.num_frames, len(motion.skeleton)
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (F, J, 1))
    loc = np.zeros((F, J, 3))
    has = np.zeros(J, dtype=bool)
    eulers, axis_angles = {}, {}
    for j, v in locs:
        loc[:, j] = v
        has[j] = True
    for j, v in rots:
        if modes[j] == "QUATERNION":
            quats[:, j] = v
        elif modes[j] == "AXIS_ANGLE":
            axis_angles[j] = v
        else:
            eulers[j] = (v, modes[j])
    return pose.motion_from_channels(motion.skeleton, rest_q, quats, loc, has, eulers, axis_angles)


@pytest.mark.parametrize("modes", ["QUATERNION", "AXIS_ANGLE", "MIXED"] + ORDERS)
def test_motion_channels_read_back_to_the_same_motion(modes):
    """Every rotation mode, random rest orientations: writing a Motion's channels and
    reading them back gives its rotations (up to sign) and translations to 1e-9, and
    the world positions with them."""
    ch, m, _ = _blender_motion()
    J = len(m.skeleton)
    rest_q = _random_rest(J, 6)
    mode_list = [MIXED_MODES[j % len(MIXED_MODES)] for j in range(J)] if modes == "MIXED" else [modes] * J
    before = (m.rotations.copy(), m.translations.copy(), rest_q.copy())
    locs, rots = pose.motion_channels(m, m.skeleton, rest_q, mode_list)
    assert np.array_equal(before[0], m.rotations) and np.array_equal(before[1], m.translations)
    assert np.array_equal(before[2], rest_q)
    assert [j for j, _ in locs] == [j for j in range(J) if m.skeleton.position_channels[j]]
    t, q = _read_back(m, rest_q, mode_list, locs, rots)
    assert np.abs(t - m.translations).max() < 1e-9
    assert _angle_between(q, m.rotations).max() < 1e-9
    assert np.abs(np.linalg.norm(q, axis=-1) - 1.0).max() < 1e-12
    world = m.replace(translations=t, rotations=q).world_positions()
    assert np.abs(world - m.world_positions()).max() < 1e-9


def test_motion_channels_are_continuous_and_in_range():
    """Quaternion keys keep one hemisphere, Euler keys never jump by a turn (the
    spinning root unwraps), axis-angle angles lie in [0, pi] with unit axes."""
    ch, m, _ = _blender_motion(F=1200)
    J = len(m.skeleton)
    rest_q = _random_rest(J, 7)
    for mode in ("QUATERNION", "AXIS_ANGLE", "ZXY", "XYZ"):
        _, rots = pose.motion_channels(m, m.skeleton, rest_q, [mode] * J)
        for _j, v in rots:
            assert v.dtype == np.float64 and v.shape == (m.num_frames, 4 if mode in ("QUATERNION", "AXIS_ANGLE") else 3)
            if mode == "QUATERNION":
                assert (np.sum(v[1:] * v[:-1], axis=-1) >= 0.0).all()
            elif mode == "AXIS_ANGLE":
                assert (v[:, 0] >= 0.0).all() and (v[:, 0] <= np.pi + 1e-12).all()
                assert np.abs(np.linalg.norm(v[:, 1:], axis=-1) - 1.0).max() < 1e-9
            else:
                assert _nearest_choice_holds(v, mode)


def test_motion_channels_equal_the_importers_channels():
    """The general route (float64, from a Motion) and the importer's (float32, from
    the file's channel values) give the same bone channels for the same clip."""
    ch, m, rot = _blender_motion()
    J = len(m.skeleton)
    rest_q = _random_rest(J, 8)
    modes = [MIXED_MODES[2 + j % 6] if j % 3 else "QUATERNION" for j in range(J)]
    fast_locs, fast_rots = pose.bone_channels(ch, rot, 0.01, rest_q, modes)
    locs, rots = pose.motion_channels(m, m.skeleton, rest_q, modes)
    assert [j for j, _ in locs] == [j for j, _ in fast_locs]
    for (_, a), (_, b) in zip(locs, fast_locs):
        assert np.abs(a - b).max() < 1e-6 * max(1.0, np.abs(a).max())
    for (j, a), (k, b) in zip(rots, fast_rots):
        assert j == k
        if modes[j] == "QUATERNION":
            assert _angle_between(a, b.astype(float)).max() < 2e-5
        else:
            assert _rotation_error(a, modes[j], quat.from_euler(
                b.astype(float)[..., ["XYZ".index(c) for c in modes[j][::-1]]], modes[j][::-1])).max() < 2e-5


def test_motion_channels_write_the_joints_asked_for():
    """``joints`` picks the rotations written (in that order), ``locations`` the
    locations; by default a joint whose translation leaves its rest offset gets a
    location even without position channels, and the armature's own offsets are the
    reference the locations are measured from."""
    ch, m, _ = _blender_motion(F=40)
    J = len(m.skeleton)
    rest_q = _random_rest(J, 9)
    locs, rots = pose.motion_channels(m, m.skeleton, rest_q, ["QUATERNION"] * J, joints=[5, 2], locations=[])
    assert locs == [] and [j for j, _ in rots] == [5, 2]
    _, every = pose.motion_channels(m, m.skeleton, rest_q, ["QUATERNION"] * J)
    assert np.array_equal(rots[0][1], every[5][1]) and np.array_equal(rots[1][1], every[2][1])
    moved = m.translations.copy()
    moved[:, 3] += [0.0, 0.0, 0.01]
    locs, _ = pose.motion_channels(m.replace(translations=moved), m.skeleton, rest_q, ["XYZ"] * J)
    assert [j for j, _ in locs] == sorted({3} | {j for j in range(J) if m.skeleton.position_channels[j]})
    shifted = m.skeleton.copy()
    shifted.offsets[3] += [0.0, 0.0, 0.01]
    locs, _ = pose.motion_channels(m.replace(translations=moved), shifted, rest_q, ["XYZ"] * J, locations=[3])
    assert np.abs(locs[0][1]).max() < 1e-12


def test_euler_curves_on_a_quaternion_bone_read_as_xyz():
    ch, m, _ = _blender_motion(F=20)
    J = len(m.skeleton)
    rest_q = _random_rest(J, 10)
    _, rots = pose.motion_channels(m, m.skeleton, rest_q, ["XYZ"] * J)
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (20, J, 1))
    no_loc = np.zeros(J, dtype=bool)
    as_xyz = pose.motion_from_channels(m.skeleton, rest_q, quats, np.zeros((20, J, 3)), no_loc,
                                       {j: (v, "XYZ") for j, v in rots})[1]
    for mode in ("QUATERNION", "AXIS_ANGLE"):
        got = pose.motion_from_channels(m.skeleton, rest_q, quats, np.zeros((20, J, 3)), no_loc,
                                        {j: (v, mode) for j, v in rots})[1]
        assert np.array_equal(got, as_xyz)
