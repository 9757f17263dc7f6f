"""Any reaction clip a user brings gives a complete timeline (docs/design.md §5, §9).

Fixtures built from the real clips: the boxing clip's standing stagger alone (19.8-21.5 s,
no still segment), the boxing clip repeated three times as one long take, the two LaFAN1
takes with the reaction range left to the tool and with a range around one event.  Each
is baked with the CMU walk and a Bandai walk; each must tile its stages, end in the walk,
keep bone lengths, never freeze the hurt loop and say which event it reacted to.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import pipeline
from painanim.motion import concat
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
FALLS = "lafan1/fallAndGetUp3_subject1.bvh"
PUSHES = "lafan1/push1_subject2.bvh"
WALKS = {"cmu": "cmu/cmu_131_01_start_walk_stop.bvh", "bandai": "bandai/bandai_d2_walk_normal.bvh"}


def _reaction(name):
    box = read_clip(BOXING)
    if name == "stagger_only":
        return box.frames(1980, 2151), {}
    if name == "boxing_x3":
        return concat([box, box, box]), {}
    if name == "falls_auto":
        return read_clip(FALLS), {}
    if name == "one_fall":
        return read_clip(FALLS), {"reaction_range": (240, 420)}
    if name == "pushes_auto":
        return read_clip(PUSHES), {}
    if name == "one_shove":
        return read_clip(PUSHES), {"reaction_range": (700, 800)}
    raise KeyError(name)


CASES = ["stagger_only", "boxing_x3", "falls_auto", "one_fall", "pushes_auto", "one_shove"]


@pytest.fixture(scope="module")
def results():
    return {}


def _result(results, case, walk):
    if (case, walk) not in results:
        reaction, kw = _reaction(case)
        results[case, walk] = pipeline.make_it_hurt(read_clip(WALKS[walk]), reaction, PainSettings(**kw))
    return results[case, walk]


@pytest.mark.parametrize("walk", list(WALKS))
@pytest.mark.parametrize("case", CASES)
def test_every_reaction_gives_a_complete_timeline(results, case, walk):
    r = _result(results, case, walk)
    rep, F = r.report, r.motion.num_frames
    body = [s for s in r.stages if s[0] in pipeline.BODY_STAGES]
    assert [s[0] for s in body] == list(pipeline.BODY_STAGES)
    assert body[0][1] == 0 and body[-1][2] == F - 1
    assert all(b[1] == a[2] + 1 for a, b in zip(body, body[1:])), body
    assert all(s[2] >= s[1] for s in body if s[0] != "recovery")
    height = r.motion.figure_height()
    assert rep.bone_length_error < 1e-6 * height
    assert rep.final_walk_frames > 0 and rep.final_walk_error < 1e-6 * height   # it ends in the walk
    # the hurt loop moves (never a frozen pose)
    _, lo, hi = r.stage("hurt_loop")
    pos = r.motion.world_positions()[lo:hi + 1]
    assert np.linalg.norm(np.diff(pos, axis=0), axis=-1).max() > 1e-4 * height
    assert rep.loop_material in ("stationary stretch", "settled tail")
    assert np.all(np.isfinite(r.motion.rotations)) and np.all(np.isfinite(r.motion.translations))


@pytest.mark.parametrize("case", ["falls_auto", "pushes_auto", "boxing_x3"])
def test_long_takes_react_to_one_event_and_say_which(results, case):
    r = _result(results, case, "cmu")
    rep = r.report
    assert rep.event is not None and rep.event.kind in ("hit", "push") and rep.event_reason
    assert rep.reaction_range[0] <= rep.hit_frame <= rep.event.last
    # one event's reaction, not the whole take
    assert (rep.reaction_range[1] - rep.reaction_range[0]) / rep.fps < 15.0
    if case == "pushes_auto":
        assert abs(rep.event.peak / rep.fps - 12.2) < 0.6   # the first shove, while standing


def test_a_range_given_keeps_its_hit_and_reports_the_event_in_it(results):
    r = _result(results, "one_shove", "cmu")
    assert r.report.event_reason.startswith("reaction_range given; in it, ")
    assert r.report.hit_frame == 700 and 700 <= r.report.event.peak <= 800   # the shove at 24.0 s
    assert abs(r.report.event.peak / 30.0 - 24.0) < 0.6


def test_the_hand_goes_to_the_side_the_blow_came_from(results):
    from painanim import anatomy

    for case, walk in (("pushes_auto", "cmu"), ("boxing_x3", "cmu"), ("falls_auto", "cmu"), ("falls_auto", "bandai")):
        r = _result(results, case, walk)
        rep = r.report
        assert rep.event.from_side in rep.impact_side_reason
        if walk == "bandai" or case == "boxing_x3":
            # an arm that cannot hold the struck side holds the rear, when the other arm
            # would pass through the head reaching across (docs/design.md §4)
            assert rep.impact_side in (rep.event.from_side, "back")
            assert rep.impact_side == rep.event.from_side or "cannot hold that side" in rep.impact_side_reason
        else:
            assert rep.impact_side == rep.event.from_side
        head = r.motion.skeleton.index(rep.impact_bone)
        forward, left, up = anatomy.body_axes(r.base_motion, head)
        towards = {"front": forward, "back": -forward, "left": left, "right": -left}[rep.impact_side]
        p = np.asarray(rep.impact_point)
        radial = p - (p @ up) * up
        assert radial @ towards > 0.9 * np.linalg.norm(radial)
        assert rep.palm_error_max < 0.01 * r.motion.figure_height()   # the palm is there


def test_given_points_win_and_a_clip_without_a_blow_keeps_the_papers_rear_point():
    walk, box = read_clip(WALKS["cmu"]), read_clip(BOXING)
    # the seated stretch and the get-up: no blow in the range
    r = pipeline.make_it_hurt(walk, box, PainSettings(reaction_range=(2440, 3069), loop_range=(2480, 2760)))
    assert r.report.event is None or r.report.event.kind in ("fall", "get_up")   # no blow: the paper's point
    assert r.report.impact_side == "back" and "paper" in r.report.impact_side_reason
    r = pipeline.make_it_hurt(walk, box, PainSettings(impact_point=(0.0, 12.0, -9.0)))
    assert r.report.impact_side == "given" and r.report.impact_point == [0.0, 12.0, -9.0]


def test_a_side_the_arm_cannot_hold_gives_way_to_the_rear():
    """The boxer is struck from the left.  The left hand, whose elbow would swing round
    holding its own side, holds the rear; so does the right hand, whose arm would pass
    through the head reaching across to the left of it."""
    walk, box = read_clip(WALKS["cmu"]), read_clip(BOXING)
    right = pipeline.make_it_hurt(walk, box, PainSettings(hand="right")).report
    left = pipeline.make_it_hurt(walk, box, PainSettings(hand="left")).report
    assert right.event.from_side == "left"
    assert right.impact_side == "back" and "reaching across" in right.impact_side_reason
    assert left.impact_side == "back" and "cannot hold that side" in left.impact_side_reason
    for rep in (right, left):
        assert rep.hand_options.arm_swing_ratio <= 1.5 and max(rep.hand_options.pop_ratio) <= 1.25


def test_the_frame_budget_holds_at_the_reactions_own_rate():
    """With fps None the output rate is the reaction's (100 fps here): the frame budget is
    checked once that rate is known, before anything is made."""
    walk, box = read_clip(WALKS["cmu"]), read_clip(BOXING)
    PainSettings(fps=None, stationary_seconds=500).validate()   # fine in seconds ...
    with pytest.raises(ValueError, match="51768 frames at 100 fps"):
        pipeline.make_it_hurt(walk, box, PainSettings(fps=None, stationary_seconds=500))   # ... not in frames


def test_ranges_in_seconds_are_the_frames_they_name():
    """range_unit="seconds": ranges are times from each clip's first frame (fractions
    allowed), the same timeline as the frames they fall on."""
    walk, box = read_clip(WALKS["cmu"]), read_clip(BOXING)
    frames = pipeline.make_it_hurt(walk, box, PainSettings(reaction_range=(1980, 2150), walk_range=(240, 960)))
    secs = pipeline.make_it_hurt(walk, box, PainSettings(range_unit="seconds", reaction_range=(19.8, 21.5),
                                                         walk_range=(2.0, 8.0)))
    a, b = frames.report, secs.report
    assert (a.reaction_range, a.loop_range, a.walk_range, a.hit_frame) == \
           (b.reaction_range, b.loop_range, b.walk_range, b.hit_frame)
    assert a.reaction_range == [594, 645] and a.walk_range == [60, 240]   # at 30 fps
    np.testing.assert_array_equal(frames.motion.rotations, secs.motion.rotations)


@pytest.mark.parametrize("fps", [24.0, 25.0, 30.0, 60.0])
def test_a_range_in_seconds_may_end_on_the_clips_end_at_any_rate(fps):
    """The boxing clip lasts 30.69 s (frames 0 .. 3069 at 100 fps): a range ending at 30.69 s,
    or less than a source frame after it (30.699), ends on the last output frame; at the
    next frame's time (30.7) it is refused with the clip's real span."""
    from painanim import resample

    walk, box = read_clip(WALKS["cmu"]), read_clip(BOXING)
    last = resample.resample(box, fps).num_frames - 1
    for end in (30.69, 30.699):
        r = pipeline.make_it_hurt(walk, box, PainSettings(fps=fps, range_unit="seconds", reaction_range=(19.5, end)))
        assert r.report.reaction_range == [round(19.5 * fps), last]
    with pytest.raises(ValueError, match=r"setting 'reaction_range': \[19.5, 30.7\] seconds are not a range inside "
                                         r"the clip \(frames 0 \.\. 3069 at 100 fps, 0 \.\. 30.69 s\)"):
        pipeline.make_it_hurt(walk, box, PainSettings(fps=fps, range_unit="seconds", reaction_range=(19.5, 30.7)))
    with pytest.raises(ValueError, match=r"'walk_range': frames \[0, 994\] are not a range inside the clip "
                                         r"\(frames 0 \.\. 993 at 120 fps, 0 \.\. 8.275 s\)"):
        pipeline.make_it_hurt(walk, box, PainSettings(fps=fps, walk_range=(0, 994)))


def test_fractions_are_seconds_not_frames():
    with pytest.raises(ValueError, match=r"'reaction_range': in \(19.8, 21.5\), 19.8 is not a whole number; "
                                         r"allowed: \[first, last\], whole frames"):
        PainSettings(reaction_range=(19.8, 21.5)).validate()
    assert PainSettings(range_unit="seconds", reaction_range=(19.8, 21.5)).validate().reaction_range == (19.8, 21.5)
    for bad, why in (((float("nan"), 2.0), "not a finite number"), ((3.0, 2.0), "first frame is not before"),
                     ((-1.0, 2.0), "out of range")):
        with pytest.raises(ValueError, match=f"'loop_range'.*{why}.*allowed: \\[first, last\\], seconds"):
            PainSettings.from_dict({"range_unit": "seconds", "loop_range": list(bad)})
    with pytest.raises(ValueError, match="'range_unit'"):
        PainSettings(range_unit="minutes").validate()


def test_a_clip_that_starts_down_stands_up_before_the_hurt_loop_and_never_walks_off_the_floor():
    """The fall take from lying (frame 276 at 30 fps): up at ~1.8 s, standing, falling again
    at its end.  The reaction is its get-up (not the fall it ends in, which it never gets up
    from): the hurt loop stands, the walk-off starts standing, the report says why."""
    from painanim import events

    clip = read_clip(FALLS).frames(276, 420)
    r = pipeline.make_it_hurt(read_clip(WALKS["cmu"]), clip, PainSettings())
    rep = r.report
    assert rep.event.kind == "get_up" and "starts down" in rep.event_reason
    fall = next(e for e in events.analyze(clip) if e.kind == "fall")
    assert rep.reaction_range[1] < fall.first   # frames at 30 fps, as the clip's
    # the walk buckles into the rise, not down to the floor pose the clip starts in in 0.3 s (2.7x)
    up = next(e for e in events.analyze(clip) if e.kind == "get_up")
    assert up.first < rep.hit_frame <= up.peak
    assert {b.stage: b.ratio for b in rep.quality.boundaries}["impact"] <= 1.5
    head = r.motion.skeleton.index(rep.impact_bone)
    high = r.motion.world_positions()[:, head] @ r.motion.up_vector - rep.quality.reaction_floor
    for name in ("hurt_loop", "lower_return"):
        _, lo, hi = r.stage(name)
        assert high[lo:hi + 1].min() > 0.75 * high[0], name   # standing (as it walked in), not on the floor
    # the clip's last still frames after the loop play as they are (a join blended over all of them slid
    # the feet: glide 27 cm/s against the clip's 0.8)
    _, lo, hi = r.stage("recovery")
    assert hi > lo and np.isnan(r.extras["source_frames"][lo:hi + 1, pipeline.REACTION_B]).all()
    assert not [f for f in rep.quality.over_limit if f.endswith(":recovery")]
