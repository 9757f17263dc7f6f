"""painanim.resample: frame-rate conversion of a Motion.

The reference interpolation is written here: translations by lerp, rotations by the
axis-angle of ``q0^-1 q1`` on the shorter arc, scaled by the weight (not quat.slerp).
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import MOCAP
from clips import read_clip as real

from painanim import quat, resample
from painanim.motion import Motion, Skeleton

CMU = MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh"
BOXING = MOCAP / "assimp" / "boxing_hit_stagger_fall_getup.bvh"
BANDAI = MOCAP / "bandai" / "bandai_d2_walk_normal.bvh"

def synthetic(F=97, fps=120.0):
    """A smooth 3-joint motion with root translation."""
    skel = Skeleton(["Root", "Spine", "Head"], [-1, 0, 1], [[0, 90, 0], [0, 10, 0], [0, 20, 0]])
    t = np.broadcast_to(skel.offsets, (F, 3, 3)).copy()
    s = np.arange(F) / fps
    t[:, 0] += np.stack((100 * s, 5 * np.sin(7 * s), 50 * s * s), -1)
    ang = np.stack([np.stack((np.sin(3 * s + j), np.cos(2 * s * (j + 1)), s * (j - 1)), -1) for j in range(3)], 1)
    r = quat.from_euler(ang, "ZXY")
    return Motion(skel, t, r, fps=fps, name="synth")


def reference_rotation(q0, q1, w):
    """q0 * exp(w * log(q0^-1 q1)) on the shorter arc, via axis-angle."""
    d = quat.mul(quat.conjugate(q0), q1)
    d = np.where(d[..., :1] < 0, -d, d)  # shorter arc
    ang = 2 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), d[..., 0])
    axis = d[..., 1:]
    return quat.mul(q0, quat.from_axis_angle(axis, w * ang))


def assert_same_rotations(a, b, tol):
    assert np.abs(1.0 - np.abs(np.sum(a * b, axis=-1))).max() < tol


def test_120_to_30_keeps_every_4th_frame_exactly():
    m = synthetic(F=97, fps=120.0)
    t0, r0 = m.translations.copy(), m.rotations.copy()
    r = resample.resample(m, 30)
    assert r.fps == 30.0 and r.num_frames == 25  # frames 0, 4, ..., 96
    assert np.array_equal(r.translations, m.translations[::4])
    assert np.array_equal(r.rotations, m.rotations[::4])
    assert np.array_equal(m.translations, t0) and np.array_equal(m.rotations, r0)
    assert m.fps == 120.0 and m.num_frames == 97


def test_120_to_30_on_the_real_cmu_walk():
    # The file says Frame Time 0.0083333; read as 120 fps, so 120 -> 30 is an exact 4:1.
    m = real(CMU)
    assert m.fps == 120.0
    r = resample.resample(m, 30.0)
    assert r.num_frames == 249  # 994 frames: 0, 4, ..., 992
    assert np.array_equal(r.translations, m.translations[::4])
    assert np.array_equal(r.rotations, m.rotations[::4])
    assert np.array_equal(r.world_positions(), m.world_positions()[::4])
    assert r.skeleton.names == m.skeleton.names and (r.up, r.unit) == (m.up, m.unit)


def test_same_rate_keeps_every_frame_and_copies():
    m = real(BANDAI)
    assert m.fps == 30.0  # Frame Time 0.0333333
    r = resample.resample(m, 30)
    assert r.num_frames == m.num_frames == 273  # used to lose the last frame at 30.00003 fps
    assert np.array_equal(r.rotations, m.rotations) and np.array_equal(r.translations, m.translations)
    assert r.rotations is not m.rotations and r.translations is not m.translations
    r.rotations[:] = 0
    assert not np.all(m.rotations == 0)


def test_100_to_24_frame_count_and_interpolation():
    m = real(BOXING)
    assert m.fps == 100.0 and m.num_frames == 3070
    t0, r0 = m.translations.copy(), m.rotations.copy()
    r = resample.resample(m, 24)
    # 30.69 s of motion: samples at 0, 1/24, ... up to 736/24 = 30.667 s.
    assert r.num_frames == int(np.floor(3069 * 24 / 100)) + 1 == 737
    assert r.fps == 24.0
    times = np.arange(737) * 100.0 / 24.0
    assert times[-1] <= 3069
    i0 = np.floor(times).astype(int)
    i1 = np.minimum(i0 + 1, 3069)
    w = times - i0
    assert np.sum(w > 0.1) > 500  # mostly real interpolation, not frame picking
    lerp = m.translations[i0] * (1 - w)[:, None, None] + m.translations[i1] * w[:, None, None]
    assert np.abs(r.translations - lerp).max() < 1e-9
    ref = reference_rotation(m.rotations[i0], m.rotations[i1], w[:, None])
    assert_same_rotations(r.rotations, ref, 1e-12)
    # Frame 6 of the new clip is 25 source frames in: a source frame.
    assert np.abs(r.translations[6] - m.translations[25]).max() < 1e-9
    # An interpolated frame differs from both neighbours (unless they are equal).
    k = int(np.argmax((w > 0.4) & (w < 0.6)))
    moving = np.linalg.norm(m.translations[i1[k], 0] - m.translations[i0[k], 0]) > 1e-3
    assert moving
    assert not np.allclose(r.translations[k, 0], m.translations[i0[k], 0])
    assert not np.allclose(r.translations[k, 0], m.translations[i1[k], 0])
    assert np.array_equal(m.translations, t0) and np.array_equal(m.rotations, r0)


def test_upsampling_puts_midpoints_between_frames():
    m = synthetic(F=31, fps=30.0)
    r = resample.resample(m, 60)
    assert r.num_frames == 61
    assert np.array_equal(r.rotations[::2], m.rotations) and np.array_equal(r.translations[::2], m.translations)
    mid = reference_rotation(m.rotations[:-1], m.rotations[1:], 0.5)
    assert_same_rotations(r.rotations[1::2], mid, 1e-13)
    assert np.abs(r.translations[1::2] - 0.5 * (m.translations[:-1] + m.translations[1:])).max() < 1e-12


def test_rotations_take_the_shorter_arc_across_sign_flips():
    # Stored quaternions may flip sign frame to frame (q and -q are one rotation);
    # the interpolation must not swing the long way round.
    m = synthetic(F=9, fps=10.0)
    flipped = m.rotations.copy()
    flipped[1::2] *= -1
    mf = m.replace(rotations=flipped)
    a, b = resample.resample(m, 25), resample.resample(mf, 25)
    assert_same_rotations(a.rotations, b.rotations, 1e-13)
    step = quat.angle(quat.mul(quat.conjugate(b.rotations[:-1]), b.rotations[1:]))
    assert step.max() < 0.5  # the source turns < 1 rad per frame; no 2*pi swings


def test_resample_output_is_unit_and_a_new_motion():
    m = synthetic()
    r = resample.resample(m, 50)
    assert np.abs(np.linalg.norm(r.rotations, axis=-1) - 1).max() < 1e-14
    assert r is not m and r.skeleton.names == m.skeleton.names and r.name == m.name


@pytest.mark.parametrize("fps", [0, -24, float("nan")])
def test_bad_rate_raises(fps):
    with pytest.raises(ValueError):
        resample.resample(synthetic(F=5), fps)


def test_sample_at_fractional_times_clamps_to_the_clip():
    m = synthetic(F=10, fps=10.0)
    s = resample.sample(m, [-3.0, 0.0, 2.5, 9.0, 42.0])
    assert s.num_frames == 5 and s.fps == m.fps
    assert np.array_equal(s.translations[[0, 1]], m.translations[[0, 0]])
    assert np.array_equal(s.translations[[3, 4]], m.translations[[9, 9]])
    assert np.abs(s.translations[2] - 0.5 * (m.translations[2] + m.translations[3])).max() < 1e-12
