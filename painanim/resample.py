"""Resampling a Motion to another frame rate.

Translations are interpolated linearly and rotations by slerp on the shorter arc,
between the two source frames around each new sample time.  The first frame is kept;
the last new frame is the last one that falls inside the source clip.
"""

from __future__ import annotations

import numpy as np

from . import quat
from .motion import Motion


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


def resample(motion: Motion, fps: float) -> Motion:
    """A new Motion at ``fps`` frames per second covering the same time span."""
    fps = float(fps)
    if not fps > 0:
        raise ValueError("fps must be positive")
    if abs(fps - motion.fps) < 1e-9 * fps:
        return motion.copy()
    duration = (motion.num_frames - 1) / motion.fps
    n = int(np.floor(duration * fps + 1e-6)) + 1
    times = np.arange(n) * (motion.fps / fps)
    return sample(motion, times).replace(fps=fps)
