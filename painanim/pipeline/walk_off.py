"""The walk the return blends into (docs/design.md §6, §9), shared by ``lower_return``
and ``return``.

The walk restarts from where the walk clip's forward walking stretch is steady, its
playback speed ramping from 0 to 1 over ``walk_restart_seconds`` (the ramp's advance is a
whole number of frames, so afterwards the walk shows the clip's own frames), aligned
(ground plane and heading) on the last hurt pose; turns that only the walk clip makes
are left out of its automatic range (:func:`walk.walking_range`).  ``walk_off_heading =
"clip"`` (the default) plays the walk's own heading from the hurt pose on; with
``"approach"`` and the ``ground`` alignment it turns, path and facing together
(:func:`walk.steer`), onto the approach's heading over the restart (longer for a wide
turn, at most ``TURN_DEGREES_PER_SECOND``).  (The turn swings a planted foot about the
root; the planted-feet pass then corrects a slide that can make a knee jump, which is
why it is not the default.)  The lower body (root and legs) blends into it
first over ``return_seconds`` while the upper body holds the last hurt pose; once the
pain is below ``theta_upper`` the upper body follows over the same time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import blend as _blend
from .. import curves, quat, resample
from ..motion import Motion
from . import approach as _approach
from .alive import living_hold
from .context import Context, StagePart
from .sources import SourceFrames
from .walk import HEADING_SECONDS, restart_times, steer, walk_heading, walk_source

TURN_DEGREES_PER_SECOND = 60.0   # the walk-off turns onto the approach's heading no faster than this


@dataclass(frozen=True)
class WalkOff:
    """Everything after the hurt: ``num_frames`` = lower_return + return frames."""

    hold: Motion            # the last hurt pose, kept alive
    walk: Motion            # the restarting walk, aligned on it (``PainResult.walk_aligned``)
    weights: np.ndarray     # (n, J): the walk's weight per frame and joint
    sources: SourceFrames
    lower_frames: int       # frames of lower_return

    @property
    def num_frames(self) -> int:
        return self.hold.num_frames

    def stage(self, name: str, first: int, stop: int, root_joint: int) -> StagePart:
        """Frames ``first .. stop-1`` of the walk-off as the stage ``name``."""
        sl = slice(first, stop)
        idx = np.arange(first, stop)
        hold = self.hold.take(idx)
        motion = _blend.blend_postures(hold, self.walk.take(idx), self.weights[sl], root_joint=root_joint)
        motion = upright_upper_body(motion, hold, self.weights[sl], root_joint)
        src = SourceFrames(*(getattr(self.sources, c)[sl].copy() for c in SourceFrames.columns()))
        return StagePart(name, motion, src)


def _yaw_part(q: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The turn about ``up`` of rotations ``q (..., 4)`` (their swing-twist twist)."""
    w = q[..., :1]
    v = np.sum(q[..., 1:] * up, axis=-1, keepdims=True) * up
    t = np.concatenate((w, v), axis=-1)
    n = np.linalg.norm(t, axis=-1, keepdims=True)
    return np.where(n > 1e-9, t / np.maximum(n, 1e-300), quat.identity(q.shape[:-1]))


def upright_upper_body(motion: Motion, hold: Motion, weights: np.ndarray, root_joint: int) -> Motion:
    """``motion`` (the walk-off's blend of ``hold`` and the walk by ``weights``) with the
    upper body standing on the hips as the hurt pose stood, not tipped with the walk's
    pelvis: each upper-body joint hanging off the lower body (the first spine joint)
    gets the turn that takes its world rotation back to the hold's, turned only by the
    heading change of its parent, in proportion to how much the upper body is still the
    hold's (``1 - weight``).  A clip whose pelvis pitches another way than the walk's
    (LaFAN1's, against a retargeted walk) otherwise bends the held trunk forward by the
    difference when the legs blend into the walk (docs/design.md §3).  Rotations of
    those joints only; returns a new Motion, inputs not mutated."""
    sk = motion.skeleton
    lower = _blend.region_weights(sk, "lower") >= 1.0
    joints = [j for j in range(len(sk)) if not lower[j] and sk.parents[j] >= 0 and lower[sk.parents[j]]]
    keep = 1.0 - weights[:, joints].min(axis=1) if joints else np.zeros(len(weights))
    if not joints or not np.any(keep > 0):
        return motion
    up = motion.up_vector
    on = np.flatnonzero(keep > 0)        # frames of the walk alone are left exactly as they are
    _, g_res = motion.take(on).forward_kinematics()
    _, g_hold = hold.take(on).forward_kinematics()
    rot = motion.rotations.copy()
    for j in joints:
        p = sk.parents[j]
        turn = quat.mul(g_res[:, p], quat.conjugate(g_hold[:, p]))       # the parent's change, world
        target = quat.mul(_yaw_part(quat.canonical(turn), up), g_hold[:, j])
        full = quat.mul(quat.conjugate(g_res[:, p]), target)             # the local that gives it
        rot[on, j] = quat.normalize(quat.slerp(rot[on, j], full, keep[on]))
    return motion.replace(rotations=rot)


def _weights(ctx: Context, n_tail: int, n_lower: int) -> np.ndarray:
    """The walk's weight: the lower body ramps in from the first frame, the upper body
    from frame ``n_lower``, each over ``schedule.upper_blend`` frames."""
    n_up = ctx.schedule.upper_blend
    lower = np.asarray(_blend.region_weights(ctx.reaction.skeleton, "lower"), dtype=float)
    upper = 1.0 - lower
    r_ret = curves.ratio(ctx.settings.blend_curve, n_up)
    ramp_low = np.ones(n_tail)
    ramp_low[:min(n_up, n_tail)] = r_ret[:n_tail]
    ramp_up = np.zeros(n_tail)
    ramp_up[n_lower:n_lower + n_up] = r_ret
    ramp_up[n_lower + n_up:] = 1.0
    return ramp_low[:, None] * lower[None] + ramp_up[:, None] * upper[None]


def _turn(ctx: Context, aligned: Motion) -> np.ndarray:
    """``(n,)`` radians to :func:`walk.steer` the aligned walk-off by (see the module
    docstring); zeros with ``walk_off_heading = "clip"`` or an alignment other than
    ``ground``."""
    s, sch, rg = ctx.settings, ctx.schedule, ctx.ranges
    n = aligned.num_frames
    if s.walk_off_heading != "approach" or s.align != "ground" or n < 2:
        return np.zeros(n)
    # The approach's heading at the hit, over a whole window (the walk as it would go on).
    half = int(round(HEADING_SECONDS * ctx.fps / 2.0))
    approach, _ = walk_source(ctx.walk, _approach.start(ctx), rg.walk_last, sch.approach + half, s.blend_curve,
                              rg.walk_cycle)
    goal = walk_heading(approach)[sch.approach - 1]
    own = walk_heading(aligned)
    wide = np.abs(_blend._wrap(goal - own[0]))
    n_turn = min(n, max(sch.restart, int(round(np.degrees(wide) / TURN_DEGREES_PER_SECOND * ctx.fps))))
    ramp = np.ones(n)
    ramp[:n_turn] = curves.ratio(s.blend_curve, n_turn)
    return ramp * _blend._wrap(goal - own[0])


def prepare(ctx: Context, last_two: Motion, n_lower: int, last_reaction_frame: int) -> WalkOff:
    """The walk-off after the hurt part's last two frames ``last_two``: ``n_lower``
    frames of lower_return, then the return and ``schedule.final_walk`` frames of plain
    walk.  What the walk blends away from is the last hurt pose kept alive
    (:func:`alive.living_hold`), not a frozen frame."""
    last_pose = last_two.frames(1, 2)
    s, sch, rg = ctx.settings, ctx.schedule, ctx.ranges
    n_tail = n_lower + sch.full_return + sch.final_walk
    times = restart_times(n_tail, sch.restart, s.blend_curve)
    need = int(np.ceil(times[-1])) + 2
    walk_out, walk_out_src = walk_source(ctx.walk, rg.walk_start, rg.walk_last, need, s.blend_curve, rg.walk_cycle)
    aligned = _blend.align(resample.sample(walk_out, times), 0, last_pose, 0, s.align)
    aligned = steer(aligned, _turn(ctx, aligned))
    weights = _weights(ctx, n_tail, n_lower)
    sources = SourceFrames.empty(n_tail)
    near = np.clip(np.round(times).astype(np.int64), 0, len(walk_out_src) - 1)
    sources.walk[:] = walk_out_src[near, 0]
    sources.walk_in[:] = walk_out_src[near, 1]
    sources.reaction[np.nonzero(weights.min(axis=1) < 1.0)[0]] = float(last_reaction_frame)
    return WalkOff(living_hold(last_two, n_tail), aligned, weights, sources, n_lower)
