"""High-poly models: rig on a proxy, deliver at full resolution (issue 14).

Scans and sculpts come with 300k-2M faces; the method (chapters 4-6) needs
about a second at 20k.  Above ``params.proxy.max_faces`` faces the pipeline
runs the method on a *proxy*: a copy simplified by quadric edge collapse
(Garland & Heckbert 1997, the ``fast-simplification`` package) to that many
faces.  Every vertex of the mesh as loaded is then tied to its nearest point
on the proxy surface (a proxy face and the barycentric coordinates of that
point in it, :class:`Proxy`), and what the method computed on the proxy is
carried back through those ties:

* skin weights (:func:`carry_weights`): interpolated barycentrically, then
  cut to the heaviest ``max_influences`` and renormalised;
* the parts (:func:`carry_segmentation`): each face takes the part most of its
  vertices lie on, and the boundaries are traced again on the full mesh;
* a displacement of the proxy's vertices (:meth:`Proxy.carry`), which posing
  uses to carry the Laplacian correction (:mod:`skeletor_core.deform.proxy`).

The skeleton needs no carrying: it lives in the mesh's coordinates.  The
strokes are projected against the proxy (:func:`work_mesh`), in the app as in
``skeletor-rig``: the full mesh's ray engine costs far more to build, and the
quality at 1M faces is the same (figures: ``benchmarks/bench_highpoly.py``).
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np

from .params import Params
from .types import Mesh, Segmentation, SkinWeights

__all__ = [
    "Proxy",
    "ProxyRig",
    "carry_segmentation",
    "carry_weights",
    "make_proxy",
    "nearest_surface_points",
    "proxy_of",
    "simplify",
    "work_mesh",
]


@dataclass(frozen=True, eq=False)
class Proxy:
    """A simplified copy of a big mesh and where each full-resolution vertex sits on it.

    Attributes
    ----------
    mesh : Mesh
        The proxy the method runs on (about ``params.proxy.max_faces`` faces).
    vertex_face : (V,) int64
        For each vertex of the full mesh, the proxy face holding its nearest
        point on the proxy surface.
    vertex_bary : (V, 3) float64
        The barycentric coordinates of that point in that face (non-negative,
        summing to 1).
    n_faces : int
        Faces of the full mesh.
    """

    mesh: Mesh
    vertex_face: np.ndarray
    vertex_bary: np.ndarray
    n_faces: int

    @property
    def n_vertices(self) -> int:
        """Vertices of the full mesh."""
        return len(self.vertex_face)

    @property
    def vertex_corners(self) -> np.ndarray:
        """(V, 3) int64: the proxy vertices of each full vertex's face."""
        return self.mesh.faces[self.vertex_face]

    def carry_matrix(self, vertices=None):
        """The (K, P) sparse matrix of :meth:`carry`: ``carry(values, vertices)`` is
        ``carry_matrix(vertices) @ values``, bit for bit (three entries a row, summed in
        the same order), and made once it is the cheaper of the two per frame.

        Parameters
        ----------
        vertices : (K,) int64, optional
            Only these full vertices (all by default).

        Returns
        -------
        scipy.sparse.csr_matrix
        """
        from scipy import sparse

        face, bary = self.vertex_face, self.vertex_bary
        if vertices is not None:
            face, bary = face[vertices], bary[vertices]
        k = len(face)
        return sparse.csr_matrix((bary.ravel(), self.mesh.faces[face].ravel(),
                                  np.arange(0, 3 * k + 1, 3)), shape=(k, self.mesh.n_vertices))

    def carry(self, values, vertices=None) -> np.ndarray:
        """Values at the proxy's vertices interpolated at full-resolution vertices.

        Parameters
        ----------
        values : (P, ...) array
            One row per proxy vertex (a displacement, a scalar field).
        vertices : (K,) int64, optional
            Only these full vertices (all by default).

        Returns
        -------
        (V, ...) or (K, ...) float64
        """
        values = np.asarray(values, dtype=np.float64)
        if values.shape[0] != self.mesh.n_vertices:
            raise ValueError(f"values must have one row per proxy vertex "
                             f"({self.mesh.n_vertices}), got {values.shape[0]}")
        face, bary = self.vertex_face, self.vertex_bary
        if vertices is not None:
            face, bary = face[vertices], bary[vertices]
        corners = self.mesh.faces[face]
        bary = bary.reshape(bary.shape + (1,) * (values.ndim - 1))
        return (values[corners[:, 0]] * bary[:, 0] + values[corners[:, 1]] * bary[:, 1]
                + values[corners[:, 2]] * bary[:, 2])


@dataclass(frozen=True, eq=False)
class ProxyRig:
    """What the method computed on the proxy, kept for posing.

    Attributes
    ----------
    proxy : Proxy
    segmentation : Segmentation or None
        The parts, one label per proxy face.
    weights : SkinWeights or None
        The skin weights, one row per proxy vertex (keyed to the rig's skeleton).
    """

    proxy: Proxy
    segmentation: Segmentation | None = None
    weights: SkinWeights | None = None


# --------------------------------------------------------------------------- simplifying

#: fast-simplification keeps its mesh in the module's global state: one call at a time
_SIMPLIFY_LOCK = threading.Lock()


def simplify(mesh: Mesh, target_faces: int, flip_angle_deg: float = 10.0,
             jitter: float = 0.001) -> Mesh:
    """The mesh simplified by quadric edge collapse to about ``target_faces`` faces.

    fast-simplification (Garland & Heckbert's quadric error metric, the
    Fast-Quadric-Mesh-Simplification library).  Faces that repeat a vertex
    or another face, and unused vertices, are dropped.  Flat triangles are
    kept: on flat stretches (a subdivided low-poly model) the simplifier
    leaves slivers with a vertex on the opposite edge, and dropping them as
    the loader does would open holes in a closed surface; edge flips
    (:func:`delaunay_flips`) turn most of them into well-shaped triangles.
    On exactly flat stretches it also refuses almost every collapse (each
    would leave three vertices in a line): the vertices are first moved by
    ``jitter`` median edge lengths at most, in a fixed pattern.
    """
    import fast_simplification

    target = int(target_faces)
    if target >= mesh.n_faces:
        return mesh
    points = np.array(mesh.vertices)  # writable: the binding refuses read-only arrays
    if jitter > 0:
        e = mesh.vertices[mesh.faces[:, 0]] - mesh.vertices[mesh.faces[:, 1]]
        step = float(np.median(np.linalg.norm(e, axis=1))) * jitter
        points += np.random.default_rng(0).uniform(-step, step, points.shape)
    with _SIMPLIFY_LOCK:
        points, faces = fast_simplification.simplify(
            points, mesh.faces.astype(np.int32), target_count=target)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    repeated = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                | (faces[:, 0] == faces[:, 2]))
    faces = faces[~repeated]
    _, keep = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    faces = faces[np.sort(keep)]
    used = np.zeros(len(points), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    points, faces = np.asarray(points, dtype=np.float64)[used], remap[faces]
    if flip_angle_deg > 0:
        faces = delaunay_flips(points, faces, flip_angle_deg)
    return Mesh(points, faces, path=mesh.path)


def _cross(v, tri):
    return np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])


def _cot(v, p, a, b):
    """cot of the angle at ``p`` of the triangles ``(p, a, b)``; -inf for a degenerate one."""
    e1, e2 = v[a] - v[p], v[b] - v[p]
    cross = np.linalg.norm(np.cross(e1, e2), axis=1)
    dot = np.einsum("ij,ij->i", e1, e2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(cross > 0, dot / cross, -np.inf)


def delaunay_flips(vertices, faces, max_angle_deg: float = 10.0,
                   max_rounds: int = 100) -> np.ndarray:
    """The faces with edges flipped until the triangulation is Delaunay where it is flat.

    An edge shared by two faces is flipped to the quad's other diagonal when
    the two angles facing it sum to more than 180 degrees (Lawson's flip),
    provided that the faces meet at most ``max_angle_deg`` from flat, that
    the quad is convex (both new faces turn the way the old pair did) and
    that the new edge is not an edge already.  Each round flips a set of
    edges with no face in common, the worst first, until none is left.
    Vertices do not move.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    max_angle_deg : float
    max_rounds : int

    Returns
    -------
    (F, 3) int64
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.array(faces, dtype=np.int64)
    n = len(v)
    cos_limit = np.cos(np.radians(max_angle_deg))
    for _ in range(int(max_rounds)):
        nb = Mesh(v, f).face_neighbors
        i = np.repeat(np.arange(len(f)), 3)
        k = np.tile(np.arange(3), len(f))
        j = nb.ravel()
        keep = j > i
        i, k, j = i[keep], k[keep], j[keep]
        a, b, c = f[i, k], f[i, (k + 1) % 3], f[i, (k + 2) % 3]
        # the face across runs the edge b -> a, and its third vertex d follows a
        fj = f[j]
        rows = np.arange(len(j))
        at_b = np.argmax(fj == b[:, None], axis=1)
        d = fj[rows, (at_b + 2) % 3]
        ok = (fj[rows, at_b] == b) & (fj[rows, (at_b + 1) % 3] == a) & (d != c)
        i, j, a, b, c, d = i[ok], j[ok], a[ok], b[ok], c[ok], d[ok]
        score = _cot(v, c, a, b) + _cot(v, d, b, a)     # < 0: the angles sum past 180
        n_i, n_j = _cross(v, f[i]), _cross(v, f[j])
        len_i, len_j = np.linalg.norm(n_i, axis=1), np.linalg.norm(n_j, axis=1)
        # a cap (no area) has no normal of its own: it is flat with its neighbour
        flat = ((np.einsum("ij,ij->i", n_i, n_j) >= cos_limit * len_i * len_j)
                | (len_i == 0) | (len_j == 0))
        sel = np.flatnonzero((score < -1e-9) & flat)
        if len(sel) == 0:
            break
        i, j, a, b, c, d, score = i[sel], j[sel], a[sel], b[sel], c[sel], d[sel], score[sel]
        ref = n_i[sel] + n_j[sel]
        new1, new2 = np.stack([c, a, d], 1), np.stack([d, b, c], 1)
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        cd = np.minimum(c, d) * n + np.maximum(c, d)
        good = ((np.einsum("ij,ij->i", _cross(v, new1), ref) > 0)
                & (np.einsum("ij,ij->i", _cross(v, new2), ref) > 0)
                & ~np.isin(cd, edges[:, 0] * n + edges[:, 1]))
        sel = np.flatnonzero(good)
        if len(sel) == 0:
            break
        # worst first; a face takes part in one flip per round, a new edge is made once
        sel = sel[np.argsort(score[sel], kind="stable")]
        used = np.zeros(len(f), dtype=bool)
        made = set()
        take = []
        for s in sel.tolist():
            if used[i[s]] or used[j[s]] or cd[s] in made:
                continue
            used[i[s]] = used[j[s]] = True
            made.add(int(cd[s]))
            take.append(s)
        take = np.asarray(take, dtype=np.int64)
        f[i[take]] = new1[take]
        f[j[take]] = new2[take]
    return f


# --------------------------------------------------------------------------- ties


def _closest_on_triangles(p, a, ab, ac, d_ab, d_ac, d_abac):
    """Barycentric coordinates and squared distance of the closest point of each triangle.

    Ericson, *Real-Time Collision Detection* (2005), 5.1.5, vectorised: the
    Voronoi region of ``p`` (a vertex, an edge or the inside) gives the
    closest point.  Triangles are ``a + s ab + t ac`` with the dot products
    ``d_ab = ab.ab``, ``d_ac = ac.ac`` and ``d_abac = ab.ac`` given.

    Returns
    -------
    bary : (N, 3) float64
    dist2 : (N,) float64
    """
    ap = p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    d3, d4 = d1 - d_ab, d2 - d_abac          # ab.(p - b), ac.(p - b)
    d5, d6 = d1 - d_abac, d2 - d_ac          # ab.(p - c), ac.(p - c)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)   # weight of b
        w = np.where(denom != 0, vc / denom, 0.0)   # weight of c
        # the edges, then the vertices (Ericson's order, reversed: later wins)
        e_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v = np.where(e_bc, 1 - t_bc, v)
        w = np.where(e_bc, t_bc, w)
        e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t_ac = d2 / (d2 - d6)
        v = np.where(e_ac, 0.0, v)
        w = np.where(e_ac, t_ac, w)
        in_c = (d6 >= 0) & (d5 <= d6)
        v = np.where(in_c, 0.0, v)
        w = np.where(in_c, 1.0, w)
        e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t_ab = d1 / (d1 - d3)
        v = np.where(e_ab, t_ab, v)
        w = np.where(e_ab, 0.0, w)
        in_b = (d3 >= 0) & (d4 <= d3)
        v = np.where(in_b, 1.0, v)
        w = np.where(in_b, 0.0, w)
        in_a = (d1 <= 0) & (d2 <= 0)
        v = np.where(in_a, 0.0, v)
        w = np.where(in_a, 0.0, w)
    bad = ~(np.isfinite(v) & np.isfinite(w))   # a degenerate triangle: its first vertex
    v[bad] = 0.0
    w[bad] = 0.0
    diff = ap - v[:, None] * ab - w[:, None] * ac
    return np.stack([1.0 - v - w, v, w], axis=1), np.einsum("ij,ij->i", diff, diff)


def nearest_surface_points(mesh: Mesh, points, candidates: int = 4,
                           chunk: int = 131072) -> tuple[np.ndarray, np.ndarray]:
    """The nearest point of the surface to each point: its face and barycentric coordinates.

    The faces searched for each point are the ``candidates`` whose centroids
    lie nearest to it (a k-d tree of the centroids); among them the exact
    nearest point is taken.  On a proxy of the same surface the true nearest
    face is almost always among the first few.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
    candidates : int
        Faces tried per point, >= 1.
    chunk : int
        Points handled at once (bounds the memory to about ``chunk * candidates``
        triangles).

    Returns
    -------
    face : (N,) int64
    bary : (N, 3) float64
        Non-negative, rows summing to 1.
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    k = max(1, min(int(candidates), mesh.n_faces))
    tri = mesh.vertices[mesh.faces]
    a = tri[:, 0]
    ab, ac = tri[:, 1] - a, tri[:, 2] - a
    d_ab = np.einsum("ij,ij->i", ab, ab)
    d_ac = np.einsum("ij,ij->i", ac, ac)
    d_abac = np.einsum("ij,ij->i", ab, ac)
    tree = cKDTree(mesh.face_centroids)
    face = np.empty(len(points), dtype=np.int64)
    bary = np.empty((len(points), 3))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        _, cand = tree.query(p, k=k, workers=-1)
        cand = np.asarray(cand, dtype=np.int64).reshape(len(p), k)
        c = cand.ravel()
        b, d2 = _closest_on_triangles(np.repeat(p, k, axis=0), a[c], ab[c], ac[c],
                                      d_ab[c], d_ac[c], d_abac[c])
        best = np.argmin(d2.reshape(len(p), k), axis=1)
        pick = np.arange(len(p)) * k + best
        face[s:s + chunk] = c[pick]
        bary[s:s + chunk] = b[pick]
    np.clip(bary, 0.0, 1.0, out=bary)
    bary /= bary.sum(axis=1, keepdims=True)
    return face, bary


def make_proxy(mesh: Mesh, params: Params | None = None) -> Proxy | None:
    """The proxy of ``mesh``, or None when it has at most ``params.proxy.max_faces`` faces."""
    p = (params or Params()).proxy
    if mesh.n_faces <= p.max_faces:
        return None
    small = simplify(mesh, p.max_faces, p.flip_angle_deg, p.jitter)
    face, bary = nearest_surface_points(small, mesh.vertices, p.candidates)
    for arr in (face, bary):
        arr.setflags(write=False)
    return Proxy(mesh=small, vertex_face=face, vertex_bary=bary, n_faces=mesh.n_faces)


_PROXIES: weakref.WeakKeyDictionary[Mesh, dict] = weakref.WeakKeyDictionary()
_PROXIES_LOCK = threading.Lock()


def proxy_of(mesh: Mesh, params: Params | None = None) -> Proxy | None:
    """:func:`make_proxy` once per mesh and ``params.proxy`` (kept while the mesh lives).

    The app's session, its build thread and :func:`skeletor_core.pipeline.rig`
    all ask for the proxy of the same mesh: it is simplified once, and the
    strokes are projected on the very proxy the rig is built on.
    """
    p = (params or Params()).proxy
    with _PROXIES_LOCK:
        per_mesh = _PROXIES.setdefault(mesh, {})
        entry = per_mesh.setdefault(p, [threading.Lock(), None, False])
    with entry[0]:           # one thread simplifies; the others wait for its proxy
        if not entry[2]:
            entry[1] = make_proxy(mesh, params)
            entry[2] = True
        return entry[1]


def work_mesh(mesh: Mesh, params: Params | None = None) -> Mesh:
    """The mesh the method runs on: the proxy of a big mesh, else the mesh itself."""
    proxy = proxy_of(mesh, params)
    return mesh if proxy is None else proxy.mesh


# --------------------------------------------------------------------------- carrying


def carry_weights(proxy: Proxy, weights: SkinWeights, max_influences: int = 4) -> SkinWeights:
    """Skin weights of the proxy's vertices carried to every full-resolution vertex.

    Each vertex blends the weights of its face's three proxy vertices by its
    barycentric coordinates (up to 12 influences), keeps the heaviest
    ``max_influences`` and renormalises them to sum to 1.  The vertex's
    ``nearest`` joint is that of the nearest of the three proxy vertices.

    Parameters
    ----------
    proxy : Proxy
    weights : SkinWeights
        One row per proxy vertex.
    max_influences : int
        1 to 4.

    Returns
    -------
    SkinWeights
        One row per full-resolution vertex.
    """
    from scipy import sparse

    if len(weights.joints) != proxy.mesh.n_vertices:
        raise ValueError(f"weights must have one row per proxy vertex "
                         f"({proxy.mesh.n_vertices}), got {len(weights.joints)}")
    if not 1 <= int(max_influences) <= 4:
        raise ValueError(f"max_influences must be in 1..4, got {max_influences}")
    n, n_proxy = proxy.n_vertices, proxy.mesh.n_vertices
    n_joints = int(weights.joints.max()) + 1 if weights.joints.size else 1
    corners = proxy.vertex_corners
    # (V x P) barycentric rows times (P x J) weights: duplicate joints are summed
    B = sparse.csr_matrix((proxy.vertex_bary.ravel(), corners.ravel(),
                           np.arange(0, 3 * n + 1, 3)), shape=(n, n_proxy))
    rows = np.repeat(np.arange(n_proxy), weights.joints.shape[1])
    Wp = sparse.csr_matrix((weights.weights.ravel(), (rows, weights.joints.ravel())),
                           shape=(n_proxy, n_joints))
    W = (B @ Wp).tocsr()
    W.eliminate_zeros()
    W.sort_indices()
    counts = np.diff(W.indptr)
    width = max(int(counts.max()) if n else 1, 1)
    slot = np.arange(W.nnz) - np.repeat(W.indptr[:-1], counts)
    row = np.repeat(np.arange(n), counts)
    jj = np.zeros((n, width), dtype=np.int64)
    ww = np.zeros((n, width))
    jj[row, slot] = W.indices
    ww[row, slot] = W.data
    k = int(max_influences)
    if width > k:
        # the heaviest k, ties to the smaller joint (stable on the sorted joints)
        top = np.argsort(-ww, axis=1, kind="stable")[:, :k]
        jj = np.take_along_axis(jj, top, axis=1)
        ww = np.take_along_axis(ww, top, axis=1)
    out_j = np.zeros((n, 4), dtype=np.int64)
    out_w = np.zeros((n, 4))
    m = min(k, jj.shape[1])
    out_j[:, :m], out_w[:, :m] = jj[:, :m], ww[:, :m]
    out_j[out_w == 0] = 0
    out_w /= out_w.sum(axis=1, keepdims=True)
    near_corner = np.argmax(proxy.vertex_bary, axis=1)
    nearest = weights.nearest[corners[np.arange(n), near_corner]]
    return SkinWeights(out_j, out_w, nearest)


def carry_segmentation(proxy: Proxy, segmentation: Segmentation, mesh: Mesh) -> Segmentation:
    """The proxy's parts carried to every face of the full mesh.

    Each full vertex takes the part of the proxy face it is tied to; each
    face the part of most of its three vertices (of its first vertex when all
    three differ).  The boundaries are traced again on the full mesh
    (:func:`skeletor_core.segmentation.boundaries.find_boundaries`).

    Parameters
    ----------
    proxy : Proxy
    segmentation : Segmentation
        One label per proxy face.
    mesh : Mesh
        The full mesh ``proxy`` was made from.
    """
    from .segmentation.boundaries import find_boundaries

    if mesh.n_vertices != proxy.n_vertices or mesh.n_faces != proxy.n_faces:
        raise ValueError(f"mesh must be the one the proxy was made from ({proxy.n_vertices} "
                         f"vertices, {proxy.n_faces} faces), got {mesh.n_vertices} and "
                         f"{mesh.n_faces}")
    if len(segmentation.face_labels) != proxy.mesh.n_faces:
        raise ValueError(f"segmentation must label the proxy's {proxy.mesh.n_faces} faces, "
                         f"got {len(segmentation.face_labels)}")
    at_vertex = segmentation.face_labels[proxy.vertex_face]
    lab = at_vertex[mesh.faces]
    l0, l1, l2 = lab[:, 0], lab[:, 1], lab[:, 2]
    labels = np.where((l1 == l2) & (l0 != l1), l1, l0)
    return Segmentation(labels, segmentation.count, find_boundaries(mesh, labels))
