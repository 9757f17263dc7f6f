"""Feet and the floor (docs/design.md §8): where a clip's feet are, and its floor.

The foot points are each foot's ankle, toe joint and toe tip (End Site), found by bone
role.  :func:`floor_height` is the height of a clip's floor: where its lowest foot point
rests in stance.  :func:`lift` moves a clip up or down (onto another
clip's floor, so two clips blended into one another stand on one floor).
"""

from __future__ import annotations

import numpy as np

from . import roles
from .blend import translate
from .motion import Motion

STANCE_SPEED = 0.4    # a foot point slower than this (m/s, 1.7 m body) is planted


def foot_points(motion: Motion, world=None) -> np.ndarray:
    """``(F, P, 3)`` world positions of the foot points (ankles, toes, toe tips); the
    skeleton's lowest joints when it has no feet by role.  Does not mutate ``motion``."""
    pos = motion.world_positions() if world is None else world[0]
    sk = motion.skeleton
    rm = roles.detect(sk)
    joints = [j for r in ("foot_l", "foot_r", "toe_l", "toe_r") if (j := rm.index(r, sk)) is not None]
    if not joints:
        low = np.argsort(pos[0, :, motion.up_index])[:2]
        return pos[:, low]
    pts = [pos[:, joints]]
    _, rot = world if world is not None else motion.forward_kinematics()
    tips = [j for j in joints if not np.isnan(sk.end_sites[j]).any()]
    if tips:
        from . import quat

        pts.append(pos[:, tips] + quat.rotate(rot[:, tips], sk.end_sites[tips]))
    return np.concatenate(pts, axis=1)


def floor_height(motion: Motion, world=None) -> float:
    """The height (along the motion's up axis) of the floor the clip's feet stand on:
    the median of the lowest foot point over the frames where it is planted (slower than
    ``STANCE_SPEED`` for a 1.7 m body; a height band around the lowest level, as the
    quality figures use, is left out here because a foot dipping through the floor for a
    while, as the CMU walk's does, would drag the floor down with it).  Does not mutate
    ``motion``."""
    pts = foot_points(motion, world)
    if not len(pts):
        return 0.0
    up = pts[..., motion.up_index]
    k = np.argmin(up, axis=1)
    low = up[np.arange(len(k)), k]
    scale = motion.figure_height() / 1.7
    speed = np.linalg.norm(np.gradient(pts, axis=0), axis=-1) * motion.fps if len(pts) > 1 else np.zeros(up.shape)
    stance = speed[np.arange(len(k)), k] < STANCE_SPEED * scale
    return float(np.median(low[stance])) if stance.any() else float(np.percentile(low, 5))


def lift(motion: Motion, offset: float) -> Motion:
    """``motion`` moved by ``offset`` along its up axis (new Motion)."""
    move = np.zeros(3)
    move[motion.up_index] = offset
    return translate(motion, move)
