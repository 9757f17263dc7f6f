"""painanim.quat against independent matrix arithmetic written here.

Every reference below is built from plain 3x3 rotation matrices (Rx, Ry, Rz as in any
textbook), never from ``quat`` itself, so a sign or order slip in ``quat`` shows up.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from painanim import quat

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
RNG_SEED = 20240611


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


R_OF = {"X": rx, "Y": ry, "Z": rz}


def euler_matrix(angles, order):
    """R = R[order[0]](a0) @ R[order[1]](a1) @ R[order[2]](a2), the BVH convention."""
    a0, a1, a2 = angles
    return R_OF[order[0]](a0) @ R_OF[order[1]](a1) @ R_OF[order[2]](a2)


def random_quats(rng, n):
    return quat.normalize(rng.normal(size=(n, 4)))


def random_angles(rng, n):
    """Angles including exact and near gimbal lock on the middle axis."""
    ang = rng.uniform(-np.pi, np.pi, (n, 3))
    ang[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, n)
    k = n // 8
    ang[:k, 1] = np.pi / 2
    ang[k:2 * k, 1] = -np.pi / 2
    near = np.array([1e-6, 1e-7, 3e-7, 1e-8, 1e-10, 1e-13])
    ang[2 * k:3 * k, 1] = np.pi / 2 - near[np.arange(k) % len(near)]
    ang[3 * k:4 * k, 1] = -np.pi / 2 + near[np.arange(k) % len(near)]
    return ang


@pytest.mark.parametrize("order", ORDERS)
def test_from_euler_equals_matrix_product(order):
    rng = np.random.default_rng(RNG_SEED)
    ang = random_angles(rng, 64)
    ref = np.stack([euler_matrix(a, order) for a in ang])
    got = quat.to_matrix(quat.from_euler(ang, order))
    assert np.abs(got - ref).max() < 1e-14
    # Lower-case order names mean the same.
    assert np.allclose(quat.from_euler(ang, order.lower()), quat.from_euler(ang, order), atol=0)


@pytest.mark.parametrize("order", ORDERS)
def test_from_euler_single_axis_is_that_axis(order):
    # A rotation of +90 deg about X alone must take +Y to +Z (right-handed).
    for slot in range(3):
        ang = np.zeros(3)
        ang[slot] = np.pi / 2
        axis = order[slot]
        q = quat.from_euler(ang, order)
        expected = {"X": ([0, 1, 0], [0, 0, 1]), "Y": ([0, 0, 1], [1, 0, 0]), "Z": ([1, 0, 0], [0, 1, 0])}[axis]
        assert np.allclose(quat.rotate(q, expected[0]), expected[1], atol=1e-15)


@pytest.mark.parametrize("order", ORDERS)
def test_to_euler_round_trip_through_matrices(order):
    rng = np.random.default_rng(RNG_SEED + 1)
    ang = random_angles(rng, 400)
    ref = np.stack([euler_matrix(a, order) for a in ang])
    q = quat.from_euler(ang, order)
    back = quat.to_euler(q, order)
    assert back.shape == ang.shape
    assert np.all(np.abs(back[:, 1]) <= np.pi / 2 + 1e-15)
    assert np.all(np.abs(back) <= np.pi + 1e-15)
    rebuilt = np.stack([euler_matrix(a, order) for a in back])
    # Tight even next to gimbal lock: a middle angle 1e-7 rad from 90 deg used to
    # come back 2e-7 off, enough to move a 50 cm bone by 1e-5 after a BVH round trip.
    assert np.abs(rebuilt - ref).max() < 1e-13
    # Away from gimbal lock the decomposition is unique, so the angles themselves return.
    free = np.abs(np.abs(ang[:, 1]) - np.pi / 2) > 1e-3
    assert free.sum() > 100
    assert np.abs(back[free] - ang[free]).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_to_euler_at_gimbal_lock_puts_the_angle_in_the_first_axis(order):
    for b in (np.pi / 2, -np.pi / 2):
        ang = np.array([0.7, b, -0.3])
        back = quat.to_euler(quat.from_euler(ang, order), order)
        assert abs(back[1] - b) < 1e-7
        assert abs(back[2]) < 1e-12
        assert np.abs(euler_matrix(back, order) - euler_matrix(ang, order)).max() < 1e-14


def test_mul_is_associative_and_agrees_with_matrix_products():
    rng = np.random.default_rng(RNG_SEED + 2)
    a, b, c = (random_quats(rng, 50) for _ in range(3))
    left = quat.mul(quat.mul(a, b), c)
    right = quat.mul(a, quat.mul(b, c))
    assert np.abs(left - right).max() < 1e-15 * 10
    Ma, Mb = quat.to_matrix(a), quat.to_matrix(b)
    assert np.abs(quat.to_matrix(quat.mul(a, b)) - Ma @ Mb).max() < 1e-14
    # "apply b first, then a"
    v = rng.normal(size=(50, 3))
    assert np.allclose(quat.rotate(quat.mul(a, b), v), quat.rotate(a, quat.rotate(b, v)), atol=1e-14)


def test_mul_broadcasts_leading_shapes():
    rng = np.random.default_rng(RNG_SEED + 3)
    a = random_quats(rng, 5).reshape(5, 1, 4)
    b = random_quats(rng, 3).reshape(1, 3, 4)
    ab = quat.mul(a, b)
    assert ab.shape == (5, 3, 4)
    assert np.allclose(ab[4, 2], quat.mul(a[4, 0], b[0, 2]), atol=0)


def test_rotate_equals_matrix_times_vector():
    rng = np.random.default_rng(RNG_SEED + 4)
    q = random_quats(rng, 100)
    v = rng.normal(size=(100, 3))
    ref = np.einsum("nij,nj->ni", quat.to_matrix(q), v)
    assert np.abs(quat.rotate(q, v) - ref).max() < 1e-14


def test_inverse_and_conjugate():
    rng = np.random.default_rng(RNG_SEED + 5)
    q = random_quats(rng, 40)
    ident = np.tile([1.0, 0.0, 0.0, 0.0], (40, 1))
    assert np.abs(quat.mul(q, quat.inverse(q)) - ident).max() < 1e-15 * 4
    assert np.abs(quat.mul(quat.inverse(q), q) - ident).max() < 1e-15 * 4
    assert np.abs(quat.to_matrix(quat.inverse(q)) - np.swapaxes(quat.to_matrix(q), -1, -2)).max() < 1e-15 * 4
    assert np.array_equal(quat.conjugate(q), q * [1, -1, -1, -1])


def test_to_matrix_is_a_rotation():
    rng = np.random.default_rng(RNG_SEED + 6)
    M = quat.to_matrix(random_quats(rng, 30))
    assert np.abs(M @ np.swapaxes(M, -1, -2) - np.eye(3)).max() < 1e-14
    assert np.abs(np.linalg.det(M) - 1.0).max() < 1e-14


def test_from_matrix_round_trip_every_branch():
    rng = np.random.default_rng(RNG_SEED + 7)
    q = random_quats(rng, 200)
    # Half-turns (w = 0) about each axis and about random axes force the x, y and z
    # branches of Shepperd's method; tiny rotations force the w branch.
    axes = np.vstack((np.eye(3), quat.normalize(rng.normal(size=(3, 3)))))
    half_turns = np.concatenate((np.zeros((6, 1)), axes), 1)
    tiny = quat.from_axis_angle(rng.normal(size=(3, 3)), np.array([1e-9, 1e-5, 0.0]))
    q = np.concatenate((q, half_turns, tiny))
    M = quat.to_matrix(q)
    back = quat.from_matrix(M)
    assert back.shape == q.shape
    assert np.all(back[:, 0] >= 0.0)
    assert np.abs(np.linalg.norm(back, axis=-1) - 1.0).max() < 1e-15 * 4
    assert np.abs(np.abs(quat.dot(back, q)) - 1.0).max() < 1e-14
    assert np.abs(quat.to_matrix(back) - M).max() < 1e-14
    # Leading shape kept, and a lone 3x3 gives a lone quaternion.
    assert quat.from_matrix(M[:6].reshape(2, 3, 3, 3)).shape == (2, 3, 4)
    assert quat.from_matrix(rz(0.3)).shape == (4,)
    assert np.allclose(quat.from_matrix(rz(0.3)), [np.cos(0.15), 0, 0, np.sin(0.15)], atol=1e-15)


def test_slerp_endpoints_and_midpoint():
    rng = np.random.default_rng(RNG_SEED + 8)
    a, b = random_quats(rng, 20), random_quats(rng, 20)
    s0 = quat.slerp(a, b, 0.0)
    s1 = quat.slerp(a, b, 1.0)
    assert np.abs(np.abs(quat.dot(s0, a)) - 1).max() < 1e-14
    assert np.abs(np.abs(quat.dot(s1, b)) - 1).max() < 1e-14
    mid = quat.slerp(a, b, 0.5)
    d_a = quat.angle(quat.mul(quat.inverse(a), mid))
    d_b = quat.angle(quat.mul(quat.inverse(mid), b))
    assert np.abs(d_a - d_b).max() < 1e-12


def test_slerp_takes_the_shorter_arc():
    rng = np.random.default_rng(RNG_SEED + 9)
    a, b = random_quats(rng, 30), random_quats(rng, 30)
    t = np.linspace(0, 1, 11)[:, None]
    p = quat.slerp(a[None], b[None], t)
    n = quat.slerp(a[None], -b[None], t)
    # q and -q are the same rotation, so they must give the same path.
    assert np.abs(quat.to_matrix(p) - quat.to_matrix(n)).max() < 1e-13
    # The path never turns further than the rotation from a to b, which is <= pi.
    total = quat.angle(quat.mul(quat.inverse(a), b))
    assert np.all(total <= np.pi + 1e-12)
    swept = quat.angle(quat.mul(quat.inverse(a[None]), p))
    assert np.all(swept <= total[None] + 1e-12)


def test_slerp_has_constant_angular_speed():
    rng = np.random.default_rng(RNG_SEED + 10)
    a, b = random_quats(rng, 10), random_quats(rng, 10)
    t = np.linspace(0, 1, 21)[:, None]
    path = quat.slerp(a[None], b[None], t)
    step = quat.angle(quat.mul(quat.inverse(path[:-1]), path[1:]))  # (20, 10)
    total = quat.angle(quat.mul(quat.inverse(a), b))
    assert np.abs(step - total[None] / 20).max() < 1e-12
    # Tiny arcs take the linear fallback and still hit the endpoints.
    c = quat.mul(a, quat.from_axis_angle([0, 0, 1], 1e-9))
    assert np.abs(quat.slerp(a, c, 1.0) - c).max() < 1e-15 * 4


def test_slerp_does_not_mutate_and_broadcasts_t():
    rng = np.random.default_rng(RNG_SEED + 11)
    a, b = random_quats(rng, 4), random_quats(rng, 4)
    b[:2] *= -1
    a0, b0 = a.copy(), b.copy()
    out = quat.slerp(a, b, np.array([0.0, 0.25, 0.5, 1.0]))
    assert out.shape == (4, 4)
    assert np.array_equal(a, a0) and np.array_equal(b, b0)


def test_between_takes_u_to_v_along_the_shortest_rotation():
    rng = np.random.default_rng(RNG_SEED + 12)
    u = rng.normal(size=(100, 3))
    v = rng.normal(size=(100, 3)) * 3.0  # lengths do not matter
    q = quat.between(u, v)
    un = u / np.linalg.norm(u, axis=-1, keepdims=True)
    vn = v / np.linalg.norm(v, axis=-1, keepdims=True)
    assert np.abs(quat.rotate(q, un) - vn).max() < 1e-14
    # Shortest: the rotation angle is the angle between the vectors, axis u x v.
    ang = np.arccos(np.clip(np.sum(un * vn, -1), -1, 1))
    assert np.abs(quat.angle(q) - ang).max() < 1e-7
    axis = np.cross(un, vn)
    assert np.all(np.sum(axis * q[:, 1:], -1) >= 0)


def test_between_parallel_and_opposite():
    for u in ([1.0, 0, 0], [0, 1.0, 0], [0, 0, 2.0], [1.0, 2.0, -0.5]):
        u = np.array(u)
        same = quat.between(u, 5 * u)
        assert np.allclose(same, [1, 0, 0, 0], atol=1e-15)
        flip = quat.between(u, -u)
        assert abs(quat.angle(flip) - np.pi) < 1e-12
        assert np.allclose(quat.rotate(flip, u), -u, atol=1e-14)
        assert abs(np.dot(flip[1:], u)) < 1e-14  # axis perpendicular to u


def test_between_next_to_opposite_is_still_exact_and_shortest():
    # 1 + u.v cancels here; a half-turn shortcut for gaps under ~4.5e-5 rad used to
    # miss v by the whole gap.
    rng = np.random.default_rng(RNG_SEED + 13)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    p = np.cross(u, rng.normal(size=(300, 3)))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    gap = np.repeat([3e-3, 1.4e-3, 1e-4, 4e-5, 1e-5, 1e-7, 1e-9, 1e-11, 0.0, 0.1], 30)
    v = -u * np.cos(gap)[:, None] + p * np.sin(gap)[:, None]
    q = quat.between(2.0 * u, v)
    assert np.abs(quat.rotate(q, u) - v).max() < 1e-12
    assert np.abs(np.linalg.norm(q, axis=-1) - 1).max() < 1e-15
    # Shortest: turned by the angle between u and v (pi - gap), about u x v.
    keep = gap > 1e-10
    assert np.abs(quat.angle(q[keep]) - (np.pi - gap[keep])).max() < 1e-12
    assert np.all(np.sum(np.cross(u, v)[keep] * q[keep, 1:], -1) > 0)
    # One u against many v, and many u against one v.
    assert quat.between(u[0], v[:5]).shape == (5, 4)
    assert np.abs(quat.rotate(quat.between(u[:5], -u[0]), u[:5]) + u[0]).max() < 1e-12


@pytest.mark.parametrize("order", ["XYX", "XY", "XYZW", "ABC"])
def test_to_euler_refuses_orders_that_are_not_a_permutation(order):
    with pytest.raises(ValueError, match="permutation of XYZ"):
        quat.to_euler(quat.identity(), order)


def test_axis_angle_angle_canonical_normalize_identity():
    q = quat.from_axis_angle([0, 0, 3.0], np.pi / 2)
    assert np.allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-15)
    assert abs(quat.angle(q) - np.pi / 2) < 1e-15
    assert abs(quat.angle(-q) - np.pi / 2) < 1e-15  # -q is the same rotation
    assert np.array_equal(quat.canonical(-q), q)
    assert np.allclose(np.linalg.norm(quat.normalize([[2.0, 0, 0, 0], [1, 1, 1, 1]]), axis=-1), 1)
    assert np.array_equal(quat.normalize([0.0, 0, 0, 0]), [0.0, 0, 0, 0])  # no NaN
    assert np.array_equal(quat.identity(), [1.0, 0, 0, 0])
    assert quat.identity((2, 3)).shape == (2, 3, 4)
    assert np.array_equal(quat.identity(5)[:, 0], np.ones(5))


def test_sandwich_is_the_conjugation_by_m():
    rng = np.random.default_rng(5)
    m = quat.normalize(rng.normal(size=(7, 4)))
    q = quat.normalize(rng.normal(size=(50, 7, 4)))
    ref = quat.mul(quat.mul(m[None], q), quat.conjugate(m)[None])
    np.testing.assert_allclose(quat.sandwich(m[None], q), ref, atol=1e-14)
    np.testing.assert_allclose(quat.sandwich(m[3], q[:, 3]), ref[:, 3], atol=1e-14)
