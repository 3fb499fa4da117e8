"""Geometric helpers of the skeleton stage: inside tests, moving points inside, edge graphs."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix

from ..types import Mesh

# Three fixed, generic ray directions for the parity vote (no axis-aligned
# direction, so that rays rarely graze the edges of axis-aligned meshes).
_DIRECTIONS = np.array([
    [0.5773502691896258, 0.5773502691896258, 0.5773502691896258],
    [-0.2672612419124244, 0.5345224838248488, -0.8017837257372732],
    [0.8164965809277261, -0.4082482904638631, -0.4082482904638631],
])
_DIRECTIONS = _DIRECTIONS + np.array([0.0123, -0.0217, 0.0311])
_DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)


def points_inside(mesh: Mesh, points) -> np.ndarray:
    """Which points lie inside the mesh: majority vote of ray-crossing parity.

    Each point casts three rays in fixed generic directions and counts the
    surface crossings (every layer, with the mesh's ray engine, Embree when
    available); an odd count means inside.  Two votes of three decide, which
    keeps the answer right on meshes with small holes (RigNet models) where a
    single ray may leak through a gap.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64

    Returns
    -------
    (N,) bool
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if n == 0 or mesh.n_faces == 0:
        return np.zeros(n, dtype=bool)
    tm = mesh.trimesh()
    origins = np.repeat(pts, len(_DIRECTIONS), axis=0)
    dirs = np.tile(_DIRECTIONS, (n, 1))
    tri, ray = tm.ray.intersects_id(origins, dirs, multiple_hits=True)[:2]
    counts = np.bincount(np.asarray(ray, dtype=np.int64), minlength=len(origins))
    votes = (counts % 2 == 1).reshape(n, len(_DIRECTIONS)).sum(axis=1)
    return votes >= 2


def move_inside(mesh: Mesh, points, toward=None, inside=None) -> np.ndarray:
    """Move the points that lie outside the mesh to nearby inside positions.

    A point with a ``toward`` target (for instance the bone node next to a
    tip joint, or the position before smoothing) slides along the segment to
    it, to the first of a few fractions that lies inside.  Otherwise (or if
    that fails) it is placed in the middle of the first two surface layers
    behind its nearest vertex, along the inward normal: the way 4.2.1 puts a
    sketched point inside.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
    toward : (N, 3) float64, optional
        Inside targets to slide toward (rows of NaN: none).
    inside : (N,) bool, optional
        Known inside flags of ``points`` (computed when omitted).

    Returns
    -------
    (N, 3) float64
        Points that were inside are returned unchanged.
    """
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    if inside is None:
        inside = points_inside(mesh, pts)
    todo = np.flatnonzero(~inside)
    if len(todo) == 0:
        return pts
    if toward is not None:
        tw = np.asarray(toward, dtype=np.float64).reshape(-1, 3)
        cand = todo[np.all(np.isfinite(tw[todo]), axis=1)]
        for frac in (0.1, 0.25, 0.5, 0.75, 1.0):
            if len(cand) == 0:
                break
            trial = pts[cand] + frac * (tw[cand] - pts[cand])
            ok = points_inside(mesh, trial)
            pts[cand[ok]] = trial[ok]
            inside[cand[ok]] = True
            cand = cand[~ok]
        todo = np.flatnonzero(~inside)
    if len(todo) == 0:
        return pts
    tree = _vertex_tree(mesh)
    _, vid = tree.query(pts[todo])
    nrm = mesh.vertex_normals[vid]
    eps = 1e-6 * mesh.scale
    origins = mesh.vertices[vid] - eps * nrm
    locs, ray, _ = mesh.trimesh().ray.intersects_location(origins, -nrm, multiple_hits=False)
    hit = np.full((len(todo), 3), np.nan)
    if len(ray):
        hit[np.asarray(ray)] = locs
    good = np.all(np.isfinite(hit), axis=1)
    mid = 0.5 * (mesh.vertices[vid] + hit)
    pts[todo[good]] = mid[good]
    return pts


def first_hit(mesh: Mesh, origin, direction):
    """The first surface point along a ray, in float64, or None when it misses.

    The ray engine (Embree works in float32) picks the triangle; the hit is
    then recomputed exactly on that triangle's plane, so that it moves and
    scales with the mesh to float64 precision.
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    tri, _ = mesh.trimesh().ray.intersects_id(o[None], d[None], multiple_hits=False)[:2]
    if len(tri) == 0:
        return None
    a, b, c = mesh.vertices[mesh.faces[int(tri[0])]]
    n = np.cross(b - a, c - a)
    den = n @ d
    if den == 0:
        return None
    t = (n @ (a - o)) / den
    return o + t * d


def _vertex_tree(mesh: Mesh):
    tree = mesh.__dict__.get("_skeleton_vertex_tree")
    if tree is None:
        from scipy.spatial import cKDTree

        tree = cKDTree(mesh.vertices)
        mesh.__dict__["_skeleton_vertex_tree"] = tree
    return tree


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
    lo, hi = e.min(axis=1), e.max(axis=1)
    key = np.unique(lo * np.int64(n_vertices) + hi)  # 1-D keys: much faster than axis=0
    e = np.stack([key // n_vertices, key % n_vertices], axis=1)
    e = e[e[:, 0] != e[:, 1]]
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    # a zero-length edge would read as "no edge" in a sparse matrix
    w = np.maximum(w, 1e-12 * max(float(w.max()) if len(w) else 1.0, 1e-300))
    g = coo_matrix((np.concatenate([w, w]), (np.concatenate([e[:, 0], e[:, 1]]),
                                              np.concatenate([e[:, 1], e[:, 0]]))),
                   shape=(n_vertices, n_vertices))
    return g.tocsr()


def polyline_closest(points: np.ndarray, q: np.ndarray):
    """Closest point on a polyline to ``q``.

    Parameters
    ----------
    points : (N, 3) float64, N >= 1
    q : (3,) float64

    Returns
    -------
    point : (3,) float64
    segment : int
        Index ``i`` of the segment ``points[i] -> points[i+1]`` (0 for N == 1).
    t : float
        Position along that segment, 0..1.
    distance : float
    """
    if len(points) == 1:
        return points[0].copy(), 0, 0.0, float(np.linalg.norm(points[0] - q))
    a = points[:-1]
    ab = points[1:] - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)
    c = a + t[:, None] * ab
    d = np.linalg.norm(c - q, axis=1)
    i = int(np.argmin(d))
    return c[i], i, float(t[i]), float(d[i])


def polyline_distances(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(Q,) distance of each query point to the polyline ``points`` (N, 3)."""
    q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(points) == 1:
        return np.linalg.norm(q - points[0], axis=1)
    a = points[:-1]
    ab = points[1:] - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    rel = q[:, None, :] - a[None]
    t = np.clip(np.einsum("qij,ij->qi", rel, ab) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)
    c = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(c - q[:, None, :], axis=2).min(axis=1)
