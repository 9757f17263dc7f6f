"""Loops without visible repetition (docs/design.md §5): the measure (0.5-s windows that
reappear within 1 cm, root-relative joint positions, any offset) and the variation that
removes them (motiongraph.vary: timing 0.9-1.1x and a slow trunk rocking), on loops up to
20 s from the real clips; different seeds vary differently; the loop's ends, and so its
joins, stay as they were.

The boxer's seated stretch gives a motion graph of 52 frames (1.7 s at 30 fps): a 20-s
walk over it replays the same source frames again and again (403 of its 0.5-s windows
reappear).
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import read_clip

from painanim import motiongraph, pipeline, quality, resample
from painanim.motiongraph import variation
from painanim.pipeline import hurt_loop
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
PUSH = "lafan1/push1_subject2.bvh"
FALL = "lafan1/fallAndGetUp3_subject1.bvh"


def _loop(res, motion=None):
    _, a, b = res.stage("hurt_loop")
    return (motion or res.motion).frames(a, b + 1)


def test_the_measure_finds_a_replayed_window_at_any_offset():
    R = resample.resample(read_clip(BOXING), 30)
    stretch = R.frames(740, 800)
    assert motiongraph.motion_repeats(stretch).windows == 0      # the source itself never repeats
    twice = R.take(np.concatenate((np.arange(740, 780), np.arange(700, 730), np.arange(740, 760))))
    rep = motiongraph.motion_repeats(twice)
    assert rep.window == 15 and rep.worst < 1e-4
    assert [0, 70] in rep.pairs.tolist() and rep.windows == 6   # windows 0..5 play again 70 frames on
    # exact copies are found at any tolerance; a loop that differs by more is clean
    assert motiongraph.motion_repeats(twice, tolerance=1e-4).windows == 6


def _walk_unvaried(res):
    """The hurt loop's graph walk as synthesized, before the variation."""
    rep = res.extras["loop_report"]
    return motiongraph.blend_transitions(res.extras["reaction"], rep.frames, rep.blend_frames)


@pytest.mark.parametrize("reaction, seconds", [(BOXING, 10.0), (BOXING, 20.0), (PUSH, 20.0), (FALL, 20.0)])
def test_a_long_loop_shows_no_window_twice(reaction, seconds):
    """The graph's walk over a short stretch repeats; the hurt loop make_it_hurt gives
    (varied: timing and trunk) shows no 0.5-s window twice, by the report's figure and
    measured again on the loop of the result."""
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(reaction), PainSettings(stationary_seconds=seconds))
    _, a, b = res.stage("hurt_loop")
    assert b - a + 1 == round(seconds * 30)
    assert motiongraph.motion_repeats(_walk_unvaried(res)).windows > 20
    assert res.report.quality.loop_repeats == 0
    final = quality.Clip(res.motion)
    assert quality.loop_repeats(final, a, b, res.report.quality.unit_scale) == (0, None)


@pytest.mark.parametrize("reaction", [BOXING, PUSH])
def test_different_seeds_give_different_loops(reaction):
    """Seeds 1, 2 and 6 (once the same default loop) give three different hurt loops,
    each the same again for the same seed; all three have the loop's length and start
    on its reference frame."""
    walk, R = read_clip(CMU), read_clip(reaction)
    runs = {seed: pipeline.make_it_hurt(walk, R, PainSettings(seed=seed)) for seed in (1, 2, 6)}
    loops = {}
    for seed, res in runs.items():
        _, a, b = res.stage("hurt_loop")
        loops[seed] = res.base_motion.world_positions()[a:b + 1]
        assert res.loop_frames[0] == res.report.loop_reference_frame
    u = runs[1].report.quality.unit_scale
    for i, j in ((1, 2), (1, 6), (2, 6)):
        assert loops[i].shape == loops[j].shape
        assert np.abs(loops[i] - loops[j]).max() > 0.01 * u, (i, j)      # 1 cm for a 1.7 m body
    again = pipeline.make_it_hurt(walk, R, PainSettings(seed=6))
    np.testing.assert_array_equal(again.motion.rotations, runs[6].motion.rotations)


def test_transitions_play_at_their_own_speed():
    """Around each transition of the loop (0.25 s before it to 0.25 s after its blend)
    the varied loop plays one source frame per frame, so its blend is the one the
    synthesis made; elsewhere the timing does vary."""
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(PUSH), PainSettings(stationary_seconds=20.0))
    frames = np.asarray(res.loop_frames)
    blend = res.extras["loop_report"].blend_frames
    k_all = hurt_loop.jumps(frames)
    assert len(k_all) >= 10
    step = np.diff(frames)
    for k in k_all:
        near = np.arange(k + 1, min(len(frames), k + blend)) - 1
        near = near[~np.isin(near + 1, k_all)]
        assert np.all(step[near] == 1), k
    assert np.any(step == 0) or np.any(step == 2)        # a slower or a quicker stretch


def test_steady_weights_hold_the_timing():
    rng = np.random.default_rng(3)
    steady = variation.steady_weights(300, 30.0, [100, 200], 8, 11)
    assert np.all(steady[92:112] == 0.0) and np.all(steady[192:212] == 0.0) and steady[150] == 1.0
    pos = variation.time_warp(300, 30.0, rng, steady=steady)
    speed = np.diff(pos)
    np.testing.assert_allclose(speed[92:111], 1.0, atol=1e-12)
    np.testing.assert_allclose(speed[192:211], 1.0, atol=1e-12)
    assert pos[0] == 0.0 and pos[-1] == 299.0 and np.ptp(speed) > 0.02


def test_different_seeds_give_different_variations():
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING), PainSettings())
    loop = _walk_unvaried(res)
    loops = [motiongraph.vary(loop, s)[0].world_positions() for s in range(1, 9)]
    for i in range(len(loops)):
        for j in range(i):
            d = np.abs(loops[i] - loops[j]).max()
            assert d > 0.5, (i + 1, j + 1, d)     # more than 5 mm (the clip is in cm)
    assert np.array_equal(motiongraph.vary(loop, 3)[0].rotations, motiongraph.vary(loop, 3)[0].rotations)


def test_the_variation_keeps_the_ends_and_the_length():
    R = resample.resample(read_clip(BOXING), 30)
    m = R.frames(736, 836)
    out, pos = motiongraph.vary(m, 5)
    assert out.num_frames == m.num_frames and pos[0] == 0.0 and pos[-1] == m.num_frames - 1
    for k in (0, -1):
        assert np.allclose(out.rotations[k], m.rotations[k], atol=1e-12)
        assert np.allclose(out.translations[k], m.translations[k])
    speed = np.diff(pos)
    assert speed.min() > 0.75 and speed.max() < 1.25
    assert abs(speed.mean() - 1.0) < 1e-12
    assert np.ptp(speed) > 0.05                                   # the timing does vary
    # the trunk rocks by a few degrees at most; the legs are the loop's own
    turn = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(out.rotations * resample.sample(m, pos).rotations, -1)),
                                            0, 1)))
    assert 1.0 < turn.max() <= variation.SWAY_DEGREES


@pytest.mark.parametrize("loop_range", [(2470, 2570), (2470, 2510)])
def test_a_stretch_shorter_than_the_tabu_window_still_loops(loop_range):
    """A still loop range of 1 s or 0.4 s (source frames at 100 fps) is shorter than the
    walk's 1.1-s tabu window: its graph has no cycle at any threshold.  Every frame of it
    then becomes material with a tabu window shorter than itself, and the report says so
    (loop_note); a 6-s loop over it moves (no body group still for more than 0.25 s) and
    shows no 0.5-s window twice."""
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING),
                                PainSettings(loop_range=loop_range, stationary_seconds=6.0))
    rep = res.report
    assert "no cycle" in rep.loop_note and "tabu window" in rep.loop_note
    assert any("no cycle" in n for n in rep.notices())
    lo, hi = rep.loop_range
    assert hi - lo + 1 < round(motiongraph.TABU_SECONDS * 30)
    assert np.all((res.loop_frames >= lo) & (res.loop_frames <= hi))
    _, a, b = res.stage("hurt_loop")
    assert b - a + 1 == 180 and len(hurt_loop.jumps(res.loop_frames)) >= 6
    assert rep.quality.loop_repeats == 0
    assert all(g.seconds <= quality.FROZEN_SECONDS for g in rep.quality.frozen)
    assert rep.worst_pop_ratio <= pipeline.POP_LIMIT


def test_the_threshold_grows_one_way_for_every_loop():
    """hurt_loop.growing (used by the reaction's loop and the idle's): the attempt, then
    its threshold (or the automatic cap) doubled ``GROW_STEPS`` times, each noted;
    hurt_loop.loop_graphs yields only graphs with a cycle and says what ran out."""
    R = resample.resample(read_clip(BOXING), 30)
    first, last = 736, 838                       # the boxer's seated stretch at 30 fps
    a = hurt_loop.Attempt(first, None, None, 2.0, motiongraph.TABU_SECONDS)
    out = list(hurt_loop.growing(a, R, "grown to {:.3g}", delta=np.inf))
    assert [x.threshold for x in out] == [2.0 * 2 ** k for k in range(hurt_loop.GROW_STEPS + 1)]
    assert out[0] == a and all(x.delta == np.inf and x.note == f"grown to {x.threshold:.3g}" for x in out[1:])
    cap = motiongraph.threshold_cap(R)
    auto = [x.threshold for x in hurt_loop.growing(a._replace(threshold=None), R, "{}")]
    assert auto == [None] + [cap * 2 ** k for k in range(1, hurt_loop.GROW_STEPS + 1)]
    errors = (lambda att, exc: f"at {att.first}: {exc}", lambda error: f"ran out: {error}")
    d0 = motiongraph.loop_graph(R, first, last).graph.d_threshold
    tiny = a._replace(threshold=d0 / 10)         # no cycle; doubled four times it loops
    graph, used = next(hurt_loop.loop_graphs(R, last, hurt_loop.growing(tiny, R, "grown {:.3g}"), errors))
    assert used.threshold > tiny.threshold and used.note == f"grown {used.threshold:.3g}"
    assert graph.graph.d_threshold == used.threshold
    with pytest.raises(ValueError, match="^ran out: the motion graph has no cycle"):
        list(hurt_loop.loop_graphs(R, last, [tiny], errors))
