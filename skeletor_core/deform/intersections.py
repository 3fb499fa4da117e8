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


class PosedPairs:
    """The self-intersecting pairs of several poses of one mesh, each pose counted once.

    The first pose given is counted in full (among ``among``) and its face
    boxes are entered in a grid; a later pose is counted from the pose
    already counted that it differs from least: a pair of faces neither moved
    keeps that pose's answer, and only the pairs with a moved face are tested
    again, the moved faces' boxes looked up in the grid (those of the faces
    the first pose does not share, among themselves).  The result is the pair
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

    def __init__(self, faces, among=None):
        self.faces = np.asarray(faces, dtype=np.int64)
        self.among = None if among is None else np.asarray(among, dtype=bool)
        self._base = None      # (vertices, grid)
        # (rows moved from the base, their positions there, pairs, grid of the boxes of
        # the faces away from the base or None, those faces)
        self._seen = []
        self._incident = None  # (V + 1,) offsets and the faces of each vertex
        self.n_tested = 0      # candidate pairs given to the narrow phase so far

    def __call__(self, vertices) -> np.ndarray:
        """(P, 2) int64: the pairs of ``vertices`` (V, 3), ``i < j``, sorted (a new array,
        or the one returned before for the same positions: do not change it in place)."""
        v = np.asarray(vertices, dtype=np.float64)
        f = self.faces
        if self._base is None:
            lo, hi = _face_boxes(v, f)
            # the grid reaches a little past the selected faces, for the later poses'
            # moved faces (and is entered again in full when one moves out of it)
            margin = 0.0
            if self.among is not None and self.among.any():
                margin = 0.1 * float(np.ptp(np.r_[lo[self.among], hi[self.among]],
                                            axis=0).max())
            grid = _BoxGrid(lo, hi, self.among, margin)
            pairs = self._test(v, _ordered(grid.pairs(), f))
            self._base = (v.copy(), grid)
            self._seen.append((np.zeros(0, dtype=np.int64), np.zeros((0, 3)), pairs, None,
                               np.zeros(0, dtype=np.int64)))
            return pairs
        base, grid = self._base
        if v.shape != base.shape:
            raise ValueError(f"vertices must have shape {base.shape}, got {v.shape}")
        rows = np.flatnonzero(np.any(v != base, axis=1))
        vals = v[rows]
        # the counted pose this one differs from least, of those whose moved faces' boxes
        # are in a grid (or the first, which moved none)
        best, moved = None, None
        for seen in self._seen:
            diff = _moved_rows(rows, vals, seen[0], seen[1])
            if not len(diff):
                return seen[2]
            if (seen[3] is not None or not len(seen[0])) and (
                    moved is None or len(diff) < len(moved)):
                best, moved = seen, diff
        a_ids = self._faces_of(moved)
        d_ids = np.union1d(self._faces_of(rows), a_ids)
        A = np.zeros(len(f), dtype=bool)
        A[a_ids] = True
        D = np.zeros(len(f), dtype=bool)
        D[d_ids] = True
        ref_pairs = best[2]
        kept = ref_pairs[~(A[ref_pairs[:, 0]] | A[ref_pairs[:, 1]])]
        lo, hi = _face_boxes(v, f[a_ids])
        if not grid.covers(lo, hi):
            blo, bhi = _face_boxes(base, f)
            grid = _BoxGrid(blo, bhi)
            self._base = (base, grid)
        # the moved faces against the faces at their first pose, by the first grid
        qa, g = grid.query(lo, hi, skip=D)
        found = [np.stack([a_ids[qa], g], axis=1)]
        dgrid = None
        if len(a_ids) == len(d_ids):
            # every face away from the first pose moved: they pair among themselves, in
            # a grid kept for the poses counted from this one
            dgrid = _BoxGrid(lo, hi)
            found.append(a_ids[dgrid.pairs()])
        else:
            # against the others away from the first pose, in the grid of the pose counted
            # from (they are where they were there), and among themselves
            ref_grid, ref_ids = best[3], best[4]
            qa, g = ref_grid.query(lo, hi, skip=A[ref_ids])
            found.append(np.stack([a_ids[qa], ref_ids[g]], axis=1))
            found.append(a_ids[_box_pairs(lo, hi)])
        cand = _ordered(np.concatenate(found), f)
        if self.among is not None and len(cand):
            cand = cand[self.among[cand[:, 0]] | self.among[cand[:, 1]]]
        pairs = np.concatenate([kept, self._test(v, cand)])
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        self._seen.append((rows, vals, pairs, dgrid, d_ids))
        return pairs

    def _test(self, v, cand) -> np.ndarray:
        self.n_tested += len(cand)
        return _crossing(v, self.faces, cand)

    def _faces_of(self, rows) -> np.ndarray:
        """(K,) int64, ascending: the faces with a vertex in ``rows``."""
        if self._incident is None:
            flat = self.faces.ravel()
            order = np.argsort(flat, kind="stable")
            starts = np.searchsorted(flat[order], np.arange(len(self._base[0]) + 1))
            self._incident = (starts, order // 3)
        starts, faces = self._incident
        n = starts[rows + 1] - starts[rows]
        at = np.repeat(starts[rows] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
        return np.unique(faces[at])


def _moved_rows(rows, vals, seen_rows, seen_vals) -> np.ndarray:
    """The vertices where two poses differ, each given by the rows it moved from a common
    base (ascending) and their positions there."""
    if len(rows) == len(seen_rows) and np.array_equal(rows, seen_rows):
        return rows[np.any(vals != seen_vals, axis=1)]
    both, i, j = np.intersect1d(rows, seen_rows, assume_unique=True, return_indices=True)
    differ = both[np.any(vals[i] != seen_vals[j], axis=1)]
    only = np.setxor1d(rows, seen_rows, assume_unique=True)
    return np.union1d(differ, only)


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
