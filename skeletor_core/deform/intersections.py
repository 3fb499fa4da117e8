"""Deformation quality measures: self-intersecting triangle pairs, volume, edge lengths.

The self-intersection counter has a bounding-volume broad phase (the
triangles' axis-aligned boxes entered in a uniform grid) and an exact
triangle-triangle test in the narrow phase (Moller 1997, "A fast
triangle-triangle intersection test", vectorised over the candidate pairs,
with its coplanar case).  Pairs that share a vertex are skipped: neighbouring
triangles always touch.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "candidate_pairs",
    "triangles_intersect",
    "self_intersecting_pairs",
    "PosedPairs",
    "count_self_intersections",
    "enclosed_volume",
    "occupied_volume",
    "edge_length_change",
]


def _check_mesh_arrays(vertices, faces):
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces must index vertices 0..{len(v) - 1}")
    return v, f


def candidate_pairs(vertices, faces, pad: float = 0.0, among=None) -> np.ndarray:
    """Broad phase: pairs of triangles whose bounding boxes overlap.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    pad : float
        Grow every box by this much on each side.
    among : (F,) bool, optional
        Only pairs with at least one triangle in ``among`` (e.g. the faces a
        bend moved); all pairs when omitted.

    Returns
    -------
    pairs : (P, 2) int64
        ``i < j``, sorted, pairs sharing a vertex removed.
    """
    v, f = _check_mesh_arrays(vertices, faces)
    if among is not None:
        among = np.asarray(among, dtype=bool)
        if among.shape != (len(f),):
            raise ValueError(f"among must have shape ({len(f)},), got {among.shape}")
    if len(f) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    # two elementwise minima are several times faster than a reduction over the short axis
    lo = np.minimum(np.minimum(a, b), c) - pad
    hi = np.maximum(np.maximum(a, b), c) + pad
    pairs = _box_pairs(lo, hi, among)
    if len(pairs) == 0:
        return pairs
    fa, fb = f[pairs[:, 0]], f[pairs[:, 1]]
    share = (fa[:, :, None] == fb[:, None, :]).any(axis=(1, 2))
    pairs = pairs[~share]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]


def _box_pairs(lo, hi, among=None) -> np.ndarray:
    """All pairs ``i < j`` of closed boxes that overlap, by a uniform grid.

    Every box is entered in the grid cells it overlaps (cells about twice the
    median box size, larger while that would enter the boxes in more than
    eight cells each on average); boxes that share a cell are candidates, and
    the exact box test keeps those that overlap.  Boxes touching at a cell
    boundary share that cell (the same floor of the same value), so the
    result is every overlapping pair.
    """
    ok = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
    if among is not None:
        # only boxes that reach the bounding box of the selected ones can pair with them
        sel = np.asarray(among, dtype=bool) & ok
        if not sel.any():
            return np.zeros((0, 2), dtype=np.int64)
        s_lo, s_hi = lo[sel].min(axis=0), hi[sel].max(axis=0)
        ok &= np.all((lo <= s_hi) & (hi >= s_lo), axis=1)
    ids = np.flatnonzero(ok)
    if len(ids) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lo_k, hi_k = lo[ids], hi[ids]
    origin = lo_k.min(axis=0)
    span = float((hi_k.max(axis=0) - origin).max())
    size = np.maximum(hi_k - lo_k, 0.0).max(axis=1)
    cell = 2.0 * float(np.median(size))
    if not cell > 0:
        cell = span / max(1.0, len(ids) ** (1 / 3)) if span > 0 else 1.0
    cell = max(cell, span / 2.0e5)  # cell indices stay small integers
    while True:
        i0 = np.floor((lo_k - origin) / cell).astype(np.int64)
        i1 = np.floor((hi_k - origin) / cell).astype(np.int64)
        width = i1 - i0 + 1
        count = width.prod(axis=1)
        if count.sum() <= 8 * len(ids) + 64:
            break
        cell *= 2.0
    total = int(count.sum())
    box = np.repeat(np.arange(len(ids)), count)
    local = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    wy, wz = width[box, 1], width[box, 2]
    cx = i0[box, 0] + local // (wy * wz)
    cy = i0[box, 1] + (local // wz) % wy
    cz = i0[box, 2] + local % wz
    dims = i1.max(axis=0) + 1
    key = (cx * dims[1] + cy) * dims[2] + cz
    if among is not None:
        sel = np.asarray(among, dtype=bool)[ids]
        hot = np.unique(key[sel[box]])
        keep = np.isin(key, hot)
        key, box = key[keep], box[keep]
    order = np.argsort(key, kind="stable")
    key, box = key[order], box[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], len(key)]
    group_end = np.repeat(ends, ends - starts)
    later = group_end - np.arange(len(key)) - 1
    first = np.repeat(np.arange(len(key)), later)
    offset = np.arange(len(first)) - np.repeat(np.cumsum(later) - later, later)
    a, b, k = box[first], box[first + 1 + offset], key[first]
    if among is not None:
        sel = np.asarray(among, dtype=bool)[ids]
        keep = sel[a] | sel[b]
        a, b, k = a[keep], b[keep], k[keep]
    # the exact box test one axis at a time, on contiguous columns, dropping as it goes;
    # each overlapping pair is met in every cell both boxes enter: keep it in the one
    # cell holding the corner max(lo_a, lo_b) of their overlap, which both enter
    corner = np.zeros(len(a), dtype=np.int64)
    for d in range(3):
        lo_d, hi_d = np.ascontiguousarray(lo_k[:, d]), np.ascontiguousarray(hi_k[:, d])
        la, lb = lo_d[a], lo_d[b]
        keep = (la <= hi_d[b]) & (lb <= hi_d[a])
        a, b, k, corner = a[keep], b[keep], k[keep], corner[keep]
        c = np.floor((np.maximum(la[keep], lb[keep]) - origin[d]) / cell).astype(np.int64)
        corner = corner * (dims[d] if d else 1) + c
    once = corner == k
    a, b = np.minimum(a[once], b[once]), np.maximum(a[once], b[once])
    return np.stack([ids[a], ids[b]], axis=1)


def _signs_zeroed(d: np.ndarray, eps: np.ndarray) -> np.ndarray:
    return np.where(np.abs(d) <= eps[:, None], 0.0, d)


def _intervals(p: np.ndarray, d: np.ndarray):
    """Moller's interval of one triangle on the line: (N, 3) projections, distances."""
    d0, d1, d2 = d[:, 0], d[:, 1], d[:, 2]
    lonely = np.select(
        [d0 * d1 > 0, d0 * d2 > 0, (d1 * d2 > 0) | (d0 != 0), d1 != 0],
        [2, 1, 0, 1], default=2)
    n = len(p)
    r = np.arange(n)
    o1 = (lonely + 1) % 3
    o2 = (lonely + 2) % 3
    pk, dk = p[r, lonely], d[r, lonely]
    t1 = pk + (p[r, o1] - pk) * _safe_ratio(dk, dk - d[r, o1])
    t2 = pk + (p[r, o2] - pk) * _safe_ratio(dk, dk - d[r, o2])
    return np.minimum(t1, t2), np.maximum(t1, t2)


def _safe_ratio(a, b):
    return np.divide(a, b, out=np.zeros_like(a), where=b != 0)


def _orient2(a, b, c):
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - \
        (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def _segments_cross_2d(p1, p2, q1, q2):
    o1 = _orient2(p1, p2, q1)
    o2 = _orient2(p1, p2, q2)
    o3 = _orient2(q1, q2, p1)
    o4 = _orient2(q1, q2, p2)
    return (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~((o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0))


def _point_in_tri_2d(p, a, b, c):
    s1 = _orient2(a, b, p)
    s2 = _orient2(b, c, p)
    s3 = _orient2(c, a, p)
    return ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))


def _coplanar_intersect(t1, t2, normal):
    """2D overlap of coplanar triangle pairs, projected along the normal's largest axis."""
    axis = np.argmax(np.abs(normal), axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # (N, 2)
    r = np.arange(len(t1))[:, None]
    a = np.stack([t1[r, k, keep] for k in range(3)], axis=1)  # (N, 3, 2)
    b = np.stack([t2[r, k, keep] for k in range(3)], axis=1)
    hit = np.zeros(len(t1), dtype=bool)
    for i in range(3):
        for j in range(3):
            hit |= _segments_cross_2d(a[:, i], a[:, (i + 1) % 3], b[:, j], b[:, (j + 1) % 3])
    hit |= _point_in_tri_2d(a[:, 0], b[:, 0], b[:, 1], b[:, 2])
    hit |= _point_in_tri_2d(b[:, 0], a[:, 0], a[:, 1], a[:, 2])
    return hit


def triangles_intersect(t1, t2, eps: float = 1e-12) -> np.ndarray:
    """Exact-in-spirit triangle-triangle intersection test (Moller 1997), vectorised.

    Parameters
    ----------
    t1, t2 : (N, 3, 3) float64
        Pairs of triangles (vertex, coordinate).
    eps : float
        Signed distances to the other triangle's plane within ``eps`` times
        the pair's size are taken as zero (Moller's epsilon test).

    Returns
    -------
    hit : (N,) bool
        True where the closed triangles share a point.
    """
    t1 = np.asarray(t1, dtype=np.float64).reshape(-1, 3, 3)
    t2 = np.asarray(t2, dtype=np.float64).reshape(-1, 3, 3)
    if t1.shape != t2.shape:
        raise ValueError(f"t1 and t2 must have the same shape, got {t1.shape} and {t2.shape}")
    n = len(t1)
    hit = np.zeros(n, dtype=bool)
    if n == 0:
        return hit
    size = np.maximum(np.ptp(t1, axis=1).max(axis=1), np.ptp(t2, axis=1).max(axis=1))
    size = np.where(size > 0, size, 1.0)
    n2 = np.cross(t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0])
    n1 = np.cross(t1[:, 1] - t1[:, 0], t1[:, 2] - t1[:, 0])
    len1 = np.linalg.norm(n1, axis=1)
    len2 = np.linalg.norm(n2, axis=1)
    # distances of t1's vertices to t2's plane, and the other way round
    du = np.einsum("nc,nkc->nk", n2, t1 - t2[:, :1]) / np.where(len2 > 0, len2, 1.0)[:, None]
    dv = np.einsum("nc,nkc->nk", n1, t2 - t1[:, :1]) / np.where(len1 > 0, len1, 1.0)[:, None]
    tol = eps * size
    du = _signs_zeroed(du, tol)
    dv = _signs_zeroed(dv, tol)
    degenerate = (len1 <= 1e-300) | (len2 <= 1e-300)
    sep_u = np.all(du > 0, axis=1) | np.all(du < 0, axis=1)
    sep_v = np.all(dv > 0, axis=1) | np.all(dv < 0, axis=1)
    coplanar = np.all(du == 0, axis=1) & ~degenerate
    live = ~sep_u & ~sep_v & ~coplanar & ~degenerate
    if coplanar.any():
        c = np.flatnonzero(coplanar)
        hit[c] = _coplanar_intersect(t1[c], t2[c], n1[c])
    if live.any():
        k = np.flatnonzero(live)
        direction = np.cross(n1[k], n2[k])
        axis = np.argmax(np.abs(direction), axis=1)
        r = np.arange(len(k))
        p1 = t1[k][r[:, None], np.arange(3)[None, :], axis[:, None]]  # (K, 3)
        p2 = t2[k][r[:, None], np.arange(3)[None, :], axis[:, None]]
        a0, a1 = _intervals(p1, du[k])
        b0, b1 = _intervals(p2, dv[k])
        hit[k] = (a1 >= b0) & (b1 >= a0)
    return hit


def self_intersecting_pairs(vertices, faces, among=None) -> np.ndarray:
    """Pairs of triangles that intersect and share no vertex.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    among : (F,) bool, optional
        Only pairs with at least one triangle in ``among``.

    Returns
    -------
    pairs : (P, 2) int64
        Face indices, ``i < j``.
    """
    v, f = _check_mesh_arrays(vertices, faces)
    pairs = candidate_pairs(v, f, among=among)
    if len(pairs) == 0:
        return pairs
    out = []
    chunk = 200_000
    for s in range(0, len(pairs), chunk):
        p = pairs[s:s + chunk]
        out.append(p[triangles_intersect(v[f[p[:, 0]]], v[f[p[:, 1]]])])
    return np.concatenate(out)


class PosedPairs:
    """The self-intersecting pairs of several poses of one mesh, each pose counted once.

    The first pose given is counted in full (among ``among``); a later pose
    only where it moved a face from the first: a pair of faces that neither
    moved keeps the first pose's answer, and the pairs with a moved face are
    tested again.  The result is the pair set :func:`self_intersecting_pairs`
    gives, at a fraction of the cost when the poses differ in a small region
    (LBS and its Laplacian correction of a joint's neighbourhood).

    Parameters
    ----------
    faces : (F, 3) int64
    among : (F,) bool, optional
        Only pairs with at least one triangle in ``among``.

    Examples
    --------
    >>> count = PosedPairs(faces, among)                    # doctest: +SKIP
    >>> lbs_pairs, x_pairs = count(lbs), count(x)           # x: only its moved faces
    """

    def __init__(self, faces, among=None):
        self.faces = np.asarray(faces, dtype=np.int64)
        self.among = None if among is None else np.asarray(among, dtype=bool)
        self._base = None
        self._seen = []

    def __call__(self, vertices) -> np.ndarray:
        """(P, 2) int64: the pairs of ``vertices`` (V, 3), ``i < j``, sorted.

        The same array object given again is not counted again: do not
        change an array in place after it was counted.
        """
        for v, pairs in self._seen:
            if v is vertices:
                return pairs
        v = np.asarray(vertices, dtype=np.float64)
        if self._base is None:
            pairs = self_intersecting_pairs(v, self.faces, among=self.among)
            self._base = (v.copy(), pairs)
        else:
            base, base_pairs = self._base
            if v.shape != base.shape:
                raise ValueError(f"vertices must have shape {base.shape}, got {v.shape}")
            moved_v = np.any(v != base, axis=1)
            moved = moved_v[self.faces].any(axis=1)
            kept = base_pairs[~(moved[base_pairs[:, 0]] | moved[base_pairs[:, 1]])]
            if moved.any():
                fresh = self_intersecting_pairs(v, self.faces, among=moved)
                if self.among is not None:
                    fresh = fresh[self.among[fresh[:, 0]] | self.among[fresh[:, 1]]]
                pairs = np.concatenate([kept, fresh])
                pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            else:
                pairs = kept
        self._seen.append((vertices, pairs))
        return pairs


def count_self_intersections(vertices, faces) -> int:
    """Number of intersecting triangle pairs that share no vertex."""
    return int(len(self_intersecting_pairs(vertices, faces)))


def enclosed_volume(vertices, faces) -> float:
    """Signed volume enclosed by a closed, consistently oriented mesh (divergence theorem).

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64

    Returns
    -------
    float
        Positive for outward-facing triangles.  On an open mesh it depends on
        the origin; compare volumes of the same mesh in different poses only.
    """
    v, f = _check_mesh_arrays(vertices, faces)
    tri = v[f] - v.mean(axis=0)
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def edge_length_change(rest, posed, edges, mask=None) -> np.ndarray:
    """Relative change of edge lengths, ``|l_posed / l_rest - 1|``.

    Parameters
    ----------
    rest, posed : (V, 3) float64
    edges : (E, 2) int64
    mask : (V,) bool, optional
        Keep only edges with both ends in ``mask`` (e.g. near a joint).

    Returns
    -------
    change : (E',) float64
        One value per kept edge (zero-length rest edges are dropped).
    """
    r = np.asarray(rest, dtype=np.float64)
    p = np.asarray(posed, dtype=np.float64)
    if r.shape != p.shape or r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"rest and posed must both have shape (V, 3), got {r.shape}, {p.shape}")
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != (len(r),):
            raise ValueError(f"mask must have shape ({len(r)},), got {m.shape}")
        e = e[m[e[:, 0]] & m[e[:, 1]]]
    lr = np.linalg.norm(r[e[:, 0]] - r[e[:, 1]], axis=1)
    lp = np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1)
    ok = lr > 0
    return np.abs(lp[ok] / lr[ok] - 1.0)


def occupied_volume(vertices, faces, resolution: int = 256) -> float:
    """Volume of the space a closed surface encloses, overlapping parts counted once.

    The signed volume of :func:`enclosed_volume` integrates the winding
    number, so where a self-intersecting surface passes into itself the
    overlap counts twice (or negatively where it turned inside out).  This
    integrates the indicator "winding number is not zero" instead: vertical
    rays on a grid of ``resolution`` columns along the longest horizontal
    side are cut by the triangles, the winding number is followed along each
    ray, and the lengths where it is non-zero are summed.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
        A closed, consistently oriented surface.
    resolution : int
        Grid columns along the longer of the x and y extents.

    Returns
    -------
    float
        Equal to :func:`enclosed_volume` (to the grid's accuracy) for a closed
        surface that does not intersect itself.
    """
    v, f = _check_mesh_arrays(vertices, faces)
    if int(resolution) < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    if len(f) == 0:
        return 0.0
    lo = v[:, :2].min(axis=0)
    hi = v[:, :2].max(axis=0)
    h = float((hi - lo).max()) / int(resolution)
    if h <= 0:
        return 0.0
    # column centres, shifted by an irrational fraction so no ray meets an edge exactly
    origin = lo - 0.5 * h + h * np.array([0.3819660113, 0.2360679775])
    _, ny = (np.ceil((hi - origin) / h).astype(np.int64) + 1)
    tri = v[f]
    xy = tri[:, :, :2]
    area2 = (xy[:, 1, 0] - xy[:, 0, 0]) * (xy[:, 2, 1] - xy[:, 0, 1]) - \
        (xy[:, 1, 1] - xy[:, 0, 1]) * (xy[:, 2, 0] - xy[:, 0, 0])
    keep = area2 != 0
    tri, xy, area2 = tri[keep], xy[keep], area2[keep]
    i0 = np.ceil((xy[:, :, 0].min(axis=1) - origin[0]) / h).astype(np.int64)
    i1 = np.floor((xy[:, :, 0].max(axis=1) - origin[0]) / h).astype(np.int64)
    j0 = np.ceil((xy[:, :, 1].min(axis=1) - origin[1]) / h).astype(np.int64)
    j1 = np.floor((xy[:, :, 1].max(axis=1) - origin[1]) / h).astype(np.int64)
    wi = np.maximum(i1 - i0 + 1, 0)
    wj = np.maximum(j1 - j0 + 1, 0)
    count = wi * wj
    total = int(count.sum())
    if total == 0:
        return 0.0
    t = np.repeat(np.arange(len(tri)), count)
    local = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    ci = i0[t] + local // wj[t]
    cj = j0[t] + local % wj[t]
    px = origin[0] + ci * h
    py = origin[1] + cj * h
    a, b, c = xy[t, 0], xy[t, 1], xy[t, 2]
    w0 = (b[:, 0] - px) * (c[:, 1] - py) - (b[:, 1] - py) * (c[:, 0] - px)
    w1 = (c[:, 0] - px) * (a[:, 1] - py) - (c[:, 1] - py) * (a[:, 0] - px)
    w2 = (a[:, 0] - px) * (b[:, 1] - py) - (a[:, 1] - py) * (b[:, 0] - px)
    s = np.sign(area2[t])
    inside = (w0 * s >= 0) & (w1 * s >= 0) & (w2 * s >= 0)
    t, ci, cj = t[inside], ci[inside], cj[inside]
    w0, w1, w2 = w0[inside], w1[inside], w2[inside]
    z = (w0 * tri[t, 0, 2] + w1 * tri[t, 1, 2] + w2 * tri[t, 2, 2]) / area2[t]
    # a ray going up enters through a face whose normal points down (clockwise in xy)
    step = -np.sign(area2[t]).astype(np.int64)
    column = ci * ny + cj
    order = np.lexsort((z, column))
    column, z, step = column[order], z[order], step[order]
    starts = np.flatnonzero(np.r_[True, column[1:] != column[:-1]])
    winding = np.cumsum(step)
    winding -= np.repeat(np.r_[0, winding[starts[1:] - 1]], np.diff(np.r_[starts, len(z)]))
    same_next = np.r_[column[1:] == column[:-1], False]
    gaps = np.where(same_next & (winding != 0), np.r_[np.diff(z), 0.0], 0.0)
    return float(gaps.sum() * h * h)
