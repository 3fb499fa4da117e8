"""Clustering sketched bones and merging each cluster into a reference bone (4.4, 4.5).

Two sketched bones belong to the same group when all three criteria of 4.4
hold:

* **orientation**: the lines joining each bone's two ends form an angle of at
  most 45 degrees (the direction a stroke was drawn in does not matter);
* **overlapping** ("the same stretch of the same limb"): with one bone as
  the base and the other as the active bone, the closest points on the
  base to the active bone's two ends bound the base's overlapping segment;
  the shorter of the two bones' segments must be at least 50% of the
  shorter bone's length (the thesis' rule, :func:`overlapping`) and, by
  default, a third of the longer one's, and the two bones must run inside
  the same limb: over their overlap they come within the limb's radius of
  each other, half its layer distance (:func:`same_limb`);
* **locality** ("the same region of the mesh"): each bone's middle of the
  overlap gets a cutting plane perpendicular to the bone there; the piece
  of the mesh's cross-section by that plane whose loop encloses the middle
  point (the ring of the limb the bone runs in) is the bone's triangle
  list, and the two lists must share a triangle
  (:func:`cross_section_faces`).  Two bones in the same limb cut the same
  ring of triangles; two fingers side by side cut two separate rings
  (Figure 4-9c).  By default the test is made at the quarter points of the
  overlap as well as its middle and must hold at all three
  (``ClusteringParams.locality_stations``; 1 is the thesis' middle only):
  strokes fanning out from a common root, such as fingers drawn from the
  wrist, share the palm at their middle but not their fingers further on,
  and they are not duplicates of each other.

Each test is what 4.4 says the criterion is for; the thesis' own wording
of the overlap rule alone ("50% of the length of either line") lets a short
stroke anywhere along a long one's extent count as overlapping it (a neck
in the torso stroke's overshoot, a breast or shoulder stroke beside the
sternum, a leg parallel to a head stroke at the other end of the body, two
legs side by side), and a cutting plane through the body then finds the
same body ring for both; PSB sessions, one stroke per part, merged such
strokes into one bone.

**Groups are the connected components of this pairwise relation** (single
linkage): a stroke that duplicates any member of a group joins the group,
which is what 4.4 asks when it clusters "the new sketched line with the
existing similar lines" and what a user redrawing a bone several times from
different views expects.  Each group is then merged as 4.5 describes: start
from one bone, repeatedly merge in the member that overlaps the merged bone
most, averaging each node of the overlap with the nearest point of the other
bone's overlap and keeping the parts beyond it.
"""

from __future__ import annotations

import numpy as np

from ..geometry.polylines import arc_lengths, closest_points, point_at_arc_length, sub_polyline
from ..types import Mesh, ReferenceBone, SketchedBone

__all__ = [
    "chord_angle_deg",
    "overlap_lengths",
    "overlapping",
    "overlap_stations",
    "cross_section_faces",
    "same_group",
    "group_bones",
    "merge_two",
    "merge_group",
    "cluster_bones",
    "clear_pair_memo",
]


def chord_angle_deg(p, q) -> float:
    """The angle between the end-to-end lines of two polylines, in [0, 90] degrees.

    Undirected: a bone drawn the other way round has the same orientation.
    90 when either polyline's ends coincide.
    """
    a = np.asarray(p[-1], float) - np.asarray(p[0], float)
    b = np.asarray(q[-1], float) - np.asarray(q[0], float)
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 90.0
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / (na * nb), 0.0, 1.0))))


def overlap_lengths(p, q) -> tuple:
    """How much two polylines overlap, each taken as the base in turn (4.4).

    Returns
    -------
    on_p : float
        Distance between the closest points on ``p`` to ``q``'s two ends.
    on_q : float
        Distance between the closest points on ``q`` to ``p``'s two ends.
    """
    cp, _, _ = closest_points(p, np.asarray(q)[[0, -1]])
    cq, _, _ = closest_points(q, np.asarray(p)[[0, -1]])
    return float(np.linalg.norm(cp[1] - cp[0])), float(np.linalg.norm(cq[1] - cq[0]))


def overlapping(p, q, fraction: float = 0.5, rule: str = "either",
                info: dict | None = None, mutual: bool = True,
                longer_fraction: float = 0.0) -> bool:
    """The overlapping criterion of 4.4.

    Each bone is taken as the base in turn: the closest points on the base
    to the active bone's two ends bound the base's overlapping segment
    (:func:`overlap_lengths`).  The thesis asks their distance to be "equal
    to or larger than 50% of the length of either line", which reads two ways:

    * ``"either"`` (default): at least ``fraction`` of one bone's length
      (the shorter);
    * ``"both"``: at least ``fraction`` of each bone's length (the longer);
    * ``"contained"``: ``"either"`` when both ends of the shorter bone have
      their closest points strictly inside the longer one, ``"both"``
      otherwise.

    Two further conditions make the test say what 4.4 uses it for, that the
    two bones draw *the same stretch* of the mesh:

    * ``mutual`` (default True): the overlap is the *shorter* of the two
      overlapping segments, not the longer.  4.4's locality test takes the
      middle of "the projected overlapping segment of each of the two
      sketched bones", so both must have one.  Taking the longer would let a
      leg overlap a head stroke lying parallel to it at the other end of the
      body: the leg's ends project onto the whole head stroke while the head
      stroke's ends project onto a single point of the leg.
    * ``longer_fraction`` (default 0, off here; see
      :class:`~skeletor_core.params.ClusteringParams`): the overlap must
      also be at least this fraction of the *longer* bone.  With "either"
      alone any short stroke inside a long one's extent overlaps it (a neck
      stroke inside the torso stroke's overshoot, a stroke along a breast or
      a shoulder beside the sternum); a redrawn bone covers a good part of
      the bone it redraws, even when a gap or a bend cut one of them short.

    Parameters
    ----------
    p, q : (N, D), (M, D) float64
    fraction : float
    rule : {"either", "both", "contained"}
    info : dict, optional
        Filled with ``overlap``, ``reference_length`` (and ``contained``).
    mutual : bool
    longer_fraction : float
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    info = info if info is not None else {}
    lp, lq = float(arc_lengths(p)[-1]), float(arc_lengths(q)[-1])
    if min(lp, lq) <= 0:
        return False
    on_p, on_q = overlap_lengths(p, q)
    if rule == "either":
        ref = min(lp, lq)
    elif rule == "both":
        ref = max(lp, lq)
    elif rule == "contained":
        long_, short = (p, q) if lp >= lq else (q, p)
        _, s, _ = closest_points(long_, short[[0, -1]])
        inside = bool(np.all((s > 0) & (s < max(lp, lq))))
        ref = min(lp, lq) if inside else max(lp, lq)
        info["contained"] = inside
    else:
        raise ValueError(f"rule must be 'either', 'both' or 'contained', got {rule!r}")
    ov = min(on_p, on_q) if mutual else max(on_p, on_q)
    info["overlap"], info["reference_length"] = ov, ref
    return ov >= fraction * ref and ov >= longer_fraction * max(lp, lq)


def same_limb(p, q, thickness_p, thickness_q, factor: float = 0.5, quantile: float = 0.25,
              info: dict | None = None) -> bool:
    """Whether two overlapping bones run inside the same limb (4.4, overlapping).

    Each node of a bone's overlapping segment is measured against the other
    bone; the ``quantile`` of those distances (taken for each bone in turn,
    the larger kept) must not exceed ``factor`` times the limb's thickness
    there, the median layer distance ``d`` (4.2.2: the depth of the limb
    along the ray, its diameter) of the thicker bone over its overlapping
    segment.  With ``factor = 0.5`` the other bone must come within the
    limb's radius: inside the limb.

    This is what "overlap each other ... in the 3D space" asks of two bones
    beyond their extents along each other: two strokes redrawing one limb
    both lie inside it (the middle of its two layers, seen from two views),
    while strokes along two neighbouring parts that happen to lie parallel
    (two legs, a leg and the head, the two breasts or shoulders on a chest)
    lie a part's width or more apart.  A quantile rather than the median
    lets a redrawn chain pass whose part inside the body was placed
    differently from each view (the two layers of a ray through the pelvis
    differ with the view) while its limb part coincides.

    Parameters
    ----------
    p, q : (N, 3), (M, 3) float64
    thickness_p, thickness_q : (N,), (M,) float64
        Layer distance of each node (:attr:`SketchedBone.layer_distance`).
    factor : float
        > 0.
    quantile : float
        In [0, 1].
    info : dict, optional
        Filled with ``separation`` and ``thickness``.
    """
    info = info if info is not None else {}
    seps, thick = [], []
    for x, y, tx in ((p, q, thickness_p), (q, p, thickness_q)):
        x = np.asarray(x, dtype=np.float64)
        tx = np.asarray(tx, dtype=np.float64)
        s0, s1 = overlap_interval(x, y)
        arc = arc_lengths(x)
        inside = (arc >= s0) & (arc <= s1)
        if not inside.any():
            inside = np.arange(len(x)) == int(np.argmin(np.abs(arc - 0.5 * (s0 + s1))))
        nodes = np.flatnonzero(inside)
        if len(nodes) > 64:  # evenly spread nodes are enough for a quantile
            nodes = nodes[np.linspace(0, len(nodes) - 1, 64).round().astype(np.int64)]
        _, _, d = closest_points(y, x[nodes])
        seps.append(float(np.quantile(d, quantile)))
        thick.append(float(np.median(tx[inside])))
    info["separation"], info["thickness"] = max(seps), max(thick)
    return max(seps) <= factor * max(thick)


def overlap_interval(p, q) -> tuple:
    """``(s0, s1)``, ``s0 <= s1``: arc lengths on ``p`` of the closest points to ``q``'s ends."""
    _, s, _ = closest_points(p, np.asarray(q)[[0, -1]])
    return float(min(s)), float(max(s))


def overlap_stations(p, q, count: int = 1, reverse: bool = False) -> tuple:
    """Points along ``p``'s overlap with ``q`` and ``p``'s direction at each.

    Parameters
    ----------
    p, q : (N, 3), (M, 3) float64
    count : int
        How many stations: at fractions ``k / (count + 1)``, ``k = 1..count``,
        of the overlap (``count = 1``: its middle, as in 4.4).
    reverse : bool
        Number the fractions from the other end (for a bone drawn the other
        way round, so that station ``k`` of both bones faces the same place).

    Returns
    -------
    points : (count, 3) float64
        Stations on ``p``, between its closest points to the ends of ``q``.
    directions : (count, 3) float64
        Unit chord of ``p`` over a window of one station spacing around each
        station (the whole overlap for a single station; all of ``p`` when
        the overlap is a single point).
    """
    s0, s1 = overlap_interval(p, q)
    frac = np.arange(1, count + 1) / (count + 1)
    if reverse:
        frac = 1.0 - frac
    s = s0 + frac * (s1 - s0)
    half = 0.5 * (s1 - s0) / (count + 1) * (2 if count == 1 else 1)
    points = point_at_arc_length(p, s)
    a = point_at_arc_length(p, s - half)
    b = point_at_arc_length(p, s + half)
    directions = b - a
    whole = np.asarray(p[-1], float) - np.asarray(p[0], float)
    n = np.linalg.norm(directions, axis=1)
    directions[n == 0] = whole
    n = np.linalg.norm(directions, axis=1, keepdims=True)
    return points, np.divide(directions, n, out=np.zeros_like(directions), where=n > 0)


# --------------------------------------------------------------------------- locality


def cross_section_faces(mesh: Mesh, point, normal, band: float) -> np.ndarray:
    """The triangles of the mesh's cross-section around a point (4.4 locality).

    The cutting plane through ``point`` with normal ``normal`` cuts the
    mesh; the faces within ``band`` of it, grouped into edge-connected
    pieces, are the candidate triangle lists.  The list of ``point`` is the
    piece whose section loop *encloses* it (winding number of the piece's
    exact plane section around the point, in the plane): the ring of the
    limb the bone runs in, "the neighboring mesh triangles ... to the middle
    point" of 4.4.  Where several pieces enclose it (a hollow shape), the
    nearest of them; where none does (the point lies outside the mesh), the
    piece that comes nearest.  Taking the nearest piece always would let a
    bone running along a limb pick a small feature closer to its middle
    than the limb's own wall (a spike, a fold), and a redrawn bone of the
    same limb pick the wall: they would share nothing.

    Parameters
    ----------
    mesh : Mesh
    point : (3,) float64
        A point of the cutting plane (the middle of a bone's overlap).
    normal : (3,) float64
        The plane's normal (the bone's direction there); need not be unit.
    band : float
        Faces within this distance of the plane count as cut by it, >= 0
        (a slab rather than a plane, so that two bones cutting the same limb
        at slightly different places still share triangles).

    Returns
    -------
    (K,) int64
        Sorted faces of the piece; empty when the plane misses the mesh.
    """
    point = np.asarray(point, dtype=np.float64)
    normal = np.asarray(normal, dtype=np.float64)
    nn = np.linalg.norm(normal)
    if nn == 0:
        raise ValueError("normal must not be the zero vector")
    normal = normal / nn
    return np.sort(_ring_piece(mesh, _mesh_cache(mesh), point, normal, band))


def _ring_piece(mesh: Mesh, cache: dict, point, normal, band: float) -> np.ndarray:
    """The piece of the slab-cut faces around ``point`` (unsorted), see cross_section_faces.

    Only faces whose bounding sphere (centroid, farthest vertex) reaches the
    slab are tested vertex by vertex, and the pieces are found among the cut
    faces alone, so that the cost follows the size of the cut rather than
    of the mesh.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    from trimesh.triangles import closest_point

    offset = point @ normal
    # cells of a coarse grid the slab reaches, then their faces whose sphere it reaches
    cell_d = np.abs(cache["cell_centres"] @ normal - offset)
    cells = np.flatnonzero(cell_d <= cache["cell_reach"] + band)
    if len(cells) == 0:
        return cells
    starts, counts = cache["cell_start"][cells], cache["cell_count"][cells]
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    rel = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    cand = cache["cell_faces"][np.repeat(starts, counts) + rel]
    dc = cache["centroids"][cand] @ normal - offset
    cand = np.sort(cand[np.abs(dc) <= cache["face_radii"][cand] + band])
    if len(cand) == 0:
        return cand
    tri = mesh.faces[cand]
    vsd = cache["vertices"] @ normal - offset  # signed distance of every vertex
    sd = vsd[tri]  # (C, 3)
    # a face is cut unless wholly above or below the slab
    cut_mask = ~((sd > band).all(axis=1) | (sd < -band).all(axis=1))
    cut = cand[cut_mask]
    if len(cut) == 0:
        return cut
    sd = sd[cut_mask]
    # components of the cut faces by shared edges (a missing neighbour is a self-loop)
    with cache["lock"]:  # the scratch is -1 everywhere between calls; slot -1: "no neighbour"
        local = cache["scratch"]
        local[cut] = np.arange(len(cut))
        nb = local[mesh.face_neighbors[cut]]
        local[cut] = -1
    own = np.repeat(np.arange(len(cut)), 3).reshape(-1, 3)
    indices = np.where(nb >= 0, nb, own).ravel()
    graph = csr_matrix((np.ones(len(indices), np.int8), indices,
                        np.arange(0, len(indices) + 1, 3)), shape=(len(cut), len(cut)))
    n_pieces, labels = connected_components(graph, directed=True, connection="weak")
    if n_pieces == 1:
        return cut
    enclosing = _enclosing_pieces(mesh, cut, sd, labels, n_pieces, point, normal)
    if len(enclosing) == 1:
        return cut[labels == enclosing[0]]
    # exact point-triangle distances only for the faces that can be the nearest: a
    # triangle is no farther than its centroid and no nearer than that less its radius
    sel = np.flatnonzero(np.isin(labels, enclosing)) if len(enclosing) else np.arange(len(cut))
    dist = np.linalg.norm(cache["centroids"][cut[sel]] - point, axis=1)
    near = sel[dist - cache["face_radii"][cut[sel]] <= dist.min()]
    foot = closest_point(mesh.vertices[mesh.faces[cut[near]]],
                         np.broadcast_to(point, (len(near), 3)))
    seed = near[int(np.argmin(np.linalg.norm(foot - point, axis=1)))]
    return cut[labels == labels[seed]]


def _enclosing_pieces(mesh: Mesh, cut, sd, labels, n_pieces: int, point, normal) -> np.ndarray:
    """Labels of the pieces whose exact plane section loops around ``point``.

    The point-in-polygon ray test, in the cutting plane: a ray from
    ``point`` along a direction ``u`` of the plane crosses a closed loop
    around the point an odd number of times and any other loop an even
    number of times.  Only the faces crossed both by the cutting plane and
    by the plane through the ray (normal ``w = normal x u``) can hold a
    segment that the ray crosses, so only theirs are computed.

    Parameters
    ----------
    cut : (K,) int64
        The cut faces.
    sd : (K, 3) float64
        Signed distances of their vertices from the cutting plane.
    labels : (K,) int64
        Their pieces.
    """
    u = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(normal, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    pos = sd > 0
    crossing = pos.any(axis=1) & ~pos.all(axis=1)
    if not crossing.any():
        return np.zeros(0, dtype=np.int64)
    idx = np.flatnonzero(crossing)
    v = mesh.vertices[mesh.faces[cut[idx]]] - point  # (C, 3, 3)
    sw = v @ w
    near_ray = (sw > 0).any(axis=1) & (sw <= 0).any(axis=1)
    idx, v, sw = idx[near_ray], v[near_ray], sw[near_ray]
    if len(idx) == 0:
        return np.zeros(0, dtype=np.int64)
    s, p_ = sd[idx], pos[idx]
    a_i, b_i = np.array([0, 1, 2]), np.array([1, 2, 0])
    edge_cross = p_[:, a_i] != p_[:, b_i]  # (C, 3): exactly two per face
    sa, sb = s[:, a_i], s[:, b_i]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(edge_cross, sa / (sa - sb), 0.0)
    x = v @ u
    # plane-section points on the crossed edges, in (x along u, y along w)
    px = x[:, a_i] + t * (x[:, b_i] - x[:, a_i])
    py = sw[:, a_i] + t * (sw[:, b_i] - sw[:, a_i])
    skip = np.argmin(edge_cross, axis=1)  # the edge not crossed
    rows = np.arange(len(idx))
    i0, i1 = (skip + 1) % 3, (skip + 2) % 3
    x0, y0, x1, y1 = px[rows, i0], py[rows, i0], px[rows, i1], py[rows, i1]
    straddle = (y0 > 0) != (y1 > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        xr = x0 + (x1 - x0) * (-y0) / (y1 - y0)
    hits = straddle & (xr > 0)
    count = np.bincount(labels[idx[hits]], minlength=n_pieces)
    return np.flatnonzero(count % 2 == 1)


_CACHES = None


def clear_pair_memo(mesh: Mesh | None = None) -> None:
    """Forget the remembered pair verdicts of :func:`group_bones` (of one mesh, or all)."""
    if _CACHES is None:
        return
    for m, cache in list(_CACHES.items()):
        if mesh is None or m is mesh:
            cache["pairs"].clear()


def _face_grid(centroids: np.ndarray, radii: np.ndarray, per_cell: int = 4) -> dict:
    """A coarse grid over the face centroids, about ``per_cell`` faces a cell.

    Each cell keeps its faces (``cell_faces[cell_start:cell_start + cell_count]``),
    its centre and its reach: the half diagonal of the cell plus the largest
    radius of its faces, so that a plane farther than that from the centre
    cuts none of them.
    """
    n = max(len(centroids), 1)
    lo, hi = centroids.min(axis=0), centroids.max(axis=0)
    side = max(1, int(round((n / per_cell) ** (1 / 3))))
    size = np.maximum((hi - lo) / side, 1e-12)
    ijk = np.minimum(((centroids - lo) / size).astype(np.int64), side - 1)
    cell = (ijk[:, 0] * side + ijk[:, 1]) * side + ijk[:, 2]
    order = np.argsort(cell, kind="stable")
    count = np.bincount(cell, minlength=side ** 3)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    g = np.arange(side)
    ci, cj, ck = np.meshgrid(g, g, g, indexing="ij")
    centres = lo + (np.stack([ci.ravel(), cj.ravel(), ck.ravel()], axis=1) + 0.5) * size
    reach = np.zeros(side ** 3)
    np.maximum.at(reach, cell, radii)
    reach += 0.5 * float(np.linalg.norm(size))
    return {"cell_faces": order, "cell_start": start, "cell_count": count,
            "cell_centres": centres, "cell_reach": reach}


def _mesh_cache(mesh: Mesh) -> dict:
    """Per-mesh arrays the cross-sections reuse (kept as long as the mesh lives)."""
    global _CACHES
    import threading
    import weakref

    if _CACHES is None:
        _CACHES = weakref.WeakKeyDictionary()
    cache = _CACHES.get(mesh)
    if cache is None:
        faces = mesh.faces
        radius = np.linalg.norm(mesh.vertices[faces] - mesh.face_centroids[:, None], axis=2)
        radii = radius.max(axis=1)
        cache = {"centroids": np.ascontiguousarray(mesh.face_centroids),
                 "vertices": np.ascontiguousarray(mesh.vertices),
                 "scratch": np.full(mesh.n_faces + 1, -1, dtype=np.int64),
                 "lock": threading.Lock(),
                 "face_radii": radii,
                 "pairs": {}}
        cache.update(_face_grid(mesh.face_centroids, radii))
        _CACHES[mesh] = cache
    return cache


# --------------------------------------------------------------------------- grouping


def same_group(mesh: Mesh, p, q, params=None, details: dict | None = None,
               thickness_p=None, thickness_q=None) -> bool:
    """Whether two sketched-bone polylines belong to the same group (4.4).

    The tests, cheapest first: orientation (:func:`chord_angle_deg`),
    overlapping (:func:`overlapping`, then :func:`same_limb` when both
    thicknesses are given), locality (:func:`cross_section_faces` at
    ``params.locality_stations`` stations of the overlap, the middle first).

    Parameters
    ----------
    mesh : Mesh
    p, q : (N, 3), (M, 3) float64
        The two bones' polylines.
    params : ClusteringParams, optional
    details : dict, optional
        Filled with ``angle_deg``, ``overlap``, ``reference_length``,
        ``separation`` and ``thickness`` and ``shared_faces`` (as far as
        the tests get), for inspection and tests.
    thickness_p, thickness_q : (N,), (M,) float64, optional
        The bones' layer distances; without them :func:`same_limb` is not
        applied.
    """
    from ..params import ClusteringParams

    params = params or ClusteringParams()
    info = details if details is not None else {}
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    info["angle_deg"] = chord_angle_deg(p, q)
    if info["angle_deg"] > params.max_angle_deg:
        return False
    if not overlapping(p, q, params.overlap_fraction, params.overlap_rule, info,
                       params.overlap_mutual, params.overlap_longer_fraction):
        return False
    if (params.same_limb_factor > 0 and thickness_p is not None and thickness_q is not None
            and not same_limb(p, q, thickness_p, thickness_q, params.same_limb_factor,
                              params.same_limb_quantile, info)):
        return False
    band = params.plane_band * mesh.scale
    opposite = (p[-1] - p[0]) @ (q[-1] - q[0]) < 0
    mp, dp = overlap_stations(p, q, params.locality_stations)
    mq, dq = overlap_stations(q, p, params.locality_stations, reverse=opposite)
    info["shared_faces"] = []
    # the middle first (the thesis' own test, and the one most pairs fail)
    order = sorted(range(params.locality_stations),
                   key=lambda k: abs(k - (params.locality_stations - 1) / 2))
    for k in order:
        fp = cross_section_faces(mesh, mp[k], dp[k], band)
        fq = cross_section_faces(mesh, mq[k], dq[k], band)
        shared = int(len(np.intersect1d(fp, fq, assume_unique=True)))
        info["shared_faces"].append(shared)
        if shared == 0:
            return False
    return True


def group_bones(mesh: Mesh, polylines, params=None, thicknesses=None) -> list:
    """Groups of bones, as sorted index lists, ordered by their first member.

    The groups are the connected components of :func:`same_group` over all
    pairs (single linkage; see the module docstring).  The orientation test
    is made for all pairs at once; the verdict on each pair is remembered
    per mesh (keyed by the two polylines' contents, their thicknesses and
    the parameters), so that re-clustering after every new stroke, as the
    app does, only tests the new bones against the others.

    Parameters
    ----------
    mesh : Mesh
    polylines : sequence of (N_i, 3) float64
    params : ClusteringParams, optional
    thicknesses : sequence of (N_i,) float64, optional
        Layer distance per node of each bone, for :func:`same_limb`.
    """
    import hashlib
    from dataclasses import astuple

    from ..params import ClusteringParams

    params = params or ClusteringParams()
    polys = [np.ascontiguousarray(p, dtype=np.float64) for p in polylines]
    n = len(polys)
    if n == 0:
        return []
    if thicknesses is None:
        thick = [None] * n
    else:
        thick = [np.ascontiguousarray(t, dtype=np.float64) for t in thicknesses]
        if len(thick) != n or any(t.shape != (len(p),) for t, p in zip(thick, polys)):
            raise ValueError("thicknesses must hold one (N_i,) array per polyline")
    memo = _mesh_cache(mesh)["pairs"]
    if len(memo) > 200_000:
        memo.clear()
    pkey = astuple(params)
    keys = [hashlib.blake2b(p.tobytes() + (b"" if t is None else b"|" + t.tobytes()),
                            digest_size=16).digest() + bytes(str(p.shape), "ascii")
            for p, t in zip(polys, thick)]

    def verdict(i: int, j: int) -> bool:
        key = (keys[i], keys[j], pkey)
        v = memo.get(key)
        if v is None:
            v = memo[key] = same_group(mesh, polys[i], polys[j], params, None,
                                       thick[i], thick[j])
        return v

    label = np.arange(n)
    members = {i: [i] for i in range(n)}
    failed: dict = {}
    for i, js in _candidate_rows(polys, thick, params):
        js = js[label[js] != label[i]]
        for c in dict.fromkeys(label[js].tolist()):  # each other group once, nearest first
            a = int(label[i])
            if a == c:
                continue
            pair = (min(a, c), max(a, c))
            for j in js[label[js] == c]:
                if failed.get(pair, 0) >= params.max_group_pair_tests:
                    break
                if verdict(i, int(j)):
                    keep, gone = (a, c) if len(members[a]) >= len(members[c]) else (c, a)
                    label[members[gone]] = keep
                    members[keep].extend(members.pop(gone))
                    break
                failed[pair] = failed.get(pair, 0) + 1
    groups: dict = {}
    for i in range(n):
        groups.setdefault(int(label[i]), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def _candidate_rows(polys, thick, params, chunk: int = 256):
    """``(i, js)`` for each bone: the later bones ``j > i`` that may be in its group.

    The necessary conditions of :func:`same_group` that need no mesh, made
    for a block of rows at a time (memory ``chunk * n``, not ``n * n``):
    the orientation test, and with :func:`same_limb` on, that the bones'
    bounding boxes come within ``same_limb_factor`` thicknesses of each
    other (the quantile of their node distances is at least the distance
    between the boxes).  ``js`` is ordered nearest first (by the bones' ends).
    """
    n = len(polys)
    chords = np.array([p[-1] - p[0] for p in polys])
    lengths = np.linalg.norm(chords, axis=1)
    unit = np.divide(chords, lengths[:, None], out=np.zeros_like(chords),
                     where=lengths[:, None] > 0)
    lo = np.array([p.min(axis=0) for p in polys])
    hi = np.array([p.max(axis=0) for p in polys])
    ends = np.array([p[[0, -1]] for p in polys])
    limb = params.same_limb_factor > 0 and thick[0] is not None
    reach = (params.same_limb_factor * np.array([t.max() if len(t) else 0.0 for t in thick])
             if limb else None)
    cos_min = np.cos(np.radians(params.max_angle_deg)) - 1e-12
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        rows = np.arange(start, stop)
        ok = np.abs(unit[rows] @ unit.T) >= cos_min
        ok &= (lengths[rows, None] > 0) & (lengths[None, :] > 0)
        ok &= np.arange(n)[None, :] > rows[:, None]
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo[None] - hi[rows, None],
                                                        lo[rows, None] - hi[None])), axis=2)
        if limb:
            # 1e-9 of slack: the test itself compares the same lengths computed otherwise
            ok &= gap <= np.maximum(reach[rows, None], reach[None, :]) * (1 + 1e-9) + 1e-300
        # nearest first: the summed distance of the two bones' ends (either way round), so
        # that a redrawn bone is tried first against the copies it most resembles
        a, b = ends[rows, 0], ends[rows, 1]
        apart = np.minimum(
            np.linalg.norm(a[:, None] - ends[None, :, 0], axis=2)
            + np.linalg.norm(b[:, None] - ends[None, :, 1], axis=2),
            np.linalg.norm(a[:, None] - ends[None, :, 1], axis=2)
            + np.linalg.norm(b[:, None] - ends[None, :, 0], axis=2))
        for r, i in enumerate(rows):
            js = np.flatnonzero(ok[r])
            if len(js):
                yield int(i), js[np.argsort(apart[r, js], kind="stable")]


# --------------------------------------------------------------------------- merging


def merge_two(p, q, weight_p: float = 1.0, weight_q: float = 1.0) -> np.ndarray:
    """Merge two overlapping bones into one polyline (4.5).

    ``q`` is first turned to run the same way as ``p``.  The overlap of each
    (``ov_p``: the part of ``p`` between its closest points to ``q``'s ends;
    ``ov_q`` likewise) is replaced by the average of every node of ``ov_p``
    with its nearest point on ``ov_q`` (the thesis pairs nearest nodes; the
    nearest point of the polyline is the same in the limit of dense nodes and
    does not zigzag when ``q`` is sampled more coarsely).  The parts of the
    bones beyond the overlap are kept: the merged bone spans both.

    Parameters
    ----------
    p, q : (N, D), (M, D) float64
    weight_p, weight_q : float
        Weights of the average, e.g. how many sketched bones each already
        merges, so that a group's reference bone is the mean of all members.

    Returns
    -------
    (K, D) float64
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if (p[-1] - p[0]) @ (q[-1] - q[0]) < 0:
        q = q[::-1]
    sp, sq = arc_lengths(p), arc_lengths(q)
    p0, p1 = overlap_interval(p, q)
    q0, q1 = overlap_interval(q, p)
    ov_p = sub_polyline(p, p0, p1)
    ov_q = sub_polyline(q, q0, q1)
    near, _, _ = closest_points(ov_q, ov_p)
    w = weight_p / (weight_p + weight_q)
    middle = w * ov_p + (1.0 - w) * near
    head_p, head_q = p[sp < p0], q[sq < q0]
    tail_p, tail_q = p[sp > p1], q[sq > q1]
    head = head_p if p0 >= q0 else head_q
    tail = tail_p if (sp[-1] - p1) >= (sq[-1] - q1) else tail_q
    out = np.vstack([head, middle, tail])
    keep = np.concatenate([[True], np.any(np.diff(out, axis=0) != 0, axis=1)])
    return out[keep]


def merge_group(polylines, weights=None, candidates: int | None = None) -> np.ndarray:
    """Merge a group of bones into one polyline, two at a time (4.5).

    Starts from the first bone and merges in, each time, the remaining bone
    that overlaps the merged one most (so that a group linked through a
    chain of duplicates still merges neighbour by neighbour).  With
    ``candidates``, each step rescores only that many of the remaining
    bones, those that scored highest the step before (exact while no more
    remain; linear rather than quadratic in a large group's size).
    """
    polys = [np.asarray(p, dtype=np.float64) for p in polylines]
    weights = [1.0] * len(polys) if weights is None else [float(w) for w in weights]
    merged, wm = polys[0], weights[0]
    rest = np.arange(1, len(polys))
    last = np.full(len(polys), np.inf)  # every bone is scored on the first step
    while len(rest):
        top = rest
        if candidates is not None and len(rest) > candidates:
            top = np.sort(rest[np.argpartition(-last[rest], candidates - 1)[:candidates]])
        for k in top:
            last[k] = max(overlap_lengths(merged, polys[k]))
        k = int(top[np.argmax(last[top])])  # the first of the best, as before
        rest = rest[rest != k]
        merged = merge_two(merged, polys[k], wm, weights[k])
        wm += weights[k]
    return merged


def cluster_bones(mesh: Mesh, sketched_bones, params=None) -> list:
    """Cluster sketched bones into reference bones (4.4) and merge each group (4.5).

    Parameters
    ----------
    mesh : Mesh
    sketched_bones : sequence of SketchedBone
    params : Params, optional

    Returns
    -------
    list of ReferenceBone
        One per group, ordered by each group's first member (so the reference
        bones of earlier strokes keep their index as strokes are added).  A
        reference bone carries the union of its members' seed triangles, its
        strokes and its members' ``(stroke, piece)``.
    """
    from ..params import Params
    from ._validate import check_mesh, check_params

    check_mesh(mesh)
    params = params or Params()
    check_params(params)
    bones = list(sketched_bones)
    for i, b in enumerate(bones):
        if not isinstance(b, SketchedBone):
            raise TypeError(f"sketched_bones[{i}] must be a SketchedBone, got "
                            f"{type(b).__name__}")
    out = []
    for group in group_bones(mesh, [b.points for b in bones], params.clustering,
                             [b.layer_distance for b in bones]):
        members = [bones[i] for i in group]
        pts = members[0].points if len(members) == 1 else merge_group(
            [m.points for m in members], candidates=params.clustering.merge_candidates)
        seeds = np.unique(np.concatenate([m.seed_faces for m in members]))
        out.append(ReferenceBone(
            points=pts, seed_faces=seeds,
            strokes=tuple(sorted({m.stroke for m in members})),
            members=tuple((m.stroke, m.piece) for m in members)))
    return out
