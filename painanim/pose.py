"""Pose-bone channel values: from BVH channels (the importer's path) and from a Motion, both ways.

:func:`motion_channels` and :func:`motion_from_channels` are the general route, a core
Motion to an armature's pose-bone channels and back (float64): the bone's rotation is
``B^-1 q B`` and its location ``B^-1 (t - offset)``, ``B`` its armature-space rest
orientation, which is what Blender's own BVH importer does.

:func:`bone_channels` is the importer's path for a new armature: no quaternion Motion
in between.  For joint ``j`` with file rotation ``R_j`` (its Euler channels in the file's
order), the bone's pose rotation is the file rotation seen from the bone's rest frame,

    basis_j = B_j^-1 (C R_j C^-1) B_j,

``C`` the axis conversion to Blender space and ``B_j`` the bone's armature-space rest
orientation.  As quaternions that is the file quaternion with its vector part rotated
by ``N_j = B_j^T C`` (``w`` is unchanged), so the whole conversion is one quaternion
product per joint and frame, a 3x3 product, and the Euler extraction of the rotation
mode.  Locations (joints with position channels) are ``scale * N_j (t - offset_j)``.

Rotations run in float32, the precision F-curve keys are stored in, with the angle
unwrapping done in whole turns so long clips do not accumulate rounding; locations are
computed in float64 (translation minus offset cancels) and rounded at the end.  The
result equals converting ``Channels.to_motion()`` with :func:`painanim.space.to_blender`
and taking ``B^-1 q B`` per bone (tests hold the two together).
"""

from __future__ import annotations

import numpy as np

from . import quat
from .bvh import Channels

_HALF_DEG = np.float32(np.pi / 360.0)
_BLOCK = 2048  # frames per block in bone_channels


def bone_channels(ch: Channels, rotation, scale: float, rest_q, modes):
    """Pose-bone channel values for every joint of ``ch.skeleton``.

    ``rotation (3, 3)`` converts the file's axes to the armature's, ``scale`` file units
    to armature units, ``rest_q (J, 4)`` the bones' armature-space rest orientations in
    the skeleton's joint order, ``modes`` one Blender rotation mode per joint (an Euler
    mode such as "ZYX", or "QUATERNION").  Returns ``(locations, rotations)``: lists of
    ``(joint, values)`` with float32 ``values (F, 3)`` for the joints with position
    channels, and ``(F, 3)`` Euler angles (X, Y, Z components) or ``(F, 4)`` quaternions
    (w, x, y, z; continuous in sign) for every joint.
    """
    skel = ch.skeleton
    F, J = ch.num_frames, len(skel)
    modes = list(modes)
    if len(modes) != J:
        raise ValueError(f"expected {J} rotation modes, got {len(modes)}")
    cols = ch.joint_columns()
    C = np.asarray(rotation, dtype=float)
    N = np.swapaxes(quat.to_matrix(np.asarray(rest_q, dtype=float)), -1, -2) @ C   # (J, 3, 3)
    # One contiguous row per channel: every array below is (joints, frames).
    rows = ch.values.astype(np.float32).T.copy()
    if any(c < 0 for pos, rot in cols for c in pos + rot):
        rows = np.concatenate((rows, np.zeros((1, F), np.float32)))   # column -1 reads 0

    locations = []
    for j in range(J):
        if skel.position_channels[j]:
            # float64 until the end: translation minus offset cancels (Bandai: ~100 cm each).
            pos = cols[j][0]
            t = np.where(np.array(pos) < 0, 0.0, ch.values[:, pos]) - skel.offsets[j]
            locations.append((j, (t @ (float(scale) * N[j]).T).astype(np.float32)))

    rotations = {}
    groups = {}
    for j in range(J):
        groups.setdefault((skel.rot_orders[j], modes[j]), []).append(j)
    for (order, mode), js in groups.items():
        G = len(js)
        euler = mode != "QUATERNION"
        out4 = np.empty((4 if not euler else 3, G, F), np.float32)      # rows: w x y z, or a b c
        if order:
            idx = np.array([cols[j][1] for j in js])                    # (G, 3)
            n = N[js].astype(np.float32)[..., None]                     # (G, 3, 3, 1)
            # In blocks of frames, so the temporaries stay in the CPU's cache.
            for f0 in range(0, F, _BLOCK):
                half = [rows[idx[:, c], f0:f0 + _BLOCK] * _HALF_DEG for c in range(3)]   # (G, B)
                w, qx, qy, qz = quat.euler_product([np.cos(h) for h in half], [np.sin(h) for h in half], order)
                x = n[:, 0, 0] * qx + n[:, 0, 1] * qy + n[:, 0, 2] * qz
                y = n[:, 1, 0] * qx + n[:, 1, 1] * qy + n[:, 1, 2] * qz
                z = n[:, 2, 0] * qx + n[:, 2, 1] * qy + n[:, 2, 2] * qz
                if euler:
                    out4[:, :, f0:f0 + _BLOCK] = quat.euler_components(w, x, y, z, mode[::-1])
                else:
                    out4[0, :, f0:f0 + _BLOCK], out4[1, :, f0:f0 + _BLOCK] = w, x
                    out4[2, :, f0:f0 + _BLOCK], out4[3, :, f0:f0 + _BLOCK] = y, z
        else:
            out4[:] = 0.0
            if not euler:
                out4[0] = 1.0
        if euler:
            out = _place_euler(out4[0].T, out4[1].T, out4[2].T, mode)          # (F, G, 3)
        else:
            out = continuous_quat(out4.T)                                      # (F, G, 4) view
        for g, j in enumerate(js):
            rotations[j] = out[:, g]
    return locations, [(j, rotations[j]) for j in range(J)]


def continuous_quat(q: np.ndarray) -> np.ndarray:
    """Flip signs along frames (axis 0) so consecutive quaternions ``(F, ..., 4)`` are on
    the same hemisphere, so interpolating between keys never takes the long way round.
    Modifies ``q`` in place and returns it."""
    d = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumsum(d < 0.0, axis=0) % 2 == 1
    q[1:][flips] *= -1.0
    return q


def euler_from_quat(w, x, y, z, mode: str) -> np.ndarray:
    """Blender ``rotation_euler`` values ``(F, G, 3)`` (X, Y, Z) for rotation mode ``mode``.

    ``w, x, y, z (F, ...)`` unit quaternions, frames along axis 0, any float dtype
    (float32 for the importer, float64 for the general route, :func:`motion_channels`).  Blender's mode "ABC"
    means ``R = R_C R_B R_A``.  Continuous along frames: of the two Euler solutions each
    frame takes the one nearer the previous frame (as Blender's ``to_euler(mode,
    compat)``), and angles are unwrapped by whole turns.  Same formulas as
    :func:`painanim.quat.to_euler`, in the dtype given.
    """
    shape = np.shape(w)
    if len(shape) != 2:
        w, x, y, z = (np.reshape(c, (shape[0] if shape else 1, -1)) for c in (w, x, y, z))
        return _place_euler(*quat.euler_components(w, x, y, z, mode[::-1]), mode).reshape(shape + (3,))
    return _place_euler(*quat.euler_components(w, x, y, z, mode[::-1]), mode)


def _place_euler(a, b, c, mode):
    """Continuous angles ``(F, G)`` in Blender's X, Y, Z component order ``(F, G, 3)``."""
    i, j, k = ("XYZ".index(ch) for ch in mode[::-1])
    # Laid out so each (frame-long) output column is contiguous when frames are the
    # inputs' fastest axis, as bone_channels passes them.
    out = np.empty((3,) + a.shape[::-1], dtype=a.dtype).T
    for axis, comp in zip((i, j, k), _continuous(a, b, c)):
        out[..., axis] = comp
    return out


def _continuous(a, b, c):
    """:func:`_compat_sequence` for angle arrays ``(F, G)``, joint by joint.

    Most joints never come near a flip between the two Euler solutions (every step
    under 1 radian modulo whole turns, frame 0 nearer zero than its other solution):
    they only lose their whole-turn jumps.  The others take the full choice.  The
    arrays may be modified in place.
    """
    comps = [a, b, c]
    if len(a) < 2:
        return comps
    pi = _pi(a)
    bad = (_wrapped_abs(a[0] + pi) + _wrapped_abs(pi - b[0]) + _wrapped_abs(c[0] + pi)
           < np.abs(a[0]) + np.abs(b[0]) + np.abs(c[0]))
    turns_of = []
    for x in comps:
        d = x[1:] - x[:-1]
        if np.abs(d).max() < 1.0:
            turns_of.append(None)
            continue
        turns = _turns(d)
        bad |= np.abs(d - (2 * pi) * turns).max(axis=0) >= 1.0
        turns_of.append(turns)
    for x, turns in zip(comps, turns_of):
        if turns is not None:
            cols = turns.any(axis=0) & ~bad
            if cols.any():
                x[1:, cols] -= (2 * pi) * np.cumsum(turns[:, cols], axis=0)
    if bad.any():
        g = np.nonzero(bad)[0]
        ang = _compat_sequence(np.stack((a[:, g], b[:, g], c[:, g]), axis=-1),
                               np.stack((a[:, g] + pi, pi - b[:, g], c[:, g] + pi), axis=-1))
        for n, x in enumerate(comps):
            x[:, g] = ang[..., n]
    return comps


def _pi(x):
    """pi in the dtype of ``x`` (a float32 pi would bend float64 angles by 1e-7)."""
    return np.asarray(x).dtype.type(np.pi)


def _wrapped_abs(d):
    return np.abs(d - 2 * _pi(d) * _turns(d))


def _turns(d):
    """Whole turns in angle differences ``d``: ``d - 2 pi turns`` lies in [-pi, pi]."""
    return np.rint(d / (2 * _pi(d)))


def _unwrap(ang):
    """Remove whole-turn jumps between consecutive frames (in whole turns, no drift)."""
    if len(ang) < 2:
        return ang
    k = np.cumsum(_turns(ang[1:] - ang[:-1]), axis=0)
    out = ang.copy()
    out[1:] -= 2 * _pi(ang) * k
    return out


def _wrapped_abs_sum(d):
    return _wrapped_abs(d).sum(axis=-1)


def _compat_sequence(ang, alt):
    """Pick per frame between the two Euler solutions for continuity, then unwrap.

    Staying with a solution or switching to the other is decided per frame by which is
    nearer the previous frame (angles compared modulo 2 pi); the running parity of the
    switches says which solution each frame uses.  Frame 0 takes the solution nearer
    zero, as Blender's compat conversion from (0, 0, 0) does.  ``(F, G, 3)``, F >= 2:
    :func:`_continuous` hands it the joints that need the choice.
    """
    stay = _wrapped_abs_sum(ang[1:] - ang[:-1])
    switch = _wrapped_abs_sum(alt[1:] - ang[:-1])
    first = _wrapped_abs_sum(alt[0]) < _wrapped_abs_sum(ang[0])
    use_alt = np.concatenate((first[None], switch < stay), axis=0)
    use_alt = np.cumsum(use_alt, axis=0) % 2 == 1
    return _unwrap(np.where(use_alt[..., None], alt, ang))


# ------------------------------------------------------------------------------------
# The general route: a core Motion to pose-bone channels and back
# ------------------------------------------------------------------------------------

def motion_channels(motion, skeleton, rest_q, modes, *, joints=None, locations=None) -> tuple:
    """Pose-bone channel values of ``motion`` on an armature (float64).

    ``motion`` has the armature's joints in the armature's order; ``skeleton`` is the
    armature's own (its rest offsets, which may differ from the motion's by rounding,
    and its position channels), ``rest_q (J, 4)`` the bones' armature-space rest
    orientations ``B``, ``modes`` one Blender rotation mode per joint ("QUATERNION",
    "AXIS_ANGLE" or an Euler mode such as "ZXY").  ``joints``: the joints whose
    rotations are wanted (default all); ``locations``: those whose location is wanted
    (default the joints with position channels and any whose translation leaves its
    rest offset, e.g. Bandai's Hips below a still joint_Root).

    The bone's rotation is ``B^-1 q B`` and its location ``B^-1 (t - offset)``.
    Quaternions are continuous in sign along frames and Euler angles continuous (see
    :func:`euler_from_quat`), so keys interpolate without flips; axis-angle is
    ``(angle, x, y, z)`` with the angle in [0, pi] (axis +Y for no rotation).
    Returns ``(locations, rotations)``, lists of ``(joint, values)`` as
    :func:`bone_channels` does, rotations in the order of ``joints``.
    """
    J = len(skeleton)
    joints = list(range(J) if joints is None else joints)
    if locations is None:
        moved = np.abs(motion.translations - skeleton.offsets[None]).max(axis=(0, 2)) > 1e-9
        locations = [j for j in range(J) if skeleton.position_channels[j] or moved[j]]
    Binv = quat.conjugate(rest_q)
    # Only the joints written: a layer of two arm bones converts two bones.
    basis = quat.sandwich(Binv[None, joints], motion.rotations[:, joints])
    loc_values = [(j, quat.rotate(Binv[j], motion.translations[:, j] - skeleton.offsets[j])) for j in locations]
    modes = list(modes)
    values_of = {}
    for mode in dict.fromkeys(modes[j] for j in joints):
        ks = [k for k, j in enumerate(joints) if modes[j] == mode]
        q = basis[:, ks]
        if mode == "QUATERNION":
            vals = continuous_quat(np.array(q, dtype=float))
        elif mode == "AXIS_ANGLE":
            ang = quat.angle(q)
            axis = q[..., 1:] * np.sign(q[..., :1])
            n = np.linalg.norm(axis, axis=-1, keepdims=True)
            axis = np.where(n > 1e-12, axis / np.maximum(n, 1e-12), [0.0, 1.0, 0.0])
            vals = np.concatenate((ang[..., None], axis), axis=-1)
        else:
            q = np.asarray(q, dtype=float)
            vals = euler_from_quat(q[..., 0], q[..., 1], q[..., 2], q[..., 3], mode)
        for col, k in enumerate(ks):
            values_of[k] = vals[:, col]
    return loc_values, [(j, values_of[k]) for k, j in enumerate(joints)]


def motion_from_channels(skeleton, rest_q, quaternions, locations, has_location, eulers=None,
                         axis_angles=None) -> tuple:
    """Local ``(translations (F, J, 3), rotations (F, J, 4))`` of a core Motion from
    pose-bone channel values: the inverse of :func:`motion_channels`.

    ``skeleton`` is the armature's, ``rest_q (J, 4)`` its bones' rest orientations ``B``;
    ``quaternions (F, J, 4)`` the bones' quaternion channels (identity where a bone has
    none), ``locations (F, J, 3)`` their location channels, used where
    ``has_location (J,)``; ``eulers`` maps a joint to ``(values (F, 3) X Y Z, mode)``
    and ``axis_angles`` a joint to ``values (F, 4)`` (angle, x, y, z); those joints'
    rotations come from these instead.  An Euler mode of "QUATERNION" or "AXIS_ANGLE"
    (Euler curves on a bone in another mode) reads as "XYZ".  Rotations are
    ``B basis B^-1``, normalized; translations ``offset + B location``.
    """
    basis = np.array(quaternions, dtype=float)
    for j, (e, mode) in (eulers or {}).items():
        if mode in ("QUATERNION", "AXIS_ANGLE"):
            mode = "XYZ"
        order = mode[::-1]
        basis[:, j] = quat.from_euler(e[:, ["XYZ".index(a) for a in order]], order)
    for j, aa in (axis_angles or {}).items():
        basis[:, j] = quat.from_axis_angle(aa[:, 1:], aa[:, 0])
    basis = quat.normalize(basis)
    B = rest_q
    rotations = quat.sandwich(B[None], basis)
    has_location = np.asarray(has_location, dtype=bool)
    translations = np.broadcast_to(skeleton.offsets, basis.shape[:1] + skeleton.offsets.shape).copy()
    translations[:, has_location] += quat.rotate(B[None, has_location], locations[:, has_location])
    return translations, quat.normalize(rotations)
