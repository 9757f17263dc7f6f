"""The hand to the impact point: target, reach profile, path, arc and two-bone IK (paper §7).

``algorithms.md`` §4 made precise, and where it goes beyond the paper:

* **Target (§7.1).**  A point given in the struck bone's local frame, followed as that
  bone moves (:func:`impact_target`).  The default (:func:`default_impact_point`) is
  the paper's rear surface of the head: a head of radius ``r_head`` centred ``r_head``
  above the head joint, and the point ``r_head`` behind that centre.  "Up" and
  "behind" are the body's, seen from the head's frame (:func:`body_axes`: the facing
  from the thighs, ``forward = (left thigh - right thigh) x up``, and the up axis,
  averaged over the clip's upright frames), not the file's axes and not the rest
  pose's: Bandai Namco's rest pose lies along +X and its local frames differ by large
  constant turns that only the motion undoes.  ``r_head`` is 5.5 % of the figure
  height (about 9.4 cm on a 1.7 m figure) or half the head's End Site if larger.
* **Contact.**  The palm, not the wrist (:func:`palm_point`, :func:`hand_frame`): half
  way from the wrist to the fingertip (the farthest rest point of the hand's subtree,
  or 0.75 forearm lengths continuing the forearm when the rig has none, as in Bandai
  where the hand's End Site is zero), plus 10 % of the hand length towards the palm
  (the body's down-and-inward side).
* **Animation (§7.2).**  Weights ``w_f`` from :func:`reach_profile`: 0, a curve up to
  1 over ``t_hand`` frames, hold, a curve back to 0 over ``t_release`` frames.  The
  goal moves from the source contact to the target with ``w_f``; by default about the
  shoulder (:func:`reach_path`, ``"polar"``), because the paper's straight line from a
  hanging hand to the back of the head passes through the shoulder, where the arm's
  direction flips in a frame; ``path="linear"`` is the paper's.
* **Arc (§7.3).**  While reaching and releasing, ``lambda * sin(pi u)`` (``u`` = 0 at
  the first and 1 at the last frame of the reach) is added along the character's
  forward, outward (right for the right hand, left for the left) and up directions, in
  the heading frame of :func:`painanim.blend.facing`.  The paper's ``f / t_hand``
  leaves a jump of ``lambda sin(pi / t_hand)`` when the hold starts; ``u = f / (t_hand
  - 1)`` ends the bump exactly on the target.
* **Solving (§7.1, IKAN replaced by its analytic core).**  :func:`two_bone_ik` bends
  the elbow about its hinge (:func:`elbow_hinge`: fixed in the upper arm, measured on
  the source) to the distance the law of cosines asks for, then turns the whole arm
  about the shoulder so the contact reaches the goal with the elbow in the plane
  through shoulder, goal and a pole, on the pole's side.  Out of reach, the distance
  is soft-clamped: the arm straightens smoothly as the goal approaches full reach and
  never passes it.  The pole is the source elbow (``swivel="pole"``) or, by default,
  the source elbow's swivel carried to the goal axis (``swivel="carry"``, see
  :func:`reach_hand`): the source elbow's plane turns half over whenever the goal
  passes the line of the source upper arm, which reaching from a hanging arm to the
  back of the head does.

Hand orientation: by default the hand keeps its LOCAL rotation (relative to the
forearm), so the wrist does not contort and the palm point is rigid with the forearm;
``keep_hand="world"`` keeps the source world orientation of the hand instead.  Either
way the contact point lands on the goal.

No function here mutates its inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import anatomy, curves, quat
from .anatomy import (  # noqa: F401  (ik.<name> callers, until they read them from anatomy)
    HEAD_RADIUS_OF_HEIGHT,
    arm_joints,
    body_axes,
    check_arm,
    default_impact_point,
    hand_frame,
    head_radius,
    palm_point,
    rest_axes,
)
from .motion import Motion, forward_kinematics, partial_forward_kinematics
from .vectors import any_perpendicular as _any_perpendicular
from .vectors import fill_invalid as _fill
from .vectors import norm as _norm
from .vectors import unit as _unit

HANDS = ("right", "left", "auto")
ARC_OF_HEIGHT = (0.05, 0.08, 0.03)  # forward, outward, up (fractions of the figure height)
DEFAULT_SOFTNESS = 0.02
HINGE_SHARE = 0.25


# -- two-bone IK ------------------------------------------------------------------------------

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


POLE_CONDITION = (np.sin(np.radians(10.0)), np.sin(np.radians(30.0)))
# The carried swivel's transport (source axis -> arc direction -> goal axis) counts as
# well defined where TRANSPORT_CONDITION * cos(half the larger turn) passes POLE_CONDITION.
TRANSPORT_CONDITION = 0.7


def _stable_swivel(u: np.ndarray, v: np.ndarray, kappa: np.ndarray, strength=1.0) -> np.ndarray:
    """Swivel directions that do not spin where they are poorly defined.

    ``u`` unit axes, ``v`` unit swivel directions about them, ``kappa`` how well each
    ``v`` is defined (a sine: 0 undefined, 1 well defined), one row per consecutive
    frame.  Where ``kappa`` is below ``POLE_CONDITION[1]`` the previous frame's swivel,
    carried to the new axis by the smallest rotation (parallel transport), is turned
    towards ``v`` by a weight rising smoothly from 0 (``kappa <= POLE_CONDITION[0]``)
    to 1.  ``strength`` (per row, 0 .. 1) scales how much of that damping applies: 0
    gives ``v`` itself.
    """
    lo, hi = POLE_CONDITION
    x = np.clip((kappa - lo) / (hi - lo), 0.0, 1.0)
    beta = 1.0 - (1.0 - x * x * (3.0 - 2.0 * x)) * np.broadcast_to(np.asarray(strength, dtype=float), x.shape)
    weak = np.nonzero(beta < 1.0)[0]
    if len(weak) == 0:
        return v
    out = v.copy()
    U = u.tolist()
    V = out.tolist()
    P = v.tolist()
    B = beta.tolist()
    for i in weak.tolist():
        if i == 0:
            continue
        (a0, a1, a2), (b0, b1, b2), (w0, w1, w2) = U[i - 1], U[i], V[i - 1]
        # Smallest rotation taking the previous axis to this one, applied to the previous
        # swivel (scalars: this loop is sequential by nature).
        k0, k1, k2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        c = a0 * b0 + a1 * b1 + a2 * b2
        if c > -0.999:
            kw = (k0 * w0 + k1 * w1 + k2 * w2) / (1.0 + c)
            w0, w1, w2 = (w0 * c + (k1 * w2 - k2 * w1) + k0 * kw,
                          w1 * c + (k2 * w0 - k0 * w2) + k1 * kw,
                          w2 * c + (k0 * w1 - k1 * w0) + k2 * kw)
        d = w0 * b0 + w1 * b1 + w2 * b2
        w0, w1, w2 = w0 - d * b0, w1 - d * b1, w2 - d * b2
        nw = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if nw < 1e-12:
            V[i] = P[i]
            continue
        w0, w1, w2 = w0 / nw, w1 / nw, w2 / nw
        if B[i] > 0.0:
            p0, p1, p2 = P[i]
            ang = math.atan2((w1 * p2 - w2 * p1) * b0 + (w2 * p0 - w0 * p2) * b1 + (w0 * p1 - w1 * p0) * b2,
                             w0 * p0 + w1 * p1 + w2 * p2) * B[i]
            ca, sa = math.cos(ang), math.sin(ang)
            w0, w1, w2 = (w0 * ca + (b1 * w2 - b2 * w1) * sa,
                          w1 * ca + (b2 * w0 - b0 * w2) * sa,
                          w2 * ca + (b0 * w1 - b1 * w0) * sa)
        V[i] = (w0, w1, w2)
    return np.asarray(V)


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
    0 always at ``1 - softness``; :func:`reach_hand` fades it out as its weight rises.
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

    ab = b - a
    bc = c - b
    l1 = _norm(ab)
    l2 = _norm(bc)
    scale = np.maximum(l1 + l2, 1e-300)
    if hinge is None:
        n = np.cross(ab, bc)
        ok = _norm(n) > 1e-6 * l1 * l2
        n = _fill(ok, n) if np.any(ok) else _any_perpendicular(ab)
    else:
        n = np.broadcast_to(np.atleast_2d(np.asarray(hinge, dtype=float)), (n_frames, 3))
    n = _unit(n)

    # Bend: rotating W = c - b about the hinge n changes only its component normal to n.
    A = a - b
    W = c - b
    an = np.sum(A * n, -1)
    wn = np.sum(W * n, -1)
    Ap = A - an[:, None] * n
    Wp = W - wn[:, None] * n
    ap = _norm(Ap)
    wp = _norm(Wp)
    base = l1 * l1 + l2 * l2 - 2.0 * an * wn
    dmax = np.sqrt(np.maximum(base + 2.0 * ap * wp, 0.0))
    dmin = np.sqrt(np.maximum(base - 2.0 * ap * wp, 0.0))
    phi0 = np.arctan2(np.sum(n * np.cross(Ap, Wp), -1), np.sum(Ap * Wp, -1))

    at = t - a
    dist = _norm(at)
    d_src = _norm(c - a)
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
    c1 = b + quat.rotate(q_mid, W)

    # Swing and swivel: map the bent chain's (effector, elbow) frame onto the goal's.
    x0 = _unit(c1 - a)
    u_ok = dist > 1e-9 * scale
    u = np.where(u_ok[:, None], at / np.maximum(dist, 1e-300)[:, None], x0)
    y0 = ab - np.sum(ab * x0, -1)[:, None] * x0
    y0_ok = _norm(y0) > 1e-12 * scale
    y0 = np.where(y0_ok[:, None], y0, np.cross(n, x0))
    y0 = _unit(y0)
    pv = pole - a
    v = pv - np.sum(pv * u, -1)[:, None] * u
    v_ok = _norm(v) > 1e-6 * np.maximum(_norm(pv), 1e-300)
    if np.any(v_ok):
        v = _fill(v_ok, v)
        v = v - np.sum(v * u, -1)[:, None] * u
    else:
        # No usable pole anywhere: keep the bent chain's own elbow side after the swing.
        v = quat.rotate(quat.between(x0, u), y0)
    v = _unit(v)
    m0 = np.stack((x0, y0, np.cross(x0, y0)), axis=-1)
    m1 = np.stack((u, v, np.cross(u, v)), axis=-1)
    q_root = quat.from_matrix(m1 @ np.swapaxes(m0, -1, -2))
    mid = a + quat.rotate(q_root, ab)
    end = a + quat.rotate(q_root, c1 - a)
    return IKSolution(q_root, q_mid, mid, end, dist, _norm(end - a), dmax, dist <= dmax)


# -- reach profile (§7.2, §7.3) -----------------------------------------------------------------

@dataclass(frozen=True)
class ReachProfile:
    """Per-frame weight of the hand constraint and of the arc bump.

    weight   (F,) 0 before the reach, rising to 1 over the reach, 1 while held,
             falling to 0 over the release
    bump     (F,) ``sin(pi u)`` over the reach and over the release, 0 elsewhere
    reach, hold, release   (first, stop) frame ranges (stop exclusive)
    """

    weight: np.ndarray
    bump: np.ndarray
    reach: tuple
    hold: tuple
    release: tuple


def reach_profile(num_frames: int, reach_start: int, t_hand: int, hold_until: int = None,
                  t_release: int = None, curve: str = "ease_in_out") -> ReachProfile:
    """The hand constraint's weights over a clip of ``num_frames`` frames.

    Reach: frames ``reach_start .. reach_start+t_hand-1`` follow
    ``curves.ratio(curve, t_hand)`` (0 on the first, 1 on the last); hold: 1 up to
    ``hold_until`` (exclusive; default the end of the clip, i.e. never released);
    release: ``t_release`` frames (default ``t_hand``) from ``hold_until`` following
    ``1 - ratio`` (1 on the first, 0 on the last); then 0.  Raises ValueError when the
    phases do not fit in the clip.
    """
    num_frames = int(num_frames)
    reach_start = int(reach_start)
    r_in = curves.ratio(curve, t_hand)
    t_hand = len(r_in)
    hold_until = num_frames if hold_until is None else int(hold_until)
    t_release = t_hand if t_release is None else t_release
    r_out = curves.ratio(curve, t_release)
    t_release = len(r_out)
    reach_end = reach_start + t_hand
    if reach_start < 0 or reach_end > num_frames:
        raise ValueError(f"a reach of {t_hand} frames from frame {reach_start} does not fit in {num_frames} frames")
    if not reach_end <= hold_until <= num_frames:
        raise ValueError(f"hold_until = {hold_until} must lie between the end of the reach ({reach_end}) "
                         f"and the end of the clip ({num_frames})")
    released = hold_until < num_frames
    if released and hold_until + t_release > num_frames:
        raise ValueError(f"a release of {t_release} frames from frame {hold_until} runs past the end of the clip "
                         f"({num_frames} frames)")
    w = np.zeros(num_frames)
    bump = np.zeros(num_frames)
    w[reach_start:reach_end] = r_in
    w[reach_end:hold_until] = 1.0
    if t_hand > 1:
        bump[reach_start:reach_end] = np.sin(np.pi * np.arange(t_hand) / (t_hand - 1))
    release = (hold_until, hold_until)
    if released:
        stop = hold_until + t_release
        w[hold_until:stop] = 1.0 - r_out
        if t_release > 1:
            bump[hold_until:stop] = np.sin(np.pi * np.arange(t_release) / (t_release - 1))
        release = (hold_until, stop)
    # sin(pi) is 1.2e-16, not 0: the hold must start exactly on the target.
    bump[np.abs(bump) < 1e-12] = 0.0
    return ReachProfile(w, bump, (reach_start, reach_end), (reach_end, hold_until), release)


# -- the target and the arc ---------------------------------------------------------------------

def impact_target(motion: Motion, bone, local_point, world=None, rolemap=None) -> np.ndarray:
    """World positions ``(F, 3)`` of ``local_point`` fixed in ``bone``'s frame.

    ``bone``: joint index, name or role; ``local_point`` ``(3,)`` or ``(F, 3)``.  The
    point follows the bone as it moves: ``p_bone + G_bone * local_point``.
    """
    j = anatomy.resolve_joint(motion.skeleton, bone, "head", rolemap)
    pos, rot = world if world is not None else motion.forward_kinematics()
    return pos[:, j] + quat.rotate(rot[:, j], np.asarray(local_point, dtype=float))


def default_arc(motion: Motion) -> np.ndarray:
    """``(lambda_forward, lambda_outward, lambda_up)`` in the motion's units."""
    return np.asarray(ARC_OF_HEIGHT) * motion.figure_height()


# -- the hand constraint ------------------------------------------------------------------------------

@dataclass(frozen=True)
class HandReach:
    """Result of :func:`reach_hand`.

    motion     the new Motion
    side       "right" or "left" (resolved from "auto")
    joints     (upper_arm, forearm, hand) indices
    contact    the contact point in the hand's local frame
    target     (F, 3) the impact target per frame
    goal       (F, 3) where the contact was sent (target blended in, plus the arc)
    weight, bump   (F,) the profile used
    reachable  (F,) goal within the arm's full reach
    error      (F,) distance from the result's contact point to ``goal``
    """

    motion: Motion
    side: str
    joints: tuple
    contact: np.ndarray
    target: np.ndarray
    goal: np.ndarray
    weight: np.ndarray
    bump: np.ndarray
    reachable: np.ndarray
    error: np.ndarray


def contact_positions(motion: Motion, hand_joint: int, contact, world=None) -> np.ndarray:
    """World positions ``(F, 3)`` of a contact point given in ``hand_joint``'s frame."""
    pos, rot = world if world is not None else motion.forward_kinematics()
    return pos[:, hand_joint] + quat.rotate(rot[:, hand_joint], np.asarray(contact, dtype=float))


def _min_rotate(x, y, v):
    """Rotate ``v`` by the smallest rotations taking unit ``x`` to unit ``y`` (rows)."""
    k = np.cross(x, y)
    c = np.sum(x * y, -1)[:, None]
    kv = np.cross(k, v)
    kw = np.sum(k * v, -1)[:, None] / np.maximum(1.0 + c, 1e-12)
    return v * c + kv + k * kw


def elbow_hinge(motion: Motion, joints, world=None) -> np.ndarray:
    """World axes ``(F, 3)`` the elbow bends about, fixed in the upper arm's frame.

    The axis is the normal of the upper arm and forearm, expressed in the upper arm's
    local frame and averaged over the clip weighted by how bent the elbow is, then
    turned with the upper arm on every frame.  A straight arm thus still has a hinge
    (and a side its elbow points to), which the per-frame normal does not.
    """
    u, f, h = joints
    pos, rot = world if world is not None else motion.forward_kinematics()
    n = np.cross(pos[:, f] - pos[:, u], pos[:, h] - pos[:, f])
    scale = np.maximum(_norm(pos[:, f] - pos[:, u]) * _norm(pos[:, h] - pos[:, f]), 1e-300)
    local = quat.rotate(quat.conjugate(rot[:, u]), n / scale[:, None]).sum(axis=0)
    if np.linalg.norm(local) < 1e-9 * len(n):
        # Never bent: any axis normal to the upper arm's rest direction.
        bone = motion.skeleton.offsets[f]
        local = _any_perpendicular(bone[None])[0]
    return quat.rotate(rot[:, u], local / np.linalg.norm(local))


def reach_path(start, target, weight, shoulder, via, path: str = "polar") -> np.ndarray:
    """Positions ``(F, 3)`` from ``start`` (weight 0) to ``target`` (weight 1).

    ``"linear"`` is the paper's ``start + w (target - start)``.  ``"polar"`` (default)
    interpolates about the ``shoulder``: the distance linearly, the direction along a
    spherical quadratic curve that bends towards the unit direction ``via`` (the arc
    direction) by as much as the two directions differ, so a hand going from hanging
    to behind the head swings up in front and outside instead of passing through the
    shoulder or the chest.  Exact at weight 0 and 1.
    """
    w = np.asarray(weight, dtype=float)[:, None]
    if path == "linear":
        return start + w * (target - start)
    if path != "polar":
        raise ValueError(f"path must be 'polar' or 'linear', got {path!r}")
    d0 = start - shoulder
    d1 = target - shoulder
    r0 = _norm(d0)[:, None]
    r1 = _norm(d1)[:, None]
    e0 = d0 / np.maximum(r0, 1e-300)
    e1 = d1 / np.maximum(r1, 1e-300)
    bend = 0.5 * (1.0 - np.sum(e0 * e1, -1))[:, None]
    mid = (1.0 - w) ** 2 * e0 + 2.0 * w * (1.0 - w) * bend * via + w * w * e1
    out = shoulder + _unit(mid) * ((1.0 - w) * r0 + w * r1)
    return np.where(w <= 0.0, start, np.where(w >= 1.0, target, out))


def reach_hand(motion: Motion, target, weights, hand: str = "right", bump=None, arc="auto", contact=None,
               keep_hand: str = "local", softness: float = DEFAULT_SOFTNESS, joints=None, rolemap=None,
               heading_window: int = 0, path: str = "polar", swivel: str = "carry") -> HandReach:
    """Send one hand's palm to ``target`` with the weights of a reach profile (§7).

    ``target``: ``(F, 3)`` or ``(3,)`` world positions, or a callable
    ``target(motion, world) -> (F, 3)`` (``world`` = ``motion.forward_kinematics()``),
    e.g. ``lambda m, w: impact_target(m, "head", point, w)``.  ``weights``: ``(F,)`` or
    a :class:`ReachProfile` (whose ``bump`` is then used unless ``bump`` is given).
    ``hand``: "right", "left" or "auto" (the hand whose contact is nearer the target on
    the first frame with a weight above 0).  ``arc``: ``(lambda_forward,
    lambda_outward, lambda_up)`` in the motion's units, "auto" (:func:`default_arc`)
    or None; the bump ``bump_f * lambda`` is added in the heading frame.  ``path``:
    how the goal moves from the source contact to the target (:func:`reach_path`).
    ``contact``: the point in the hand's frame (default :func:`palm_point`).
    ``keep_hand``: "local" (default, the hand keeps its rotation relative to the
    forearm) or "world" (its source world orientation).  ``joints``: ``(upper_arm,
    forearm, hand)`` to bypass the bone roles (then ``hand`` must not be "auto").

    ``swivel`` says where the elbow goes around the shoulder-goal axis.  ``"pole"``:
    in the plane through shoulder, goal and the source elbow, on its side (the IK's
    pole is the source elbow).  That plane turns half over whenever the goal passes
    the line of the source upper arm, which a hand going from hanging to the back of
    the head does, so the default ``"carry"`` keeps the source elbow's swivel instead:
    its direction about the source shoulder-contact axis is carried to the goal axis by
    the smallest rotations through the arc direction (forward, outward and up in the
    heading frame), which is undefined only for an axis pointing down, back and
    inwards through the torso.  Both give the source pose back where the goal is the
    source contact.

    Frames with weight 0 and no bump are left exactly as they were.  Does not mutate
    ``motion``.
    """
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {', '.join(HANDS)}, got {hand!r}")
    if rolemap is None:
        rolemap = anatomy.detect_roles(motion.skeleton)
    if keep_hand not in ("local", "world"):
        raise ValueError(f"keep_hand must be 'local' or 'world', got {keep_hand!r}")
    if swivel not in ("carry", "pole"):
        raise ValueError(f"swivel must be 'carry' or 'pole', got {swivel!r}")
    F = motion.num_frames
    if isinstance(weights, ReachProfile):
        if bump is None:
            bump = weights.bump
        weights = weights.weight
    w = np.asarray(weights, dtype=float)
    if w.shape != (F,) or not np.all(np.isfinite(w)) or w.min() < 0.0 or w.max() > 1.0:
        raise ValueError(f"weights must be ({F},) values in [0, 1], got shape {w.shape}")
    bump = np.zeros(F) if bump is None else np.asarray(bump, dtype=float)
    if bump.shape != (F,):
        raise ValueError(f"bump must be ({F},), got {bump.shape}")
    skel = motion.skeleton
    if callable(target):
        world = motion.forward_kinematics()     # the callable may read any joint
        target = target(motion, world)
    else:
        # Only what the reach reads: the arms, the head and pelvis (upright frames),
        # the thighs (facing) and the root-motion joint.
        reads = [anatomy.role_index(skel, r, rolemap) for r in ("head", "pelvis", "thigh_l", "thigh_r")]
        arms = [joints] if joints is not None else [arm_joints(skel, s, rolemap) for s in ("right", "left")
                                                    if hand in (s, "auto")]
        reads += [j for arm in arms for j in arm] + [motion.hips_index()]
        world = partial_forward_kinematics(skel.parents, motion.translations, motion.rotations,
                                           [j for j in reads if j is not None])
    pos, rot = world
    target = np.broadcast_to(np.asarray(target, dtype=float), (F, 3)).copy()

    if joints is not None:
        if hand == "auto":
            raise ValueError("hand='auto' needs the bone roles; with explicit joints say 'right' or 'left'")
        sides = {hand: check_arm(skel, joints)}
    else:
        sides = {s: arm_joints(skel, s, rolemap) for s in (("right", "left") if hand == "auto" else (hand,))}
    contacts = {s: (np.asarray(contact, dtype=float) if contact is not None
                    else palm_point(motion, s, j if joints is not None else None, rolemap, world))
                for s, j in sides.items()}
    if hand == "auto":
        active0 = np.nonzero(w > 0.0)[0]
        k = int(active0[0]) if len(active0) else 0
        dist = {s: float(np.linalg.norm(contact_positions(motion, sides[s][2], contacts[s], world)[k] - target[k]))
                for s in sides}
        side = min(dist, key=lambda s: (dist[s], s != "right"))
    else:
        side = hand
    u, f, h = sides[side]
    cl = contacts[side]
    src = contact_positions(motion, h, cl, world)

    if arc is None:
        lam = np.zeros(3)
    elif isinstance(arc, str):
        if arc != "auto":
            raise ValueError(f"arc must be (forward, outward, up), 'auto' or None, got {arc!r}")
        lam = default_arc(motion)
    else:
        lam = np.asarray(arc, dtype=float).reshape(3)
    up = np.broadcast_to(motion.up_vector, (F, 3))
    fwd = anatomy.facing(motion, rolemap=rolemap, world=world, window=heading_window)
    outward = np.cross(fwd, up) if side == "right" else np.cross(up, fwd)
    arcvec = lam[0] * fwd + lam[1] * outward + lam[2] * up
    # The arc's direction also steers the path and the swivel; without an arc, the
    # default arc's direction does.
    vl = lam if np.any(lam != 0.0) else np.asarray(ARC_OF_HEIGHT)
    via = _unit(vl[0] * fwd + vl[1] * outward + vl[2] * up)
    shoulder = pos[:, u]
    goal = reach_path(src, target, w, shoulder, via, path) + bump[:, None] * arcvec

    active = (w > 0.0) | (bump != 0.0)
    rotations = motion.rotations.copy()
    reachable = np.ones(F, dtype=bool)
    if np.any(active):
        idx = np.nonzero(active)[0]
        gp = lambda j: pos[idx, j]  # noqa: E731
        gr = lambda j: rot[idx, j]  # noqa: E731
        a, b = gp(u), gp(f)
        hinge = elbow_hinge(motion, (u, f, h), world)[idx]
        if keep_hand == "local":
            end, want = src[idx], goal[idx]
        else:
            # The hand's world orientation is kept, so the contact sits at a fixed world
            # offset from the wrist: aim the wrist.
            end, want = gp(h), goal[idx] - (src[idx] - gp(h))
        if swivel == "pole":
            pole = b
        else:
            # Where the source elbow points away from the shoulder-contact axis.  Its
            # actual offset (length: sine of the shoulder angle) is exact but spins when
            # the arm straightens; the hinge's bend direction is defined for a straight
            # arm too.  Their sum follows the actual elbow whenever it is clearly bent;
            # the hinge's share grows from 0 at weight 0 (the source pose comes back
            # exactly) to HINGE_SHARE at weight 0.25.
            e_src = _unit(end - a)
            v_act = b - a
            v_act = (v_act - np.sum(v_act * e_src, -1)[:, None] * e_src) / _norm(b - a)[:, None]
            v_hin = np.cross(_unit(b - a), hinge)
            v_hin = _unit(v_hin - np.sum(v_hin * e_src, -1)[:, None] * e_src)
            share = HINGE_SHARE * np.clip(4.0 * w[idx], 0.0, 1.0)[:, None]
            v_src = v_act + share * v_hin
            good = _norm(v_src) > 1e-9
            v_src = _unit(_fill(good, v_src) if np.any(good) else _any_perpendicular(e_src))
            n = via[idx]
            e_goal = _unit(want - a)
            v = _unit(_min_rotate(n, e_goal, _min_rotate(e_src, n, v_src)))
            # A nearly straight source arm turns its swivel fast for little elbow
            # motion; on the bent result arm that would swing the elbow around.  So
            # does a transport through nearly opposite axes (the smallest rotation
            # between them turns fast): its condition is the cosine of half the angle,
            # scaled so the damping starts past a 90-degree turn and is full from 150.
            half_cos = np.sqrt(0.5 * (1.0 + np.minimum(np.sum(e_src * n, -1), np.sum(n * e_goal, -1))))
            cond = np.minimum(_norm(v_act), TRANSPORT_CONDITION * half_cos)
            v = _stable_swivel(e_goal, v, cond, np.clip(4.0 * w[idx], 0.0, 1.0))
            pole = a + v * _norm(b - a)[:, None]
        # At weight 0 the soft zone must not pull a straight source arm in; by weight
        # 0.25 it is the full zone.
        sol = two_bone_ik(a, b, end, want, pole=pole, hinge=hinge, softness=softness,
                          source_start=1.0 - np.clip(4.0 * w[idx], 0.0, 1.0))
        reachable[idx] = sol.reachable
        pu = skel.parents[u]
        g_pu = gr(pu) if pu >= 0 else quat.identity((len(idx),))
        gu_new = quat.mul(sol.q_root, gr(u))
        rotations[idx, u] = quat.normalize(quat.mul(quat.conjugate(g_pu), gu_new))
        # Joints between the upper arm and the forearm keep their local rotations, so
        # the forearm's parent turns by q_root with the upper arm.
        pf = skel.parents[f]
        rotations[idx, f] = quat.normalize(quat.mul(quat.conjugate(gr(pf)), quat.mul(sol.q_mid, gr(f))))
        if keep_hand == "world":
            ph = skel.parents[h]
            gph_new = quat.mul(sol.q_root, quat.mul(sol.q_mid, gr(ph)))
            rotations[idx, h] = quat.normalize(quat.mul(quat.conjugate(gph_new), gr(h)))
    out = motion.replace(skeleton=skel.copy(), translations=motion.translations.copy(), rotations=rotations,
                         warnings=list(motion.warnings))
    # Only the chain from the root to the hand moved: FK along it alone.
    chain = skel.chain(h)
    cpos, crot = forward_kinematics(np.array([-1] + list(range(len(chain) - 1))),
                                    out.translations[:, chain], rotations[:, chain])
    result = cpos[:, -1] + quat.rotate(crot[:, -1], cl)
    err = _norm(result - goal)
    return HandReach(out, side, (u, f, h), cl, target, goal, w, bump, reachable, err)


def hand_to_point(motion: Motion, hand: str, target, weights, **options) -> Motion:
    """The palm of ``hand`` ("right", "left", "auto") to ``target`` with ``weights``.

    :func:`reach_hand` returning only the new Motion; ``target``, ``weights`` and the
    keyword options (``bump``, ``arc``, ``contact``, ``keep_hand``, ``softness``,
    ``joints``, ``path``, ``swivel`` ...) are as there.  Does not mutate ``motion``.
    """
    return reach_hand(motion, target, weights, hand, **options).motion


def hand_to_impact(motion: Motion, profile, bone="head", local_point=None, hand: str = "right",
                   rolemap=None, **options) -> HandReach:
    """The paper's §7 in one call: the palm to a point fixed on the struck bone.

    ``bone``: joint index, name or role (default the head); ``local_point`` in that
    bone's frame (default :func:`default_impact_point` when the bone is the head).
    ``profile``: a :class:`ReachProfile` or ``(F,)`` weights.  Other options as for
    :func:`reach_hand`.  Does not mutate ``motion``.
    """
    if rolemap is None:
        rolemap = anatomy.detect_roles(motion.skeleton)
    j = anatomy.resolve_joint(motion.skeleton, bone, "head", rolemap)
    if local_point is None:
        head = anatomy.role_index(motion.skeleton, "head", rolemap)
        if head != j:
            raise ValueError("local_point is required unless the struck bone is the head")
        local_point = default_impact_point(motion, j, rolemap=rolemap)
    point = np.asarray(local_point, dtype=float)
    return reach_hand(motion, lambda m, w: impact_target(m, j, point, w), profile, hand, rolemap=rolemap, **options)
