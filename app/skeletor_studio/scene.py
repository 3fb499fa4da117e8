"""What the viewport draws for a session: painted strokes, bones by cluster, bone colours.

Pure numpy (and trimesh's ray engine) over the core's types, no Qt, so it is
tested without a display.
"""

from __future__ import annotations

import numpy as np

from skeletor_core.types import Mesh, Stroke

from . import colors


def painted_stroke(mesh: Mesh, stroke: Stroke, lift: float | None = None) -> list[np.ndarray]:
    """Where a stroke's rays first meet the surface, as polylines.

    Parameters
    ----------
    mesh : Mesh
    stroke : Stroke
    lift : float, optional
        Distance to move the points back toward the camera so the line is
        not hidden in the surface; defaults to 0.2% of the mesh scale.

    Returns
    -------
    list of (N, 3) float64
        One polyline per run of consecutive rays that hit (a stroke that
        leaves the silhouette breaks); empty when every ray misses.
    """
    if lift is None:
        lift = 0.002 * mesh.scale
    origins, directions = stroke.camera.rays(stroke.points)
    from skeletor_core.geometry.rays import ray_engine

    # the core's engine: any unit works (trimesh's own misses every hit on a model in microns)
    locations, index_ray, _ = ray_engine(mesh).intersects_location(origins, directions,
                                                                   multiple_hits=False)
    n = len(origins)
    hit = np.zeros(n, bool)
    first = np.zeros((n, 3))
    if len(index_ray):
        # keep the nearest hit of each ray (engines may return more than one)
        dist = np.einsum("ij,ij->i", locations - origins[index_ray], directions[index_ray])
        order = np.lexsort((dist, index_ray))
        ray_sorted = index_ray[order]
        keep = np.ones(len(order), bool)
        keep[1:] = ray_sorted[1:] != ray_sorted[:-1]
        sel = order[keep]
        hit[index_ray[sel]] = True
        first[index_ray[sel]] = locations[sel] - directions[index_ray[sel]] * lift
    runs = []
    i = 0
    while i < n:
        if not hit[i]:
            i += 1
            continue
        j = i
        while j < n and hit[j]:
            j += 1
        if j - i >= 2:
            runs.append(first[i:j].copy())
        i = j
    return runs


def cluster_colours(n_reference: int) -> np.ndarray:
    """(R, 3): the colour of each reference bone, the same as its part's."""
    return colors.part_palette(n_reference)


def sketched_bone_colours(sketched, cluster_of: dict, n_reference: int) -> np.ndarray:
    """(S, 3): each sketched bone in the colour of the cluster it merged into.

    Parameters
    ----------
    sketched : list of SketchedBone
    cluster_of : dict ``(stroke, piece) -> reference index``
    n_reference : int
    """
    pal = colors.part_palette(n_reference)
    out = np.empty((len(sketched), 3))
    for k, b in enumerate(sketched):
        r = cluster_of.get((b.stroke, b.piece))
        out[k] = colors.MISSED_COLOUR if r is None else pal[r]
    return out


def bone_colours(skeleton, highlight=(), highlight_colour=colors.BONE_HOVER_COLOUR) -> np.ndarray:
    """(C, 3): one colour per segment ``parent(j) -> j`` in joint order (roots skipped).

    Parameters
    ----------
    skeleton : Skeleton
    highlight : iterable of int
        End joints of the segments to highlight (a bone's chain).
    """
    child = np.flatnonzero(skeleton.parents >= 0)
    out = np.tile(np.asarray(colors.BONE_COLOUR, float), (len(child), 1))
    if len(child):
        mark = np.isin(child, np.fromiter(highlight, dtype=np.int64))
        out[mark] = highlight_colour
    return out
