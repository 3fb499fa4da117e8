"""A mesh of several pieces is the union of their solids (geometry/surface.py)."""

from __future__ import annotations

import numpy as np
import trimesh

from skeletor_core.geometry.surface import (depth, piece_crossings, points_inside,
                                            section_radii, skin_hits, skin_vertices,
                                            surface_hits)
from skeletor_core.types import Mesh
from tests.shapes import _pieces


def _box_with_sunk_rod():
    """A 1 x 1 x 1 box (centred at 0) and a closed rod (radius 0.1) along x from
    x = 0 to 1.5, half of it inside the box: two pieces, no shared vertex."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    rod = trimesh.creation.cylinder(radius=0.1, segment=[(0.0, 0.0, 0.0), (1.5, 0.0, 0.0)],
                                    sections=32)
    return _pieces([Mesh(np.asarray(m.vertices, float), np.asarray(m.faces)) for m in (box, rod)])


def test_crossings_are_counted_per_piece_and_hits_at_one_place_once():
    # ray 0: piece 2 at 0.5 and through an edge at 0.9 (two faces, 1e-12 apart), piece 0
    # at 0.2 and 0.3; ray 3: piece 1 once.  Given out of order.
    ray = [0, 3, 0, 0, 0, 0]
    piece = [2, 1, 0, 2, 2, 0]
    distance = [0.9, 0.4, 0.3, 0.5, 0.9 + 1e-12, 0.2]
    got = piece_crossings(ray, piece, distance, 1e-9)
    assert got.ray.tolist() == [0, 0, 3] and got.piece.tolist() == [0, 2, 1]
    assert got.count.tolist() == [2, 2, 1] and got.odd.tolist() == [False, False, True]
    assert np.allclose(got.distance, [0.2, 0.3, 0.5, 0.9, 0.4])
    # without distances every hit is a crossing: the edge's two faces make piece 2 odd
    got = piece_crossings(ray, piece)
    assert got.count.tolist() == [2, 3, 1] and len(got.distance) == 0
    empty = piece_crossings([], [], [], 1e-9)
    assert len(empty.ray) == len(empty.count) == len(empty.distance) == 0


def test_a_point_inside_two_overlapping_pieces_is_inside():
    mesh = _box_with_sunk_rod()
    assert mesh.n_components == 2
    # in both (crossings of the two add up to an even count), in one, in none
    pts = np.array([[0.3, 0.0, 0.0], [0.3, 0.3, 0.3], [1.2, 0.0, 0.0], [1.2, 0.3, 0.0]])
    assert points_inside(mesh, pts).tolist() == [True, True, True, False]


def test_the_surface_of_a_piece_inside_another_is_no_skin():
    mesh = _box_with_sunk_rod()
    skin = skin_vertices(mesh)
    inner = mesh.vertices[~skin]
    # the rod's vertices inside the box, and only those
    assert len(inner) and np.all(inner[:, 0] < 0.5)
    assert np.all(skin[(mesh.vertices[:, 0] > 0.5)])
    # depth is the distance to the skin: beside the rod inside the box it is the box's
    p = np.array([[0.2, 0.0, 0.15]])
    corners = mesh.vertices[:8]  # the box's
    assert np.isclose(depth(mesh, p)[0], np.linalg.norm(corners - p, axis=1).min())
    ray, dist, face = surface_hits(mesh, np.array([[0.2, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]))
    keep = skin_hits(mesh, ray, dist, face)
    assert np.allclose(dist[keep], [0.5])  # the rod's surface at 0.1 is inside the box


def test_a_section_inside_two_pieces_is_the_solids():
    mesh = _box_with_sunk_rod()
    # across the rod inside the box: the box's section, not the rod's
    r_in = section_radii(mesh, np.array([[0.25, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))[0]
    r_out = section_radii(mesh, np.array([[1.2, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))[0]
    assert r_in > 0.45 and abs(r_out - 0.1) < 0.01


def test_a_section_reads_the_skin_past_an_eye_or_a_cuff():
    """A round tube (r 0.2) with a small sphere inside (an eye), closed and with its
    ends cut open (as the RigNet meshes are), and a closed tube with a ring sunk into
    it (a cuff, major radius 0.19, tube 0.03): the section reads the tube's skin,
    past the eye; round the cuff, the solid's (the tube or the ring's outer side),
    never the ring's inner side inside the tube (review26, shells.py)."""
    tube = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=64)
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    up = np.abs(tube.face_normals[:, 1]) < 0.9
    open_tube = trimesh.Trimesh(tube.vertices, tube.faces[up], process=False)
    eye = trimesh.creation.icosphere(3, 0.05)
    eye.apply_translation([0.12, 0.0, 0.0])
    ring = trimesh.creation.torus(0.19, 0.03)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))

    def mesh(*ms):
        return _pieces([Mesh(np.asarray(m.vertices, float), np.asarray(m.faces)) for m in ms])

    pts = np.array([[0.0, y, 0.0] for y in np.linspace(-0.03, 0.03, 7)])
    along = np.tile([0.0, 1.0, 0.0], (7, 1))
    for outer in (tube, open_tube):
        r = section_radii(mesh(outer, eye), pts, along) / 0.2
        assert np.abs(r - 1.0).max() < 0.01, r
    r = section_radii(mesh(tube, ring), pts, along) / 0.2
    assert r.min() >= 0.99 and r.max() <= 1.11, r


def _heap(n: int, side: float, seed: int = 0) -> Mesh:
    """n closed icosahedra (radius 0.07-0.13) at random in a cube of the given side:
    a heap where each overlaps a few others."""
    rng = np.random.default_rng(seed)
    ico = trimesh.creation.icosahedron()
    v, f = np.asarray(ico.vertices, float), np.asarray(ico.faces)
    return _pieces([Mesh(v * 0.1 * (0.7 + 0.6 * rng.random()) + side * rng.random(3), f)
                    for _ in range(n)])


def _under_skin(mesh: Mesh) -> np.ndarray:
    """(V,) bool: the vertices strictly inside a convex piece other than their own, by
    its faces' planes (an exact test, no ray)."""
    comp = mesh.face_components
    own = np.zeros(mesh.n_vertices, dtype=np.int64)
    own[mesh.faces.ravel()] = np.repeat(comp, 3)
    out = np.zeros(mesh.n_vertices, dtype=bool)
    for c in range(mesh.n_components):
        f = comp == c
        x0, nrm = mesh.vertices[mesh.faces[f, 0]], mesh.face_normals[f]
        side = np.einsum("vk,fk->vf", mesh.vertices, nrm) - (x0 * nrm).sum(axis=1)
        out |= (side.max(axis=1) < -1e-9) & (own != c)
    return out


def _shells(n: int) -> Mesh:
    """n closed icosahedra all centred at 0, radii 0.1 to 1: nested shells (an onion),
    every box holding the vertices of all the smaller ones."""
    ico = trimesh.creation.icosahedron()
    v, f = np.asarray(ico.vertices, float), np.asarray(ico.faces)
    return _pieces([Mesh(v * (0.1 + 0.9 * i / n), f) for i in range(n)])


def _tubes(n: int, seed: int = 0) -> Mesh:
    """n closed thin tubes (radius 0.01, length 1.6) through about one point, turned
    at random: every box spans nearly the whole heap, the tubes themselves little."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    tube = trimesh.creation.cylinder(radius=0.01, height=1.6, sections=8)
    v, f = np.asarray(tube.vertices, float), np.asarray(tube.faces)
    return _pieces([Mesh(v @ Rotation.random(random_state=rng).as_matrix().T
                         + rng.uniform(-0.05, 0.05, 3), f) for _ in range(n)])


def test_the_work_on_a_heap_of_pieces_grows_with_the_heap(monkeypatch):
    """skin_vertices on a heap of overlapping closed pieces: the ray engine's work
    (every ray cast, once per hit and once more to miss: trimesh's multi-hit loop)
    grows in proportion to the heap, 4 times the pieces (at the same density) at most
    1.3 times 4 times the work (4.6 times).  Casting every vertex's rays through the
    whole mesh (before) crossed every piece on a ray's way out: 6.9 times.  So on
    nested shells, where a vertex of shell k lies inside the n - k around it and
    within the boxes of nearly all: one inside answer is enough (4.2 times), where
    testing first an arbitrary shell (the boxes' centres all tie), then every other
    box holding the vertex, through engines of up to 32 nested shells, cost 17
    times.  And on thin tubes crossing at one point, whose axis-aligned boxes hold
    nearly every vertex: each tested only where its box in its own frame holds the
    vertex (4.3 times; 11 times before).  The answers are the exact ones of the
    pieces' planes."""
    from skeletor_core.geometry import rays

    work = []
    cast = rays.NormalisedRays.intersects_id

    def counted(self, origins, directions, *args, **kwargs):
        out = cast(self, origins, directions, *args, **kwargs)
        work.append(len(origins) + len(out[0]))
        return out

    monkeypatch.setattr(rays.NormalisedRays, "intersects_id", counted)
    # many vertices under the skin, many on it / the outermost shell / a few under it
    for scene, on_skin in ((lambda n: _heap(n, 0.5 * (n / 100) ** (1 / 3)),
                            lambda skin: 0.2 < skin.mean() < 0.8),
                           (lambda n: _shells(n // 5), lambda skin: skin.sum() == 12),
                           (lambda n: _tubes(n // 2), lambda skin: 0.9 < skin.mean() < 1)):
        cost = []
        for n in (100, 400):
            mesh = scene(n)
            work.clear()
            skin = skin_vertices(mesh)
            cost.append(sum(work))
            assert np.array_equal(skin, ~_under_skin(mesh))
            assert on_skin(skin), skin.mean()
        assert cost[1] <= 1.3 * 4 * cost[0], cost


def test_the_skin_of_a_heap_is_the_same_tested_in_many_chunks(monkeypatch):
    """skin_vertices lists the vertices near closed boxes in chunks of about _PAIRS
    (a bound of memory, not of the answer): with chunks of a few vertices each, the
    heap, the onion and the thin tubes keep their exact skin (the pieces' planes)."""
    from skeletor_core.geometry import surface

    monkeypatch.setattr(surface, "_PAIRS", 16)
    for mesh in (_heap(120, 0.5 * 1.2 ** (1 / 3)), _shells(24), _tubes(60)):
        assert np.array_equal(skin_vertices(mesh), ~_under_skin(mesh))
