"""Variation on top of a synthesized loop, so that it does not visibly repeat (docs/design.md §5).

A stationary stretch gives a motion graph of a second or two of material; a long loop
over it plays the same source frames again and again, and the tabu only keeps a window
from repeating back to back.  Two seeded layers make each showing differ, both faded in
from nothing after the loop's first frame and out before its last, so the joins to the
stages around it are untouched:

* **timing** (:func:`time_warp`): the playback speed wanders between ``1 - warp`` and
  ``1 + warp`` (default 0.9-1.1x) along a smooth random curve (three slow sines of random
  rate and phase), its mean kept at 1 so the loop keeps its length and ends on its own
  last frame; it can be held at 1 around given frames (:func:`steady_weights`: a
  transition and its blend play at the speed they were made at);
* **sway** (:func:`sway_rotations`): the trunk (spine, chest, neck, head) leans and
  turns slowly about the body's left, forward and up axes, each a sum of three
  slow sines (``SWAY_HZ``) of random rate and phase, up to ``sway_degrees`` (6°) in
  all, the way a hurt person shifts and rocks; the same source frames shown twice carry
  different lean.

Nothing here mutates its inputs.
"""

from __future__ import annotations

import numpy as np

from .. import anatomy, curves, quat, resample
from ..motion import Motion

WARP = 0.1                   # playback speed 0.9-1.1x
WARP_HZ = (0.09, 0.4)        # the speed curve's sines: rates drawn in this range (Hz)
SWAY_DEGREES = 6.0            # the trunk's largest added lean/turn (all trunk joints together)
SWAY_HZ = (0.15, 0.45)        # its sines' rates drawn in this range (Hz)
FADE_SECONDS = 0.5           # both layers fade in after the first frame and out before the last
STEADY_EASE_SECONDS = 0.1    # the timing eases back from a steady stretch over this
TRUNK = ("spine_lower", "spine_mid", "chest", "neck", "head")


def _fade(n: int, fps: float) -> np.ndarray:
    """``(n,)``: 0 on the first and last frame, easing to 1 within ``FADE_SECONDS``."""
    k = max(1, int(round(FADE_SECONDS * fps)))
    i = np.arange(n, dtype=float)
    x = np.clip(np.minimum(i, n - 1 - i) / k, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def _wander(rng, n: int, fps: float, hz: tuple, dims: int = 1) -> np.ndarray:
    """``(n, dims)`` smooth random curves in [-1, 1]: three sines each, random rates in
    ``hz`` and random phases, scaled by the sum of their amplitudes."""
    t = np.arange(n)[:, None, None] / fps
    rate = rng.uniform(hz[0], hz[1], size=(1, dims, 3))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(1, dims, 3))
    amp = rng.uniform(0.5, 1.0, size=(1, dims, 3))
    return (amp * np.sin(2.0 * np.pi * rate * t + phase)).sum(axis=-1) / amp.sum(axis=-1)


def steady_weights(n: int, fps: float, frames, before: int, after: int) -> np.ndarray:
    """``(n,)`` in [0, 1]: 0 from ``before`` frames before each of ``frames`` to ``after``
    frames after it (a transition and its blend, played at the source's own speed),
    easing back to 1 over ``STEADY_EASE_SECONDS`` on either side."""
    hold = np.zeros(n, dtype=bool)
    for k in np.asarray(frames, dtype=np.int64):
        hold[max(0, k - before):min(n, k + after + 1)] = True
    if not hold.any():
        return np.ones(n)
    k = max(1, int(round(STEADY_EASE_SECONDS * fps)))
    x = np.clip(curves.frames_to(hold) / k, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def time_warp(n: int, fps: float, rng, warp: float = WARP, steady=None) -> np.ndarray:
    """``(n,)`` increasing frame positions from 0 to ``n - 1``: the playback speed
    ``1 + warp * wander``, faded to exactly 1 near both ends and where ``steady``
    (``(n,)`` weights in [0, 1], :func:`steady_weights`) is 0, its mean 1 over each
    stretch between such frames, so they play on whole frames (and the loop keeps its
    length)."""
    if n < 3 or warp <= 0.0:
        return np.arange(n, dtype=float)
    fade = _fade(n, fps) if steady is None else _fade(n, fps) * np.asarray(steady, dtype=float)
    x = warp * _wander(rng, n, fps, WARP_HZ)[:, 0]
    w = fade[:-1]                       # the weight of the step from frame i to i + 1
    d = w * x[:-1]
    for a, b in _stretches(w > 0):
        d[a:b] -= w[a:b] * (d[a:b].sum() / w[a:b].sum())
    pos = np.concatenate(([0.0], np.arange(1, n) + np.cumsum(d)))
    pos[-1] = n - 1
    return np.clip(pos, 0.0, n - 1)


def _stretches(mask: np.ndarray) -> list:
    """``(start, stop)`` of each run of True in ``mask``."""
    m = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2], edges[1::2]))


def sway_rotations(motion: Motion, rng, degrees: float = SWAY_DEGREES, world=None) -> np.ndarray:
    """``(n, J, 4)`` small local turns (identity off the trunk) to put before the trunk
    joints' local rotations: the lean and turn of the module docstring, faded in and
    out.  ``world`` may pass ``motion.forward_kinematics()``."""
    sk = motion.skeleton
    n = motion.num_frames
    out = quat.identity((n, len(sk)))
    rolemap = anatomy.detect_roles(sk)
    joints = [j for r in TRUNK if (j := anatomy.role_index(sk, r, rolemap)) is not None]
    if not joints or degrees <= 0.0 or n < 3:
        return out
    pos, rot = world if world is not None else motion.forward_kinematics()
    up = motion.up_vector
    forward = anatomy.facing(motion, rolemap=rolemap, world=(pos, rot))
    left = np.cross(up, forward)
    angles = np.radians(degrees) / len(joints) * _fade(n, motion.fps)[:, None] \
        * _wander(rng, n, motion.fps, SWAY_HZ, dims=3)
    for j in joints:
        parent = sk.parents[j]
        inv = quat.conjugate(rot[:, parent]) if parent >= 0 else quat.identity((n,))
        q = quat.identity((n,))
        for axis, a in zip((left, forward, np.broadcast_to(up, forward.shape)), angles.T):
            q = quat.mul(quat.from_axis_angle(quat.rotate(inv, axis), a), q)
        out[:, j] = q
    return out


def vary(motion: Motion, seed, *, warp: float = WARP, sway_degrees: float = SWAY_DEGREES, steady=None) -> tuple:
    """``(varied Motion, positions (n,))``: ``motion`` (a synthesized loop) played at the
    frame positions of :func:`time_warp` with :func:`sway_rotations` on its trunk; where
    ``steady`` (``(n,)`` weights, :func:`steady_weights`) is 0 the loop plays at its own
    speed, so a transition's blend plays as long as it was made.  The first and last
    frames are the input's own.  ``seed`` goes to ``numpy.random.default_rng`` (the same
    seed gives the same variation).  Does not mutate ``motion``."""
    rng = np.random.default_rng(seed)
    n = motion.num_frames
    pos = time_warp(n, motion.fps, rng, warp, steady)
    warped = resample.sample(motion, pos) if n > 2 else motion.copy()
    turns = sway_rotations(warped, rng, sway_degrees)
    rot = quat.normalize(quat.mul(turns, warped.rotations))
    return warped.replace(rotations=rot), pos
