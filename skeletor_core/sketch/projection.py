"""Projecting a screen stroke into the mesh (thesis 4.2.1-4.2.2, footnote 4).

Each stroke point is cast as a ray under the stroke's camera (orthographic or
perspective, ``spec/sketch-format.md``).  Every surface hit of every ray is
found with the mesh's ray engine (Embree through trimesh when ``embreex`` is
installed) and sorted along the ray; the first two distinct hits are the two
*layers* of the thesis (the blue segments of Figures 4-1 and 4-2).  The point
of the sketched bone is the middle of the two layers, and the distance between
them is the point's layer distance ``d``.

The layer distances of one sketched bone are then checked against a
"suitable distance" found by the reference-count vote of 4.2.2, whose winner
is at most the run's mean distance (the thesis' first rule: distances above
the mean are the suspect ones).  Only rays that cross every piece of the mesh
an even number of times vote (:func:`_open_crossings`): a ray that crosses one
an odd number of times crosses an open sheet (a collar inside a body), and its
first two layers need not be one solid's two sides.  A point whose ``d`` is
clearly larger than the suitable distance, reached through a jump of ``d`` (the
ray left the limb and went on through the body behind, Figure 4-3), loses its
second layer and is
re-placed from its front layer (Figure 4-4); a limb that thickens gradually
toward the body keeps its back layer (:func:`gradual_from_suitable`), and so
does a point whose two layers mirror each other across the mesh's symmetry
plane, in a run drawn mostly along such points: a part lying across the plane
(:func:`mirror_midline`).  Where such a run passes over two mirror-image parts
with a gap on the plane between them (a head splitting into two lobes), a ray's
span runs across both, and the run ends where the midline part splits
(:func:`mirror_straddle`).  A run drawn through a body onto a part seen end-on
(a fin seen along a fish, free of the body only at its tip) takes the tip's
depth (:func:`end_on_tip`).  A run drawn from a body along a limb lying in front
of a part it merges with further in (a fish's two fins joined at their root,
seen at a slant) has its limb free, thin, only at its tip, so the vote elects
the merged depth and Figure 4-4 re-places nothing; the tip's rays show the
merge (the limb, a gap, the part behind, and the ray next to them spanning
both), and the other rays take the depth along the line from the run's
other end to the tip (:func:`merged_tip`).  A run that starts or ends under an overhang of
the part it follows (a chin over the neck: the end rays' first two layers are
the chin's edge, the neck goes on behind it) takes the span from the edge's
front to the layer behind that continues the rest of the run
(:func:`flap_ends`).  A run drawn from a body onto a sheet lying behind it
(a butterfly's chest onto a wing) keeps the middles of the body's rays,
which Figure 4-4's re-placement would put in the body's front skin
(:func:`body_before_sheet`).  So does a run drawn from inside a body out
along a limb that leaves the body's side in the middle of its depth (an arm
stroked from the hips, 8184's): the limb's span sits inside the body's, its
front and its back stepping in alike (:func:`middle_ends`).

Where a part crosses in front of the one the stroke follows (a wing over a
tail, an ear over a neck), the rays there take the two layers behind the
occluder that continue the rest of the stroke, so the stroke stays on its
part.  The pair of layers of every ray is chosen for the whole stroke at once
(:func:`continuing_pairs`): the front pair wherever it continues its
neighbours, a pair behind it where that spares the stroke a jump in depth.
This also keeps a stroke on a body whose surface splits off a flap in front
(a collar, a dress's front over the torso): the first two layers there are
the flap's, and the body continues behind it past the flap's edge.
(:func:`behind_occluders` is the earlier, local rule.)

Rays that miss the mesh are dropped and the stroke is split where they do;
each run of consecutive hitting rays becomes its own sketched bone, unless
the miss is short and the runs on either side lie on different pieces of
the mesh and meet without a jump in depth (:func:`bridge_misses`: a limb
modelled as a separate card beside the body, 9000's thighs): the stroke is
then one bone across the gap.  Within
a run, the pieces of the stroke beyond a jump onto another part lying
wholly in front of or behind the surface it was drawn along (the spans
between the first two layers of neighbouring rays do not overlap,
:func:`depth_breaks`, or the front layer jumps in depth,
:func:`slope_breaks`) are dropped (:func:`main_surface`): an overshooting
end drawn on past the part over a neighbour, or a part crossed in front of
it.  The seed triangles of a run (footnote 4) are the faces its rays hit in
the first two layers (or the two closing its span, :func:`flap_ends`; only
the front one for a re-placed point, whose second layer was removed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polylines import resample
from ..geometry.surface import piece_crossings, points_inside, skin_hits, surface_hits
from ..types import Camera, Mesh

__all__ = [
    "ProjectedRun",
    "screen_samples",
    "mesh_screen_box",
    "surface_layers",
    "first_two_layers",
    "behind_occluders",
    "continuing_pairs",
    "suitable_distance",
    "gradual_from_suitable",
    "mirror_midline",
    "mirror_straddle",
    "end_on_tip",
    "middle_ends",
    "merged_tip",
    "flap_ends",
    "depth_breaks",
    "slope_breaks",
    "hit_runs",
    "bridge_misses",
    "main_surface",
    "project_screen_points",
]


@dataclass(frozen=True, eq=False)
class ProjectedRun:
    """One run of consecutive hitting rays (or two joined across a short miss,
    :func:`bridge_misses`) of a stroke, placed inside the mesh.

    Attributes
    ----------
    points : (N, 3) float64
        The middle of the first two layers (or the re-placed point) per ray.
    layer_distance : (N,) float64
        ``d`` after the correction of 4.2.2 (the suitable distance for a
        re-placed point).
    front_faces, back_faces : (N,) int64
        The face of the first and second layer of each ray (or of the layer
        closing its span, :func:`flap_ends`); ``-1`` where the second layer
        was removed or is missing.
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


def mesh_screen_box(mesh: Mesh, camera: Camera, margin: float = 2.0):
    """``(lo, hi)`` (2,) pixel bounds outside which no ray of ``camera`` meets ``mesh``.

    The screen rectangle around the projected corners of the mesh's bounding
    box, ``margin`` pixels wider: the projection of the box (a convex set) is
    inside it, and so is the mesh's.  ``None`` when a corner lies behind a
    perspective camera (the projection is then unbounded).
    """
    b = mesh.bounds
    corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1)
                        for k in (0, 1)])
    pix, depth = camera.project(corners)
    if not camera.parallel_projection and not np.all(depth > 0):
        return None
    if not np.all(np.isfinite(pix)):
        return None
    return pix.min(axis=0) - margin, pix.max(axis=0) + margin


def screen_samples(points, max_step: float, max_rays: int = 20000, box=None):
    """The screen points whose rays are cast, and how many the stroke counts as.

    Normally :func:`~skeletor_core.geometry.polylines.resample`: the stroke's
    points with points inserted so that none are more than ``max_step``
    pixels apart (4.2.1).  A stroke that would give more than ``max_rays``
    points (a two-point stroke a million pixels long, a stroke of tens of
    thousands of points) is instead sampled evenly along its length, only
    where it lies inside ``box`` (:func:`mesh_screen_box`: elsewhere every
    ray misses), at ``max_step`` or the longer step that keeps it under
    ``max_rays``; each stretch outside the box keeps its two ends (misses,
    which split the stroke there).  Time and memory then follow the stroke's
    own number of points, whatever its coordinates.

    Returns
    -------
    screen : (M, 2) float64
    count : int
        How many points the whole stroke has at the step used, the ones
        outside the box included (the denominator of ``min_run_fraction``).
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _screen_samples(np.asarray(points, dtype=np.float64).reshape(-1, 2),
                               max_step, max_rays, box)


def _screen_samples(p, max_step, max_rays, box):
    if len(p) > 1:
        p = p[np.concatenate([[True], np.any(np.diff(p, axis=0) != 0, axis=1)])]
    if len(p) < 2:
        return p.copy(), len(p)
    d = np.diff(p, axis=0)
    seg = np.linalg.norm(d, axis=1)
    plain = np.ceil(seg / max_step - 1e-9)
    if np.all(np.isfinite(seg)) and float(np.maximum(1, plain).sum()) + 1 <= max_rays:
        screen = resample(p, max_step)
        return screen, len(screen)
    # the stretch of each segment inside the box (Liang-Barsky), as parameters t0 < t1
    t0, t1 = np.zeros(len(d)), np.ones(len(d))
    if box is not None:
        for k in range(2):
            lo, hi = box[0][k], box[1][k]
            ta, tb = (lo - p[:-1, k]) / d[:, k], (hi - p[:-1, k]) / d[:, k]
            flat = d[:, k] == 0
            out = flat & ((p[:-1, k] < lo) | (p[:-1, k] > hi))
            t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
            t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
            t1 = np.where(out, -1.0, t1)
    inside = (t1 > t0) & np.isfinite(seg)  # a segment of overflowing length is no stroke
    length_in = float(np.sum((t1 - t0)[inside] * seg[inside]))
    length_all = float(np.sum(seg))
    step = max(float(max_step), length_in / max(1, max_rays // 2))
    # consecutive inside pieces that meet inside the box form one stretch
    idx = np.flatnonzero(inside)
    joined = (t1[idx[:-1]] >= 1.0) & (t0[idx[1:]] <= 0.0) & (np.diff(idx) == 1)
    starts = np.concatenate([[0], np.flatnonzero(~joined) + 1]) if len(idx) else []
    stops = np.concatenate([starts[1:], [len(idx)]]) if len(idx) else []
    out, n_in = [], 0
    for a, b in zip(starts, stops):
        ks = idx[a:b]
        verts = np.vstack([p[ks[0]] + t0[ks[0]] * d[ks[0]],
                           p[ks] + t1[ks, None] * d[ks]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(verts, axis=0),
                                                              axis=1))])
        m = max(2, int(np.ceil(arc[-1] / step - 1e-9)) + 1)
        s = np.linspace(0.0, arc[-1], m)
        out.append(np.stack([np.interp(s, arc, verts[:, k]) for k in range(2)], axis=1))
        n_in += m
    screen = np.vstack(out) if out else p[[0, -1]]
    outside = max(0.0, length_all - length_in) if np.isfinite(length_all) else np.inf
    count = n_in + (outside / step if np.isfinite(outside) else float(2 ** 62))
    return screen, int(min(count, 2 ** 62))


def surface_layers(n_rays: int, ray, distance, face, tolerance: float, count: int = 2):
    """The first ``count`` distinct surface layers of each ray (footnote 4).

    Parameters
    ----------
    n_rays : int
    ray, distance, face : (H,) arrays
        Hits sorted by ray then distance (:func:`surface_hits`).
    tolerance : float
        Hits of one ray closer than this along it are one layer (a ray
        through an edge reports both faces at the same distance).
    count : int
        How many layers to keep, >= 1.

    Returns
    -------
    t : (n_rays, count) float64
        Distance of each layer, NaN where missing.
    f : (n_rays, count) int64
        Their faces, -1 where missing.
    """
    t = np.full((n_rays, count), np.nan)
    f = np.full((n_rays, count), -1, dtype=np.int64)
    if len(ray) == 0:
        return t, f
    new_ray = np.concatenate([[True], ray[1:] != ray[:-1]])
    # a hit starts a new layer when it is the ray's first or clearly behind the previous hit
    new_layer = new_ray | np.concatenate([[True], np.diff(distance) > tolerance])
    layer_no = np.cumsum(new_layer)  # global layer counter
    first_layer_of_ray = np.maximum.accumulate(np.where(new_ray, layer_no, 0))
    rank = layer_no - first_layer_of_ray  # 0 for the first layer of the ray, 1 for the second...
    take = new_layer & (rank < count)
    t[ray[take], rank[take]] = distance[take]
    f[ray[take], rank[take]] = face[take]
    return t, f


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
    return surface_layers(n_rays, ray, distance, face, tolerance, 2)


def _front_pairs(layers):
    """``layers`` as float64 and the choice of pair 0 for every ray ((N,) int64)."""
    layers = np.asarray(layers, dtype=np.float64)
    return layers, np.zeros(len(layers), dtype=np.int64)


def behind_occluders(layers, min_points: int = 2) -> np.ndarray:
    """Which pair of layers each ray's point takes, so that a stroke drawn along
    one part stays on it where another part crosses in front of it.

    The first two layers of a ray are the part the user drew on when the view
    shows it unoccluded (4.2.2, footnote 4).  A stroke may still cross a part
    lying in front of the one it follows (a wing over a tail, an ear over a
    neck): there the first two layers belong to the occluder, the stroke
    breaks in depth (:func:`depth_breaks`), and the occluded stretch would
    become a bone on the occluder.  The stroke's longest run of first-layer
    pairs is the part it follows; walking from it outward, a ray whose first
    pair does not continue the previous ray's span (its span overlaps it)
    but lies in front of it takes its first later pair of layers that does,
    the part behind the occluder.  The walk stops where no pair continues,
    or where the first pair continues again (the stroke is back in the open).

    Parameters
    ----------
    layers : (N, 2K) float64
        Layer distances along each ray (:func:`surface_layers`, K pairs).
    min_points : int
        Shortest run of the first-pair runs counted, and the fewest rays an
        occluded stretch must hold to be taken behind its occluder.

    Returns
    -------
    (N,) int64
        The pair (0 for the first two layers) of each ray.
    """
    layers, choice = _front_pairs(layers)
    n = len(layers)
    if n < 2 or layers.shape[1] < 4:
        return choice
    t0 = layers[:, :2]
    runs = hit_runs(~np.isnan(t0[:, 0]), min_points, breaks=depth_breaks(t0))
    if len(runs) < 2:
        return choice
    a, b = max(runs, key=lambda r: r[1] - r[0])
    pairs = layers.reshape(n, -1, 2)
    hi_all = np.where(np.isnan(pairs[:, :, 1]), np.inf, pairs[:, :, 1])

    def overlaps(i, k, lo, hi):
        t1, t2 = pairs[i, k, 0], hi_all[i, k]
        return not np.isnan(t1) and t1 <= hi and lo <= t2

    for start, step in ((b, 1), (a - 1, -1)):
        i = start
        prev = i - step
        walked = []
        while 0 <= i < n:
            lo, hi = pairs[prev, choice[prev], 0], hi_all[prev, choice[prev]]
            if overlaps(i, 0, lo, hi):
                break
            if np.isnan(pairs[i, 0, 0]) or pairs[i, 0, 0] > hi:
                break  # a miss, or the stroke steps behind: no occluder in front
            k = next((k for k in range(1, pairs.shape[1]) if overlaps(i, k, lo, hi)), None)
            if k is None:
                break
            choice[i] = k
            walked.append(i)
            prev = i
            i += step
        if len(walked) < min_points:
            # a stretch shorter than a run is no occluder crossing: left as it was
            choice[walked] = 0
    return choice


def continuing_pairs(layers, break_cost: float, min_points: int = 2) -> np.ndarray:
    """Which pair of layers each ray's point takes: the stroke's most continuous path.

    Each ray's layers pair up into the spans the ray runs inside the mesh
    (layers 0-1, 2-3, ...; footnote 4's first two layers are pair 0).  Over
    the whole stroke, one pair per ray is chosen by dynamic programming
    (Viterbi) to minimise

    * 1 for every ray whose pair is not its first (the point is hidden
      behind the surface the user sees under the pen), plus
    * ``break_cost`` for every pair of neighbouring rays whose chosen spans
      do not overlap (a jump in depth, :func:`depth_breaks`).

    The front pair is taken wherever it continues its neighbours; a pair
    behind it is taken where that spares the stroke a jump, for a stretch
    shorter than ``break_cost`` rays per jump spared:

    * an occluder crossed in front of the part drawn (a wing over a tail:
      two jumps spared), as :func:`behind_occluders` does;
    * a flap that splits off the front of a body and ends while the stroke
      goes on (a collar, the front of a hollow dress over a torso): past the
      split the first two layers are the flap's, and the body behind it
      continues the stroke past the flap's edge (one jump spared).

    A stroke drawn over a thin part in front of a thick one (a finger over a
    palm) keeps the thin part: taking the part behind for the whole stroke
    would cost more than its one jump at an overshooting end.

    Parameters
    ----------
    layers : (N, 2K) float64
        Layer distances along each ray (:func:`surface_layers`, K pairs),
        NaN where missing.
    break_cost : float
        Cost of one jump, in rays (``params.projection.depth_break_cost``
        times the stroke's number of rays).
    min_points : int
        A stretch of fewer rays taken behind their front pair is put back on
        it (one ray grazing an inner sheet is no occluder).

    Returns
    -------
    (N,) int64
        The pair (0 for the first two layers) of each ray.
    """
    layers, choice = _front_pairs(layers)
    n = len(layers)
    if n < 2 or layers.shape[1] < 4:
        return choice
    pairs = layers.reshape(n, -1, 2)
    m = pairs.shape[1]
    lo = pairs[:, :, 0]
    hi = np.where(np.isnan(pairs[:, :, 1]), np.inf, pairs[:, :, 1])
    valid = ~np.isnan(lo)
    # hidden rays cost 1; the tiny term prefers the nearer of two hidden pairs on a tie
    node = np.where(valid, (np.arange(m) > 0) + 1e-9 * np.arange(m), np.inf)
    node[~valid[:, 0], 0] = 0.0  # a ray that misses: its (empty) pair 0
    # the recursion ray by ray in Python floats: the same IEEE sums and comparisons as
    # numpy's over these two to five pairs, without numpy's cost per call (4-5 times
    # faster a stroke); a miss or a NaN layer compares False either way, and each
    # minimum is the first of the least, as argmin's
    LO, HI, NODE, V0 = lo.tolist(), hi.tolist(), node.tolist(), valid[:, 0].tolist()
    bc = float(break_cost)
    cols = range(m)
    cost = NODE[0]
    back = [None] * n
    for i in range(1, n):
        nd = NODE[i]
        if not (V0[i - 1] and V0[i]):  # the stroke is split at a miss
            j = min(cols, key=cost.__getitem__)
            back[i] = [j] * m
            cost = [cost[j] + x for x in nd]
            continue
        lo_i, hi_i, lo_p, hi_p = LO[i], HI[i], LO[i - 1], HI[i - 1]
        bi, new = [], []
        for k in cols:
            lk, hk = lo_i[k], hi_i[k]
            best_j, best = 0, None
            for j in cols:
                v = cost[j] + (bc if (lk > hi_p[j] or lo_p[j] > hk) else 0.0)
                if best is None or v < best:
                    best_j, best = j, v
            bi.append(best_j)
            new.append(best + nd[k])
        back[i] = bi
        cost = new
    c = min(cols, key=cost.__getitem__)
    choice[-1] = c
    for i in range(n - 1, 0, -1):
        c = back[i][c]
        choice[i - 1] = c
    for a, b in hit_runs(choice > 0, 1):
        if b - a < min_points:
            choice[a:b] = 0
    return choice


def suitable_distance(ds, tolerance: float, at_most_mean: bool = True) -> float:
    """The reference-count vote of 4.2.2.

    ``ref[i]`` counts the distances ``ds[j]`` similar to ``ds[i]``, i.e. with
    ``|ds[j] - ds[i]| < tolerance * ds[i]``; the suitable distance is the
    ``ds[i]`` with the most similar distances (the first such on a tie).

    The thesis' text of step 2 is garbled (it compares an undefined ``M_ij``
    with ``delta * d_ref`` where ``d_ref = delta * ds[i]``); this reading uses
    ``M_ij = |ds[i] - ds[j]|`` and the reference value ``delta * ds[i]`` once,
    which gives the vote its stated purpose: the most common layer distance
    of the stroke, robust to the few rays that ran on through another part.

    With ``at_most_mean`` (the default) only distances not above the mean
    ``d_bar`` of footnote 5 can win the vote.  4.2.2 states the rule twice:
    first (and again in step 3 of its list) "we remove the second layer from
    those projections whose distance between two layers is larger than
    average distance value", then the vote as the way to pick the distance
    to re-place them with.  Both say that the long distances are the
    suspect ones (the ray ran on through another part, Figures 4-3 and 4-4).
    A relative tolerance alone favours them: a long run of rays through a
    thick body varies little *relative* to its length, while the limb's own
    thin distances vary more, so an arm lying over the torso for a third of
    its stroke could win the vote with the torso's depth and never be
    re-placed.  Capping the winner at the mean keeps the vote's robustness
    and the thesis' direction.

    Parameters
    ----------
    ds : (n,) float64
        Finite, non-negative layer distances.
    tolerance : float
        delta, the relative error tolerance.
    at_most_mean : bool
        Only distances ``<= mean(ds)`` may be chosen.

    Returns
    -------
    float
        NaN when ``ds`` is empty.
    """
    ds = np.asarray(ds, dtype=np.float64).ravel()
    if len(ds) == 0:
        return float("nan")
    ref = _similar_counts(ds, tolerance * ds)
    if at_most_mean:
        ref = np.where(ds <= ds.mean() * (1 + 1e-12), ref, -1)
    return float(ds[int(np.argmax(ref))])


def _similar_counts(ds: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(n,) int64: how many ``ds[j]`` have ``|ds[j] - ds[i]| < radius[i]``, for each ``i``.

    In O(n log n) time and O(n) memory (the direct count is an n-by-n
    matrix: 27 GiB for a 60,000-point stroke).  Over the sorted distances the
    ``j`` that count for ``i`` are one contiguous stretch, also in floating
    point (``|x - a|`` is rounded monotonically on each side of ``a``), so
    both its ends are found by a vectorised bisection on the very same
    comparison: the counts equal the direct ones exactly.
    """
    s = np.sort(ds)
    n = len(s)
    a, r = ds, radius

    def first(pred) -> np.ndarray:
        lo, hi = np.zeros(n, dtype=np.int64), np.full(n, n, dtype=np.int64)
        while np.any(lo < hi):
            mid = (lo + hi) // 2
            ok = pred(s[np.minimum(mid, n - 1)]) & (mid < n)
            hi = np.where(ok & (lo < hi), mid, hi)
            lo = np.where(~ok & (lo < hi), mid + 1, lo)
        return lo

    def near(x):
        return np.abs(x - a) < r

    start = first(lambda x: (x >= a) | near(x))
    stop = first(lambda x: (x > a) & ~near(x))
    return np.where(r > 0, stop - start, 0)


def gradual_from_suitable(ds, d_s: float, tolerance: float) -> np.ndarray:
    """Which layer distances of a run vary gradually from the suitable distance.

    4.2.2 removes the back layer where "the value contains great change in
    some position ... if the projection contains large distance change, it
    means that the topology has great change within that region".  A run is
    cut where ``d`` jumps between neighbouring rays by more than
    ``tolerance`` (relative to the smaller of the two); the stretches that
    hold a distance within ``tolerance`` of ``d_s`` are the suitable ones,
    and every ray in them varies gradually from it: a limb that thickens
    toward the body (a leg up to the hip) keeps its back layer all along,
    while the rays past a jump onto the body behind (Figure 4-4) do not.

    Parameters
    ----------
    ds : (N,) float64
        Layer distances in stroke order, NaN where a ray has one layer.
    d_s : float
        The suitable distance (:func:`suitable_distance`).
    tolerance : float
        delta.

    Returns
    -------
    (N,) bool
        True for rays in a suitable stretch (False where ``ds`` is NaN).
    """
    ds = np.asarray(ds, dtype=np.float64)
    if len(ds) == 0:
        return np.zeros(0, dtype=bool)
    stretch = _stretches(ds, tolerance)
    with np.errstate(invalid="ignore"):
        close = np.abs(ds - d_s) <= tolerance * d_s
    return np.isin(stretch, stretch[close]) & np.isfinite(ds)


def _stretches(ds: np.ndarray, tolerance: float) -> np.ndarray:
    """(N,) int64: the stretch of each ray, a new one after every jump of ``d`` (4.2.2).

    A jump is a change between neighbouring rays of more than ``tolerance``
    times the smaller of the two distances (or to or from a NaN).
    """
    with np.errstate(invalid="ignore"):
        jump = ~(np.abs(np.diff(ds)) <= tolerance * np.minimum(ds[1:], ds[:-1]))
    return np.concatenate([[0], np.cumsum(jump)])


def end_on_tip(ds, t1, t2, d_s: float, fixed, tolerance: float, min_points: int,
               min_depth: float, min_inside: float) -> np.ndarray:
    """Depths for a run drawn through a body onto a part seen end-on (a fish's fin from behind).

    Seen along a body's length, the rays of a stroke drawn from the body out
    to a fin run through the body from one end to the other: their first two
    layers are far apart and their middles say nothing of where the fin is.
    Only past the body's outline, where the fin is free, do they meet the
    fin alone: a thin stretch at the end of the run, past a jump in ``d``.
    When that tip's middle lies deep inside the other rays' spans (at least
    ``min_depth`` of its thicknesses behind their front layer, and inside
    the span for at least ``min_inside`` of them), it is no limb lying in
    front of a merged body (Figure 4-4, whose middle is half its thickness
    behind the front) but a part inside the body: the other rays take the
    tip's depth, clamped into their spans, and its thickness, as re-placed
    rays take the suitable distance (4.2.2): their own layers are the body's
    two ends, not the part's.  Their faces still seed the part (dropping
    them moves 11814's fin roots off the body).  This project's own rule;
    the thesis' re-placement would put them at the front.

    Parameters
    ----------
    ds, t1, t2 : (N,) float64
        Layer distance, first and second layer distance of each ray, in
        stroke order (NaN where a layer is missing).
    d_s : float
        The run's suitable distance (:func:`suitable_distance`).
    fixed : (N,) bool
        Rays already placed otherwise (re-placed, on the midline): left alone.
    tolerance : float
        delta: the tip is thinner than ``d_s / (1 + delta)``, and a ray
        thicker than ``(1 + delta)`` times the tip takes its depth.
    min_points : int
        Fewest rays of a tip.
    min_depth, min_inside : float
        ``params.projection.end_on_tip_depth`` and ``end_on_tip_inside``.

    Returns
    -------
    depth : (N,) float64
        The new distance along the ray of each point, NaN where unchanged
        (everywhere when the run has no such tip, or one at both ends).
    thickness : float
        The tip's layer distance, the ``d`` of the rays moved (NaN if none).
    """
    ds = np.asarray(ds, dtype=np.float64)
    n = len(ds)
    out = np.full(n, np.nan)
    if n < 3:
        return out, np.nan
    stretch = _stretches(ds, tolerance)
    tips = []
    for inward, sid in ((-1, stretch[0]), (0, stretch[-1])):
        tip = np.flatnonzero(stretch == sid)
        with np.errstate(invalid="ignore"):
            thin = np.all(ds[tip] * (1.0 + tolerance) < d_s)
        if max(2, min_points) <= len(tip) < n and thin:
            tips.append(tip[inward])  # the tip's ray nearest the rest of the run
    if len(tips) != 1:
        return out, np.nan
    inner = tips[0]
    d_tip = ds[inner]
    depth = 0.5 * (t1[inner] + t2[inner])
    with np.errstate(invalid="ignore"):
        rest = np.flatnonzero((stretch != stretch[inner]) & ~np.asarray(fixed, dtype=bool)
                              & (ds > (1.0 + tolerance) * d_tip))
    if len(rest) == 0 or not d_tip > 0:
        return out, np.nan
    lo = t1[rest] + 0.5 * d_tip
    hi = np.maximum(lo, t2[rest] - 0.5 * d_tip)
    deep = float(np.median((depth - t1[rest]) / d_tip))
    inside = float(np.mean((depth >= lo) & (depth <= hi)))
    if deep >= min_depth and inside >= min_inside:
        out[rest] = np.clip(depth, lo, hi)
        return out, float(d_tip)
    return out, np.nan


def middle_ends(t1, t2, replaced, balance: float, thickness: float = 0.0) -> np.ndarray:
    """Which re-placed rays at a run's ends cross a body the limb leaves from its middle.

    Figure 4-4 re-places the rays of a limb lying in front of a merged body:
    past the limb, the ray's front layer is still the limb's and only its
    back layer steps back, onto the body.  A limb lying behind one (a far
    leg whose root hides behind the near hip) keeps its back layer instead.
    A stroke drawn from inside a body out along a limb that leaves the
    body's side in the middle of its depth (an arm stroked from the hips up
    across the chest, 8184's messy and quick sessions) meets neither: where
    the body ends, its front steps in toward the limb by about as much as
    its back, and over the body the user drew the body, whose middle is the
    stroke's place; Figure 4-4 put those rays in the body's front skin.

    Each end of the run that starts with a block of re-placed rays (less
    than half the run: the limb is what the stroke follows) is tested at the
    block's edge: the block's last ray ``a`` and the first one after it
    ``b``; the front step ``t1[b] - t1[a]`` and the back step
    ``t2[a] - t2[b]`` must both be positive and the smaller at least
    ``balance`` times the larger, and the block's median span at least
    ``thickness`` times ``b``'s: the block crosses a body, far thicker than
    the limb (8184's torso: 3.5 to 5 times the arm).  A part that tapers
    toward one end has both steps small and alike at every ray (9000's upper
    leg stroked out from the crotch, its span growing from 0.001 to 0.014;
    8184's upper arms in its careful session): the vote elects its thin end
    and re-places the rest, which is no body crossed on the way to a limb.
    It is most of the run, or under twice ``b``'s span.  This project's own
    rule.

    Parameters
    ----------
    t1, t2 : (N,) float64
        First and second layer distance of each ray (NaN where missing).
    replaced : (N,) bool
        Rays re-placed from their front layer (4.2.2).
    balance : float
        ``params.projection.middle_end_balance``, in (0, 1]; 0: off.
    thickness : float
        ``params.projection.middle_end_thickness``.

    Returns
    -------
    (N,) bool
        True for the rays of such end blocks.
    """
    replaced = np.asarray(replaced, dtype=bool)
    n = len(replaced)
    out = np.zeros(n, dtype=bool)
    if not balance > 0 or n < 2:
        return out
    for step, first in ((1, 0), (-1, n - 1)):
        if not replaced[first]:
            continue
        run = replaced[::step]
        a = int(np.argmin(run)) - 1 if not run.all() else n - 1
        if 2 * (a + 1) >= n:
            continue  # the block is most of the run: the stroke follows it (a taper)
        a_i, b_i = (a, a + 1) if step == 1 else (n - 1 - a, n - 2 - a)
        blk = np.arange(a + 1) if step == 1 else n - 1 - np.arange(a + 1)
        front, back = t1[b_i] - t1[a_i], t2[a_i] - t2[b_i]
        with np.errstate(invalid="ignore"):
            thick = np.nanmedian(t2[blk] - t1[blk]) >= thickness * (t2[b_i] - t1[b_i])
            if (min(front, back) > 0 and min(front, back) >= balance * max(front, back)
                    and thick):
                out[blk] = True
    return out


def merged_tip(ds, t1, t2, t_mid, layers, pair, d_s: float, fixed, tolerance: float,
               min_points: int, min_behind: float):
    """Depths for a run drawn along a limb in front of a part it merges with further in.

    Figure 4-4's limb lies in front of a body it merges with, and most of its
    rays meet the limb alone, so the vote of 4.2.2 elects the limb's
    thickness and re-places the merged rays from their front layer.  Where the
    limb is free only at the run's tip (11814's fins, joined at their root
    and seen at a slant: each ray through the root runs through both), the
    merged rays are the majority and the vote elects their depth; nothing is
    re-placed and their middles lie between the two parts.  The tip shows the
    merge: its ray next to the rest meets the limb, then behind a gap a part
    at least ``min_behind`` of the tip's thicknesses thick, and the span of
    its neighbour in the rest runs from the limb's front to that part's back
    (each within ``tolerance`` of the span).  The rays between the run's
    other end, where the stroke started in the body, and the tip then take
    the depth on the line from that end's point to the tip's middle (the
    stroke's own straight path on the screen, given the depth of its two
    known ends), clamped to half the tip's thickness inside their spans.
    This project's own rule; the thesis' re-placement would put the root's
    rays in the body's front skin.

    Parameters
    ----------
    ds, t1, t2 : (N,) float64
        Layer distance, first and second layer distance of each ray, in
        stroke order (NaN where a layer is missing).
    t_mid : (N,) float64
        The depth each ray's point has so far (the run's other end keeps it).
    layers : (N, L) float64
        Every layer distance of each ray (:func:`surface_layers`).
    pair : (N,) int64
        The pair of layers each ray uses (:func:`continuing_pairs`).
    d_s : float
        The run's suitable distance (:func:`suitable_distance`).
    fixed : (N,) bool
        Rays placed on the mirror plane (:func:`mirror_midline`): left alone.
    tolerance : float
        delta: the tip is thinner than ``d_s / (1 + delta)`` and a ray thicker
        than ``(1 + delta)`` times the tip is moved.
    min_points : int
        Fewest rays of a tip.
    min_behind : float
        ``params.projection.merged_tip_behind``; 0: off.

    Returns
    -------
    depth : (N,) float64
        The new distance along the ray of each point, NaN where unchanged.
    thickness : float
        The tip's layer distance, the ``d`` of the rays moved (NaN if none).
    """
    ds = np.asarray(ds, dtype=np.float64)
    n = len(ds)
    out = np.full(n, np.nan)
    if n < 3 or not min_behind > 0:
        return out, np.nan
    stretch = _stretches(ds, tolerance)
    tips = []
    for inner, step, sid in ((-1, 1, stretch[0]), (0, -1, stretch[-1])):
        tip = np.flatnonzero(stretch == sid)
        with np.errstate(invalid="ignore"):
            thin = np.all(ds[tip] * (1.0 + tolerance) < d_s)
        if max(2, min_points) <= len(tip) < n and thin:
            tips.append((tip[inner], tip[inner] + step))
    if len(tips) != 1:
        return out, np.nan
    k, j = tips[0]
    c = 2 * int(pair[k])
    if c + 3 >= layers.shape[1]:
        return out, np.nan
    front, back, part_front, part_back = layers[k, c:c + 4]
    span = t2[j] - t1[j]
    with np.errstate(invalid="ignore"):
        merged = (abs(front - t1[j]) <= tolerance * span
                  and abs(part_back - t2[j]) <= tolerance * span
                  and part_back - part_front >= min_behind * ds[k])
        rest = np.flatnonzero((stretch != stretch[k]) & ~np.asarray(fixed, dtype=bool)
                              & (ds > (1.0 + tolerance) * ds[k]))
    end = n - 1 if j > k else 0  # the run's other end, where the stroke came from
    rest = rest[rest != end]
    if not merged or len(rest) == 0:
        return out, np.nan
    d_tip = float(ds[k])
    w = (rest - end) / float(k - end)
    depth = (1.0 - w) * t_mid[end] + w * 0.5 * (front + back)
    lo = t1[rest] + 0.5 * d_tip
    out[rest] = np.clip(depth, lo, np.maximum(lo, t2[rest] - 0.5 * d_tip))
    return out, d_tip


def flap_ends(layers, pair, d_s: float, tolerance: float, max_rays: float = np.inf) -> np.ndarray:
    """Which layer closes each ray's span, where a run ends under an overhang of its part.

    A head overhangs its neck (8184's chin): where a stroke starts or ends
    under such an overhang, the first two layers of its end rays are the
    overhang's edge, and the part the rest of the stroke runs through goes on
    behind it, past a gap.  Their middles lie inside the edge, off the path
    of the rest of the stroke, and the bone's end joint goes there.

    The end stretch of rays thinner than the suitable distance (``d < d_s /
    (1 + delta)``: not the part the vote found) is walked from the run's
    inside out.  A ray whose front layer and a later layer continue both ends
    of its inner neighbour's span (each within ``delta`` of that span's
    length) holds the edge and the part behind it in that one span.  The walk
    stops at the first ray that has no such layer; the rays walked up to there
    (a part of the stretch, or all of it) take it when

    * there are two or more, and the edge closes toward its end: the
      outermost one's pair is thinner than the innermost one's by more than
      ``delta`` (an overhang's underside meets its front at the edge; a limb
      that leaves a body it lay on, a fin seen from the side, keeps its
      thickness as the gap behind it opens);
    * there are fewer than ``max_rays``: the trade of :func:`continuing_pairs`,
      where a jump in depth (here the back layer's, from the body's back onto
      the edge's underside) is worth that many rays whose span is not their
      first pair.  A thin part over more of the stroke is the part drawn: a
      tapering limb lying in front of a body (Figure 4-4).

    This project's own rule; the thesis' point is the middle of the first two
    layers.

    Parameters
    ----------
    layers : (N, 2K) float64
        Layer distances of the run's rays (:func:`surface_layers`), NaN where
        missing.
    pair : (N,) int64
        The pair of layers each ray takes (:func:`continuing_pairs`).
    d_s : float
        The run's suitable distance (:func:`suitable_distance`).
    tolerance : float
        delta.
    max_rays : float
        ``params.projection.depth_break_cost`` times the stroke's rays.

    Returns
    -------
    (N,) int64
        The layer closing each ray's span: ``2 * pair + 1``, or a later one.
    """
    layers = np.asarray(layers, dtype=np.float64)
    pair = np.asarray(pair, dtype=np.int64)
    n = len(layers)
    rows = np.arange(n)
    back = 2 * pair + 1
    if n < 3 or layers.shape[1] < 4 or not d_s > 0:
        return back
    lo = layers[rows, 2 * pair]
    d = layers[rows, back] - lo
    with np.errstate(invalid="ignore"):
        thin = d * (1.0 + tolerance) < d_s
    for order in (rows, rows[::-1]):  # the run's start, then its end, from the inside out
        k = int(np.argmin(thin[order]))  # the first ray that is not thin
        if k == 0:
            continue
        walked = []
        for i, j in zip(order[k - 1::-1], order[k:0:-1]):  # a ray and its inner neighbour
            a = lo[j]
            b = layers[j, walked[-1][1] if walked else back[j]]
            reach = tolerance * (b - a)
            later = layers[i, 2 * pair[i] + 3::2]  # the back layer of each pair behind
            with np.errstate(invalid="ignore"):
                ok = (abs(lo[i] - a) <= reach) & (np.abs(later - b) <= reach)
            if not np.any(ok):
                break
            walked.append((i, 2 * pair[i] + 3 + 2 * int(np.argmax(ok))))
        closes = len(walked) >= 2 and d[walked[-1][0]] * (1.0 + tolerance) < d[walked[0][0]]
        if closes and len(walked) < max_rays:
            for i, layer in walked:
                back[i] = layer
    return back


def body_before_sheet(t1, t2, replaced, max_lead: int = 2) -> np.ndarray:
    """Which re-placed rays at a run's end cross a body lying in front of the part after them.

    A butterfly's wings are sheets behind its chest.  A stroke drawn from the
    chest out along a wing (seen from the front or at an angle) crosses the
    chest first: those rays' two layers are the chest's, far thicker than
    the wing's voted distance, so 4.2.2 re-places them from their front layer
    (Figure 4-4: the limb is in front and the body behind is another part's).
    Here it is the other way round: the chest's back layer sits on the wing
    and its front stands far before it, and the stroke was started on the
    chest, so the re-placed points run along the chest's front skin, and the
    bone's end joint lies in the skin.

    The block of re-placed rays at each end of the run (at most ``max_lead``
    rays from the end, and less than half the run: the part is what the
    stroke follows) is compared with the first ray after it: when its front
    layers lie farther in front of that ray's than its back layers lie behind
    it (medians over the block), the block is a body before the part, not a
    part merged into a body behind it.  (A stroke from the thorax onto a
    hind wing whose first rays meet a sliver of skin has the wing as its
    block, most of the run: re-placing it there changes little, keeping its
    back faces as seeds grew the wing's part past the body's.)  Whether the part is a sheet is
    the caller's test (:func:`~skeletor_core.geometry.surface.section_flatness`):
    a round limb whose root is hidden behind a chest (a far leg seen at an
    angle, 2982's) has the same layers, and its re-placement stays.

    Parameters
    ----------
    t1, t2 : (N,) float64
        Distances along each ray to its front and back layer, in stroke order
        (NaN where missing).
    replaced : (N,) bool
        The rays 4.2.2 re-places.
    max_lead : int
        Most rays not re-placed between a block and its end of the run.

    Returns
    -------
    (N,) bool
        The rays of such blocks that have both layers: they keep their middle.
    """
    t1, t2 = np.asarray(t1, dtype=np.float64), np.asarray(t2, dtype=np.float64)
    replaced = np.asarray(replaced, dtype=bool)
    n = len(replaced)
    out = np.zeros(n, dtype=bool)
    for order in (np.arange(n), np.arange(n)[::-1]):
        r = replaced[order]
        if not r.any() or np.argmax(r) > max_lead:
            continue
        a = int(np.argmax(r))
        b = a + int(np.argmin(r[a:])) if not r[a:].all() else n
        if b >= n:
            continue  # the whole run is re-placed: no part after it to compare with
        blk, k = order[a:b], order[b]
        with np.errstate(invalid="ignore"):
            front = t1[k] - t1[blk]
            back = t2[blk] - t2[k]
        ok = np.isfinite(front) & np.isfinite(back)
        if 2 * len(blk) < n and ok.any() and np.median(front[ok]) > np.median(back[ok]):
            out[blk[ok]] = True
    return out


def _body_before_sheet(mesh, origins, directions, layers, t1, t2, replaced, params):
    """:func:`body_before_sheet`, kept only where the rest of the run lies on a sheet.

    The sheet test measures the section across the run
    (:func:`~skeletor_core.geometry.surface.section_flatness`) at the middle of
    every ray not re-placed; the median must reach ``params.sheet_flatness``.
    The few rays between such a block and its end of the run (at most
    ``sheet_lead_rays``) join it when a layer of theirs continues the block's back
    (within ``distance_tolerance`` of its span): their first two layers are a
    sliver on the body's front (9000's chest seam), and their span is taken
    from their front to that layer.

    Returns
    -------
    keep : (N,) bool
        The rays that keep their middles.
    back : (N,) int64
        The layer (column of ``layers``) that closes each joined ray's span,
        -1 for the others.
    """
    n = len(t1)
    back = np.full(n, -1, dtype=np.int64)
    keep = body_before_sheet(t1, t2, replaced, params.sheet_lead_rays)
    rest = np.flatnonzero(~replaced & np.isfinite(t2))
    if not keep.any() or len(rest) < 2:
        return np.zeros(n, dtype=bool), back
    from ..geometry.surface import section_flatness

    mids = origins[rest] + (0.5 * (t1[rest] + t2[rest]))[:, None] * directions[rest]
    flat = section_flatness(mesh, mids, np.gradient(mids, axis=0))
    if not (np.isfinite(flat).any() and np.nanmedian(flat) >= params.sheet_flatness):
        return np.zeros(n, dtype=bool), back
    k = np.flatnonzero(keep)
    for first, lead in ((k[0], np.arange(k[0])), (k[-1], np.arange(k[-1] + 1, n))):
        if not 0 < len(lead) <= params.sheet_lead_rays:
            continue
        reach = params.distance_tolerance * (t2[first] - t1[first])
        for i in lead:
            with np.errstate(invalid="ignore"):
                gap = np.abs(layers[i] - t2[first])
            if np.isfinite(gap).any():
                j = int(np.nanargmin(gap))
                if gap[j] <= reach and layers[i, j] > t1[i]:
                    back[i], keep[i] = j, True
    return keep, back


def mirror_midline(front, back, plane, tolerance: float) -> np.ndarray:
    """Which rays cross a part lying across the mesh's mirror plane, seen along its normal.

    A midline part (a torso, a head, a tail seen from the side) is its own
    mirror image: a ray along the plane's normal enters it at a point and
    leaves it at that point's mirror image, and the middle of the two layers
    is on the plane, where the part's bone is.  The re-placement of 4.2.2
    (Figure 4-4) assumes the thin minority of a stroke's layer distances is
    a limb lying in front of a merged body; on a midline part the thin
    minority is something else (the two walls of a fish's mouth, the thin
    end of a tapering tail), and re-placing from the front layer would take
    the bone off the midline onto one side of the body.  In a run drawn along
    the midline (at least ``params.projection.mirror_midline_fraction`` of its
    rays mirrored) such a ray keeps its midpoint.  A ray through a near limb,
    the body and the far limb, all merged, is mirrored too: a stroke down a
    leg seen from the side has such rays where the thigh meets the body, a
    minority of its rays, and they are re-placed onto the near leg as in
    Figure 4-4.  This project's own rule; the thesis does not use symmetry.

    Parameters
    ----------
    front, back : (N, 3) float64
        The first and second layer hit of each ray (NaN where missing).
    plane : SymmetryPlane
    tolerance : float
        The back hit lies within this fraction of the layer distance of the
        front hit's mirror image.

    Returns
    -------
    (N,) bool
        False where a layer is missing.
    """
    front = np.asarray(front, dtype=np.float64)
    back = np.asarray(back, dtype=np.float64)
    n = np.asarray(plane.normal, dtype=np.float64)
    side = (front - np.asarray(plane.point, dtype=np.float64)) @ n
    mirrored = front - 2.0 * side[:, None] * n
    with np.errstate(invalid="ignore"):
        return (np.linalg.norm(mirrored - back, axis=1)
                <= tolerance * np.linalg.norm(back - front, axis=1))


def mirror_straddle(layers, pair, origins, directions, plane, tolerance: float) -> np.ndarray:
    """Which layer closes a ray's span across two mirror-image parts, one on each side.

    A run drawn along the mirror plane, seen along its normal, may pass over
    two parts that are each other's mirror images with a gap between them on
    the plane (a fish's head splitting into two lobes, two ears on top of a
    head, the walls of an open mouth): the ray's first two layers are then the
    near part alone, and their middle would take the bone off the plane onto
    one side.  The midline part's bone stays on the plane: its span runs from
    the chosen pair's front layer to the exit behind it that is that layer's
    mirror image (the far part's far side).  This project's own rule, with
    :func:`mirror_midline`'s tolerance.

    Parameters
    ----------
    layers : (N, L) float64
        Surface layers of each ray (:func:`surface_layers`), NaN where missing.
    pair : (N,) int64
        The pair of layers chosen per ray (:func:`continuing_pairs`).
    origins, directions : (N, 3) float64
    plane : SymmetryPlane
    tolerance : float
        The exit lies within this fraction of the span of the front layer's
        mirror image.

    Returns
    -------
    (N,) int64
        The index into ``layers`` of that exit, an odd index past the chosen
        pair's second layer; -1 where there is none.
    """
    layers = np.asarray(layers, dtype=np.float64)
    n, count = layers.shape
    out = np.full(n, -1, dtype=np.int64)
    normal = np.asarray(plane.normal, dtype=np.float64)
    rows = np.arange(n)
    t0 = layers[rows, 2 * pair]
    front = origins + np.nan_to_num(t0)[:, None] * directions
    side = (front - np.asarray(plane.point, dtype=np.float64)) @ normal
    mirrored = front - 2.0 * side[:, None] * normal
    for k in range(3, count, 2):
        tk = layers[:, k]
        ok = (out < 0) & (k > 2 * pair + 1) & np.isfinite(t0) & np.isfinite(tk)
        if not ok.any():
            continue
        hit = origins + np.nan_to_num(tk)[:, None] * directions
        gap = np.linalg.norm(hit - mirrored, axis=1)
        out[ok & (gap <= tolerance * np.abs(tk - t0))] = k
    return out


def _closed_by(t1, t2, f2, layers, faces, idx, rays, layer):
    """The rays ``rays`` of a run (``idx`` into the stroke's) close their span with
    ``layer`` of ``layers``: ``t2`` and ``f2`` updated in place, and the run's new layer
    distances and which of them are finite."""
    t2[rays] = layers[idx[rays], layer[rays]]
    f2[rays] = faces[idx[rays], layer[rays]]
    ds = t2 - t1
    return ds, ~np.isnan(ds)


def _open_crossings(n_rays: int, ray, distance, component, tolerance: float) -> np.ndarray:
    """(n_rays,) bool: the rays that cross some piece of the mesh an odd number of times.

    A ray crosses a closed piece an even number of times; hits of one piece closer than
    ``tolerance`` along the ray are one crossing (a ray through an edge reports both
    faces).  Per piece (:func:`~skeletor_core.geometry.surface.piece_crossings`), so
    that two closed pieces touching (a body's back on a sheet's front, one layer in
    :func:`surface_layers`) stay even.
    """
    out = np.zeros(n_rays, dtype=bool)
    cross = piece_crossings(ray, component, distance, tolerance)
    out[cross.ray[cross.odd]] = True
    return out


def _midline_ends(mesh, idx, t, layers, pair, origins, directions, plane, tolerance,
                  fraction):
    """The rays of a run drawn along the mirror plane, less those at its ends that lie
    over two mirrored parts only (:func:`mirror_straddle`), with the plane between them
    outside the mesh: the midline part ends where it splits in two, and its bone there.
    Where the plane between them is inside (a shell inside the part, an eye in a head),
    the ray stays: its span runs across the shell."""
    if len(idx) == 0:
        return idx
    o, d = origins[idx], directions[idx]
    front = o + t[idx, 0, None] * d
    mid = mirror_midline(front, o + t[idx, 1, None] * d, plane, tolerance)
    if mid.mean() < fraction:
        return idx
    close = mirror_straddle(layers[idx], pair[idx], o, d, plane, tolerance)
    across = (close >= 0) & ~mid
    if across.any():
        k = np.flatnonzero(across)
        span = 0.5 * (layers[idx[k], 2 * pair[idx[k]]] + layers[idx[k], close[k]])
        across[k] = ~points_inside(mesh, o[k] + span[:, None] * d[k])
    keep = np.flatnonzero(~across)
    if len(keep) == 0:
        return idx[:0]
    return idx[keep[0]:keep[-1] + 1]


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
        belong to different parts.  :func:`main_surface` applies it to the
        front hits (the pen slipped past a silhouette onto the part behind).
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


def _median_thickness(t: np.ndarray) -> float:
    """Median distance between the first two layers of rays ``t`` (N, 2), over the
    rays that met both: a grazing ray with one layer is no evidence (NaN if none)."""
    d = t[:, 1] - t[:, 0]
    d = d[np.isfinite(d)]
    return float(np.median(d)) if len(d) else np.nan


def main_surface(t, front, directions, max_slope: float, end_in_front: float = 0.0,
                 min_size: int = 1, over=None) -> np.ndarray:
    """The rays of one unbroken stretch of hits that lie on the stretch's main surface.

    Between neighbouring rays the stroke leaves the surface it was drawn on
    where it jumps onto a part lying wholly in front of or behind it
    (:func:`depth_breaks`) or where the front layer, the surface the user
    sees under the pen, jumps in depth (:func:`slope_breaks` of the front
    hits).  Those breaks cut the stretch into pieces; the piece with the
    most rays is the surface the stroke was drawn along, and a piece beyond
    a fragment counts as the same surface when its front layer continues
    the last kept ray's without a jump (a stroke along a thumb that crosses
    behind a finger for a moment).  The other pieces are the overshooting
    ends of a stroke drawn past its part onto a neighbour in front or
    behind, or the part crossed in front of it: they are not the bone the
    user drew and are dropped, seeds and all.

    A stroke drawn from a part onto a short one lying over it (from the head
    onto an ear card in front of it, 9000's ears) ends on a piece nearer the
    eye than the main one, and the piece on the head, where the stroke
    started, holds more rays: when the stroke's last piece (or its first,
    drawn from the ear's tip onto the head) lies in front of the main piece,
    is thinner (its median layer distance), over more of the mesh (``over``:
    most of its rays meet layers behind their pair), and holds at least
    ``end_in_front`` as many rays (and ``min_size``), it is the bone drawn
    instead (the larger, if both are).  Seen from behind, the head lies over
    the ear, but is the thicker: a stroke from the head onto that ear keeps
    the ear.
    An overshoot slips past a silhouette onto a part behind, or runs on past
    the part's end onto one sticking out in front of it (nothing behind): it
    is dropped.

    Parameters
    ----------
    t : (N, 2) float64
        First and second layer distance of each ray, all rays hitting.
    front : (N, 3) float64
        The front hit of each ray.
    directions : (N, 3) float64
        Unit ray directions.
    max_slope : float
        See :func:`slope_breaks`.
    end_in_front : float
        ``params.projection.end_in_front_fraction``; 0 keeps the largest piece.
    min_size : int
        Fewest rays of a last piece taken instead of the largest.
    over : (N,) bool, optional
        Which rays meet more layers behind their pair; without it, any last
        piece in front may be taken.

    Returns
    -------
    (N,) bool
        The rays kept.
    """
    n = len(t)
    keep = np.zeros(n, dtype=bool)
    if n == 0:
        return keep
    brk = depth_breaks(t) | slope_breaks(front, directions, max_slope)
    pieces = hit_runs(np.ones(n, bool), 1, breaks=brk)
    sizes = [b - a for a, b in pieces]
    m = int(np.argmax(sizes))

    def end_instead(e):
        """Whether end piece ``e`` is a card lying over the main piece, and large enough."""
        (a, b), (ma, mb) = pieces[e], pieces[m]
        near, main_near = (a, mb - 1) if e > m else (b - 1, ma)  # the rays either side
        in_front = (front[near] - front[main_near]) @ directions[near] < 0
        thinner = _median_thickness(t[a:b]) < _median_thickness(t[ma:mb])
        large = sizes[e] >= max(min_size, end_in_front * sizes[m])
        return (in_front and thinner and large
                and (over is None or np.mean(over[a:b]) >= 0.5))

    if end_in_front > 0:
        # the stroke starts or ends on a part in front of the one it was mostly drawn on,
        # the same test for either end, so the direction of drawing does not matter
        ends = [e for e in {0, len(pieces) - 1} - {m} if end_instead(e)]
        if ends:
            m = max(ends, key=lambda e: (sizes[e], e))
    a, b = pieces[m]
    keep[a:b] = True

    def continues(i, j):
        step = front[j] - front[i]
        along = abs(step @ directions[j])
        across = np.linalg.norm(step - (step @ directions[j]) * directions[j])
        return along <= max_slope * across

    last = a  # walk back from the main piece
    for pa, pb in reversed(pieces[:m]):
        if continues(last, pb - 1):
            keep[pa:pb] = True
            last = pa
    last = b - 1  # and on past it
    for pa, pb in pieces[m + 1:]:
        if continues(last, pa):
            keep[pa:pb] = True
            last = pb - 1
    return keep


def _joined(a: ProjectedRun, b: ProjectedRun) -> ProjectedRun:
    """The runs ``a`` and ``b`` (in stroke order) as one; ``a``'s suitable distance."""
    return ProjectedRun(
        points=np.vstack([a.points, b.points]),
        layer_distance=np.concatenate([a.layer_distance, b.layer_distance]),
        front_faces=np.concatenate([a.front_faces, b.front_faces]),
        back_faces=np.concatenate([a.back_faces, b.back_faces]),
        replaced=np.concatenate([a.replaced, b.replaced]),
        suitable_distance=a.suitable_distance,
        screen_index=np.concatenate([a.screen_index, b.screen_index]),
        stroke_points=a.stroke_points)


def bridge_misses(runs, directions, max_miss: int, max_slope: float,
                  face_components, missed=None) -> list:
    """Runs of one stroke joined across the short misses between them.

    A stroke drawn from a body onto a limb modelled as a separate piece (a
    flat card beside the body, 9000's thighs and arms) misses the mesh for a
    few rays between the two.  Split there, the piece on the body becomes a
    stub bone with an end joint at the gap, and the limb starts with one.
    Two consecutive runs are one bone when at most ``max_miss`` rays miss
    between them, the step from the last point of the first to the first
    point of the second does not jump in depth (:func:`slope_breaks`'
    ``max_slope``) and the two lie on different pieces of the mesh: the limb
    continues the body across the gap.  A stroke that leaves one piece's
    outline and comes back onto it (across the gap between two fingers, off
    a heel and back onto the foot) stays split, as in the thesis.  Each run
    keeps the points, layer distances and seed faces of its own projection.

    Parameters
    ----------
    runs : list of ProjectedRun
        In stroke order.
    directions : (M, 3) float64
        Unit ray direction of every screen point of the stroke.
    max_miss : int
        Most rays that may miss between two runs joined.
    max_slope : float
    face_components : (F,) int64
        The mesh's connected component of each face
        (:attr:`~skeletor_core.types.Mesh.face_components`).
    missed : (M,) bool, optional
        Which screen points' rays hit nothing; when given, a gap is bridged
        only if every ray in it missed (a gap of hits dropped as another
        surface is no miss).

    Returns
    -------
    list of ProjectedRun
    """
    out = list(runs[:1])
    for run in runs[1:]:
        prev = out[-1]
        miss = int(run.screen_index[0] - prev.screen_index[-1] - 1)
        step = run.points[0] - prev.points[-1]
        d = np.asarray(directions[run.screen_index[0]], dtype=np.float64)
        along = abs(float(step @ d))
        across = float(np.linalg.norm(step - (step @ d) * d))
        pieces = face_components[[prev.front_faces[-1], run.front_faces[0]]]
        gap = slice(prev.screen_index[-1] + 1, run.screen_index[0])
        missing = missed is None or bool(np.all(missed[gap]))
        if (0 < miss <= max_miss and missing and along <= max_slope * across
                and pieces[0] != pieces[1]):
            out[-1] = _joined(prev, run)
        else:
            out.append(run)
    return out


def project_screen_points(mesh: Mesh, camera: Camera, points, params=None,
                          engine=None, plane=None) -> list:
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
    plane : SymmetryPlane, optional
        The mesh's mirror plane (:func:`~skeletor_core.symmetry.find_symmetry_plane`);
        a point whose two layers mirror each other across it is not re-placed
        (:func:`mirror_midline`).

    Returns
    -------
    list of ProjectedRun
        One per run of consecutive rays that hit the mesh, in stroke order;
        empty when every ray misses or the stroke has a single point.

    Notes
    -----
    The stroke is split where its rays miss the mesh, except across a short
    miss between runs on different pieces of the mesh that meet without a
    jump in depth
    (:func:`bridge_misses`, ``params.max_bridged_miss``).  Within each run of
    hits, only the rays on the run's main surface are kept
    (:func:`main_surface`, ``params.surface_jumps = "drop"``): the pieces
    of the stroke that jumped onto another part in front or behind are
    dropped.  With ``"split"`` they become runs of their own instead.

    A point whose layer distance ``d`` exceeds the suitable distance
    ``d_s`` of its run by more than the vote's own tolerance
    (``d > (1 + delta) d_s``) is re-placed at ``front + d_s / 2`` along its
    ray: its second layer is taken to belong to another part (Figure 4-4).
    Distances within the tolerance count as "the same" in the vote, so they
    are not treated as errors.  Nor is a point whose two layers are mirror
    images of each other across ``plane``, in a run most of whose points are
    (:func:`mirror_midline`).  A ray that meets only one surface (an open
    mesh) is treated the same way.  A run in which no ray meets two layers
    has no suitable distance and is dropped.  The re-placed points make the
    bone continuous where the second layer jumps (the thesis keeps one bone
    there: "great change" of ``d`` is what the re-placement is for), so a
    run is not split again where only its middle points jump.
    """
    from ..params import ProjectionParams

    params = params or ProjectionParams()
    box = mesh_screen_box(mesh, camera)
    screen, n_screen = screen_samples(points, params.max_screen_step, params.max_stroke_rays,
                                      box)
    if n_screen < max(2, params.min_points) or len(screen) < 2:
        return []
    cast = (np.ones(len(screen), dtype=bool) if box is None
            else np.all((screen >= box[0]) & (screen <= box[1]), axis=1))
    # rays off the mesh's screen box miss it: they are not cast (nor computed from
    # coordinates that may overflow)
    origins, directions = np.zeros((len(screen), 3)), np.zeros((len(screen), 3))
    origins[cast], directions[cast] = camera.rays(screen[cast])
    directions[~cast] = camera.basis()[0]
    ray, dist, face = surface_hits(mesh, origins[cast], directions[cast], engine=engine)
    # a piece's surface inside another's solid (an arm sunk into a torso) is no layer
    keep = skin_hits(mesh, ray, dist, face, from_outside=True)
    ray, dist, face = ray[keep], dist[keep], face[keep]
    ray = np.flatnonzero(cast)[np.asarray(ray, dtype=np.int64)]
    t_all, f_all = surface_layers(len(screen), ray, dist, face,
                                  params.coincident_hits * mesh.scale, 8)
    open_rays = _open_crossings(len(screen), ray, dist, mesh.face_components[face],
                                params.coincident_hits * mesh.scale)
    if params.layer_pairs == "continuous":
        pair = continuing_pairs(t_all, params.depth_break_cost * len(screen), params.min_points)
    elif params.layer_pairs == "behind_occluders":
        pair = behind_occluders(t_all, params.min_points)
    else:
        raise ValueError(f"params.projection.layer_pairs must be 'continuous' or "
                         f"'behind_occluders', got {params.layer_pairs!r}")
    rows = np.arange(len(screen))
    t = np.stack([t_all[rows, 2 * pair], t_all[rows, 2 * pair + 1]], axis=1)
    f = np.stack([f_all[rows, 2 * pair], f_all[rows, 2 * pair + 1]], axis=1)
    runs = []
    min_run = max(2, params.min_points, int(np.ceil(params.min_run_fraction * n_screen)))
    hit = ~np.isnan(t[:, 0])
    front = origins + np.where(hit, t[:, 0], 0.0)[:, None] * directions
    # rays whose chosen pair of layers lies over more of the mesh behind it
    over = ~np.isnan(t_all[rows, np.minimum(2 * pair + 2, t_all.shape[1] - 1)]) & (
        2 * pair + 2 < t_all.shape[1])
    if params.surface_jumps == "drop":
        groups = []
        for start, stop in hit_runs(hit, 2):
            keep = main_surface(t[start:stop], front[start:stop], directions[start:stop],
                                params.max_depth_slope, params.end_in_front_fraction, min_run,
                                over[start:stop])
            groups.append(start + np.flatnonzero(keep))
    elif params.surface_jumps == "split":
        brk = depth_breaks(t)
        if len(t) > 1:
            brk |= slope_breaks(front, directions, params.max_depth_slope) & hit[1:] & hit[:-1]
        groups = [np.arange(a, b) for a, b in hit_runs(hit, 2, breaks=brk)]
    else:
        raise ValueError(f"params.projection.surface_jumps must be 'drop' or 'split', got "
                         f"{params.surface_jumps!r}")
    for idx in groups:
        if plane is not None and params.mirror_midline_tolerance > 0:
            idx = _midline_ends(mesh, idx, t, t_all, pair, origins, directions, plane,
                                params.mirror_midline_tolerance, params.mirror_midline_fraction)
        if len(idx) < min_run:
            continue
        t1, t2 = t[idx, 0], t[idx, 1]
        f1, f2 = f[idx, 0], f[idx, 1].copy()
        ds = t2 - t1
        finite = ~np.isnan(ds)
        # a ray that crosses a piece of the mesh an odd number of times crosses an open
        # sheet (a collar inside a body, a scan's hole): its first two layers need not be
        # one solid's two sides, and it does not vote while rays through closed ones do
        closed = finite & ~open_rays[idx]
        voters = closed if closed.any() else finite
        d_s = suitable_distance(ds[voters], params.distance_tolerance,
                                params.suitable_at_most_mean)
        if not np.isfinite(d_s):
            continue
        if params.flap_ends:
            back = flap_ends(t_all[idx], pair[idx], d_s, params.distance_tolerance,
                             params.depth_break_cost * len(screen))
            if np.any(back != 2 * pair[idx] + 1):
                t2, f2 = t_all[idx, back], f_all[idx, back]
                ds = t2 - t1
                d_s = suitable_distance(ds[voters], params.distance_tolerance,
                                        params.suitable_at_most_mean)
        replaced = ~finite | (np.where(finite, ds, 0.0) > (1.0 + params.distance_tolerance) * d_s)
        if params.replace_after_jumps:
            replaced &= ~finite | ~gradual_from_suitable(ds, d_s, params.distance_tolerance)
        if params.sheet_flatness > 0 and replaced.any():
            keep, back = _body_before_sheet(mesh, origins[idx], directions[idx], t_all[idx],
                                            t1, t2, replaced, params)
            joined = back >= 0
            if joined.any():
                ds, finite = _closed_by(t1, t2, f2, t_all, f_all, idx, joined, back)
            replaced &= ~keep
        middle = np.zeros(len(idx), dtype=bool)
        if params.middle_end_balance > 0 and replaced.any():
            middle = middle_ends(t1, t2, replaced & finite, params.middle_end_balance,
                                 params.middle_end_thickness)
            replaced &= ~middle
        on_midline = np.zeros(len(idx), dtype=bool)
        if plane is not None and params.mirror_midline_tolerance > 0:
            mid = mirror_midline(origins[idx] + t1[:, None] * directions[idx],
                                 origins[idx] + t2[:, None] * directions[idx], plane,
                                 params.mirror_midline_tolerance)
            if mid.mean() >= params.mirror_midline_fraction:
                on_midline = mid
                replaced &= ~mid
                # the rays over two mirrored parts with a gap on the plane between them
                # span both: the run stays on the plane (mirror_straddle)
                close = mirror_straddle(t_all[idx], pair[idx], origins[idx], directions[idx],
                                        plane, params.mirror_midline_tolerance)
                across = (close >= 0) & ~mid
                if across.any():
                    ds, finite = _closed_by(t1, t2, f2, t_all, f_all, idx, across, close)
                    replaced &= ~across
                    on_midline = mid | across
        t_mid = np.where(replaced, t1 + 0.5 * d_s, 0.5 * (t1 + np.where(finite, t2, t1)))
        d = np.where(replaced, d_s, ds)
        f2[replaced | middle] = -1  # a body's back seeds no limb
        moved = np.zeros(len(idx), dtype=bool)
        if params.end_on_tip_depth > 0:
            t_tip, d_tip = end_on_tip(ds, t1, t2, d_s, replaced | on_midline,
                                      params.distance_tolerance, params.min_points,
                                      params.end_on_tip_depth, params.end_on_tip_inside)
            moved = ~np.isnan(t_tip)
            t_mid = np.where(moved, t_tip, t_mid)
            d[moved] = d_tip
        if params.merged_tip_behind > 0 and not moved.any():
            t_tip, d_tip = merged_tip(ds, t1, t2, t_mid, t_all[idx], pair[idx], d_s, on_midline,
                                      params.distance_tolerance, params.min_points,
                                      params.merged_tip_behind)
            moved = ~np.isnan(t_tip)
            t_mid = np.where(moved, t_tip, t_mid)
            d[moved] = d_tip
            f2[moved] = -1  # their back layer is the other part's
        pts = origins[idx] + t_mid[:, None] * directions[idx]
        runs.append(ProjectedRun(points=pts, layer_distance=d, front_faces=f1, back_faces=f2,
                                 replaced=replaced, suitable_distance=d_s, screen_index=idx,
                                 stroke_points=n_screen))
    max_miss = int(np.floor(params.max_bridged_miss * n_screen))
    # a stroke sampled only inside the mesh's screen box (one longer than max_stroke_rays)
    # has gaps that do not count its rays: it is not bridged
    if not max_miss or len(runs) < 2 or len(screen) != n_screen:
        return runs
    return bridge_misses(runs, directions, max_miss, params.max_depth_slope,
                         mesh.face_components, missed=~hit)
