"""Segment and open-end boundaries (6.2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from tests import shapes
from skeletor_core.segmentation import find_boundaries
from skeletor_core.segmentation.boundaries import loop_centre
from skeletor_core.types import Mesh


def _edge_sides(mesh: Mesh, labels: np.ndarray) -> dict:
    """Every mesh edge between different parts or on a hole -> its (p, q) (q = -1 for a hole)."""
    out = {}
    nb = mesh.face_neighbors
    for f in range(mesh.n_faces):
        for k in range(3):
            u, v = int(mesh.faces[f, k]), int(mesh.faces[f, (k + 1) % 3])
            g = int(nb[f, k])
            q = int(labels[g]) if g >= 0 else -1
            p = int(labels[f])
            if q != p:
                key = (min(u, v), max(u, v))
                pq = (p, -1) if q < 0 else (min(p, q), max(p, q))
                out.setdefault(key, set()).add(pq)
    return out


def _check(mesh: Mesh, labels: np.ndarray, boundaries, simple: bool = True) -> None:
    """Every boundary edge covered exactly once, by a boundary of the right pair, in order.

    ``simple``: no loop passes a vertex twice (not so for a part that touches itself
    at a vertex, whose boundary cycle is then a figure of eight through it).
    """
    want = _edge_sides(mesh, labels)
    seen = {}
    mesh_edges = {tuple(e) for e in mesh.edges.tolist()}
    for b in boundaries:
        loop = b.loop.tolist()
        if simple:
            assert len(set(loop)) == len(loop), "a loop passes a vertex twice"
        pairs = list(zip(loop, loop[1:] + loop[:1]))
        for i, (u, v) in enumerate(pairs):
            key = (min(u, v), max(u, v))
            if i == len(pairs) - 1 and not b.closed:
                continue  # the chord of an open chain
            assert key in mesh_edges
            assert b.parts in want.get(key, set()), (b.parts, key)
            seen[(key, b.parts)] = seen.get((key, b.parts), 0) + 1
        centre, perimeter = loop_centre(mesh.vertices, b.loop)
        np.testing.assert_allclose(b.centre, centre)
        assert b.perimeter == pytest.approx(perimeter)
        assert b.kind == ("open" if b.parts[1] == -1 else "segment")
    expected = {(key, pq) for key, s in want.items() for pq in s}
    assert set(seen) == expected
    assert all(n == 1 for n in seen.values())


def _torus(R=1.0, r=0.3, n=48, m=16) -> Mesh:
    u = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = np.linspace(0, 2 * np.pi, m, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    verts = np.stack([(R + r * np.cos(vv)) * np.cos(uu), (R + r * np.cos(vv)) * np.sin(uu),
                      r * np.sin(vv)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = i * m + j
    b = ((i + 1) % n) * m + j
    c = ((i + 1) % n) * m + (j + 1) % m
    d = i * m + (j + 1) % m
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return Mesh(verts, faces)


def _grid(n=6) -> Mesh:
    x, y = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    verts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = i * (n + 1) + j
    b = (i + 1) * (n + 1) + j
    c = (i + 1) * (n + 1) + j + 1
    d = i * (n + 1) + j + 1
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return Mesh(verts, faces)


def _ring_y(mesh: Mesh, y: float) -> float:
    """The height of the ring of vertices nearest ``y`` (a cut there follows the ring)."""
    ys = np.unique(np.round(mesh.vertices[:, 1], 9))
    return float(ys[np.argmin(np.abs(ys - y))])


def test_cylinder_cut_in_two_gives_one_ring(cylinder):
    y0 = _ring_y(cylinder, 0.0)
    labels = (cylinder.face_centroids[:, 1] > y0).astype(np.int64)
    bounds = find_boundaries(cylinder, labels)
    _check(cylinder, labels, bounds)
    (b,) = bounds
    assert b.kind == "segment" and b.parts == (0, 1) and b.closed
    np.testing.assert_allclose(b.centre, [0, y0, 0], atol=1e-9)
    assert b.perimeter == pytest.approx(2 * np.pi * 0.2, rel=0.02)
    assert len(b.loop) == 32
    # ordered around: consecutive vertices are mesh edges, the part on the left
    np.testing.assert_allclose(cylinder.vertices[b.loop, 1], y0)
    ang = np.unwrap(np.arctan2(cylinder.vertices[b.loop, 2], cylinder.vertices[b.loop, 0]))
    assert abs(abs(ang[-1] - ang[0]) - 2 * np.pi * 31 / 32) < 1e-6  # once around, in order


def test_torus_cut_in_two_gives_two_loops_between_the_same_parts():
    torus = _torus()
    labels = (torus.face_centroids[:, 0] > 0).astype(np.int64)
    bounds = find_boundaries(torus, labels)
    _check(torus, labels, bounds)
    assert [b.parts for b in bounds] == [(0, 1), (0, 1)]
    ys = sorted(float(b.centre[1]) for b in bounds)
    assert ys == pytest.approx([-1.0, 1.0], abs=0.05)


def test_three_parts_meeting_give_open_chains_between_triple_points():
    """A sphere cut into three sectors: each pair shares one chain from pole to pole."""
    sphere = shapes.cylinder(0.0001, 0.5, sections=24)  # two hemispherical caps: a sphere
    c = sphere.face_centroids
    ang = np.mod(np.arctan2(c[:, 2], c[:, 0]), 2 * np.pi)
    labels = np.minimum((ang / (2 * np.pi / 3)).astype(np.int64), 2)
    bounds = find_boundaries(sphere, labels)
    _check(sphere, labels, bounds)
    assert sorted(b.parts for b in bounds) == [(0, 1), (0, 2), (1, 2)]
    touching = {}
    for f, lab in zip(sphere.faces.tolist(), labels.tolist()):
        for v in f:
            touching.setdefault(v, set()).add(lab)
    triple = {v for v, s in touching.items() if len(s) == 3}
    for b in bounds:
        assert not b.closed
        assert int(b.loop[0]) in triple and int(b.loop[-1]) in triple
        # closed by its chord (pole to pole) the cut lies inside the sphere
        assert np.linalg.norm(b.centre) < 0.5


def test_holes_are_open_end_boundaries():
    tube = shapes.cylinder(2.0, 0.2, caps="flat")
    poles = np.flatnonzero(np.abs(np.abs(tube.vertices[:, 1]) - 1.0) < 1e-9)
    poles = [p for p in poles if np.linalg.norm(tube.vertices[p, [0, 2]]) < 1e-9]
    keep = ~np.isin(tube.faces, poles).any(axis=1)
    open_tube = Mesh(tube.vertices, tube.faces[keep])
    one = np.zeros(open_tube.n_faces, np.int64)
    bounds = find_boundaries(open_tube, one)
    _check(open_tube, one, bounds)
    assert [b.kind for b in bounds] == ["open", "open"]
    assert all(b.parts == (0, -1) for b in bounds)
    for b in bounds:
        assert b.perimeter == pytest.approx(2 * np.pi * 0.2, rel=0.02)
        assert abs(abs(b.centre[1]) - 1.0) < 1e-6
    # two parts along the axis: a ring between them and one hole each
    two = (open_tube.face_centroids[:, 1] > _ring_y(open_tube, 0.0)).astype(np.int64)
    bounds = find_boundaries(open_tube, two)
    _check(open_tube, two, bounds)
    assert [b.parts for b in bounds] == [(0, 1), (0, -1), (1, -1)]
    # a hole shared by two parts splits into one chain per part
    side = (open_tube.face_centroids[:, 0] > 0).astype(np.int64)
    bounds = find_boundaries(open_tube, side)
    _check(open_tube, side, bounds)
    assert sorted(b.parts for b in bounds if b.kind == "open") == [(0, -1)] * 2 + [(1, -1)] * 2


def test_non_manifold_corners_chessboard():
    """Parts that touch only at a vertex: each cycle stays in its own wedge."""
    grid = _grid(6)
    c = grid.face_centroids
    labels = ((np.floor(c[:, 0] / 2) + np.floor(c[:, 1] / 2)) % 2).astype(np.int64)
    bounds = find_boundaries(grid, labels)
    _check(grid, labels, bounds)
    # three labels, with corners where three or four parts meet
    labels3 = ((np.floor(c[:, 0] / 2) + 2 * np.floor(c[:, 1] / 3)) % 3).astype(np.int64)
    _check(grid, labels3, find_boundaries(grid, labels3))


@pytest.mark.parametrize("n_parts", [2, 5, 15])
def test_every_boundary_edge_covered_once_on_random_parts(t_shape, n_parts):
    rng = np.random.default_rng(n_parts)
    seeds = t_shape.face_centroids[rng.choice(t_shape.n_faces, n_parts, replace=False)]
    d = np.linalg.norm(t_shape.face_centroids[:, None] - seeds[None], axis=2)
    labels = np.argmin(d, axis=1)
    bounds = find_boundaries(t_shape, labels)
    _check(t_shape, labels, bounds)
    # random noise: many small islands and corners
    noisy = labels.copy()
    flip = rng.random(len(noisy)) < 0.05
    noisy[flip] = rng.integers(0, n_parts, flip.sum())
    _check(t_shape, noisy, find_boundaries(t_shape, noisy), simple=False)


def test_one_part_on_a_closed_mesh_has_no_boundary(cylinder):
    assert find_boundaries(cylinder, np.zeros(cylinder.n_faces, np.int64)) == ()


def test_input_validation(cylinder):
    with pytest.raises(ValueError, match="face_labels must have shape"):
        find_boundaries(cylinder, np.zeros(3, np.int64))
    with pytest.raises(ValueError, match=">= 0"):
        find_boundaries(cylinder, -np.ones(cylinder.n_faces, np.int64))
    with pytest.raises(ValueError, match="integers"):
        find_boundaries(cylinder, np.full(cylinder.n_faces, 0.5))
    with pytest.raises(TypeError, match="mesh"):
        find_boundaries(cylinder.faces, np.zeros(cylinder.n_faces, np.int64))
