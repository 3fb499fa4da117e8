"""Polylines: arc length, closest points, sub-polylines, smoothing and Douglas-Peucker.

A polyline is an ``(N, D)`` float64 array of points in order.  The sketch
stage (ch. 4) and the skeleton stage (ch. 6) measure, cut, smooth and split
polylines the same way, so the tools live here once: the 4.2.3 smoothing
smooths sketched bones and skeleton bones (6.2.3), and the 4.3
Douglas-Peucker check splits strokes and places joints on skeleton bones.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "angle_at",
    "arc_lengths",
    "arc_position",
    "check_polyline",
    "closest_point",
    "closest_point_each",
    "closest_points",
    "closest_points_pruned",
    "cross_rows",
    "cut_at",
    "douglas_peucker_split",
    "insert_nearest",
    "plane_normal",
    "point_at_arc_length",
    "points_between",
    "polyline_angles",
    "polyline_distances",
    "polyline_length",
    "ray_closest",
    "resample",
    "segments_ray_closest",
    "simplify_polyline",
    "smooth_polyline",
    "split_polyline",
    "sub_polyline",
    "unit",
]


def check_polyline(points, angle_deg) -> np.ndarray:
    """``points`` as a new (N, D) float64 array, and ``angle_deg`` in (0, 180]."""
    p = np.array(points, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"points must have shape (N, D), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite (found NaN or infinity)")
    if not 0 < angle_deg <= 180:
        raise ValueError(f"angle_deg must be in (0, 180], got {angle_deg}")
    return p


# --------------------------------------------------------------------------- measuring


def arc_lengths(poly) -> np.ndarray:
    """(N,) float64: the arc length of every point from the first (0 for the first)."""
    p = np.asarray(poly, dtype=np.float64)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def polyline_length(poly) -> float:
    """The total length of a polyline (0 for fewer than two points)."""
    p = np.asarray(poly, dtype=np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def unit(vectors) -> np.ndarray:
    """Vectors (..., D) scaled to length 1 along the last axis; zero vectors stay zero."""
    v = np.asarray(vectors, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def plane_normal(points) -> np.ndarray:
    """(3,) unit normal of the least-squares plane through ``points`` (N, 3), N >= 3.

    The direction of least spread about the centroid (a boundary loop's plane:
    the axis of the limb it cuts); its sign is arbitrary.
    """
    p = np.asarray(points, dtype=np.float64)
    return np.linalg.svd(p - p.mean(axis=0), full_matrices=False)[2][2]


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (faster than ``np.cross`` for small rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


#: Elements of one (queries, segments) temporary at most: a polyline of tens of
#: thousands of points (a stroke that long) against as many queries is worked through in
#: blocks of queries, in bounded memory (this project's own bound, issue 14).
_BLOCK_ELEMENTS = 1 << 18


def _query_blocks(n_queries: int, n_segments: int):
    """Slices of the queries, each small enough for :data:`_BLOCK_ELEMENTS`."""
    step = max(1, _BLOCK_ELEMENTS // max(1, n_segments))
    return [slice(i, i + step) for i in range(0, max(n_queries, 1), step)]


def _feet(poly: np.ndarray, q: np.ndarray):
    """Foot of every query on every segment: ``(foot (Q, S, D), t (Q, S), dist (Q, S))``."""
    a = poly[:-1]
    ab = poly[1:] - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    rel = q[:, None, :] - a[None]
    t = np.clip(np.einsum("qij,ij->qi", rel, ab) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    return foot, t, np.linalg.norm(foot - q[:, None, :], axis=2)


def closest_point(poly, q):
    """Closest point on a polyline to one point ``q``.

    Parameters
    ----------
    poly : (N, D) float64, N >= 1
    q : (D,) float64

    Returns
    -------
    point : (D,) float64
    segment : int
        Index ``i`` of the segment ``poly[i] -> poly[i+1]`` (0 for N == 1).
    t : float
        Position along that segment, 0..1.
    distance : float
    """
    poly = np.asarray(poly, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if len(poly) == 1:
        return poly[0].copy(), 0, 0.0, float(np.linalg.norm(poly[0] - q))
    foot, t, d = _feet(poly, q[None])
    i = int(np.argmin(d[0]))
    return foot[0, i], i, float(t[0, i]), float(d[0, i])


def closest_point_each(polylines, q) -> list:
    """:func:`closest_point` of one point ``q`` on each of several polylines, at once.

    The same answers as ``[closest_point(p, q) for p in polylines]``, value for
    value, from one pass over all their segments (an iteration that asks it of
    a few short polylines many times is spared most of numpy's per-call cost).

    Parameters
    ----------
    polylines : sequence of (N_i, D) float64, N_i >= 1
    q : (D,) float64

    Returns
    -------
    list of (point (D,), segment int, t float, distance float)
    """
    polys = [np.asarray(p, dtype=np.float64) for p in polylines]
    q = np.asarray(q, dtype=np.float64)
    many = [p for p in polys if len(p) > 1]
    if many:
        # _feet on the segments of all of them end to end; the joins between two (from
        # one's last point to the next one's first) are never read
        cat = np.concatenate(many)
        foot, t, d = _feet(cat, q[None])
        foot, t, d = foot[0], t[0], d[0]
    out, start = [], 0
    for p in polys:
        if len(p) == 1:
            out.append(closest_point(p, q))
            continue
        n = len(p) - 1
        i = int(np.argmin(d[start:start + n]))
        out.append((foot[start + i], i, float(t[start + i]), float(d[start + i])))
        start += n + 1
    return out


def closest_points(poly, queries):
    """The closest point of a polyline to each query point.

    Parameters
    ----------
    poly : (N, D) float64
        N >= 1.
    queries : (Q, D) float64

    Returns
    -------
    points : (Q, D) float64
    arc : (Q,) float64
        Arc-length position of each closest point along ``poly``.
    distance : (Q,) float64
    """
    poly = np.asarray(poly, dtype=np.float64)
    q = np.asarray(queries, dtype=np.float64).reshape(-1, poly.shape[1])
    if len(poly) == 1:
        d = np.linalg.norm(q - poly[0], axis=1)
        return np.repeat(poly, len(q), axis=0), np.zeros(len(q)), d
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    points, arc, dist = np.empty_like(q), np.empty(len(q)), np.empty(len(q))
    for b in _query_blocks(len(q), len(seg)):
        foot, t, d = _feet(poly, q[b])
        j = np.argmin(d, axis=1)
        rows = np.arange(len(j))
        points[b], arc[b], dist[b] = foot[rows, j], s[j] + t[rows, j] * seg[j], d[rows, j]
    return points, arc, dist


#: Below this many (query, segment) pairs :func:`closest_points_pruned` does what
#: :func:`closest_points` does, every pair: building its tree would cost more than it
#: saves (this project's own bound, issue 12).
_PRUNE_MIN_PAIRS = 1 << 14
#: Balls each query of :func:`closest_points_pruned` asks its KD-tree for, then again
#: if as many are near (this project's own; a query with more balls near it tries every
#: segment).
_PRUNE_NEIGHBOURS = (16, 64)


def _pruning_samples(poly: np.ndarray):
    """Points along each segment of ``poly`` and the radius of a ball about each that
    holds its stretch of the segment: ``(points (M, D), radius (M,), segment (M,))``.

    Each segment is cut into pieces no longer than the mean segment, so that one long
    segment beside short ones does not make every ball large; a piece's point is its
    middle and its radius half its length.
    """
    a = poly[:-1]
    ab = poly[1:] - a
    ln = np.linalg.norm(ab, axis=1)
    step = float(ln.mean())
    n = np.ones(len(ln), np.int64)
    if step > 0:
        n = np.maximum(np.ceil(ln / step), 1).astype(np.int64)
    seg = np.repeat(np.arange(len(ln)), n)
    first = np.cumsum(n) - n
    frac = (np.arange(len(seg)) - first[seg] + 0.5) / n[seg]
    return a[seg] + frac[:, None] * ab[seg], 0.5 * ln[seg] / n[seg], seg


def closest_points_pruned(poly, queries):
    """:func:`closest_points`, value for value, without trying every segment for every query.

    The same ``(points, arc, distance)``, bit for bit, ties going to the lower segment as
    there: only the segments that can hold a query's closest point are tried, with the
    same arithmetic.  Each segment is covered by balls (:func:`_pruning_samples`); the
    nearest ball centre to a query bounds its distance to the polyline from above,
    ``d_up``, and a segment is tried only if one of its balls comes within ``d_up`` of the
    query (its centre within ``d_up`` plus its radius), with a margin far above the
    rounding of these distances.  A KD-tree of the centres gives each query its 16 nearest
    (:data:`_PRUNE_NEIGHBOURS`), then 64 if all 16 are that near; a query with still more
    balls that near (the centre of a ring) tries every segment.  So the faces around a
    bone of ``S`` segments try a few of them each, not ``S``.  For few pairs it is
    :func:`closest_points` itself, as for non-finite input.

    Parameters and returns: as :func:`closest_points`.
    """
    from scipy.spatial import cKDTree

    poly = np.asarray(poly, dtype=np.float64)
    q = np.asarray(queries, dtype=np.float64).reshape(-1, poly.shape[1])
    n_seg = len(poly) - 1
    if (n_seg < 1 or len(q) == 0 or len(q) * n_seg < _PRUNE_MIN_PAIRS
            or not np.isfinite(poly).all() or not np.isfinite(q).all()):
        return closest_points(poly, q)
    # the same segment lengths, arc lengths and squared lengths as closest_points / _feet
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    a = poly[:-1]
    ab = poly[1:] - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    denom = np.where(ab2 > 0, ab2, 1.0)
    centre, radius, owner = _pruning_samples(poly)
    # every distance here is rounded by a few ulps of the coordinates' magnitude: a
    # margin of 1e-9 of it keeps every segment that can tie for the minimum
    margin = 1e-9 * (float(np.abs(poly).max()) + float(np.abs(q).max()) + float(s[-1]))
    tree = cKDTree(centre)
    reach = float(radius.max()) + 2 * margin
    qi, j, todo = [], [], np.arange(len(q))
    for k in _PRUNE_NEIGHBOURS:
        k = min(k, len(centre))
        dist, idx = tree.query(q[todo], k=k)
        dist, idx = dist.reshape(len(todo), k), idx.reshape(len(todo), k)
        d_up = dist[:, :1]
        # a query whose k-th centre is still near enough may have more balls to try: it
        # asks for more of them, at last it tries every segment
        more = (dist[:, -1] <= d_up[:, 0] + reach) & (k < len(centre))
        # a ball that can hold a closest point: its centre within d_up + its radius
        row, col = np.nonzero((dist - radius[idx] <= d_up + 2 * margin) & ~more[:, None])
        qi.append(todo[row])
        j.append(owner[idx[row, col]])
        todo = todo[more]
        if len(todo) == 0:
            break
    qi, j = np.concatenate(qi), np.concatenate(j)
    order = np.argsort(qi, kind="stable")  # by query, then by ball
    qi, j = qi[order], j[order]
    # _feet's arithmetic on these pairs alone
    qp, aj, abj = q[qi], a[j], ab[j]
    t = np.clip(np.einsum("pj,pj->p", qp - aj, abj) / denom[j], 0.0, 1.0)
    foot = aj + t[:, None] * abj
    d = np.linalg.norm(foot - qp, axis=1)
    # per query the least distance, at the lowest segment among equals (np.argmin's tie)
    points, arc, dist_ = np.empty_like(q), np.empty(len(q)), np.empty(len(q))
    if len(qi):
        first = np.r_[True, qi[1:] != qi[:-1]]
        starts, group = np.flatnonzero(first), np.cumsum(first) - 1
        tie = d == np.minimum.reduceat(d, starts)[group]
        low_j = np.minimum.reduceat(np.where(tie, j, n_seg), starts)[group]
        pick = np.flatnonzero(tie & (j == low_j))
        pick = pick[np.r_[True, qi[pick][1:] != qi[pick][:-1]]]
        done = qi[pick]
        points[done], arc[done], dist_[done] = (foot[pick], s[j[pick]] + t[pick] * seg[j[pick]],
                                                d[pick])
    if len(todo):
        points[todo], arc[todo], dist_[todo] = closest_points(poly, q[todo])
    return points, arc, dist_


def polyline_distances(poly, queries) -> np.ndarray:
    """(Q,) distance of each query point to the polyline ``poly`` (N, D)."""
    poly = np.asarray(poly, dtype=np.float64)
    q = np.asarray(queries, dtype=np.float64).reshape(-1, poly.shape[1])
    if len(poly) == 1:
        return np.linalg.norm(q - poly[0], axis=1)
    out = np.empty(len(q))
    for b in _query_blocks(len(q), len(poly) - 1):
        out[b] = _feet(poly, q[b])[2].min(axis=1)
    return out


def arc_position(poly, point) -> float:
    """Arc length along a polyline of its point nearest ``point``."""
    poly = np.asarray(poly, dtype=np.float64)
    _, seg, t, _ = closest_point(poly, point)
    lengths = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    return float(lengths[:seg].sum() + t * lengths[seg]) if len(lengths) else 0.0


def point_at_arc_length(poly, s) -> np.ndarray:
    """The points of ``poly`` at arc lengths ``s`` (clamped to its ends).

    Returns ``(Q, D)`` for an array ``s`` and ``(D,)`` for a scalar.
    """
    poly = np.asarray(poly, dtype=np.float64)
    arc = arc_lengths(poly)
    scalar = np.ndim(s) == 0
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=np.float64)), 0.0, arc[-1])
    out = np.stack([np.interp(s, arc, poly[:, k]) for k in range(poly.shape[1])], axis=1)
    return out[0] if scalar else out


def sub_polyline(poly, s0: float, s1: float) -> np.ndarray:
    """(M, D) float64: the part of ``poly`` between arc lengths ``s0 <= s1``, M >= 2.

    It starts and ends at the interpolated points at ``s0`` and ``s1`` and
    keeps the original nodes strictly between them.
    """
    poly = np.asarray(poly, dtype=np.float64)
    arc = arc_lengths(poly)
    s0, s1 = float(np.clip(s0, 0, arc[-1])), float(np.clip(s1, 0, arc[-1]))
    inner = poly[(arc > s0) & (arc < s1)]
    ends = point_at_arc_length(poly, [s0, s1])
    return np.vstack([ends[:1], inner, ends[1:]])


def points_between(poly, s0: float, s1: float) -> np.ndarray:
    """The polyline's own points strictly between arc lengths ``s0 < s1``.

    A point within a rounding (``1e-9`` of the polyline's length) of ``s0`` or ``s1``
    is at that end, not between: an end given as a point's arc position
    (:func:`arc_position`) of the polyline's own vertex comes out a rounding either
    side of the vertex's arc length, depending on how the model is turned or scaled.
    """
    poly = np.asarray(poly, dtype=np.float64)
    arc = arc_lengths(poly)
    tol = 1e-9 * arc[-1] if len(arc) else 0.0
    return poly[(arc > s0 + tol) & (arc < s1 - tol)].copy()


def cut_at(poly, point) -> np.ndarray:
    """The polyline from its start up to its point nearest ``point`` (that point last)."""
    poly = np.asarray(poly, dtype=np.float64)
    if len(poly) < 2:
        return poly
    c, seg, t, _ = closest_point(poly, point)
    if seg == len(poly) - 2 and t >= 1.0:
        return poly
    head = poly[:seg + 1]
    if np.linalg.norm(c - head[-1]) > 1e-9 * (np.ptp(poly, axis=0).max() + 1e-300):
        head = np.vstack([head, c[None]])
    return head


def insert_nearest(poly, point) -> tuple:
    """The polyline with its point nearest ``point`` made a vertex, and that
    vertex's index (an existing vertex when the nearest point is one)."""
    poly = np.asarray(poly, dtype=np.float64)
    c, seg, t, _ = closest_point(poly, point)
    seglen = float(np.linalg.norm(poly[seg + 1] - poly[seg])) if len(poly) > 1 else 0.0
    if t * seglen <= 1e-9 * max(seglen, 1e-300) or t <= 1e-6:
        return poly, seg
    if t >= 1 - 1e-6:
        return poly, seg + 1
    return np.vstack([poly[:seg + 1], c[None], poly[seg + 1:]]), seg + 1


def ray_closest(poly, origin, direction) -> tuple:
    """The point of a polyline (N >= 2) nearest a ray's line, and its distance to it."""
    poly = np.asarray(poly, dtype=np.float64)
    point, _, dist = segments_ray_closest(poly[:-1], poly[1:], origin, direction)
    k = int(np.argmin(dist))
    return point[k], float(dist[k])


def segments_ray_closest(a, b, origin, direction) -> tuple:
    """The point of each segment ``a[i] -> b[i]`` nearest a ray's line.

    Parameters
    ----------
    a, b : (S, 3) float64
    origin, direction : (3,) float64
        The ray (``direction`` need not be unit length).

    Returns
    -------
    points : (S, 3) float64
    t : (S,) float64
        Position of each point along its segment, 0..1.
    distance : (S,) float64
        Distance of each point to the ray's line.
    """
    a = np.asarray(a, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    ab = np.asarray(b, dtype=np.float64) - a
    # distance to the line of points a + t ab: minimise |(I - d d^T)(a + t ab - o)|
    pa = (a - o) - np.outer((a - o) @ d, d)
    pab = ab - np.outer(ab @ d, d)
    den = np.einsum("ij,ij->i", pab, pab)
    t = np.clip(-np.einsum("ij,ij->i", pa, pab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    t = np.where(den > 0, t, 0.0)
    r = pa + t[:, None] * pab
    return a + t[:, None] * ab, t, np.linalg.norm(r, axis=1)


def resample(points, max_step: float) -> np.ndarray:
    """Insert points along a polyline so no two neighbours are farther apart.

    Parameters
    ----------
    points : (N, D) float64
        In order.
    max_step : float
        Largest allowed distance between consecutive output points, > 0.

    Returns
    -------
    (M, D) float64
        The original points (consecutive repeats removed) with evenly spaced
        points inserted on every longer segment.
    """
    if not max_step > 0:
        raise ValueError(f"max_step must be > 0, got {max_step}")
    p = np.asarray(points, dtype=np.float64)
    p = p.reshape(-1, p.shape[-1] if p.ndim > 1 else 2)
    if len(p) > 1:
        keep = np.concatenate([[True], np.any(np.diff(p, axis=0) != 0, axis=1)])
        p = p[keep]
    if len(p) < 2:
        return p.copy()
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    n_sub = np.maximum(1, np.ceil(seg / max_step - 1e-9).astype(np.int64))
    seg_of = np.repeat(np.arange(len(seg)), n_sub)
    k = np.arange(n_sub.sum()) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    t = k / n_sub[seg_of]
    out = p[seg_of] + t[:, None] * (p[seg_of + 1] - p[seg_of])
    return np.vstack([out, p[-1:]])


# --------------------------------------------------------------------------- angles, smoothing


def polyline_angles(points) -> np.ndarray:
    """The angle at every interior point, in degrees.

    Parameters
    ----------
    points : (N, D) float64

    Returns
    -------
    (N - 2,) float64
        ``angle(v[i-1] - v[i], v[i+1] - v[i])`` for ``i = 1..N-2``: 180 on a
        straight line, small at a sharp spike; NaN where a neighbour
        coincides with the point.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return np.zeros(0)
    u = p[:-2] - p[1:-1]
    w = p[2:] - p[1:-1]
    nu = np.linalg.norm(u, axis=1)
    nw = np.linalg.norm(w, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.einsum("ij,ij->i", u, w) / (nu * nw)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def angle_at(poly, k: int) -> float:
    """The angle at ``poly[k]`` between the polyline's two ends, in degrees (180 if
    an end coincides with it)."""
    u = poly[0] - poly[k]
    w = poly[-1] - poly[k]
    den = np.linalg.norm(u) * np.linalg.norm(w)
    return float(np.degrees(np.arccos(np.clip(u @ w / den, -1.0, 1.0)))) if den > 0 else 180.0


def smooth_polyline(points, angle_deg: float = 160.0, step: float = 0.5,
                    distance: float = 0.0, max_iterations: int = 400,
                    fixed=None, constrain=None, pieces=None) -> np.ndarray:
    """Smooth a polyline the way 4.2.3 smooths a sketched bone (Figure 4-6).

    Every interior point ``v[i]`` whose angle ``a = angle v[i-1] v[i] v[i+1]``
    is below ``angle_deg`` (theta) moves toward the line ``v[i-1] v[i+1]``,
    along the perpendicular to it, by ``step * d`` (delta * d), ``d`` being
    its distance to that line.  A point that is still farther than
    ``distance`` (epsilon) from its line is smoothed again in the next
    iteration; the loop stops when no point moves or after
    ``max_iterations`` iterations (400 in the thesis).

    The two ends never move.  One iteration treats the odd interior points,
    then the even ones (a red-black sweep: each point sees its neighbours'
    newest positions, as in the thesis' point-by-point loop, and the update
    stays stable for any ``step`` in (0, 1]).

    Parameters
    ----------
    points : (N, D) float64
        The polyline, in order.
    angle_deg : float
        theta, in degrees, in (0, 180].
    step : float
        delta, in (0, 1].
    distance : float
        epsilon, >= 0, in the units of ``points``.
    max_iterations : int
        >= 0.
    fixed : (N,) bool or sequence of int, optional
        Points that must not move (besides the two ends).
    constrain : callable, optional
        ``constrain(candidate, previous, index) -> accepted``, all ``(M, D)``
        but ``index`` ``(M,)``: called with the proposed new positions of
        the points about to move, their current positions and their indices;
        it returns the positions to use (e.g. ``previous`` for a candidate
        outside the mesh, or the candidate pulled back inside).
    pieces : sequence of int, optional
        Sizes of consecutive polylines ``points`` holds end to end (summing to
        N): each is smoothed on its own, with its own two ends fixed, exactly
        as one call per piece would (a piece that has stopped moving stays as
        it is while the others go on), in one pass over all of them.

    Returns
    -------
    (N, D) float64
        The smoothed polyline (a new array).
    """
    p = check_polyline(points, angle_deg)
    if not 0 < step <= 1:
        raise ValueError(f"step must be in (0, 1], got {step}")
    if not distance >= 0:
        raise ValueError(f"distance must be >= 0, got {distance}")
    if int(max_iterations) != max_iterations or max_iterations < 0:
        raise ValueError(f"max_iterations must be a non-negative integer, got {max_iterations}")
    n = len(p)
    if pieces is None:
        sizes = np.array([n], dtype=np.int64)
    else:
        sizes = np.asarray(pieces, dtype=np.int64).ravel()
        if (sizes.size and sizes.min() < 1) or sizes.sum() != n:
            raise ValueError(f"pieces must be positive sizes summing to {n}, got {sizes}")
    if n < 3 or max_iterations == 0:
        return p
    # each point's index within its piece; a piece's two ends never move
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    local = np.arange(n) - np.repeat(start, sizes)
    movable = (local > 0) & (local < np.repeat(sizes, sizes) - 1)
    if fixed is not None:
        fx = np.asarray(fixed)
        if fx.dtype == bool:
            if fx.shape != (n,):
                raise ValueError(f"fixed must have shape ({n},) as a mask, got {fx.shape}")
            movable &= ~fx
        else:
            fx = fx.astype(np.int64).ravel()
            if fx.size and (fx.min() < -n or fx.max() >= n):
                raise ValueError(f"fixed indices must lie in 0..{n - 1}")
            movable[fx] = False
    cos_theta = np.cos(np.radians(angle_deg))
    # the odd interior points of every piece, then the even ones
    parities = [np.flatnonzero(movable & (local % 2 == 1)),
                np.flatnonzero(movable & (local % 2 == 0))]

    for it in range(int(max_iterations)):
        moved_any = False
        for idx in parities:
            if len(idx) == 0:
                continue
            a, b, c = p[idx - 1], p[idx], p[idx + 1]
            u, w = a - b, c - b
            nu = np.linalg.norm(u, axis=1)
            nw = np.linalg.norm(w, axis=1)
            ok = (nu > 0) & (nw > 0)
            cos_a = np.full(len(idx), 1.0)
            cos_a[ok] = np.einsum("ij,ij->i", u[ok], w[ok]) / (nu[ok] * nw[ok])
            # foot of the perpendicular from b on the line a-c (a itself if a == c)
            chord = c - a
            l2 = np.einsum("ij,ij->i", chord, chord)
            s = np.divide(np.einsum("ij,ij->i", b - a, chord), l2, out=np.zeros(len(idx)),
                          where=l2 > 0)
            foot = a + s[:, None] * chord
            to_line = foot - b
            d = np.linalg.norm(to_line, axis=1)
            move = ok & (cos_a > cos_theta) & (d > 0)
            if it > 0:
                move &= d > distance
            if not move.any():
                continue
            sel = idx[move]
            cand = b[move] + step * to_line[move]
            if constrain is not None:
                cand = np.asarray(constrain(cand, b[move].copy(), sel), dtype=np.float64)
                if cand.shape != (len(sel), p.shape[1]):
                    raise ValueError(f"constrain must return shape {(len(sel), p.shape[1])}, "
                                     f"got {cand.shape}")
            if np.any(cand != p[sel]):
                moved_any = True
            p[sel] = cand
        if not moved_any:
            break
    return p


# --------------------------------------------------------------------------- Douglas-Peucker


def douglas_peucker_split(points, angle_deg: float = 100.0,
                          min_piece_fraction: float = 0.0) -> list:
    """Where to split a polyline into topologically separate pieces (4.3, Figure 4-7).

    A polyline with ends ``p_s`` and ``p_e`` is split at the point ``p``
    farthest from the line ``p_s p_e`` when the angle ``p_s p p_e`` is below
    ``angle_deg`` (100 degrees in the thesis: a user sees separate parts
    where a region bends by about 90 degrees or more); each piece is checked
    again the same way.  Minor wobble never makes a far point with a small
    angle, so only the global bends split.

    Parameters
    ----------
    points : (N, D) float64
        The polyline, in order.
    angle_deg : float
        ``ang``, in (0, 180].
    min_piece_fraction : float
        Split points are only looked for where both new pieces are at least
        this fraction of the whole polyline's length long, in [0, 0.5).
        A hook at a stroke's end is then not a bone of its own, and it does
        not hide a real bend elsewhere in the piece either.

    Returns
    -------
    list of (int, int)
        ``(first, last)`` point indices of each piece, inclusive, in order;
        neighbouring pieces share their split point.  ``[(0, N-1)]`` when
        nothing splits.
    """
    p = check_polyline(points, angle_deg)
    if not 0 <= min_piece_fraction < 0.5:
        raise ValueError(f"min_piece_fraction must be in [0, 0.5), got {min_piece_fraction}")
    n = len(p)
    if n < 3:
        return [(0, max(n - 1, 0))]
    s = arc_lengths(p)
    min_len = min_piece_fraction * s[-1]
    cos_limit = np.cos(np.radians(angle_deg))
    pieces = []
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        k = _split_point(p, s, a, b, min_len, cos_limit)
        if k is None:
            pieces.append((a, b))
        else:
            # the later half first on the stack's bottom so pieces come out in order
            stack.append((k, b))
            stack.append((a, k))
    return pieces


def _split_point(p, s, a, b, min_len, cos_limit):
    """The index where piece ``a..b`` splits, or None."""
    if b - a < 2:
        return None
    cand = np.arange(a + 1, b)
    cand = cand[(s[cand] - s[a] >= min_len) & (s[b] - s[cand] >= min_len)]
    if len(cand) == 0:
        return None
    ps, pe = p[a], p[b]
    chord = pe - ps
    l2 = chord @ chord
    rel = p[cand] - ps
    if l2 > 0:
        t = rel @ chord / l2
        dist = np.linalg.norm(rel - t[:, None] * chord, axis=1)
    else:  # a closed loop: the farthest point from the shared end
        dist = np.linalg.norm(rel, axis=1)
    k = int(cand[np.argmax(dist)])
    u, w = ps - p[k], pe - p[k]
    nu, nw = np.linalg.norm(u), np.linalg.norm(w)
    if nu == 0 or nw == 0:
        return None
    # angle < ang  <=>  cos(angle) > cos(ang)
    return k if (u @ w) / (nu * nw) > cos_limit else None


def simplify_polyline(points, tolerance) -> np.ndarray:
    """Indices of the points Ramer-Douglas-Peucker keeps within ``tolerance``.

    The first and last points are kept; a piece between two kept points
    keeps its point farthest from their segment while that lies farther
    than ``tolerance`` (a scalar, or one value per point), so the kept
    points trace the polyline's corners and curves and drop its straight
    runs.  Returns ``(K,)`` int64 indices, increasing.
    """
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n < 3:
        return np.arange(n, dtype=np.int64)
    tol = np.broadcast_to(np.asarray(tolerance, dtype=np.float64), (n,))
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        d = polyline_distances(p[[a, b]], p[a + 1:b])
        k = int(np.argmax(d - tol[a + 1:b]))
        if d[k] > tol[a + 1 + k]:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.flatnonzero(keep)


def split_polyline(points, angle_deg: float = 100.0, min_piece_fraction: float = 0.0) -> list:
    """The pieces of :func:`douglas_peucker_split` as arrays (each ``(M, D)``, M >= 2)."""
    p = np.asarray(points, dtype=np.float64)
    return [p[a:b + 1].copy() for a, b in douglas_peucker_split(p, angle_deg,
                                                                min_piece_fraction)]
