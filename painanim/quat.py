"""Batched unit-quaternion utilities, order (w, x, y, z).

Every function accepts arrays with any leading shape ``(...)`` and broadcasts like
numpy; none mutates its inputs.  Euler angles are in radians and ``order`` names the
axes in the order the angles are given, with the rotation composed as
``R = R[order[0]] @ R[order[1]] @ R[order[2]]`` (column vectors).  That is the BVH
channel convention: ``CHANNELS 3 Zrotation Xrotation Yrotation`` is order ``"ZXY"``.
(Blender's ``Euler`` names the same rotation by the reversed string, ``'YXZ'``.)
"""

from __future__ import annotations

import numpy as np

_AXIS = {"X": 0, "Y": 1, "Z": 2}


def identity(shape=()) -> np.ndarray:
    """Identity quaternions of the given leading shape."""
    q = np.zeros(tuple(np.atleast_1d(shape)) + (4,) if shape != () else (4,))
    q[..., 0] = 1.0
    return q


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / np.where(n == 0.0, 1.0, n)


def conjugate(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inverse = conjugate  # unit quaternions only


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    out = np.empty(w.shape + (4,))
    out[..., 0] = w
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def sandwich(m: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``m * q * m^-1`` for unit quaternions ``m`` (the rotation ``q`` expressed in the
    frame ``m`` turns to): ``w`` unchanged, the vector part rotated by ``m``.  One 3x3
    product instead of two quaternion products (three times faster on long clips)."""
    m = np.asarray(m, dtype=float)
    q = np.asarray(q, dtype=float)
    R = to_matrix(m)
    out = np.empty(np.broadcast_shapes(m.shape, q.shape))
    out[..., 0] = q[..., 0]
    x, y, z = q[..., 1], q[..., 2], q[..., 3]
    for i in range(3):
        out[..., 1 + i] = R[..., i, 0] * x + R[..., i, 1] * y + R[..., i, 2] * z
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + w t + u x t with t = 2 u x v, written out (np.cross is several times slower).
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    ox = vx + w * tx + (y * tz - z * ty)
    out = np.empty(ox.shape + (3,))
    out[..., 0] = ox
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        (
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ),
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices ``(..., 3, 3)``."""
    m = np.asarray(m, dtype=float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # Shepperd's method: pick the largest of 4w^2, 4x^2, 4y^2, 4z^2 for stability.
    cand = np.stack(
        (tr, m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2], m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2],
         m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]),
        axis=-1,
    )
    k = np.argmax(cand, axis=-1)
    q = np.empty((m.shape[0], 4))
    s = np.sqrt(np.maximum(1.0 + cand[np.arange(len(k)), k], 1e-300)) * 2.0
    i0 = k == 0
    i1 = k == 1
    i2 = k == 2
    i3 = k == 3
    mm = m
    q[i0] = np.stack((0.25 * s[i0], (mm[i0, 2, 1] - mm[i0, 1, 2]) / s[i0],
                      (mm[i0, 0, 2] - mm[i0, 2, 0]) / s[i0], (mm[i0, 1, 0] - mm[i0, 0, 1]) / s[i0]), -1)
    q[i1] = np.stack(((mm[i1, 2, 1] - mm[i1, 1, 2]) / s[i1], 0.25 * s[i1],
                      (mm[i1, 0, 1] + mm[i1, 1, 0]) / s[i1], (mm[i1, 0, 2] + mm[i1, 2, 0]) / s[i1]), -1)
    q[i2] = np.stack(((mm[i2, 0, 2] - mm[i2, 2, 0]) / s[i2], (mm[i2, 0, 1] + mm[i2, 1, 0]) / s[i2],
                      0.25 * s[i2], (mm[i2, 1, 2] + mm[i2, 2, 1]) / s[i2]), -1)
    q[i3] = np.stack(((mm[i3, 1, 0] - mm[i3, 0, 1]) / s[i3], (mm[i3, 0, 2] + mm[i3, 2, 0]) / s[i3],
                      (mm[i3, 1, 2] + mm[i3, 2, 1]) / s[i3], 0.25 * s[i3]), -1)
    q = canonical(normalize(q))
    return q.reshape(shape + (4,))


def canonical(q: np.ndarray) -> np.ndarray:
    """The same rotations with w >= 0 (q and -q are one rotation)."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0.0, -q, q)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = axis / np.where(n == 0.0, 1.0, n)
    half = 0.5 * angle[..., None]
    return np.concatenate((np.cos(half), np.sin(half) * axis), axis=-1)


def _axis_quat(axis_index: int, angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., 1 + axis_index] = np.sin(0.5 * angle)
    return q


def from_euler(angles: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Quaternions of Euler angles ``(..., 3)`` (radians) given in ``order``."""
    angles = np.asarray(angles, dtype=float)
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        # Repeated axes ("XYX") are composed one axis at a time.
        q = _axis_quat(_AXIS[order[0]], angles[..., 0])
        q = mul(q, _axis_quat(_AXIS[order[1]], angles[..., 1]))
        return mul(q, _axis_quat(_AXIS[order[2]], angles[..., 2]))
    return _from_euler_closed(angles, order)


def _from_euler_closed(angles, order):
    """:func:`from_euler` for a permutation of XYZ, written out; keeps the dtype of ``angles``."""
    half = 0.5 * angles
    cs, sn = np.cos(half), np.sin(half)
    q = np.empty(angles.shape[:-1] + (4,), dtype=angles.dtype)
    for n, comp in enumerate(euler_product((cs[..., 0], cs[..., 1], cs[..., 2]),
                                           (sn[..., 0], sn[..., 1], sn[..., 2]), order)):
        q[..., n] = comp
    return q


def euler_product(cs, sn, order):
    """``(w, x, y, z)`` of ``q_a(t1) q_b(t2) q_c(t3)`` for a permutation ``(a, b, c)`` of
    XYZ, from the cosines ``cs`` and sines ``sn`` of the half angles (three arrays each).

    With e_a x e_b = eps e_c (eps = +1 for XYZ, YZX, ZXY, else -1) the product is
    w = c1 c2 c3 - eps s1 s2 s3, a: s1 c2 c3 + eps c1 s2 s3, b: c1 s2 c3 - eps s1 c2 s3,
    c: c1 c2 s3 + eps s1 s2 c3.
    """
    a, b, c = (_AXIS[ch] for ch in order)
    c1, c2, c3 = cs
    s1, s2, s3 = sn
    c1c2, s1s2, c1s2, s1c2 = c1 * c2, s1 * s2, c1 * s2, s1 * c2
    xyz = [None, None, None]
    if (b - a) % 3 == 1:
        w = c1c2 * c3 - s1s2 * s3
        xyz[a] = s1c2 * c3 + c1s2 * s3
        xyz[b] = c1s2 * c3 - s1c2 * s3
        xyz[c] = c1c2 * s3 + s1s2 * c3
    else:
        w = c1c2 * c3 + s1s2 * s3
        xyz[a] = s1c2 * c3 - c1s2 * s3
        xyz[b] = c1s2 * c3 + s1c2 * s3
        xyz[c] = c1c2 * s3 - s1s2 * c3
    return w, xyz[0], xyz[1], xyz[2]


def to_euler(q: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Euler angles ``(..., 3)`` in radians, in ``order``, of unit quaternions.

    The inverse of :func:`from_euler`; the middle angle lies in [-pi/2, pi/2].
    """
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        # "XYX" and the like would come back as silently wrong angles.
        raise ValueError(f"order must be a permutation of XYZ, got {order!r}")
    q = np.asarray(q, dtype=float)
    return np.stack(euler_components(q[..., 0], q[..., 1], q[..., 2], q[..., 3], order), axis=-1)


def euler_components(w, x, y, z, order: str):
    """Euler angles ``(a, b, c)`` in ``order`` (a permutation of XYZ) of unit quaternions
    given as component arrays, elementwise, in their dtype (float32 stays float32)."""
    i, j, k = (_AXIS[c] for c in order)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    diag = (yy + zz, xx + zz, xx + yy)
    off = {(0, 1): (xy, -1, wz), (1, 0): (xy, 1, wz), (0, 2): (xz, 1, wy), (2, 0): (xz, -1, wy),
           (1, 2): (yz, -1, wx), (2, 1): (yz, 1, wx)}

    def m(r, c):  # entry (r, c) of the rotation matrix (see to_matrix)
        if r == c:
            return 1.0 - 2.0 * diag[r]
        p, sgn, t = off[(r, c)]
        return 2.0 * (p + t) if sgn > 0 else 2.0 * (p - t)

    # For R = Ri(a) Rj(b) Rk(c) with (i, j, k) a permutation: parity decides signs.
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    m_jj, m_kj = m(j, j), m(k, j)
    cb = np.hypot(m(i, i), m(i, j))
    b = np.arctan2(np.clip(sign * m(i, k), -1.0, 1.0), cb)
    a = np.arctan2(-sign * m(j, k), m(k, k))
    # At gimbal lock (cb is rounding noise) only a +/- c is defined; put it all in a.
    gimbal = cb < (1e-6 if np.asarray(cb).dtype == np.float32 else 1e-14)
    if np.any(gimbal):
        a = np.where(gimbal, np.arctan2(sign * m_kj, m_jj), a)
    # c from a and entries of size ~1, not from entries of size cb: near gimbal lock a
    # is inaccurate (~1e-16 / cb) and this c cancels that error, where c taken from
    # m[i, j], m[i, i] left the rotation wrong by up to ~2e-7.
    sa, ca = np.sin(a), np.cos(a)
    c = np.arctan2(sign * ca * m(j, i) + sa * m(k, i), ca * m_jj + sign * sa * m_kj)
    return a, b, c


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(np.asarray(a, dtype=float) * np.asarray(b, dtype=float), axis=-1)


def slerp(a: np.ndarray, b: np.ndarray, t) -> np.ndarray:
    """Spherical interpolation from ``a`` (t=0) to ``b`` (t=1) on the shorter arc.

    ``t`` broadcasts against the leading shape of ``a`` and ``b``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    d = dot(a, b)[..., None]
    b = np.where(d < 0.0, -b, b)
    d = np.abs(d)
    d = np.minimum(d, 1.0)
    theta = np.arccos(d)
    s = np.sin(theta)
    small = s < 1e-6
    safe = np.where(small, 1.0, s)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(small, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, in [0, pi]."""
    q = np.asarray(q, dtype=float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The shortest rotation taking direction ``u`` to direction ``v``."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-300)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    xyz = np.cross(u, v)
    q = normalize(np.concatenate((w, xyz), axis=-1))
    # Near opposite vectors 1 + u.v cancels: a half turn about u x v first (u to -u),
    # then the short, well-conditioned rotation from -u to v.  (A plain half turn for
    # w < 1e-9 missed v by up to 4e-5 rad.)
    near = w[..., 0] < 1e-6
    if np.any(near):
        # Exactly opposite: any axis perpendicular to u.
        alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
        alt2 = np.cross(u, np.array([0.0, 1.0, 0.0]))
        use2 = np.linalg.norm(alt, axis=-1, keepdims=True) < 1e-6
        alt = np.where(use2, alt2, alt)
        axis = np.where(np.linalg.norm(xyz, axis=-1, keepdims=True) < 1e-12, alt, xyz)
        # u x v of near-opposite vectors has a rounding part along u; drop it so the
        # half turn lands on -u exactly.
        axis = axis - np.sum(axis * u, axis=-1, keepdims=True) * u
        half_turn = normalize(np.concatenate((np.zeros_like(axis[..., :1]), axis), axis=-1))
        rest = normalize(np.concatenate((1.0 - np.sum(u * v, axis=-1, keepdims=True), np.cross(-u, v)), axis=-1))
        q = np.where(near[..., None], mul(rest, half_turn), q)
    return q
