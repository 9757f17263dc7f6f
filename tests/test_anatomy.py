"""Body knowledge (docs/design.md §2, §4): heights, head radius, facing, the figure's
types, on the Bandai, CMU and assimp skeletons."""

import numpy as np
import pytest
from clips import read_clip as _read

from painanim import anatomy, blend, motiongraph

CLIPS = {"bandai": "bandai/bandai_d2_walk_normal.bvh", "cmu": "cmu/cmu_131_01_start_walk_stop.bvh",
         "boxing": "assimp/boxing_hit_stagger_fall_getup.bvh", "lafan": "lafan1/fallAndGetUp3_subject1.bvh"}


@pytest.mark.parametrize("name", CLIPS)
def test_heights_agree_on_a_moving_figure(name):
    m = _read(CLIPS[name])
    assert m.figure_height() == anatomy.figure_height(m) == anatomy.body_height(m.skeleton)
    assert anatomy.body_joints(m) == motiongraph.body_joints(m)


def test_a_folded_rest_pose_gives_the_head_of_its_standing_height():
    """LaFAN1's rest lies folded (1.21 m across): the head is sized from the 1.75 m the
    bones stand, as the figure is, not from the folded extent."""
    sk = _read(CLIPS["lafan"]).skeleton
    assert 165.0 < anatomy.body_height(sk) < 185.0
    assert anatomy.head_radius(sk) == pytest.approx(anatomy.HEAD_RADIUS_OF_HEIGHT * anatomy.body_height(sk))


def test_remembered_heights_follow_the_rest_pose_and_forget_with_the_rig_maps(tmp_path):
    """The heights are remembered per rest pose: a skeleton scaled in place measures anew,
    and reading a user's rig-map folder forgets what was remembered."""
    from painanim import roles

    m = _read(CLIPS["cmu"])
    before = anatomy.body_height(m.skeleton)
    sk = m.skeleton.copy()
    sk.offsets *= 2.0
    sk.end_sites *= 2.0
    assert anatomy.body_height(sk) == pytest.approx(2.0 * before)
    assert anatomy.figure_height(m.replace(skeleton=sk)) == pytest.approx(2.0 * before)
    roles.add_rigmap_dir(tmp_path)
    assert roles._DERIVED == {}
    assert anatomy.body_height(m.skeleton) == before


def test_heights_differ_where_the_root_motion_joint_is_not_the_body():
    # Bandai's still joint_Root above the Hips, moved 5 m from them in the rest pose: a
    # walk's root motion is the Hips, so both heights leave joint_Root out; on one frame
    # nothing moves, the root-motion joint is joint_Root and the figure includes it.
    m = _read(CLIPS["bandai"])
    hips = m.hips_index()
    assert hips != 0 and m.skeleton.parents[hips] == 0
    sk = m.skeleton.copy()
    sk.offsets[hips] = sk.offsets[hips] + np.array([500.0, 0.0, 0.0])
    far = m.replace(skeleton=sk)
    body = anatomy.body_height(sk)
    assert body == pytest.approx(anatomy.body_height(m.skeleton), rel=1e-12)  # a rigid shift
    assert anatomy.figure_height(far) == body
    still = far.frames(0, 1)
    assert still.hips_index() == 0
    assert anatomy.figure_height(still) > body + 400.0
    assert anatomy.body_height(still.skeleton) == body


@pytest.mark.parametrize("name", CLIPS)
def test_head_radius_is_5_5_percent_of_the_body_or_half_the_head_end_site(name):
    m = _read(CLIPS[name])
    sk = m.skeleton
    end = sk.end_sites[anatomy.role_index(sk, "head")]
    share = anatomy.HEAD_RADIUS_OF_HEIGHT * anatomy.body_height(sk)
    assert anatomy.HEAD_RADIUS_OF_HEIGHT == 0.055
    assert anatomy.head_radius(sk) == max(share, 0.5 * float(np.linalg.norm(end)))
    assert anatomy.head_radius(m) == anatomy.head_radius(sk)
    # about 9.4 cm on a 1.7 m figure: the bare share, on these rigs whose head End Site is short
    assert anatomy.head_radius(sk) == share


def test_facing_and_heading_are_one_definition():
    m = _read(CLIPS["cmu"])
    assert blend.facing is anatomy.facing and blend.heading is anatomy.heading
    fwd = anatomy.facing(m)
    e1, e2, up = anatomy.ground_basis(m)
    np.testing.assert_allclose(np.linalg.norm(fwd, axis=1), 1.0)
    np.testing.assert_allclose(fwd @ up, 0.0, atol=1e-12)
    np.testing.assert_array_equal(anatomy.heading(m), np.arctan2(fwd @ e2, fwd @ e1))


def test_figures_are_motions_or_skeletons():
    m = _read(CLIPS["boxing"])
    with pytest.raises(TypeError, match="Motion or a Skeleton"):
        anatomy.default_impact_point({"skeleton": m.skeleton})
    with pytest.raises(TypeError, match="Motion or a Skeleton"):
        anatomy.palm_point(m.rotations)
    # A Motion measures the body on its frames, a Skeleton on its rest pose.
    assert not np.array_equal(anatomy.palm_point(m), anatomy.palm_point(m.skeleton))


def test_pelvis_heading_is_a_measure_of_its_own():
    from painanim.motiongraph import distance

    m = _read(CLIPS["cmu"])
    pos, rot = m.forward_kinematics()
    d = np.unwrap(anatomy.heading(m, world=(pos, rot))) - np.unwrap(anatomy.pelvis_heading(m, rot))
    d = (d - np.median(d) + np.pi) % (2.0 * np.pi) - np.pi
    # Not the thighs' heading plus a constant: neither can stand in for the other.
    assert 5.0 < np.degrees(np.abs(d).max()) < 20.0
    assert distance.pelvis_heading is anatomy.pelvis_heading and distance.body_joints is anatomy.body_joints
