"""Resampling a Motion to another frame rate.

Translations are interpolated linearly and rotations by slerp on the shorter arc,
between the two source frames around each new sample time.  The first frame is kept;
the last new frame is the last one that falls inside the source clip.

A resampled result has a budget (docs/design.md §11): at most ``MAX_FRAMES`` frames
and ``MAX_SAMPLES`` joint-frames (frames x joints: 2 M of them are 112 MB of float64
arrays here and about 10 M keys in Blender).  :func:`resampled_frames` says how many
frames a resampling makes, or why it is refused, before anything is allocated.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from . import quat
from .motion import Motion

MAX_FRAMES = 1_000_000
MAX_SAMPLES = 2_000_000


def _real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def sample(motion: Motion, times: np.ndarray) -> Motion:
    """The motion at fractional source frame indices ``times`` (clamped to the clip)."""
    F = motion.num_frames
    t = np.clip(np.asarray(times, dtype=float), 0.0, F - 1)
    i0 = np.floor(t).astype(np.int64)
    i1 = np.minimum(i0 + 1, F - 1)
    w = t - i0
    tr = motion.translations
    trans = tr[i0] * (1.0 - w)[:, None, None] + tr[i1] * w[:, None, None]
    weight = np.broadcast_to(w[:, None], i0.shape + (motion.rotations.shape[1],))
    rot = quat.slerp(motion.rotations[i0], motion.rotations[i1], weight)
    # A sample on a source frame is that frame, bit for bit (slerp renormalises).
    rot = np.where((w == 0.0)[:, None, None], motion.rotations[i0], rot)
    return motion.replace(translations=trans, rotations=rot)


def resampled_frames(num_frames: int, source_fps: float, fps: float, joints: int = 1) -> int:
    """Frames of a ``num_frames`` clip at ``source_fps`` resampled to ``fps`` (same span).

    ValueError with the reason when a rate is not a positive finite number or the
    result is over the budget (``MAX_FRAMES``, ``MAX_SAMPLES`` with ``joints``).
    Pure arithmetic: safe for any input, nothing allocated.
    """
    for what, rate in (("source frame rate", source_fps), ("frame rate", fps)):
        if not (_real(rate) and math.isfinite(rate) and rate > 0):
            raise ValueError(f"resample: the {what} must be a positive number of frames per second, not {rate!r}")
    span = max(int(num_frames) - 1, 0) / float(source_fps)
    frames = span * float(fps)
    if not frames < MAX_FRAMES:          # also inf and overflowed
        raise ValueError(f"resample: {num_frames:,} frames at {source_fps:.4g} fps are {span:.4g} s, "
                         f"{frames:.4g} frames at {fps:.4g} fps; at most {MAX_FRAMES:,} frames")
    n = int(math.floor(frames + 1e-6)) + 1
    if n * max(int(joints), 1) > MAX_SAMPLES:
        raise ValueError(f"resample: {n:,} frames of {joints} joints at {fps:.4g} fps are "
                         f"{n * joints:,} joint-frames; at most {MAX_SAMPLES:,}")
    return n


def resample(motion: Motion, fps: float) -> Motion:
    """A new Motion at ``fps`` frames per second covering the same time span.

    ValueError (before allocating) for a rate that is not positive and finite, or a
    result over the budget (:func:`resampled_frames`).  Does not mutate ``motion``.
    """
    if not (_real(fps) and fps > 0):
        raise ValueError("fps must be positive")
    fps = float(fps)
    if abs(fps - motion.fps) < 1e-9 * fps:
        return motion.copy()
    n = resampled_frames(motion.num_frames, motion.fps, fps, motion.translations.shape[1])
    times = np.arange(n) * (motion.fps / fps)
    return sample(motion, times).replace(fps=fps)
