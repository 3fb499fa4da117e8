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
    "RestPairs",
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
    return _BoxGrid(lo, hi, among).pairs()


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


def _extent(t) -> np.ndarray:
    """(N,) the largest side of each triangle's box, ``np.ptp(t, axis=1).max(axis=1)``
    of (N, 3, 3) ``t`` by elementwise maxima and minima (no reduction over short axes)."""
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    side = np.maximum(np.maximum(a, b), c) - np.minimum(np.minimum(a, b), c)
    return np.maximum(np.maximum(side[:, 0], side[:, 1]), side[:, 2])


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
    size = np.maximum(_extent(t1), _extent(t2))
    size = np.where(size > 0, size, 1.0)
    tol = eps * size
    # distances of t1's vertices to t2's plane: most pairs are apart by it, and are dropped
    # before the rest is computed (each figure of a pair is computed as for all pairs)
    n2 = np.cross(t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0])
    len2 = np.linalg.norm(n2, axis=1)
    du = np.einsum("nc,nkc->nk", n2, t1 - t2[:, :1]) / np.where(len2 > 0, len2, 1.0)[:, None]
    du = _signs_zeroed(du, tol)
    pos, neg = du > 0, du < 0
    near = np.flatnonzero(~((pos[:, 0] & pos[:, 1] & pos[:, 2]) |
                            (neg[:, 0] & neg[:, 1] & neg[:, 2])))
    if not len(near):
        return hit
    t1, t2, n2, len2, du, tol = t1[near], t2[near], n2[near], len2[near], du[near], tol[near]
    # and the other way round
    n1 = np.cross(t1[:, 1] - t1[:, 0], t1[:, 2] - t1[:, 0])
    len1 = np.linalg.norm(n1, axis=1)
    dv = np.einsum("nc,nkc->nk", n1, t2 - t1[:, :1]) / np.where(len1 > 0, len1, 1.0)[:, None]
    dv = _signs_zeroed(dv, tol)
    degenerate = (len1 <= 1e-300) | (len2 <= 1e-300)
    sep_v = np.all(dv > 0, axis=1) | np.all(dv < 0, axis=1)
    coplanar = np.all(du == 0, axis=1) & ~degenerate
    live = ~sep_v & ~coplanar & ~degenerate
    if coplanar.any():
        c = np.flatnonzero(coplanar)
        hit[near[c]] = _coplanar_intersect(t1[c], t2[c], n1[c])
    if live.any():
        k = np.flatnonzero(live)
        direction = np.cross(n1[k], n2[k])
        axis = np.argmax(np.abs(direction), axis=1)
        r = np.arange(len(k))
        p1 = t1[k][r[:, None], np.arange(3)[None, :], axis[:, None]]  # (K, 3)
        p2 = t2[k][r[:, None], np.arange(3)[None, :], axis[:, None]]
        a0, a1 = _intervals(p1, du[k])
        b0, b1 = _intervals(p2, dv[k])
        hit[near[k]] = (a1 >= b0) & (b1 >= a0)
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
    return _crossing(v, f, candidate_pairs(v, f, among=among))


def _crossing(v, f, pairs) -> np.ndarray:
    """The narrow phase: those of the candidate ``pairs`` (P, 2) whose triangles meet."""
    if len(pairs) == 0:
        return pairs
    out = []
    chunk = 200_000
    for s in range(0, len(pairs), chunk):
        p = pairs[s:s + chunk]
        out.append(p[triangles_intersect(v[f[p[:, 0]]], v[f[p[:, 1]]])])
    return np.concatenate(out)


def _face_boxes(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)


def _ordered(pairs, f) -> np.ndarray:
    """``pairs`` as ``i < j``, those sharing a vertex dropped, sorted."""
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    i = np.minimum(pairs[:, 0], pairs[:, 1])
    j = np.maximum(pairs[:, 0], pairs[:, 1])
    # most candidates are neighbours: drop them before sorting what is left (nine
    # comparisons of columns, no reduction over the short axis)
    fa = [f[i, k] for k in range(3)]
    fb = [f[j, k] for k in range(3)]
    share = np.zeros(len(i), dtype=bool)
    for a in fa:
        for b in fb:
            share |= a == b
    i, j = i[~share], j[~share]
    order = np.lexsort((j, i))
    return np.stack([i[order], j[order]], axis=1)


class _BoxGrid:
    """Boxes entered in a uniform grid: the pairs among them (:func:`_box_pairs`), and
    the entered boxes that other boxes overlap (:meth:`query`).

    With ``among``, only the boxes that reach the bounding box of the selected
    ones, grown by ``margin`` on each side, are entered; :meth:`query` answers
    for query boxes inside that box (:meth:`covers`).
    """

    def __init__(self, lo, hi, among=None, margin: float = 0.0):
        self.lo, self.hi = lo, hi
        ok = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
        self.reach = None
        if among is not None:
            # only boxes that reach the bounding box of the selected ones can pair with them
            sel = np.asarray(among, dtype=bool) & ok
            if not sel.any():
                ok[:] = False
            else:
                s_lo, s_hi = lo[sel].min(axis=0) - margin, hi[sel].max(axis=0) + margin
                ok &= np.all((lo <= s_hi) & (hi >= s_lo), axis=1)
                self.reach = (s_lo, s_hi)
        ids = np.flatnonzero(ok)
        self.ids = ids
        if len(ids) < 2:
            self.keys = self.boxes = np.zeros(0, dtype=np.int64)
            return
        lo_k, hi_k = lo[ids], hi[ids]
        self.origin = lo_k.min(axis=0)
        span = float((hi_k.max(axis=0) - self.origin).max())
        size = np.maximum(hi_k - lo_k, 0.0).max(axis=1)
        cell = 2.0 * float(np.median(size))
        if not cell > 0:
            cell = span / max(1.0, len(ids) ** (1 / 3)) if span > 0 else 1.0
        cell = max(cell, span / 2.0e5)  # cell indices stay small integers
        while True:
            i0 = np.floor((lo_k - self.origin) / cell).astype(np.int64)
            i1 = np.floor((hi_k - self.origin) / cell).astype(np.int64)
            count = (i1 - i0 + 1).prod(axis=1)
            if count.sum() <= 8 * len(ids) + 64:
                break
            cell *= 2.0
        self.cell = cell
        self.dims = i1.max(axis=0) + 1
        box, key = self._cells(i0, i1)
        self._among = None if among is None else np.asarray(among, dtype=bool)
        # the entered boxes (positions in ids) by cell key, and in a cell by the rank of
        # their low x (:meth:`pairs` sweeps along x)
        self._x, self._x_rank = np.unique(lo_k[:, 0], return_inverse=True)
        order = np.lexsort((self._x_rank[box], key))
        self.keys, self.boxes = key[order], box[order]
        self._i0 = i0
        self._entries = None   # per entry: its face, box corners and first cell, by axis

    def _cells(self, i0, i1):
        """(box, key) of every cell each box ``i0..i1`` (inclusive, per axis) enters."""
        width = np.maximum(i1 - i0 + 1, 0)
        count = width.prod(axis=1)
        total = int(count.sum())
        box = np.repeat(np.arange(len(i0)), count)
        local = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
        wy, wz = width[box, 1], width[box, 2]
        cx = i0[box, 0] + local // (wy * wz)
        cy = i0[box, 1] + (local // wz) % wy
        cz = i0[box, 2] + local % wz
        return box, (cx * self.dims[1] + cy) * self.dims[2] + cz

    def pairs(self) -> np.ndarray:
        """(P, 2) int64: the overlapping pairs ``i < j`` of the entered boxes (with at
        least one in the ``among`` the grid was made with)."""
        if len(self.keys) == 0:
            return np.zeros((0, 2), dtype=np.int64)
        key, box = self.keys, self.boxes
        n = len(key)
        ent, elo, ehi, ei0 = self._per_entry()
        # a sweep along x in each cell: the entries of a cell are in the order of their low
        # x, so the later ones that overlap an entry in x are the next few, up to the last
        # whose low x is at most its high x (ranks of the low x values keep this exact)
        cell = np.cumsum(np.r_[True, key[1:] != key[:-1]]) - 1
        m = len(self._x)
        order = cell * m + self._x_rank[box]                     # ascending
        reach = np.searchsorted(self._x, ehi[0], side="right") - 1
        later = np.searchsorted(order, cell * m + reach, side="right") - np.arange(n) - 1
        chosen = None
        if self._among is not None:
            chosen = self._among[ent]
            hot = np.zeros(int(cell[-1]) + 1, dtype=bool)
            hot[cell[chosen]] = True
            later[~hot[cell]] = 0          # no selected box in the cell
        first = np.repeat(np.arange(n), later)
        second = first + 1 + (np.arange(len(first)) - np.repeat(np.cumsum(later) - later,
                                                                  later))
        if chosen is not None:
            keep = chosen[first] | chosen[second]
            first, second = first[keep], second[keep]
        # the exact box test on y and z, dropping as it goes
        for d in (1, 2):
            lo_d, hi_d = elo[d], ehi[d]
            keep = (lo_d[first] <= hi_d[second]) & (lo_d[second] <= hi_d[first])
            first, second = first[keep], second[keep]
        # each overlapping couple once: in the one cell that holds the corner max(lo_a,
        # lo_b) of its overlap (the floor of a maximum is the maximum of the floors)
        corner = np.maximum(ei0[0][first], ei0[0][second])
        for d in (1, 2):
            corner = corner * self.dims[d] + np.maximum(ei0[d][first], ei0[d][second])
        once = corner == key[first]
        fa, fb = ent[first[once]], ent[second[once]]
        return np.stack([np.minimum(fa, fb), np.maximum(fa, fb)], axis=1)

    def _per_entry(self):
        """Each entry's face, box and lowest cell, one contiguous column per axis (made
        once): the values a pair of entries reads lie close together."""
        if self._entries is None:
            ent, box = self.ids[self.boxes], self.boxes
            self._entries = (ent, [np.ascontiguousarray(self.lo[ent, d]) for d in range(3)],
                             [np.ascontiguousarray(self.hi[ent, d]) for d in range(3)],
                             [np.ascontiguousarray(self._i0[box, d]) for d in range(3)])
        return self._entries

    def covers(self, qlo, qhi) -> bool:
        """Whether every entered box a query box ``qlo..qhi`` overlaps was entered."""
        if self.reach is None:
            return True
        s_lo, s_hi = self.reach
        return bool(np.all(qlo >= s_lo) and np.all(qhi <= s_hi))

    def query(self, qlo, qhi, skip=None):
        """(q, g): query box ``q`` and entered box ``g`` (an index of ``lo``, not in
        ``skip``) whose closed boxes overlap, each overlapping couple once."""
        empty = np.zeros(0, dtype=np.int64)
        if len(self.keys) == 0 or len(qlo) == 0:
            return empty, empty
        ok = np.flatnonzero(np.all(np.isfinite(qlo) & np.isfinite(qhi), axis=1))
        qlo, qhi = qlo[ok], qhi[ok]
        top = self.dims - 1
        i0 = np.clip(np.floor((qlo - self.origin) / self.cell), -1, top + 1).astype(np.int64)
        i1 = np.clip(np.floor((qhi - self.origin) / self.cell), -1, top + 1).astype(np.int64)
        q, key = self._cells(np.maximum(i0, 0), np.minimum(i1, top))
        start = np.searchsorted(self.keys, key, side="left")
        n = np.searchsorted(self.keys, key, side="right") - start
        q, key = np.repeat(q, n), np.repeat(key, n)
        e = np.repeat(start - np.cumsum(n) + n, n) + np.arange(len(q))   # the entries
        ent, elo, ehi, ei0 = self._per_entry()
        if skip is not None:
            keep = ~skip[ent[e]]
            q, e, key = q[keep], e[keep], key[keep]
        # the exact box test one axis at a time
        for d in range(3):
            la, ha = np.ascontiguousarray(qlo[:, d])[q], np.ascontiguousarray(qhi[:, d])[q]
            keep = (la <= ehi[d][e]) & (elo[d][e] <= ha)
            q, e, key = q[keep], e[keep], key[keep]
        # each couple kept in the one cell that holds the corner max(lo_q, lo_g) of their
        # overlap, which both enter (the floor of a maximum is the maximum of the floors;
        # a query box's floor clipped at -1 is below every entry's, and one that overlaps
        # an entered box is not clipped above)
        corner = np.maximum(i0[q, 0], ei0[0][e])
        for d in (1, 2):
            corner = corner * self.dims[d] + np.maximum(i0[q, d], ei0[d][e])
        once = corner == key
        return ok[q[once]], ent[e[once]]


class RestPairs:
    """A mesh at rest, counted once for the counters of many of its poses (:class:`PosedPairs`
    with ``rest=``): its self-intersecting pairs, its face boxes in a grid, and the pairs
    of faces whose boxes, grown by a millionth of the mesh's size, overlap.

    Parameters
    ----------
    vertices : (V, 3) float64
        The rest positions.
    faces : (F, 3) int64

    Attributes
    ----------
    pairs : (P, 2) int64
        :func:`self_intersecting_pairs` of the rest mesh.
    """

    def __init__(self, vertices, faces):
        v, f = _check_mesh_arrays(vertices, faces)
        self.vertices, self.faces = v.copy(), f
        finite = v[np.all(np.isfinite(v), axis=1)]
        #: the mesh's size, and a vertex nearer than ``tolerance`` to where a rigid motion
        #: puts it moved with it (rounding); the near pairs' boxes are grown by ``pad``
        self.size = float(np.ptp(finite, axis=0).max()) if len(finite) else 0.0
        self.tolerance = 1e-9 * self.size
        self.pad = 1e-6 * self.size
        self.lo, self.hi = _face_boxes(v, f)
        self.grid = _BoxGrid(self.lo, self.hi)
        self.near = candidate_pairs(v, f, pad=self.pad) if len(f) else np.zeros((0, 2), int)
        self.pairs = _crossing(v, f, _ordered(self.grid.pairs(), f))


class PosedPairs:
    """The self-intersecting pairs of several poses of one mesh, each pose counted once.

    The first pose given is counted in full (among ``among``); a later pose
    is counted from the pose already counted that it differs from least: a
    pair of faces neither moved keeps that pose's answer, and only the pairs
    with a moved face are tested again.  The faces away from the first pose
    (the region a correction or a contact step moves) are kept apart: the
    moved faces are looked up in a grid of the other faces, entered once at
    their first pose around that region, and paired among the faces away
    from the first pose in a grid of those alone.  The result is the pair
    set :func:`self_intersecting_pairs` gives, at a fraction of the cost when
    the poses differ in a small region: LBS and its Laplacian correction of a
    joint's neighbourhood, and the contact step's rounds on it
    (:mod:`.contact`), which share one counter with the guard.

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

    def __init__(self, faces, among=None, rest=None, motions=None):
        self.faces = np.asarray(faces, dtype=np.int64)
        self.among = None if among is None else np.asarray(among, dtype=bool)
        self._rest = rest
        self._motions = _distinct_motions(motions, rest.tolerance if rest else 0.0)
        self._base = None      # the first pose's vertices
        self._seen = []        # (vertices, pairs) of every pose counted
        # the faces away from the first pose (F,) bool, and the grid of the other faces'
        # boxes around them: (grid, its faces, the box it covers)
        self._away = None
        self._static = None
        self.n_tested = 0      # candidate pairs given to the narrow phase so far

    def __call__(self, vertices) -> np.ndarray:
        """(P, 2) int64: the pairs of ``vertices`` (V, 3), ``i < j``, sorted (a new array,
        or the one returned before for the same positions: do not change it in place)."""
        v = np.asarray(vertices, dtype=np.float64)
        f = self.faces
        if self._base is None:
            if self._rest is not None:
                if v.shape != self._rest.vertices.shape:
                    raise ValueError(f"vertices must have shape {self._rest.vertices.shape}, "
                                     f"got {v.shape}")
                pairs = self._from_rest(v)
            else:
                lo, hi = _face_boxes(v, f)
                pairs = self._test(v, _ordered(_BoxGrid(lo, hi, self.among).pairs(), f))
                self._base_boxes = (lo, hi)
            self._base = v.copy()
            self._seen.append((self._base, pairs))
            return pairs
        base = self._base
        if v.shape != base.shape:
            raise ValueError(f"vertices must have shape {base.shape}, got {v.shape}")
        # the counted pose this one differs from least
        best, moved, n_moved = None, None, 0
        for seen in self._seen:
            diff = _rows_differ(v, seen[0])
            n = int(np.count_nonzero(diff))
            if n == 0:
                return seen[1]
            if best is None or n < n_moved:
                best, moved, n_moved = seen, diff, n
        A = _of_faces(moved, f)                        # the faces it moved
        away = _of_faces(_rows_differ(v, base), f)
        if self._away is None or np.any(away & ~self._away):
            self._away = away if self._away is None else away | self._away
            self._static = None
        x_ids = np.flatnonzero(self._away)
        xlo, xhi = _face_boxes(v, f[x_ids])
        in_a = A[x_ids]
        a_ids, lo, hi = x_ids[in_a], xlo[in_a], xhi[in_a]
        if self._static is None or not _inside(lo, hi, self._static[2]):
            self._static = self._static_grid(xlo, xhi)
        grid, ids, _ = self._static
        # the moved faces against the faces at their first pose, and against those away
        # from it (where they are now), among which they are
        qa, g = grid.query(lo, hi)
        cand = np.concatenate([np.stack([a_ids[qa], ids[g]], axis=1),
                               x_ids[_BoxGrid(xlo, xhi, in_a).pairs()]])
        cand = _ordered(cand, f)
        if self.among is not None and len(cand):
            cand = cand[self.among[cand[:, 0]] | self.among[cand[:, 1]]]
        ref = best[1]
        kept = ref[~(A[ref[:, 0]] | A[ref[:, 1]])]
        pairs = np.concatenate([kept, self._test(v, cand)])
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        self._seen.append((v.copy(), pairs))
        return pairs

    def _static_grid(self, xlo, xhi):
        """(grid, faces, box): the faces not away from the first pose whose boxes there
        reach the box of the faces away from it, at the first pose and now (``xlo..xhi``),
        grown by a tenth of its size for later poses."""
        slo, shi = self._base_boxes
        box_lo = np.vstack([slo[self._away], xlo])
        box_hi = np.vstack([shi[self._away], xhi])
        ok = np.all(np.isfinite(box_lo) & np.isfinite(box_hi), axis=1)
        if not ok.any():
            box = (np.zeros(3), np.zeros(3))
        else:
            s_lo, s_hi = box_lo[ok].min(axis=0), box_hi[ok].max(axis=0)
            margin = 0.1 * float((s_hi - s_lo).max())
            box = (s_lo - margin, s_hi + margin)
        reach = (slo <= box[1]) & (shi >= box[0])
        ids = np.flatnonzero(~self._away & reach[:, 0] & reach[:, 1] & reach[:, 2])
        return _BoxGrid(slo[ids], shi[ids]), ids, box

    def _from_rest(self, v) -> np.ndarray:
        """The first pose's pairs from the rest mesh's (:class:`RestPairs`): a pair of faces
        at rest keeps its rest answer; a pair of faces that one of ``motions`` carries
        rigidly (to rounding) is tested only where the rest boxes, grown by the rest's
        ``pad``, overlap (an intersection is carried along with them); the others are
        looked up in the rest grid (against the faces at rest) and in a grid of the
        moved faces with a face that no single motion carries."""
        rest, f, among = self._rest, self.faces, self.among
        static = ~_rows_differ(v, rest.vertices)
        # each moved vertex's motion: the first that carries it, -1 for none
        motion = np.full(len(v), len(self._motions), dtype=np.int64)   # at rest: its own
        rows = np.flatnonzero(~static)
        motion[rows] = -1
        for k, T in enumerate(self._motions):
            off = np.abs(rest.vertices[rows] @ T[:, :3].T + T[:, 3] - v[rows]) <= \
                rest.tolerance
            carried = off[:, 0] & off[:, 1] & off[:, 2]
            motion[rows[carried & (motion[rows] < 0)]] = k
        m0, m1, m2 = motion[f[:, 0]], motion[f[:, 1]], motion[f[:, 2]]
        face_motion = np.where((m0 == m1) & (m1 == m2), m0, -1)
        still = face_motion == len(self._motions)
        found = []
        # carried faces among themselves: near at rest, and their boxes overlap now
        near = rest.near
        same = (face_motion[near[:, 0]] == face_motion[near[:, 1]]) & \
            (face_motion[near[:, 0]] >= 0) & ~still[near[:, 0]]
        cand = near[same]
        moving = ~still
        # the boxes now: those of the faces at rest are their rest boxes
        m_ids = np.flatnonzero(moving)
        lo, hi = rest.lo.copy(), rest.hi.copy()
        lo[m_ids], hi[m_ids] = _face_boxes(v, f[m_ids])
        over = (lo[cand[:, 0]] <= hi[cand[:, 1]]) & (lo[cand[:, 1]] <= hi[cand[:, 0]])
        found.append(cand[over[:, 0] & over[:, 1] & over[:, 2]])
        if among is not None:
            # a moved face pairs with a face in among: it is in among, or it reaches the
            # box of the faces in among at rest
            reach = among.copy()
            at_rest = still & among
            if at_rest.any():
                b_lo, b_hi = rest.lo[at_rest].min(axis=0), rest.hi[at_rest].max(axis=0)
                near_box = (lo <= b_hi) & (hi >= b_lo)
                reach |= near_box[:, 0] & near_box[:, 1] & near_box[:, 2]
            query = moving & reach
        else:
            query = moving
        # moved faces against the faces at rest
        q_ids = np.flatnonzero(query)
        qa, g = rest.grid.query(lo[q_ids], hi[q_ids], skip=moving)
        found.append(np.stack([q_ids[qa], g], axis=1))
        # moved faces of different motions (or of none) among themselves: each such pair
        # has a face of no motion or of another motion than the most common one
        fm = face_motion[m_ids]
        counts = np.bincount(fm[fm >= 0], minlength=1)
        other = (fm < 0) | (fm != int(np.argmax(counts)))
        if other.any():
            p = m_ids[_BoxGrid(lo[m_ids], hi[m_ids], other).pairs()]
            keep = (face_motion[p[:, 0]] != face_motion[p[:, 1]]) | (face_motion[p[:, 0]] < 0)
            found.append(p[keep])
        cand = _ordered(np.concatenate(found), f)
        kept = rest.pairs[still[rest.pairs[:, 0]] & still[rest.pairs[:, 1]]]
        if among is not None:
            cand = cand[among[cand[:, 0]] | among[cand[:, 1]]]
            kept = kept[among[kept[:, 0]] | among[kept[:, 1]]]
        pairs = np.concatenate([kept, self._test(v, cand)])
        self._base_boxes = (lo, hi)
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]

    def _test(self, v, cand) -> np.ndarray:
        self.n_tested += len(cand)
        return _crossing(v, self.faces, cand)


def _distinct_motions(motions, tol: float) -> list:
    """The rigid motions (K, 3, 4) given, each once (to ``tol``), without the identity."""
    out = []
    if motions is None:
        return out
    rest = np.zeros((3, 4))
    rest[:, :3] = np.eye(3)
    flat = np.unique(np.asarray(motions, dtype=np.float64).reshape(-1, 12), axis=0)
    for T in flat.reshape(-1, 3, 4):
        if np.all(np.isfinite(T)) and all(np.abs(T - u).max() > tol for u in [rest, *out]):
            out.append(T)
    return out


def _rows_differ(a, b) -> np.ndarray:
    """(V,) bool: the rows where (V, 3) ``a`` and ``b`` differ (three columns compared,
    no reduction over the short axis)."""
    ne = a != b
    return ne[:, 0] | ne[:, 1] | ne[:, 2]


def _of_faces(rows, f) -> np.ndarray:
    """(F,) bool: the faces with a vertex in the (V,) bool ``rows``."""
    return rows[f[:, 0]] | rows[f[:, 1]] | rows[f[:, 2]]


def _inside(lo, hi, box) -> bool:
    """Whether every finite box ``lo..hi`` lies inside ``box`` (lo, hi)."""
    ok = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
    return bool(np.all(lo[ok] >= box[0]) and np.all(hi[ok] <= box[1]))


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
