"""A collision body made from the skeleton: spheres and capsules (docs/design.md §4).

The hand that holds the head must not pass through it, nor through the neck or the
trunk.  This module gives the body a simple volume, sized to a real body, and measures
how far a set of limb capsules stays outside it on every frame.

**Capsules.**  A capsule is the set of points within ``radius`` of a segment whose two
ends are points fixed in the frames of two joints (a sphere is a capsule whose ends
coincide).  :func:`body_model` builds them from the bone roles:

=============  ======================================================  =================
capsule        segment                                                 radius
=============  ======================================================  =================
``head``       a sphere about the head's centre: the head joint plus   ``r_head``
               ``r_head`` along the body's up, in the head's frame
               (as the default impact point, :mod:`painanim.anatomy`)
``neck``       neck joint to head joint                                ``NECK``
``chest``      chest joint to the neck joint, its top end lowered by   ``TORSO``, at most
               the radius (the chest's top is at the neck's base)      the shoulders'
``abdomen``    pelvis joint to chest joint                             ``TORSO`` (same)
``upper_arm``  from ``UPPER_ARM_FROM`` (a quarter) along the bone to   ``UPPER_ARM``
               the elbow: the shoulder's own quarter is the trunk's
``forearm``    elbow to wrist                                          ``FOREARM``
``hand``       wrist to ``KNUCKLES`` (55 %) of the way to the          ``HAND_OF_PALM``
               fingertip (:func:`painanim.anatomy.hand_frame`)         of the palm depth
``fingers``    from there to the fingertip                             ``FINGERS``
=============  ======================================================  =================

The arm capsules are named with the side's letter (``forearm_r``, ``hand_l`` ...).
Radii are shares of :func:`painanim.anatomy.figure_height` taken from a real adult
(on a 1.7 m body: neck 5.4 cm, trunk 11 cm, upper arm 4.4 cm, forearm 3.1 cm, fingers
0.85 cm).  Two are tied to the skeleton instead: ``r_head`` is the hand's
(:func:`painanim.anatomy.head_radius` or the setting), so the palm that rests on the
impact point rests on this head's surface; and the trunk is made no wider than the
shoulders allow (the median distance of the shoulder joints from the chest's axis
less the upper arm's radius, but at least ``TORSO_MIN``), so a hanging arm is outside
it on any rig.  The hand's radius is ``HAND_OF_PALM`` (0.8) of the palm depth
(:data:`painanim.anatomy.PALM_DEPTH` of the hand's length): the palm point is the
palm's surface, so a palm on the head leaves the hand's capsule just outside.

**Clearance.**  :func:`clearance` is the distance between the surfaces of each limb
capsule and each body capsule on every frame: the distance between their segments
less both radii.  Negative values are how deep they overlap.  A capsule is never
measured against itself.

No function here mutates its inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import anatomy, quat
from .motion import Motion

# Radii, as shares of the figure height (cm on a 1.7 m body in the comments).
NECK = 0.032         # 5.4: a neck of 34 cm girth
TORSO = 0.065        # 11: half a chest's depth and a bit (23 cm deep, 32 cm broad)
TORSO_MIN = 0.03     # 5.1: the least trunk radius, however narrow the shoulders
UPPER_ARM = 0.026    # 4.4: an upper arm of 28 cm girth
FOREARM = 0.018      # 3.1: the forearm near the wrist, where it meets the head (elbow 4.2, wrist 2.6)
FINGERS = 0.005      # 0.85
HAND_OF_PALM = 0.8   # the hand's radius over the palm depth (anatomy.PALM_DEPTH of its length)
UPPER_ARM_FROM = 0.25  # the upper arm's capsule starts this share down the bone
KNUCKLES = 0.55      # the hand's capsule ends (and the fingers' starts) this share to the tip

VOLUMES = ("head", "neck", "chest", "abdomen")


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius`` of the segment from ``point_a`` (in joint ``joint_a``'s
    local frame) to ``point_b`` (in ``joint_b``'s)."""

    name: str
    joint_a: int
    point_a: np.ndarray
    joint_b: int
    point_b: np.ndarray
    radius: float


@dataclass(frozen=True)
class Body:
    """The capsules of one figure, by name (see the module docstring), and the figure
    height they were sized by."""

    capsules: dict
    height: float

    def names(self) -> tuple:
        return tuple(self.capsules)

    def segments(self, world, names) -> tuple:
        """``(a (F, K, 3), b (F, K, 3), radius (K,))``: the world ends of the capsules
        ``names`` on every frame of ``world = (positions, rotations)`` (the figure's FK)."""
        pos, rot = world
        caps = [self.capsules[n] for n in names]
        ja = [c.joint_a for c in caps]
        jb = [c.joint_b for c in caps]
        pa = np.array([c.point_a for c in caps], dtype=float)
        pb = np.array([c.point_b for c in caps], dtype=float)
        a = pos[:, ja] + quat.rotate(rot[:, ja], pa)
        b = pos[:, jb] + quat.rotate(rot[:, jb], pb)
        return a, b, np.array([c.radius for c in caps])


def limb_names(side: str) -> tuple:
    """The names of one arm's capsules, from the shoulder out: upper arm, forearm, hand, fingers."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    s = side[0]
    return (f"upper_arm_{s}", f"forearm_{s}", f"hand_{s}", f"fingers_{s}")


def _trunk_radius(motion: Motion, world, chest: int, neck: int, shoulders, height: float) -> float:
    """``TORSO`` of the height, at most the shoulders' median distance from the chest's
    axis less the upper arm's radius, and at least ``TORSO_MIN``."""
    pos = world[0]
    a, b = pos[:, chest], pos[:, neck]
    d = b - a
    gaps = []
    for u in shoulders:
        t = np.sum((pos[:, u] - a) * d, -1) / np.maximum(np.sum(d * d, -1), 1e-300)
        gaps.append(np.linalg.norm(pos[:, u] - (a + t[:, None] * d), axis=-1))
    room = float(np.median(np.concatenate(gaps))) - UPPER_ARM * height
    return float(np.clip(room, TORSO_MIN * height, TORSO * height))


def _arm_capsules(motion: Motion, side: str, rolemap, world, height: float) -> list:
    u, f, h = anatomy.arm_joints(motion.skeleton, side, rolemap)
    tip, normal = anatomy.hand_frame(motion, side, rolemap=rolemap, world=world)
    palm_depth = anatomy.PALM_DEPTH * float(np.linalg.norm(tip))
    zero = np.zeros(3)
    s = side[0]
    elbow_in_upper = motion.skeleton.offsets[f]
    return [Capsule(f"upper_arm_{s}", u, UPPER_ARM_FROM * elbow_in_upper, f, zero, UPPER_ARM * height),
            Capsule(f"forearm_{s}", f, zero, h, zero, FOREARM * height),
            Capsule(f"hand_{s}", h, zero, h, KNUCKLES * tip, HAND_OF_PALM * palm_depth),
            Capsule(f"fingers_{s}", h, KNUCKLES * tip, h, np.asarray(tip, dtype=float), FINGERS * height)]


def body_model(motion: Motion, head_radius: float = None, rolemap=None, world=None) -> Body:
    """The collision body of ``motion``'s figure (see the module docstring).

    ``head_radius``: the head sphere's radius in the motion's unit (default
    :func:`painanim.anatomy.head_radius`, as ``settings.head_radius = None``).  The
    head's centre, the palm and the trunk's width are measured on the motion
    (``world``: its FK if the caller has it).  Raises ValueError when a role the body
    needs (pelvis, chest, neck, head, both arms) is not found.  Does not mutate ``motion``.
    """
    sk = motion.skeleton
    if rolemap is None:
        rolemap = anatomy.detect_roles(sk)
    world = world if world is not None else motion.forward_kinematics()
    height = anatomy.figure_height(motion)
    joint = {r: anatomy.resolve_joint(sk, None, r, rolemap) for r in ("pelvis", "chest", "neck", "head")}
    head = joint["head"]
    r_head = anatomy.head_radius(sk, head, rolemap) if head_radius is None else float(head_radius)
    _, _, up = anatomy.body_axes(motion, head, rolemap, world)
    zero = np.zeros(3)
    shoulders = [anatomy.arm_joints(sk, side, rolemap)[0] for side in ("right", "left")]
    r_trunk = _trunk_radius(motion, world, joint["chest"], joint["neck"], shoulders, height)
    # The chest's top end: the neck joint lowered by the radius along the chest's bone
    # (in the neck's frame), but never below the chest joint.
    pos, rot = world
    along = pos[:, joint["neck"]] - pos[:, joint["chest"]]
    length = float(np.median(np.linalg.norm(along, axis=-1)))
    down = _local_direction(rot[:, joint["neck"]], -along)
    top = down * min(r_trunk, length)
    caps = [Capsule("head", head, r_head * up, head, r_head * up, r_head),
            Capsule("neck", joint["neck"], zero, head, zero, NECK * height),
            Capsule("chest", joint["chest"], zero, joint["neck"], top, r_trunk),
            Capsule("abdomen", joint["pelvis"], zero, joint["chest"], zero, r_trunk)]
    for side in ("right", "left"):
        caps += _arm_capsules(motion, side, rolemap, world, height)
    return Body({c.name: c for c in caps}, height)


def _local_direction(rot, vectors) -> np.ndarray:
    """Unit mean of world ``vectors (F, 3)`` seen in the frames ``rot (F, 4)``."""
    local = quat.rotate(quat.conjugate(rot), vectors)
    mean = local.sum(axis=0)
    n = float(np.linalg.norm(mean))
    return mean / n if n > 0.0 else mean


def _dot(x, y) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Shortest distances between segments ``p0-p1`` and ``q0-q1`` (``(..., 3)``
    arrays that broadcast), vectorised; a segment may be a point.

    Ericson's closest points (the lines' closest pair, the second parameter clamped),
    with the first parameter always recomputed for the clamped second, which also
    covers points and parallel segments; the squared distance from its expansion."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    b = _dot(d1, d2)
    c = _dot(d1, r)
    f = _dot(d2, r)
    tiny = 1e-300
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / np.maximum(denom, tiny), 0.0, 1.0), 0.0)
    t = np.clip((b * s + f) / np.maximum(e, tiny), 0.0, 1.0)
    s = np.clip((b * t - c) / np.maximum(a, tiny), 0.0, 1.0)
    sq = _dot(r, r) + s * (s * a + 2.0 * c) + t * (t * e - 2.0 * f) - 2.0 * s * t * b
    return np.sqrt(np.maximum(sq, 0.0))


def clearance(motion: Motion, limbs=None, volumes=VOLUMES, body: Body = None, world=None) -> np.ndarray:
    """Clearance ``(F, L, V)`` of each limb capsule against each body capsule, per frame.

    The distance between the two capsules' surfaces (segment distance less both radii)
    in the motion's unit; negative where they overlap (by that depth).  ``limbs``:
    capsule names (default both arms, :func:`limb_names`); ``volumes``: capsule names
    (default ``VOLUMES``: head, neck, chest, abdomen); a pair of the same capsule is
    ``+inf``.  ``body``: a :func:`body_model` (default: built from ``motion``, with
    the automatic head radius); ``world``: the motion's FK if the caller has it.
    Vectorised over frames and pairs.  Does not mutate its inputs.
    """
    world = world if world is not None else motion.forward_kinematics()
    if body is None:
        body = body_model(motion, world=world)
    limbs = tuple(limbs) if limbs is not None else limb_names("right") + limb_names("left")
    volumes = tuple(volumes)
    for n in limbs + volumes:
        if n not in body.capsules:
            raise ValueError(f"no capsule {n!r} in the body (has {', '.join(body.names())})")
    la, lb, lr = body.segments(world, limbs)
    va, vb, vr = body.segments(world, volumes)
    dist = segment_distance(la[:, :, None], lb[:, :, None], va[:, None], vb[:, None])
    out = dist - lr[:, None] - vr[None, :]
    same = np.array([[a == b for b in volumes] for a in limbs], dtype=bool).reshape(len(limbs), len(volumes))
    return np.where(same[None], np.inf, out)
