"""The hand to the impact point (paper §7, docs/design.md §4): two-bone IK, reach profile,
impact target, palm contact, on the Bandai, CMU and assimp skeletons."""

import numpy as np
import pytest
from clips import read_clip as _read

from painanim import anatomy, ik, quat, reach, roles, space


@pytest.fixture(scope="module")
def clips():
    boxing = _read("assimp/boxing_hit_stagger_fall_getup.bvh")
    return {
        "bandai": _read("bandai/bandai_d2_walk_normal.bvh"),
        "cmu": _read("cmu/cmu_131_01_start_walk_stop.bvh"),
        # hit at 20 s, stagger, fall at 23.5 s, seated from 24.5 s
        "boxing": boxing.frames(1900, 2700),
    }


def _cm(motion):
    """One centimetre in the motion's units (1.0 for a cm file, 1/5.644 for CMU)."""
    metres_per_unit, _ = space.guess_scale(motion)
    return 0.01 / metres_per_unit


def _steps(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=-1)


def _perp(v, axis):
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return v - np.sum(v * axis, -1, keepdims=True) * axis


# -- soft reach and two-bone IK on synthetic chains -------------------------------------------------

def test_soft_reach_is_smooth_and_never_full():
    d = np.linspace(0.0, 30.0, 30001)
    out = ik.soft_reach(d, 10.0, 9.0)
    np.testing.assert_array_equal(out[d <= 9.0], d[d <= 9.0])
    assert np.all(out < 10.0) and np.all(np.diff(out) >= 0.0)
    slope = np.diff(out) / np.diff(d)
    assert np.abs(np.diff(slope)).max() < 1e-2  # no kink at the start of the soft zone
    assert 10.0 - ik.soft_reach(10.0, 10.0, 9.0) == pytest.approx(np.exp(-1.0))
    np.testing.assert_array_equal(ik.soft_reach(d, 10.0, 10.0), np.minimum(d, 10.0))


def _random_chains(n, seed=3):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3))
    l1 = rng.uniform(0.5, 2.0, n)
    l2 = rng.uniform(0.5, 2.0, n)
    d1 = rng.normal(size=(n, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = rng.normal(size=(n, 3))
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    b = a + l1[:, None] * d1
    c = b + l2[:, None] * d2
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    lo, hi = np.abs(l1 - l2) + 0.05, 0.95 * (l1 + l2)
    t = a + rng.uniform(lo, hi)[:, None] * direction
    return a, b, c, t, l1, l2


def test_two_bone_ik_reaches_keeps_lengths_and_the_pole_plane():
    a, b, c, t, l1, l2 = _random_chains(2000)
    sol = ik.two_bone_ik(a, b, c, t)
    np.testing.assert_allclose(sol.end, t, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(sol.mid - a, axis=1), l1, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(sol.end - sol.mid, axis=1), l2, atol=1e-9)
    # the rotations do what the positions say
    np.testing.assert_allclose(a + quat.rotate(sol.q_root, b - a), sol.mid, atol=1e-9)
    lower = quat.rotate(quat.mul(sol.q_root, sol.q_mid), c - b)
    np.testing.assert_allclose(sol.mid + lower, sol.end, atol=1e-9)
    # the elbow lies in the plane through root, target and the source elbow, on its side
    axis = t - a
    normal = np.cross(axis, b - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(np.sum((sol.mid - a) * normal, axis=1)).max() < 1e-9
    assert np.all(np.sum(_perp(sol.mid - a, axis) * _perp(b - a, axis), axis=1) > 0.0)
    assert np.all(sol.reachable)


def test_two_bone_ik_gives_the_source_back():
    a, b, c, _, _, _ = _random_chains(500, seed=5)
    # sources no straighter than the soft zone's latest start
    keep = np.linalg.norm(c - a, axis=1) < (1 - ik.DEFAULT_SOFTNESS / 4) * (
        np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - b, axis=1))
    sol = ik.two_bone_ik(a[keep], b[keep], c[keep], c[keep])
    assert quat.angle(sol.q_root).max() < 1e-6 and quat.angle(sol.q_mid).max() < 1e-6


def test_out_of_reach_target_straightens_without_snap_or_hyperextension():
    F = 400
    a = np.zeros((F, 3))
    b = np.array([0.0, -1.0, 0.0]) + np.zeros((F, 3))
    c = b + np.array([0.0, -0.5, 0.6])
    full = 1.0 + np.hypot(0.5, 0.6)
    path = np.linspace(0.4, 2.0, F) * full  # from well inside to twice the reach
    t = np.stack((0.3 * np.ones(F), -0.2 * np.ones(F), np.ones(F)), axis=1)
    t = path[:, None] * t / np.linalg.norm(t, axis=1, keepdims=True)
    soft = ik.two_bone_ik(a, b, c, t)
    hard = ik.two_bone_ik(a, b, c, t, softness=0.0)
    reach = np.linalg.norm(soft.end - a, axis=1)
    assert np.all(reach < full) and np.all(np.diff(reach) > -1e-12)
    assert np.all(np.linalg.norm(hard.end - a, axis=1) <= full + 1e-12)
    # far beyond reach the arm is straight: elbow angle within a degree of 180
    far = path > 1.3 * full
    inner = np.degrees(np.arccos(np.sum(_unit(a - soft.mid) * _unit(soft.end - soft.mid), axis=1)))
    assert inner[far].min() > 179.0 and inner.max() < 180.0
    # inside the reach it is exact up to softness * reach / e
    inside = path <= full
    err = np.linalg.norm(soft.end - t, axis=1)
    assert err[inside].max() <= ik.DEFAULT_SOFTNESS * full / np.e + 1e-12
    # no snap: the elbow never moves more per frame than a small multiple of the target
    ratio_soft = _steps(soft.mid).max() / _steps(t).max()
    ratio_hard = _steps(hard.mid).max() / _steps(t).max()
    print(f"out of reach: elbow step / target step, soft {ratio_soft:.2f}, hard clamp {ratio_hard:.2f}")
    assert ratio_soft < 3.0 and ratio_soft < 0.6 * ratio_hard


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# -- reach profile ---------------------------------------------------------------------------------

def test_reach_profile():
    p = reach.reach_profile(100, 10, 20, 60, 15, curve="sine")
    assert p.reach == (10, 30) and p.hold == (30, 60) and p.release == (60, 75)
    w = p.weight
    assert np.all(w[:11] == 0.0) and np.all(w[29:60] == 1.0) and np.all(w[74:] == 0.0)
    assert np.all(np.diff(w[10:30]) > 0.0) and np.all(np.diff(w[60:75]) < 0.0)
    assert p.bump[10] == 0.0 and p.bump[29] == 0.0 and p.bump[19] == pytest.approx(np.sin(np.pi * 9 / 19))
    assert p.bump[60] == 0.0 and p.bump[74] == 0.0 and p.bump[67] == pytest.approx(1.0)
    assert np.all(p.bump[30:60] == 0.0) and np.all(p.bump[:10] == 0.0) and np.all(p.bump[75:] == 0.0)
    never = reach.reach_profile(50, 5, 10)
    assert never.hold == (15, 50) and never.release == (50, 50) and np.all(never.weight[14:] == 1.0)
    cut = reach.reach_profile(20, 5, 1, 10, 1)
    assert cut.weight[4] == 0.0 and np.all(cut.weight[5:10] == 1.0) and cut.weight[10] == 0.0
    for bad in ((100, 90, 20), (100, -1, 10), (100, 10, 20, 20), (100, 10, 20, 90, 20), (100, 10, 0)):
        with pytest.raises(ValueError):
            reach.reach_profile(*bad)


# -- rest frame, head target, palm ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["bandai", "cmu", "boxing"])
def test_impact_target_is_behind_the_head_and_follows_it(clips, name):
    m = clips[name]
    head = roles.detect(m.skeleton).index("head", m.skeleton)
    point = anatomy.default_impact_point(m)
    r = anatomy.head_radius(m.skeleton)
    assert 0.04 * m.figure_height() < r < 0.08 * m.figure_height()
    assert np.linalg.norm(point) == pytest.approx(np.sqrt(2.0) * r)
    pos, rot = m.forward_kinematics()
    target = reach.impact_target(m, "head", point)
    rel = target - pos[:, head]
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), np.linalg.norm(point), rtol=1e-12)
    np.testing.assert_allclose(quat.rotate(quat.conjugate(rot[:, head]), rel), np.broadcast_to(point, rel.shape),
                               atol=1e-9)
    # Behind the head and above the head joint while the character is up (the boxer is
    # standing until the fall at about 23.5 s, frame 450 of this slice).  Heads turn and
    # nod, so: on nearly every frame, and by about r_head on the median frame.
    upright = slice(0, 400) if name == "boxing" else slice(None)
    back = -np.sum(rel[upright] * anatomy.facing(m)[upright], axis=1)
    above = rel[upright, m.up_index]
    print(f"{name}: r_head {r:.2f}; rear point behind the head by {np.median(back) / r:.2f} r_head (median), "
          f"behind on {np.mean(back > 0):.0%} of upright frames, above the head joint on {np.mean(above > 0):.0%}")
    assert np.mean(back > 0.0) > 0.9 and np.median(back) > 0.7 * r
    assert np.mean(above > 0.0) > 0.85 and np.median(above) > 0.5 * r
    # A Bandai rest pose is not a pose: its axes put the point elsewhere.
    if name == "bandai":
        rest_point = anatomy.default_impact_point(m.skeleton)
        rest_back = -np.sum((quat.rotate(rot[:, head], rest_point)) * anatomy.facing(m), axis=1)
        assert np.median(rest_back) < 0.7 * r


@pytest.mark.parametrize("name", ["bandai", "cmu", "boxing"])
def test_palm_point_is_on_the_palm(clips, name):
    m = clips[name]
    pos, rot = m.forward_kinematics()
    fwd = anatomy.facing(m)
    up = m.up_vector
    left = np.cross(up, fwd)
    walking = slice(0, 400) if name == "boxing" else slice(None)
    for side in ("right", "left"):
        u, f, h = anatomy.arm_joints(m.skeleton, side)
        tip, normal = anatomy.hand_frame(m, side)
        np.testing.assert_allclose(anatomy.palm_point(m, side), 0.5 * tip + 0.1 * np.linalg.norm(tip) * normal)
        assert abs(tip @ normal) < 1e-9 and np.linalg.norm(normal) == pytest.approx(1.0)
        forearm = pos[:, h] - pos[:, f]
        fl = np.linalg.norm(forearm, axis=1)
        assert 0.4 * fl[0] <= np.linalg.norm(tip) <= 1.0 * fl[0]
        # the hand continues the forearm (wrists bend: the CMU performer's right wrist
        # flexes past 90 degrees at times)
        tip_w = quat.rotate(rot[:, h], tip)
        assert np.mean(np.sum(tip_w * forearm, axis=1) > 0.0) > 0.95
        # the palm faces down and in
        medial = left if side == "right" else -left
        facing_ok = np.sum(quat.rotate(rot[:, h], normal) * (medial - up), axis=1) > 0.0
        print(f"{name} {side}: hand {np.linalg.norm(tip):.2f} units, palm down/in on {facing_ok[walking].mean():.0%}")
        # on most frames: the normal is the clip's mean, and a boxer's fists and the CMU
        # performer's styled hands turn
        assert facing_ok[walking].mean() > 0.7


# -- the hand on real clips ------------------------------------------------------------------------

def _profile(m, start_s=0.4, reach_s=0.5, hold_s=2.0):
    fps = m.fps
    start, t_hand = int(start_s * fps), int(reach_s * fps)
    hold_until = start + t_hand + int(hold_s * fps)
    return reach.reach_profile(m.num_frames, start, t_hand, hold_until, t_hand)


@pytest.mark.parametrize("name", ["bandai", "cmu", "boxing"])
def test_palm_on_the_back_of_the_head(clips, name):
    m = clips[name]
    before = (m.translations.copy(), m.rotations.copy())
    prof = _profile(m)
    res = reach.hand_to_impact(m, prof)
    out = res.motion
    assert res.side == "right"
    u, f, h = res.joints
    held = np.arange(*prof.hold)
    palm = reach.contact_positions(out, h, res.contact)
    err = np.linalg.norm(palm - res.target, axis=1)
    cm = _cm(m)
    assert np.all(res.reachable[held])
    assert err[held].max() < 1.0 * cm
    # the goal is met on every reachable frame of the reach and release too, up to the
    # soft clamp's margin
    phases = np.arange(prof.reach[0], prof.release[1])
    ok = res.reachable[phases]
    assert res.error[phases][ok].max() < 1.0 * cm
    # untouched frames are the source, bit for bit; only the upper arm and forearm turn
    idle = (prof.weight == 0.0) & (prof.bump == 0.0)
    np.testing.assert_array_equal(out.rotations[idle], m.rotations[idle])
    changed = np.nonzero(np.any(out.rotations != m.rotations, axis=(0, 2)))[0]
    assert set(changed.tolist()) == {u, f}
    np.testing.assert_array_equal(out.translations, m.translations)
    # bone lengths are the rest lengths
    pos = out.world_positions()
    sk = m.skeleton
    js = [j for j in range(1, len(sk)) if j not in sk.chain(m.hips_index())]
    lengths = np.linalg.norm(pos[:, js] - pos[:, sk.parents[js]], axis=2)
    assert np.abs(lengths - sk.bone_lengths()[js]).max() < 1e-9 * m.figure_height()
    # never past full reach; no snap over reach, hold and release
    src = m.world_positions()
    elbow_step = _steps(pos[phases[0] - 1:phases[-1] + 2, f]).max()
    goal_step = _steps(res.goal[phases[0] - 1:phases[-1] + 2]).max()
    src_step = _steps(src[phases[0] - 1:phases[-1] + 2, f]).max()
    snap = elbow_step / max(goal_step, src_step)
    cos = np.sum(_unit(pos[:, u] - pos[:, f]) * _unit(palm - pos[:, f]), axis=1)
    inner = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    print(f"{name}: held palm error max {err[held].max() / cm:.2e} cm over {len(held)} frames; "
          f"elbow step / max(goal, source elbow step) {snap:.2f}; largest elbow angle {inner.max():.1f} deg")
    assert snap < 1.5
    assert inner.max() < 180.0
    np.testing.assert_array_equal(m.translations, before[0])
    np.testing.assert_array_equal(m.rotations, before[1])


@pytest.mark.parametrize("name", ["bandai", "cmu", "boxing"])
def test_pole_swivel_keeps_the_source_elbow_side(clips, name):
    m = clips[name]
    prof = _profile(m)
    res = reach.hand_to_impact(m, prof, policy=reach.ReachPolicy(swivel="pole"))
    u, f, h = res.joints
    src, out = m.world_positions(), res.motion.world_positions()
    act = np.nonzero(prof.weight > 0.0)[0]
    axis = res.goal[act] - src[act, u]
    s_perp = _perp(src[act, f] - src[act, u], axis)
    o_perp = _perp(out[act, f] - src[act, u], axis)
    cond = np.linalg.norm(s_perp, axis=1) / np.linalg.norm(src[act, f] - src[act, u], axis=1)
    good = cond >= reach.POLE_CONDITION[1]
    side = np.sum(s_perp * o_perp, axis=1)
    normal = np.cross(axis, s_perp)
    off_plane = np.abs(np.sum(_unit(normal) * o_perp, axis=1))
    print(f"{name}: pole well defined on {good.sum()} of {len(act)} constrained frames")
    assert good.sum() > 0
    assert np.all(side[good] > 0.0)
    assert off_plane[good].max() < 1e-6 * m.figure_height()
    held = np.arange(*prof.hold)
    err = np.linalg.norm(reach.contact_positions(res.motion, h, res.contact)[held] - res.target[held], axis=1)
    assert err.max() < _cm(m)


def test_tiny_weights_give_the_source_back(clips):
    for m in clips.values():
        w = np.full(m.num_frames, 1e-9)
        res = reach.hand_to_impact(m, w, arc=None)
        u, f, h = res.joints
        scale = m.figure_height()
        assert np.abs(res.motion.world_positions() - m.world_positions()).max() < 1e-6 * scale


def test_carried_swivel_does_not_spin_where_the_pole_does(clips):
    """Reaching for the back of the head from a hanging arm, the goal passes the line of
    the source upper arm: the source elbow's plane turns half over."""
    m = clips["cmu"]
    th = int(m.fps / 2)
    ratios = {}
    for swivel in ("pole", "carry"):
        worst = 0.0
        for s0 in (629, 707):
            prof = reach.reach_profile(m.num_frames, s0, th, s0 + 2 * th, th)
            res = reach.hand_to_impact(m, prof, policy=reach.ReachPolicy(swivel=swivel))
            f = res.joints[1]
            sl = slice(s0, s0 + 4 * th + 1)
            elbow = _steps(res.motion.world_positions()[sl, f]).max()
            ref = max(_steps(res.goal[sl]).max(), _steps(m.world_positions()[sl, f]).max())
            worst = max(worst, elbow / ref)
        ratios[swivel] = worst
    print(f"elbow step / max(goal step, source elbow step): pole {ratios['pole']:.2f}, carry {ratios['carry']:.2f}")
    assert ratios["carry"] < 1.5 < ratios["pole"]


def test_left_right_and_auto(clips):
    m = clips["bandai"]
    prof = _profile(m)
    sk = m.skeleton
    left = reach.hand_to_impact(m, prof, hand="left")
    assert left.side == "left"
    changed = set(np.nonzero(np.any(left.motion.rotations != m.rotations, axis=(0, 2)))[0].tolist())
    assert changed == set(anatomy.arm_joints(sk, "left")[:2])
    held = np.arange(*prof.hold)
    assert left.error[held].max() < _cm(m)
    # auto: the hand nearer the target when the reach starts
    for side in ("left", "right"):
        hj = anatomy.arm_joints(sk, side)[2]
        palm = reach.contact_positions(m, hj, anatomy.palm_point(m, side))
        target = palm + np.array([0.0, 10.0, 5.0])  # moves with the walking character
        res = reach.reach_hand(m, target, prof, hand="auto")
        assert res.side == side
        assert res.error[held].max() < _cm(m)


def test_keep_hand_world_or_local(clips):
    m = clips["cmu"]
    prof = _profile(m)
    u, f, h = anatomy.arm_joints(m.skeleton, "right")
    act = prof.weight > 0.0
    world = reach.hand_to_impact(m, prof, policy=reach.ReachPolicy(keep_hand="world"))
    g_src, g_out = m.world_rotations(), world.motion.world_rotations()
    np.testing.assert_allclose(np.abs(np.sum(g_src[act, h] * g_out[act, h], axis=-1)), 1.0, atol=1e-9)
    local = reach.hand_to_impact(m, prof)
    np.testing.assert_array_equal(local.motion.rotations[:, h], m.rotations[:, h])
    for res in (world, local):
        held = np.arange(*prof.hold)
        assert res.error[held].max() < _cm(m)


def test_hand_in_blender_space_is_the_same_motion(clips):
    m = clips["bandai"]
    prof = _profile(m)
    s, _ = space.guess_scale(m)
    R = space.axis_conversion("-Z", "Y", "Y", "Z")
    file_res = reach.hand_to_impact(m, prof)
    bl = space.to_blender(m)
    bl_res = reach.hand_to_impact(bl, prof)
    np.testing.assert_allclose(bl_res.motion.world_positions(), s * file_res.motion.world_positions() @ R.T, atol=1e-6)
    held = np.arange(*prof.hold)
    assert bl_res.error[held].max() < 0.01  # 1 cm, in metres


def test_hand_to_point_takes_a_target_function(clips):
    m = clips["cmu"]
    prof = _profile(m)
    point = anatomy.default_impact_point(m)
    fn = lambda motion, world: reach.impact_target(motion, "head", point, world)  # noqa: E731
    out = reach.hand_to_point(m, "right", fn, prof)
    ref = reach.hand_to_impact(m, prof)
    np.testing.assert_array_equal(out.rotations, ref.motion.rotations)
    # plain weights without the arc's bump are allowed too
    plain = reach.hand_to_point(m, "left", reach.impact_target(m, "head", point), prof.weight)
    held = np.arange(*prof.hold)
    hj = anatomy.arm_joints(m.skeleton, "left")[2]
    palm = reach.contact_positions(plain, hj, anatomy.palm_point(m, "left"))
    assert np.linalg.norm(palm[held] - ref.target[held], axis=1).max() < _cm(m)


def test_explicit_joints_and_contact(clips):
    m = clips["boxing"]
    prof = _profile(m)
    sk = m.skeleton
    joints = (sk.index("RightShoulder"), sk.index("RightElbow"), sk.index("RightWrist"))
    wrist = np.zeros(3)
    target = reach.impact_target(m, "Head", [0.0, 10.0, -10.0])
    res = reach.reach_hand(m, target, prof, joints=joints, contact=wrist, arc=None,
                           policy=reach.ReachPolicy(path="linear"))
    held = np.arange(*prof.hold)
    p = m.replace(rotations=res.motion.rotations).world_positions()[:, joints[2]]
    assert np.linalg.norm(p[held] - target[held], axis=1).max() < _cm(m)


def test_inputs_not_mutated(clips):
    m = clips["bandai"]
    snap = (m.translations.copy(), m.rotations.copy(), m.skeleton.offsets.copy(), m.skeleton.end_sites.copy())
    prof = _profile(m)
    w_before = prof.weight.copy()
    target = reach.impact_target(m, "head", anatomy.default_impact_point(m))
    t_before = target.copy()
    for kw in ({}, {"keep_hand": "world"}, {"swivel": "pole"}, {"path": "linear"}):
        reach.reach_hand(m, target, prof, policy=reach.ReachPolicy(**kw))
    reach.hand_to_impact(m, prof, hand="auto")
    anatomy.palm_point(m)
    anatomy.body_axes(m, "head")
    a, b, c, t, _, _ = _random_chains(20)
    arrays = [x.copy() for x in (a, b, c, t)]
    ik.two_bone_ik(a, b, c, t, pole=b)
    for x, y in zip((a, b, c, t), arrays):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(target, t_before)
    np.testing.assert_array_equal(prof.weight, w_before)
    for x, y in zip((m.translations, m.rotations, m.skeleton.offsets, m.skeleton.end_sites), snap):
        np.testing.assert_array_equal(x, y)


def test_errors(clips):
    m = clips["bandai"]
    prof = _profile(m)
    F = m.num_frames
    with pytest.raises(ValueError, match="right, left, auto"):
        reach.hand_to_impact(m, prof, hand="both")
    with pytest.raises(ValueError, match="keep_hand"):
        reach.ReachPolicy(keep_hand="free")
    with pytest.raises(ValueError, match="swivel"):
        reach.hand_to_impact(m, prof, policy=reach.ReachPolicy(swivel="up"))
    with pytest.raises(ValueError, match="weights"):
        reach.reach_hand(m, np.zeros(3), np.full(F, 1.5))
    with pytest.raises(ValueError, match="weights"):
        reach.reach_hand(m, np.zeros(3), np.ones(F - 1))
    with pytest.raises(ValueError, match="bump"):
        reach.reach_hand(m, np.zeros(3), prof.weight, bump=np.zeros(3))
    with pytest.raises(ValueError, match="one chain"):
        reach.reach_hand(m, np.zeros(3), prof, joints=(13, 12, 11))
    with pytest.raises(ValueError, match="auto"):
        reach.reach_hand(m, np.zeros(3), prof, hand="auto", joints=(11, 12, 13))
    with pytest.raises(ValueError, match="local_point"):
        reach.hand_to_impact(m, prof, bone="Chest")
    with pytest.raises(ValueError, match="neither a joint name nor a known bone role"):
        reach.impact_target(m, "Tail", np.zeros(3))
    with pytest.raises(ValueError, match="path"):
        reach.ReachPolicy(path="curvy")
    with pytest.raises(ValueError, match="path"):
        reach.reach_path(np.zeros((1, 3)), np.ones((1, 3)), np.ones(1), np.zeros((1, 3)), np.ones((1, 3)), "curvy")


def test_policy_takes_its_values_as_strings(clips):
    m = clips["cmu"]
    prof = _profile(m)
    target = reach.impact_target(m, "head", anatomy.default_impact_point(m))
    policy = reach.ReachPolicy(reach.Swivel.POLE, reach.GoalPath.LINEAR)
    assert policy == reach.ReachPolicy("pole", "linear") and policy.keep_hand is reach.KeepHand.LOCAL
    typed = reach.reach_hand(m, target, prof, policy=policy)
    loose = reach.reach_hand(m, target, prof, policy=reach.ReachPolicy(swivel="pole", path="linear"))
    np.testing.assert_array_equal(loose.motion.rotations, typed.motion.rotations)
    default = reach.reach_hand(m, target, prof)
    assert not np.array_equal(typed.motion.rotations, default.motion.rotations)
    np.testing.assert_array_equal(default.motion.rotations,
                                  reach.reach_hand(m, target, prof, policy=reach.ReachPolicy()).motion.rotations)
    with pytest.raises(TypeError):
        reach.reach_hand(m, target, prof, swivel="pole")


def test_ik_is_the_solver_only():
    # The reach and the body knowledge live in painanim.reach and painanim.anatomy.
    for name in ("reach_hand", "reach_profile", "HandReach", "palm_point", "arm_joints", "default_impact_point"):
        assert not hasattr(ik, name), name
    assert callable(ik.two_bone_ik)
