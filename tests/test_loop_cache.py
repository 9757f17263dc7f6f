"""The hurt loop's cache across bakes (painanim.pipeline.memo, docs/design.md §9): a
re-bake that changes a setting the loop does not read gets the same loop without making
it again; a changed clip, loop setting, range or length never reuses an entry; what a
bake gets is a copy; the cache stays small.  Every cached result is compared with the
one made from scratch (the cache emptied first)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from clips import read_clip

from painanim import pipeline, resample
from painanim.pipeline import hurt_loop, memo
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BASE = PainSettings(stationary_seconds=3.0, hand_seconds=0.6)


@pytest.fixture(scope="module")
def clips():
    return read_clip(CMU), resample.resample(read_clip(BOXING), 30)


def _same_loop(a, b):
    """The hurt loops of two results are the same (its frames, sources and report)."""
    assert a.stage("hurt_loop") == b.stage("hurt_loop")
    _, first, last = a.stage("hurt_loop")
    assert np.array_equal(a.loop_frames, b.loop_frames)
    sa, sb = a.extras["source_frames"][first:last + 1], b.extras["source_frames"][first:last + 1]
    assert np.array_equal(sa, sb, equal_nan=True)
    ra, rb = a.extras["loop_report"], b.extras["loop_report"]
    for f in dataclasses.fields(ra):
        if f.name != "seconds":    # the timings of the run that made it
            assert np.array_equal(np.asarray(getattr(ra, f.name)), np.asarray(getattr(rb, f.name))), f.name


def _same_result(a, b):
    """Two results of the same settings are the same motion, loop included."""
    _same_loop(a, b)
    assert a.stages == b.stages
    for m, n in ((a.motion, b.motion), (a.base_motion, b.base_motion)):
        assert np.array_equal(m.rotations, n.rotations) and np.array_equal(m.translations, n.translations)


def _fresh(walk, reaction, s):
    hurt_loop.CACHE.clear()
    return pipeline.make_it_hurt(walk, reaction, s)


def test_a_rebake_that_changes_other_settings_reuses_the_loop(clips):
    walk, reaction = clips
    first = _fresh(walk, reaction, BASE)
    assert (hurt_loop.CACHE.hits, hurt_loop.CACHE.misses) == (0, 1)
    for changes in ({"hand": "left"}, {"hunch": 0.0}, {"feet": "blended"}):
        s = dataclasses.replace(BASE, **changes)
        hits = hurt_loop.CACHE.hits
        again = pipeline.make_it_hurt(walk, reaction, s)
        assert hurt_loop.CACHE.hits == hits + 1, changes
        _same_loop(again, first)
    # and the whole result made from scratch is that one
    _same_result(_fresh(walk, reaction, s), again)


@pytest.mark.parametrize("changes", [{"seed": 3}, {"loop_threshold": 80.0}, {"loop_delta": 300.0},
                                     {"loop_blend_frames": 8}, {"stationary_seconds": 3.5},
                                     {"loop_range": (740, 800)}])
def test_a_changed_loop_setting_never_reuses_an_entry(clips, changes):
    walk, reaction = clips
    _fresh(walk, reaction, BASE)
    s = dataclasses.replace(BASE, **changes)
    misses = hurt_loop.CACHE.misses
    cached = pipeline.make_it_hurt(walk, reaction, s)
    assert hurt_loop.CACHE.misses == misses + 1
    _same_result(cached, _fresh(walk, reaction, s))


def test_a_changed_clip_never_reuses_an_entry(clips):
    walk, reaction = clips
    base = _fresh(walk, reaction, BASE)
    at = int(base.loop_frames[len(base.loop_frames) // 2])    # a source frame the loop shows
    edited = reaction.copy()
    edited.rotations[at, 3] = -edited.rotations[at, 3]         # the same rotation, the other sign
    renamed = reaction.replace(name="another take")
    for clip in (edited, renamed):
        misses = hurt_loop.CACHE.misses
        cached = pipeline.make_it_hurt(walk, clip, BASE)
        assert hurt_loop.CACHE.misses == misses + 1
        _same_result(cached, _fresh(walk, clip, BASE))
        _fresh(walk, reaction, BASE)


def test_what_a_bake_gets_is_a_copy(clips):
    walk, reaction = clips
    first = _fresh(walk, reaction, BASE)
    keep = first.loop_frames.copy(), first.extras["loop_report"].frames.copy()
    first.loop_frames[:] = 0
    first.extras["loop_report"].frames[:] = 0
    again = pipeline.make_it_hurt(walk, reaction, BASE)
    assert hurt_loop.CACHE.hits == 1
    assert np.array_equal(again.loop_frames, keep[0]) and np.array_equal(again.extras["loop_report"].frames, keep[1])


class _Knobs:
    """Settings-like: plain fields and one that is not."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def test_the_memo_compares_what_was_read_and_stays_bounded(clips):
    _, reaction = clips
    calls = []

    def fn(motion, n, knobs):
        calls.append(n)
        return [n * knobs.gain] if knobs.use_gain else [n]

    m = memo.Memo(size=2)
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=False, gain=2.0),)) == [1]
    # gain was not read: another gain is the same call; use_gain was read: another one is not
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=False, gain=5.0),)) == [1] and calls == [1]
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=True, gain=5.0),)) == [5.0] and calls == [1, 1]
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=True, gain=-0.0),)) == [-0.0]
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=True, gain=0.0),)) == [0.0] and len(calls) == 4
    assert len(m) == 2                                  # the oldest were dropped
    out = m.call(fn, reaction, (1,), (_Knobs(use_gain=True, gain=0.0),))
    assert len(calls) == 4 and m.hits == 2
    out.append("edited")                                # the caller's copy, not the cache's
    assert m.call(fn, reaction, (1,), (_Knobs(use_gain=True, gain=0.0),)) == [0.0]
    # a read of something that is not a plain value: computed every time, never kept
    m.clear()
    for _ in range(2):
        m.call(fn, reaction, (2,), (_Knobs(use_gain=True, gain=np.array([1.0])),))
    assert len(m) == 0 and m.misses == 2
    # every array of the clip and its facts count
    d = memo.motion_digest(reaction)
    shifted = reaction.copy()
    shifted.skeleton.offsets[2, 1] += 1e-12
    assert memo.motion_digest(shifted) != d
    assert memo.motion_digest(reaction.replace(fps=29.97)) != d
    assert memo.motion_digest(reaction.copy()) == d
