"""The collision body and a hand that respects it (docs/design.md §4), on real clips.

The body's capsules (:mod:`painanim.body`) on the assimp, CMU and Bandai skeletons, the
segment distance against brute force, and the clearance of the reaching arm in
``make_it_hurt`` results.
"""

import dataclasses

import numpy as np
import pytest
from clips import read_clip as _read

from painanim import anatomy, body, quat, space

CLIPS = {"boxing": "assimp/boxing_hit_stagger_fall_getup.bvh", "cmu": "cmu/cmu_131_01_start_walk_stop.bvh",
         "bandai": "bandai/bandai_d2_walk_normal.bvh"}


def _per_170cm(motion):
    """Centimetres on a 1.7 m body per unit of the motion."""
    return 170.0 / anatomy.figure_height(motion)


# -- the body ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CLIPS)
def test_body_is_sized_to_a_real_body(name):
    m = _read(CLIPS[name])
    b = body.body_model(m)
    k = _per_170cm(m)
    r = {n: c.radius * k for n, c in b.capsules.items()}
    assert set(b.names()) == set(body.VOLUMES) | set(body.limb_names("right")) | set(body.limb_names("left"))
    assert r["head"] == pytest.approx(anatomy.head_radius(m) * k)
    assert 8.0 < r["head"] < 11.0
    assert 4.5 < r["neck"] < 7.0
    assert 5.0 <= r["chest"] == r["abdomen"] <= 12.0
    for s in "rl":
        assert 3.5 < r[f"upper_arm_{s}"] < 5.5 and 2.5 < r[f"forearm_{s}"] < 4.5
        assert 0.8 < r[f"hand_{s}"] < 2.0 and 0.5 < r[f"fingers_{s}"] < 1.2
    # The head is the hand's: its surface passes through the default impact point.
    world = m.forward_kinematics()
    a, _, rad = b.segments(world, ("head",))
    head = anatomy.role_index(m.skeleton, "head")
    point = world[0][:, head] + quat.rotate(world[1][:, head], anatomy.default_impact_point(m, head))
    np.testing.assert_allclose(np.linalg.norm(point - a[:, 0], axis=-1), rad[0], rtol=1e-9)


@pytest.mark.parametrize("name", CLIPS)
def test_the_source_arms_stay_out_of_head_neck_and_trunk(name):
    # Captured people do not put their arms through themselves: a walk's and the boxer's
    # arms (all four capsules of each) keep outside every body volume, or nearly (a
    # capsule is a rough body: at most 2 cm in on a 1.7 m body).
    m = _read(CLIPS[name])
    c = body.clearance(m)
    assert c.shape == (m.num_frames, 8, len(body.VOLUMES))
    assert c.min() * _per_170cm(m) > -2.0


def test_clearance_is_the_same_in_blender_space():
    m = _read(CLIPS["boxing"]).frames(1900, 2300)
    c_file = body.clearance(m) * _per_170cm(m)
    b = space.to_blender(m)
    np.testing.assert_allclose(body.clearance(b) * _per_170cm(b), c_file, atol=1e-6)


def test_clearance_sees_an_arm_through_the_head():
    m = _read(CLIPS["boxing"]).frames(2000, 2010)
    b = body.body_model(m)
    world = m.forward_kinematics()
    centre, _, (r_head,) = b.segments(world, ("head",))
    fa, fb, (r_fore,) = b.segments(world, ("forearm_r",))
    # The head's centre to the forearm's axis, against brute force.
    s = np.linspace(0.0, 1.0, 2001)
    pts = fa[:, 0, None] + s[None, :, None] * (fb[:, 0] - fa[:, 0])[:, None]
    brute = np.linalg.norm(pts - centre[:, 0, None], axis=-1).min(axis=1)
    got = body.segment_distance(fa[:, 0], fb[:, 0], centre[:, 0], centre[:, 0])
    np.testing.assert_allclose(got, brute, atol=1e-3 * np.ptp(pts))
    c = body.clearance(m, ("forearm_r",), ("head",), body=b, world=world)[:, 0, 0]
    np.testing.assert_allclose(c, got - r_fore - r_head, rtol=1e-12)
    assert np.all(c > 0.0)
    # A head moved onto the middle of the forearm: they overlap by both radii.
    elbow, hand = anatomy.arm_joints(m.skeleton, "right")[1:]
    head = dataclasses.replace(b.capsules["head"], joint_a=elbow, joint_b=elbow,
                               point_a=0.5 * m.skeleton.offsets[hand], point_b=0.5 * m.skeleton.offsets[hand])
    through = body.Body({**b.capsules, "head": head}, b.height)
    c = body.clearance(m, ("forearm_r",), ("head",), body=through, world=world)[:, 0, 0]
    np.testing.assert_allclose(c, -(r_fore + r_head), atol=1e-9 * b.height)


def test_segment_distance_against_brute_force():
    rng = np.random.default_rng(5)
    p0, p1, q0, q1 = (rng.normal(size=(200, 3)) for _ in range(4))
    q1[:50] = q0[:50]                  # points
    p1[50:100] = p0[50:100] + 1e-14    # nearly points
    q1[100:150] = q0[100:150] + 2.0 * (p1[100:150] - p0[100:150])  # parallel
    s = np.linspace(0.0, 1.0, 201)
    a = p0[:, None] + s[None, :, None] * (p1 - p0)[:, None]
    b = q0[:, None] + s[None, :, None] * (q1 - q0)[:, None]
    brute = np.linalg.norm(a[:, :, None] - b[:, None], axis=-1).min(axis=(1, 2))
    got = body.segment_distance(p0, p1, q0, q1)
    assert np.all(got <= brute + 1e-12)
    np.testing.assert_allclose(got, brute, atol=2e-2)


def test_clearance_refuses_an_unknown_capsule_and_skips_itself():
    m = _read(CLIPS["cmu"]).frames(0, 5)
    with pytest.raises(ValueError, match="no capsule 'tail'"):
        body.clearance(m, ("tail",))
    c = body.clearance(m, ("head", "forearm_l"), ("head",))
    assert np.all(np.isinf(c[:, 0, 0])) and np.all(np.isfinite(c[:, 1, 0]))
    with pytest.raises(ValueError, match="side"):
        body.limb_names("middle")
