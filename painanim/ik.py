"""Analytic two-bone IK: a chain of two bones sent to a goal (docs/design.md §4).

Generic: it knows nothing of arms or bodies (:mod:`painanim.reach` sends a hand to the
head with it, :mod:`painanim.anatomy` says which joints are the arm).  IKAN's analytic
core: :func:`two_bone_ik` bends the mid joint about a hinge to the distance the law of
cosines asks for, then turns the whole chain about the root so the effector reaches
the goal with the mid joint in the plane through root, goal and a pole, on the pole's
side.  Out of reach the distance is soft-clamped (:func:`soft_reach`): the chain
straightens smoothly as the goal approaches full reach and never passes it.

No function here mutates its inputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import quat
from .vectors import any_perpendicular, fill_invalid, norm, unit

DEFAULT_SOFTNESS = 0.02  # the soft zone starts this share of full reach short of it


def soft_reach(distance, max_reach, soft_start):
    """Distances soft-clamped below ``max_reach`` (all arrays broadcast).

    Identity up to ``soft_start``; beyond it ``start + s (1 - exp(-(d - start) / s))``
    with ``s = max_reach - start``: continuous with a continuous slope, increasing, and
    always below ``max_reach``.  ``soft_start >= max_reach`` is a hard clamp.
    """
    d = np.asarray(distance, dtype=float)
    dmax = np.asarray(max_reach, dtype=float)
    start = np.minimum(np.asarray(soft_start, dtype=float), dmax)
    s = dmax - start
    safe = np.where(s > 0.0, s, 1.0)
    soft = start + s * -np.expm1(-(d - start) / safe)
    return np.where(d <= start, d, np.where(s > 0.0, soft, dmax))


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`two_bone_ik`, one row per frame.

    q_root    world rotation about the root joint (shoulder) applied to the whole chain
    q_mid     world rotation about the mid joint (elbow) applied to the lower bone
              *before* ``q_root``: new upper world rotation ``q_root * G_upper``, new
              lower world rotation ``q_root * q_mid * G_lower``
    mid, end  the solved mid (elbow) and end (effector) positions
    goal_distance, reach, max_reach   |goal - root|, the distance reached, full reach
    reachable goal_distance <= max_reach
    """

    q_root: np.ndarray
    q_mid: np.ndarray
    mid: np.ndarray
    end: np.ndarray
    goal_distance: np.ndarray
    reach: np.ndarray
    max_reach: np.ndarray
    reachable: np.ndarray


def two_bone_ik(root_pos, mid_pos, end_pos, target, pole=None, hinge=None,
                softness: float = DEFAULT_SOFTNESS, source_start=None) -> IKSolution:
    """Analytic two-bone IK, vectorised over frames (``(F, 3)`` or ``(3,)`` inputs).

    ``root_pos``, ``mid_pos``, ``end_pos``: the source chain (shoulder, elbow and the
    effector, a point rigid with the lower bone: wrist or palm).  ``target``: where the
    effector should go.  ``pole``: a point fixing the swivel plane, by default the
    source elbow (``mid_pos``): the solved elbow lies in the plane through root, target
    and pole, on the pole's side.  ``hinge``: the world axis the mid joint bends about,
    by default the normal of the source chain's plane (frames where the source is
    straight take the nearest bent frame's axis).

    The goal distance is soft-clamped (:func:`soft_reach`): the soft zone starts at
    ``(1 - softness)`` of full reach, or later where the source chain is already
    straighter than that (up to ``1 - softness/4``), so a goal equal to the source
    effector gives back the source pose.  ``source_start`` (per row, 0 .. 1) sets
    that yield instead: 1 starts the zone at the source's own reach however straight,
    0 always at ``1 - softness``; :func:`painanim.reach.reach_hand` fades it out as its weight rises.
    A goal inside the reach is met within ``softness * max_reach / e``; a goal beyond
    it leaves the arm just short of straight.
    Goals nearer than the folded chain allows are clamped to the folded distance.
    Rows are independent (no frame-to-frame state); a pole exactly on the root-goal
    axis takes the nearest row's swivel.  Inputs are not mutated.
    """
    a, b, c, t = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (root_pos, mid_pos, end_pos, target))
    n_frames = max(len(a), len(b), len(c), len(t))
    a, b, c, t = (np.broadcast_to(x, (n_frames, 3)) for x in (a, b, c, t))
    pole = b if pole is None else np.broadcast_to(np.atleast_2d(np.asarray(pole, dtype=float)), (n_frames, 3))
    n = _hinge_axes(a, b, c, hinge)
    bent = _bend(a, b, c, t, n, softness, source_start)
    q_root = _swing(a, b, t, n, pole, bent)
    mid = a + quat.rotate(q_root, b - a)
    end = a + quat.rotate(q_root, bent.end - a)
    return IKSolution(q_root, bent.q_mid, mid, end, bent.dist, norm(end - a), bent.dmax, bent.dist <= bent.dmax)


def _hinge_axes(a, b, c, hinge) -> np.ndarray:
    """Unit hinge axes ``(F, 3)``: ``hinge`` broadcast, or the source chain's plane
    normal (straight frames take the nearest bent frame's, a never bent chain any axis
    normal to its upper bone)."""
    if hinge is not None:
        return unit(np.broadcast_to(np.atleast_2d(np.asarray(hinge, dtype=float)), (len(a), 3)))
    ab = b - a
    bc = c - b
    n = np.cross(ab, bc)
    ok = norm(n) > 1e-6 * norm(ab) * norm(bc)
    return unit(fill_invalid(ok, n) if np.any(ok) else any_perpendicular(ab))


class _Bent(NamedTuple):
    """The chain bent at its mid joint (:func:`_bend`), before the swing."""

    q_mid: np.ndarray   # (F, 4) the mid joint's world turn
    end: np.ndarray     # (F, 3) the effector after the bend
    dist: np.ndarray    # (F,) |goal - root|
    dmax: np.ndarray    # (F,) full reach about the hinge
    scale: np.ndarray   # (F,) the chain's length (a floor for tolerances)


def _bend(a, b, c, t, n, softness, source_start) -> _Bent:
    """Bend the mid joint about ``n`` to the soft-clamped goal distance (law of cosines)."""
    l1 = norm(b - a)
    l2 = norm(c - b)
    scale = np.maximum(l1 + l2, 1e-300)
    # Rotating W = c - b about the hinge n changes only its component normal to n.
    A = a - b
    W = c - b
    an = np.sum(A * n, -1)
    wn = np.sum(W * n, -1)
    Ap = A - an[:, None] * n
    Wp = W - wn[:, None] * n
    ap = norm(Ap)
    wp = norm(Wp)
    base = l1 * l1 + l2 * l2 - 2.0 * an * wn
    dmax = np.sqrt(np.maximum(base + 2.0 * ap * wp, 0.0))
    dmin = np.sqrt(np.maximum(base - 2.0 * ap * wp, 0.0))
    phi0 = np.arctan2(np.sum(n * np.cross(Ap, Wp), -1), np.sum(Ap * Wp, -1))

    dist = norm(t - a)
    d_src = norm(c - a)
    soft = float(softness) * dmax
    if source_start is None:
        start = np.clip(d_src, dmax - soft, dmax - 0.25 * soft)
    else:
        keep = np.clip(np.asarray(source_start, dtype=float), 0.0, 1.0)
        start = (dmax - soft) + keep * np.maximum(np.minimum(d_src, dmax) - (dmax - soft), 0.0)
    d_eff = soft_reach(dist, dmax, start)
    # The end never quite reaches full extension: a straight chain has no swivel plane.
    d_eff = np.minimum(d_eff, dmax * (1.0 - 1e-9))
    d_eff = np.maximum(d_eff, dmin + 1e-9 * scale)
    denom = np.maximum(2.0 * ap * wp, 1e-300)
    cos_phi1 = np.clip((base - d_eff * d_eff) / denom, -1.0, 1.0)
    phi1 = np.where(phi0 < 0.0, -1.0, 1.0) * np.arccos(cos_phi1)
    q_mid = quat.from_axis_angle(n, phi1 - phi0)
    return _Bent(q_mid, b + quat.rotate(q_mid, W), dist, dmax, scale)


def _swing(a, b, t, n, pole, bent: _Bent) -> np.ndarray:
    """``q_root (F, 4)``: the turn about the root mapping the bent chain's (effector,
    mid joint) frame onto the goal's, the mid joint towards ``pole``."""
    ab = b - a
    x0 = unit(bent.end - a)
    u_ok = bent.dist > 1e-9 * bent.scale
    u = np.where(u_ok[:, None], (t - a) / np.maximum(bent.dist, 1e-300)[:, None], x0)
    y0 = ab - np.sum(ab * x0, -1)[:, None] * x0
    y0_ok = norm(y0) > 1e-12 * bent.scale
    y0 = np.where(y0_ok[:, None], y0, np.cross(n, x0))
    y0 = unit(y0)
    pv = pole - a
    v = pv - np.sum(pv * u, -1)[:, None] * u
    v_ok = norm(v) > 1e-6 * np.maximum(norm(pv), 1e-300)
    if np.any(v_ok):
        v = fill_invalid(v_ok, v)
        v = v - np.sum(v * u, -1)[:, None] * u
    else:
        # No usable pole anywhere: keep the bent chain's own elbow side after the swing.
        v = quat.rotate(quat.between(x0, u), y0)
    v = unit(v)
    m0 = np.stack((x0, y0, np.cross(x0, y0)), axis=-1)
    m1 = np.stack((u, v, np.cross(u, v)), axis=-1)
    return quat.from_matrix(m1 @ np.swapaxes(m0, -1, -2))
