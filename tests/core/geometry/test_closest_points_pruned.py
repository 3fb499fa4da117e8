"""closest_points_pruned: closest_points' answers, bit for bit, trying few segments."""

import numpy as np
import pytest

from skeletor_core.geometry import polylines
from skeletor_core.geometry.polylines import closest_points, closest_points_pruned


@pytest.fixture
def always_prune(monkeypatch):
    """Prune however few the pairs, so that small cases test the pruning itself."""
    monkeypatch.setattr(polylines, "_PRUNE_MIN_PAIRS", 0)


def assert_same(poly, q):
    want = closest_points(poly, q)
    got = closest_points_pruned(poly, q)
    for w, g in zip(want, got):
        assert w.shape == g.shape and np.array_equal(w, g)


def random_polyline(rng, n, dim=3):
    """A bent random walk with steps of very different lengths, one of them long and one
    of length zero (a repeated point)."""
    step = rng.normal(size=(n - 1, dim)) * rng.uniform(0.05, 1.0, size=(n - 1, 1))
    step[rng.integers(n - 1)] *= 40.0
    step[rng.integers(n - 1)] = 0.0
    return np.vstack([np.zeros(dim), np.cumsum(step, axis=0)]) + rng.normal(size=dim) * 10


@pytest.mark.parametrize("seed", range(12))
def test_random_polylines_against_every_segment(always_prune, seed):
    rng = np.random.default_rng(seed)
    dim = 2 if seed % 4 == 3 else 3
    poly = random_polyline(rng, int(rng.integers(2, 300)), dim)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    span = float(np.max(hi - lo))
    near = poly[rng.integers(len(poly), size=400)] + rng.normal(size=(400, dim)) * 0.3
    box = lo + rng.random((300, dim)) * (hi - lo)
    far = rng.normal(size=(50, dim)) * 20 * span  # many balls as near as the nearest
    assert_same(poly, np.vstack([near, box, far, poly]))  # the polyline's own points too


def test_ties_go_to_the_lower_segment_as_in_closest_points(always_prune):
    """A polyline that runs back over itself: every query is as near to the way out as to
    the way back, and only the arc length tells which segment answered."""
    out = np.column_stack([np.linspace(0, 5, 40), np.zeros(40), np.zeros(40)])
    poly = np.vstack([out, out[-2::-1], out[1:]])
    rng = np.random.default_rng(1)
    q = np.column_stack([rng.uniform(-1, 6, 500), rng.normal(size=500), rng.normal(size=500)])
    _, arc, _ = closest_points_pruned(poly, q)
    assert arc.max() <= 5.0 + 1e-12  # all on the way out
    assert_same(poly, q)


def test_a_turned_scaled_and_far_moved_polyline(always_prune):
    """Large coordinates (a model far from the origin) and a tiny scale keep the answers."""
    rng = np.random.default_rng(7)
    poly = random_polyline(rng, 120)
    q = poly[rng.integers(len(poly), size=500)] + rng.normal(size=(500, 3)) * 0.5
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for scale, shift in ((1e-6, 0.0), (1.0, 1e6), (1e3, -5e4)):
        assert_same(poly @ turn * scale + shift, q @ turn * scale + shift)


def test_degenerate_inputs_are_those_of_closest_points(always_prune):
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 3))
    assert_same(np.array([[1.0, 2.0, 3.0]]), q)  # one point
    assert_same(np.zeros((5, 3)), q)  # every segment of length zero
    assert_same(random_polyline(rng, 10), np.zeros((0, 3)))  # no query
    assert_same(random_polyline(rng, 10), q[0])  # one query as a (D,) point


def test_queries_near_a_long_polyline_try_few_segments(monkeypatch):
    """The point of it: faces around a bone of many segments do not try every segment (the
    brute force of every pair, ``_feet``, is never run for them)."""
    t = np.linspace(0, 10, 400)
    poly = np.column_stack([t, np.sin(t), 0.2 * np.cos(2 * t)])
    ang = np.linspace(0, 2 * np.pi, 3000)
    q = poly[np.arange(3000) % 400] + 0.3 * np.column_stack(
        [np.zeros(3000), np.cos(ang), np.sin(ang)])
    want = closest_points(poly, q)

    def every_pair(*args):
        raise AssertionError("tried every segment")

    monkeypatch.setattr(polylines, "_feet", every_pair)
    got = closest_points_pruned(poly, q)
    for w, g in zip(want, got):
        assert np.array_equal(w, g)


# 39 balls near the queries: more than the first ask (16), fewer than the second (64);
# 149: more than both
@pytest.mark.parametrize("n_arc, far", [(40, 30.0), (150, 100.0)])
def test_queries_with_more_near_balls_than_they_ask_for(always_prune, n_arc, far):
    """Short segments on a circle about the queries are all about as near as the nearest
    ball, and the closest point lies on a segment beyond them, whose two balls are farther
    (at 1.1): such a query asks for more balls, at last it tries every segment, and finds
    that segment (the detour to ``far`` makes the mean segment, the longest ball, over 1)."""
    ang = np.linspace(0, 1.2, n_arc)
    arc = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(n_arc)])
    poly = np.vstack([[[-0.98, 0, 1], [-0.98, 0, -1], [far, 0, -1], [far, 0, 0]], arc])
    rng = np.random.default_rng(2)
    q = rng.normal(size=(200, 3)) * 0.002
    assert_same(poly, q)
    _, arc_at, dist = closest_points_pruned(poly, q)
    assert np.all(dist < 0.99) and np.all(arc_at < 2)  # on the first segment
