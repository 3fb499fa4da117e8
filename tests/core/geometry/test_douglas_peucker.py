"""Topology check by recursive Douglas-Peucker splitting (thesis 4.3)."""

import itertools

import numpy as np
import pytest

from skeletor_core.geometry.polylines import douglas_peucker_split, split_polyline


def polyline(*corners, n=20):
    pts = [np.asarray(corners[0], float)]
    for a, b in itertools.pairwise(corners):
        t = np.linspace(0, 1, n)[1:, None]
        pts.extend(np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float)))
    return np.array(pts)


def test_l_splits_at_the_corner():
    p = polyline((0, -1, 0), (0, 0, 0), (1, 0, 0))
    pieces = douglas_peucker_split(p, 100.0)
    assert len(pieces) == 2
    assert np.allclose(p[pieces[0][1]], [0, 0, 0])
    assert pieces[0][1] == pieces[1][0]  # pieces share the split point
    assert pieces[0][0] == 0 and pieces[1][1] == len(p) - 1


def test_gentle_bend_and_wobble_do_not_split(rng):
    gentle = polyline((0, 0, 0), (1, 0, 0), (2, 0.5, 0))  # turns by 27 degrees
    assert douglas_peucker_split(gentle, 100.0) == [(0, len(gentle) - 1)]
    wobbly = polyline((0, 0, 0), (2, 0, 0), n=60) + rng.normal(0, 0.01, (60, 3))
    assert len(douglas_peucker_split(wobbly, 100.0)) == 1


def test_recursion_finds_every_bend():
    p = polyline((0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0))  # a U: two right angles
    pieces = split_polyline(p, 100.0)
    assert len(pieces) == 3
    assert all(len(x) >= 2 for x in pieces)
    assert np.allclose(pieces[1][[0, -1]], [[0, 1, 0], [1, 1, 0]])


def test_angle_threshold_is_the_split_rule():
    p = polyline((0, 0, 0), (1, 0, 0), (1 + np.cos(np.radians(70)), np.sin(np.radians(70)), 0))
    # the corner's angle is 110 degrees: no split at 100, a split at 120
    assert len(douglas_peucker_split(p, 100.0)) == 1
    assert len(douglas_peucker_split(p, 120.0)) == 2


def test_short_hook_is_not_a_piece():
    p = np.vstack([polyline((0, 0, 0), (2, 0, 0), n=40), [[2.0, 0.05, 0.0]]])
    assert len(douglas_peucker_split(p, 100.0, min_piece_fraction=0.1)) == 1
    assert len(douglas_peucker_split(p, 100.0, min_piece_fraction=0.0)) == 2


def test_small_inputs():
    assert douglas_peucker_split(np.zeros((2, 3)), 100.0) == [(0, 1)]
    assert douglas_peucker_split(np.zeros((1, 3)), 100.0) == [(0, 0)]


@pytest.mark.parametrize("kwargs, match", [
    ({"angle_deg": 0}, "angle_deg"),
    ({"angle_deg": 181}, "angle_deg"),
    ({"min_piece_fraction": 0.5}, "min_piece_fraction"),
    ({"min_piece_fraction": -0.1}, "min_piece_fraction"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        douglas_peucker_split(polyline((0, 0, 0), (1, 0, 0)), **kwargs)


def test_bad_points():
    with pytest.raises(ValueError, match="points"):
        douglas_peucker_split(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        douglas_peucker_split([[0, 0], [np.inf, 0], [1, 1]])
