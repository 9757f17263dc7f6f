"""The protective hunch (painanim/pipeline/posture.py, docs/design.md §6) on the sample
walk and the boxing clip: the trunk bends forward while the character walks off in pain,
in proportion to the pain, and is gone when the upper body is back in the walk."""

import numpy as np
import pytest
from clips import read_clip

from painanim import pipeline
from painanim import quality as Q
from painanim.pipeline import posture
from painanim.pipeline.schedule import pain_curve
from painanim.settings import PainSettings

CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"


@pytest.fixture(scope="module")
def runs():
    walk, box = read_clip(CMU), read_clip(BOXING)
    return {h: pipeline.make_it_hurt(walk, box, PainSettings(hunch=h)) for h in (0.0, 1.0)}


def _lean(result):
    return Q.facing_and_lean(Q.Clip(result.motion))[1]


def test_the_trunk_hunches_forward_while_walking_off_and_eases_with_the_pain(runs):
    on, off = runs[1.0], runs[0.0]
    body = [s for s in on.stages if s[0] in pipeline.BODY_STAGES]
    assert body == [s for s in off.stages if s[0] in pipeline.BODY_STAGES]   # the hand's timing may adapt
    lr, ret = on.stage("lower_return"), on.stage("return")
    upper_blend = int(round(PainSettings().return_seconds * on.motion.fps))
    gone = ret[1] + upper_blend
    extra = _lean(on) - _lean(off)
    # Before the walk-off and once the upper body is back: not a hair of difference.
    assert np.array_equal(on.base_motion.rotations[:lr[1]], off.base_motion.rotations[:lr[1]])
    assert np.array_equal(on.motion.rotations[gone:], off.motion.rotations[gone:])
    assert on.report.final_walk_error == off.report.final_walk_error == 0.0
    # Walking off: a forward hunch of 10-20 degrees of trunk lean at its height, smaller later.
    walking = extra[lr[1]:ret[1]]
    assert 10.0 <= walking.max() <= 20.0 and walking[1:].min() > 0.0
    assert extra[ret[1] + upper_blend // 2] < walking.max()
    rep_on, rep_off = on.report.quality, off.report.quality
    by = {s.stage: s for s in rep_on.stages}
    assert by["lower_return"].lean > {s.stage: s for s in rep_off.stages}["lower_return"].lean + 5.0
    # The hand still holds the head through it.
    assert on.report.palm_error_max * 1.7 / on.report.figure_height <= 0.01 + 1e-9


def test_the_weights_follow_the_pain(runs):
    res = runs[1.0]
    s = PainSettings()
    fps = res.motion.fps
    lr, ret = res.stage("lower_return"), res.stage("return")
    from painanim.pipeline import context

    prepared = context.same_space(read_clip(CMU), read_clip(BOXING), s)
    ctx = context.prepare(read_clip(CMU), read_clip(BOXING), s, prepared)
    w = posture.weights(ctx, res.motion.num_frames, lr[1], ret[1])
    ub = ctx.schedule.upper_blend
    assert not w[:lr[1]].any() and not w[ret[1] + ub:].any()
    assert w.max() <= 1.0
    # Between the ease-in and the ease-out, exactly the pain over the pain at the first steps.
    mid = np.arange(lr[1] + ub, ret[1])
    pain = pain_curve(s, (mid - ctx.schedule.approach) / fps)
    assert np.allclose(w[mid], pain / pain_curve(s, (lr[1] - ctx.schedule.approach) / fps))
    assert np.all(np.diff(w[mid]) <= 0)
    half = posture.weights(ctx.__class__(**{**ctx.__dict__, "settings": PainSettings(hunch=0.5)}),
                           res.motion.num_frames, lr[1], ret[1])
    assert np.allclose(half, 0.5 * w)
