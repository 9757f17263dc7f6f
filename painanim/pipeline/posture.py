"""Protective posture: the trunk hunches while the character walks off in pain (paper §3.1,
Figure 1; docs/design.md §6).

A hurt person bends around the struck spot and shields it.  From the first frame of
``lower_return`` until the upper body is back in the walk, the spine, chest and neck flex
forward (the head tucks) and, when the blow came from one side, toward that side, by

    angle(f) = HUNCH_DEGREES * hunch * P(t) / P(t0) * in(f) * (1 - out(f))

where ``P`` is the pain (§6) at the frame's time ``t`` after the hit, ``t0`` the time of
the first frame of ``lower_return`` (so the hunch is in proportion to the pain, whole at
the first steps however long the get-up took), ``hunch`` the setting (0: off), ``in`` the
blend curve rising over the lower body's return blend from the first frame of
``lower_return`` and ``out`` the same curve over the upper body's blend into the walk
(``return``; both as the blends' own ratios, 0 on their first frame and 1 on their last):
the hunch eases in as the legs start walking, follows the pain as it decays, and is gone
when the upper body is back in the walk, so the plain walk after the
full return is the walk's own.  A pose that already leans forward takes less
(:func:`_room`): the hunch is scaled down as the frame's own lean nears ``MAX_LEAN``, so
a doubled-up reaction is not bent further.  The angle is shared by the
trunk joints (``SHARES``) as a turn about one world axis per frame: the body's left axis (a forward bend), tilted by
``LATERAL`` towards the body's forward axis for a bend to the struck side.  Each turn is
put before the joint's local rotation, expressed in its parent's frame, so the chain bends
as one; turns about one axis commute, so the joints' order does not matter.  The hand IK,
which runs after this, keeps the palm on the head.  Nothing is mutated.
"""

from __future__ import annotations

import numpy as np

from .. import anatomy, curves, quat
from ..motion import Motion
from .context import Context
from .schedule import pain_curve

HUNCH_DEGREES = 45.0      # the trunk's flexion at the first steps (summed over SHARES; the
                          # pelvis-to-neck lean moves about 0.4 of it: the lumbar base and the neck do not)
LATERAL = 0.3             # tan of the bend axis' tilt toward the struck side
HUNCH_LEAN = 20.0         # about the pelvis-to-neck lean a whole hunch adds (degrees)
MAX_LEAN = 45.0           # a pose leaning this far forward already (a doubled-up reaction) gets none
SHARES = {"spine_lower": 0.3, "spine_mid": 0.25, "chest": 0.25, "neck": 0.2}


def weights(ctx: Context, num_frames: int, lower_first: int, release_at: int) -> np.ndarray:
    """``(F,)``: ``angle(f) / HUNCH_DEGREES`` of the module doc (0 before ``lower_first``)."""
    s, sch = ctx.settings, ctx.schedule
    f = np.arange(num_frames, dtype=float)
    pain = pain_curve(s, (f - sch.approach) / ctx.fps)
    # The blends' own ratios (curves.ratio): 0 on their first frame, 1 on their last.
    span = max(1, sch.upper_blend - 1)
    ramp_in = curves.curve(s.blend_curve, (f - lower_first) / span)
    ramp_out = curves.curve(s.blend_curve, (f - release_at) / span)
    start = pain_curve(s, (lower_first - sch.approach) / ctx.fps)
    w = s.hunch * (pain / max(float(start), 1e-300)) * ramp_in * (1.0 - ramp_out)
    return np.where(f >= lower_first, w, 0.0)


def _room(part: Motion, pos: np.ndarray, forward: np.ndarray, rolemap) -> np.ndarray:
    """``(n,)`` how much of the hunch each frame of ``part`` takes: 1 while its
    pelvis-to-neck lean (as :mod:`painanim.quality` measures it, averaged over 0.25 s
    either side) stays below ``MAX_LEAN - HUNCH_LEAN``, falling to 0 at ``MAX_LEAN``."""
    sk = part.skeleton
    top = next((j for r in ("neck", "chest", "head") if (j := anatomy.role_index(sk, r, rolemap)) is not None), None)
    if top is None:
        return np.ones(len(pos))
    v = pos[:, top] - pos[:, part.hips_index()]
    lean = np.degrees(np.arctan2(np.sum(v * forward, axis=-1), v @ part.up_vector))
    h = max(0, int(round(0.25 * part.fps)))
    padded = np.concatenate((np.full(h, lean[0]), lean, np.full(h, lean[-1])))
    lean = np.convolve(padded, np.full(2 * h + 1, 1.0 / (2 * h + 1)), mode="valid")
    return np.clip((MAX_LEAN - lean) / HUNCH_LEAN, 0.0, 1.0)


def hunch(ctx: Context, base: Motion, lower_first: int, release_at: int) -> Motion:
    """``base`` with the protective hunch of the module doc on frames ``lower_first`` to
    the end of the upper body's blend after ``release_at`` (the first frame of
    ``return``).  ``base`` itself when the setting is 0 or nothing is left to bend."""
    w = weights(ctx, base.num_frames, lower_first, release_at)
    frames = np.flatnonzero(w > 0)
    sk = base.skeleton
    rolemap = anatomy.detect_roles(sk)
    joints = {j: share for r, share in SHARES.items() if (j := anatomy.role_index(sk, r, rolemap)) is not None}
    if not len(frames) or not joints:
        return base
    lo, hi = int(frames[0]), int(frames[-1]) + 1
    part = base.frames(lo, hi)
    pos, rot = part.forward_kinematics()
    forward = anatomy.facing(part, rolemap=rolemap, world=(pos, rot))
    left = np.cross(part.up_vector, forward)
    event = ctx.ranges.event
    side = {"left": 1.0, "right": -1.0}.get(event.from_side if event is not None else None, 0.0)
    axis = left - side * LATERAL * forward
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    room = _room(part, pos, forward, rolemap)
    angle = np.radians(HUNCH_DEGREES) * room * w[lo:hi] / sum(joints.values())
    out = base.rotations.copy()
    for j, share in joints.items():
        parent = sk.parents[j]
        g = rot[:, parent] if parent >= 0 else quat.identity((hi - lo,))
        turn = quat.from_axis_angle(quat.rotate(quat.conjugate(g), axis), share * angle)
        out[lo:hi, j] = quat.normalize(quat.mul(turn, out[lo:hi, j]))
    return base.replace(rotations=out)
