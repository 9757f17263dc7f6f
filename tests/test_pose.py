"""painanim.pose: BVH channel values straight to pose-bone channels (the importer's path).

Checked against the float64 quaternion route the rest of the core uses (Channels ->
Motion -> to_blender -> B^-1 q B per bone) on synthetic files with every rotation
order, missing channels, position channels on a child, a spinning root and random rest
orientations, and on every real clip; plus the Euler continuity rules on their own.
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
