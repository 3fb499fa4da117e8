"""Projecting a screen stroke into the mesh (thesis 4.2.1-4.2.2, footnote 4).

Each stroke point is cast as a ray under the stroke's camera (orthographic or
perspective, ``spec/sketch-format.md``).  Every surface hit of every ray is
found with the mesh's ray engine (Embree through trimesh when ``embreex`` is
installed) and sorted along the ray; the first two distinct hits are the two
*layers* of the thesis (the blue segments of Figures 4-1 and 4-2).  The point
of the sketched bone is the middle of the two layers, and the distance between
them is the point's layer distance ``d``.

The layer distances of one sketched bone are then checked against a
"suitable distance" found by the reference-count vote of 4.2.2: a point whose
``d`` is clearly larger than it (the ray left the limb and went on through
the body behind, Figure 4-3) loses its second layer and is re-placed from its
front layer (Figure 4-4).

Rays that miss the mesh are dropped and the stroke is split where a gap
appears: where rays miss, and where the stroke slides from one part onto
another lying wholly in front of or behind it (the spans between the first
two layers of neighbouring rays do not overlap, :func:`depth_breaks`); each
run of consecutive hitting rays becomes its own sketched bone.  The seed
triangles of a run (footnote 4) are the faces its rays hit in the first two
layers (only the front one for a re-placed point, whose second layer was
removed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import Camera, Mesh

__all__ = [
    "ProjectedRun",
    "resample_screen_points",
    "surface_hits",
    "first_two_layers",
    "suitable_distance",
    "depth_breaks",
    "slope_breaks",
    "hit_runs",
    "project_screen_points",
]


@dataclass(frozen=True, eq=False)
class ProjectedRun:
    """One run of consecutive hitting rays of a stroke, placed inside the mesh.

    Attributes
    ----------
    points : (N, 3) float64
        The middle of the first two layers (or the re-placed point) per ray.
    layer_distance : (N,) float64
        ``d`` after the correction of 4.2.2 (the suitable distance for a
        re-placed point).
    front_faces, back_faces : (N,) int64
        The face of the first and second layer of each ray; ``-1`` where the
        second layer was removed or is missing.
    replaced : (N,) bool
        True where the point was re-placed from its front layer.
    suitable_distance : float
        The distance the vote chose for this run.
    screen_index : (N,) int64
        Index of each point among the resampled screen points of the stroke.
    stroke_points : int
        How many resampled screen points the whole stroke has.
    """

    points: np.ndarray
    layer_distance: np.ndarray
    front_faces: np.ndarray
    back_faces: np.ndarray
    replaced: np.ndarray
    suitable_distance: float
    screen_index: np.ndarray
    stroke_points: int = 0

    def seed_faces(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """(K,) int64: sorted unique first-two-layer faces of points ``start:stop``."""
        f = np.concatenate([self.front_faces[start:stop], self.back_faces[start:stop]])
        return np.unique(f[f >= 0])


def resample_screen_points(points, max_step: float) -> np.ndarray:
    """Insert points along a screen polyline so no two neighbours are farther apart.

    Parameters
    ----------
    points : (N, 2) float64
        Pixel coordinates in drawing order.
    max_step : float
        Largest allowed distance between consecutive output points, pixels.

    Returns
    -------
    (M, 2) float64
        The original points (consecutive repeats removed) with evenly spaced
        points inserted on every longer segment.
    """
    if not max_step > 0:
        raise ValueError(f"max_step must be > 0, got {max_step}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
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


def surface_hits(mesh: Mesh, origins, directions, engine=None):
    """Every surface hit of every ray, sorted by ray then by distance along it.

    Parameters
    ----------
    mesh : Mesh
    origins, directions : (N, 3) float64
        Rays; directions need not be unit length.
    engine : trimesh ray intersector, optional
        Defaults to ``mesh.trimesh().ray`` (Embree when ``embreex`` is
        installed, built once per mesh and cached).

    Returns
    -------
    ray : (H,) int64
        The ray of each hit.
    distance : (H,) float64
        Distance from the ray's origin along its unit direction.
    face : (H,) int64
        The face hit.
    """
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins and directions must have the same shape (N, 3), got "
                         f"{origins.shape} and {directions.shape}")
    empty = (np.zeros(0, np.int64), np.zeros(0, np.float64), np.zeros(0, np.int64))
    if len(origins) == 0 or mesh.n_faces == 0:
        return empty
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    if engine is None:
        engine = mesh.trimesh().ray
    face, ray, loc = engine.intersects_id(origins, directions, multiple_hits=True,
                                          return_locations=True)
    if len(ray) == 0:
        return empty
    ray = np.asarray(ray, dtype=np.int64)
    face = np.asarray(face, dtype=np.int64)
    dist = np.einsum("ij,ij->i", np.asarray(loc) - origins[ray], directions[ray])
    order = np.lexsort((dist, ray))
    return ray[order], dist[order], face[order]


def first_two_layers(n_rays: int, ray, distance, face, tolerance: float):
    """The first two distinct surface layers of each ray (footnote 4).

    Parameters
    ----------
    n_rays : int
    ray, distance, face : (H,) arrays
        Hits sorted by ray then distance (:func:`surface_hits`).
    tolerance : float
        Hits of one ray closer than this along it are one layer (a ray
        through an edge reports both faces at the same distance).

    Returns
    -------
    t : (n_rays, 2) float64
        Distance of the first and second layer, NaN where missing.
    f : (n_rays, 2) int64
        Their faces, -1 where missing.
    """
    t = np.full((n_rays, 2), np.nan)
    f = np.full((n_rays, 2), -1, dtype=np.int64)
    if len(ray) == 0:
        return t, f
    new_ray = np.concatenate([[True], ray[1:] != ray[:-1]])
    # a hit starts a new layer when it is the ray's first or clearly behind the previous hit
    new_layer = new_ray | np.concatenate([[True], np.diff(distance) > tolerance])
    layer_no = np.cumsum(new_layer)  # global layer counter
    first_layer_of_ray = np.maximum.accumulate(np.where(new_ray, layer_no, 0))
    rank = layer_no - first_layer_of_ray  # 0 for the first layer of the ray, 1 for the second...
    take = new_layer & (rank < 2)
    t[ray[take], rank[take]] = distance[take]
    f[ray[take], rank[take]] = face[take]
    return t, f


def suitable_distance(ds, tolerance: float) -> float:
    """The reference-count vote of 4.2.2.

    ``ref[i]`` counts the distances ``ds[j]`` similar to ``ds[i]``, i.e. with
    ``|ds[j] - ds[i]| < tolerance * ds[i]``; the suitable distance is the
    ``ds[i]`` with the most similar distances (the first such on a tie).

    The thesis' text of step 2 is garbled (it compares an undefined ``M_ij``
    with ``delta * d_ref`` where ``d_ref = delta * ds[i]``); this reading uses
    ``M_ij = |ds[i] - ds[j]|`` and the reference value ``delta * ds[i]`` once,
    which gives the vote its stated purpose: the most common layer distance
    of the stroke, robust to the few rays that ran on through another part.

    Parameters
    ----------
    ds : (n,) float64
        Finite, non-negative layer distances.
    tolerance : float
        delta, the relative error tolerance.

    Returns
    -------
    float
        NaN when ``ds`` is empty.
    """
    ds = np.asarray(ds, dtype=np.float64).ravel()
    if len(ds) == 0:
        return float("nan")
    ref = (np.abs(ds[None, :] - ds[:, None]) < tolerance * ds[:, None]).sum(axis=1)
    return float(ds[int(np.argmax(ref))])


def depth_breaks(t) -> np.ndarray:
    """Where a stroke jumps from one solid to another between neighbouring rays.

    Parameters
    ----------
    t : (N, 2) float64
        First and second layer distance of each ray (:func:`first_two_layers`).

    Returns
    -------
    (N - 1,) bool
        True between rays ``i`` and ``i + 1`` whose spans ``[t1, t2]`` between
        the first two layers do not overlap: the stroke slid off one part
        onto another one lying wholly in front of or behind it (a finger
        crossing in front of the thumb), which is a gap in 3D even though
        every ray hits.  A ray with a single hit spans ``[t1, inf)``.
    """
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return np.zeros(0, dtype=bool)
    t1 = t[:, 0]
    t2 = np.where(np.isnan(t[:, 1]), np.inf, t[:, 1])
    with np.errstate(invalid="ignore"):
        disjoint = (t1[1:] > t2[:-1]) | (t1[:-1] > t2[1:])
    return disjoint & ~np.isnan(t1[1:]) & ~np.isnan(t1[:-1])


def slope_breaks(points, directions, max_slope: float) -> np.ndarray:
    """Where consecutive placed points jump in depth.

    Parameters
    ----------
    points : (N, 3) float64
        Placed points of one run, in order.
    directions : (N, 3) float64
        Unit ray direction of each.
    max_slope : float
        Largest allowed ratio of a step's component along the ray to its
        component across it.

    Returns
    -------
    (N - 1,) bool
        True where the step from ``i`` to ``i + 1`` is steeper: neighbouring
        rays 3 pixels apart whose points lie much farther apart in depth
        belong to different parts (a ray slipped past a silhouette into the
        part behind, or a second layer suddenly taken from another part).
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return np.zeros(0, dtype=bool)
    step = np.diff(p, axis=0)
    along = np.einsum("ij,ij->i", step, np.asarray(directions)[:-1])
    across = np.linalg.norm(step - along[:, None] * np.asarray(directions)[:-1], axis=1)
    return np.abs(along) > max_slope * across


def hit_runs(hit, min_points: int = 2, breaks=None) -> list:
    """``(start, stop)`` of each run of consecutive True values at least ``min_points`` long.

    ``breaks`` (N - 1,) bool, optional, also ends a run between ``i`` and ``i + 1``.
    """
    hit = np.asarray(hit, dtype=bool)
    if not hit.any():
        return []
    starts = np.flatnonzero(hit & ~np.concatenate([[False], hit[:-1]]))
    if breaks is not None and len(hit) > 1:
        cont = hit[1:] & hit[:-1] & np.asarray(breaks, dtype=bool)
        starts = np.union1d(starts, np.flatnonzero(cont) + 1)
    out = []
    for a in starts:
        b = a + 1
        while b < len(hit) and hit[b] and not (breaks is not None and breaks[b - 1]):
            b += 1
        if b - a >= min_points:
            out.append((int(a), int(b)))
    return out


def project_screen_points(mesh: Mesh, camera: Camera, points, params=None,
                          engine=None) -> list:
    """Project one stroke's screen points into the mesh (4.2.1-4.2.2).

    Parameters
    ----------
    mesh : Mesh
    camera : Camera
    points : (N, 2) float64
        Pixel coordinates of the stroke, in drawing order.
    params : ProjectionParams, optional
    engine : trimesh ray intersector, optional
        See :func:`surface_hits`.

    Returns
    -------
    list of ProjectedRun
        One per run of consecutive rays that hit the mesh, in stroke order;
        empty when every ray misses or the stroke has a single point.

    Notes
    -----
    A point whose layer distance ``d`` exceeds the suitable distance
    ``d_s`` of its run by more than the vote's own tolerance
    (``d > (1 + delta) d_s``) is re-placed at ``front + d_s / 2`` along its
    ray: its second layer is taken to belong to another part (Figure 4-4).
    Distances within the tolerance count as "the same" in the vote, so they
    are not treated as errors.  A ray that meets only one surface (an open
    mesh) is treated the same way.  A run in which no ray meets two layers
    has no suitable distance and is dropped.
    """
    from ..params import ProjectionParams

    params = params or ProjectionParams()
    screen = resample_screen_points(points, params.max_screen_step)
    if len(screen) < max(2, params.min_points):
        return []
    origins, directions = camera.rays(screen)
    ray, dist, face = surface_hits(mesh, origins, directions, engine=engine)
    t, f = first_two_layers(len(screen), ray, dist, face, params.coincident_hits * mesh.scale)
    runs = []
    min_run = max(2, params.min_points, int(np.ceil(params.min_run_fraction * len(screen))))
    for start, stop in hit_runs(~np.isnan(t[:, 0]), 2, breaks=depth_breaks(t)):
        t1, t2 = t[start:stop, 0], t[start:stop, 1]
        f1, f2 = f[start:stop, 0], f[start:stop, 1].copy()
        ds = t2 - t1
        finite = ~np.isnan(ds)
        d_s = suitable_distance(ds[finite], params.distance_tolerance)
        if not np.isfinite(d_s):
            continue
        replaced = ~finite | (np.where(finite, ds, 0.0) > (1.0 + params.distance_tolerance) * d_s)
        t_mid = np.where(replaced, t1 + 0.5 * d_s, 0.5 * (t1 + np.where(finite, t2, t1)))
        d = np.where(replaced, d_s, ds)
        f2[replaced] = -1
        pts = origins[start:stop] + t_mid[:, None] * directions[start:stop]
        jumps = slope_breaks(pts, directions[start:stop], params.max_depth_slope)
        for a, b in hit_runs(np.ones(len(pts), bool), min_run, breaks=jumps):
            runs.append(ProjectedRun(points=pts[a:b], layer_distance=d[a:b],
                                     front_faces=f1[a:b], back_faces=f2[a:b],
                                     replaced=replaced[a:b], suitable_distance=d_s,
                                     screen_index=np.arange(start + a, start + b),
                                     stroke_points=len(screen)))
    return runs
