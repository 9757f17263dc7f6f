"""Feet and the floor (docs/design.md §8): where a clip's feet are, and its floor.

The foot points are each foot's ankle, toe joint and toe tip (End Site), found by bone
role.  :func:`floor_height` is the height of a clip's floor: where its lowest foot point
rests in stance.  :func:`lift` moves a clip up or down (onto another
clip's floor, so two clips blended into one another stand on one floor).
:func:`foot_contacts` tells, frame by frame, which feet are planted, by the heel (the
ankle) and by the toe (the toe joint or its tip), separately.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import roles
from .blend import translate
from .motion import Motion

STANCE_SPEED = 0.4    # a foot point slower than this (m/s, 1.7 m body) is planted
# Foot contacts (:func:`foot_contacts`), for a 1.7 m body: a point lands when it comes
# within CONTACT_HEIGHT of its planted height and slower than CONTACT_SPEED; it stays
# planted until it rises RELEASE_HEIGHT above it or moves faster than RELEASE_SPEED.
CONTACT_HEIGHT = 0.03      # m
RELEASE_HEIGHT = 0.05      # m
CONTACT_SPEED = 0.6        # m/s
RELEASE_SPEED = 0.9        # m/s
CONTACT_MIN_SECONDS = 0.1  # shorter contacts are dropped
CONTACT_GAP_SECONDS = 0.05  # shorter breaks inside a contact are closed
FLAT_HEIGHT = 0.02         # a foot is flat on the floor: its lowest point this near it ...
FLAT_SPEED = 0.2           # ... and all its points this slow (how planted heights are measured)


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
    return _floor(motion, foot_points(motion, world), motion.figure_height() / 1.7)


def _floor(motion: Motion, pts: np.ndarray, scale: float) -> float:
    """:func:`floor_height` from the foot points ``pts`` and the figure's scale."""
    if not len(pts):
        return 0.0
    up = pts[..., motion.up_index]
    k = np.argmin(up, axis=1)
    low = up[np.arange(len(k)), k]
    speed = np.linalg.norm(np.gradient(pts, axis=0), axis=-1) * motion.fps if len(pts) > 1 else np.zeros(up.shape)
    stance = speed[np.arange(len(k)), k] < STANCE_SPEED * scale
    return float(np.median(low[stance])) if stance.any() else float(np.percentile(low, 5))


def lift(motion: Motion, offset: float) -> Motion:
    """``motion`` moved by ``offset`` along its up axis (new Motion)."""
    move = np.zeros(3)
    move[motion.up_index] = offset
    return translate(motion, move)


@dataclass(frozen=True)
class FootContacts:
    """Which feet are planted, frame by frame (:func:`foot_contacts`).

    heel, toe  ``(F, 2)`` bool, columns left and right: the heel (ankle joint) and the
               toe (toe joint, or its tip) planted
    ankles, toes  ``(2,)`` joint indices (left, right) of the ankles and toe joints (-1:
               the skeleton has no toe joint on that side; its toe is never planted)
    levels     ``(2, 2)`` the planted height above the floor of (heel, toe), per side
    floor      the clip's floor (:func:`floor_height`)
    """

    heel: np.ndarray
    toe: np.ndarray
    ankles: np.ndarray
    toes: np.ndarray
    levels: np.ndarray
    floor: float

    @property
    def planted(self) -> np.ndarray:
        """``(F, 2)``: the foot is planted (heel or toe)."""
        return self.heel | self.toe


def _hysteresis(on: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """True from a frame where ``on`` (and ``stay``) holds through the frames where
    ``stay`` holds: a contact starts on ``on`` and lasts while ``stay``."""
    idx = np.arange(len(on))
    last_on = np.maximum.accumulate(np.where(on & stay, idx, -1))
    last_break = np.maximum.accumulate(np.where(~stay, idx, -1))
    return last_on > last_break


def _clean_runs(mask: np.ndarray, min_len: int, max_gap: int) -> np.ndarray:
    """``mask`` with breaks of up to ``max_gap`` frames between two runs closed, then
    runs shorter than ``min_len`` frames dropped (new array)."""
    from .motiongraph import runs

    out = mask.copy()
    starts, stops = runs(~out)
    for a, b in zip(starts, stops):
        if 0 < a and b < len(out) and b - a <= max_gap:
            out[a:b] = True
    starts, stops = runs(out)
    for a, b in zip(starts, stops):
        if b - a < min_len:
            out[a:b] = False
    return out


def foot_contacts(motion: Motion, world=None) -> FootContacts:
    """Foot contacts of ``motion``, the heel and the toe of each foot apart
    (docs/design.md §8).

    Each foot point (ankle; toe joint, or its End Site tip when it has one) is measured
    above the clip's floor (:func:`floor_height`) against its planted height (its median
    height over the frames where its foot is flat on the floor: lowest point within
    ``FLAT_HEIGHT``, every point slower than ``FLAT_SPEED``; the 5th percentile if the
    foot never is).  With hysteresis, a point lands when it is within ``CONTACT_HEIGHT``
    of that height and slower than ``CONTACT_SPEED`` (3-D), and stays planted until it
    rises ``RELEASE_HEIGHT`` above it or moves faster than ``RELEASE_SPEED``; contacts
    shorter than ``CONTACT_MIN_SECONDS`` are dropped and breaks shorter than
    ``CONTACT_GAP_SECONDS`` closed.  Heights and speeds are for a 1.7 m body, scaled to
    the figure (``anatomy.figure_height``).  ``world`` may pass
    ``motion.forward_kinematics()``.  Raises ValueError when the skeleton has no feet
    by role.  Does not mutate ``motion``.
    """
    from . import quat

    sk = motion.skeleton
    rm = roles.detect(sk)
    ankles = [rm.index(f"foot_{s}", sk) for s in "lr"]
    if any(a is None for a in ankles):
        raise ValueError(f"the skeleton of {motion.name!r} has no left and right foot by role")
    toes = [rm.index(f"toe_{s}", sk) for s in "lr"]
    world = motion.forward_kinematics() if world is None else world
    pos, rot = world
    scale = motion.figure_height() / 1.7
    floor = _floor(motion, foot_points(motion, world), scale)
    u, fps, n = motion.up_index, motion.fps, motion.num_frames
    min_len = max(1, int(round(CONTACT_MIN_SECONDS * fps)))
    max_gap = int(round(CONTACT_GAP_SECONDS * fps))
    heel, toe = np.zeros((n, 2), dtype=bool), np.zeros((n, 2), dtype=bool)
    levels = np.zeros((2, 2))
    for side, (a, t) in enumerate(zip(ankles, toes)):
        pts = [pos[:, a]] if t is None else [pos[:, a], pos[:, t]]
        if t is not None and not np.isnan(sk.end_sites[t]).any():
            pts.append(pos[:, t] + quat.rotate(rot[:, t], sk.end_sites[t]))
        P = np.stack(pts, axis=1)
        z = P[..., u] - floor
        speed = np.linalg.norm(np.gradient(P, axis=0), axis=-1) * fps if n > 1 else np.zeros(z.shape)
        flat = (z.min(axis=1) < FLAT_HEIGHT * scale) & (speed.max(axis=1) < FLAT_SPEED * scale)
        level = np.median(z[flat], axis=0) if flat.sum() >= min_len else np.percentile(z, 5, axis=0)
        on = (z < level + CONTACT_HEIGHT * scale) & (speed < CONTACT_SPEED * scale)
        stay = (z < level + RELEASE_HEIGHT * scale) & (speed < RELEASE_SPEED * scale)
        planted = [_clean_runs(_hysteresis(on[:, i], stay[:, i]), min_len, max_gap) for i in range(P.shape[1])]
        heel[:, side] = planted[0]
        if t is not None:
            # the toe: its joint or its tip, whichever is planted (the lower of the two levels)
            toe[:, side] = np.logical_or.reduce(planted[1:])
            levels[side] = level[0], level[1:].min()
        else:
            levels[side] = level[0], np.nan
    return FootContacts(heel, toe, np.array(ankles), np.array([-1 if t is None else t for t in toes]), levels, floor)


STRAY_SPEED = 20.0          # m/s for a 1.7 m body: no joint of a moving person steps this fast
STRAY_FACTOR = 5.0          # ... nor this many times the clip's 99th-percentile joint step
STRAY_MAX_SECONDS = 0.2     # a stretch this short cut off by such steps is not part of the motion


class StrayFrameWarning(UserWarning):
    """Frames of a clip are left out of a default range: they are not part of the motion."""


def stray_frames(motion: Motion, world=None) -> np.ndarray:
    """``(F,)`` bool: frames that are not part of the motion (a T-pose frame 0 far from
    frame 1, an outlier frame).

    A step from one frame to the next is a break when some joint moves faster than
    ``STRAY_SPEED`` (for a 1.7 m body) and ``STRAY_FACTOR`` times the clip's 99th
    percentile of such steps.  The breaks cut the clip into stretches; a stretch shorter
    than ``STRAY_MAX_SECONDS`` and shorter than the longest is stray.  A clip without
    breaks has none.  Does not mutate ``motion``.
    """
    n = motion.num_frames
    out = np.zeros(n, dtype=bool)
    if n < 3:
        return out
    pos = motion.world_positions() if world is None else world[0]
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1) * motion.fps
    limit = max(STRAY_SPEED * motion.figure_height() / 1.7, STRAY_FACTOR * float(np.percentile(speed, 99)))
    breaks = np.nonzero(speed > limit)[0]
    if not len(breaks):
        return out
    label = np.zeros(n, dtype=np.int64)
    label[breaks + 1] = 1
    label = np.cumsum(label)
    sizes = np.bincount(label)
    short = (sizes < max(1, int(round(STRAY_MAX_SECONDS * motion.fps)))) & (sizes < sizes.max())
    return short[label]


def without_stray(mask: np.ndarray, motion: Motion, what: str, world=None) -> np.ndarray:
    """``mask`` with the :func:`stray_frames` of ``motion`` cleared (new array); warns
    (:class:`StrayFrameWarning`) naming them and ``what`` they are left out of."""
    import warnings

    stray = stray_frames(motion, world)
    if not stray.any():
        return np.asarray(mask, dtype=bool).copy()
    frames = np.nonzero(stray)[0]
    shown = ", ".join(str(int(f)) for f in frames[:5]) + (" ..." if len(frames) > 5 else "")
    warnings.warn(f"{motion.name!r}: frame(s) {shown} (at {motion.fps:g} fps) are not part of the motion (a jump "
                  f"to the next frame no body makes); left out of {what}", StrayFrameWarning, stacklevel=3)
    return np.asarray(mask, dtype=bool) & ~stray
