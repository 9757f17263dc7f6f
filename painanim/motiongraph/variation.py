"""Variation on top of a synthesized loop, so that it does not visibly repeat (docs/design.md §5).

A stationary stretch gives a motion graph of a second or two of material; a long loop
over it plays the same source frames again and again, and the tabu only keeps a window
from repeating back to back.  Two seeded layers make each showing differ, both faded in
from nothing after the loop's first frame and out before its last, so the joins to the
stages around it are untouched:

* **timing** (:func:`time_warp`): the playback speed wanders between ``1 - warp`` and
  ``1 + warp`` (default 0.9-1.1x) along a smooth random curve (three slow sines of random
  rate and phase), its mean kept at 1 so the loop keeps its length and ends on its own
  last frame;
* **sway** (:func:`sway_rotations`): the trunk (spine, chest, neck, head) leans and
  turns slowly about the body's left, forward and up axes, each a sum of three
  slow sines (``SWAY_HZ``) of random rate and phase, up to ``sway_degrees`` (12°) in
  all, the way a hurt person shifts and rocks; the same source frames shown twice carry
  different lean.

Nothing here mutates its inputs.
"""

from __future__ import annotations

import numpy as np

from .. import anatomy, quat, resample
from ..motion import Motion

WARP = 0.1                   # playback speed 0.9-1.1x
WARP_HZ = (0.09, 0.4)        # the speed curve's sines: rates drawn in this range (Hz)
SWAY_DEGREES = 12.0          # the trunk's largest added lean/turn (all trunk joints together)
SWAY_HZ = (0.15, 0.6)        # its sines' rates drawn in this range (Hz)
FADE_SECONDS = 0.5           # both layers fade in after the first frame and out before the last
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


def time_warp(n: int, fps: float, rng, warp: float = WARP) -> np.ndarray:
    """``(n,)`` increasing frame positions from 0 to ``n - 1``: the playback speed
    ``1 + warp * wander``, faded to exactly 1 near both ends, its mean over the loop 1."""
    if n < 3 or warp <= 0.0:
        return np.arange(n, dtype=float)
    fade = _fade(n, fps)
    x = warp * _wander(rng, n, fps, WARP_HZ)[:, 0]
    d = fade * x
    w = fade[:-1]
    d = d[:-1] - fade[:-1] * (d[:-1].sum() / w.sum()) if w.sum() > 0 else np.zeros(n - 1)
    pos = np.concatenate(([0.0], np.arange(1, n) + np.cumsum(d)))
    pos[-1] = n - 1
    return np.clip(pos, 0.0, n - 1)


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


def vary(motion: Motion, seed, *, warp: float = WARP, sway_degrees: float = SWAY_DEGREES) -> tuple:
    """``(varied Motion, positions (n,))``: ``motion`` (a synthesized loop) played at the
    frame positions of :func:`time_warp` with :func:`sway_rotations` on its trunk; the
    first and last frames are the input's own.  ``seed`` goes to
    ``numpy.random.default_rng`` (the same seed gives the same variation).  Does not
    mutate ``motion``."""
    rng = np.random.default_rng(seed)
    n = motion.num_frames
    pos = time_warp(n, motion.fps, rng, warp)
    warped = resample.sample(motion, pos) if n > 2 else motion.copy()
    turns = sway_rotations(warped, rng, sway_degrees)
    rot = quat.normalize(quat.mul(turns, warped.rotations))
    return warped.replace(rotations=rot), pos
