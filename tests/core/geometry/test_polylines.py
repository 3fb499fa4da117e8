"""Polyline tools shared by the stages: closest points, arc length, resampling, cuts."""

import numpy as np
import pytest

from skeletor_core.geometry.polylines import (
    arc_position,
    closest_point,
    closest_point_each,
    closest_points,
    cut_at,
    insert_nearest,
    point_at_arc_length,
    polyline_distances,
    ray_closest,
    resample,
    sub_polyline,
    unit,
)


def line(a, b, n=30):
    t = np.linspace(0, 1, n)[:, None]
    return np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))


def test_closest_points_agree_with_the_single_query_and_the_distances():
    p = line((0, 0, 0), (2, 0, 0), n=3)
    queries = [[0.5, 1, 0], [-1, 0, 0], [3, 0, 0]]
    pts, s, d = closest_points(p, queries)
    assert np.allclose(pts, [[0.5, 0, 0], [0, 0, 0], [2, 0, 0]])
    assert np.allclose(s, [0.5, 0, 2]) and np.allclose(d, [1, 1, 1])
    assert np.allclose(polyline_distances(p, queries), d)
    c, seg, t, dist = closest_point(p, queries[0])
    assert np.allclose(c, [0.5, 0, 0]) and seg == 0 and t == pytest.approx(0.5)
    assert dist == pytest.approx(1.0)
    assert arc_position(p, [1.5, -2, 0]) == pytest.approx(1.5)


def test_closest_point_each_is_closest_point_on_each():
    # an L, a single point and a segment; the L's nearest point to q is its corner
    polys = [np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0]], float), np.array([[5.0, 5, 5]]),
             line((0, 3, 0), (0, 4, 0), n=2)]
    q = np.array([2.0, -1, 0])
    got = closest_point_each(polys, q)
    assert np.allclose(got[0][0], [1, 0, 0]) and got[0][1] == 0 and got[0][2] == 1.0
    assert got[0][3] == pytest.approx(np.sqrt(2))
    assert np.allclose(got[1][0], [5, 5, 5]) and got[1][3] == pytest.approx(np.sqrt(9 + 36 + 25))
    assert np.allclose(got[2][0], [0, 3, 0]) and got[2][2] == 0.0
    rng = np.random.default_rng(0)
    for _ in range(50):  # value for value the single-polyline answers
        polys = [np.cumsum(rng.normal(size=(rng.integers(1, 12), 3)), axis=0) for _ in range(4)]
        q = rng.normal(size=3)
        for g, w in zip(closest_point_each(polys, q), (closest_point(p, q) for p in polys)):
            assert np.array_equal(g[0], w[0]) and g[1:] == w[1:]


def test_point_at_arc_length_and_sub_polyline():
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0]], float)
    assert np.allclose(point_at_arc_length(p, 2.0), [1, 1, 0])
    assert point_at_arc_length(p, [0.5, 9.0]).shape == (2, 3)
    assert np.allclose(point_at_arc_length(p, [9.0])[0], [1, 2, 0])  # clamped
    sub = sub_polyline(p, 0.5, 2.0)
    assert np.allclose(sub, [[0.5, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_cut_and_insert_at_the_nearest_point():
    p = line((0, 0, 0), (1, 0, 0), n=3)
    assert np.allclose(cut_at(p, [0.75, 1, 0]), [[0, 0, 0], [0.5, 0, 0], [0.75, 0, 0]])
    q, k = insert_nearest(p, [0.25, 0.3, 0])
    assert len(q) == 4 and k == 1 and np.allclose(q[1], [0.25, 0, 0])
    q, k = insert_nearest(p, [0.5, 0.3, 0])
    assert len(q) == 3 and k == 1


def test_ray_closest_and_unit():
    p = line((0, 0, 0), (2, 0, 0), n=5)
    point, dist = ray_closest(p, [1.2, 5, 1], [0, -3, 0])
    assert np.allclose(point, [1.2, 0, 0]) and dist == pytest.approx(1.0)
    assert np.allclose(unit([[3, 0, 4], [0, 0, 0]]), [[0.6, 0, 0.8], [0, 0, 0]])


def test_resample():
    p = resample([[0, 0], [10, 0], [10, 0], [10, 4]], 3.0)
    assert np.allclose(p[0], [0, 0]) and np.allclose(p[-1], [10, 4])
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= 3.0 + 1e-9
    assert len(resample([[5, 5]], 3.0)) == 1
    with pytest.raises(ValueError, match="max_step"):
        resample([[0, 0], [1, 1]], 0.0)


def test_closest_points_in_blocks_equal_one_block(monkeypatch):
    """A long polyline against many queries is worked through in blocks of queries (bounded
    memory); the answers are those of one block, bit for bit."""
    from skeletor_core.geometry import polylines

    rng = np.random.default_rng(5)
    poly, q = rng.normal(size=(700, 3)), rng.normal(size=(900, 3))
    whole = polylines.closest_points(poly, q), polylines.polyline_distances(poly, q)
    monkeypatch.setattr(polylines, "_BLOCK_ELEMENTS", 5000)
    blocks = polylines.closest_points(poly, q), polylines.polyline_distances(poly, q)
    for a, b in zip([*whole[0], whole[1]], [*blocks[0], blocks[1]]):
        assert np.array_equal(a, b)
