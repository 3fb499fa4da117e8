"""Iterative polyline smoothing by angle and distance (thesis 4.2.3, Figure 4-6).

The same operation smooths sketched bones (4.2.3) and the bones the skeleton
stage extracts (6.2.3); the latter passes a ``constrain`` callback that keeps
the moved points inside the mesh and a ``fixed`` mask for its joints.
"""

from __future__ import annotations

import numpy as np

from ._validate import check_polyline

__all__ = ["smooth_polyline", "polyline_angles"]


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


def smooth_polyline(points, angle_deg: float = 160.0, step: float = 0.5,
                    distance: float = 0.0, max_iterations: int = 400,
                    fixed=None, constrain=None) -> np.ndarray:
    """Smooth a polyline the way 4.2.3 smooths a sketched bone.

    Every interior point ``v[i]`` whose angle ``a = angle v[i-1] v[i] v[i+1]``
    is below ``angle_deg`` (theta) moves toward the line ``v[i-1] v[i+1]``,
    along the perpendicular to it (the dotted green line of Figure 4-6), by
    ``step * d`` (delta * d), ``d`` being its distance to that line.  A point
    that is still farther than ``distance`` (epsilon) from its line is
    smoothed again in the next iteration; the loop stops when no point moves
    or after ``max_iterations`` iterations (400 in the thesis).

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
    if n < 3 or max_iterations == 0:
        return p
    movable = np.ones(n, dtype=bool)
    movable[[0, -1]] = False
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
    parities = [np.arange(1, n - 1, 2), np.arange(2, n - 1, 2)]
    parities = [idx[movable[idx]] for idx in parities]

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
