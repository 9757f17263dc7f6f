"""The animator's-eye figures (painanim.quality, docs/design.md §8) on real clips: each
figure reacts to the defect it names, by the amount put in, and the report carries them."""

import dataclasses

import numpy as np
import pytest
from clips import read_clip

from painanim import anatomy, contacts, pipeline, quat, roles
from painanim import quality as Q
from painanim.report import PainReport, Quality
from painanim.settings import PainSettings

CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BANDAI = "bandai/bandai_d2_walk_normal.bvh"
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"


def _u(motion):
    return motion.figure_height() / 1.7


@pytest.fixture(scope="module")
def result():
    return pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING), PainSettings())


def test_floor_follows_a_lift_and_slide_a_drifting_foot():
    walk = read_clip(BANDAI)
    u, up, fps = _u(walk), walk.up_index, walk.fps
    base = Q.feet_figures(contacts.foot_points(walk), up, fps, u)
    lifted = Q.feet_figures(contacts.foot_points(contacts.lift(walk, 0.04 * u)), up, fps, u)
    assert lifted["floor"] - base["floor"] == pytest.approx(0.04 * u, abs=1e-9)
    assert abs(base["floor"] - contacts.floor_height(walk)) < 0.01 * u
    assert 0 < base["slide"] < 0.05 * u and base["glide"] > 0
    # One foot point drifts 10 cm along the ground over its longest stance: the slide sees it.
    pts = contacts.foot_points(walk)
    st = Q.stance(pts, up, fps, u)
    p = int(np.argmax(st.sum(axis=0)))
    a, b = max(Q._runs(st[:, p]), key=lambda r: r[1] - r[0])
    assert b - a >= fps * 0.3
    moved = pts.copy()
    moved[a:b, p, (up + 1) % 3] += np.linspace(0.0, 0.10 * u, b - a)
    assert Q.feet_figures(moved, up, fps, u)["slide"] >= 0.10 * u - 1e-9


def test_a_held_trunk_is_frozen_for_as_long_as_it_is_held():
    walk = read_clip(CMU)
    groups = Q.body_groups(walk)
    k, n = 200, int(round(0.5 * walk.fps))
    rot = walk.rotations.copy()
    rot[k:k + n, groups["trunk"]] = rot[k, groups["trunk"]]
    held = walk.replace(rotations=rot)
    frames = np.column_stack((np.arange(walk.num_frames, dtype=float), np.full(walk.num_frames, np.nan)))
    out = {g.group: g for g in Q.frozen_groups(Q.Clip(held), [(Q.Clip(walk), frames)], [("approach", 0, 10_000)])}
    assert abs(out["trunk"].seconds - n / walk.fps) <= 1.5 / walk.fps and abs(out["trunk"].frame - k) <= 1
    assert all(out[g].seconds < Q.FROZEN_SECONDS for g in Q.GROUPS if g != "trunk")


def test_an_arm_through_the_head_has_negative_clearance(result):
    m = result.motion
    clip = Q.Clip(m)
    u = _u(m)
    sk = m.skeleton
    head = roles.detect(sk).index("head", sk)
    pos, rot = clip.world
    centre = pos[:, head] + Q.HEAD_RADIUS * u * quat.rotate(rot[:, head], Q._head_axis(sk, head))
    # The exact segment distance against a dense resampling of the same bones (an upper
    # bound on it, within a hundredth of a bone length).
    f = result.stage("hand_hold")[1] + 40
    h, _ = Q.clearances(clip, "right", slice(f, f + 1), u)
    dense = Q.ARM_SAMPLES
    try:
        Q.ARM_SAMPLES = 101
        pts = Q.arm_samples(m, clip.world, "right", slice(f, f + 1))
    finally:
        Q.ARM_SAMPLES = dense
    sampled = (np.linalg.norm(pts[0] - centre[f], axis=-1) - Q.HEAD_RADIUS * u).min()
    assert sampled - 0.003 * u <= h[0] <= sampled + 1e-12
    # The wrist put on the head sphere's centre: a whole radius inside.
    wrist = anatomy.arm_joints(sk, "right")[2]
    moved = pos.copy()
    moved[f, wrist] = centre[f]
    h2, _ = Q.clearances(Q.Clip(m, (moved, rot)), "right", slice(f, f + 1), u)
    assert h2[0] == pytest.approx(-Q.HEAD_RADIUS * u, abs=1e-9)


def test_a_second_played_twice_is_a_repeated_loop():
    walk = read_clip(BANDAI)
    u = _u(walk)
    one = np.arange(100, 100 + int(walk.fps))
    twice = walk.take(np.concatenate((one, one)))
    n, _ = Q.loop_repeats(Q.Clip(twice), 0, twice.num_frames - 1, u)
    w = int(round(Q.REPEAT_SECONDS * walk.fps))
    assert n == len(one) - w + 1
    plain = walk.take(np.arange(100, 100 + 2 * len(one)))
    assert Q.loop_repeats(Q.Clip(plain), 0, plain.num_frames - 1, u)[0] == 0


def test_travel_backward_and_forward_lean():
    walk = read_clip(BANDAI)   # a straight walk (the CMU take turns and steps sideways)
    u = _u(walk)
    fwd = Q.travel_angles(Q.Clip(walk), u)
    back = Q.travel_angles(Q.Clip(walk.take(np.arange(walk.num_frames)[::-1])), u)
    assert np.isfinite(fwd).mean() > 0.8
    assert np.nanmedian(fwd) < 10.0 and np.nanmedian(back) > 170.0
    # The lowest spine joint pitched 20 degrees forward about the body's left axis.
    sk = walk.skeleton
    spine = roles.detect(sk).index("spine_lower", sk)
    _, left, _ = anatomy.body_axes(walk, spine)
    rot = walk.rotations.copy()
    rot[:, spine] = quat.mul(rot[:, spine], quat.from_axis_angle(left, np.radians(20.0)))
    _, lean0 = Q.facing_and_lean(Q.Clip(walk))
    _, lean1 = Q.facing_and_lean(Q.Clip(walk.replace(rotations=rot)))
    # (the pelvis-to-neck line turns by less: its first stretch, pelvis to spine, stays)
    assert 10.0 < np.median(lean1 - lean0) <= 20.0


def test_the_report_carries_the_figures(result):
    q = result.report.quality
    assert isinstance(q, Quality)
    assert [s.stage for s in q.stages] == [s for s in pipeline.BODY_STAGES if result.stage(s)[2] >= result.stage(s)[1]]
    assert {g.group for g in q.frozen} == set(Q.GROUPS)
    assert {b.stage for b in q.boundaries} >= {"impact", "hurt_loop", "lower_return", "return", "hand_release"}
    assert q.over_limit == Q.over_limit(q)
    names = {"floor", "slide", "glide", "travel", "frozen", "head", "torso", "release", "boundary", "loop_repeat"}
    assert all(b.split(":")[0] in names for b in q.over_limit)
    back = PainReport.from_json(result.report.to_json()).quality
    assert back == q
    lines = q.lines()
    assert lines and all(isinstance(t, str) and isinstance(bad, bool) for t, bad in lines)
    assert any(bad for _, bad in lines) == bool(q.over_limit)
    # Recomputed from the result's own pieces, the same record.
    src = result.extras["source_frames"]
    again = Q.measure(result.motion, result.stages, src[:, :2], src[:, 2:], result.extras["walk"],
                      result.extras["reaction"], result.report.hand)
    assert again == q


def test_measure_does_not_mutate(result):
    src = result.extras["source_frames"].copy()
    before = [result.motion.rotations.copy(), result.extras["walk"].rotations.copy(), src.copy()]
    Q.measure(result.motion, result.stages, src[:, :2], src[:, 2:], result.extras["walk"], result.extras["reaction"],
              "left")
    after = [result.motion.rotations, result.extras["walk"].rotations, src]
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(before, after))


def test_stance_runs_and_windows_equal_the_frame_by_frame_rules():
    """The one-pass stance (runs of every foot point at once) and the window masks give
    what the rules say frame by frame, on the real feet of a walk and on random masks."""
    walk = read_clip(CMU)
    u, up, fps = _u(walk), walk.up_index, walk.fps
    pts = contacts.foot_points(walk)
    h = pts[..., up]
    ok = (h - np.percentile(h, 5, axis=0) <= Q.STANCE_BAND * u) & (Q._speed(pts, fps) < Q.STANCE_SPEED * u)
    need = max(1, int(round(Q.STANCE_SECONDS * fps)))
    expect = np.zeros_like(ok)
    for p in range(ok.shape[1]):
        for a, b in Q._runs(ok[:, p]):
            expect[a:b, p] = b - a >= need
    st = Q.stance(pts, up, fps, u)
    assert st.any() and not st.all() and np.array_equal(st, expect)
    rng = np.random.default_rng(3)
    values = rng.random(300)
    for frames in (rng.integers(-20, 330, 12).astype(float), np.array([np.nan, 0.0, 299.0]), np.array([500.0])):
        mask = np.zeros(300, dtype=bool)
        for x in np.unique(np.round(frames[np.isfinite(frames)]).astype(int)):
            mask[max(0, x - 8):max(0, min(300, x + 9))] = True
        assert Q._near(values, frames, 8) == (values[mask].max() if mask.any() else 0.0)


def test_a_stage_sliding_as_its_source_is_not_over_the_limit(result):
    """A stage that plays its source's frames measures the source's slide again, equal but
    for rounding: that tie is within the limit; a millimetre beyond the source is not."""
    q = result.report.quality
    u = q.unit_scale
    st = q.stages[0]
    src = max(Q.SLIDE_LIMIT * u, 0.05 * u)
    tie = dataclasses.replace(st, slide=src * (1.0 + 1e-15), source_slide=src)
    over = dataclasses.replace(st, slide=src + 0.001 * u, source_slide=src)
    for stage, flagged in ((tie, False), (over, True)):
        bad = Q.over_limit(dataclasses.replace(q, stages=[stage] + list(q.stages[1:])))
        assert (f"slide:{st.stage}" in bad) == flagged
