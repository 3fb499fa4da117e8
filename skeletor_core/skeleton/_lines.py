"""Polyline operators of 4.2.3 (smoothing) and 4.3 (Douglas-Peucker), as the skeleton uses them.

INTERIM: the sketch stage owns the reusable versions
(``skeletor_core/sketch/smoothing.py`` and ``topology.py``).  This module is
the small interface the skeleton stage calls; once those land it delegates to
them and keeps only the batching the skeleton needs.
"""

from __future__ import annotations

import numpy as np


def smooth_step(points: np.ndarray, prev_idx: np.ndarray, next_idx: np.ndarray,
                movable: np.ndarray, angle_deg: float, step: float, distance: float):
    """One sweep of the 4.2.3 operator over many polylines at once.

    A point whose angle ``v[i-1] v[i] v[i+1]`` is below theta and whose
    distance d to the chord ``v[i-1] v[i+1]`` is above epsilon moves by
    ``delta * d`` toward the chord ("if d > epsilon, we perform the smoothing
    operation at point v_i again": it is smoothed again in the next sweep).
    The sweep moves the points at even positions first and then the odd
    ones, so that no two neighbours move on the same stale chord (the order
    of a sequential pass).

    Parameters
    ----------
    points : (N, 3) float64
        All points of all polylines, concatenated.
    prev_idx, next_idx : (N,) int64
        Index of each point's predecessor and successor (ignored where not movable).
    movable : (N,) bool
        Interior points that may move (tips and fixed points are False).
    angle_deg : float
        theta.
    step : float
        delta, in (0, 1].
    distance : float
        epsilon, in the points' units.

    Returns
    -------
    new_points : (N, 3) float64
    moved : (N,) bool
    """
    out = np.array(points, dtype=np.float64, copy=True)
    moved_any = np.zeros(len(out), dtype=bool)
    parity = np.arange(len(out)) % 2
    shrink = 1.0 - step
    for half in (0, 1):
        sel = np.flatnonzero(movable & (parity == half))
        if len(sel) == 0:
            continue
        p = out[sel]
        a = out[prev_idx[sel]]
        b = out[next_idx[sel]]
        ab = b - a
        ab2 = np.einsum("ij,ij->i", ab, ab)
        t = np.einsum("ij,ij->i", p - a, ab) / np.where(ab2 > 0, ab2, 1.0)
        foot = a + np.clip(t, 0.0, 1.0)[:, None] * ab
        off = p - foot
        d = np.linalg.norm(off, axis=1)
        u = a - p
        w = b - p
        den = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)
        cosang = np.einsum("ij,ij->i", u, w) / np.maximum(den, 1e-300)
        ang = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
        move = (ang < angle_deg) & (d > distance) & (d > 0) & (den > 0)
        if not move.any():
            continue
        idx = sel[move]
        out[idx] = foot[move] + shrink * off[move]
        moved_any[idx] = True
    return out, moved_any


def douglas_peucker_splits(points: np.ndarray, angle_deg: float,
                           min_piece_fraction: float = 0.0) -> list:
    """Indices where 4.3's recursive Douglas-Peucker splits a polyline.

    The point farthest from the chord of a (sub)polyline splits it when the
    angle ``p_s p p_e`` there is below ``angle_deg``; both halves are checked
    again.  A split that would leave a piece shorter than
    ``min_piece_fraction`` of the whole polyline's length is not made.

    Parameters
    ----------
    points : (N, 3) float64

    Returns
    -------
    list of int
        Sorted interior indices (0 < i < N-1).
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        return []
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    min_len = min_piece_fraction * arc[-1]
    out = []
    stack = [(0, n - 1)]
    while stack:
        s, e = stack.pop()
        if e - s < 2:
            continue
        ps, pe = pts[s], pts[e]
        mid = pts[s + 1:e]
        chord = pe - ps
        cl = np.linalg.norm(chord)
        if cl > 0:
            dist = np.linalg.norm(np.cross(mid - ps, chord), axis=1) / cl
        else:
            dist = np.linalg.norm(mid - ps, axis=1)
        k = s + 1 + int(np.argmax(dist))
        u = ps - pts[k]
        w = pe - pts[k]
        den = np.linalg.norm(u) * np.linalg.norm(w)
        if den == 0:
            continue
        ang = np.degrees(np.arccos(np.clip(u @ w / den, -1.0, 1.0)))
        if ang < angle_deg and arc[k] - arc[s] >= min_len and arc[e] - arc[k] >= min_len:
            out.append(k)
            stack.append((s, k))
            stack.append((k, e))
    return sorted(out)
