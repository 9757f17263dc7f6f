"""Reaction analysis (painanim.events, docs/design.md §9) on real takes.

Event times are the ones the clips' SOURCES.md state, found there by forward kinematics
independently of this code: the boxing clip (hit ~20 s, falls ~23-24 s, seated
~24.5-27.5 s, up by ~30 s), LaFAN1 fallAndGetUp3 (15 drops below 45 % of standing height
at the listed times) and push1 (shoves while standing at 12.2, 24.0, 29.0, 43.6, 48.5 and
53.4 s).
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import events, resample, space
from painanim.motion import concat

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
FALLS = "lafan1/fallAndGetUp3_subject1.bvh"
PUSHES = "lafan1/push1_subject2.bvh"
FALL_TIMES = (9.1, 13.6, 17.3, 21.0, 24.7, 30.0, 35.5, 40.3, 44.5, 49.1, 53.9, 64.9, 72.3, 79.6, 88.1)
STANDING_PUSHES = (12.2, 24.0, 29.0, 43.6, 48.5, 53.4)
WALKS = ("bandai/bandai_d2_walk_normal.bvh", "bandai/bandai_d2_walk_exhausted.bvh", "bandai/bandai_d1_walk_tired.bvh")


def _of(evs, kind):
    return [e for e in evs if e.kind == kind]


@pytest.mark.parametrize("which", ["file", "blender", "blender_30fps"])
def test_boxing_clip_events(which):
    m = read_clip(BOXING)
    if which != "file":
        m = space.to_blender(m)
    if which == "blender_30fps":
        m = resample.resample(m, 30.0)
    fps = m.fps
    evs = events.analyze(m)
    i, why = events.choose(evs, fps)
    chosen = evs[i]
    assert chosen.kind in ("hit", "push") and 19.5 <= chosen.peak / fps <= 20.3, (chosen, why)
    # driven back and to the right (about equally): struck from the front-left
    assert "floors the body" in why and chosen.from_side in ("front", "left")
    (fall,) = _of(evs, "fall")
    assert 22.0 <= fall.first / fps < fall.last / fps <= 24.5
    seated = [e for e in _of(evs, "settled") if e.posture == "seated"]
    assert seated and all(24.5 <= e.first / fps and e.last / fps <= 27.7 for e in seated)
    assert sum(e.last - e.first + 1 for e in seated) / fps >= 1.5
    (up,) = _of(evs, "get_up")
    assert 28.0 <= up.first / fps and up.last / fps <= 30.7
    first, last = events.reaction_span(evs, i, m.num_frames, fps)
    assert first < chosen.first and chosen.first - first <= round(events.PRE_ROLL_SECONDS * fps)
    assert last == m.num_frames - 1  # the clip ends before the body settles standing


def test_lafan_falls_and_get_ups():
    m = read_clip(FALLS)
    evs = events.analyze(m)
    falls, ups = _of(evs, "fall"), _of(evs, "get_up")
    assert len(falls) == 15 and len(ups) == 15
    for t, f in zip(FALL_TIMES, falls):
        assert abs(f.last / m.fps - t) <= 0.4, (t, f)
        assert 0.1 <= (f.last - f.first) / m.fps <= 2.0
    for f, u, nxt in zip(falls, ups, falls[1:] + [None]):
        assert f.last < u.first <= u.last and (nxt is None or u.last <= nxt.first)
        assert 0.6 <= (u.last - f.last) / m.fps <= 6.0   # back above 75 % 0.6-4.3 s after each (+ the rise's end)
    lying = [e for e in _of(evs, "settled") if e.posture in ("lying", "seated")]
    assert lying and all(any(f.last <= e.first and e.last <= u.first for f, u in zip(falls, ups)) for e in lying)


def test_lafan_pushes_while_standing():
    m = read_clip(PUSHES)
    evs = events.analyze(m)
    jolts = [e for e in evs if e.kind in ("hit", "push")]
    found = [t for t in STANDING_PUSHES if any(abs(e.peak / m.fps - t) <= 0.6 for e in jolts)]
    assert len(found) >= 5, found
    # before 55 s the performer stands or walks slowly: no fall
    assert all(f.first / m.fps > 55.0 for f in _of(evs, "fall"))
    i, why = events.choose(evs, m.fps)
    assert abs(evs[i].peak / m.fps - 12.2) <= 0.6 and "recovery" in why
    first, last = events.reaction_span(evs, i, m.num_frames, m.fps)
    settled = _of(evs, "settled")
    assert any(e.last == last and e.posture == "standing" for e in settled)
    assert (last - first) / m.fps < 10.0


def test_three_takes_in_one():
    box = space.to_blender(read_clip(BOXING))
    one = events.analyze(box)
    three = events.analyze(concat([box, box, box]))
    assert len(_of(three, "fall")) == 3 and len(_of(three, "get_up")) == 3
    i, _ = events.choose(three, box.fps)
    assert 19.5 <= three[i].peak / box.fps <= 20.3   # the first take's hit
    n = box.num_frames
    falls = _of(three, "fall")
    assert [f.last - k * n for k, f in enumerate(falls)] == [_of(one, "fall")[0].last] * 3


@pytest.mark.parametrize("path", WALKS)
def test_walks_hold_no_reaction(path):
    m = read_clip(path)
    evs = events.analyze(m)
    assert not _of(evs, "fall") and not _of(evs, "hit")
    i, why = events.choose(evs, m.fps)
    assert i is None and "no hit" in why


def test_signals_scale_with_the_figure_not_the_unit():
    box = read_clip(BOXING)
    a = events.signals(box)
    b = events.signals(space.to_blender(box))
    np.testing.assert_allclose(a.head, b.head, atol=1e-9)
    np.testing.assert_allclose(a.speed, b.speed, rtol=1e-6, atol=1e-9)


def _getup_slice(last=420):
    """The fall take from lying (frame 276 at 30 fps): the performer gets up at ~0.5 s, stands
    and (to frame 420) starts to fall again at ~3.8 s."""
    return read_clip(FALLS).frames(276, last)


def test_a_clip_that_starts_down_reacts_to_its_get_up_not_to_a_fall_it_ends_in():
    """The first event whose recovery is in the clip: the clip's own get-up (it starts
    down), not the fall at its end, which it never gets up from (a hurt loop on the floor
    and a walk-off from it)."""
    m = _getup_slice()
    evs = events.analyze(m)
    (up,), (fall,) = _of(evs, "get_up"), _of(evs, "fall")
    assert up.first < fall.first and m.fps * 3.0 < fall.first and fall.last > m.num_frames - 0.5 * m.fps
    i, why = events.choose(evs, m.fps)
    assert evs[i] is up and "starts down" in why
    first, last = events.reaction_span(evs, i, m.num_frames, m.fps)
    assert up.first < first < up.peak and up.last < last < fall.first   # in the rise; standing, before the fall


def test_a_jolt_while_getting_up_from_the_clips_start_is_not_a_blow():
    """A get-up alone (the same take, cut before the next fall): the jerk of rising is not a
    hit on a standing body; the get-up is what the clip reacts with."""
    m = _getup_slice(386)
    evs = events.analyze(m)
    assert not _of(evs, "fall")
    i, why = events.choose(evs, m.fps)
    assert evs[i].kind == "get_up" and "starts down" in why


def test_falls_with_no_blow_before_them_are_told_apart_by_their_recovery():
    """With no blow found, the first fall the body gets up from; a fall it never gets up
    from only when nothing else is there, and the reason says so."""
    m = read_clip(FALLS)
    evs = [e for e in events.analyze(m) if e.kind not in ("hit", "push")]
    falls = _of(evs, "fall")
    i, why = events.choose(evs, m.fps)
    assert evs[i] is falls[0] and "recovery is in the clip" in why
    tail = [e for e in evs if e.first >= falls[-1].first and e.kind != "get_up"]   # down for good
    j, why = events.choose(tail, m.fps)
    assert tail[j] is falls[-1] and "before the body is up again" in why
