"""Interpolation curves for blends, hand reaches and decay ramps (paper §6.2).

One table drives every transition in PainAnim: clip blends (§6.2), partial blends
(§6.3), the hand's reach and release (§7.2) and the decaying constraints (§9).
The formulas are those of ``docs/design.md`` §2, with ``n = t_b - 1``:

=============  ==========================  ==========  ==========
curve          r_f                         r at f = 0  r at f = n
=============  ==========================  ==========  ==========
linear         f / n                       0           1
sine           sin(pi f / (2 n))           0           1
parabolic      f^2 / n^2                   0           1
ease_in_out    (1 - cos(pi f / n)) / 2     0           1
=============  ==========================  ==========  ==========

The paper's printed ease-in ease-out formula is 0.5 at f = 0 and about 0.988 at f = n
(see the erratum in ``docs/design.md`` §2); the table's form is the curve its text
describes, and is what :func:`ratio` returns.  ``t_b == 1`` is a cut (``[1.0]``).

Nothing here mutates its inputs.
"""

from __future__ import annotations

import numbers

import numpy as np

CURVES = ("linear", "sine", "parabolic", "ease_in_out")


def _check_kind(kind) -> str:
    if kind not in CURVES:
        raise ValueError(f"unknown interpolation curve {kind!r}; expected one of {', '.join(CURVES)}")
    return kind


def _shape(kind: str, u: np.ndarray) -> np.ndarray:
    if kind == "linear":
        return u.copy()
    if kind == "sine":
        return np.sin(0.5 * np.pi * u)
    if kind == "parabolic":
        return u * u
    return 0.5 * (1.0 - np.cos(np.pi * u))


def curve(kind: str, u) -> np.ndarray:
    """The curve ``kind`` at fractional positions ``u`` (0 = start, 1 = end).

    ``u`` is clipped to [0, 1]; the result has ``u``'s shape, with exactly 0.0 where
    ``u <= 0`` and exactly 1.0 where ``u >= 1``.  ``ratio(kind, t_b)`` equals
    ``curve(kind, arange(t_b) / (t_b - 1))``.
    """
    _check_kind(kind)
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    r = _shape(kind, u)
    # Floating point must not leave a blend a hair short of either clip.
    r = np.where(u <= 0.0, 0.0, np.where(u >= 1.0, 1.0, r))
    return np.clip(r, 0.0, 1.0)


def ratio(kind: str, t_b) -> np.ndarray:
    """Blend ratios ``r_f`` for ``f = 0 .. t_b-1``, shape ``(t_b,)``.

    ``r[0] == 0.0`` and ``r[-1] == 1.0`` exactly; non-decreasing.  ``t_b == 1`` is a
    cut and gives ``array([1.0])``.  Raises ValueError for ``t_b < 1``, a
    non-integer ``t_b`` or an unknown ``kind`` (the message lists :data:`CURVES`).
    """
    _check_kind(kind)
    if isinstance(t_b, (bool, np.bool_)):
        raise ValueError(f"blend length t_b must be a whole number of frames, got {t_b!r}")
    if not isinstance(t_b, numbers.Integral):
        if isinstance(t_b, numbers.Real) and float(t_b).is_integer():
            t_b = int(t_b)
        else:
            raise ValueError(f"blend length t_b must be a whole number of frames, got {t_b!r}")
    t_b = int(t_b)
    if t_b < 1:
        raise ValueError(f"blend length t_b must be at least 1 frame, got {t_b}")
    if t_b == 1:
        return np.array([1.0])
    return curve(kind, np.arange(t_b) / (t_b - 1))


def frames_to(mask) -> np.ndarray:
    """``(n,)`` int: frames from each frame to the nearest True of the bool ``mask``
    ``(n,)`` (0 on its True frames; at least one has to be True): what an ease from or
    towards a set of frames is measured by."""
    mask = np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(mask)
    i = np.arange(len(mask))
    pos = np.clip(np.searchsorted(idx, i), 0, len(idx) - 1)
    lo = idx[np.maximum(pos - 1, 0)]
    return np.minimum(np.abs(i - lo), np.abs(i - idx[pos]))
