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

from painanim import motiongraph, pipeline, resample
from painanim.motiongraph import variation
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
PUSH = "lafan1/push1_subject2.bvh"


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


@pytest.mark.parametrize("reaction, seconds", [(BOXING, 10.0), (BOXING, 20.0), (PUSH, 20.0)])
def test_a_long_loop_varied_shows_no_window_twice(reaction, seconds):
    """The graph's walk over a short stretch repeats; varied (timing and trunk), it does not."""
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(reaction), PainSettings(stationary_seconds=seconds))
    loop = _loop(res, res.base_motion)
    assert loop.num_frames == round(seconds * 30)
    assert motiongraph.motion_repeats(loop).windows > 20
    for seed in (0, 1):
        varied, _ = motiongraph.vary(loop, seed)
        rep = motiongraph.motion_repeats(varied)
        assert rep.windows == 0, (seed, rep.windows, rep.pairs[:5])


def test_different_seeds_give_different_variations():
    res = pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING), PainSettings())
    loop = _loop(res, res.base_motion)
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
