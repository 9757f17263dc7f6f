"""The hand to the impact point: target, reach profile, path, arc and swivel (docs/design.md §4).

The paper's §7 made precise, and where it goes beyond the paper.  What the body is
(which joints make the arm, where the head's rear surface and the palm are, which way
the body faces) is :mod:`painanim.anatomy`'s; the arm is solved by
:func:`painanim.ik.two_bone_ik`.

* **Target (§7.1).**  A point given in the struck bone's local frame, followed as that
  bone moves (:func:`impact_target`); by default the rear surface of the head
  (:func:`painanim.anatomy.default_impact_point`).
* **Contact.**  The palm, not the wrist (:func:`painanim.anatomy.palm_point`), given
  in the hand's frame and carried with it (:func:`contact_positions`).
* **Animation (§7.2).**  Weights ``w_f`` from :func:`reach_profile`: 0, a curve up to
  1 over ``t_hand`` frames, hold, a curve back to 0 over ``t_release`` frames.  The
  goal moves from the source contact to the target with ``w_f``, along the policy's
  :class:`GoalPath` (:func:`reach_path`): by default about the shoulder (``"polar"``),
  because the paper's straight line from a hanging hand to the back of the head passes
  through the shoulder, where the arm's direction flips in a frame; ``"linear"`` is
  the paper's.
* **Arc (§7.3).**  While reaching and releasing, ``lambda * sin(pi u)`` (``u`` = 0 at
  the first and 1 at the last frame of the reach) is added along the character's
  forward, outward (right for the right hand, left for the left) and up directions, in
  the heading frame of :func:`painanim.anatomy.facing`.  The paper's ``f / t_hand``
  leaves a jump of ``lambda sin(pi / t_hand)`` when the hold starts; ``u = f / (t_hand
  - 1)`` ends the bump exactly on the target.
* **Solving (§7.1, IKAN replaced by its analytic core).**  The elbow bends about its
  hinge (:func:`elbow_hinge`: fixed in the upper arm, measured on the source), the arm
  turns about the shoulder so the contact reaches the goal with the elbow towards a
  pole (:func:`painanim.ik.two_bone_ik`).  The policy's :class:`Swivel` picks the pole:
  the source elbow (``"pole"``) or, by default, the source elbow's swivel carried to
  the goal axis (``"carry"``, :func:`reach_hand`): the source elbow's plane turns half
  over whenever the goal passes the line of the source upper arm, which reaching from
  a hanging arm to the back of the head does.

Hand orientation (:class:`KeepHand`): by default the hand keeps its LOCAL rotation
(relative to the forearm), so the wrist does not contort and the palm point is rigid
with the forearm; ``"world"`` keeps the source world orientation of the hand instead.
Either way the contact point lands on the goal.

The head (:class:`HeadRoom`, beyond the paper): near the head the hand is laid on it
(:func:`_lay_hand`: palm towards the head's centre, the hand's plane tangent to the
sphere at the palm, the turn about the forearm's axis carried by the forearm), and
while it holds, the arm turns about its shoulder-wrist axis off the head
(:func:`_clear_head`), so neither the hand and fingers nor the upper arm and forearm
enter the skull.

No function here mutates its inputs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from . import anatomy, curves, quat
from .body import UPPER_ARM_FROM, segment_distance
from .ik import DEFAULT_SOFTNESS, two_bone_ik
from .motion import Motion, forward_kinematics, partial_forward_kinematics
from .vectors import any_perpendicular, fill_invalid, norm, unit

HANDS = ("right", "left", "auto")
ARC_OF_HEIGHT = (0.05, 0.08, 0.03)  # forward, outward, up (fractions of the figure height)
# The reach weight by which the carried swivel's hinge share, its damping and the IK's
# full soft zone are all in (each rises linearly from weight 0).
FULL_BY_WEIGHT = 0.25
# The hinge's bend direction's share of the carried swivel at full weight.
HINGE_SHARE = 0.25
# A swivel counts as poorly defined below the sine POLE_CONDITION[1] and undefined below [0].
POLE_CONDITION = (np.sin(np.radians(10.0)), np.sin(np.radians(30.0)))
# The carried swivel's transport (source axis -> arc direction -> goal axis) counts as
# well defined where TRANSPORT_CONDITION * cos(half the larger turn) passes POLE_CONDITION:
# the damping starts past a 90-degree turn and is full from 150.
TRANSPORT_CONDITION = 0.7


# -- the policy ------------------------------------------------------------------------------------

class Swivel(StrEnum):
    """Where the elbow goes around the shoulder-goal axis (see :func:`reach_hand`)."""

    CARRY = "carry"   # the source elbow's swivel, carried to the goal axis
    POLE = "pole"     # towards the source elbow


class GoalPath(StrEnum):
    """How the goal travels from the source contact to the target (:func:`reach_path`)."""

    POLAR = "polar"   # about the shoulder, bending towards the arc
    LINEAR = "linear"  # the paper's straight line


class KeepHand(StrEnum):
    """What the hand keeps of its source rotation."""

    LOCAL = "local"   # its rotation relative to the forearm
    WORLD = "world"   # its world orientation


def _member(kind, value, what: str):
    try:
        return kind(value)
    except ValueError:
        raise ValueError(f"{what} must be {' or '.join(repr(m.value) for m in kind)}, got {value!r}") from None


@dataclass(frozen=True)
class ReachPolicy:
    """How the arm reaches: the swivel, the goal's path and what the hand keeps.

    ``softness`` is the IK's soft zone (:func:`painanim.ik.two_bone_ik`);
    ``heading_window`` the half-width the facing is averaged over for the arc
    (:func:`painanim.anatomy.facing`).  Strings are accepted for the enums; anything
    else raises ValueError.
    """

    swivel: Swivel = Swivel.CARRY
    path: GoalPath = GoalPath.POLAR
    keep_hand: KeepHand = KeepHand.LOCAL
    softness: float = DEFAULT_SOFTNESS
    heading_window: int = 0

    def __post_init__(self):
        object.__setattr__(self, "swivel", _member(Swivel, self.swivel, "swivel"))
        object.__setattr__(self, "path", _member(GoalPath, self.path, "path"))
        object.__setattr__(self, "keep_hand", _member(KeepHand, self.keep_hand, "keep_hand"))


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


# -- target, contact, arc and path ----------------------------------------------------------------

def impact_target(motion: Motion, bone, local_point, world=None, rolemap=None) -> np.ndarray:
    """World positions ``(F, 3)`` of ``local_point`` fixed in ``bone``'s frame.

    ``bone``: joint index, name or role; ``local_point`` ``(3,)`` or ``(F, 3)``.  The
    point follows the bone as it moves: ``p_bone + G_bone * local_point``.
    """
    j = anatomy.resolve_joint(motion.skeleton, bone, "head", rolemap)
    pos, rot = world if world is not None else motion.forward_kinematics()
    return pos[:, j] + quat.rotate(rot[:, j], np.asarray(local_point, dtype=float))


def contact_positions(motion: Motion, hand_joint: int, contact, world=None) -> np.ndarray:
    """World positions ``(F, 3)`` of a contact point given in ``hand_joint``'s frame
    (:func:`impact_target` of the hand joint)."""
    return impact_target(motion, int(hand_joint), contact, world)


def default_arc(motion: Motion) -> np.ndarray:
    """``(lambda_forward, lambda_outward, lambda_up)`` in the motion's units:
    ``ARC_OF_HEIGHT`` of :func:`painanim.anatomy.figure_height`."""
    return np.asarray(ARC_OF_HEIGHT) * anatomy.figure_height(motion)


def _arc_lambdas(motion: Motion, arc) -> np.ndarray:
    if arc is None:
        return np.zeros(3)
    if isinstance(arc, str):
        if arc != "auto":
            raise ValueError(f"arc must be (forward, outward, up), 'auto' or None, got {arc!r}")
        return default_arc(motion)
    return np.asarray(arc, dtype=float).reshape(3)


def reach_path(start, target, weight, shoulder, via, path: GoalPath = GoalPath.POLAR) -> np.ndarray:
    """Positions ``(F, 3)`` from ``start`` (weight 0) to ``target`` (weight 1).

    ``"linear"`` is the paper's ``start + w (target - start)``.  ``"polar"`` (default)
    interpolates about the ``shoulder``: the distance linearly, the direction along a
    spherical quadratic curve that bends towards the unit direction ``via`` (the arc
    direction) by as much as the two directions differ, so a hand going from hanging
    to behind the head swings up in front and outside instead of passing through the
    shoulder or the chest.  Exact at weight 0 and 1.  ``path``: a :class:`GoalPath`
    or its value; anything else raises ValueError.
    """
    path = _member(GoalPath, path, "path")
    w = np.asarray(weight, dtype=float)[:, None]
    if path is GoalPath.LINEAR:
        return start + w * (target - start)
    d0 = start - shoulder
    d1 = target - shoulder
    r0 = norm(d0)[:, None]
    r1 = norm(d1)[:, None]
    e0 = d0 / np.maximum(r0, 1e-300)
    e1 = d1 / np.maximum(r1, 1e-300)
    bend = 0.5 * (1.0 - np.sum(e0 * e1, -1))[:, None]
    mid = (1.0 - w) ** 2 * e0 + 2.0 * w * (1.0 - w) * bend * via + w * w * e1
    out = shoulder + unit(mid) * ((1.0 - w) * r0 + w * r1)
    return np.where(w <= 0.0, start, np.where(w >= 1.0, target, out))


def _goal(motion: Motion, side: str, src, target, w, bump, arc, shoulder, world, rolemap,
          policy: ReachPolicy) -> tuple:
    """``(goal (F, 3), via (F, 3))``: where the contact is sent (the path plus the arc's
    bump) and the unit arc direction, which also steers the path and the swivel; without
    an arc the default arc's direction does."""
    lam = _arc_lambdas(motion, arc)
    up = np.broadcast_to(motion.up_vector, (motion.num_frames, 3))
    fwd = anatomy.facing(motion, rolemap=rolemap, world=world, window=policy.heading_window)
    outward = np.cross(fwd, up) if side == "right" else np.cross(up, fwd)
    arcvec = lam[0] * fwd + lam[1] * outward + lam[2] * up
    vl = lam if np.any(lam != 0.0) else np.asarray(ARC_OF_HEIGHT)
    via = unit(vl[0] * fwd + vl[1] * outward + vl[2] * up)
    goal = reach_path(src, target, w, shoulder, via, policy.path) + bump[:, None] * arcvec
    return goal, via


# -- the swivel -------------------------------------------------------------------------------------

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
    scale = np.maximum(norm(pos[:, f] - pos[:, u]) * norm(pos[:, h] - pos[:, f]), 1e-300)
    local = quat.rotate(quat.conjugate(rot[:, u]), n / scale[:, None]).sum(axis=0)
    if np.linalg.norm(local) < 1e-9 * len(n):
        # Never bent: any axis normal to the upper arm's rest direction.
        bone = motion.skeleton.offsets[f]
        local = any_perpendicular(bone[None])[0]
    return quat.rotate(rot[:, u], local / np.linalg.norm(local))


def _transport(a0, a1, a2, b0, b1, b2, w0, w1, w2) -> tuple:
    """``w`` turned by the smallest rotation taking unit ``a`` to unit ``b``, made
    normal to ``b`` (scalars), or None where that leaves nothing."""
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
        return None
    return w0 / nw, w1 / nw, w2 / nw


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
    U = u.tolist()
    V = v.tolist()
    P = v.tolist()
    B = beta.tolist()
    # Sequential by nature (each frame starts from the previous one's result): scalars.
    for i in weak.tolist():
        if i == 0:
            continue
        (b0, b1, b2) = U[i]
        moved = _transport(*U[i - 1], b0, b1, b2, *V[i - 1])
        if moved is None:
            V[i] = P[i]
            continue
        w0, w1, w2 = moved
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


def _carried_pole(a, b, end, want, hinge, via, ramp) -> np.ndarray:
    """The IK pole for ``Swivel.CARRY``: the source elbow's swivel about the source
    shoulder-contact axis, carried to the goal axis through the arc direction ``via``.

    ``a``, ``b``, ``end``: source shoulder, elbow and effector; ``want``: the goal;
    ``ramp`` (per row, 0 .. 1): the reach weight over ``FULL_BY_WEIGHT``.
    """
    # Where the source elbow points away from the shoulder-contact axis.  Its actual
    # offset (length: sine of the shoulder angle) is exact but spins when the arm
    # straightens; the hinge's bend direction is defined for a straight arm too.  Their
    # sum follows the actual elbow whenever it is clearly bent; the hinge's share grows
    # from 0 at weight 0 (the source pose comes back exactly) to HINGE_SHARE.
    e_src = unit(end - a)
    v_act = b - a
    v_act = (v_act - np.sum(v_act * e_src, -1)[:, None] * e_src) / norm(b - a)[:, None]
    v_hin = np.cross(unit(b - a), hinge)
    v_hin = unit(v_hin - np.sum(v_hin * e_src, -1)[:, None] * e_src)
    v_src = v_act + HINGE_SHARE * ramp[:, None] * v_hin
    good = norm(v_src) > 1e-9
    v_src = unit(fill_invalid(good, v_src) if np.any(good) else any_perpendicular(e_src))
    e_goal = unit(want - a)
    v = unit(_min_rotate(via, e_goal, _min_rotate(e_src, via, v_src)))
    # A nearly straight source arm turns its swivel fast for little elbow motion; on the
    # bent result arm that would swing the elbow around.  So does a transport through
    # nearly opposite axes (the smallest rotation between them turns fast): its
    # condition is the cosine of half the angle, scaled by TRANSPORT_CONDITION.
    half_cos = np.sqrt(0.5 * (1.0 + np.minimum(np.sum(e_src * via, -1), np.sum(via * e_goal, -1))))
    cond = np.minimum(norm(v_act), TRANSPORT_CONDITION * half_cos)
    v = _stable_swivel(e_goal, v, cond, ramp)
    return a + v * norm(b - a)[:, None]


# -- the head (docs/design.md §4) -----------------------------------------------------------------

HEAD_SWIVELS = 24          # swivels about the shoulder-wrist axis all round, a quarter either way tried
HEAD_SWIVEL_SECONDS = 0.3  # the swivel eases in and out over about four times this
LAY_SMOOTH_SECONDS = 0.05  # the laid hand's rotation is averaged over about four times this
LAY_FOLD_SECONDS = 0.1     # ... eased in time over about four times this
LAY_FOLD = (0.1, 0.25)     # a laid wrist nearer the shoulder than these shares of full reach: less laid
LAY_RELAX = 0.7            # relaxation of that fixed point (plain, its error turns back by about half a round)
LAY_TOLERANCE = 1e-3       # the laid wrist's fixed point stops at this share of the arm's length
LAY_REACH = 1.0            # a hand is laid on the head when its target is less than this many radii off it


@dataclass(frozen=True)
class HeadRoom:
    """The head the reaching arm keeps out of (:func:`reach_hand`'s ``head``): sphere
    ``centre`` ``(F, 3)`` world positions and ``radius`` (with any margin), the hand's
    ``tip`` (wrist to fingertip in the hand's frame, :func:`painanim.anatomy.hand_frame`),
    and the ``trunk`` it must not be turned into: capsules ``(a (F, V, 3), b (F, V, 3),
    r (V,))`` (:meth:`painanim.body.Body.segments`), or None; ``turn`` ``(F,)``: the
    turns a previous solve chose (:attr:`HandReach.turn`), used instead of choosing;
    ``palm``: a point on the palm side of the hand in its frame (the palm point
    measured on the source motion), whose direction from the hand's axis is the palm's
    normal the hand is laid by (default: the contact's)."""

    centre: np.ndarray
    radius: float
    tip: np.ndarray
    trunk: tuple = None
    turn: np.ndarray = None
    palm: np.ndarray = None

    def rows(self, idx) -> HeadRoom:
        """The same on the frames ``idx`` (a slice or indices)."""
        trunk = None if self.trunk is None else (self.trunk[0][idx], self.trunk[1][idx], self.trunk[2])
        return HeadRoom(self.centre[idx], self.radius, self.tip, trunk,
                        None if self.turn is None else self.turn[idx], self.palm)


def _chain_kinematics(motion: Motion, rotations, joint: int) -> tuple:
    """``(chain, positions (F, C, 3), rotations (F, C, 4))``: world positions and
    rotations of the joints from the root down to ``joint`` (``chain``) with the local
    ``rotations``, by FK along that chain alone (only it moved)."""
    chain = motion.skeleton.chain(joint)
    cpos, crot = forward_kinematics(np.array([-1] + list(range(len(chain) - 1))),
                                    motion.translations[:, chain], rotations[:, chain])
    return chain, cpos, crot


def _trunk_gap(points, trunk) -> np.ndarray:
    """``(F, K)``: the least distance of the upper arm (from where the trunk no longer
    holds it) and forearm (``points`` as for :func:`_head_clearance`) from the surfaces
    of the ``trunk`` capsules ``(a, b, r)`` (negative: inside)."""
    a, b, c = points
    a = np.broadcast_to(a[:, None], b.shape)
    va, vb, vr = trunk
    bones = ((a + UPPER_ARM_FROM * (b - a), b), (b, c))
    gap = np.full(b.shape[:2], np.inf)
    for v in range(len(vr)):
        qa, qb = va[:, v][:, None], vb[:, v][:, None]
        gap = np.minimum(gap, np.minimum.reduce([segment_distance(p0, p1, qa, qb) for p0, p1 in bones]) - vr[v])
    return gap


def _head_clearance(points, head: HeadRoom) -> np.ndarray:
    """``(F, K)``: the least distance of the upper arm and forearm (``points``: shoulder
    ``(F, 3)``, elbows and wrists ``(F, K, 3)``) from the head sphere's surface, or from
    the trunk's capsules if less (negative: inside).  The hand is left out: it is laid
    on the head (:func:`_lay_hand`), and turning the arm about the wrist does not move it."""
    a, b, c = points
    q = head.centre[:, None]
    bones = ((np.broadcast_to(a[:, None], b.shape), b), (b, c))
    gap = np.minimum.reduce([segment_distance(p0, p1, q, q) for p0, p1 in bones]) - head.radius
    return gap if head.trunk is None else np.minimum(gap, _trunk_gap(points, head.trunk))


def _spare_trunk(points, angle, head: HeadRoom, window: int) -> np.ndarray:
    """``angle`` ``(F,)`` scaled back (in quarters, eased as :func:`_eased`) on the
    frames where turning the arm that far would take it deeper into the trunk than it
    was (its least depth 0)."""
    rows = np.nonzero(angle != 0.0)[0]
    if head.trunk is None or len(rows) == 0:
        return angle
    a, b, c, _, p = (x[rows] for x in points)
    scales = np.array([1.0, 0.75, 0.5, 0.25, 0.0])
    q = quat.from_axis_angle(unit(p - a)[:, None], angle[rows][:, None] * scales)
    turned = [a[:, None] + quat.rotate(q, (x - a)[:, None]) for x in (b, c)]
    trunk = tuple(x[rows] for x in head.trunk[:2]) + (head.trunk[2],)
    gap = _trunk_gap([a] + turned, trunk)
    ok = gap >= np.minimum(gap[:, -1:], 0.0)
    cut = np.zeros(len(angle))
    cut[rows] = 1.0 - scales[np.argmax(ok, axis=1)]
    return angle * (1.0 - np.clip(_eased(cut, window), 0.0, 1.0))


def _eased(need: np.ndarray, window: int) -> np.ndarray:
    """``need`` ``(F,)`` (>= 0) raised to a smooth envelope at least as large: a running
    maximum over ``2 window`` frames either side, then two running means over ``window``."""
    n = len(need)
    pad = np.concatenate((np.zeros(2 * window), need, np.zeros(2 * window)))
    env = np.lib.stride_tricks.sliding_window_view(pad, 4 * window + 1).max(axis=1)
    for _ in range(2):
        p = np.concatenate((np.zeros(window), env, np.zeros(window)))
        env = np.lib.stride_tricks.sliding_window_view(p, 2 * window + 1).mean(axis=1)
    return env[:n]


def _head_swivel(points, head: HeadRoom, active, window: int) -> np.ndarray:
    """Radians ``(F,)`` to turn the arm about its shoulder-wrist axis so that it clears
    the head: on each frame inside it the least turn (of ``HEAD_SWIVELS`` all round, a
    quarter either way) that clears it and the trunk (else the one that clears most),
    one direction for each stretch of frames inside (the one needing less), eased in
    and out (:func:`_eased`); 0 where the arm is clear or not ``active``."""
    a, b, c, d, p = points
    out = np.zeros(len(a))
    inside = active & (_head_clearance((a, b[:, None], c[:, None]), dataclasses.replace(head, trunk=None))[:, 0]
                       < 0.0)
    if not inside.any():
        return out
    rows = np.nonzero(inside)[0]
    reach = HEAD_SWIVELS // 4
    steps = np.concatenate((np.arange(reach + 1), -np.arange(1, reach + 1)))   # 0, 1 .. q, -1 .. -q
    theta = 2.0 * np.pi * steps / HEAD_SWIVELS
    ar = a[rows]
    q = quat.from_axis_angle(unit(p[rows] - ar)[:, None], np.broadcast_to(theta, (len(rows), len(theta))))
    turned = [ar[:, None] + quat.rotate(q, (x[rows] - ar)[:, None]) for x in (b, c)]
    gap = _head_clearance([ar] + turned, head.rows(rows))
    clear = gap >= np.minimum(gap.max(axis=1), 0.0)[:, None]
    # the least turn either way that clears (turns are whole steps)
    far = reach + 1
    up = np.where(clear & (steps >= 0), steps, far).min(axis=1)
    down = np.where(clear & (steps <= 0), -steps, far).min(axis=1)
    need = {1.0: np.zeros(len(a)), -1.0: np.zeros(len(a))}
    need[1.0][rows], need[-1.0][rows] = up, down
    # stretches of frames inside, joined where they are closer than the easing
    for run in np.split(rows, np.nonzero(np.diff(rows) > 4 * window)[0] + 1):
        sel = np.zeros(len(a), dtype=bool)
        sel[run] = True
        sign = 1.0 if need[1.0][sel].sum() <= need[-1.0][sel].sum() else -1.0
        turn = np.where(sel, np.minimum(need[sign], reach), 0.0) * (2.0 * np.pi / HEAD_SWIVELS)
        out += sign * _eased(turn, window)
    return np.where(active, out, 0.0)


def _hold_ease(hold: np.ndarray, frames: int) -> np.ndarray:
    """``(F,)``: 0 off the ``hold`` frames, rising smoothly to 1 over ``frames`` frames
    from either end of each stretch of them (the reach and the release stay as solved)."""
    if hold.all():
        return np.ones(len(hold))
    x = np.clip((curves.frames_to(~hold) - 0.5) / max(frames, 1), 0.0, 1.0)
    return np.where(hold, x * x * (3.0 - 2.0 * x), 0.0)


def _clear_head(motion: Motion, rotations, arm: tuple, contact, w, world, head: HeadRoom) -> tuple:
    """``(rotations, turn (F,))``: the arm turned about its shoulder-wrist axis clear of
    ``head`` (:func:`_head_swivel`, or by ``head.turn``) while the hand holds (weight
    1), eased in and out there (:func:`_hold_ease`); the hand keeps its world
    orientation, so wrist and palm stay where they were, exactly."""
    u, _, h = arm
    chain, cpos, crot = _chain_kinematics(motion, rotations, h)
    a, b, c = (cpos[:, chain.index(j)] for j in arm)
    points = (a, b, c, c + quat.rotate(crot[:, -1], np.asarray(head.tip, dtype=float)), c)   # turns about the wrist
    if head.turn is not None and len(head.turn) == motion.num_frames:
        angle = np.asarray(head.turn, dtype=float)
    else:
        window = max(1, int(round(HEAD_SWIVEL_SECONDS * motion.fps)))
        angle = _head_swivel(points, head, w >= 1.0, window) * _hold_ease(w >= 1.0, 4 * window)
        angle = _spare_trunk(points, angle, head, window)
    rows = np.nonzero(angle != 0.0)[0]
    if len(rows) == 0:
        return rotations, angle
    pu = motion.skeleton.parents[u]
    g_pu = crot[rows, chain.index(pu)] if pu >= 0 else quat.identity((len(rows),))
    turn = quat.from_axis_angle(unit(points[4][rows] - points[0][rows]), angle[rows])
    out = rotations.copy()
    g_u = quat.mul(g_pu, rotations[rows, u])
    out[rows, u] = quat.normalize(quat.mul(quat.conjugate(g_pu), quat.mul(turn, g_u)))
    g_ph = crot[rows, chain.index(motion.skeleton.parents[h])]
    out[rows, h] = quat.normalize(quat.mul(quat.conjugate(g_ph), quat.mul(quat.conjugate(turn), crot[rows, -1])))
    return out, angle


def _smooth_rotations(q, rows, half: int) -> np.ndarray:
    """Rotations ``q`` ``(R, 4)`` on frames ``rows`` averaged over ``half`` frames either
    side (sign-aligned quaternion means over the same stretch of consecutive frames,
    twice): the laid hand does not pass on a kink of the head's path as a flick of the
    wrist."""
    q = np.asarray(q, dtype=float).copy()
    q[1:] *= np.cumprod(np.where(np.sum(q[1:] * q[:-1], -1) < 0.0, -1.0, 1.0))[:, None]
    starts = np.concatenate(([0], np.nonzero(np.diff(rows) > 1)[0] + 1, [len(rows)]))
    for lo, hi in zip(starts[:-1], starts[1:]):
        seg = q[lo:hi]
        for _ in range(2):
            pad = np.concatenate((np.repeat(seg[:1], half, 0), seg, np.repeat(seg[-1:], half, 0)))
            seg = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1, axis=0).mean(axis=-1)
        q[lo:hi] = seg
    return quat.normalize(q)


def _lay_weight(target, head: HeadRoom, w) -> np.ndarray:
    """``(F,)``: how far the hand is laid on the head (:func:`_lay_hand`): a smooth
    step of the reach weight ``w`` times a smooth nearness of the ``target`` to the head
    sphere's surface, 1 on or inside it and 0 from ``LAY_REACH`` radii outside it."""
    gap = (norm(target - head.centre) - head.radius) / (LAY_REACH * head.radius)
    x = np.clip(1.0 - gap, 0.0, 1.0)
    y = np.clip(np.asarray(w, dtype=float), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x) * y * y * (3.0 - 2.0 * y)


def _frame(x, y) -> np.ndarray:
    """``(F, 3, 3)`` right-handed frames whose columns are unit ``x``, ``y`` made normal
    to it, and their cross product."""
    x = unit(x)
    y = unit(y - np.sum(y * x, -1)[:, None] * x)
    return np.stack((x, y, np.cross(x, y)), axis=-1)


def _laid_frames(head: HeadRoom, rows, palm, shoulder) -> np.ndarray:
    """``(R, 3, 3)`` the laid hand's frames (columns: along the fingers, towards the palm,
    across) on ``rows``: the palm towards the head's centre, the fingers on the tangent
    plane pointing on along the great circle from the head's point nearest the
    ``shoulder``, so the wrist lies on the shoulder's side of the palm and the arm
    reaches the hand without wrapping round the head."""
    centre = head.centre[rows]
    into = unit(centre - palm)
    # along the great circle from the point of the head nearest the shoulder to the palm
    near = centre + norm(palm - centre)[:, None] * unit(shoulder - centre)
    return _frame(palm - near - np.sum((palm - near) * into, -1)[:, None] * into, into)


def _forearm_twist(skeleton, f: int, h: int, local) -> tuple:
    """``(twist, rest)``: the hand's local rotations ``local`` split into the turn about
    the forearm's axis (carried by the forearm, where a real arm turns) and the wrist's
    bend left (``local = twist * rest``); no twist when the hand's parent is not the
    forearm or the split is undefined (a half turn across the axis)."""
    one = quat.identity((len(local),))
    if skeleton.parents[h] != f or np.linalg.norm(skeleton.offsets[h]) == 0.0:
        return one, local
    k = unit(skeleton.offsets[h])
    twist = local.copy()
    twist[:, 1:] = np.sum(local[:, 1:] * k, -1)[:, None] * k
    twist = quat.normalize(np.where((np.linalg.norm(twist, axis=-1) > 1e-9)[:, None], twist, one))
    return twist, quat.normalize(quat.mul(quat.conjugate(twist), local))


def _lay_hand(motion: Motion, rotations, arm: tuple, contact, target, w, head: HeadRoom, softness: float, hinge):
    """``rotations`` with the hand laid on the head (docs/design.md §4) by
    :func:`_lay_weight` ``s``.  Where ``s`` is 1 the hand turns about its palm onto
    :func:`_laid_frames`: its palm side (``head.palm``, else from the hand's axis to the
    ``contact``) towards the head's centre, so the hand's plane is tangent to the sphere
    at the palm and hand and fingers run along the surface instead of into it.  Where
    it is less, the hand's rotation relative to the forearm goes that share of the way
    from its own to the nearest fully laid frame's.  The wrist goes where the hand puts
    it: upper arm and forearm re-solved (:func:`_arm_to_wrist`), so the palm stays where
    it was; the turn about the forearm's axis goes into the forearm
    (:func:`_forearm_twist`).  Frames not laid are returned as they were."""
    along = unit(np.asarray(head.tip, dtype=float))
    side = np.asarray(contact if head.palm is None else head.palm, dtype=float)
    side = side - (side @ along) * along
    if np.linalg.norm(side) < 1e-9 * np.linalg.norm(head.tip):
        return rotations
    u, f, h = arm
    sk = motion.skeleton
    chain, cpos, crot = _chain_kinematics(motion, rotations, h)
    a, b, c = (cpos[:, chain.index(j)] for j in arm)
    palm = c + quat.rotate(crot[:, -1], contact)
    s = _lay_weight(target, head, w)
    rows = np.nonzero(s > 0.0)[0]
    if len(rows) == 0:
        return rotations
    want = _laid_frames(head, rows, palm[rows], a[rows])
    g_h = crot[rows, -1]
    now = _frame(quat.rotate(g_h, np.broadcast_to(along, want.shape[:1] + (3,))),
                 quat.rotate(g_h, np.broadcast_to(side, want.shape[:1] + (3,))))
    laid = _smooth_rotations(quat.mul(quat.from_matrix(want @ np.swapaxes(now, -1, -2)), g_h), rows,
                             max(1, int(round(LAY_SMOOTH_SECONDS * motion.fps))))   # the hand's world rotation
    out = rotations.copy()
    full = s[rows] >= 1.0
    sel = rows[full] if full.any() else rows
    fit = _arm_to_wrist(motion, out, arm, chain, crot, (a, b, c), sel, palm[sel], contact, hinge, softness,
                        world_hand=laid[full] if full.any() else quat.slerp(g_h, laid, s[rows]))
    if not full.any():
        return fit
    twist, bend = _forearm_twist(sk, f, h, fit[sel, h])
    fit[sel, f] = quat.normalize(quat.mul(fit[sel, f], twist))
    fit[sel, h] = bend
    # every laid frame takes the nearest fully laid frame's hand, its share of the way,
    # less where the wrist would pass by the shoulder (eased in time)
    after = np.clip(np.searchsorted(sel, rows), 0, len(sel) - 1)
    before = np.maximum(after - 1, 0)
    k = np.where(np.abs(sel[before] - rows) <= np.abs(sel[after] - rows), before, after)
    cut = np.zeros(motion.num_frames)
    cut[rows] = 1.0 - _unfolded(motion, crot, chain, arm, (a[rows], b[rows], c[rows]), rows, palm[rows], contact,
                                twist[k], bend[k])
    share = s[rows] * (1.0 - np.clip(_eased(cut, max(1, int(round(LAY_FOLD_SECONDS * motion.fps)))), 0.0, 1.0))[rows]
    redo = share < 1.0
    if redo.any():
        part, k, share = rows[redo], k[redo], share[redo]
        fit = _arm_to_wrist(motion, fit, arm, chain, crot, (a, b, c), part, palm[part], contact, hinge, softness,
                            local_hand=(quat.slerp(quat.identity((len(part),)), twist[k], share),
                                        quat.slerp(rotations[part, h], bend[k], share)))
    return fit


def _unfolded(motion: Motion, crot, chain, arm: tuple, points, rows, palm, contact, twist, bend) -> np.ndarray:
    """``(R,)`` how much of the laid hand a frame of the reach or release can take: 1
    unless the laid hand (forearm ``twist``, wrist ``bend``) would put the wrist within
    ``LAY_FOLD[1]`` of the arm's full reach from the shoulder, falling smoothly to 0 at
    ``LAY_FOLD[0]``: a wrist passing by the shoulder swings the elbow round."""
    u, f, h = arm
    a, b, c = points
    g_f = crot[rows, chain.index(f)]
    hand = quat.mul(g_f, quat.mul(twist, bend)) if motion.skeleton.parents[h] == f else \
        quat.mul(crot[rows, chain.index(motion.skeleton.parents[h])], bend)
    wrist = palm - quat.rotate(hand, contact)
    x = np.clip((norm(wrist - a) / (norm(b - a) + norm(c - b)) - LAY_FOLD[0]) / (LAY_FOLD[1] - LAY_FOLD[0]), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _arm_to_wrist(motion: Motion, rotations, arm: tuple, chain, crot, points, rows, palm, contact, hinge,
                  softness: float, world_hand=None, local_hand=None, rounds: int = 8):
    """``rotations`` with, on ``rows``, the upper arm and forearm turned
    (:func:`painanim.ik.two_bone_ik` from the chain ``points`` (shoulder, elbow, wrist),
    the elbow bending about its ``hinge`` in the upper arm's frame, towards where it
    was) so that the hand, of world rotation ``world_hand`` or of ``local_hand``
    ``(forearm twist, hand rotation)`` relative to the forearm, has its ``contact`` on
    ``palm``.  With ``local_hand`` the wrist depends on the forearm's turn: a fixed
    point, relaxed by ``LAY_RELAX``, to ``LAY_TOLERANCE`` of the arm's length or at
    most ``rounds`` rounds (three or four on the shared clips).  ``crot``: the chain's
    world rotations (``chain`` joints)."""
    u, f, h = arm
    sk = motion.skeleton
    a, b, c = (x[rows] for x in points)
    g = {j: crot[rows, chain.index(j)] for j in {u, f, sk.parents[f], sk.parents[h]}}
    q_root = q_mid = quat.identity((len(rows),))
    wrist = None
    tol = LAY_TOLERANCE * float(np.max(norm(b - a) + norm(c - b)))
    for _ in range(1 if world_hand is not None else rounds):
        hand = world_hand
        if hand is None:
            hand = quat.mul(quat.mul(q_root, quat.mul(q_mid, g[sk.parents[h]])), quat.mul(*local_hand)) \
                if sk.parents[h] == f else quat.mul(quat.mul(q_root, quat.mul(q_mid, g[sk.parents[h]])), local_hand[1])
        want = palm - quat.rotate(hand, contact)
        if wrist is not None:
            if norm(want - wrist).max() <= tol:
                break
            want = wrist + LAY_RELAX * (want - wrist)
        wrist = want
        sol = two_bone_ik(a, b, c, wrist, hinge=quat.rotate(g[u], hinge), softness=softness, source_start=1.0)
        q_root, q_mid = sol.q_root, sol.q_mid
    pu = sk.parents[u]
    g_pu = crot[rows, chain.index(pu)] if pu >= 0 else quat.identity((len(rows),))
    out = rotations.copy()
    out[rows, u] = quat.normalize(quat.mul(quat.conjugate(g_pu), quat.mul(q_root, g[u])))
    out[rows, f] = quat.normalize(quat.mul(quat.conjugate(g[sk.parents[f]]), quat.mul(q_mid, g[f])))
    parent = quat.mul(q_root, quat.mul(q_mid, g[sk.parents[h]]))
    if world_hand is not None:
        out[rows, h] = quat.normalize(quat.mul(quat.conjugate(parent), world_hand))
    else:
        twist, local = local_hand
        if sk.parents[h] == f:
            out[rows, f] = quat.normalize(quat.mul(out[rows, f], twist))
        out[rows, h] = local
    return out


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
    turn       (F,) the arm's turns clear of the head (with ``head``), else None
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
    turn: np.ndarray = None


def _profile_arrays(num_frames: int, weights, bump) -> tuple:
    """``(weight (F,), bump (F,))`` from ``(F,)`` weights or a :class:`ReachProfile`
    (whose bump is used unless ``bump`` is given); ValueError on a wrong shape or range."""
    F = num_frames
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
    return w, bump


def _arms(skeleton, hand: str, joints, rolemap) -> dict:
    """``{side: (upper_arm, forearm, hand)}`` of the arms ``hand`` may use."""
    if joints is not None:
        if hand == "auto":
            raise ValueError("hand='auto' needs the bone roles; with explicit joints say 'right' or 'left'")
        return {hand: anatomy.check_arm(skeleton, joints)}
    return {s: anatomy.arm_joints(skeleton, s, rolemap) for s in (("right", "left") if hand == "auto" else (hand,))}


def _world(motion: Motion, target, arms: dict, rolemap) -> tuple:
    """``(world, target (F, 3))``: the FK the reach reads and the target on every frame."""
    skel = motion.skeleton
    if callable(target):
        world = motion.forward_kinematics()     # the callable may read any joint
        target = target(motion, world)
    else:
        # Only what the reach reads: the arms, the head and pelvis (upright frames),
        # the thighs (facing) and the root-motion joint.
        reads = [anatomy.role_index(skel, r, rolemap) for r in ("head", "pelvis", "thigh_l", "thigh_r")]
        reads += [j for arm in arms.values() for j in arm] + [motion.hips_index()]
        world = partial_forward_kinematics(skel.parents, motion.translations, motion.rotations,
                                           [j for j in reads if j is not None])
    return world, np.broadcast_to(np.asarray(target, dtype=float), (motion.num_frames, 3)).copy()


def _choose_side(motion: Motion, arms: dict, contact, explicit: bool, target, w, rolemap, world) -> tuple:
    """``(side, contact)``: the one arm, or under "auto" the one whose contact is nearer
    the target on the first frame with a weight above 0 (right on a tie)."""
    contacts = {s: (np.asarray(contact, dtype=float) if contact is not None
                    else anatomy.palm_point(motion, s, j if explicit else None, rolemap, world))
                for s, j in arms.items()}
    if len(arms) == 1:
        side = next(iter(arms))
        return side, contacts[side]
    active = np.nonzero(w > 0.0)[0]
    k = int(active[0]) if len(active) else 0
    dist = {s: float(np.linalg.norm(contact_positions(motion, arms[s][2], contacts[s], world)[k] - target[k]))
            for s in arms}
    side = min(dist, key=lambda s: (dist[s], s != "right"))
    return side, contacts[side]


def _solve_arm(motion: Motion, arm: tuple, src, goal, via, w, bump, world, policy: ReachPolicy, hinge) -> tuple:
    """``(rotations (F, J, 4), reachable (F,))``: the arm solved on the frames with a
    weight or a bump, the elbow bending about ``hinge`` (:func:`elbow_hinge`), every
    other rotation as it was."""
    u, f, h = arm
    skel = motion.skeleton
    pos, rot = world
    active = (w > 0.0) | (bump != 0.0)
    rotations = motion.rotations.copy()
    reachable = np.ones(motion.num_frames, dtype=bool)
    if not np.any(active):
        return rotations, reachable
    idx = np.nonzero(active)[0]
    a, b = pos[idx, u], pos[idx, f]
    hinge = hinge[idx]
    if policy.keep_hand is KeepHand.LOCAL:
        end, want = src[idx], goal[idx]
    else:
        # The hand's world orientation is kept, so the contact sits at a fixed world
        # offset from the wrist: aim the wrist.
        end, want = pos[idx, h], goal[idx] - (src[idx] - pos[idx, h])
    ramp = np.clip(w[idx] / FULL_BY_WEIGHT, 0.0, 1.0)
    pole = b if policy.swivel is Swivel.POLE else _carried_pole(a, b, end, want, hinge, via[idx], ramp)
    # At weight 0 the soft zone must not pull a straight source arm in; from
    # FULL_BY_WEIGHT on it is the full zone.
    sol = two_bone_ik(a, b, end, want, pole=pole, hinge=hinge, softness=policy.softness, source_start=1.0 - ramp)
    reachable[idx] = sol.reachable

    def g(j):  # the source world rotations of joint j on the solved frames
        return rot[idx, j]

    pu = skel.parents[u]
    g_pu = g(pu) if pu >= 0 else quat.identity((len(idx),))
    rotations[idx, u] = quat.normalize(quat.mul(quat.conjugate(g_pu), quat.mul(sol.q_root, g(u))))
    # Joints between the upper arm and the forearm keep their local rotations, so the
    # forearm's parent turns by q_root with the upper arm.
    rotations[idx, f] = quat.normalize(quat.mul(quat.conjugate(g(skel.parents[f])), quat.mul(sol.q_mid, g(f))))
    if policy.keep_hand is KeepHand.WORLD:
        gph_new = quat.mul(sol.q_root, quat.mul(sol.q_mid, g(skel.parents[h])))
        rotations[idx, h] = quat.normalize(quat.mul(quat.conjugate(gph_new), g(h)))
    return rotations, reachable


def reach_hand(motion: Motion, target, weights, hand: str = "right", *, bump=None, arc="auto", contact=None,
               joints=None, rolemap=None, policy: ReachPolicy = None, head: HeadRoom = None) -> HandReach:
    """Send one hand's palm to ``target`` with the weights of a reach profile (§4).

    ``target``: ``(F, 3)`` or ``(3,)`` world positions, or a callable
    ``target(motion, world) -> (F, 3)`` (``world`` = ``motion.forward_kinematics()``),
    e.g. ``lambda m, w: impact_target(m, "head", point, w)``.  ``weights``: ``(F,)`` or
    a :class:`ReachProfile` (whose ``bump`` is then used unless ``bump`` is given).
    ``hand``: "right", "left" or "auto" (the hand whose contact is nearer the target on
    the first frame with a weight above 0).  ``arc``: ``(lambda_forward,
    lambda_outward, lambda_up)`` in the motion's units, "auto" (:func:`default_arc`)
    or None; the bump ``bump_f * lambda`` is added in the heading frame.  ``contact``:
    the point in the hand's frame (default :func:`painanim.anatomy.palm_point`).
    ``joints``: ``(upper_arm, forearm, hand)`` to bypass the bone roles (then ``hand``
    must not be "auto").  ``policy``: a :class:`ReachPolicy` (default: carried swivel,
    polar path, the hand's local rotation kept).  ``head``: a :class:`HeadRoom` the
    hand is laid on (:func:`_lay_hand`) and the arm turned about its shoulder-wrist axis
    to keep out of (:func:`_clear_head`).

    The swivel says where the elbow goes around the shoulder-goal axis.
    ``Swivel.POLE``: in the plane through shoulder, goal and the source elbow, on its
    side (the IK's pole is the source elbow).  That plane turns half over whenever the
    goal passes the line of the source upper arm, which a hand going from hanging to the
    back of the head does, so the default ``Swivel.CARRY`` keeps the source elbow's
    swivel instead: its direction about the source shoulder-contact axis is carried to
    the goal axis by the smallest rotations through the arc direction (forward, outward
    and up in the heading frame), which is undefined only for an axis pointing down,
    back and inwards through the torso.  Both give the source pose back where the goal
    is the source contact.

    Frames with weight 0 and no bump are left exactly as they were.  Does not mutate
    ``motion``.
    """
    policy = ReachPolicy() if policy is None else policy
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {', '.join(HANDS)}, got {hand!r}")
    skel = motion.skeleton
    if rolemap is None:
        rolemap = anatomy.detect_roles(skel)
    w, bump = _profile_arrays(motion.num_frames, weights, bump)
    arms = _arms(skel, hand, joints, rolemap)
    world, target = _world(motion, target, arms, rolemap)
    side, cl = _choose_side(motion, arms, contact, joints is not None, target, w, rolemap, world)
    arm = arms[side]
    src = contact_positions(motion, arm[2], cl, world)
    goal, via = _goal(motion, side, src, target, w, bump, arc, world[0][:, arm[0]], world, rolemap, policy)
    hinge = elbow_hinge(motion, arm, world)
    rotations, reachable = _solve_arm(motion, arm, src, goal, via, w, bump, world, policy, hinge)
    turn = None
    if head is not None:
        rotations = _lay_hand(motion, rotations, arm, cl, target, w, head, policy.softness,
                              quat.rotate(quat.conjugate(world[1][0, arm[0]]), hinge[0]))
        rotations, turn = _clear_head(motion, rotations, arm, cl, w, world, head)
    out = motion.replace(skeleton=skel.copy(), translations=motion.translations.copy(), rotations=rotations,
                         warnings=list(motion.warnings))
    _, cpos, crot = _chain_kinematics(out, rotations, arm[2])
    err = norm(cpos[:, -1] + quat.rotate(crot[:, -1], cl) - goal)
    return HandReach(out, side, arm, cl, target, goal, w, bump, reachable, err, turn)


def hand_to_point(motion: Motion, hand: str, target, weights, **options) -> Motion:
    """The palm of ``hand`` ("right", "left", "auto") to ``target`` with ``weights``.

    :func:`reach_hand` returning only the new Motion; ``target``, ``weights`` and the
    keyword options (``bump``, ``arc``, ``contact``, ``joints``, ``policy`` ...) are as
    there.  Does not mutate ``motion``.
    """
    return reach_hand(motion, target, weights, hand, **options).motion


def hand_to_impact(motion: Motion, profile, bone="head", local_point=None, hand: str = "right",
                   rolemap=None, **options) -> HandReach:
    """The paper's §7 in one call: the palm to a point fixed on the struck bone.

    ``bone``: joint index, name or role (default the head); ``local_point`` in that
    bone's frame (default :func:`painanim.anatomy.default_impact_point` when the bone
    is the head).  ``profile``: a :class:`ReachProfile` or ``(F,)`` weights.  Other
    options as for :func:`reach_hand`.  Does not mutate ``motion``.
    """
    if rolemap is None:
        rolemap = anatomy.detect_roles(motion.skeleton)
    j = anatomy.resolve_joint(motion.skeleton, bone, "head", rolemap)
    if local_point is None:
        head = anatomy.role_index(motion.skeleton, "head", rolemap)
        if head != j:
            raise ValueError("local_point is required unless the struck bone is the head")
        local_point = anatomy.default_impact_point(motion, j, rolemap=rolemap)
    point = np.asarray(local_point, dtype=float)
    return reach_hand(motion, lambda m, w: impact_target(m, j, point, w), profile, hand, rolemap=rolemap, **options)
