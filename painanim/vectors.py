"""Row-wise 3D vector helpers shared by the IK solver, the anatomy and the reach.

Vectors are ``(..., 3)`` arrays, one per row.  No function here mutates its inputs.
"""

from __future__ import annotations

import numpy as np


def norm(v) -> np.ndarray:
    """Lengths ``(...)`` of the vectors ``v (..., 3)``."""
    return np.linalg.norm(v, axis=-1)


def unit(v, eps=1e-300) -> np.ndarray:
    """``v`` divided by its length (by ``eps`` where shorter): unit vectors, zero stays zero."""
    n = norm(v)[..., None]
    return v / np.maximum(n, eps)


def fill_invalid(valid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` with each invalid row replaced by the nearest earlier valid row (the
    first valid one before it).  All valid or none valid: ``values`` itself."""
    if np.all(valid) or not np.any(valid):
        return values
    idx = np.where(valid, np.arange(len(valid)), 0)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(valid))
    idx[:first] = first
    return values[idx]


def any_perpendicular(v) -> np.ndarray:
    """Unit vectors perpendicular to ``v (N, 3)``."""
    a = np.abs(v)
    e = np.zeros_like(v)
    e[np.arange(len(v)), np.argmin(a, axis=-1)] = 1.0
    return unit(np.cross(v, e))
