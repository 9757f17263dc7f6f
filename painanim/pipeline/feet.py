"""Planted feet (docs/design.md §2, §8): a foot that stands in the clips stands in the result.

A blend mixes two clips' legs joint by joint.  Where each clip has a foot planted, but
not on the same spot (the walk's stance foot and the reaction's at the hit, the last
hurt pose and the restarting walk, two runs of the walk at a jump of its loop, two runs
of the reaction at a loop transition), the blended foot slides from one spot to the
other, and a root blended in a straight line over legs blended joint by joint lifts it
off the floor or sinks it in.  This pass, run on the body result before the hand IK,
takes that out:

- *Contacts* are found on the prepared clips (:func:`painanim.contacts.foot_contacts`:
  result skeleton, output rate, so the retarget is carried) and carried to every result
  frame through its source frames (:class:`.sources.SourceFrames`): a heel or toe is
  planted in the result where it is planted in every clip frame the legs are made of
  (in ``lower_return`` and ``return`` the legs are the walk's, and the held hurt pose's
  while the legs blend into the walk).  A foot that only some of those clips plant, or
  that rests within ``LAND_HEIGHT`` of its planted height and is slow, is planted once
  it is down: a blend into a clip that stands on a foot lands it, and a foot drifting
  just above the floor stops instead of being dragged.
- *Where it stays:* while a foot is planted its pivot (the ankle while the heel is down,
  else the toe joint) moves only as it moves in the sources: frame to frame, the step of
  the pivot in each source clip, turned by the heading between the result and that clip,
  mixed over the clips by their share of the frame (:func:`_column_weights`). What the
  result adds on top (the blend's slide, and its swivel of the foot about the up axis)
  is summed into an offset of the whole foot; where the result is one clip as it is, the
  offset does not change (and is zero if the stance started there).  A foot that both
  runs of one clip blended into each other plant (a jump of the walk's loop, a hurt
  loop's transition) stays put through the blend (their own small drifts, mixed, would
  add up), and so does one every clip plants where the walk does not feed the legs (the
  hurt loop: a take's drifts of a foot, played run after run, would creep several
  centimetres), its turn about the up axis too, but for its roll: while the clips lift
  its heel more than ``HEEL_LIFT`` off the planted toe, the ankle comes towards the toe
  along the foot as theirs does.  Its height and tilt are the sources' (both clips stand
  on one floor): a foot planted in every clip is put at their pivot height and foot
  pitch, a landed one is raised to its planted height (the feeding clips' own, mixed by
  their share: two rigs' ankles stand at different heights on one floor) if the blend
  sinks it.  A free foot the blend puts more than ``FLOOR_SLACK`` below its planted
  height and below where the clips put it (a crouched pose's legs blended joint by joint
  into the walk's swing it through the floor) is lifted by the difference; a clip's own
  dip (a toe through the floor on a frame of its swing) is left as it is.
- *Steps:* a planted foot left more than ``STEP_REACH`` from where the blend puts it
  steps there instead of being dragged or stretching the leg: over ``STEP_SECONDS`` it
  is free, leaving the held spot at rest (the offset that holds it, eased out) along an
  arc ``STEP_HEIGHT`` high that starts and ends flat; then it is planted afresh.  Away
  from the walk one foot steps at a time (not while the other is off the floor).
  ``SETTLE_SECONDS`` before the window ends, and before the walk takes the legs (a hurt
  loop going straight into the walk-off), a foot held more than ``SETTLE_REACH`` off
  steps back, so the offsets are gone before they ease out (from there on, a foot the
  hurt loop held put moves with its clips again but through their blends).  Away from
  the walk the foot only lifts over the first ``STEP_LEAD`` of the step and only comes
  down over the last (its heel and toe leave the floor before it travels).
- *Continuity:* when the foot lifts, the offset eases out to zero over
  ``EASE_SECONDS`` (a foot that lands again before that carries the rest on); height
  and tilt ease out after a lift and in before a landing.
- *Where:* in ``PLANTED_STAGES`` (the hurt loop, its transitions two runs of the reaction
  blended; the walk-off: the hurt pose's feet into the restarting walk's, and the walk's
  loop jumps there) up to the frame the caller gives (the upper body back in the walk:
  from there on the result is the aligned walk, §9), the offsets easing to zero over
  ``EASE_SECONDS`` before any other frame.  The recovery after the loop is the reaction
  as it is (the loop's feet have stepped back before it).
- *Leg IK:* on every frame with an offset, thigh and shin are turned by the two-bone
  solver (:func:`painanim.ik.two_bone_ik`) to put the ankle on the offset ankle, the
  knee bending about its own hinge (fixed in the thigh, :func:`painanim.reach.elbow_hinge`)
  towards the side that hinge gives (so a straight leg does not swivel), the reach
  soft-clamped below full extension (``KNEE_SOFTNESS``); as the offset nears zero (within
  ``KEEP_REACH`` of the leg's length) a bent leg turns to its own plane and the soft reach
  to its own straightness, so a zero offset gives the leg back as it is and the pass
  starts and stops without a jump of the knee.  The foot takes the turned and tilted
  world rotation.  Where a moved foot is beyond that soft reach (a straight standing
  leg whose foot stays put while the body sways off it), the root comes down first by
  the least that brings it within (:func:`_root_drop`, at most ``DROP_MAX``), held and
  smoothed in time, and both legs are solved on the lowered body.  Bone lengths are
  untouched; the root moves only down, and only there; every frame without an offset
  or a drop is left exactly as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import anatomy, contacts, curves, quat
from ..ik import two_bone_ik
from ..motion import Motion
from ..motiongraph import runs
from ..reach import elbow_hinge
from .sources import SourceFrames

EASE_SECONDS = 0.2      # a lifted foot's offset eases out over this time
LAND_HEIGHT = 0.03      # m (1.7 m body): a foot that one source plants is planted this near its height
STEP_REACH = 0.08      # m (1.7 m body): a planted foot left this far behind by a blend steps
STEP_SECONDS = 0.3      # ... over this time
STEP_HEIGHT = 0.04      # m: how high the foot lifts in that step
STEP_LEAD = 0.1         # ... and the share of it the foot only lifts at its start (lands at its end)
STEEP_DEGREES = 45.0    # a foot steeper than this has no heading to keep
KNEE_SOFTNESS = 0.03    # the legs' soft reach starts this share of full extension short of it
FLOOR_SLACK = 0.01      # m (1.7 m body): a free foot the blend sinks deeper than this is lifted
SETTLE_REACH = 0.01     # m (1.7 m body): a foot held this far off the body's steps before the window ends
SETTLE_SECONDS = 0.5    # ... landing this long before the end
KEEP_REACH = 0.02       # a foot moved this share of the leg's length gets the legs' soft reach in full
HEEL_LIFT = 0.01        # m (1.7 m body): a heel the clips lift this far off its planted height rolls
DROP_MAX = 0.1          # m (1.7 m body): the root is lowered at most this far for a leg to reach its foot
WALK_LEGS_STAGES = ("lower_return", "return")   # the legs there are the walk's alone
PLANTED_STAGES = ("hurt_loop", "lower_return", "return")   # where blends make feet slide: loop, walk-off


@dataclass(frozen=True)
class PlantedFeet:
    """What :func:`plant_feet` made: ``motion`` (the body with its feet planted),
    ``heel`` and ``toe`` ``(F, 2)`` (left, right) the contacts it held, ``offset``
    ``(F, 2, 3)`` how far each foot's pivot (the ankle on its heel, else the toe) was
    moved."""

    motion: Motion
    heel: np.ndarray
    toe: np.ndarray
    offset: np.ndarray


class _Clip:
    """A source clip's contacts, pivot points ``(F, 2 sides, 2 [ankle, toe], 3)`` and headings."""

    def __init__(self, motion: Motion, world=None):
        world = motion.forward_kinematics() if world is None else world
        self.contacts = contacts.foot_contacts(motion, world)
        self.points = _pivots(world[0], self.contacts)
        self.angles = _foot_angles(self.points, motion.up_vector)
        self.heading = anatomy.heading(motion, world=world)
        self.num_frames = motion.num_frames


def _pivots(pos: np.ndarray, c: contacts.FootContacts) -> np.ndarray:
    """``(F, 2, 2, 3)``: per side the ankle and the toe joint (the ankle again without one)."""
    toes = np.where(c.toes >= 0, c.toes, c.ankles)
    return np.stack((pos[:, c.ankles], pos[:, toes]), axis=2)


def _columns(sources: SourceFrames, stages, walk: _Clip, reaction: _Clip, hold_legs: int = 0) -> list:
    """``[(clip, frames (F,) float with NaN where it does not feed the legs)]``: in
    ``WALK_LEGS_STAGES`` the reaction (the held hurt pose) feeds the legs only over the
    first ``hold_legs`` frames of the first of them (the legs' blend into the walk)."""
    legs_walk = np.zeros(len(sources), dtype=bool)
    for name, first, last in stages:
        if name in WALK_LEGS_STAGES:
            legs_walk[first:last + 1] = True
    held = [st[1] for st in stages if st[0] in WALK_LEGS_STAGES]
    if held:
        legs_walk[min(held):min(held) + max(0, int(hold_legs))] = False
    react = [np.where(legs_walk, np.nan, col) for col in (sources.reaction, sources.reaction_in)]
    return [(walk, sources.walk), (walk, sources.walk_in), (reaction, react[0]), (reaction, react[1])]


def carried_contacts(columns: list, num_frames: int, every: bool = True) -> tuple:
    """``(heel, toe)`` ``(F, 2)`` of the result: planted where every clip frame feeding
    the legs (``columns`` as :func:`_columns`) has it planted (``every=False``: where
    any of them has); nothing fed, nothing planted."""
    heel = np.full((num_frames, 2), every)
    toe = np.full((num_frames, 2), every)
    fed = np.zeros(num_frames, dtype=bool)
    for clip, frames in columns:
        ok = np.isfinite(frames)
        idx = np.clip(np.round(np.where(ok, frames, 0)).astype(np.int64), 0, clip.num_frames - 1)
        for have, mask in ((heel, clip.contacts.heel), (toe, clip.contacts.toe)):
            if every:
                have &= np.where(ok[:, None], mask[idx], True)
            else:
                have |= ok[:, None] & mask[idx]
        fed |= ok
    return heel & fed[:, None], toe & fed[:, None]


def _foot_angles(points: np.ndarray, up: np.ndarray) -> tuple:
    """``(yaw, pitch)`` ``(..., 2)`` of each foot's ankle-to-toe line (``points`` as
    :func:`_pivots`): its heading about ``up`` and its elevation above the ground;
    zeros where the foot has no toe joint."""
    fwd = points[..., 1, :] - points[..., 0, :]
    h = fwd @ up
    ground = fwd - h[..., None] * up
    e1 = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    length = np.linalg.norm(ground, axis=-1)
    ok = np.linalg.norm(fwd, axis=-1) > 0
    yaw = np.where(ok, np.arctan2(ground @ e2, ground @ e1), 0.0)
    return yaw, np.where(ok, np.arctan2(h, length), 0.0)


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _column_weights(columns: list) -> np.ndarray:
    """``(C, F)`` each column's share of a result frame: 1 where it alone feeds the legs;
    where several do (a blend), the one that began last (became fed, or jumped to frames
    that follow none of its clip's frames of the frame before) ramps in linearly across
    the overlap and the others share the rest (the blend curves are not known here; a
    ramp is near enough for where a foot should be)."""
    fed = np.array([np.isfinite(frames) for _, frames in columns])
    C, F = fed.shape
    idx = np.arange(F)
    began = np.zeros((C, F), dtype=np.int64)
    for c, (clip, frames) in enumerate(columns):
        go_on = np.zeros(F, dtype=bool)
        for other, before in columns:
            if other is clip:
                step = frames[1:] - before[:-1]
                go_on[1:] |= np.isfinite(step) & (step >= -0.5) & (step <= 3.5)
        began[c] = np.maximum.accumulate(np.where(fed[c] & ~go_on, idx, -1))
    out = fed.astype(float)
    count = fed.sum(axis=0)
    for a, b in zip(*runs(count > 1)):
        k = np.arange(b - a)
        late = np.argmax(np.where(fed[:, a:b], began[:, a:b], -2), axis=0)
        ramp = (k + 1) / (b - a + 1)
        others = np.maximum(count[a:b] - 1, 1)
        share = np.where(fed[:, a:b], ((1.0 - ramp) / others)[None], 0.0)
        share[late, k] = ramp
        out[:, a:b] = share
    return out


def _source_steps(columns: list, yaw: np.ndarray, up: np.ndarray) -> tuple:
    """What the clips feeding the legs do with each foot, averaged over them
    (:func:`_column_weights`), per result frame: ``(steps, turns, heights, pitches,
    rest)``.  ``steps`` ``(F, 2, 2, 3)`` each pivot's step into the frame, turned by the
    heading from the clip to the result; ``turns`` ``(F, 2)`` the step of each foot's heading (:func:`_foot_angles`); a
    source frame following the previous result frame's (0 to 3 frames on) steps from
    it, any other (a jump) takes the clip's own step into it.  ``heights`` ``(F, 2, 2)``
    the pivots' heights along ``up`` and ``pitches`` ``(F, 2)`` each foot's elevation in
    those source frames, ``rest`` ``(F, 2, 2)`` the clips' planted pivot heights
    (:func:`_rest`) (NaN where no clip feeds the frame)."""
    n = len(yaw)
    total, turns = np.zeros((n, 2, 2, 3)), np.zeros((n, 2))
    height, pitch, rest = np.zeros((n, 2, 2)), np.zeros((n, 2)), np.zeros((n, 2, 2))
    weights = _column_weights(columns) if columns else np.zeros((0, n))
    for (clip, frames), w in zip(columns, weights):
        ok = np.isfinite(frames)
        if not ok.any():
            continue
        cur = np.round(np.where(ok, frames, 0)).astype(np.int64).clip(0, clip.num_frames - 1)
        prev = np.concatenate(([-1], cur[:-1]))
        go = cur - prev
        natural = np.concatenate(([False], ok[:-1])) & (go >= 0) & (go <= 3)
        back = np.where(natural, prev, np.maximum(cur - 1, 0))
        step = clip.points[cur] - clip.points[back]
        turn = quat.from_axis_angle(np.broadcast_to(up, (n, 3)), yaw - clip.heading[cur])
        total += w[:, None, None, None] * np.where(ok[:, None, None, None], quat.rotate(turn[:, None, None], step), 0.0)
        f_yaw, f_pitch = clip.angles
        flat = (np.abs(f_pitch[cur]) < np.radians(STEEP_DEGREES)) & (np.abs(f_pitch[back]) < np.radians(STEEP_DEGREES))
        turns += w[:, None] * np.where(ok[:, None] & flat, _wrap(f_yaw[cur] - f_yaw[back]), 0.0)
        height += w[:, None, None] * np.where(ok[:, None, None], clip.points[cur] @ up, 0.0)
        pitch += w[:, None] * np.where(ok[:, None], f_pitch[cur], 0.0)
        rest += w[:, None, None] * np.where(ok[:, None, None], _rest(clip.contacts), 0.0)
    fed = weights.sum(axis=0) > 0 if len(weights) else np.zeros(n, dtype=bool)
    nan = lambda x: np.where(fed.reshape((n,) + (1,) * (x.ndim - 1)), x, np.nan)  # noqa: E731
    return total, turns, nan(height), nan(pitch), nan(rest)


def _rest(c: contacts.FootContacts) -> np.ndarray:
    """``(2, 2)`` each foot's planted (heel, toe) heights in a clip (the heel's for a
    foot without a toe joint)."""
    return c.floor + np.where(np.isfinite(c.levels), c.levels, c.levels[:, :1])


def _levels(planted: np.ndarray, gap: np.ndarray, ease: int) -> np.ndarray:
    """``(F,)`` a foot's height offset: ``gap`` (the sources' pivot height minus the
    result's) on planted frames; on a free frame the last planted frame's value easing
    out over ``ease`` frames plus the next planted frame's easing in over as many, so
    the foot neither jumps at a lift nor at a landing."""
    n = len(planted)
    idx = np.arange(n)
    has = planted & np.isfinite(gap)
    g = np.where(has, gap, 0.0)
    last = np.maximum.accumulate(np.where(has, idx, -1))
    nxt = np.minimum.accumulate(np.where(has, idx, n)[::-1])[::-1]
    fade = lambda k: 1.0 - curves.curve("ease_in_out", k / (ease + 1))  # noqa: E731
    before = np.where(last >= 0, g[np.maximum(last, 0)] * fade(idx - last), 0.0)
    after = np.where(nxt < n, g[np.minimum(nxt, n - 1)] * fade(nxt - idx), 0.0)
    return np.where(has, g, before + after)


def _offsets(planted: np.ndarray, excess: np.ndarray, ease: int, reach: float = np.inf, step: int = 1,
             settle=None, busy=None, lead=None) -> tuple:
    """``(offset, held, arc)`` of one foot.  ``offset`` ``(F, K)`` (``excess`` ``(F, K)``:
    a step along the ground, a turn): minus the excess summed over each planted run (the
    run's first frame adds none), eased out to zero over ``ease`` frames after it.  A
    foot whose ground offset (the first three columns) grows past ``reach`` takes a step
    instead of being dragged: over the next ``step`` frames it is free (``held`` False),
    its offset easing to zero, and ``arc`` ``(F,)`` lifts it (0 .. 1 .. 0); then it is
    planted afresh.  A step starting where ``lead`` ``(F,)`` holds only lifts the foot over
    the first ``STEP_LEAD`` of it and only sets it down over the last."""
    n = len(planted)
    out = np.zeros((n,) + excess.shape[1:])
    held = np.asarray(planted, dtype=bool).copy()
    arc = np.zeros(n)
    fade = 1.0 - curves.curve("ease_in_out", np.arange(1, ease + 1) / (ease + 1))
    swings = [1.0 - curves.curve("ease_in_out", np.clip((np.arange(1, step + 1) / (step + 1) - k) / (1.0 - 2.0 * k),
                                                       0.0, 1.0)) for k in (0.0, STEP_LEAD)]
    lift = (1.0 - np.cos(2.0 * np.pi * np.arange(1, step + 1) / (step + 1))) / 2.0
    carry = np.zeros(excess.shape[1:])
    last_end = None
    for start, stop in zip(*runs(planted)):
        if last_end is not None:
            k = start - last_end          # free frames between the runs
            m = min(k, ease)
            out[last_end:last_end + m] = carry * fade[:m, None]
            carry = carry * fade[k - 1] if k <= ease else np.zeros_like(carry)
        pos = start
        while pos < stop:
            steps = excess[pos:stop].copy()
            steps[0] = 0.0
            run = carry - np.cumsum(steps, axis=0)
            off = np.linalg.norm(run[:, :3], axis=-1)
            far = off > reach
            if settle is not None:      # (frames (F,) bool, how far): there a foot held this far off steps
                far |= settle[0][pos:stop] & (off > settle[1])
            far = np.nonzero(far)[0]
            if not len(far):
                out[pos:stop], carry = run, run[-1]
                break
            t = pos + int(far[0])
            if busy is not None:        # (F,) bool: no step starts there (the other foot is off the floor)
                free = np.nonzero(~busy[t:stop])[0]
                if not len(free):
                    out[pos:stop], carry = run, run[-1]
                    break
                t += int(free[0])
            out[pos:t] = run[:t - pos]
            m = min(step, stop - t)
            # the step leaves the held spot for where the blend puts the foot, which
            # goes on moving: the offset that holds it there, eased out (the foot starts
            # at rest, not at the blend's speed)
            swing = swings[int(lead is not None and bool(lead[t]))]
            out[t:t + m] = run[t - pos:t - pos + m] * swing[:m, None]
            held[t:t + m] = False
            arc[t:t + m] = lift[:m]
            carry = out[t + m - 1] if m < step else np.zeros_like(carry)
            pos = t + m
        last_end = stop
    if last_end is not None:
        m = min(n - last_end, ease)
        out[last_end:last_end + m] = carry * fade[:m, None]
    return out, held, arc


def _window(stages, num_frames: int, until, ease: int) -> np.ndarray:
    """``(F,)`` 0 .. 1: 1 inside ``PLANTED_STAGES`` before ``until``, easing to 0 over the
    last ``ease`` frames before any other frame (and from 0 after one)."""
    inside = np.zeros(num_frames, dtype=bool)
    for name, first, last in stages:
        if name in PLANTED_STAGES:
            inside[first:last + 1] = True
    inside[num_frames if until is None else max(0, int(until)):] = False
    if inside.all():
        return np.ones(num_frames)
    return curves.curve("ease_in_out", np.clip(curves.frames_to(~inside) / (ease + 1), 0.0, 1.0))


def _legs(motion: Motion, c: contacts.FootContacts) -> list:
    """Per side ``(thigh, shin, ankle)`` joints: the thigh and shin by their bone roles
    (a rig with segment bones between them, such as Rigify's ``DEF-thigh.L.001``, bends
    at the knee, not mid-shin), else the ankle's ancestors up two bones."""
    sk = motion.skeleton
    rolemap = anatomy.detect_roles(sk)
    out = []
    for side, a in zip("lr", c.ankles):
        thigh = anatomy.role_index(sk, f"thigh_{side}", rolemap)
        shin = anatomy.role_index(sk, f"shin_{side}", rolemap)
        chain = sk.chain(int(a))
        if thigh is None or shin is None or not (thigh in chain and shin in chain
                                                 and chain.index(thigh) < chain.index(shin) < chain.index(int(a))):
            shin = int(sk.parents[a])
            thigh = int(sk.parents[shin])
        out.append((int(thigh), int(shin), int(a)))
    return out


def _solve_leg(rotations, world, parents, leg, target, idx, hinge, foot) -> None:
    """Turn ``leg`` (thigh, shin, ankle) on frames ``idx`` so the ankle goes to
    ``target`` and the foot takes the world rotation ``foot``; writes into
    ``rotations``.  ``hinge`` ``(F, 3)``: the knee's axis fixed in the thigh."""
    t, s, a = leg
    pos, rot = world
    hip, knee, ankle = pos[idx, t], pos[idx, s], pos[idx, a]
    # the knee bends about the hinge fixed in the thigh, to the side it gives (a straight
    # leg has no plane of its own and would swivel at random); as the target nears the
    # ankle, a bent leg turns to its own plane and soft reach, so that a target on the
    # ankle gives the leg back as it is (no jump where the pass starts or stops)
    legs = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    keep = 1.0 - np.clip(np.linalg.norm(target - ankle, axis=-1) / (KEEP_REACH * legs), 0.0, 1.0)
    own = np.cross(knee - hip, ankle - knee)
    sin_bend = np.linalg.norm(own, axis=-1) / np.maximum(
        np.linalg.norm(knee - hip, axis=-1) * np.linalg.norm(ankle - knee, axis=-1), 1e-300)
    w = (keep * np.clip((np.degrees(np.arcsin(np.clip(sin_bend, 0.0, 1.0))) - 2.0) / 8.0, 0.0, 1.0))[:, None]
    own = np.where(np.sum(own * hinge[idx], axis=-1, keepdims=True) < 0.0, -own, own)
    own /= np.maximum(np.linalg.norm(own, axis=-1, keepdims=True), 1e-300)
    axis = w * own + (1.0 - w) * hinge[idx]
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-300)
    along = target - hip
    along /= np.maximum(np.linalg.norm(along, axis=-1, keepdims=True), 1e-300)
    side = knee + np.cross(along, hinge[idx]) * np.linalg.norm(knee - hip, axis=-1)[:, None]
    pole = w * knee + (1.0 - w) * side
    sol = two_bone_ik(hip, knee, ankle, target, pole=pole, hinge=axis, softness=KNEE_SOFTNESS, source_start=keep)
    pt = parents[t]
    g_pt = rot[idx, pt] if pt >= 0 else quat.identity((len(idx),))
    rotations[idx, t] = quat.normalize(quat.mul(quat.conjugate(g_pt), quat.mul(sol.q_root, rot[idx, t])))
    rotations[idx, s] = quat.normalize(quat.mul(quat.conjugate(rot[idx, parents[s]]),
                                                quat.mul(sol.q_mid, rot[idx, s])))
    new_parent = quat.mul(sol.q_root, quat.mul(sol.q_mid, rot[idx, parents[a]]))
    rotations[idx, a] = quat.normalize(quat.mul(quat.conjugate(new_parent), foot))


def plant_feet(body: Motion, sources: SourceFrames, stages, walk: Motion, reaction: Motion, *,
               until: int = None, walk_world=None, reaction_world=None, hold_legs: int = 0) -> PlantedFeet:
    """``body`` (the body result) with its planted feet kept planted (module doc).

    ``sources``: where each frame of ``body`` comes from, in frames of ``walk`` and
    ``reaction`` (the prepared clips: ``body``'s skeleton and rate); ``stages``: the
    body stages ``(name, first, last)``: feet are planted in ``PLANTED_STAGES`` before
    frame ``until`` (None: to the end), the offsets easing to zero inside them;
    ``*_world``: the clips' forward kinematics, if known; ``hold_legs``: how many frames
    the held hurt pose still feeds the legs at the walk-off (:func:`_columns`).  Raises
    ValueError when the skeleton has no feet by role.  Does not mutate its inputs.
    """
    clips = _Clip(walk, walk_world), _Clip(reaction, reaction_world)
    columns = _columns(sources, stages, *clips, hold_legs=hold_legs)
    heel, toe = carried_contacts(columns, body.num_frames)
    maybe = carried_contacts(columns, body.num_frames, every=False)
    ease = max(1, int(round(EASE_SECONDS * body.fps)))
    window = _window(stages, body.num_frames, until, ease)
    offset = np.zeros((body.num_frames, 2, 3))
    rotations, translations = body.rotations.copy(), body.translations.copy()
    held = np.zeros((2, body.num_frames, 2), dtype=bool)
    for first, stop in zip(*runs(window > 0)):
        part = body.frames(first, stop)
        cols = [(clip, frames[first:stop]) for clip, frames in columns]
        (rotations[first:stop], translations[first:stop], offset[first:stop], held[0, first:stop],
         held[1, first:stop]) = _plant_block(
            part, cols, (heel[first:stop], toe[first:stop]), (maybe[0][first:stop], maybe[1][first:stop]),
            window[first:stop], clips[0].contacts, ease)
    return PlantedFeet(body.replace(rotations=rotations, translations=translations), held[0], held[1], offset)


def _two_runs(columns, n: int) -> np.ndarray:
    """``(n,)`` bool: frames blending two runs of one clip (a loop's transition)."""
    out = np.zeros(n, dtype=bool)
    for i, (clip, frames) in enumerate(columns):
        for other, more in columns[i + 1:]:
            if other is clip:
                out |= np.isfinite(frames) & np.isfinite(more)
    return out


def _settle(window: np.ndarray, before: int, walking: np.ndarray) -> np.ndarray:
    """``(F,)`` bool: the frame ``before`` frames ahead of the window's end, and of where
    the walk starts feeding the legs inside it (``walking`` ``(F,)``: a hurt loop going
    straight into the walk-off), where a held foot steps so that it has landed where
    the body has it before the offsets ease out (before the walk takes the legs)."""
    out = np.zeros(len(window), dtype=bool)
    for a, b in zip(*runs(window > 0)):
        if window[b - 1] < 1.0:        # the window eases out there
            out[max(a, b - before)] = True
        for k in np.flatnonzero(walking[a + 1:b] & ~walking[a:b - 1]) + a + 1:
            out[max(a, k - before)] = True
    return out


def _tails(settle: np.ndarray, walking: np.ndarray) -> np.ndarray:
    """``(F,)`` bool: from each :func:`_settle` frame to the walk or the window's end,
    where a foot no longer stays put against its clips' drifts (it would be left off
    again after stepping back, and eased in a few frames onto them)."""
    stop = np.maximum.accumulate(np.where(walking, np.arange(len(walking)), -1))
    last = np.maximum.accumulate(np.where(settle, np.arange(len(settle)), -1))
    return (last >= 0) & (last > stop) & ~walking


def _tip_heights(part: Motion, world, c: contacts.FootContacts, toe_heights: np.ndarray) -> np.ndarray:
    """``(F, 2)`` height of each toe's tip (its End Site), else of the toe joint
    (``toe_heights``)."""
    out = toe_heights.copy()
    ends = part.skeleton.end_sites
    for side, t in enumerate(c.toes):
        if t >= 0 and not np.isnan(ends[t]).any():
            out[:, side] = (world[0][:, t] + quat.rotate(world[1][:, t], ends[t])) @ part.up_vector
    return out


def _foot_moves(part: Motion, world, pts, columns, planted, maybe, window, c: contacts.FootContacts,
                ease: int) -> tuple:
    """``(move, tilt, heel, toe)`` per frame and side of a stretch ``part`` of the body
    (:func:`_plant_block`): ``move`` ``(F, 2, 4)`` the pivot's offset (3-D) and the
    foot's turn about the up axis, ``tilt`` ``(F, 2)`` the pitch to add, ``heel`` and
    ``toe`` ``(F, 2)`` the heel and the toe held planted (landings and steps included;
    the heel, when held, is the pivot)."""
    up, u = part.up_vector, part.up_index
    unit = part.figure_height() / 1.7
    f_yaw, f_pitch = _foot_angles(pts, up)
    steps, turns, heights, pitches, rest = _source_steps(columns, anatomy.heading(part, world=world), up)
    excess = np.zeros(pts.shape[:3] + (4,))                    # per pivot: a step along the ground, a turn
    every = np.stack(planted, axis=-1)
    # a foot that every clip of a blend plants stays put through the blend (the clips'
    # own small drifts, mixed, would add up over a stance longer than any of theirs)
    walking = np.zeros(part.num_frames, dtype=bool)         # the walk feeds the legs (its own steps)
    for _, frames in columns[:2]:                            # the walk's columns (:func:`_columns`)
        walking |= np.isfinite(frames)
    settle = _settle(window, max(1, int(round(STEP_SECONDS * part.fps))) + int(round(SETTLE_SECONDS * part.fps)),
                     walking), SETTLE_REACH * unit
    still = (_two_runs(columns, part.num_frames) | (~walking & ~_tails(settle[0], walking)))[:, None, None] & every
    rest = np.where(np.isfinite(rest), rest, _rest(c))         # (F, 2, 2) the feeding clips' planted heights
    # ... but for its roll: a heel the clips lift off the planted toe comes towards it along
    # the foot as theirs does
    along = pts[:, :, 1] - pts[:, :, 0]
    along -= (along @ up)[..., None] * up
    along /= np.maximum(np.linalg.norm(along, axis=-1, keepdims=True), 1e-300)
    roll = np.zeros_like(steps)
    lifted = (np.nan_to_num(heights[..., 0] - rest[..., 0]) > HEEL_LIFT * unit) & (every[..., 1] | maybe[1])
    roll[:, :, 0] = np.where(lifted[..., None], np.sum((steps[:, :, 0] - steps[:, :, 1]) * along, axis=-1,
                                                      keepdims=True) * along, 0.0)
    excess[1:, :, :, :3] = np.diff(pts, axis=0) - np.where(still[1:, ..., None], roll[1:], steps[1:])
    excess[..., u] = 0.0
    # a foot's heading is only read off a foot that lies along the ground (not one on its tip)
    flat = np.abs(f_pitch) < np.radians(STEEP_DEGREES)
    turns = np.where(still.any(axis=-1), 0.0, turns)
    excess[1:, :, :, 3] = np.where(flat[1:] & flat[:-1], _wrap(np.diff(f_yaw, axis=0)) - turns[1:], 0.0)[:, :, None]
    z = pts[..., u]
    lowest = np.stack((z[..., 0], np.minimum(z[..., 1], _tip_heights(part, world, c, z[..., 1]))), axis=-1)
    low = lowest < rest + LAND_HEIGHT * unit
    slow = (np.linalg.norm(np.gradient(pts, axis=0), axis=-1) * part.fps < contacts.CONTACT_SPEED * unit
            if part.num_frames > 1 else np.ones(z.shape, dtype=bool))
    # planted in every clip: at the clips' height and tilt; landed (some clip plants it,
    # or it rests there slowly): raised to its planted height if below it, tilted as blended
    # (on its heel, raised so that neither the heel nor the toe is below its own)
    sunk = np.maximum(rest - lowest, 0.0)
    # a free foot the blend puts through the floor, deeper than the clips put it, is lifted out
    deep = np.maximum(np.minimum(sunk, np.nan_to_num(heights - z)).max(axis=-1) - FLOOR_SLACK * unit, 0.0)
    sunk[..., 0] = sunk.max(axis=-1)
    gaps = np.where(every, heights - z, sunk)
    pitch_gaps = np.where(every.all(axis=-1), pitches - f_pitch, np.nan)
    down = [every[..., k] | (low[..., k] & (maybe[k] | slow[..., k])) for k in range(2)]
    reach, step = STEP_REACH * unit, max(1, int(round(STEP_SECONDS * part.fps)))
    move, tilt = np.zeros((part.num_frames, 2, 4)), np.zeros((part.num_frames, 2))
    heel, held = np.zeros((part.num_frames, 2), dtype=bool), np.zeros((part.num_frames, 2), dtype=bool)
    for side in range(2):
        on_heel = down[0][:, side]
        # one foot steps at a time: not while the other is off the floor in the clips (the
        # first) or not held (the second)
        busy = (~(down[0][:, 1] | down[1][:, 1]) if side == 0 else ~held[:, 0]) & ~walking
        move[:, side], held[:, side], arc = _offsets(on_heel | down[1][:, side], np.where(
            on_heel[:, None], excess[:, side, 0], excess[:, side, 1]), ease, reach, step, settle, busy, ~walking)
        heel[:, side] = on_heel & held[:, side]
        lift = _levels(held[:, side], np.where(heel[:, side], gaps[:, side, 0], gaps[:, side, 1]), ease)
        move[:, side, u] = np.where(held[:, side], lift, np.maximum(lift, deep[:, side])) \
            + STEP_HEIGHT * unit * arc
        tilt[:, side] = _levels(held[:, side], pitch_gaps[:, side], ease)
    return move * window[:, None, None], tilt * window[:, None], heel, held & down[1]


def _plant_block(part: Motion, columns, planted, maybe, window, c: contacts.FootContacts, ease: int) -> tuple:
    """``(rotations, translations, offset, heel, toe)`` of a stretch ``part`` of the body
    inside the window (:func:`plant_feet`; ``columns``, ``window`` for its frames;
    ``planted``: ``(heel, toe)`` planted in every clip feeding the legs, ``maybe`` in
    some: there the foot is planted once it is down, within ``LAND_HEIGHT`` of its
    planted height; a blend into a clip that stands on a foot lands it instead of
    dragging it in).  The returned contacts are the ones held (:func:`_foot_moves`);
    the translations lower the root where a leg could not reach its foot
    (:func:`_root_drop`)."""
    world = part.forward_kinematics()
    pts = _pivots(world[0], c)
    move, tilt, heel, toe = _foot_moves(part, world, pts, columns, planted, maybe, window, c, ease)
    # the pivot: the ankle while the heel is held, the toe while only the toe is; a free
    # foot keeps the last one (its offset eases out about the point it was held by)
    frame = np.arange(part.num_frames)[:, None]
    last = np.maximum.accumulate(np.where(heel | toe, frame, -1), axis=0)
    on_ankle = np.where(last >= 0, np.take_along_axis(heel, np.maximum(last, 0), axis=0), True)
    legs = _legs(part, c)
    goals = [_goal(part, world, pts, move, tilt, on_ankle, side, leg) for side, leg in enumerate(legs)]
    drop = _root_drop(part, world, legs, goals, window, ease)
    translations = part.translations
    if drop.any():
        translations = _lowered(part, world, drop)
        world = part.replace(translations=translations).forward_kinematics()
    rotations = part.rotations.copy()
    for leg, (moved, target, foot) in zip(legs, goals):
        idx = np.nonzero(moved | (drop > 0))[0]
        if len(idx):
            _solve_leg(rotations, world, part.skeleton.parents, leg, target[idx], idx,
                       elbow_hinge(part, leg, world), foot[idx])
    return rotations, translations, move[..., :3], heel, toe


def _goal(part: Motion, world, pts, move, tilt, on_ankle, side: int, leg) -> tuple:
    """``(moved (F,) bool, target (F, 3), foot (F, 4))`` of one leg: where its ankle goes
    and the foot's world rotation (the pivot moved by ``move``, the foot turned about the
    up axis and tilted about its across axis), and the frames where it is moved at all."""
    up = part.up_vector
    eps = 1e-7 * part.figure_height()
    moved = ((np.linalg.norm(move[:, side, :3], axis=-1) > eps) | (np.abs(move[:, side, 3]) > 1e-7)
             | (np.abs(tilt[:, side]) > 1e-7))
    pivot = np.where(on_ankle[:, side, None], pts[:, side, 0], pts[:, side, 1])
    across = np.cross(pts[:, side, 1] - pts[:, side, 0], up)
    across /= np.maximum(np.linalg.norm(across, axis=-1, keepdims=True), 1e-300)
    turn = quat.mul(quat.from_axis_angle(np.broadcast_to(up, (part.num_frames, 3)), move[:, side, 3]),
                    quat.from_axis_angle(across, tilt[:, side]))
    ankle = world[0][:, leg[2]]
    target = np.where(moved[:, None], pivot + move[:, side, :3] + quat.rotate(turn, ankle - pivot), ankle)
    return moved, target, quat.mul(turn, world[1][:, leg[2]])


def _root_drop(part: Motion, world, legs, goals, window: np.ndarray, ease: int) -> np.ndarray:
    """``(F,)`` how far to lower the root on each frame: the least that brings every moved
    foot's target (``goals``, :func:`_goal`) within the leg's soft reach (where the
    two-bone solver meets it: ``KNEE_SOFTNESS`` short of full extension, or the leg's own
    reach as the foot is barely moved, as :func:`painanim.ik.two_bone_ik` yields), at most
    ``DROP_MAX``; held over ``ease`` frames either side and smoothed over as many, so it
    is never less than a frame needs and eases in and out; times ``window``."""
    pos = world[0]
    up = part.up_vector
    need = np.zeros(part.num_frames)
    for (t, s, a), (moved, target, _) in zip(legs, goals):
        length = np.linalg.norm(pos[:, s] - pos[:, t], axis=-1) + np.linalg.norm(pos[:, a] - pos[:, s], axis=-1)
        keep = 1.0 - np.clip(np.linalg.norm(target - pos[:, a], axis=-1) / (KEEP_REACH * length), 0.0, 1.0)
        start = (1.0 - KNEE_SOFTNESS) * length
        own = np.minimum(np.linalg.norm(pos[:, a] - pos[:, t], axis=-1), length)
        limit = start + keep * np.maximum(own - start, 0.0)
        d = target - pos[:, t]
        down = -(d @ up)                       # the target's depth below the hip
        flat = np.maximum(np.sum(d * d, axis=-1) - down * down, 0.0)
        dz = down - np.sqrt(np.maximum(limit * limit - flat, 0.0))
        need = np.maximum(need, np.where(moved & (down > 0.0), np.maximum(dz, 0.0), 0.0))
    need = np.minimum(need, DROP_MAX * part.figure_height() / 1.7)
    if not need.any():
        return need
    w = max(1, int(ease))
    held = np.lib.stride_tricks.sliding_window_view(np.pad(need, w), 2 * w + 1).max(axis=-1)
    kernel = np.hanning(2 * w + 3)[1:-1]
    smooth = np.convolve(np.pad(held, w, mode="edge"), kernel / kernel.sum(), mode="valid")
    return smooth * window


def _lowered(part: Motion, world, drop: np.ndarray) -> np.ndarray:
    """``part``'s translations with the root-motion joint lowered by ``drop`` ``(F,)``
    along the up axis (through its own translation, in its parent's frame)."""
    tr = part.translations.copy()
    hip = part.hips_index()
    shift = -drop[:, None] * part.up_vector
    parent = part.skeleton.parents[hip]
    tr[:, hip] += shift if parent < 0 else quat.rotate(quat.conjugate(world[1][:, parent]), shift)
    return tr


def build(ctx, body: Motion, sources: SourceFrames, stages) -> Motion:
    """The body result ``body`` with its feet planted (:func:`plant_feet` on the
    context's prepared clips) until the upper body is back in the walk (from there the
    result is the aligned walk), or as it is when ``settings.feet`` is ``"blended"`` or
    the skeleton has no feet by role."""
    if ctx.settings.feet != "planted":
        return body
    try:
        until = [st for st in stages if st[0] == "return"][0][1] + ctx.schedule.upper_blend
        return plant_feet(body, sources, stages, ctx.walk, ctx.reaction, until=until,
                          reaction_world=ctx.reaction_world, hold_legs=ctx.schedule.upper_blend).motion
    except ValueError:
        return body
