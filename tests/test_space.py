"""painanim.space: the explicit conversion from file space to Blender space.

The axis mapping is checked against matrices written out here (Blender's importer
defaults, axis_forward="-Z", axis_up="Y": file X stays X, file -Z becomes +Y, file +Y
becomes +Z), on a synthetic figure and on every real clip.
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import MOCAP, SAMPLES
from clips import read_clip as real

from painanim import quat, space
from painanim.motion import Motion, Skeleton

REAL_FILES = sorted(MOCAP.glob("*/*.bvh")) + sorted(SAMPLES.glob("*.bvh"))

# file (x, y, z) -> Blender (x, -z, y)
R_DEFAULT = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])

def stick(F=4):
    """Root at the origin, one joint 10 up (+Y), one 10 towards -Z, rotating root."""
    skel = Skeleton(["Root", "Up", "Back"], [-1, 0, 0], [[0, 0, 0], [0, 10, 0], [0, 0, -10]],
                    end_sites=[[np.nan] * 3, [0, 5, 0], [np.nan] * 3])
    t = np.broadcast_to(skel.offsets, (F, 3, 3)).copy()
    t[:, 0] = [[1, 2, 3]] * F
    r = np.tile([1.0, 0, 0, 0], (F, 3, 1))
    r[:, 0] = quat.from_axis_angle([0, 1, 0], np.linspace(0, 1, F))
    return Motion(skel, t, r, fps=30)


def test_default_axes_map_file_up_to_z_and_file_minus_z_to_y():
    m = stick()
    b = space.to_blender(m, scale=1.0)
    p = b.world_positions()
    # Frame 0 has an identity root rotation: Up is +Y in the file, +Z in Blender.
    assert np.allclose(p[0, 1] - p[0, 0], [0, 0, 10], atol=1e-14)
    assert np.allclose(p[0, 2] - p[0, 0], [0, 10, 0], atol=1e-14)
    assert np.allclose(p[0, 0], [1, -3, 2], atol=1e-14)
    assert np.allclose(b.end_site_positions()[0, 1], p[0, 1] + [0, 0, 5], atol=1e-14)
    assert np.allclose(space.axis_conversion(), R_DEFAULT, atol=0)
    assert (b.up, b.unit, b.up_index, b.ground_axes) == ("Z", "m", 2, (0, 1))
    assert b.forward == "-Y"  # a BVH figure faces +Z; Blender characters face -Y
    assert (m.up, m.unit, m.up_index, m.ground_axes) == ("Y", "file", 1, (0, 2))


def test_axis_options_give_the_matching_rotation():
    assert np.allclose(space.axis_conversion("Y", "Z"), np.eye(3), atol=0)
    # Facing +Z in the file: +Z -> +Y, +Y -> +Z, so X flips to keep the hand.
    assert np.allclose(space.axis_conversion("Z", "Y"), [[-1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=0)
    vec = {"X": [1, 0, 0], "-X": [-1, 0, 0], "Y": [0, 1, 0], "-Y": [0, -1, 0], "Z": [0, 0, 1], "-Z": [0, 0, -1]}
    for fwd, up in [("-Z", "Y"), ("X", "Z"), ("-Y", "-X"), ("Z", "-Y")]:
        R = space.axis_conversion(fwd, up)
        assert np.allclose(R @ R.T, np.eye(3)) and abs(np.linalg.det(R) - 1) < 1e-15
        assert np.allclose(R @ vec[fwd], [0, 1, 0]) and np.allclose(R @ vec[up], [0, 0, 1])
    m = stick()
    b = space.to_blender(m, scale=2.0, axis_forward="Y", axis_up="Z")
    assert np.allclose(b.world_positions(), 2.0 * m.world_positions(), atol=1e-13)
    assert b.up == "Z" and b.unit == "m"
    with pytest.raises(ValueError):
        space.axis_conversion("Y", "Y")
    with pytest.raises(ValueError):
        space.axis_conversion("W", "Z")


def test_explicit_scale_is_respected_and_input_unchanged():
    m = real(MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh")
    t0, r0, o0 = m.translations.copy(), m.rotations.copy(), m.skeleton.offsets.copy()
    for s in (0.01, 1.0, 0.0254):
        b = space.to_blender(m, scale=s)
        assert np.abs(b.skeleton.offsets - s * m.skeleton.offsets @ R_DEFAULT.T).max() < 1e-12
        assert abs(b.figure_height() - s * m.figure_height()) < 1e-9
    assert np.array_equal(m.translations, t0) and np.array_equal(m.rotations, r0)
    assert np.array_equal(m.skeleton.offsets, o0)
    assert (m.up, m.unit) == ("Y", "file")


# Unit guesses the files' own numbers call for (tests/data/*/SOURCES.md: cm for boxing,
# Bandai and LaFAN1, CMU/cgspeed units of inches / 0.45 for CMU).
EXPECTED_UNIT = {"assimp": "cm", "bandai": "cm", "cmu": "cmu", "lafan1": "cm"}


@pytest.mark.parametrize("path", sorted(MOCAP.glob("*/*.bvh")), ids=lambda p: p.stem)
def test_guess_scale_and_heights_in_metres(path):
    m = real(path)
    scale, unit = space.guess_scale(m)
    assert unit == EXPECTED_UNIT[path.parent.name]
    assert scale == dict(space.KNOWN_UNITS)[unit]
    b = space.to_blender(m)  # scale="auto"
    assert abs(b.figure_height() - scale * m.figure_height()) < 1e-9
    # Standing height on the first frame, along Blender's Z: a grown-up human.
    p, g = b.forward_kinematics()
    e = b.end_site_positions((p, g))
    z = np.concatenate((p[0, :, 2], e[0, ~np.isnan(e[0, :, 2]), 2]))
    assert 1.2 < z.max() - z.min() < 2.0, z.max() - z.min()
    assert 1.2 < b.figure_height() < 2.0, b.figure_height()
    # Upright along Z: the head is well above the root-motion joint.
    head = [i for i, n in enumerate(m.skeleton.names) if n.lower() == "head"][0]
    assert p[0, head, 2] - p[0, b.hips_index(), 2] > 0.3
    # Feet near the floor (these captures stand on z ~ 0).
    assert abs(z.min()) < 0.1
    # A motion already in metres is not scaled again.
    assert space.guess_scale(b) == (1.0, "m")


def test_guess_scale_falls_back_to_a_typical_height():
    m = stick()  # 15 units tall: only decimetres make that a human height (1.5 m)
    assert space.guess_scale(m) == (0.1, "dm")
    tiny = space.transform(m, np.eye(3), 1e-4)  # 1.5 mm in "file" units
    s, unit = space.guess_scale(tiny)
    assert unit == "guessed" and abs(s * tiny.figure_height() - space.TYPICAL_HEIGHT_M) < 1e-12


@pytest.mark.parametrize("path", REAL_FILES, ids=lambda p: p.stem)
def test_world_positions_after_conversion_are_scale_times_R_times_before(path):
    m = real(path)
    scale, _ = space.guess_scale(m)
    b = space.to_blender(m)
    p0, g0 = m.forward_kinematics()
    p1, g1 = b.forward_kinematics()
    expect = scale * p0 @ R_DEFAULT.T
    assert np.abs(p1 - expect).max() < 1e-12 * max(1.0, np.abs(expect).max())
    # World rotations turn with the frame: G' = R G R^T.
    M0, M1 = quat.to_matrix(g0), quat.to_matrix(g1)
    assert np.abs(M1 - R_DEFAULT @ M0 @ R_DEFAULT.T).max() < 1e-12
    e0 = m.end_site_positions((p0, g0))
    e1 = b.end_site_positions((p1, g1))
    ok = ~np.isnan(e0)
    assert np.abs(e1[ok] - (scale * e0 @ R_DEFAULT.T)[ok]).max() < 1e-10
    assert b.num_frames == m.num_frames and b.fps == m.fps and b.skeleton.names == m.skeleton.names
    assert b.skeleton.rot_orders == m.skeleton.rot_orders


def test_transform_with_any_rotation():
    m = stick()
    R = quat.to_matrix(quat.normalize([0.3, -0.5, 0.2, 0.7]))
    t = space.transform(m, R, 3.0)
    assert np.abs(t.world_positions() - 3.0 * m.world_positions() @ R.T).max() < 1e-12
    assert t.unit == m.unit  # unit labels only change when asked
    assert space.transform(m, R, 1.0, up="Z", unit="m").up == "Z"
