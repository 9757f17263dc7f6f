"""The last hurt pose kept alive while the legs walk off (docs/design.md §9).

Holding the reaction's last frame froze the upper body for the whole lower_return (its
joints' angular speed exactly 0) and stopped a moving hand dead in one frame.  The hold
is made of the last pose plus two layers, both starting from nothing so nothing jumps:

* the motion it had, carried on and dying away: each upper-body joint keeps turning the
  way it turned over the last frame, slowing exponentially (``DECAY_SECONDS``, sooner for
  a joint so fast that it would turn more than ``MAX_CARRY`` in all), so the body comes to
  rest instead of stopping (the root and the legs, which blend into the walk, keep the
  last pose);
* breathing and sway: the trunk (spine, chest, neck, head) and the upper arms turn
  slightly about the body's left axis (``BREATH``) and forward axis (``SWAY``) at two
  unrelated rates, faded in over the same time, the way a standing person is never
  quite still.
"""

from __future__ import annotations

import numpy as np

from .. import anatomy, quat
from .. import blend as _blend
from ..motion import Motion

DECAY_SECONDS = 0.2                 # the last frame's motion dies away over about this long
MAX_CARRY = np.radians(15.0)        # ... turning a joint by at most this much in all
BREATH = (np.radians(1.5), 0.30)    # (amplitude, Hz) about the body's left axis
SWAY = (np.radians(1.0), 0.47)      # (amplitude, Hz) about its forward axis
LIVING = ("spine_lower", "spine_mid", "chest", "neck", "head", "upper_arm_l", "upper_arm_r")


def _carried(last_two: Motion, num_frames: int) -> np.ndarray:
    """Rotations ``(n, J, 4)``: the last frame's turn of each upper-body joint carried on
    for ``num_frames`` frames after it and dying away (the root and the legs, which walk
    off, keep the last pose)."""
    q0, q1 = last_two.rotations[0], last_two.rotations[1]
    upper = _blend.region_weights(last_two.skeleton, "lower") < 1.0
    q0 = np.where(upper[:, None], q0, q1)
    d = quat.canonical(quat.mul(q1, quat.conjugate(q0)))           # the last frame's turn, parent frame
    angle = quat.angle(d)
    axis = d[:, 1:] / np.maximum(np.linalg.norm(d[:, 1:], axis=-1, keepdims=True), 1e-12)
    tau = max(1.0, DECAY_SECONDS * last_two.fps)
    # a fast joint keeps its speed and slows sooner: its travel (angle * tau) stays within MAX_CARRY
    tau = np.clip(MAX_CARRY / np.maximum(angle, 1e-12), 1.0, tau)
    t = np.arange(1, num_frames + 1, dtype=float)[:, None]
    s = tau * (1.0 - np.exp(-t / tau))                              # frames of travel, tending to tau
    angle = np.minimum(angle, MAX_CARRY)                            # (a turn over a frame above it: capped)
    turn = quat.from_axis_angle(axis[None], angle[None] * s)
    return quat.mul(turn, np.broadcast_to(q1, turn.shape))


def _breathing(last: Motion, num_frames: int) -> np.ndarray:
    """``(n, J, 4)`` small turns (identity for most joints) to put before the local
    rotations of the living joints (:data:`LIVING`)."""
    sk = last.skeleton
    out = quat.identity((num_frames, len(sk)))
    rolemap = anatomy.detect_roles(sk)
    joints = [j for r in LIVING if (j := anatomy.role_index(sk, r, rolemap)) is not None]
    if not joints:
        return out
    pos, rot = last.forward_kinematics()
    forward = anatomy.facing(last, rolemap=rolemap, world=(pos, rot))[0]
    up = last.up_vector
    left = np.cross(up, forward)
    t = np.arange(1, num_frames + 1) / last.fps
    fade = 1.0 - np.exp(-t / DECAY_SECONDS)
    breath = BREATH[0] * fade * np.sin(2 * np.pi * BREATH[1] * t)
    sway = SWAY[0] * fade * np.sin(2 * np.pi * SWAY[1] * t + 1.0)
    for j in joints:
        parent = sk.parents[j]
        g = rot[0, parent] if parent >= 0 else quat.identity()
        inv = quat.conjugate(g)
        a = quat.from_axis_angle(quat.rotate(inv, left)[None], breath)
        b = quat.from_axis_angle(quat.rotate(inv, forward)[None], sway)
        out[:, j] = quat.mul(a, b)
    return out


def living_hold(last_two: Motion, num_frames: int) -> Motion:
    """``num_frames`` frames after ``last_two`` (the hurt part's last two frames): its
    last pose, its last motion carried on and dying away, breathing and swaying."""
    rot = quat.normalize(quat.mul(_breathing(last_two.frames(1, 2), num_frames), _carried(last_two, num_frames)))
    trans = np.repeat(last_two.translations[1:2], num_frames, axis=0)
    return last_two.replace(rotations=rot, translations=trans)
