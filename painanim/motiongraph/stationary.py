"""Stationary frames, the loop range and selective looping (paper §8.1).

Stationary frames are those where the root-motion joint's ground-plane speed, measured
over ~0.2 s, is below a threshold given in the motion's own units (by default 0.15
figure heights per second, so cm, CMU units and metres all work).
:func:`longest_stationary_stretch` finds the default loop range: the longest run of
such frames, optionally inside a search window.  Nothing assumes the character stands:
a seated or lying stretch is found the same way.  :func:`selective_loop` trims the
non-stationary frames of a loop range, takes the first remaining posture as the
reference and drops postures farther than ``delta`` from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion
from .defaults import DELTA_HEIGHT_FRACTION, SMOOTH_SECONDS, STATIONARY_HEIGHTS_PER_SECOND
from .distance import body_joints, posture_distance, root_relative_positions

# -- stationary frames (§8.1) ---------------------------------------------------------------

def ground_speed(motion: Motion, smooth_seconds: float = SMOOTH_SECONDS, *, world=None) -> np.ndarray:
    """Ground-plane speed ``(F,)`` of the root-motion joint, in motion units per second.

    Measured as the ground-plane displacement over a window of ``smooth_seconds``
    centred on each frame (shortened at the clip ends), which is far less sensitive to
    mocap jitter than a frame-to-frame difference at 100-120 fps.  ``world`` may pass a
    precomputed ``motion.forward_kinematics()``.  Does not mutate ``motion``.
    """
    root = motion.root_positions(world)[:, list(motion.ground_axes)]
    F = len(root)
    if F < 2:
        return np.zeros(F)
    half = max(1, int(round(smooth_seconds * motion.fps / 2.0)))
    i = np.arange(F)
    a = np.clip(i - half, 0, F - 1)
    b = np.clip(i + half, 0, F - 1)
    return np.linalg.norm(root[b] - root[a], axis=-1) * motion.fps / (b - a)


def default_speed_threshold(motion: Motion) -> float:
    """0.15 figure heights per second, in the motion's own units per second."""
    return STATIONARY_HEIGHTS_PER_SECOND * motion.figure_height()


def stationary_frames(motion: Motion, speed_threshold: float = None, *,
                      smooth_seconds: float = SMOOTH_SECONDS, world=None) -> np.ndarray:
    """Bool mask ``(F,)``: frames where the root's ground-plane speed is below a threshold.

    ``speed_threshold`` is in motion units per second; by default
    :func:`default_speed_threshold` (0.15 figure heights per second: about 26 cm/s for a
    1.73 m figure, well under a slow step and well over mocap jitter).  The speed is
    :func:`ground_speed` (smoothed over ``smooth_seconds``); the up axis is read from
    the motion.  Does not mutate ``motion``.
    """
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    return ground_speed(motion, smooth_seconds, world=world) < speed_threshold


def runs(mask: np.ndarray) -> tuple:
    """Starts and (exclusive) stops of the True runs of a bool array."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]


def longest_stationary_stretch(motion: Motion, min_seconds: float = 1.0, *, search=None,
                               search_seconds=None, speed_threshold: float = None,
                               smooth_seconds: float = SMOOTH_SECONDS, world=None) -> tuple:
    """``(first, last)``, inclusive frames of the longest run of stationary frames.

    This is how the default loop range is found.  ``search=(start, stop)`` limits the
    search to frames ``start .. stop-1`` (either may be None); ``search_seconds`` gives
    the same window in seconds (e.g. ``(20, None)`` for the boxing clip, whose hit is
    at ~20 s).  Runs are clipped to the window.  The earliest run wins a tie.  Raises
    ValueError when no run lasts ``min_seconds``.  Any posture qualifies (standing,
    seated, lying): only the root's ground-plane motion is measured.  Does not mutate
    ``motion``.
    """
    F = motion.num_frames
    if search is not None and search_seconds is not None:
        raise ValueError("give search (frames) or search_seconds, not both")
    if search_seconds is not None:
        s0, s1 = search_seconds
        search = (None if s0 is None else int(round(s0 * motion.fps)),
                  None if s1 is None else int(round(s1 * motion.fps)))
    start, stop = (0, F) if search is None else search
    start = 0 if start is None else max(0, int(start))
    stop = F if stop is None else min(F, int(stop))
    if stop <= start:
        raise ValueError(f"empty search window ({start}, {stop}) in a {F}-frame motion")
    mask = stationary_frames(motion, speed_threshold, smooth_seconds=smooth_seconds, world=world)
    starts, stops = runs(mask[start:stop])
    need = max(1, int(np.ceil(min_seconds * motion.fps)))
    if len(starts) == 0 or (stops - starts).max() < need:
        longest = 0 if len(starts) == 0 else int((stops - starts).max())
        raise ValueError(f"no stationary stretch of {min_seconds:g} s ({need} frames) in frames "
                         f"{start}..{stop - 1}; the longest is {longest} frames")
    k = int(np.argmax(stops - starts))
    return int(start + starts[k]), int(start + stops[k] - 1)


# -- selective looping (§8.1) -----------------------------------------------------------------

@dataclass
class LoopSelection:
    """What §8.1 keeps of a loop range.

    frames        kept source frames, sorted ``(K,)``
    reference     the reference frame (first stationary frame of the range)
    delta         the posture-distance limit used, motion units
    distances     posture distance of each kept frame to the reference ``(K,)``
    stationary    number of stationary frames in the range before the delta cut
    speed_threshold  the ground-speed threshold used, motion units per second
    """

    frames: np.ndarray
    reference: int
    delta: float
    distances: np.ndarray
    stationary: int
    speed_threshold: float


def default_delta(motion: Motion) -> float:
    """``0.10 * figure_height * body joints``: postures whose joints sit on average more
    than a tenth of the figure's height from the reference are another posture.

    Chosen on the real clips: it keeps all of the CMU and Bandai standing stretches and
    cuts the boxer's seated stretch where he starts gathering himself to get up
    (~27.3 s of 24.5-27.8 s).
    """
    return DELTA_HEIGHT_FRACTION * motion.figure_height() * len(body_joints(motion))


def selective_loop(motion: Motion, first: int, last: int, delta: float = None, *,
                   speed_threshold: float = None, smooth_seconds: float = SMOOTH_SECONDS,
                   remove_heading: bool = False, world=None, positions=None) -> LoopSelection:
    """§8.1 on frames ``first .. last`` (inclusive): trim, pick the reference, cut at delta.

    Non-stationary frames (:func:`stationary_frames`) are dropped, the first remaining
    one is the reference, and frames whose :func:`posture_distance` to it exceeds
    ``delta`` (default :func:`default_delta`) are dropped.  ``positions`` may pass
    :func:`root_relative_positions` of the whole motion.  Does not mutate ``motion``.
    """
    F = motion.num_frames
    first, last = int(first), int(last)
    if not 0 <= first <= last < F:
        raise ValueError(f"loop range ({first}, {last}) outside the motion's {F} frames")
    world = world if world is not None else motion.forward_kinematics()
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    mask = stationary_frames(motion, speed_threshold, smooth_seconds=smooth_seconds, world=world)
    cand = first + np.nonzero(mask[first:last + 1])[0]
    if len(cand) == 0:
        raise ValueError(f"no stationary frame in {first}..{last}")
    if positions is None:
        positions = root_relative_positions(motion, remove_heading=remove_heading, world=world)
    ref = int(cand[0])
    dist = posture_distance(positions[cand], positions[ref])
    if delta is None:
        delta = default_delta(motion)
    keep = dist <= delta
    return LoopSelection(frames=cand[keep].astype(np.int64), reference=ref, delta=float(delta),
                         distances=dist[keep], stationary=int(len(cand)),
                         speed_threshold=float(speed_threshold))
