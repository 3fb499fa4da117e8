"""Sketched-bone smoothing by angle and distance (thesis 4.2.3)."""

import numpy as np
import pytest

from skeletor_core.geometry.polylines import polyline_angles, smooth_polyline


def zigzag(n=41, amp=0.05):
    x = np.linspace(0, 2, n)
    y = amp * (-1.0) ** np.arange(n)
    return np.stack([x, y, np.zeros(n)], axis=1)


def test_straight_line_does_not_move():
    p = np.stack([np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)], axis=1)
    assert np.array_equal(smooth_polyline(p), p)


def test_zigzag_is_flattened_until_angles_or_distances_are_small():
    p = zigzag()
    out = smooth_polyline(p, angle_deg=160, step=0.5, distance=0.001, max_iterations=400)
    assert np.array_equal(out[[0, -1]], p[[0, -1]])
    assert np.abs(out[1:-1, 1]).max() <= 0.026  # from 0.05
    # every interior point satisfies the stopping rule: angle >= theta or d <= epsilon
    a, b, c = out[:-2], out[1:-1], out[2:]
    chord = c - a
    t = np.einsum("ij,ij->i", b - a, chord) / np.einsum("ij,ij->i", chord, chord)
    d = np.linalg.norm(a + t[:, None] * chord - b, axis=1)
    assert np.all((polyline_angles(out) >= 160 - 1e-9) | (d <= 0.001 + 1e-12))


def test_points_move_toward_the_chord_only():
    p = np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0]], float)
    out = smooth_polyline(p, angle_deg=170, step=0.5, distance=0.0, max_iterations=1)
    assert np.allclose(out[1], [1, 0.5, 0])  # half of d = 1 toward the chord's foot


def test_iteration_limit():
    p = zigzag()
    one = smooth_polyline(p, max_iterations=1)
    many = smooth_polyline(p, max_iterations=400)
    assert np.abs(np.diff(one[:, 1])).mean() > 1.5 * np.abs(np.diff(many[:, 1])).mean()
    assert np.array_equal(smooth_polyline(p, max_iterations=0), p)


def test_fixed_points_and_constraint_callback():
    p = zigzag(11)
    out = smooth_polyline(p, fixed=[5])
    assert np.array_equal(out[5], p[5])
    mask = np.zeros(11, bool)
    mask[3] = True
    assert np.array_equal(smooth_polyline(p, fixed=mask)[3], p[3])

    calls = []

    def stay(candidate, previous, index):
        calls.append(index.copy())
        keep = np.abs(candidate[:, 1]) < 0.03  # e.g. "inside the mesh"
        return np.where(keep[:, None], candidate, previous)

    out = smooth_polyline(p, constrain=stay, max_iterations=3)
    assert calls and all(len(c) for c in calls)
    assert np.all(np.abs(out[1:-1, 1]) <= 0.05)


def test_constraint_must_return_the_right_shape():
    with pytest.raises(ValueError, match="constrain must return"):
        smooth_polyline(zigzag(7), constrain=lambda c, p, i: c[:1])


def test_works_in_2d_and_with_degenerate_points():
    p = np.array([[0, 0], [1, 1], [1, 1], [2, 0], [3, 0]], float)
    out = smooth_polyline(p)
    assert out.shape == p.shape and np.all(np.isfinite(out))


@pytest.mark.parametrize("kwargs, match", [
    ({"angle_deg": 0}, "angle_deg"),
    ({"angle_deg": 200}, "angle_deg"),
    ({"step": 0}, "step"),
    ({"step": 1.5}, "step"),
    ({"distance": -1}, "distance"),
    ({"max_iterations": -1}, "max_iterations"),
    ({"max_iterations": 2.5}, "max_iterations"),
    ({"fixed": np.zeros(3, bool)}, "fixed"),
    ({"fixed": [99]}, "fixed"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        smooth_polyline(zigzag(7), **kwargs)


def test_bad_points():
    with pytest.raises(ValueError, match="points"):
        smooth_polyline(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        smooth_polyline([[0, 0], [np.nan, 1], [2, 2]])


def test_pieces_smooth_each_polyline_on_its_own():
    # two zigzags end to end: as pieces, the join moves in neither (each piece's ends are
    # fixed) and each comes out as it does alone
    a = np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0]], float)
    b = a + [10, 0, 0]
    both = smooth_polyline(np.vstack([a, b]), pieces=[5, 5])
    assert np.array_equal(both[:5], smooth_polyline(a))
    assert np.array_equal(both[5:], smooth_polyline(b))
    assert np.array_equal(both[[0, 4, 5, 9]], np.vstack([a, b])[[0, 4, 5, 9]])
    rng = np.random.default_rng(3)
    for _ in range(30):  # value for value one call per piece, with fixed points
        sizes = rng.integers(1, 20, size=4)
        pts = rng.normal(size=(sizes.sum(), 3)).cumsum(axis=0)
        fixed = rng.random(len(pts)) < 0.2
        want, s0 = [], 0
        for m in sizes:
            want.append(smooth_polyline(pts[s0:s0 + m], distance=0.01, fixed=fixed[s0:s0 + m]))
            s0 += m
        got = smooth_polyline(pts, distance=0.01, fixed=fixed, pieces=sizes)
        assert np.array_equal(got, np.vstack(want))
    with pytest.raises(ValueError, match="pieces"):
        smooth_polyline(np.vstack([a, b]), pieces=[5, 4])
