"""Planted feet (docs/design.md §2, §8): a foot that stands in the clips stands in the result.

A blend mixes two clips' legs joint by joint.  Where each clip has a foot planted, but
not on the same spot (the walk's stance foot and the reaction's at the hit, the last
hurt pose and the restarting walk, two runs of the walk at a jump of its loop, two runs
of the reaction at a loop transition), the blended foot slides from one spot to the
other.  This pass, run on the body result before the hand IK, takes that slide out:

- *Contacts* are found on the prepared clips (:func:`painanim.contacts.foot_contacts`:
  result skeleton, output rate, so the retarget is carried) and carried to every result
  frame through its source frames (:class:`.sources.SourceFrames`): a heel or toe is
  planted in the result where it is planted in every clip frame the legs are made of
  (in ``lower_return`` and ``return`` the legs are the walk's; the held hurt pose
  stands).
- *Where it stays:* while a foot is planted its pivot (the ankle while the heel is down,
  else the toe joint) moves only as it moves in the sources: frame to frame, the step
  of the pivot in each source clip, turned by the heading between the result and that
  clip, averaged over the clips.  What the result adds on top (the blend's slide) is
  summed into an offset of the whole foot (along the ground: heights stay the blend's,
  both clips standing on one floor); where the result is one clip as it is, the offset
  does not change (and is zero if the stance started there).
- *Continuity:* when the foot lifts, the offset eases out to zero over
  ``EASE_SECONDS`` (a foot that lands again before that carries the rest on).
- *Where:* in ``PLANTED_STAGES`` (the walk-off: the hurt pose's feet into the restarting
  walk's, and the walk's loop jumps there) up to the frame the caller gives (the upper
  body back in the walk: from there on the result is the aligned walk, §9), the offsets
  easing to zero over ``EASE_SECONDS`` before any other frame.  The impact blend and the
  hurt loop's transitions are left as blended for now: there the offset would outlast
  the blend into frames that show one reaction frame as it is.
- *Leg IK:* on every frame with an offset, thigh and shin are turned by the two-bone
  solver (:func:`painanim.ik.two_bone_ik`) to put the ankle on the offset ankle, the
  knee in its own plane (the pole is the knee, the hinge fixed in the thigh,
  :func:`painanim.reach.elbow_hinge`), the reach soft-clamped below full extension
  (``KNEE_SOFTNESS``); the foot keeps its world orientation.  Rotations only: bone
  lengths and the root are untouched, and every frame without an offset is left exactly
  as it was.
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
KNEE_SOFTNESS = 0.03    # the legs' soft reach starts this share of full extension short of it
WALK_LEGS_STAGES = ("lower_return", "return")   # the legs there are the walk's alone
PLANTED_STAGES = ("lower_return", "return")   # where the blends make feet slide: the walk-off


@dataclass(frozen=True)
class PlantedFeet:
    """What :func:`plant_feet` made: ``motion`` (the body with its feet planted),
    ``heel`` and ``toe`` ``(F, 2)`` (left, right) the result's contacts, ``offset``
    ``(F, 2, 3)`` how far each ankle was moved."""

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
        self.heading = anatomy.heading(motion, world=world)
        self.num_frames = motion.num_frames


def _pivots(pos: np.ndarray, c: contacts.FootContacts) -> np.ndarray:
    """``(F, 2, 2, 3)``: per side the ankle and the toe joint (the ankle again without one)."""
    toes = np.where(c.toes >= 0, c.toes, c.ankles)
    return np.stack((pos[:, c.ankles], pos[:, toes]), axis=2)


def _columns(sources: SourceFrames, stages, walk: _Clip, reaction: _Clip) -> list:
    """``[(clip, frames (F,) float with NaN where it does not feed the legs)]``."""
    legs_walk = np.zeros(len(sources), dtype=bool)
    for name, first, last in stages:
        if name in WALK_LEGS_STAGES:
            legs_walk[first:last + 1] = True
    react = [np.where(legs_walk, np.nan, col) for col in (sources.reaction, sources.reaction_in)]
    return [(walk, sources.walk), (walk, sources.walk_in), (reaction, react[0]), (reaction, react[1])]


def carried_contacts(columns: list, num_frames: int) -> tuple:
    """``(heel, toe)`` ``(F, 2)`` of the result: planted where every clip frame feeding
    the legs (``columns`` as :func:`_columns`) has it planted; nothing fed, nothing
    planted."""
    heel = np.ones((num_frames, 2), dtype=bool)
    toe = np.ones((num_frames, 2), dtype=bool)
    fed = np.zeros(num_frames, dtype=bool)
    for clip, frames in columns:
        ok = np.isfinite(frames)
        idx = np.clip(np.round(np.where(ok, frames, 0)).astype(np.int64), 0, clip.num_frames - 1)
        heel &= np.where(ok[:, None], clip.contacts.heel[idx], True)
        toe &= np.where(ok[:, None], clip.contacts.toe[idx], True)
        fed |= ok
    return heel & fed[:, None], toe & fed[:, None]


def _source_steps(columns: list, yaw: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``(F, 2, 2, 3)``: each pivot's step into every result frame in the sources, turned
    by the heading from the clip to the result, averaged over the clips feeding the legs.
    A source frame following the previous result frame's (0 to 3 frames on) steps from
    it; any other (a jump) takes the clip's own step into it."""
    total = np.zeros((len(yaw), 2, 2, 3))
    count = np.zeros(len(yaw))
    for clip, frames in columns:
        ok = np.isfinite(frames)
        if not ok.any():
            continue
        cur = np.round(np.where(ok, frames, 0)).astype(np.int64).clip(0, clip.num_frames - 1)
        prev = np.concatenate(([-1], cur[:-1]))
        go = cur - prev
        natural = np.concatenate(([False], ok[:-1])) & (go >= 0) & (go <= 3)
        back = np.where(natural, prev, np.maximum(cur - 1, 0))
        step = clip.points[cur] - clip.points[back]
        turn = quat.from_axis_angle(np.broadcast_to(up, (len(yaw), 3)), yaw - clip.heading[cur])
        step = quat.rotate(turn[:, None, None], step)
        total += np.where(ok[:, None, None, None], step, 0.0)
        count += ok
    return total / np.maximum(count, 1)[:, None, None, None]


def _offsets(planted: np.ndarray, excess: np.ndarray, ease: int) -> np.ndarray:
    """``(F, 3)`` offset of one foot: minus the excess summed over each planted run (the
    run's first frame adds none), eased out to zero over ``ease`` frames after it."""
    n = len(planted)
    out = np.zeros((n, 3))
    fade = 1.0 - curves.curve("ease_in_out", np.arange(1, ease + 1) / (ease + 1))
    carry = np.zeros(3)
    last_end = None
    for start, stop in zip(*runs(planted)):
        if last_end is not None:
            k = start - last_end          # free frames between the runs
            m = min(k, ease)
            out[last_end:last_end + m] = carry * fade[:m, None]
            carry = carry * fade[k - 1] if k <= ease else np.zeros(3)
        steps = excess[start:stop].copy()
        steps[0] = 0.0
        out[start:stop] = carry - np.cumsum(steps, axis=0)
        carry = out[stop - 1]
        last_end = stop
    if last_end is not None:
        m = min(n - last_end, ease)
        out[last_end:last_end + m] = carry * fade[:m, None]
    return out


def _window(stages, num_frames: int, until, ease: int) -> np.ndarray:
    """``(F,)`` 0 .. 1: 1 inside ``PLANTED_STAGES`` before ``until``, easing to 0 over the
    last ``ease`` frames before any other frame (and from 0 after one)."""
    inside = np.zeros(num_frames, dtype=bool)
    for name, first, last in stages:
        if name in PLANTED_STAGES:
            inside[first:last + 1] = True
    inside[num_frames if until is None else max(0, int(until)):] = False
    idx = np.arange(num_frames)
    out_idx = np.nonzero(~inside)[0]
    if len(out_idx) == 0:
        return np.ones(num_frames)
    pos = np.searchsorted(out_idx, idx)
    after = out_idx[np.minimum(pos, len(out_idx) - 1)]
    before = out_idx[np.maximum(pos - 1, 0)]
    gap = np.minimum(np.where(after >= idx, after - idx, num_frames), np.where(before <= idx, idx - before, num_frames))
    return curves.curve("ease_in_out", np.clip(gap / (ease + 1), 0.0, 1.0))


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


def _solve_leg(rotations, world, parents, leg, target, idx, hinge) -> None:
    """Turn ``leg`` (thigh, shin, ankle) on frames ``idx`` so the ankle goes to
    ``target`` (the foot keeps its world orientation); writes into ``rotations``."""
    t, s, a = leg
    pos, rot = world
    sk_parents = parents
    sol = two_bone_ik(pos[idx, t], pos[idx, s], pos[idx, a], target, hinge=hinge[idx], softness=KNEE_SOFTNESS)
    pt = sk_parents[t]
    g_pt = rot[idx, pt] if pt >= 0 else quat.identity((len(idx),))
    rotations[idx, t] = quat.normalize(quat.mul(quat.conjugate(g_pt), quat.mul(sol.q_root, rot[idx, t])))
    rotations[idx, s] = quat.normalize(quat.mul(quat.conjugate(rot[idx, sk_parents[s]]),
                                                quat.mul(sol.q_mid, rot[idx, s])))
    new_parent = quat.mul(sol.q_root, quat.mul(sol.q_mid, rot[idx, sk_parents[a]]))
    rotations[idx, a] = quat.normalize(quat.mul(quat.conjugate(new_parent), rot[idx, a]))


def plant_feet(body: Motion, sources: SourceFrames, stages, walk: Motion, reaction: Motion, *,
               until: int = None, walk_world=None, reaction_world=None) -> PlantedFeet:
    """``body`` (the body result) with its planted feet kept planted (module doc).

    ``sources``: where each frame of ``body`` comes from, in frames of ``walk`` and
    ``reaction`` (the prepared clips: ``body``'s skeleton and rate); ``stages``: the
    body stages ``(name, first, last)``: feet are planted in ``PLANTED_STAGES`` before
    frame ``until`` (None: to the end), the offsets easing to zero inside them;
    ``*_world``: the clips' forward kinematics, if known.  Raises ValueError when the
    skeleton has no feet by role.  Does not mutate its inputs.
    """
    clips = _Clip(walk, walk_world), _Clip(reaction, reaction_world)
    columns = _columns(sources, stages, *clips)
    heel, toe = carried_contacts(columns, body.num_frames)
    ease = max(1, int(round(EASE_SECONDS * body.fps)))
    window = _window(stages, body.num_frames, until, ease)
    offset = np.zeros((body.num_frames, 2, 3))
    rotations = body.rotations.copy()
    for first, stop in zip(*runs(window > 0)):
        part = body.frames(first, stop)
        cols = [(clip, frames[first:stop]) for clip, frames in columns]
        rotations[first:stop], offset[first:stop] = _plant_block(
            part, cols, heel[first:stop], toe[first:stop], window[first:stop], clips[0].contacts, ease)
    return PlantedFeet(body.replace(rotations=rotations), heel, toe, offset)


def _plant_block(part: Motion, columns, heel, toe, window, c: contacts.FootContacts, ease: int) -> tuple:
    """``(rotations, offset)`` of a stretch ``part`` of the body inside the window
    (:func:`plant_feet`; ``columns``, ``heel``, ``toe``, ``window`` for its frames)."""
    world = part.forward_kinematics()
    yaw = anatomy.heading(part, world=world)
    pts = _pivots(world[0], c)
    excess = np.zeros_like(pts)
    excess[1:] = np.diff(pts, axis=0)
    excess -= _source_steps(columns, yaw, part.up_vector)
    excess[..., part.up_index] = 0.0   # heights stay the blend's: both clips stand on one floor
    offset = np.zeros((part.num_frames, 2, 3))
    rotations = part.rotations.copy()
    eps = 1e-7 * part.figure_height()
    for side, leg in enumerate(_legs(part, c)):
        pivot = np.where(heel[:, side, None], excess[:, side, 0], excess[:, side, 1])
        offset[:, side] = _offsets(heel[:, side] | toe[:, side], pivot, ease) * window[:, None]
        idx = np.nonzero(np.linalg.norm(offset[:, side], axis=-1) > eps)[0]
        if len(idx):
            hinge = elbow_hinge(part, leg, world)
            target = world[0][idx, leg[2]] + offset[idx, side]
            _solve_leg(rotations, world, part.skeleton.parents, leg, target, idx, hinge)
    return rotations, offset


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
                          reaction_world=ctx.reaction_world).motion
    except ValueError:
        return body
