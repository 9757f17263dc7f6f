"""Posture distances (paper §8.1) and the transition candidates they give (§8.2).

Posture distance = sum over joints of the Euclidean distances between root-relative
joint positions (:func:`posture_distance`).  The candidates of a motion graph are all
pairs of frames closer than a threshold, computed in cache-sized blocks so that only
those pairs are kept: no ``n x n x J`` array, not even an ``n x n`` matrix
(:func:`transition_candidates`); the local minima of the distance matrix are read
from the candidates alone.
"""

from __future__ import annotations

import numpy as np

from .. import quat
from ..anatomy import body_joints, pelvis_heading  # the body's knowledge (docs/design.md §8)
from ..motion import Motion
from .defaults import BLOCK_BYTES

# -- posture distance (§8.1) ----------------------------------------------------------------

def root_relative_positions(motion: Motion, *, remove_heading: bool = False, world=None) -> np.ndarray:
    """Root-relative body-joint positions ``(F, Jb, 3)`` for :func:`posture_distance`.

    World positions of the :func:`body_joints` minus the root-motion joint's position of
    the same frame (§4.1, §8.1).  With ``remove_heading`` (beyond the paper) each frame
    is also rotated about ``motion.up`` so the pelvis faces one common direction.
    ``world`` may pass a precomputed ``motion.forward_kinematics()``.  Does not mutate
    ``motion``.
    """
    pos, rot = world if world is not None else motion.forward_kinematics()
    hip = motion.hips_index()
    rel = (pos - pos[:, hip:hip + 1])[:, body_joints(motion)]
    if remove_heading:
        theta = pelvis_heading(motion, rot)
        q = quat.from_axis_angle(motion.up_vector, -theta)
        rel = quat.rotate(q[:, None, :], rel)
    return rel


def posture_distance(a, b) -> np.ndarray:
    """§8.1: sum over joints of the Euclidean distances between corresponding joints.

    ``a`` and ``b`` are root-relative positions ``(..., J, 3)`` (see
    :func:`root_relative_positions`), broadcast against each other; the result has
    their leading shape, in the motion's units.  Does not mutate its inputs.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.linalg.norm(a - b, axis=-1).sum(axis=-1)


# -- blockwise distances --------------------------------------------------------------------

def _augmented(P: np.ndarray) -> tuple:
    """Per-joint factors so one matmul gives squared distances: ``A[j] @ B[j]``.

    ``[a, |a|^2, 1] . [-2b, 1, |b|^2] = |a - b|^2``; a matmul with inner size 5 per
    joint replaces a ``(rows, cols, 3)`` difference array.
    """
    n, J, _ = P.shape
    sq = np.einsum("njk,njk->nj", P, P)
    ones = np.ones((n, J, 1))
    A = np.ascontiguousarray(np.concatenate((P, sq[..., None], ones), axis=-1).transpose(1, 0, 2))
    B = np.ascontiguousarray(np.concatenate((-2.0 * P, ones, sq[..., None]), axis=-1).transpose(1, 2, 0))
    return A, B


def _distance_block(A, B, rows, c0: int, c1: int, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """Posture distances between frames ``rows`` and ``c0 .. c1-1``, into ``out``."""
    for j in range(A.shape[0]):
        np.matmul(A[j, rows], B[j, :, c0:c1], out=tmp)
        np.maximum(tmp, 0.0, out=tmp)  # rounding can make a zero distance slightly negative
        if j == 0:
            np.sqrt(tmp, out=out)
        else:
            np.sqrt(tmp, out=tmp)
            out += tmp
    return out


def _block_rows(n: int, block_bytes: int) -> int:
    return int(max(1, min(n, block_bytes // (8 * max(n, 1)))))


def transition_candidates(positions: np.ndarray, threshold: float, *,
                          block_bytes: int = BLOCK_BYTES) -> tuple:
    """All pairs ``a < b`` with posture distance below ``threshold``, blockwise.

    ``positions`` are root-relative ``(n, J, 3)``.  Returns ``(a, b, d)`` sorted by
    ``(a, b)``.  Rows are processed in blocks of about ``block_bytes`` per array (two
    arrays of ``rows x n`` floats are live), so memory stays far below ``n x n``, let
    alone ``n x n x J``; only the candidates are kept.  Does not mutate its inputs.
    """
    P = np.asarray(positions, dtype=float)
    n = len(P)
    # Centring each joint changes no distance but shrinks |a|^2 + |b|^2 - 2 a.b's
    # cancellation error on near-equal postures.
    A, B = _augmented(P - P.mean(axis=0) if n else P)
    per = _block_rows(n, block_bytes)
    ia, ib, dd = [], [], []
    for r0 in range(0, n - 1, per):
        r1 = min(n - 1, r0 + per)
        c0 = r0 + 1
        out = np.empty((r1 - r0, n - c0))
        tmp = np.empty_like(out)
        _distance_block(A, B, slice(r0, r1), c0, n, out, tmp)
        # Only the strict upper triangle: column c0 + k belongs to row r0 + i when k >= i.
        below = out < threshold
        below &= np.arange(n - c0)[None, :] >= np.arange(r1 - r0)[:, None]
        i, k = np.nonzero(below)
        ia.append(i + r0)
        ib.append(k + c0)
        dd.append(out[i, k])
    if not ia:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return (np.concatenate(ia).astype(np.int64), np.concatenate(ib).astype(np.int64),
            np.concatenate(dd))


def _lookup(keys: np.ndarray, values: np.ndarray, x: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    """Entries ``(x, y)`` of the symmetric distance matrix known only by its candidates.

    0 on the diagonal, +inf outside the matrix or where the pair is not a candidate (it
    is then at or above the threshold, hence above every candidate).
    """
    lo, hi = np.minimum(x, y), np.maximum(x, y)
    if len(keys) == 0:
        return np.where(lo == hi, 0.0, np.inf)
    inside = (lo >= 0) & (hi < n)
    k = lo * n + hi
    pos = np.clip(np.searchsorted(keys, k), 0, len(keys) - 1)
    found = inside & (keys[pos] == k) & (lo != hi)
    return np.where(lo == hi, 0.0, np.where(found, values[pos], np.inf))


def _row_minima(a: np.ndarray, b: np.ndarray, d: np.ndarray, n: int) -> tuple:
    """Which candidate pairs are local minima along their row, for both directions.

    Pair ``(a, b)`` stands for the transition from ``a`` (row ``a``, compared with
    ``b - 1`` and ``b + 1``) and for the one from ``b`` (row ``b``, compared with
    ``a - 1`` and ``a + 1``).  Entries next to the diagonal compare with its 0, so the
    slope of the trivial near-diagonal band never counts as a minimum.
    """
    keys = a * n + b  # sorted: candidates come row-major
    from_a = (d <= _lookup(keys, d, a, b - 1, n)) & (d <= _lookup(keys, d, a, b + 1, n))
    from_b = (d <= _lookup(keys, d, a - 1, b, n)) & (d <= _lookup(keys, d, a + 1, b, n))
    return from_a, from_b


def _matrix_minima(a: np.ndarray, b: np.ndarray, d: np.ndarray, n: int) -> np.ndarray:
    """Which candidate pairs are local minima of the matrix in their 3 x 3 neighbourhood."""
    keys = a * n + b
    keep = np.ones(len(a), dtype=bool)
    for da in (-1, 0, 1):
        for db in (-1, 0, 1):
            if da or db:
                keep &= d <= _lookup(keys, d, a + da, b + db, n)
    return keep
