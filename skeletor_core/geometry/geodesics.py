"""Geodesic distances over a mesh or a part of it, on the edge graph.

A :class:`PartMesh` is built once per part (local numbering, face adjacency,
the length-weighted edge graph) and answers many distance queries: the
level-set diagrams of the skeleton stage (6.2.2) and the blend zones of the
skinning (6.2.4) both measure geodesic distance from a boundary loop this way
(multi-source Dijkstra, as the thesis does on the mesh's edges).

Both stages ask for the same parts of a segmentation and the same loops, so
:func:`part_mesh` keeps the part meshes of an owner (the segmentation) and
each part keeps the distances it has answered.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .arrays import sorted_unique

__all__ = ["PartMesh", "edge_graph", "geodesic_distance", "part_mesh", "symmetric_graph"]


def edge_graph(vertices: np.ndarray, faces: np.ndarray, n_vertices: int) -> csr_matrix:
    """Symmetric sparse graph of the faces' edges, weighted by edge length.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
        Faces over ``0..n_vertices-1``.
    n_vertices : int

    Returns
    -------
    (n_vertices, n_vertices) csr_matrix
    """
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    a, b = e[:, 0], e[:, 1]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    n = np.int64(n_vertices)
    key = sorted_unique(lo * n + hi)  # 1-D keys: much faster than axis=0
    lo, hi = key // n, key % n
    keep = lo != hi
    lo, hi = lo[keep], hi[keep]
    w = np.linalg.norm(np.take(vertices, lo, axis=0) - np.take(vertices, hi, axis=0), axis=1)
    # a zero-length edge would read as "no edge" in a sparse matrix
    w = np.maximum(w, 1e-12 * max(float(w.max()) if len(w) else 1.0, 1e-300))
    return symmetric_graph(lo, hi, w, n_vertices)


def symmetric_graph(a: np.ndarray, b: np.ndarray, weights: np.ndarray, n: int) -> csr_matrix:
    """The (n, n) graph with ``weights`` on both directions of each pair ``(a, b)``.

    The pairs are distinct, with ``a != b``.  Built directly in the order
    ``coo_matrix(...).tocsr()`` gives (by row, then column; int32 indices),
    without its sort and duplicate sum.
    """
    n64 = np.int64(n)
    both = np.concatenate([a * n64 + b, b * n64 + a])
    order = np.argsort(both)
    both = both[order]
    row_start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(both // n64, minlength=n), out=row_start[1:])
    return csr_matrix((np.concatenate([weights, weights])[order],
                       (both % n64).astype(np.int32), row_start), shape=(n, n))


@dataclass(frozen=True, eq=False)
class PartMesh:
    """One part of a mesh with local vertex numbering.

    Attributes
    ----------
    faces : (F,) int64
        Global face indices of the part.
    vertices : (n,) int64
        Global vertex indices (sorted) used by those faces.
    local_faces : (F, 3) int64
        The faces over ``0..n-1``.
    positions : (n, 3) float64
    face_adjacency : (A, 2) int64
        Pairs of local face indices sharing an edge (each pair once).
    adjacency_edge : (A, 2) int64
        The shared edge of each pair, as local vertex indices.
    graph : csr_matrix
        The edge graph over local vertices, weighted by length; symmetric
        (:func:`edge_graph`).
    areas : (F,) float64
    """

    faces: np.ndarray
    vertices: np.ndarray
    local_faces: np.ndarray
    positions: np.ndarray
    face_adjacency: np.ndarray
    adjacency_edge: np.ndarray
    graph: object
    areas: np.ndarray

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    @cached_property
    def corners(self) -> np.ndarray:
        """(F, 3, 3) float64: the positions of each face's corners (read-only)."""
        out = np.take(self.positions, self.local_faces, axis=0)
        out.setflags(write=False)
        return out

    @cached_property
    def _distances(self) -> dict:
        """The distances :func:`geodesic_distance` has answered, by their sources."""
        return {}

    def local(self, global_vertices) -> np.ndarray:
        """Local indices of global vertices (-1 where not in the part)."""
        g = np.asarray(global_vertices, dtype=np.int64)
        pos = np.searchsorted(self.vertices, g)
        pos = np.clip(pos, 0, len(self.vertices) - 1)
        ok = self.vertices[pos] == g
        return np.where(ok, pos, -1)


#: distances kept per part mesh (its boundary loops and tips)
_KEPT_DISTANCES = 32
_KEPT_PARTS = weakref.WeakKeyDictionary()


def part_mesh(mesh, faces: np.ndarray, owner=None) -> PartMesh:
    """The :class:`PartMesh` of the given global faces of ``mesh`` (in that order).

    With ``owner`` (any object that takes a weak reference, e.g. the
    segmentation the faces are a part of), the part mesh is made once per
    mesh, faces and owner, and kept (read-only) as long as the owner lives.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if owner is None:
        return _part_mesh(mesh, faces)
    kept = _KEPT_PARTS.setdefault(owner, {})
    key = (id(mesh), faces.tobytes())
    entry = kept.get(key)
    if entry is None or entry[0]() is not mesh:
        entry = kept[key] = (weakref.ref(mesh), _part_mesh(mesh, faces))
    return entry[1]


def _part_mesh(mesh, faces: np.ndarray) -> PartMesh:
    """Build the :class:`PartMesh` of the given global faces of ``mesh``."""
    # rows gathered with np.take: several times faster than fancy indexing of 2-D arrays
    fv = np.take(mesh.faces, faces, axis=0)
    # the part's vertices (sorted) and local numbers through a table over the mesh's
    # vertices: linear, where a sort and a search of the corners are not
    used = np.zeros(mesh.n_vertices, dtype=bool)
    used[fv] = True
    verts = np.flatnonzero(used)
    to_local = np.zeros(mesh.n_vertices, dtype=np.int64)
    to_local[verts] = np.arange(len(verts))
    local_faces = np.take(to_local, fv)
    pos = np.take(mesh.vertices, verts, axis=0)
    # face adjacency inside the part, from the mesh's global neighbours
    glob_to_local = np.full(mesh.n_faces, -1, dtype=np.int64)
    glob_to_local[faces] = np.arange(len(faces))
    nb = np.take(mesh.face_neighbors, faces, axis=0)  # (F, 3), across edge k = (v_k, v_k+1)
    nb_local = np.where(nb >= 0, glob_to_local[np.maximum(nb, 0)], -1)
    rows = np.repeat(np.arange(len(faces)), 3)
    cols = nb_local.ravel()
    kk = np.tile(np.arange(3), len(faces))
    keep = (cols >= 0) & (rows < cols)
    rows, cols, kk = rows[keep], cols[keep], kk[keep]
    ea = local_faces[rows, kk]
    eb = local_faces[rows, (kk + 1) % 3]
    out = PartMesh(
        faces=faces.copy(), vertices=verts, local_faces=local_faces, positions=pos,
        face_adjacency=np.stack([rows, cols], axis=1),
        adjacency_edge=np.stack([ea, eb], axis=1),
        graph=edge_graph(pos, local_faces, len(verts)),
        areas=np.asarray(mesh.face_areas)[faces],
    )
    for a in (out.faces, out.vertices, out.local_faces, out.positions, out.face_adjacency,
              out.adjacency_edge, out.areas, out.graph.data, out.graph.indices,
              out.graph.indptr):
        a.setflags(write=False)
    return out


def geodesic_distance(part: PartMesh, sources) -> np.ndarray:
    """Multi-source Dijkstra distance over the part's edge graph.

    Parameters
    ----------
    sources : (S,) int64
        Local vertex indices (a boundary loop, or one vertex).

    Returns
    -------
    (n,) float64
        ``inf`` for vertices not connected to any source inside the part.  A
        new array; the part keeps its own copy for the next query of the same
        sources.
    """
    src = np.unique(np.asarray(sources, dtype=np.int64))
    src = src[src >= 0]
    if len(src) == 0:
        return np.full(len(part.vertices), np.inf)
    kept = part._distances
    key = src.tobytes()
    d = kept.get(key)
    if d is None:
        if len(kept) >= _KEPT_DISTANCES:
            kept.pop(next(iter(kept)))
        # the edge graph holds both directions of every edge: searched as directed, it
        # gives the same distances without scipy's transposed copy of it
        d = kept[key] = dijkstra(part.graph, directed=True, indices=src, min_only=True)
    return d.copy()
