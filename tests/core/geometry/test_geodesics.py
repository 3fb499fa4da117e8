"""Part meshes and geodesic distances: known answers on a cylinder, and the kept copies."""

import gc
import weakref

import numpy as np
import pytest

from skeletor_core.geometry.geodesics import geodesic_distance, part_mesh
from tests.shapes import cylinder


class Owner:
    """Stands for a segmentation: anything that takes a weak reference."""


@pytest.fixture(scope="module")
def mesh():
    return cylinder(length=2.0, radius=0.2, caps="flat")


def test_distance_along_a_cylinder(mesh):
    pm = part_mesh(mesh, np.arange(mesh.n_faces))
    low = np.flatnonzero(pm.positions[:, 1] < pm.positions[:, 1].min() + 1e-9)
    d = geodesic_distance(pm, low)
    top = pm.positions[:, 1] > pm.positions[:, 1].max() - 1e-9
    # no shorter than the straight line up the side, no longer than up it and across a cap
    assert np.all(d[top] >= 2.0 - 1e-9)
    assert np.all(d[top] <= 2.0 + 0.2 + 1e-9)
    assert np.all(d[low] == 0.0)


def test_a_part_is_made_once_per_owner_and_kept_read_only(mesh):
    faces = np.arange(0, mesh.n_faces, 2)
    a, b = Owner(), Owner()
    pm = part_mesh(mesh, faces, owner=a)
    assert part_mesh(mesh, faces.copy(), owner=a) is pm
    assert part_mesh(mesh, faces, owner=b) is not pm
    assert part_mesh(mesh, faces[::-1], owner=a) is not pm  # another local numbering
    fresh = part_mesh(mesh, faces)
    for name in ("faces", "vertices", "local_faces", "positions", "face_adjacency",
                 "adjacency_edge", "areas"):
        assert np.array_equal(getattr(pm, name), getattr(fresh, name))
        assert not getattr(pm, name).flags.writeable
    assert (pm.graph != fresh.graph).nnz == 0
    faces[0] = 1  # the caller's array is not the part's
    assert pm.faces[0] == 0


def test_kept_parts_do_not_keep_their_owner(mesh):
    owner = Owner()
    pm = part_mesh(mesh, np.arange(10), owner=owner)
    gone = weakref.ref(owner)
    del owner
    gc.collect()
    assert gone() is None
    assert len(pm.faces) == 10


def test_repeated_distances_are_equal_copies(mesh):
    pm = part_mesh(mesh, np.arange(mesh.n_faces), owner=Owner())
    d1 = geodesic_distance(pm, [3, 0, 3])
    d2 = geodesic_distance(pm, [0, 3])
    assert d1 is not d2 and np.array_equal(d1, d2)
    d1[:] = -1.0  # the caller may write into its copy
    assert np.array_equal(geodesic_distance(pm, [0, 3]), d2)


def test_level_sets_of_a_field_finite_nowhere_are_empty(mesh):
    """No finite vertex, no band node: an empty diagram, not a casting error (the
    centroids of no pieces are float64 like any others)."""
    from skeletor_core.skeleton.levelsets import level_sets

    pm = part_mesh(mesh, np.arange(mesh.n_faces))
    ls = level_sets(pm, np.full(len(pm.positions), np.inf), 4)
    assert ls.n_pieces == 0
    assert ls.centroid.shape == (0, 3) and ls.centroid.dtype == np.float64
    assert np.all(ls.vertex_piece == -1)


def test_level_sets_skip_what_is_not_finite_as_if_cut_off(mesh):
    """A field infinite above a height: the diagram of its finite faces, piece for piece,
    is the one of the part cut there (the faces with an infinite corner drop out)."""
    from skeletor_core.skeleton.levelsets import level_sets

    whole = part_mesh(mesh, np.arange(mesh.n_faces))
    height = whole.positions[:, 1] - whole.positions[:, 1].min()
    field = np.where(height <= 1.3, height, np.inf)
    kept = np.flatnonzero(np.isfinite(field[whole.local_faces]).all(axis=1))
    cut = part_mesh(mesh, whole.faces[kept])
    a = level_sets(whole, field, 6, fmax=1.3)
    b = level_sets(cut, field[whole.local(cut.vertices)], 6, fmax=1.3)
    assert a.n_pieces == b.n_pieces >= 6
    np.testing.assert_array_equal(a.band, b.band)
    np.testing.assert_array_equal(a.centroid, b.centroid)
    np.testing.assert_array_equal(a.weight, b.weight)
    np.testing.assert_array_equal(a.vertex_piece[whole.local(cut.vertices)], b.vertex_piece)
    assert np.all(a.vertex_piece[~np.isfinite(field)] == -1)
    assert (a.graph != b.graph).nnz == 0
