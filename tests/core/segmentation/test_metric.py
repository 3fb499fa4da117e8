"""The static metric terms and the growth loop's building blocks."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.segmentation import metric
from skeletor_core.segmentation.growing import (boundary_angle_cost, corner_angles,
                                                grow_regions, vertex_angle_sums)
from skeletor_core.types import Mesh


def test_face_adjacency_is_symmetric(t_shape):
    ip, ix = metric.face_adjacency(t_shape)
    src = np.repeat(np.arange(t_shape.n_faces), np.diff(ip))
    pairs = set(zip(src.tolist(), ix.tolist()))
    assert all((q, p) in pairs for p, q in pairs)
    assert len(pairs) == 3 * t_shape.n_faces  # closed manifold: three neighbours each


def test_curvature_change_sign(grooved_tube):
    """Eq. 5.4.3: positive across the concave groove, negative around the convex tube."""
    ip, ix = metric.face_adjacency(grooved_tube)
    C = metric.curvature_change(grooved_tube, ip, ix)
    src = np.repeat(np.arange(grooved_tube.n_faces), np.diff(ip))
    c = grooved_tube.face_centroids
    along = np.abs(c[ix, 1] - c[src, 1]) > 0.5 * np.linalg.norm(c[ix] - c[src], axis=1)
    bottom = np.abs(c[src, 1] - 0.4) < 0.02
    straight = np.abs(c[src, 1]) < 0.1
    assert C[along & bottom].max() > 0.15
    assert C[along & bottom].mean() > C[along & straight].mean() + 0.02
    assert np.all(C[~along & straight] < 0)
    assert np.all(np.abs(C) <= 1 + 1e-12)


def test_curvature_change_zero_on_a_plane():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    m = Mesh(v, [[0, 1, 2], [0, 2, 3]])
    ip, ix = metric.face_adjacency(m)
    np.testing.assert_allclose(metric.curvature_change(m, ip, ix), 0, atol=1e-12)
    np.testing.assert_allclose(metric.normal_change(m, ip, ix), 0, atol=1e-12)


def test_point_polyline_distance_matches_brute_force(rng):
    pts = rng.normal(size=(300, 3)) * 2 + 50
    line = np.cumsum(rng.normal(size=(7, 3)), axis=0) + 50
    d, near = metric.point_polyline_distance(pts, line)
    t = np.linspace(0, 1, 4001)
    samples = np.concatenate([line[i] + t[:, None] * (line[i + 1] - line[i]) for i in range(6)])
    brute = np.linalg.norm(pts[:, None] - samples[None], axis=2).min(axis=1)
    np.testing.assert_allclose(d, brute, atol=1e-3)
    assert np.all(d <= brute + 1e-9)
    np.testing.assert_allclose(np.linalg.norm(pts - near, axis=1), d)
    d1, _ = metric.point_polyline_distance(pts, line[:1])
    np.testing.assert_allclose(d1, np.linalg.norm(pts - line[0], axis=1))


def _reference_bone_distances(pts, bones):
    """The plain (P, S) form: every segment's closest point, the first nearest segment."""
    dist, near = [], []
    for line in bones:
        line = np.asarray(line, float)
        if len(line) == 1:
            q = np.broadcast_to(line[0], pts.shape)
        else:
            a, ab = line[:-1], np.diff(line, axis=0)
            L2 = np.einsum("sk,sk->s", ab, ab)
            t = np.einsum("psk,sk->ps", pts[:, None] - a[None], ab) / np.where(L2 > 0, L2, 1)
            t = np.where(L2 > 0, np.clip(t, 0, 1), 0)
            cand = a[None] + t[..., None] * ab[None]  # (P, S, 3)
            k = np.argmin(np.linalg.norm(pts[:, None] - cand, axis=2), axis=1)
            q = cand[np.arange(len(pts)), k]
        dist.append(np.linalg.norm(pts - q, axis=1))
        near.append(q)
    return np.stack(dist, axis=1), np.stack(near, axis=1)


def test_bone_distances_match_the_plain_form(rng):
    """Distances and nearest points to several bones, a repeated point (a segment of no
    length) and a one-point bone among them, as the plain per-segment form gives them;
    the by-bone layout the segmentation uses holds the same numbers."""
    pts = rng.normal(size=(500, 3)) * 2 + 10
    wavy = np.cumsum(rng.normal(size=(9, 3)), axis=0) + 10
    repeated = np.vstack([wavy[:3], wavy[2:3], wavy[3:6] + 1])
    bones = [wavy, repeated, wavy[4:5], wavy[[0, -1]]]
    d, near = metric.bone_distances(pts, bones)
    ref_d, ref_near = _reference_bone_distances(pts, bones)
    assert d.shape == (500, 4) and near.shape == (500, 4, 3)
    np.testing.assert_allclose(d, ref_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(near, ref_near, rtol=0, atol=1e-12)
    by_bone_d, by_bone_near = metric.bone_distances_by_bone(pts, bones)
    np.testing.assert_array_equal(by_bone_d.T, d)
    np.testing.assert_array_equal(by_bone_near.transpose(2, 0, 1), near)


def test_orientation_term_is_the_same_in_any_layout(t_shape):
    """cos(theta_1) from the by-bone layout (a transposed view) is the number from the
    (F, R, 3) array, and the cosine of the normal and the line to the bone."""
    bones = [[[0, -0.5, 0], [0, 0.5, 0]], [[-1, 0.6, 0], [1, 0.6, 0.1]]]
    _, near = metric.bone_distances(t_shape.face_centroids, bones)
    _, by_bone = metric.bone_distances_by_bone(t_shape.face_centroids, bones)
    cos1 = metric.orientation_term(t_shape, near)
    np.testing.assert_array_equal(metric.orientation_term(t_shape, by_bone.transpose(2, 0, 1)),
                                  cos1)
    line = near - t_shape.face_centroids[:, None]
    expect = np.einsum("fk,frk->fr", t_shape.face_normals, line) / np.linalg.norm(line, axis=2)
    np.testing.assert_allclose(cos1, expect, rtol=0, atol=1e-12)


def test_simplify_polyline_keeps_within_tolerance(rng):
    s = np.linspace(0, 1, 200)
    line = np.stack([s, 0.05 * np.sin(6 * s), 0.001 * rng.normal(size=200)], axis=1)
    simple = metric.simplify_polyline(line, 0.01)
    assert len(simple) < 20
    np.testing.assert_array_equal(simple[[0, -1]], line[[0, -1]])
    d, _ = metric.point_polyline_distance(line, simple)
    assert d.max() <= 0.01 + 1e-12


def test_orientation_term_on_a_tube(cylinder):
    """f1 (Eq. 5.4.4): -1 on a tube around its bone (Figure 5-10.b); the same faces seen
    from a bone that sticks out sideways beyond them face it or see it sideways (Figure
    5-10.a), never from behind."""
    bone = [[0, -0.8, 0], [0, 0.8, 0]]
    _, near = metric.bone_distances(cylinder.face_centroids, [bone])
    cos1 = metric.orientation_term(cylinder, near)[:, 0]
    side = np.abs(cylinder.face_centroids[:, 1]) < 0.7
    np.testing.assert_allclose(cos1[side], -1, atol=0.05)
    _, near = metric.bone_distances(cylinder.face_centroids, [[[0.5, 0.3, 0], [1.0, 0.3, 0]]])
    cos2 = metric.orientation_term(cylinder, near)[:, 0]
    far = (np.abs(cylinder.face_centroids[:, 1] - 0.6) < 0.05) & (cylinder.face_centroids[:, 0] > 0.15)
    assert np.all(cos2[far] > -0.2)


def test_metric_length_is_scale_free(cylinder):
    for unit in ("scale", "edge"):
        a = metric.metric_length(cylinder, unit)
        b = metric.metric_length(cylinder.transformed(1000.0), unit)
        assert b == pytest.approx(1000 * a)
    with pytest.raises(ValueError, match="unit"):
        metric.metric_length(cylinder, "inch")


def test_boundary_angle_cost_prefers_filling_notches():
    """f2: a spike (phi 1/6) costs most, a straight front (1/2) less, a notch (5/6) least."""
    spike, straight, notch, full = boundary_angle_cost([1 / 6, 0.5, 5 / 6, 1.0])
    assert spike > straight > notch > full
    assert full == pytest.approx(np.exp(-1))
    assert straight == pytest.approx(1.0)


def test_corner_angles_sum_to_pi_and_two_pi(cylinder):
    ang = corner_angles(cylinder)
    np.testing.assert_allclose(ang.sum(axis=1), np.pi)
    total = vertex_angle_sums(cylinder, ang)
    assert np.all(total <= 2 * np.pi + 1e-9) and np.all(total > np.pi)


def test_growth_takes_the_globally_cheapest_candidate():
    """A strip of faces with one seed at each end: with a face cost that rises from
    each seed, the two regions meet where the costs are equal."""
    n = 40
    x = np.arange(n + 1, dtype=float)
    v = np.concatenate([np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1),
                        np.stack([x, np.ones_like(x), np.zeros_like(x)], 1)])
    top = n + 1
    faces = []
    for i in range(n):
        faces += [[i, i + 1, top + i + 1], [i, top + i + 1, top + i]]
    m = Mesh(v, faces)
    ip, ix = metric.face_adjacency(m)
    xc = m.face_centroids[:, 0]
    face_cost = np.stack([xc / n, 3.0 * (n - xc) / n], axis=1)  # region 1 is pricier
    labels = -np.ones(m.n_faces, np.int64)
    labels[0], labels[-1] = 0, 1
    out = grow_regions(m, labels, ip, ix, np.zeros(len(ix)), face_cost)
    assert out.min() >= 0
    meet = xc[out == 0].max()
    # costs equal where x/n = 3 (n - x)/n: x = 3n/4
    assert abs(meet - 0.75 * n) <= 1.0
    # unreachable faces stay unlabelled
    labels2 = -np.ones(m.n_faces, np.int64)
    out2 = grow_regions(m, labels2, ip, ix, np.zeros(len(ix)), face_cost)
    assert np.all(out2 == -1)


def test_grow_regions_validates_shapes(cylinder):
    ip, ix = metric.face_adjacency(cylinder)
    with pytest.raises(ValueError, match="labels"):
        grow_regions(cylinder, np.zeros(3, int), ip, ix, np.zeros(len(ix)),
                     np.zeros((cylinder.n_faces, 1)))
    with pytest.raises(ValueError, match="pair_cost"):
        grow_regions(cylinder, np.zeros(cylinder.n_faces, int), ip, ix, np.zeros(3),
                     np.zeros((cylinder.n_faces, 1)))
    with pytest.raises(ValueError, match="face_cost"):
        grow_regions(cylinder, np.zeros(cylinder.n_faces, int), ip, ix, np.zeros(len(ix)),
                     np.zeros((3, 1)))


def test_face_adjacency_symmetric_on_a_non_manifold_edge():
    """Three fins on one edge: face_neighbors is one-sided there, the adjacency is not."""
    v = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.5]], float)
    m = Mesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]])
    ip, ix = metric.face_adjacency(m)
    src = np.repeat(np.arange(m.n_faces), np.diff(ip))
    pairs = set(zip(src.tolist(), ix.tolist()))
    assert all((q, p) in pairs for p, q in pairs)
    # every fin is reached from a seed on one of them
    labels = -np.ones(m.n_faces, np.int64)
    labels[0] = 0
    out = grow_regions(m, labels, ip, ix, np.zeros(len(ix)), np.zeros((m.n_faces, 1)))
    assert np.all(out == 0)


def test_faces_that_share_no_edge_have_no_adjacency():
    # a triangle soup (a scan's loose faces, a mesh exported unwelded with jittered
    # corners) has no face pairs to grow regions over: empty, not an internal error
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [3, 1, 0]],
                        dtype=np.float64)
    indptr, indices = metric.face_adjacency(Mesh(vertices, np.array([[0, 1, 2], [3, 4, 5]])))
    assert indptr.tolist() == [0, 0, 0]
    assert len(indices) == 0
