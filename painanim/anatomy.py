"""What the core knows about a human body: one definition of each (docs/design.md §2, §4).

* **Joints by role.**  :func:`role_index` looks a role (``"head"``, ``"thigh_l"`` ...)
  up in :mod:`painanim.roles`; :func:`resolve_joint` takes a joint index, name or
  role; :func:`hip_joints` and :func:`arm_joints` are the thighs and one arm's
  ``(upper_arm, forearm, hand)``.  :func:`body_joints` are the joints that make up the
  figure: the root-motion joint and everything below it.
* **Facing and heading.**  The character faces ``forward = (p_left_thigh -
  p_right_thigh) x up`` projected on the ground plane (a BVH character with its left at
  +X and up +Y faces +Z): :func:`facing`.  Taken from the thighs' world positions, it
  does not depend on a rest pose being upright (Bandai Namco's lies along +X).
  :func:`heading` is the angle of ``forward`` about ``+up`` measured from the ground
  axis that follows ``up`` cyclically (Z for Y up, X for Z up, Y for X up), in radians
  in (-pi, pi]; turning by ``+h`` about ``+up`` (right-hand rule) takes that axis to
  ``forward``.  Blends align on it (:mod:`painanim.blend`), the hand's arc is laid out
  in it (:mod:`painanim.reach`).  :func:`pelvis_heading` is another measure, kept
  apart: the posture distance's (:mod:`painanim.motiongraph`), from the root-motion
  joint's rotation alone and up to a constant; beyond that constant the two differ by
  up to 9 degrees on the CMU walk, so neither can stand in for the other without
  changing results.
* **Body axes.**  :func:`body_axes`: forward, left and up seen from a joint's frame,
  measured on the motion (facing and up axis averaged over the clip, weighted towards
  upright frames): what "behind the head" or "the palm side" means in a bone's frame
  on any rig.  :func:`rest_axes` are the rest pose's, right only when the rest pose is
  a real pose.
* **Heights.**  Two rest-pose extents, not one definition: :func:`figure_height` (below
  the root-motion joint, so it needs the motion: which joint moves) sizes everything
  that is relative to the figure; :func:`body_height` (below the lowest common ancestor
  of pelvis, head and thighs, found by role) needs only a skeleton and sizes the head.
  They agree where the root-motion joint is that ancestor (on every shared clip) and
  differ where it is not: a clip without root motion (one frame, a held pose) under a
  still root that sits away from the pelvis in the rest pose counts that root into
  :func:`figure_height`.
* **Head.**  :func:`head_radius`: ``r_head`` is ``HEAD_RADIUS_OF_HEIGHT`` (5.5 %) of
  :func:`body_height` (about 9.4 cm on a 1.7 m figure), or half the head's End Site if
  larger.  :func:`default_impact_point`: the rear surface of a head of radius
  ``r_head`` centred ``r_head`` above the head joint, in the head joint's frame.
* **Palm.**  :func:`hand_frame` and :func:`palm_point`: half way from the wrist to the
  fingertip, plus 10 % of the hand length towards the palm (the body's down-and-inward
  side).

No function here mutates its inputs.
"""

from __future__ import annotations

import numpy as np

from . import quat
from .motion import Motion, Skeleton
from .vectors import any_perpendicular, fill_invalid, unit

HEAD_RADIUS_OF_HEIGHT = 0.055  # r_head over body_height: 9.4 cm on a 1.7 m figure
PALM_ALONG = 0.5               # the palm point lies this share of the way from wrist to fingertip
PALM_DEPTH = 0.1               # ... and this share of the hand length towards the palm
FINGERTIP_MIN = 0.4            # a farthest hand point nearer than this (forearm lengths) is no fingertip
HAND_OF_FOREARM = 0.75         # the hand length then assumed (forearm lengths), continuing the forearm


# -- joints by role -------------------------------------------------------------------------------

def detect_roles(skeleton):
    """The skeleton's :class:`painanim.roles.RoleMap` (None if roles are unavailable)."""
    try:
        from . import roles
    except ImportError:
        return None
    return roles.detect(skeleton)


def role_index(skeleton, role: str, rolemap=None):
    """Joint index of ``role`` from :mod:`painanim.roles` (None if unknown or unavailable)."""
    rm = rolemap if rolemap is not None else detect_roles(skeleton)
    if rm is None:
        return None
    try:
        idx = rm.index(role, skeleton)
    except ValueError:  # not a role name
        return None
    return None if idx is None else int(idx)


def resolve_joint(skeleton, which, role: str, rolemap=None) -> int:
    """Joint index of ``which``: None (then ``role``'s joint), a joint name, a role or an index.

    Raises ValueError when the joint cannot be found or the index is outside the skeleton.
    """
    if which is None:
        j = role_index(skeleton, role, rolemap)
        if j is None:
            raise ValueError(f"no {role!r} joint found among the bone roles of this skeleton; pass it explicitly")
        return j
    if isinstance(which, str):
        if which in skeleton.names:
            return skeleton.index(which)
        j = role_index(skeleton, which, rolemap)
        if j is None:
            raise ValueError(f"{which!r} is neither a joint name nor a known bone role of this skeleton")
        return j
    j = int(which)
    if not 0 <= j < len(skeleton):
        raise ValueError(f"joint index {j} is outside the skeleton (0 .. {len(skeleton) - 1})")
    return j


def hip_joints(skeleton, rolemap=None):
    """``(left_thigh, right_thigh)`` joint indices from the bone roles, or None."""
    left = role_index(skeleton, "thigh_l", rolemap)
    right = role_index(skeleton, "thigh_r", rolemap)
    if left is None or right is None or left == right:
        return None
    return left, right


def arm_joints(skeleton, side: str = "right", rolemap=None) -> tuple:
    """``(upper_arm, forearm, hand)`` joint indices of one arm from the bone roles."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    s = side[0]
    u = resolve_joint(skeleton, None, f"upper_arm_{s}", rolemap)
    f = resolve_joint(skeleton, None, f"forearm_{s}", rolemap)
    h = resolve_joint(skeleton, None, f"hand_{s}", rolemap)
    return check_arm(skeleton, (u, f, h))


def check_arm(skeleton, joints) -> tuple:
    """``joints`` as ``(upper_arm, forearm, hand)`` ints; ValueError unless they are one chain."""
    u, f, h = (int(j) for j in joints)
    if u not in skeleton.chain(f)[:-1] or f not in skeleton.chain(h)[:-1]:
        names = [skeleton.names[j] for j in (u, f, h)]
        raise ValueError(f"arm joints {names} are not one chain (upper arm above forearm above hand)")
    return u, f, h


def body_joints(motion: Motion) -> list:
    """The joints that make up the figure: the root-motion joint and everything below it.

    A still joint above the hips (Bandai's ``joint_Root``) is not part of the figure.
    """
    return motion.skeleton.descendants(motion.hips_index())


# -- heights --------------------------------------------------------------------------------------

def _rest_extent(skeleton: Skeleton, joints) -> float:
    """Largest side of the rest bounding box of ``joints`` and their End Sites."""
    rest = skeleton.rest_positions()
    ends = rest + skeleton.end_sites
    rest, ends = rest[joints], ends[joints]
    pts = np.concatenate((rest, ends[~np.isnan(ends).any(axis=1)]))
    return float(np.ptp(pts, axis=0).max())


def _path_length(skeleton: Skeleton, rest: np.ndarray, top: int, joint: int) -> float:
    """Length of the bones from joint ``top`` down the hierarchy to ``joint`` (a
    descendant of it) in the rest positions ``rest``."""
    chain = skeleton.chain(joint)
    chain = chain[chain.index(top):]
    return float(np.linalg.norm(np.diff(rest[chain], axis=0), axis=1).sum())


def _head_top(skeleton: Skeleton, rest: np.ndarray, head: int) -> float:
    """How far the farthest joint or End Site below the head joint lies from it at rest."""
    below = skeleton.descendants(head)
    ends = (rest + skeleton.end_sites)[below]
    pts = np.concatenate((rest[below], ends[~np.isnan(ends).any(axis=1)]))
    return float(np.linalg.norm(pts - rest[head], axis=1).max())


def _chain_height(skeleton: Skeleton, joints) -> float:
    """The standing height the bones make, whatever the rest pose: the mean straight leg
    (thigh to ankle), the trunk up the hierarchy from where the legs and the head branch
    to the head joint, and the head above it (its End Site or end joints, at least
    ``2 * HEAD_RADIUS_OF_HEIGHT`` of the height: a head sphere of radius ``r_head``
    centred ``r_head`` above the head joint).  0 when the roles are not found among
    ``joints``."""
    rm = detect_roles(skeleton)
    names = ("head", "thigh_l", "shin_l", "foot_l", "thigh_r", "shin_r", "foot_r")
    idx = {r: role_index(skeleton, r, rm) for r in names}
    inside = set(joints)
    if any(j is None or j not in inside for j in idx.values()):
        return 0.0
    if any(idx[f"thigh_{s}"] not in skeleton.chain(idx[f"foot_{s}"]) for s in "lr"):
        return 0.0
    chains = [skeleton.chain(idx[r]) for r in ("head", "thigh_l", "thigh_r")]
    fork = 0
    for c in zip(*chains):
        if len(set(c)) != 1:
            break
        fork = c[0]
    rest = skeleton.rest_positions()
    legs = [_path_length(skeleton, rest, idx[f"thigh_{s}"], idx[f"foot_{s}"]) for s in "lr"]
    trunk = float(np.mean(legs)) + _path_length(skeleton, rest, fork, idx["head"])
    return max(trunk + _head_top(skeleton, rest, idx["head"]), trunk / (1.0 - 2.0 * HEAD_RADIUS_OF_HEIGHT))


def _remembered(kind, skeleton: Skeleton, compute) -> float:
    """``compute()`` remembered per skeleton rest (:func:`painanim.roles.remembered`)."""
    from . import roles  # imported as detect_roles imports it

    return roles.remembered(kind, skeleton, compute)


def figure_height(motion: Motion) -> float:
    """Size of the figure (:func:`body_joints` and their End Sites) at rest, in the motion's unit.

    The larger of the rest pose's extent (the largest side of its bounding box, so a
    rest pose lying sideways, Bandai's, measures as an upright one) and the standing
    height its bones make (:func:`_chain_height`: a rest pose whose legs and spine lie
    folded along one axis, LaFAN1's, is 1.21 m across but 1.75 m tall); only the body
    below the root-motion joint, so a still joint_Root far from the Hips (Bandai) is
    not part of the figure.  The measure for everything relative to the figure's size
    (``Motion.figure_height``).
    """
    sk, hips = motion.skeleton, motion.hips_index()
    return _remembered(("figure_height", hips), sk, lambda: _figure_height(sk, sk.descendants(hips)))


def _figure_height(skeleton: Skeleton, joints) -> float:
    return max(_rest_extent(skeleton, joints), _chain_height(skeleton, joints))


def body_height(skeleton: Skeleton, rolemap=None) -> float:
    """Size of the body found by role: the subtree of the lowest joint above pelvis, head
    and thighs, measured as :func:`figure_height` measures (the larger of its rest extent
    and the standing height its bones make, so LaFAN1's folded rest is 1.75 m, not 1.21 m),
    from the skeleton alone.

    The size :func:`head_radius` scales with, so a head can be sized before any motion.
    Not :func:`figure_height`: see the module docstring for where they differ.
    """
    if rolemap is None:
        return _remembered("body_height", skeleton, lambda: _body_height(skeleton, None))
    return _body_height(skeleton, rolemap)


def _body_height(skeleton: Skeleton, rolemap) -> float:
    roles = ("pelvis", "head", "thigh_l", "thigh_r")
    chains = [skeleton.chain(resolve_joint(skeleton, None, r, rolemap)) for r in roles]
    top = 0
    for level in range(min(len(c) for c in chains)):
        if len({c[level] for c in chains}) != 1:
            break
        top = chains[0][level]
    return _figure_height(skeleton, skeleton.descendants(top))


# -- facing and heading -----------------------------------------------------------------------------

def ground_basis(motion: Motion) -> tuple:
    """``(e1, e2, up)`` unit vectors with ``e1 x e2 = up``; heading 0 faces ``e1``."""
    u = motion.up_index
    e1 = np.zeros(3)
    e2 = np.zeros(3)
    e1[(u + 1) % 3] = 1.0
    e2[(u + 2) % 3] = 1.0
    return e1, e2, motion.up_vector


def _axis_vector(name: str) -> np.ndarray:
    key = (name or "Z").strip().upper()
    sign = -1.0 if key.startswith("-") else 1.0
    v = np.zeros(3)
    v["XYZ".index(key.strip("+-"))] = sign
    return v


def facing(motion: Motion, hips=None, rolemap=None, world=None, window: int = 0) -> np.ndarray:
    """Unit ground-plane forward vectors ``(F, 3)`` from the thighs (see the module docstring).

    ``hips`` is ``(left_thigh, right_thigh)`` joint indices; by default they come from
    :mod:`painanim.roles`.  Without them the root-motion joint's world rotation turns
    ``motion.forward`` (the labelled rest facing).  Frames where the hips' lateral axis
    is vertical (no heading) repeat the nearest defined one.  ``window > 0`` averages
    the facing over ``2 * window + 1`` frames centred on each frame, which removes the
    pelvis's yaw swing of a walk (about +-5 degrees) from the heading.  ``world`` is an
    optional precomputed ``motion.forward_kinematics()``.  Does not mutate ``motion``.
    """
    pos, rot = world if world is not None else motion.forward_kinematics()
    up = motion.up_vector
    if hips is None:
        hips = hip_joints(motion.skeleton, rolemap)
    if hips is not None:
        left, right = hips
        fwd = np.cross(pos[:, left] - pos[:, right], up)
    else:
        fwd = quat.rotate(rot[:, motion.hips_index()], _axis_vector(motion.forward))
    fwd = fwd - (fwd @ up)[:, None] * up
    if window and len(fwd) > 1:
        n = np.linalg.norm(fwd, axis=-1, keepdims=True)
        step = fwd / np.where(n > 0.0, n, 1.0)
        c = np.concatenate((np.zeros((1, 3)), np.cumsum(step, axis=0)))
        idx = np.arange(len(fwd))
        lo = np.maximum(idx - int(window), 0)
        hi = np.minimum(idx + int(window) + 1, len(fwd))
        fwd = c[hi] - c[lo]
    n = np.linalg.norm(fwd, axis=-1)
    scale = max(float(np.nanmax(n)) if len(n) else 0.0, 1e-300)
    ok = n > 1e-6 * scale
    if not np.any(ok):
        e1, _, _ = ground_basis(motion)
        return np.broadcast_to(e1, fwd.shape).copy()
    # Undefined frames take the nearest defined one, earlier first.
    fwd = fill_invalid(ok, fwd)
    n = fill_invalid(ok, n)
    return fwd / n[:, None]


def heading(motion: Motion, hips=None, rolemap=None, world=None, window: int = 0) -> np.ndarray:
    """Heading angle ``(F,)`` in radians about ``motion.up`` (module docstring convention).

    Arguments as for :func:`facing`.  Does not mutate ``motion``.
    """
    fwd = facing(motion, hips, rolemap, world, window)
    e1, e2, _ = ground_basis(motion)
    return np.arctan2(fwd @ e2, fwd @ e1)


def pelvis_heading(motion: Motion, world_rot: np.ndarray) -> np.ndarray:
    """Heading ``(F,)`` of the pelvis about ``up``, up to one constant per motion.

    The pelvis frame carries the rest-pose vectors from the hips to the joints below
    them; the one that stays most horizontal over the clip (a hip joint, a shoulder)
    is projected on the ground plane, and its angle is measured counter-clockwise
    about ``up`` from the axis after ``up`` (X for Z up, Z for Y up).  Rest vectors,
    unlike the hips' local axes, turn with the figure when a motion is rotated
    (``space.transform``), so a turned copy of a motion gets the same headings plus
    the turn.  ``world_rot``: the motion's world rotations ``(F, J, 4)``.

    Not :func:`heading` (see the module docstring): it reads no role and no joint
    position, and its zero is arbitrary, which suits the posture distance
    (:mod:`painanim.motiongraph`): it only compares a motion's frames with each other.
    """
    hip = motion.hips_index()
    rest = motion.skeleton.rest_positions()
    below = [j for j in body_joints(motion) if j != hip]
    vecs = rest[below] - rest[hip]
    length = np.linalg.norm(vecs, axis=-1)
    ok = length > 1e-6 * max(figure_height(motion), 1e-300)
    u = motion.up_index
    if not ok.any():
        return np.zeros(len(world_rot))
    vecs = vecs[ok] / length[ok, None]
    w = quat.rotate(world_rot[:, hip, None, :], vecs[None])  # (F, K, 3)
    k = int(np.argmin(np.abs(w[..., u]).mean(axis=0)))
    a, b = (u + 1) % 3, (u + 2) % 3
    return np.arctan2(w[:, k, b], w[:, k, a])


# -- body axes ------------------------------------------------------------------------------------

def rest_axes(skeleton: Skeleton, rolemap=None) -> tuple:
    """``(forward, left, up)`` unit vectors of the rest pose, in rest world coordinates.

    ``up`` points from the pelvis to the head, ``left`` from the right thigh to the left
    one (made normal to ``up``), ``forward = left x up``.  With all-identity rest
    rotations these are also the directions in every joint's local frame, but only
    when the rest pose is a real pose: Bandai Namco's is not (its local frames differ
    by large constant turns that the motion undoes), so prefer :func:`body_axes`.
    """
    rest = skeleton.rest_positions()
    pelvis = resolve_joint(skeleton, None, "pelvis", rolemap)
    head = resolve_joint(skeleton, None, "head", rolemap)
    tl = resolve_joint(skeleton, None, "thigh_l", rolemap)
    tr = resolve_joint(skeleton, None, "thigh_r", rolemap)
    up = unit(rest[head] - rest[pelvis])
    left = rest[tl] - rest[tr]
    left = unit(left - (left @ up) * up)
    return np.cross(left, up), left, up


def upright_weights(motion: Motion, world, rolemap=None) -> np.ndarray:
    """Per-frame weights ``(F,)`` favouring frames where the trunk stands up (a fall or
    a lie says little about which way the head faces relative to the body): the squared
    cosine of the pelvis-to-head direction with the up axis, 0 where it points down;
    all 1 when no frame is upright at all."""
    pos = world[0]
    sk = motion.skeleton
    trunk = pos[:, resolve_joint(sk, None, "head", rolemap)] - pos[:, resolve_joint(sk, None, "pelvis", rolemap)]
    w = np.clip(np.sum(unit(trunk) * motion.up_vector, -1), 0.0, 1.0) ** 2
    return w if w.sum() > 1e-6 else np.ones(len(w))


def _local_mean(rot: np.ndarray, vectors: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Unit mean of world ``vectors (F, 3)`` seen in the frames ``rot (F, 4)``."""
    local = quat.rotate(quat.conjugate(rot), vectors)
    return unit(np.sum(weights[:, None] * local, axis=0))


def body_axes(motion: Motion, joint, rolemap=None, world=None) -> tuple:
    """``(forward, left, up)`` of the body, as unit vectors in ``joint``'s local frame.

    Measured on the motion: the character's :func:`facing` and the up axis, seen from
    the joint's frame and averaged over the clip, weighted towards upright frames
    (:func:`upright_weights`).  ``joint``: index, name or role (None: the head).  Does
    not mutate ``motion``.
    """
    sk = motion.skeleton
    j = resolve_joint(sk, joint, "head", rolemap)
    world = world if world is not None else motion.forward_kinematics()
    w = upright_weights(motion, world, rolemap)
    fwd = facing(motion, rolemap=rolemap, world=world)
    rot = world[1][:, j]
    up = _local_mean(rot, np.broadcast_to(motion.up_vector, fwd.shape), w)
    forward = _local_mean(rot, fwd, w)
    forward = unit(forward - (forward @ up) * up)
    return forward, np.cross(up, forward), up


def _figure(figure) -> tuple:
    """``(skeleton, motion or None)`` of a Motion or a bare Skeleton; TypeError otherwise."""
    if isinstance(figure, Motion):
        return figure.skeleton, figure
    if isinstance(figure, Skeleton):
        return figure, None
    raise TypeError(f"expected a Motion or a Skeleton, got {type(figure).__name__}")


# -- the head ---------------------------------------------------------------------------------------

def head_radius(figure, head_joint=None, rolemap=None) -> float:
    """``r_head``: ``HEAD_RADIUS_OF_HEIGHT`` (5.5 %) of :func:`body_height`, or half the
    head's End Site if larger.  ``figure``: a Motion or a Skeleton (only its rest pose is read)."""
    skeleton, _ = _figure(figure)
    head = resolve_joint(skeleton, head_joint, "head", rolemap)
    r = HEAD_RADIUS_OF_HEIGHT * body_height(skeleton, rolemap)
    end = skeleton.end_sites[head]
    if not np.isnan(end).any():
        r = max(r, 0.5 * float(np.linalg.norm(end)))
    return r


def default_impact_point(figure, head_joint=None, radius: float = None, rolemap=None) -> np.ndarray:
    """The rear surface of the head in the head joint's local frame, ``(3,)`` (§4).

    ``centre = head joint + r_head * up``, ``point = centre - r_head * forward``, with
    ``up``/``forward`` the body's axes in the head's frame (:func:`body_axes` for a
    Motion; :func:`rest_axes` for a bare Skeleton, which needs a real rest pose) and
    ``r_head`` from :func:`head_radius` (or ``radius``).  Does not mutate its inputs.
    """
    skeleton, motion = _figure(figure)
    if rolemap is None:
        rolemap = detect_roles(skeleton)
    head = resolve_joint(skeleton, head_joint, "head", rolemap)
    r = head_radius(skeleton, head, rolemap) if radius is None else float(radius)
    if motion is not None:
        forward, _, up = body_axes(motion, head, rolemap)
    else:
        forward, _, up = rest_axes(skeleton, rolemap)
    return r * up - r * forward


# -- the palm ---------------------------------------------------------------------------------------

def _fingertip(skeleton: Skeleton, joints, motion: Motion, world, weights) -> np.ndarray:
    """From the wrist to the fingertip in the hand's frame (see :func:`hand_frame`)."""
    _, f, h = joints
    rest = skeleton.rest_positions()
    fl = float(np.linalg.norm(skeleton.offsets[h]))
    sub = skeleton.descendants(h)
    pts = [rest[sub] - rest[h]]
    ends = skeleton.end_sites[sub]
    ok = ~np.isnan(ends).any(axis=1)
    pts.append((rest[sub] + ends)[ok] - rest[h])
    pts = np.concatenate(pts)
    dist = np.linalg.norm(pts, axis=1)
    k = int(np.argmax(dist))
    if dist[k] >= FINGERTIP_MIN * fl:
        return pts[k]
    if dist[k] > 1e-6 * fl:
        direction = pts[k] / dist[k]
    elif motion is not None:
        pos, rot = world
        direction = _local_mean(rot[:, h], unit(pos[:, h] - pos[:, f]), weights)
    else:
        direction = skeleton.offsets[h] / max(fl, 1e-300)
    return HAND_OF_FOREARM * fl * direction


def hand_frame(figure, side: str = "right", joints=None, rolemap=None, world=None) -> tuple:
    """``(tip, palm_normal)`` in the hand joint's local frame.

    ``tip``: from the wrist to the fingertip (the farthest rest point of the hand's
    subtree, End Sites included), or ``HAND_OF_FOREARM`` (0.75) forearm lengths
    continuing the forearm when the rig has no fingertip at least ``FINGERTIP_MIN``
    (0.4) forearms away (Bandai's hand End Site is zero).  ``palm_normal``: unit,
    across ``tip``, towards the palm: the body's down and inward directions (palms down
    in a T pose, towards the body with the arms hanging).  ``figure``: with a Motion
    the forearm direction and the body's axes are measured on the motion (as in
    :func:`body_axes`; ``world`` = its FK when the caller has it); with a bare Skeleton
    they come from the rest pose.  Does not mutate its inputs.
    """
    skeleton, motion = _figure(figure)
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    if rolemap is None:
        rolemap = detect_roles(skeleton)
    joints = check_arm(skeleton, joints) if joints is not None else arm_joints(skeleton, side, rolemap)
    if motion is not None and world is None:
        world = motion.forward_kinematics()
    weights = upright_weights(motion, world, rolemap) if motion is not None else None
    tip = _fingertip(skeleton, joints, motion, world, weights)
    along = tip / max(float(np.linalg.norm(tip)), 1e-300)
    if motion is not None:
        fwd = facing(motion, rolemap=rolemap, world=world)
        up_w = np.broadcast_to(motion.up_vector, fwd.shape)
        left_w = np.cross(up_w, fwd)
        medial_w = left_w if side == "right" else -left_w
        normal = _local_mean(world[1][:, joints[2]], medial_w - up_w, weights)
    else:
        _, left, up = rest_axes(skeleton, rolemap)
        normal = (left if side == "right" else -left) - up
    normal = normal - (normal @ along) * along
    nn = float(np.linalg.norm(normal))
    if nn < 1e-9:
        normal = any_perpendicular(along[None])[0]
    else:
        normal = normal / nn
    return tip, normal


def palm_point(figure, side: str = "right", joints=None, rolemap=None, world=None) -> np.ndarray:
    """The palm contact point in the hand joint's local frame, ``(3,)``.

    ``PALM_ALONG`` (half) of the way from the wrist to the fingertip, plus
    ``PALM_DEPTH`` (10 %) of the hand length towards the palm (:func:`hand_frame`;
    ``world`` = the motion's FK when the caller has it).  Does not mutate its inputs.
    """
    tip, normal = hand_frame(figure, side, joints, rolemap, world)
    return PALM_ALONG * tip + PALM_DEPTH * float(np.linalg.norm(tip)) * normal
