"""The whole pain timeline (paper §5, §9; docs/design.md §6, §7, §9) on real clips.

Every quality figure is recomputed here from ``result.motion`` and ``result.stages``
(and from the clips, prepared here again: the walk retargeted onto the boxing skeleton,
both at 30 fps), then compared with ``result.report``.  The clips: the CMU walk and the
three Bandai walks as the walk, the boxing hit/stagger/fall/get-up clip as the
reaction, default settings, in file space and in Blender space.

"Around a transition" is defined as in ``painanim.pipeline.quality_figures``: the
result frames from 0.25 s before the transition's first frame to 0.25 s after the end
of its blend, and, in each source clip, every source frame within 0.25 s of a frame
those result frames come from (``extras["source_frames"]``, which is itself checked
against the motion below).
"""

import numpy as np
import pytest
from clips import read_clip as _read

from painanim import anatomy, blend, pipeline, reach, resample, retarget, space
from painanim.motiongraph import variation
from painanim.pipeline import posture
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
WALKS = {
    "cmu": "cmu/cmu_131_01_start_walk_stop.bvh",
    "bandai_normal": "bandai/bandai_d2_walk_normal.bvh",
    "bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh",
    "bandai_tired": "bandai/bandai_d1_walk_tired.bvh",
}
FPS = 30.0
BODY = ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return")
HAND = ("hand_reach", "hand_hold", "hand_release")
WIN = int(round(0.25 * FPS))
PLANTED_DEGREES = 20.0   # the planted feet re-pose the hurt loop's legs (16 deg on the boxing loop)
POP_LIMIT = 1.5


@pytest.fixture(scope="module")
def clips():
    out = {"boxing": _read(BOXING)}
    out.update({k: _read(v) for k, v in WALKS.items()})
    return out


class Run:
    """One make_it_hurt run and the clips prepared independently of it."""

    def __init__(self, walk, boxing, settings=None):
        self.inputs = (walk, boxing)
        self.result = pipeline.make_it_hurt(walk, boxing, settings)
        self.W = resample.resample(retarget.retarget(walk, boxing.skeleton), FPS)
        self.R = resample.resample(boxing, FPS)
        self.cm = 0.01 if boxing.unit == "m" else 1.0  # the boxing file is in cm
        self.pos = self.result.motion.world_positions()

    def stage(self, name):
        return self.result.stage(name)


def _space(motion, which):
    return space.to_blender(motion) if which == "blender" else motion


@pytest.fixture(scope="module")
def runs(clips):
    out = {}
    for name in WALKS:
        for which in ("file", "blender"):
            out[name, which] = Run(_space(clips[name], which), _space(clips["boxing"], which))
    return out


RUN_KEYS = [(n, w) for n in WALKS for w in ("file", "blender")]


# -- independent measurements ---------------------------------------------------------------

def _jumps(pos):
    return np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)


def _source_ref(jumps, frames, win):
    frames = np.asarray(frames, dtype=float)
    frames = np.unique(np.round(frames[np.isfinite(frames)]).astype(int))
    best = 0.0
    for f in frames:
        lo, hi = max(0, f - win), min(len(jumps), f + win)  # jumps lo .. hi-1 join frames lo .. hi
        if hi > lo:
            best = max(best, float(jumps[lo:hi].max()))
    return best


def _arm_joints(run):
    sk = run.result.motion.skeleton
    side = run.result.report.hand
    return set(sk.descendants(anatomy.arm_joints(sk, side)[0]))


def _match_source(run, frames, candidates, joints):
    """For each result frame, the source frame (of ``candidates``) whose local rotations of
    ``joints`` are those of the result exactly, or -1."""
    q = run.result.motion.rotations[frames][:, joints]
    src = run.R.rotations[candidates][:, joints]
    d = np.abs(np.abs(np.einsum("fjk,cjk->fcj", q, src)) - 1.0).max(axis=2)  # |q.p| = 1 for one rotation
    best = d.argmin(axis=1)
    return np.where(d[np.arange(len(frames)), best] < 1e-9, np.asarray(candidates)[best], -1)


def _varied_joints(run):
    """The joints the hurt loop's variation rocks (the trunk: motiongraph.variation.TRUNK)."""
    sk = run.result.motion.skeleton
    roles = anatomy.detect_roles(sk)
    return {j for r in variation.TRUNK if (j := anatomy.role_index(sk, r, roles)) is not None}


def _planted_joints(run):
    """The legs (each thigh and every joint below it): the planted-feet pass re-poses them
    in the hurt loop to hold a planted foot still (docs/design.md §9)."""
    sk = run.result.motion.skeleton
    roles = anatomy.detect_roles(sk)
    return {j for side in "lr" if (t := anatomy.role_index(sk, f"thigh_{side}", roles)) is not None
            for j in sk.descendants(t)}


def _loop_source_frames(run):
    """The hurt loop's source frames read off the motion: natural frames whose timing is
    not varied play a reaction frame exactly (every joint but the root, the reaching arm
    and the trunk the variation rocks, the legs the planted feet re-pose); -1 inside
    blends and between two frames."""
    _, first, last = run.stage("hurt_loop")
    sk = run.result.motion.skeleton
    skip = _arm_joints(run) | _varied_joints(run) | _planted_joints(run)
    joints = [j for j in range(1, len(sk)) if j not in skip]
    lo, hi = run.result.report.loop_range
    return _match_source(run, np.arange(first, last + 1), np.arange(lo, hi + 1), joints)


def _loop_played(run):
    """``(n,)`` float: the hurt loop's source position read off the motion: the reaction
    frame it plays exactly (:func:`_loop_source_frames`), or, where its timing is varied,
    the position between two reaction frames it plays (the sources' record, checked
    against the source sampled there on the same joints); -1 inside blends."""
    _, first, last = run.stage("hurt_loop")
    seen = _loop_source_frames(run).astype(float)
    src = run.result.extras["source_frames"][first:last + 1]
    pos = src[:, pipeline.REACTION_A]
    tween = np.nonzero((seen < 0) & np.isnan(src[:, pipeline.REACTION_B]) & (pos != np.round(pos)))[0]
    if len(tween):
        sk = run.result.motion.skeleton
        skip = _arm_joints(run) | _varied_joints(run) | _planted_joints(run)
        joints = [j for j in range(1, len(sk)) if j not in skip]
        q = run.result.motion.rotations[first + tween][:, joints]
        p = resample.sample(run.R, pos[tween]).rotations[:, joints]
        ok = np.abs(np.abs(np.sum(q * p, -1)) - 1.0).max(axis=1) < 1e-9
        seen[tween[ok]] = pos[tween[ok]]
    return seen


def _blend_length(run, name):
    s = PainSettings()
    r = run.result
    release = r.stage("hand_release")
    n = {"impact": round(s.blend_seconds * FPS), "lower_return": round(s.return_seconds * FPS),
         "return": max(round(s.return_seconds * FPS), release[2] - release[1] + 1),
         "loop_transition": max(s.loop_blend_frames, round(s.loop_blend_seconds * FPS)),
         "walk_cycle_jump": round(0.2 * FPS)}
    if name in ("hand_reach", "hand_release"):
        st = r.stage(name)
        return st[2] - st[1] + 1
    if name == "recovery":
        # It may start with one more motion-graph transition (to the graph's exit).
        src = r.extras["source_frames"]
        first = r.stage("recovery")[1]
        inside = np.isfinite(src[first:, pipeline.REACTION_B])
        return int(np.argmin(inside)) if not inside.all() else len(inside)
    return n.get(name, 0)


def _transitions(run):
    r = run.result
    out = [(name, first) for name, first, last in r.stages if name != "approach" and last >= first]
    loop_first = run.stage("hurt_loop")[1]
    lf = np.asarray(r.loop_frames)
    out += [("loop_transition", loop_first + k) for k in np.nonzero(lf[1:] != lf[:-1] + 1)[0] + 1]
    src = r.extras["source_frames"]
    inside = np.isfinite(src[:, pipeline.WALK_B])
    out += [("walk_cycle_jump", int(k)) for k in np.nonzero(inside[1:] & ~inside[:-1])[0] + 1]
    return out


def _every_frame(run):
    """The transition rule around every frame: the step from frame f to f+1 over the
    largest source jump near the source frames of the result frames within WIN of f
    (and of f+1: the stricter of the two)."""
    jr = _jumps(run.pos)
    clips = {0: _jumps(run.W.world_positions()), 2: _jumps(run.R.world_positions())}
    src = run.result.extras["source_frames"]
    near = np.zeros(len(src))
    for g in range(len(src)):
        for c, jumps in ((0, clips[0]), (1, clips[0]), (2, clips[2]), (3, clips[2])):
            if np.isfinite(src[g, c]):
                x = int(round(src[g, c]))
                near[g] = max(near[g], jumps[max(0, x - WIN):x + WIN].max())
    ref = np.array([near[max(0, g - WIN):g + WIN + 1].max() for g in range(len(src))])
    return jr / np.minimum(ref[:-1], ref[1:])


def _pops(run):
    jr = _jumps(run.pos)
    jw = _jumps(run.W.world_positions())
    jre = _jumps(run.R.world_positions())
    src = run.result.extras["source_frames"]
    rows = []
    for name, first in _transitions(run):
        lo, hi = max(0, first - WIN), min(len(run.pos) - 1, first + _blend_length(run, name) + WIN)
        ref = max(_source_ref(jw, src[lo:hi + 1, :2].ravel(), WIN), _source_ref(jre, src[lo:hi + 1, 2:].ravel(), WIN))
        rows.append((name, first, float(jr[lo:hi].max()), ref))
    return rows


# -- the timeline's shape ----------------------------------------------------------------------

@pytest.mark.parametrize("key", RUN_KEYS)
def test_stages_follow_the_script(runs, key):
    r = runs[key].result
    F = r.motion.num_frames
    names = [s[0] for s in r.stages]
    assert sorted(names) == sorted(BODY + HAND)
    body = [s for s in r.stages if s[0] in BODY]
    assert [s[0] for s in body] == list(BODY)
    # Body stages partition the frames, in order; only the recovery may be empty.
    assert body[0][1] == 0 and body[-1][2] == F - 1
    for (n0, _, l0), (n1, f1, l1) in zip(body, body[1:]):
        assert f1 == l0 + 1, (n0, n1)
        assert l1 >= f1 or n1 == "recovery"
    reach, hold, release = (r.stage(n) for n in HAND)
    assert r.stage("impact")[1] <= reach[1] and hold[1] == reach[2] + 1 and release[1] == hold[2] + 1
    assert release[1] == r.stage("return")[1] and release[2] < F - 1
    assert [s[1] for s in r.stages] == sorted(s[1] for s in r.stages)
    assert r.report.stages == [list(s) for s in r.stages]
    assert r.motion.fps == FPS and r.motion.skeleton.names == runs[key].R.skeleton.names


@pytest.mark.parametrize("key", RUN_KEYS)
def test_source_frames_are_what_the_motion_shows(runs, key):
    """extras["source_frames"] (used for "around") checked against the motion: on frames
    made of one source frame, every joint but the root and the reaching arm has that
    frame's local rotations exactly."""
    run = runs[key]
    r = run.result
    src = r.extras["source_frames"]
    sk = r.motion.skeleton
    joints = [j for j in range(1, len(sk)) if j not in _arm_joints(run)]
    q = r.motion.rotations[:, joints]
    # The hurt loop's variation rocks the trunk (by at most SWAY_DEGREES in all): there
    # the other joints are checked exactly and the trunk within that.
    # The legs there are re-posed by the planted feet (within PLANTED_DEGREES).
    _, lo, hi = run.stage("hurt_loop")
    rocked = np.zeros((len(src), len(joints)), dtype=bool)
    rocked[lo:hi + 1] = np.isin(joints, list(_varied_joints(run)))
    planted = np.zeros_like(rocked)
    planted[lo:hi + 1] = np.isin(joints, list(_planted_joints(run)))
    checked = {"walk": 0, "reaction": 0}
    for clip, col, other, motion in (("walk", 0, 2, run.W), ("reaction", 2, 0, run.R)):
        f = src[:, col]
        only = np.isfinite(f) & np.isnan(src[:, col + 1]) & np.isnan(src[:, other]) & (f == np.round(f))
        idx = np.nonzero(only)[0]
        dot = np.clip(np.abs(np.sum(q[idx] * motion.rotations[f[idx].astype(int)][:, joints], -1)), 0.0, 1.0)
        d = np.where(rocked[idx] | planted[idx], 0.0, 1.0 - dot)
        assert d.max() < 1e-9, (clip, idx[np.argmax(d.max(1))])
        turn = np.degrees(2.0 * np.arccos(dot))
        assert turn[rocked[idx]].max(initial=0.0) <= variation.SWAY_DEGREES + 1e-6
        assert turn[planted[idx]].max(initial=0.0) <= PLANTED_DEGREES
        checked[clip] = len(idx)
    # Most frames are plain source frames (the rest are blends).
    assert checked["walk"] > 0.15 * len(src) and checked["reaction"] > 0.4 * len(src)


# -- the quality figures (docs/design.md §7), recomputed ------------------------------------------------

@pytest.mark.parametrize("key", RUN_KEYS)
def test_no_transition_pops(runs, key):
    run = runs[key]
    rows = _pops(run)
    kinds = {k for k, *_ in rows}
    assert {"impact", "hurt_loop", "recovery", "lower_return", "return", "hand_reach", "hand_hold",
            "hand_release", "loop_transition"} <= kinds
    worst = max(j / ref for _, _, j, ref in rows)
    for name, first, jump, ref in rows:
        assert ref > 0 and jump <= POP_LIMIT * ref, f"{name} at frame {first}: jump {jump:.2f} vs {ref:.2f}"
    rep = run.result.report
    assert rep.worst_pop_ratio == pytest.approx(worst, rel=1e-6)
    assert len(rep.transitions) == len(rows)
    # Around every frame too, not only the transitions: no elbow swinging round mid-hold.
    every = _every_frame(run)
    assert every.max() <= POP_LIMIT, f"frame {int(np.argmax(every))}: {every.max():.2f}"
    assert rep.worst_frame_ratio == pytest.approx(every.max(), rel=1e-6)


@pytest.mark.parametrize("key", RUN_KEYS)
def test_bone_lengths_are_the_rest_lengths(runs, key):
    run = runs[key]
    sk = run.result.motion.skeleton
    j = np.nonzero((sk.parents >= 0) & ~sk.position_channels)[0]
    lengths = np.linalg.norm(run.pos[:, j] - run.pos[:, sk.parents[j]], axis=-1)
    err = np.abs(lengths - np.linalg.norm(sk.offsets[j], axis=-1)).max()
    assert err < 1e-9 * run.result.motion.figure_height()
    assert run.result.report.bone_length_error == pytest.approx(err, abs=1e-9 * run.result.motion.figure_height())


def _struck_point(m, side):
    """The automatic impact point: on the side of the head the blow came from (the rear
    when no event was found), a head radius out from a head radius up the head joint."""
    if side == "back":
        return anatomy.default_impact_point(m)
    forward, left, up = anatomy.body_axes(m, None)   # None: the head
    r = anatomy.head_radius(m)
    return r * up + r * {"front": forward, "left": left, "right": -left}[side]


def _palm_errors(run, bone="head", point=None):
    m = run.result.motion
    side = run.result.report.hand
    world = m.forward_kinematics()
    point = _struck_point(m, run.result.report.impact_side) if point is None else np.asarray(point, dtype=float)
    target = reach.impact_target(m, bone, point, world)
    u, f, h = anatomy.arm_joints(m.skeleton, side)
    palm = reach.contact_positions(m, h, anatomy.palm_point(m, side), world)
    pos = world[0]
    arm_reach = np.linalg.norm(pos[:, f] - pos[:, u], axis=-1) + np.linalg.norm(palm - pos[:, f], axis=-1)
    reachable = np.linalg.norm(target - pos[:, u], axis=-1) <= 0.97 * arm_reach
    return np.linalg.norm(palm - target, axis=-1), reachable


@pytest.mark.parametrize("key", RUN_KEYS)
def test_palm_on_the_target_while_held(runs, key):
    run = runs[key]
    err, reachable = _palm_errors(run)
    _, first, last = run.stage("hand_hold")
    held = np.arange(first, last + 1)
    ok = held[reachable[held]]
    assert len(ok) > 0.9 * len(held)
    assert err[ok].max() < 1.0 * run.cm
    assert run.result.report.palm_error_max < 1.0 * run.cm
    assert abs(run.result.report.palm_error_max - err[ok].max()) < 0.01 * run.cm
    # Before the reach and after the release the hand is its own.
    assert err[: run.stage("hand_reach")[1]].min() > 3.0 * run.cm
    assert err[run.stage("hand_release")[2] + 1:].min() > 3.0 * run.cm


@pytest.mark.parametrize("key", RUN_KEYS)
def test_hurt_loop_is_the_loop_and_not_a_plain_repetition(runs, key):
    run = runs[key]
    r = run.result
    played = _loop_played(run)
    # Blends (0.2 s a transition, and the frame before one when the varied timing falls
    # between its two sides) aside, the loop plays its source frames.
    assert (played >= 0).mean() > 0.5
    seen = _loop_source_frames(run)
    natural = seen >= 0
    # A transition's first frame still shows where the old run was going (REACTION_B),
    # then the blend fades into the new run.
    _, first, last = run.stage("hurt_loop")
    cont = r.extras["source_frames"][first:last + 1, pipeline.REACTION_B]
    plain = natural & np.isnan(cont)
    np.testing.assert_array_equal(seen[plain], np.asarray(r.loop_frames)[plain])
    out_of_blends = (played >= 0) & np.isnan(cont)
    np.testing.assert_array_equal(np.round(played[out_of_blends]), np.asarray(r.loop_frames)[out_of_blends])
    starts = natural & np.isfinite(cont)
    assert np.all((seen[starts] == np.asarray(r.loop_frames)[starts]) | (seen[starts] == cont[starts]))
    lf = np.asarray(r.loop_frames)
    w = int(FPS)
    repeats = sum(np.array_equal(lf[t:t + w], lf[t + w:t + 2 * w]) for t in range(len(lf) - 2 * w + 1))
    assert repeats == 0 and r.report.loop_back_to_back_repeats == 0
    # On the motion itself: no second of it is the next second again.
    _, first, last = run.stage("hurt_loop")
    p = run.pos[first:last + 1]
    rel = p - p[:, :1]
    for t in range(len(rel) - 2 * w + 1):
        assert np.abs(rel[t:t + w] - rel[t + w:t + 2 * w]).max() > 0.5 * run.cm
    assert len(np.nonzero(lf[1:] != lf[:-1] + 1)[0]) >= 2  # it does jump around


@pytest.mark.parametrize("key", RUN_KEYS)
def test_after_the_full_return_the_motion_is_the_aligned_walk(runs, key):
    run = runs[key]
    r = run.result
    lr = run.stage("lower_return")[1]
    done = r.report.full_return_frame
    assert done == r.stage("hand_release")[2] + 1 or done == r.stage("return")[1] + round(FPS)
    walk = r.walk_aligned.world_positions()
    n = r.motion.num_frames - done
    assert n >= round(PainSettings().final_walk_seconds * FPS)
    err = np.abs(run.pos[done:] - walk[done - lr: done - lr + n]).max()
    assert err < 1e-9 * r.motion.figure_height()
    assert r.report.final_walk_error < 1e-9 * r.motion.figure_height()
    # ... and the aligned walk is the walk: its plain frames are the clip's frames.
    src = r.extras["source_frames"][done:, 0]
    plain = np.isnan(r.extras["source_frames"][done:, 1])
    sk = r.motion.skeleton
    q = r.walk_aligned.rotations[done - lr: done - lr + n][plain][:, 1:]
    d = np.abs(np.abs(np.sum(q * run.W.rotations[src[plain].astype(int)][:, 1:], -1)) - 1.0)
    assert d.max() < 1e-9 and plain.sum() > 0.5 * n and len(sk) == q.shape[1] + 1


# -- the decay (§9) --------------------------------------------------------------------------------

@pytest.mark.parametrize("key", [("cmu", "file"), ("bandai_normal", "blender")])
def test_lower_body_follows_the_loop_until_theta_lower(runs, key):
    run = runs[key]
    r = run.result
    sk = r.motion.skeleton
    lower = [j for j in range(1, len(sk)) if blend.region_weights(sk, "lower")[j] == 1.0]
    _, first, last = run.stage("hurt_loop")
    played = _loop_played(run)
    nat = np.nonzero((played >= 0) & np.isnan(r.extras["source_frames"][first:last + 1, pipeline.REACTION_B]))[0]
    assert len(nat) > 0.5 * (last - first + 1)
    shown = resample.sample(run.R, played[nat]).rotations[:, lower]
    dot = np.clip(np.abs(np.sum(r.motion.rotations[first + nat][:, lower] * shown, -1)), 0.0, 1.0)
    legs = np.isin(lower, list(_planted_joints(run)))
    assert (1.0 - dot[:, ~legs]).max(initial=0.0) < 1e-9
    # the legs, re-posed to hold planted feet, within a few degrees of the loop's
    assert np.degrees(2.0 * np.arccos(dot[:, legs])).max() <= PLANTED_DEGREES
    # No walk anywhere in the body from the end of the impact blend to the lower return.
    src = r.extras["source_frames"]
    blend_end = run.stage("impact")[1] + round(PainSettings().blend_seconds * FPS)
    assert np.all(np.isnan(src[blend_end:run.stage("lower_return")[1], :2]))
    # While the legs walk off, the upper body (but the reaching arm) stays in the last
    # hurt pose, within a few degrees, and is never frozen (docs/design.md §8: no group of
    # joints below 1 deg/s for more than 0.25 s) nor stopped dead at the stage's start.
    _, f0, f1 = run.stage("lower_return")
    upper = [j for j in range(len(sk)) if j not in lower and j != 0 and j not in _arm_joints(run)]
    q = r.motion.rotations[f0 - 2:f1 + 1, upper]
    off = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q[2:] * q[1:2], -1)), 0, 1)))
    # (the protective hunch, docs/design.md §6, bends the trunk on top)
    assert off.max() < 20.0 + posture.HUNCH_DEGREES * max(posture.SHARES.values())
    step = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], -1)), 0, 1))) * FPS   # deg/s
    still = step.max(axis=1) < 1.0
    runs_still = np.diff(np.flatnonzero(np.diff(np.concatenate(([0], still, [0])))))[::2] if still.any() else [0]
    assert max(runs_still) / FPS <= 0.25
    # the first step of each joint carries the last hurt step on (not a dead stop)
    assert np.all(step[1] >= 0.5 * step[0] - 1.0)
    # The legs do change: they walk.
    legs = r.motion.rotations[f0:f1 + 1, lower]
    assert np.abs(np.abs(np.sum(legs * legs[:1], -1)) - 1.0).max() > 1e-3


def _ground_speed(run, first, last):
    g = list(run.result.motion.ground_axes)
    hip = run.result.motion.hips_index()
    root = run.pos[first:last + 1, hip][:, g]
    return np.linalg.norm(np.diff(root, axis=0), axis=-1) * FPS


@pytest.mark.parametrize("key", [("cmu", "file"), ("bandai_tired", "file")])
def test_the_walk_restarts_slowly(runs, key):
    run = runs[key]
    _, f0, _ = run.stage("lower_return")
    ramp = round(PainSettings().walk_restart_seconds * FPS)
    v = _ground_speed(run, f0, f0 + 2 * ramp)
    walking = _ground_speed(run, 0, run.stage("approach")[2]).mean()
    assert v[:3].mean() < 0.15 * walking
    assert v[ramp:].mean() > 0.6 * walking
    # It speeds up on the whole (a smoothed speed that does not fall back).
    k = 5
    smooth = np.convolve(v[: ramp + k], np.ones(k) / k, mode="valid")
    assert smooth[-1] > 3.0 * smooth[0]


def _run(clips, walk="cmu", which="file", **kw):
    return Run(_space(clips[walk], which), _space(clips["boxing"], which), PainSettings(**kw))


def test_pain_thresholds_set_the_stage_lengths(clips, runs):
    for kw in ({}, {"pain_decay": 11.0}, {"pain_strength": 1.5, "pain_decay": 6.0, "theta_lower": 0.5,
                                          "theta_upper": 0.25}):
        s = PainSettings(**kw)
        tau = s.pain_decay
        run = runs["cmu", "file"] if not kw else _run(clips, **kw)
        hit = run.stage("impact")[1]
        t_lower = tau * np.log(s.pain_strength / s.theta_lower)
        t_upper = tau * np.log(s.pain_strength / s.theta_upper)
        assert pipeline.pain_curve(s, t_lower) == pytest.approx(s.theta_lower)
        # P(t) = P0 exp(-t / tau) from the hit: the loop ends when it reaches theta_lower ...
        assert run.stage("hurt_loop")[2] == hit + round(t_lower * FPS) - 1
        # ... the upper body returns when it reaches theta_upper.
        lr = run.stage("lower_return")[1]
        assert run.stage("lower_return")[2] == max(hit + round(t_upper * FPS), lr + round(FPS)) - 1
        assert run.result.report.pain.t_lower == pytest.approx(t_lower)
        assert run.result.report.pain.t_upper == pytest.approx(t_upper)
    # Short pain: the minimum lengths hold.
    run = _run(clips, pain_decay=2.0)
    assert run.stage("hurt_loop")[2] - run.stage("hurt_loop")[1] + 1 == round(s.min_loop_seconds * FPS)
    assert run.stage("lower_return")[2] - run.stage("lower_return")[1] + 1 == round(s.min_lower_return_seconds * FPS)


def test_stationary_seconds_overrides_the_loop_length(clips):
    for seconds in (0.5, 6.0):
        run = _run(clips, stationary_seconds=seconds)
        _, first, last = run.stage("hurt_loop")
        assert last - first + 1 == round(seconds * FPS)
        assert len(run.result.loop_frames) == round(seconds * FPS)
    assert max(j / ref for *_, j, ref in _pops(run)) <= POP_LIMIT


# -- the defaults on the boxing clip --------------------------------------------------------------------

def test_hit_and_loop_found_on_the_boxing_clip(runs):
    for key in RUN_KEYS:
        rep = runs[key].result.report
        # The hit at about 20 s (detected: 19.83 s, frame 1983 of the 100 fps file).
        assert 19.5 <= rep.hit_seconds <= 20.3, rep.hit_seconds
        assert rep.hit_source_frame == round(rep.hit_seconds * 100)
        first, last = rep.loop_range
        # The seated stretch, about 24.5 s to 27.8 s.
        assert abs(first / FPS - 24.5) < 0.3 and abs(last / FPS - 27.8) < 0.3, (first / FPS, last / FPS)
    run = runs["cmu", "file"]
    print(f"hit: frame {run.result.report.hit_source_frame} of the boxing file "
          f"({run.result.report.hit_seconds:.2f} s); loop {run.result.report.loop_range} at 30 fps")


def test_the_defaults_tell_the_story(runs):
    """Walk, hit, stagger, fall, the seated hurt loop holding the head, get up, legs walk
    off while the hand still holds the head, release, walk."""
    run = runs["cmu", "file"]
    r = run.result
    m = r.motion
    up = m.up_index
    hip = m.hips_index()
    sk = m.skeleton
    feet = [sk.index(n) for n in ("LeftAnkle", "RightAnkle", "LeftToes", "RightToes")]
    height = run.pos[:, hip, up] - run.pos[:, feet, up].min(axis=1)
    stand = np.median(height[r.stage("approach")[1]:r.stage("approach")[2] + 1])

    def at(name, part=slice(None)):
        _, a, b = r.stage(name)
        return height[a:b + 1][part]

    assert at("approach", slice(10, None)).min() > 0.85 * stand  # walking upright (the CMU walk rises from a dip)
    assert at("impact", slice(-5, None)).max() < 0.5 * stand    # on the floor at the end of the fall
    assert at("hurt_loop").max() < 0.5 * stand                  # seated throughout the loop
    assert at("recovery", slice(-10, None)).min() > 0.8 * stand  # up again
    assert at("lower_return").min() > 0.8 * stand and at("return").min() > 0.8 * stand
    # The legs walk off: the root moves away during the lower return and the return.
    g = list(m.ground_axes)
    _, a, _ = r.stage("lower_return")
    assert np.linalg.norm(run.pos[-1, hip, g] - run.pos[a, hip, g]) > 80.0 * run.cm
    # The hand holds the head from the reach to the release, not before or after.
    err, _ = _palm_errors(run)
    _, h0, h1 = r.stage("hand_hold")
    assert np.median(err[h0:h1 + 1]) < 0.5 * run.cm
    stages = {name: (a, b, (b - a + 1) / FPS) for name, a, b in r.stages}
    print("stages (first, last, seconds):", stages)
    assert 1.0 <= stages["hurt_loop"][2] <= 4.0 and stages["recovery"][2] > 2.0
    assert 13.0 <= m.num_frames / FPS <= 22.0


# -- settings ---------------------------------------------------------------------------------------------

def test_same_seed_same_frames_other_seed_other_loop(clips, runs):
    a = runs["cmu", "file"].result
    b = _run(clips, seed=0).result
    np.testing.assert_array_equal(a.motion.rotations, b.motion.rotations)
    np.testing.assert_array_equal(a.motion.translations, b.motion.translations)
    assert a.stages == b.stages
    c = _run(clips, seed=7).result
    assert not np.array_equal(a.loop_frames, c.loop_frames)
    assert a.report.loop.frames_sha1 != c.report.loop.frames_sha1
    _, first, last = a.stage("hurt_loop")
    assert np.abs(a.motion.rotations[first:last + 1] - c.motion.rotations[first:last + 1]).max() > 1e-3


def test_impact_bone_as_role_or_name(clips, runs):
    a = runs["cmu", "file"].result
    b = _run(clips, impact_bone="Head").result
    np.testing.assert_allclose(a.motion.rotations, b.motion.rotations, atol=1e-12)
    point = (0.0, 5.0, -12.0)  # on the chest's frame, towards the back
    runs_chest = [_run(clips, impact_bone=bone, impact_point=point) for bone in ("chest", "Chest")]
    np.testing.assert_allclose(runs_chest[0].result.motion.rotations, runs_chest[1].result.motion.rotations,
                               atol=1e-12)
    run = runs_chest[0]
    assert run.result.report.impact_bone == "Chest"
    err, reachable = _palm_errors(run, "Chest", point)
    _, h0, h1 = run.stage("hand_hold")
    held = np.arange(h0, h1 + 1)
    held = held[reachable[held]]
    assert len(held) > 0 and err[held].max() < 1.0 * run.cm
    with pytest.raises(ValueError, match="impact_point"):
        _run(clips, impact_bone="chest")
    with pytest.raises(ValueError, match="impact_bone"):
        _run(clips, impact_bone="tail")


def _held_elbow_step_ratio(run, elbow, window=6):
    """Largest step of ``elbow`` during the hold over the largest step of any joint of
    the motion the hand was put on, within ``window`` frames of it."""
    pos = run.result.motion.world_positions()[:, run.result.motion.skeleton.index(elbow)]
    body = np.linalg.norm(np.diff(run.result.base_motion.world_positions(), axis=0), axis=-1).max(axis=1)
    _, h0, h1 = run.stage("hand_hold")
    steps = np.linalg.norm(np.diff(pos[h0:h1 + 1], axis=0), axis=-1)
    near = np.array([body[max(0, i - window):i + window + 1].max() for i in range(h0, h1)])
    return float((steps / near).max())


def test_left_and_auto_hand(clips, runs):
    right = runs["cmu", "file"].result
    left = _run(clips, hand="left")
    assert left.result.report.hand == "left"
    sk = left.result.motion.skeleton
    assert set(left.result.report.hand_joints) <= {sk.names[j] for j in sk.descendants(sk.index("LeftShoulder"))}
    np.testing.assert_array_equal(left.result.motion.rotations[:, sk.index("RightShoulder")],
                                  left.result.base_motion.rotations[:, sk.index("RightShoulder")])
    err, reachable = _palm_errors(left)
    _, h0, h1 = left.stage("hand_hold")
    held = np.arange(h0, h1 + 1)
    assert err[held[reachable[held]]].max() < 1.0 * left.cm
    # The held arm's elbow moves with the body: no frame-to-frame swing round the
    # shoulder (the carried swivel's transport through nearly opposite axes turned it
    # 20-30 degrees a frame on the left arm, a 2x step).
    for run, elbow in ((left, "LeftElbow"), (runs["cmu", "file"], "RightElbow")):
        assert _held_elbow_step_ratio(run, elbow) <= 1.5, elbow
    auto = _run(clips, hand="auto")
    side = auto.result.report.hand
    assert side in ("left", "right")
    # "auto" takes the hand nearer the target when the reach starts ...
    base = auto.result.base_motion
    k = auto.stage("hand_reach")[1] + 1
    target = reach.impact_target(base, "head", anatomy.default_impact_point(base))[k]
    dist = {}
    for sd in ("left", "right"):
        h = anatomy.arm_joints(base.skeleton, sd)[2]
        dist[sd] = np.linalg.norm(reach.contact_positions(base, h, anatomy.palm_point(base, sd))[k] - target)
    # ... unless that hand cannot hold the struck side, which the other one then holds.
    reason = auto.result.report.impact_side_reason
    assert side == min(dist, key=dist.get) or f"the {side} hand holds it" in reason, reason
    np.testing.assert_array_equal(auto.result.motion.rotations,
                                  (right if side == "right" else left.result).motion.rotations)


def test_explicit_reaction_and_loop_ranges(clips):
    # Frames of the 100 fps file: from just before the hit, a loop late in the seated stretch.
    run = _run(clips, reaction_range=(1950, 3060), loop_range=(2550, 2760))
    rep = run.result.report
    assert rep.reaction_range == [585, 918] and rep.loop_range == [765, 828]
    r = run.result
    hit = run.stage("impact")[1]
    t_b = round(PainSettings().blend_seconds * FPS)
    ref = rep.loop_reference_frame
    assert run.stage("impact")[2] - hit + 1 == ref - 585
    assert r.loop_frames[0] == ref and np.all((r.loop_frames >= 765) & (r.loop_frames <= 828))
    # After the blend the impact shows the reaction from the given first frame.
    sk = r.motion.skeleton
    joints = [j for j in range(1, len(sk)) if j not in _arm_joints(run)]
    f = hit + t_b + 10
    d = np.abs(np.abs(np.sum(r.motion.rotations[f, joints] * run.R.rotations[585 + t_b + 10, joints], -1)) - 1)
    assert d.max() < 1e-9
    # The reaction ends on the given last frame, before the lower return.
    assert r.extras["source_frames"][run.stage("recovery")[2], 2] == 918
    assert max(j / ref for *_, j, ref in _pops(run)) <= POP_LIMIT
    # A loop range alone: the hit is still found.
    rep2 = _run(clips, loop_range=(2450, 2780)).result.report
    assert rep2.loop_range == [735, 834] and 19.5 <= rep2.hit_seconds <= 20.3


def test_explicit_walk_range_and_a_reaction_that_ends_seated(clips):
    # The CMU walk from 4 s to 6 s (120 fps file frames); the reaction cut at 27.8 s.
    run = _run(clips, walk_range=(480, 720), reaction_range=(1950, 2780))
    r = run.result
    assert r.report.walk_range == [120, 180] and r.report.reaction_range == [585, 834]
    src = r.extras["source_frames"]
    assert src[0, pipeline.WALK_A] == 120
    # The walk needed after the return is longer than 2 s: the gait cycle loops.
    a, b = r.report.walk_cycle
    assert 120 <= a < b <= 180 and b - a >= round(0.8 * FPS)
    assert np.isfinite(src[:, pipeline.WALK_B]).any()
    # The recovery ends with the reaction range, seated: the return starts from there.
    _, f0, f1 = run.stage("recovery")
    assert f1 < f0 or src[f1, pipeline.REACTION_A] == 834
    assert max(j / ref for *_, j, ref in _pops(run)) <= POP_LIMIT
    err, reachable = _palm_errors(run)
    _, h0, h1 = run.stage("hand_hold")
    held = np.arange(h0, h1 + 1)
    assert err[held[reachable[held]]].max() < 1.0 * run.cm


@pytest.mark.parametrize("bad, field", [
    ({"theta_upper": 0.5}, "theta_upper"),
    ({"theta_upper": 0.4}, "theta_upper"),
    ({"reaction_range": [2000, 2000]}, "reaction_range"),
    ({"reaction_range": [2500, 1000]}, "reaction_range"),
    ({"loop_range": [2600, 2600]}, "loop_range"),
    ({"walk_range": [10, 5]}, "walk_range"),
    ({"loop_range": []}, "loop_range"),
    ({"hand": "both"}, "hand"),
    ({"stationary_seconds": 0}, "stationary_seconds"),
    ({"blend_curve": "cubic"}, "blend_curve"),
])
def test_bad_settings_name_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        PainSettings.from_dict(bad)
    with pytest.raises(ValueError, match=field):
        PainSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in bad.items()}).validate()


def test_unknown_setting_and_ranges_that_do_not_fit(clips):
    with pytest.raises(ValueError, match="pain_decy"):
        PainSettings.from_dict({"pain_decy": 3.0})
    # past the end of the clip: the message states the clip's real span (3,070 frames at 100 fps)
    with pytest.raises(ValueError, match=r"reaction_range.*frames 0 \.\. 3069 at 100 fps"):
        _run(clips, reaction_range=(1950, 3070))
    with pytest.raises(ValueError, match="loop_range"):
        _run(clips, reaction_range=(1950, 3060), loop_range=(1000, 1200))   # before the hit
    with pytest.raises(ValueError, match="loop_range"):
        _run(clips, loop_range=(1000, 1200))          # the warm-up: no loop in it
    # A staggering loop range has no cycle at any threshold: every frame of it is looped
    # with a shorter tabu window (docs/design.md §5), and the report says so.
    stagger = _run(clips, loop_range=(2050, 2150)).result
    assert stagger.report.loop_range == [615, 645] and "no cycle" in stagger.report.loop_note
    assert np.all((stagger.loop_frames >= 615) & (stagger.loop_frames <= 645))
    s = PainSettings.from_dict({"seed": 3, "reaction_range": [1950, 3060], "arc": [1, 2, 3]})
    assert s.reaction_range == (1950, 3060) and PainSettings.from_dict(s.to_dict()) == s


def test_inputs_are_not_mutated(clips):
    walk, box = clips["bandai_normal"], clips["boxing"]
    before = [(m.translations.copy(), m.rotations.copy(), m.skeleton.offsets.copy()) for m in (walk, box)]
    s = PainSettings(seed=2)
    s_before = s.to_dict()
    pipeline.make_it_hurt(walk, box, s)
    for m, (t, q, o) in zip((walk, box), before):
        np.testing.assert_array_equal(m.translations, t)
        np.testing.assert_array_equal(m.rotations, q)
        np.testing.assert_array_equal(m.skeleton.offsets, o)
    assert s.to_dict() == s_before


def test_blender_space_gives_the_same_timeline(runs):
    rot = space.axis_conversion("-Z", "Y", "Y", "Z")
    for name in WALKS:
        a, b = runs[name, "file"], runs[name, "blender"]
        assert a.result.stages == b.result.stages
        np.testing.assert_array_equal(a.result.loop_frames, b.result.loop_frames)
        p = 0.01 * a.pos @ rot.T
        assert np.abs(p - b.pos).max() < 1e-6  # metres
        assert b.result.report.worst_pop_ratio == pytest.approx(a.result.report.worst_pop_ratio, rel=1e-4)
        assert b.result.report.palm_error_max < 0.01


def test_on_the_walks_skeleton_and_at_the_reactions_rate(clips):
    # The result on the 31-joint CMU skeleton (the boxing clip retargeted onto it).
    walk, box = clips["cmu"], clips["boxing"]
    r = pipeline.make_it_hurt(walk, box, PainSettings(skeleton="walk"))
    assert r.motion.skeleton.names == walk.skeleton.names and len(r.motion.skeleton) == 31
    assert r.report.worst_pop_ratio <= POP_LIMIT and r.report.bone_length_error < 1e-9
    cm = 1.0 / 5.644  # CMU units are about 5.6 cm
    assert r.report.palm_error_max < 1.0 * cm and 19.5 <= r.report.hit_seconds <= 20.3
    # At the reaction's own 100 fps: transitions blend over at least 0.2 s, not 6 frames.
    r = pipeline.make_it_hurt(walk, box, PainSettings(fps=None))
    assert r.motion.fps == 100.0 and r.report.worst_pop_ratio <= POP_LIMIT
    assert r.extras["loop_report"].blend_frames == 20
    assert r.stage("approach")[2] == 149 and r.report.palm_error_max < 1.0


def test_clips_in_different_spaces_are_refused(clips):
    with pytest.raises(ValueError, match="different spaces"):
        pipeline.make_it_hurt(space.to_blender(clips["cmu"]), clips["boxing"])


@pytest.mark.parametrize("fps", [30.0, 24.0, 25.0])
def test_a_range_may_end_on_the_clips_last_frame(clips, fps):
    """The boxing clip has frames 0 .. 3069 at 100 fps; a range ending there ends on the
    last output frame at any output rate (rounding once took it past the end)."""
    box = clips["boxing"]
    last = box.num_frames - 1
    r = pipeline.make_it_hurt(clips["cmu"], box, PainSettings(fps=fps, reaction_range=(1950, last)))
    prepared = resample.resample(box, fps)
    assert r.report.reaction_range[1] == prepared.num_frames - 1
    assert r.report.reaction_range[0] == round(1950 * fps / 100.0)
    walk = clips["cmu"]
    w = pipeline.make_it_hurt(walk, box, PainSettings(fps=fps, walk_range=(200, walk.num_frames - 1)))
    assert w.report.walk_range[1] == resample.resample(walk, fps).num_frames - 1
