"""Visible repetition in a loop: windows of motion that play again (docs/design.md §5, §8).

A window of ``window_seconds`` (default 0.5 s) starting at frame ``i`` **reappears** at
frame ``j`` (``j - i`` at least the window's length, so the two do not overlap) when, on
every frame of the window and for every body joint, the root-relative joint positions
(:func:`distance.root_relative_positions`) at ``i + k`` and ``j + k`` lie within
``tolerance`` of each other (default 1 cm for a 1.7 m body, scaled to the figure).  Any
offset counts, not only back to back.  The measure is on positions, so a repeat hidden
under a transition's blend, or a near copy from another part of the source, counts as
well as the same source frames played twice.

:func:`repeated_windows` works on positions ``(n, J, 3)``, :func:`motion_repeats` on a
Motion.  Frame distances are computed in blocks (no ``n x n x J`` array); the window's
maximum runs along the diagonals of the ``n x n`` frame-distance matrix, which is kept
(a 20-s loop at 120 fps: 2400 x 2400 floats, 46 MB; at 30 fps under 3 MB).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..motion import Motion
from .distance import root_relative_positions

REPEAT_WINDOW_SECONDS = 0.5   # a window this long that plays again is a visible repeat...
REPEAT_TOLERANCE_M = 0.01     # ...when every joint is within this (metres, 1.7 m body) of its first showing
REFERENCE_HEIGHT_M = 1.7


class Repeats(NamedTuple):
    """What :func:`repeated_windows` found.

    pairs     ``(K, 2)`` int: ``(i, j)`` window starts, ``i < j``, that match
    windows   how many window starts ``i`` reappear later (at least one ``j``)
    window    the window's length in frames
    worst     the smallest window distance over non-overlapping pairs (largest joint
              distance on the window's worst frame, motion units); inf when the loop is
              shorter than two windows
    """

    pairs: np.ndarray
    windows: int
    window: int
    worst: float


def tolerance_for(motion: Motion, metres: float = REPEAT_TOLERANCE_M) -> float:
    """``metres`` for a 1.7 m body, in ``motion``'s units, scaled to its figure height."""
    return float(metres) * motion.figure_height() / REFERENCE_HEIGHT_M


def _frame_distances(P: np.ndarray) -> np.ndarray:
    """``(n, n)``: the largest joint distance between frames ``a`` and ``b`` of ``P (n, J, 3)``
    (one ``n x n`` product per joint, ``|a|^2 + |b|^2 - 2 a.b``)."""
    n, J = P.shape[:2]
    D2 = np.zeros((n, n))
    for j in range(J):
        p = P[:, j]
        sq = np.einsum("ij,ij->i", p, p)
        d2 = sq[:, None] + sq[None, :] - 2.0 * (p @ p.T)
        np.maximum(D2, d2, out=D2)
    return np.sqrt(np.maximum(D2, 0.0))


def repeated_windows(positions, fps: float, tolerance: float, window_seconds: float = REPEAT_WINDOW_SECONDS) \
        -> Repeats:
    """The windows of ``window_seconds`` of ``positions (n, J, 3)`` (root-relative, at
    ``fps``) that reappear within ``tolerance`` at any later, non-overlapping offset (see
    the module docstring).  Does not mutate ``positions``."""
    P = np.asarray(positions, dtype=float)
    n = len(P)
    w = max(1, int(round(window_seconds * fps)))
    starts = n - w + 1
    if starts < w + 1:
        return Repeats(np.zeros((0, 2), dtype=np.int64), 0, w, float("inf"))
    D = _frame_distances(P)
    # W[i, j] = max over k < w of D[i + k, j + k], for window starts i, j.
    W = D[:starts, :starts].copy()
    for k in range(1, w):
        np.maximum(W, D[k:k + starts, k:k + starts], out=W)
    i, j = np.triu_indices(starts, k=w)
    d = W[i, j]
    hit = d <= tolerance
    pairs = np.column_stack((i[hit], j[hit])).astype(np.int64)
    return Repeats(pairs, int(len(np.unique(pairs[:, 0]))), w, float(d.min()))


def motion_repeats(motion: Motion, tolerance: float = None, window_seconds: float = REPEAT_WINDOW_SECONDS,
                   world=None) -> Repeats:
    """:func:`repeated_windows` of ``motion``'s root-relative body-joint positions;
    ``tolerance`` defaults to :func:`tolerance_for` (1 cm for a 1.7 m body).  ``world``
    may pass ``motion.forward_kinematics()``.  Does not mutate ``motion``."""
    tol = tolerance_for(motion) if tolerance is None else float(tolerance)
    return repeated_windows(root_relative_positions(motion, world=world), motion.fps, tol, window_seconds)
