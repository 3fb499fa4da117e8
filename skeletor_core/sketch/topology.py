"""Topology check by recursive Douglas-Peucker splitting (thesis 4.3, Figure 4-7).

A polyline with ends ``p_s`` and ``p_e`` is split at the point ``p`` farthest
from the line ``p_s p_e`` when the angle ``p_s p p_e`` is below a threshold
(100 degrees in the thesis: a user sees separate parts where a region bends
by about 90 degrees or more); each part is checked again the same way.  Minor
wobble never makes a far point with a small angle, so only the global bends
split.  The skeleton stage reuses :func:`douglas_peucker_split` on its 3D
bones (6.2.3).
"""

from __future__ import annotations

import numpy as np

from ._validate import check_polyline

__all__ = ["douglas_peucker_split", "split_polyline"]


def _arc_length(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def douglas_peucker_split(points, angle_deg: float = 100.0,
                          min_piece_fraction: float = 0.0) -> list:
    """Where to split a polyline into topologically separate pieces.

    Parameters
    ----------
    points : (N, D) float64
        The polyline, in order.
    angle_deg : float
        ``ang``: a piece is split at its farthest point from its chord when
        the angle there is below this (degrees, in (0, 180]).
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
    s = _arc_length(p)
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


def split_polyline(points, angle_deg: float = 100.0, min_piece_fraction: float = 0.0) -> list:
    """The pieces of :func:`douglas_peucker_split` as arrays (each ``(M, D)``, M >= 2)."""
    p = np.asarray(points, dtype=np.float64)
    return [p[a:b + 1].copy() for a, b in douglas_peucker_split(p, angle_deg,
                                                                min_piece_fraction)]
