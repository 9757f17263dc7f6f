"""The quality figures' faster paths (painanim.quality, docs/design.md §8) give the very
numbers of the plain definitions: the 5th-percentile low level, the stance runs' extents
measured together, the slide with its skipped runs, on real foot points."""

import math

import numpy as np
import pytest
from clips import read_clip

from painanim import contacts
from painanim import quality as Q

BANDAI = "bandai/bandai_d2_walk_normal.bvh"
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"


def _plain_slide(g, st):
    """The slide as first written: every run on its own, in column then frame order."""
    slide = 0.0
    for p, a, b in zip(*(x.tolist() for x in Q._column_runs(st))):
        q = g[a:b, p]
        if math.dist(q.min(axis=0).tolist(), q.max(axis=0).tolist()) > slide:
            slide = max(slide, Q._diameter(q))
    return slide


def _feet(path):
    m = read_clip(path)
    return m, contacts.foot_points(m), m.figure_height() / 1.7


def test_low_level_is_numpys_5th_percentile_bit_for_bit():
    m, pts, _ = _feet(BOXING)
    h = pts[..., m.up_index]
    for n in (1, 2, 3, 7, 20, 21, 22, 41, 100, 333, len(h)):
        for start in (0, 5, 50):
            part = h[start:start + n]
            assert np.array_equal(Q._low_level(part), np.percentile(part, 5, axis=0))
    with_nan = h[:40].copy()
    with_nan[7, 2] = np.nan
    assert np.array_equal(Q._low_level(with_nan), np.percentile(with_nan, 5, axis=0), equal_nan=True)


def test_widths_are_the_diameters_bit_for_bit():
    rng = np.random.default_rng(3)
    flat = rng.normal(size=(900, 3)) * [1.0, 1.0, 0.0]
    first = np.array([0, 10, 11, 200, 500])
    count = np.array([1, 2, 150, 200, 37])
    got = Q._widths(flat, first, count)
    want = [Q._diameter(flat[f:f + n]) for f, n in zip(first, count)]
    assert got.tolist() == want


def test_slide_is_the_plain_slide_on_real_stances():
    for path in (BANDAI, BOXING):
        m, pts, u = _feet(path)
        for lo, hi in ((0, len(pts)), (10, 140), (200, 520), (0, 40)):
            part = pts[lo:hi]
            st = Q.stance(part, m.up_index, m.fps, u)
            g = Q._ground(part, m.up_index)
            assert st.any()
            assert Q._slide(g, st) == _plain_slide(g, st)
    # A long stance (over 200 frames) goes the per-run way and still agrees.
    still = np.repeat(pts[:1], 260, axis=0) + np.linspace(0, 0.01, 260)[:, None, None] * [1.0, 0.5, 0.3]
    st = np.ones(still.shape[:2], dtype=bool)
    g = Q._ground(still, m.up_index)
    assert Q._slide(g, st) == _plain_slide(g, st) > 0


def test_the_diameter_of_a_long_run_moving_along_one_axis():
    """Over 200 points (the projected path) with only one coordinate varying: the exact
    length of the line (it raised before: one column against two-column directions)."""
    from painanim.quality import _diameter

    q = np.zeros((300, 3))
    q[:, 1] = np.linspace(0.0, 0.05, 300)
    assert _diameter(q) == pytest.approx(0.05, abs=1e-15)
    q = np.zeros((300, 3))
    assert _diameter(q) == 0.0
