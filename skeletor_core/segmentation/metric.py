"""The static terms of the segmentation metrics (Eq. 5.4.2 and Eq. 5.4.6).

Everything here depends only on the mesh and the reference bones, not on how
the regions have grown so far, so it is computed once, vectorised, before the
region-growing loop of :mod:`.growing` starts:

* per ordered pair of neighbouring faces ``p -> q`` (``p`` inside a region,
  ``q`` the candidate): the signed curvature change ``C`` (Eq. 5.4.3), the
  normal change ``|n_p - n_q|`` and the centre distance ``|p - q|`` of
  Eq. 5.4.2;
* per face and reference bone: the distance ``D_B`` from the face to the bone
  and the orientation term ``f1`` (Eq. 5.4.4).

The only dynamic term, the boundary angle ``f2`` of Eq. 5.4.5, lives in the
loop.

All lengths are divided by one length of the mesh (see
:func:`metric_length`), so every term is scale-free and a mesh scaled by 1000
gets the same labels.
"""

from __future__ import annotations

import numpy as np

from ..types import Mesh

__all__ = [
    "face_adjacency",
    "curvature_change",
    "normal_change",
    "centre_distance",
    "simplify_polyline",
    "point_polyline_distance",
    "bone_distances",
    "bone_distances_by_bone",
    "orientation_term",
    "principal_diagonal",
    "metric_length",
    "augment",
]


def augment(x):
    """The augmentation function of the thesis, ``Aug(x) = exp(x)`` (5.4.1).

    It exaggerates the normal and curvature changes so that they dominate the
    distance terms where they are large.
    """
    return np.exp(x)


# --------------------------------------------------------------------------- adjacency


def face_adjacency(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric face adjacency across edges, as CSR arrays.

    :attr:`Mesh.face_neighbors` lists one face across each edge; on a
    non-manifold edge the relation may be one-sided (``q`` lists ``p`` but
    ``p`` lists another face).  Region growing must be able to cross every
    listed edge in both directions, or a face of a seeded component could stay
    unreached, so the relation is symmetrised here.

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    indptr : (F + 1,) int64
    indices : (A,) int64
        The neighbours of face ``p`` are ``indices[indptr[p]:indptr[p + 1]]``,
        sorted, without repetition or ``p`` itself.
    """
    nf = mesh.n_faces
    nb = mesh.face_neighbors
    rows = np.repeat(np.arange(nf, dtype=np.int64), 3)
    cols = nb.ravel()
    ok = (cols >= 0) & (cols != rows)
    rows, cols = rows[ok], cols[ok]
    # a listed neighbour that does not list the face back (non-manifold edge)
    one_sided = ~(nb[cols] == rows[:, None]).any(axis=1)
    if one_sided.any():
        key = np.concatenate([rows * nf + cols, cols[one_sided] * nf + rows[one_sided]])
        key = np.unique(key)
        src = key // nf
        dst = key % nf
    else:  # the usual case: rows are already grouped; drop repeats within a row
        key = rows * nf + cols
        order = np.lexsort((cols, rows))
        key = key[order]
        keep = np.r_[True, key[1:] != key[:-1]] if len(key) else np.zeros(0, dtype=bool)
        src = rows[order][keep]
        dst = cols[order][keep]
    indptr = np.zeros(nf + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=nf), out=indptr[1:])
    return indptr, dst


def _pair_sources(indptr: np.ndarray) -> np.ndarray:
    """The source face of each CSR entry."""
    return np.repeat(np.arange(len(indptr) - 1, dtype=np.int64), np.diff(indptr))


def curvature_change(mesh: Mesh, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """The signed curvature change ``C(p, q) = n_p . (q_c - p_c) / |q_c - p_c|`` (Eq. 5.4.3).

    Positive where ``q`` lies in front of ``p``'s plane (a concave fold, where
    the minima rule puts part boundaries), negative on convex folds, zero on a
    flat surface.  It is a cosine, so it has no unit.

    Parameters
    ----------
    mesh : Mesh
    indptr, indices : CSR adjacency from :func:`face_adjacency`

    Returns
    -------
    (A,) float64
        One value per ordered pair ``p -> q`` (``p`` the region's face).
    """
    p = _pair_sources(indptr)
    q = indices
    c = mesh.face_centroids
    d = c[q] - c[p]
    length = np.linalg.norm(d, axis=1)
    dot = np.einsum("ij,ij->i", mesh.face_normals[p], d)
    return np.divide(dot, length, out=np.zeros_like(dot), where=length > 0)


def normal_change(mesh: Mesh, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """``|n_p - n_q|`` of Eq. 5.4.2, per ordered pair (unit-free, in [0, 2])."""
    p = _pair_sources(indptr)
    n = mesh.face_normals
    return np.linalg.norm(n[indices] - n[p], axis=1)


def centre_distance(mesh: Mesh, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """``|p - q|`` of Eq. 5.4.2: distance between the two faces' centres, per pair."""
    p = _pair_sources(indptr)
    c = mesh.face_centroids
    return np.linalg.norm(c[indices] - c[p], axis=1)


# --------------------------------------------------------------------------- bones


def simplify_polyline(points, tolerance: float) -> np.ndarray:
    """Douglas-Peucker simplification of a polyline (kept ends, max deviation ``tolerance``).

    Used only to speed up point-to-bone distances: a smoothed sketched bone of
    hundreds of points becomes a few segments, and every distance changes by
    at most ``tolerance``.

    Parameters
    ----------
    points : (N, 3) float64
    tolerance : float

    Returns
    -------
    (M, 3) float64
        A subsequence of ``points`` with the first and last kept.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n <= 2:
        return pts.copy()
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        seg = pts[i + 1:j]
        a, b = pts[i], pts[j]
        ab = b - a
        L2 = float(ab @ ab)
        if L2 > 0:
            t = np.clip((seg - a) @ ab / L2, 0.0, 1.0)
            dist = np.linalg.norm(seg - (a + t[:, None] * ab), axis=1)
        else:
            dist = np.linalg.norm(seg - a, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return pts[keep]


def point_polyline_distance(points, polyline) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to a polyline, and the nearest point on it.

    Parameters
    ----------
    points : (P, 3) float64
    polyline : (N, 3) float64
        N >= 1 (a single point is a degenerate bone).

    Returns
    -------
    distance : (P,) float64
    nearest : (P, 3) float64
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    nearest = np.empty((3, len(pts)))
    columns = tuple(np.ascontiguousarray(pts[:, i]) for i in range(3))
    return _polyline_distance(columns, polyline, nearest), np.ascontiguousarray(nearest.T)


def _polyline_distance(columns, polyline, nearest: np.ndarray) -> np.ndarray:
    """:func:`point_polyline_distance` of points given as their three coordinate
    columns, the nearest points written into ``nearest`` by coordinate (a (3, P) array
    whose rows are contiguous: written by rows, not into the columns of a (P, 3) array,
    whose stride makes every write miss the cache)."""
    line = np.asarray(polyline, dtype=np.float64)
    origin = line[0].copy()
    # work relative to the bone's first point: the expanded squared distances
    # below lose precision far from the origin
    px, py, pz = (columns[i] - origin[i] for i in range(3))
    line = line - origin
    if len(line) == 1:
        nearest[:] = (line[0] + origin)[:, None]
        return np.linalg.norm(np.stack([px, py, pz], axis=1) - line[0], axis=1)
    # one pass per segment over coordinate columns, keeping the best segment per
    # point (bones have few segments after simplification; this beats (P, S)
    # temporaries with an argmin by a factor of several); the temporaries are
    # written in place, and the parameter along the best segment is found again
    # once at the end, by the same arithmetic
    n = len(px)
    best = np.full(n, np.inf)
    best_k = np.zeros(n, dtype=np.int64)
    seg = np.diff(line, axis=0)
    L2s = [float(ab @ ab) for ab in seg]
    dx, dy, dz, t, tmp, d2 = (np.empty(n) for _ in range(6))
    closer = np.empty(n, dtype=bool)
    for k in range(len(seg)):
        a, ab, L2 = line[k], seg[k], L2s[k]
        np.subtract(px, a[0], out=dx)
        np.subtract(py, a[1], out=dy)
        np.subtract(pz, a[2], out=dz)
        if L2 > 0:
            _segment_parameter(dx, dy, dz, ab, L2, t, tmp)
            np.multiply(t, ab[0], out=tmp)
            dx -= tmp
            np.multiply(t, ab[1], out=tmp)
            dy -= tmp
            np.multiply(t, ab[2], out=tmp)
            dz -= tmp
        np.multiply(dx, dx, out=d2)
        np.multiply(dy, dy, out=tmp)
        d2 += tmp
        np.multiply(dz, dz, out=tmp)
        d2 += tmp
        np.less(d2, best, out=closer)
        np.copyto(best, d2, where=closer)
        np.copyto(best_k, k, where=closer)
    # the parameter along each point's best segment, by the loop's arithmetic (the
    # segments gathered per point: each product and sum is the same), and the nearest
    # point there; gathered with np.take, far faster than fancy row indexing
    a = [np.take(line[:-1, i], best_k) for i in range(3)]
    ab = [np.take(seg[:, i], best_k) for i in range(3)]
    L2 = np.take(np.array(L2s), best_k)
    np.subtract(px, a[0], out=dx)
    np.subtract(py, a[1], out=dy)
    np.subtract(pz, a[2], out=dz)
    _segment_parameter(dx, dy, dz, ab, np.where(L2 > 0, L2, 1.0), t, tmp)
    t[L2 <= 0] = 0.0
    for i in range(3):
        nearest[i] = a[i] + t * ab[i] + origin[i]
    return np.sqrt(best)


def _segment_parameter(dx, dy, dz, ab, L2, out: np.ndarray, tmp: np.ndarray) -> None:
    """``out = clip((dx ab_x + dy ab_y + dz ab_z) / L2, 0, 1)``, in place (``tmp`` scratch);
    ``ab`` and ``L2`` of one segment or per point."""
    np.multiply(dx, ab[0], out=out)
    np.multiply(dy, ab[1], out=tmp)
    out += tmp
    np.multiply(dz, ab[2], out=tmp)
    out += tmp
    out /= L2
    np.clip(out, 0.0, 1.0, out=out)


def bone_distances_by_bone(points, bones, tolerance: float = 0.0
                           ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bone_distances` by bone: (R, P) distances and (R, 3, P) nearest points,
    each bone's rows contiguous (the layout the segmentation works in: the transposes of
    :func:`bone_distances`' arrays, the same numbers)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    R = len(bones)
    dist = np.empty((R, len(pts)))
    near = np.empty((R, 3, len(pts)))
    columns = tuple(np.ascontiguousarray(pts[:, i]) for i in range(3))
    for r, line in enumerate(bones):
        line = np.asarray(line, dtype=np.float64).reshape(-1, 3)
        if tolerance > 0:
            line = simplify_polyline(line, tolerance)
        dist[r] = _polyline_distance(columns, line, near[r])
    return dist, near


def bone_distances(points, bones, tolerance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to each bone and the nearest point on that bone.

    Parameters
    ----------
    points : (P, 3) float64
    bones : sequence of (N_i, 3) float64 polylines, N_i >= 1
    tolerance : float
        Douglas-Peucker tolerance applied to each bone first (0: exact).

    Returns
    -------
    distance : (P, R) float64
    nearest : (P, R, 3) float64
    """
    dist, near = bone_distances_by_bone(points, bones, tolerance)
    return np.ascontiguousarray(dist.T), np.ascontiguousarray(near.transpose(2, 0, 1))


def orientation_term(mesh: Mesh, nearest: np.ndarray) -> np.ndarray:
    """``cos(theta_1)`` of Eq. 5.4.4 for every face and bone.

    ``theta_1`` is the angle between the face's normal and the line from the
    face to the nearest node of the bone (Figure 5-10).  The line is taken
    *from the face towards the bone*: on a tube around its bone the normal
    points away from the axis, ``theta_1`` is about 180 degrees and the cosine
    about -1, the value of a face that belongs to the bone's part (Figure
    5-10.b); a face of another limb or of the body beside the bone's end sees
    the bone's end sideways (``theta_1`` near 90 degrees, cosine near 0) or
    behind it.  With ``f1 = aug(cos theta_1)`` the right faces are therefore
    cheap and a limb's region does not leak across the body.

    The "nearest node" is the nearest point of the bone's polyline: the
    reference bones are densely sampled polylines, where the two coincide;
    on a sparse polyline the nearest vertex would tilt the line along the
    bone between vertices and make faces of the bone's own tube look wrong.

    Parameters
    ----------
    mesh : Mesh
    nearest : (F, R, 3) float64
        Nearest point of each bone to each face centroid (from :func:`bone_distances`;
        any memory layout, e.g. a transposed view of :func:`bone_distances_by_bone`'
        (R, 3, F)).

    Returns
    -------
    (F, R) float64
        In [-1, 1].
    """
    c = mesh.face_centroids
    n = mesh.face_normals
    # by coordinate, over (F, R) planes: no (F, R, 3) temporaries.  The sums of three
    # products are taken x, z, then y: the order numpy's einsum("frk,frk->fr") takes them
    # in, which the segmentation's answers were measured with
    lx, ly, lz = (nearest[..., k] - c[:, None, k] for k in range(3))
    length = np.sqrt((lx * lx + lz * lz) + ly * ly)
    dot = (n[:, None, 0] * lx + n[:, None, 2] * lz) + n[:, None, 1] * ly
    return np.divide(dot, length, out=np.zeros_like(dot), where=length > 0)


def principal_diagonal(mesh: Mesh) -> float:
    """The diagonal of the mesh's box along its principal axes (cached on the mesh).

    The length of :attr:`Mesh.scale` without its world axes: the box is aligned
    with the eigenvectors of the vertices' covariance instead of x, y and z, so
    a turned model gets the same length (the world-aligned diagonal of a square
    plate turned by 45 degrees in its plane grows by 41 %, that of the shared
    fish 11814 by 10 % in a random turn, and with it every distance term of the
    metric shrinks against the others).  On a model that stands along the
    world's axes the two agree (within 3 % on the shared models).
    """
    cached = mesh.__dict__.get("_principal_diagonal")
    if cached is None:
        v = mesh.vertices
        if len(v) < 2:
            cached = 0.0
        else:
            v = v - v.mean(axis=0)
            _, axes = np.linalg.eigh(v.T @ v)
            p = v @ axes
            cached = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
        mesh.__dict__["_principal_diagonal"] = cached
    return cached


def metric_length(mesh: Mesh, unit: str = "scale") -> float:
    """The length every distance of the metric is divided by.

    Parameters
    ----------
    mesh : Mesh
    unit : {"scale", "edge"}
        ``scale``: the diagonal of the box along the mesh's principal axes
        (:func:`principal_diagonal`: :attr:`Mesh.scale`, the project's length
        for scale-free thresholds, free of the world's axes); ``edge``: the
        mean edge length.

    Returns
    -------
    float
        Positive (1.0 for a mesh of zero extent).
    """
    if unit == "scale":
        L = principal_diagonal(mesh)
    elif unit == "edge":
        e = mesh.edges
        L = float(np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1).mean()) \
            if len(e) else 0.0
    else:
        raise ValueError(f"unit must be 'scale' or 'edge', got {unit!r}")
    return L if L > 0 else 1.0
