"""Interpolation curves (paper §6.2, docs/design.md §2): endpoints, shape, cut, errors."""

import numpy as np
import pytest

from painanim import curves

LENGTHS = (2, 3, 4, 7, 30, 31, 1000)


@pytest.mark.parametrize("kind", curves.CURVES)
@pytest.mark.parametrize("t_b", LENGTHS)
def test_exact_endpoints_and_monotone(kind, t_b):
    r = curves.ratio(kind, t_b)
    assert r.shape == (t_b,)
    assert r.dtype == np.float64
    assert r[0] == 0.0 and r[-1] == 1.0  # exactly, not approximately
    assert np.all(np.diff(r) >= 0.0)
    assert np.all((r >= 0.0) & (r <= 1.0))
    if t_b > 2:
        assert np.all(np.diff(r)[1:-1] > 0.0)  # strictly rising inside


def test_formulas_of_the_table():
    n = 4
    f = np.arange(5.0)
    np.testing.assert_allclose(curves.ratio("linear", 5), f / n, atol=1e-15)
    np.testing.assert_allclose(curves.ratio("sine", 5), np.sin(np.pi * f / (2 * n)), atol=1e-15)
    np.testing.assert_allclose(curves.ratio("parabolic", 5), f ** 2 / n ** 2, atol=1e-15)
    np.testing.assert_allclose(curves.ratio("ease_in_out", 5), (1 - np.cos(np.pi * f / n)) / 2, atol=1e-15)
    np.testing.assert_allclose(curves.ratio("ease_in_out", 5), [0.0, (1 - np.sqrt(0.5)) / 2, 0.5,
                                                               (1 + np.sqrt(0.5)) / 2, 1.0], atol=1e-15)


def test_ease_in_out_is_not_the_papers_misprint():
    t_b = 30
    f = np.arange(t_b)
    printed = (np.sin((np.pi / (2 * t_b - 2) * 2 * f) * -np.pi / 2) + 1) / 2
    assert printed[0] == pytest.approx(0.5) and printed[-1] < 0.99  # the erratum
    r = curves.ratio("ease_in_out", t_b)
    assert r[0] == 0.0 and r[-1] == 1.0
    # slow out of A and slow into B: symmetric, flat at both ends, steepest in the middle
    np.testing.assert_allclose(r + r[::-1], 1.0, atol=1e-15)
    d = np.diff(r)
    assert d[0] < d[len(d) // 2] and d[-1] < d[len(d) // 2]


def test_character_of_each_curve():
    lin, sine, par = (curves.ratio(k, 21) for k in ("linear", "sine", "parabolic"))
    inner = slice(1, -1)
    assert np.all(sine[inner] > lin[inner])  # fast start
    assert np.all(par[inner] < lin[inner])  # slow start
    np.testing.assert_allclose(np.diff(lin), 0.05, atol=1e-15)


@pytest.mark.parametrize("kind", curves.CURVES)
def test_one_frame_is_a_cut(kind):
    r = curves.ratio(kind, 1)
    assert r.shape == (1,) and r[0] == 1.0


@pytest.mark.parametrize("bad", [0, -1, -30])
def test_shorter_than_one_frame_raises(bad):
    with pytest.raises(ValueError, match="at least 1"):
        curves.ratio("linear", bad)


@pytest.mark.parametrize("bad", [2.5, "10", None, True])
def test_non_integer_length_raises(bad):
    with pytest.raises(ValueError):
        curves.ratio("linear", bad)


def test_integral_float_and_numpy_lengths_are_accepted():
    np.testing.assert_array_equal(curves.ratio("sine", 5.0), curves.ratio("sine", 5))
    np.testing.assert_array_equal(curves.ratio("sine", np.int64(5)), curves.ratio("sine", 5))


def test_unknown_kind_lists_the_kinds():
    with pytest.raises(ValueError) as err:
        curves.ratio("eieo", 10)
    for kind in curves.CURVES:
        assert kind in str(err.value)
    with pytest.raises(ValueError):
        curves.curve("cubic", 0.5)


def test_curves_tuple():
    assert curves.CURVES == ("linear", "sine", "parabolic", "ease_in_out")


@pytest.mark.parametrize("kind", curves.CURVES)
def test_fractional_positions(kind):
    t_b = 13
    u = np.arange(t_b) / (t_b - 1)
    np.testing.assert_array_equal(curves.curve(kind, u), curves.ratio(kind, t_b))
    assert curves.curve(kind, -0.5) == 0.0 and curves.curve(kind, 1.5) == 1.0
    assert curves.curve(kind, 0.0) == 0.0 and curves.curve(kind, 1.0) == 1.0
    grid = np.linspace(0.0, 1.0, 101).reshape(101, 1)
    out = curves.curve(kind, grid)
    assert out.shape == grid.shape and np.all(np.diff(out[:, 0]) >= 0.0)


def test_input_not_mutated():
    u = np.array([-0.2, 0.3, 1.4])
    before = u.copy()
    curves.curve("parabolic", u)
    np.testing.assert_array_equal(u, before)
