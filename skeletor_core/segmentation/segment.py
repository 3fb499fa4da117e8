"""``segment``: one part per reference bone by multiple-region growing (ch. 5)."""

from __future__ import annotations

import numpy as np

from ..geometry.polylines import closest_points_pruned
from ..params import Params, SegmentationParams
from ..types import Mesh, ReferenceBone, Segmentation
from . import metric
from .boundaries import find_boundaries
from .growing import grow_regions

__all__ = ["segment", "SegmentationInputs", "prepare", "resolve_seeds", "metric_costs",
           "trim_bone_ends"]


class SegmentationInputs:
    """The static quantities of a segmentation: adjacency, bone distances, orientation.

    Attributes
    ----------
    indptr, indices : CSR face adjacency (:func:`.metric.face_adjacency`)
    length : float
        The length distances are divided by (:func:`.metric.metric_length`).
    distance : (F, R) float64
        ``D_B``: distance of each face centroid to each reference bone, in
        units of ``length``.
    cos_theta1 : (F, R) float64
        ``cos(theta_1)`` of Eq. 5.4.4 (:func:`.metric.orientation_term`).
    """

    def __init__(self, indptr, indices, length, distance, cos_theta1):
        self.indptr = indptr
        self.indices = indices
        self.length = length
        self.distance = distance
        self.cos_theta1 = cos_theta1


def _mesh_terms(mesh: Mesh) -> dict:
    """The terms of the metric that depend on the mesh alone, cached on it.

    The face adjacency and the curvature change ``C`` (Eq. 5.4.3) have no bone
    in them: a session re-segments the same mesh after every stroke, so they
    are computed once per mesh (read-only arrays).
    """
    terms = mesh.__dict__.get("_segmentation_terms")
    if terms is None:
        ip, ix = metric.face_adjacency(mesh)
        C = metric.curvature_change(mesh, ip, ix)
        for a in (ip, ix, C):
            a.setflags(write=False)
        terms = mesh.__dict__["_segmentation_terms"] = {"indptr": ip, "indices": ix,
                                                        "curvature": C}
    return terms


def _seg_params(params) -> SegmentationParams:
    if params is None:
        return SegmentationParams()
    if isinstance(params, Params):
        return params.segmentation
    if isinstance(params, SegmentationParams):
        return params
    raise TypeError(f"params must be Params or SegmentationParams, got {type(params).__name__}")


def _check_bones(mesh: Mesh, reference_bones) -> list:
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0:
        raise ValueError("mesh must have at least one face")
    bones = list(reference_bones)
    if not bones:
        raise ValueError("reference_bones must hold at least one ReferenceBone")
    for i, b in enumerate(bones):
        if not isinstance(b, ReferenceBone):
            raise TypeError(f"reference_bones[{i}] must be a ReferenceBone, got {type(b).__name__}")
        if len(b.points) == 0:
            raise ValueError(f"reference_bones[{i}].points must hold at least one point")
        if not np.all(np.isfinite(b.points)):
            raise ValueError(f"reference_bones[{i}].points must be finite")
        s = b.seed_faces
        if s.size and (s.min() < 0 or s.max() >= mesh.n_faces):
            raise ValueError(
                f"reference_bones[{i}].seed_faces must index faces 0..{mesh.n_faces - 1}, "
                f"found {int(s.min())}..{int(s.max())}")
    return bones


def trim_bone_ends(mesh: Mesh, reference_bones, margin: float) -> list:
    """The reference bones without the last ``margin`` of their length at each end.

    The ends of a freehand stroke are where it is least reliable: the pen
    over- or undershoots the part it follows (the PSB sessions' simulated
    user does, by design), and a stroke drawn past a joint runs on into the
    neighbouring part, where its bone and the triangles its rays hit (seeds)
    claim that part's faces (a finger's bone poking into the palm, a thumb's
    into the ball of the thumb).  The region growing is not symmetric in
    this: a part whose bone stops short of its end still floods to it (the
    faces beyond a bone's end are near no other bone), but a bone that
    pokes into a neighbour cannot be pulled back.  So the distance and
    orientation terms (``D_B``, ``f1``) and the seeds use each bone without
    its end stretches; a bone whose seeds all lie in them keeps its seeds.
    The orientation term is the one this matters most for (on PSB the gain
    comes mostly from it): 5.4.2.1 grounds ``f1`` on a tube's surface being
    perpendicular to its bone "despite the two end regions", and around a
    bone's end, overshooting or not, the faces of the neighbouring part are
    as perpendicular to it as the limb's own.

    Parameters
    ----------
    mesh : Mesh
    reference_bones : sequence of ReferenceBone
    margin : float
        In [0, 0.5): the fraction of each bone's length left out at each end.

    Returns
    -------
    list of ReferenceBone
        The same bones when ``margin`` is 0 or a bone has no length.
    """
    if not 0 <= margin < 0.5:
        raise ValueError(f"margin must be in [0, 0.5), got {margin}")
    out = []
    for b in reference_bones:
        pts = np.asarray(b.points, dtype=np.float64)
        if margin == 0 or len(pts) < 2:
            out.append(b)
            continue
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        length = arc[-1]
        if length <= 0:
            out.append(b)
            continue
        s0, s1 = margin * length, (1.0 - margin) * length
        inner = pts[(arc > s0) & (arc < s1)]
        ends = np.stack([np.interp([s0, s1], arc, pts[:, k]) for k in range(3)], axis=1)
        trimmed = np.vstack([ends[:1], inner, ends[1:]])
        seeds = np.asarray(b.seed_faces, dtype=np.int64)
        if len(seeds):
            _, s, _ = closest_points_pruned(pts, mesh.face_centroids[seeds])
            keep = (s >= s0) & (s <= s1)
            if keep.any():
                seeds = seeds[keep]
        out.append(ReferenceBone(trimmed, seeds, strokes=b.strokes, members=b.members))
    return out


def prepare(mesh: Mesh, reference_bones, params=None) -> SegmentationInputs:
    """Compute everything static the region growing needs (vectorised).

    Parameters
    ----------
    mesh : Mesh
    reference_bones : sequence of ReferenceBone
    params : Params or SegmentationParams, optional

    Returns
    -------
    SegmentationInputs
    """
    sp = _seg_params(params)
    bones = _check_bones(mesh, reference_bones)
    terms = _mesh_terms(mesh)
    indptr, indices = terms["indptr"], terms["indices"]
    length = metric.metric_length(mesh, sp.distance_unit)
    tolerance = sp.bone_tolerance * metric.principal_diagonal(mesh)
    # by bone (contiguous rows), turned to (F, R) once at the end
    dist, near = metric.bone_distances_by_bone(mesh.face_centroids,
                                               [b.points for b in bones], tolerance=tolerance)
    cos1 = np.ascontiguousarray(metric.orientation_term(mesh, near.transpose(2, 0, 1)))
    return SegmentationInputs(indptr, indices, length, np.ascontiguousarray(dist.T) / length,
                              cos1)


def _tie_key(x: np.ndarray, resolution: float) -> np.ndarray:
    """``x`` rounded to steps of ``resolution``: a key under which values closer than the
    float noise of a scale or a turn of the model (mirror-image faces of a symmetric mesh)
    are equal, so that an explicit index decides between them, not their last bits."""
    x = np.asarray(x, dtype=np.float64)
    return np.round(x / resolution) if resolution > 0 else x


def resolve_seeds(mesh: Mesh, reference_bones, distance: np.ndarray,
                  tie_resolution: float = 0.0) -> np.ndarray:
    """Initial labels from the bones' seed triangles (5.4.2.3 step 1).

    A triangle claimed by several bones goes to the nearest of them (smallest
    ``D_B``).  A bone left with no seed (it had none, or every one of its
    seeds was nearer another bone) is seeded with the unclaimed face nearest
    to it, so that every bone grows a part, from where it lies.

    Parameters
    ----------
    mesh : Mesh
    reference_bones : sequence of ReferenceBone
    distance : (F, R) float64
        ``D_B`` per face and bone.
    tie_resolution : float
        Distances closer than this are equal (:func:`_tie_key`); then the lower
        bone index, or face index, wins.

    Returns
    -------
    (F,) int64
        The bone of each seed face, ``-1`` elsewhere.
    """
    R = len(reference_bones)
    faces = [np.asarray(b.seed_faces, np.int64) for b in reference_bones]
    f_all = np.concatenate(faces) if faces else np.zeros(0, np.int64)
    r_all = np.concatenate([np.full(len(f), r, np.int64) for r, f in enumerate(faces)])
    labels = np.full(mesh.n_faces, -1, np.int64)
    if len(f_all):
        d = _tie_key(distance[f_all, r_all], tie_resolution)
        order = np.lexsort((r_all, d, f_all))  # by face, then nearest bone, then index
        f_s, r_s = f_all[order], r_all[order]
        first = np.r_[True, f_s[1:] != f_s[:-1]]
        labels[f_s[first]] = r_s[first]
    have = np.bincount(labels[labels >= 0], minlength=R)
    for r in np.flatnonzero(have == 0).tolist():
        d = _tie_key(np.where(labels < 0, distance[:, r], np.inf), tie_resolution)
        f = int(np.argmin(d)) if np.isfinite(d).any() else \
            int(np.argmin(_tie_key(distance[:, r], tie_resolution)))
        labels[f] = r
    return labels


def metric_costs(mesh: Mesh, inputs: SegmentationInputs, params=None
                 ) -> tuple[np.ndarray, np.ndarray, float]:
    """Static costs of the chosen metric: per neighbour pair, per face and bone, and f2's weight.

    Eq. 5.4.6 (default)::

        d = w1 Aug(C(p, q)) + w2 D_B(q, l) + w3 Aug(cos theta_1) + w4 Aug(cos theta)

    Eq. 5.4.2::

        d = w1 |p - q| + w2 Aug(|n_p - n_q|) + w3 Aug(C(p, q)) + w4 D_B(q, l)

    The integrals over the path ``Gamma`` of Eq. 5.4.1/5.4.6 are taken over one
    step, from the region's triangle ``p`` to the candidate ``q``, as the
    thesis' own discrete form Eq. 5.4.2 takes them: the values of ``C`` and
    ``D_B`` at that step, not accumulated along a path from the seeds (the
    regions' sources are their moving fronts, footnote 11).  Distances are in
    units of ``inputs.length``.

    Returns
    -------
    pair_cost : (A,) float64
    face_cost : (F, R) float64
    f2_weight : float
    """
    sp = _seg_params(params)
    ip, ix = inputs.indptr, inputs.indices
    terms = _mesh_terms(mesh)
    if ip is terms["indptr"] and ix is terms["indices"]:
        C = terms["curvature"]
    else:  # inputs of another adjacency
        C = metric.curvature_change(mesh, ip, ix)
    if sp.metric == "5.4.6":
        w1, w2, w3, w4 = (float(w) for w in sp.weights_546)
        pair = w1 * metric.augment(C)
        face = w2 * inputs.distance + w3 * metric.augment(inputs.cos_theta1)
        return pair, face, w4
    if sp.metric == "5.4.2":
        w1, w2, w3, w4 = (float(w) for w in sp.weights_542)
        pair = (w1 * metric.centre_distance(mesh, ip, ix) / inputs.length
                + w2 * metric.augment(metric.normal_change(mesh, ip, ix))
                + w3 * metric.augment(C))
        face = w4 * inputs.distance
        return pair, face, 0.0
    raise ValueError(f"params.segmentation.metric must be '5.4.6' or '5.4.2', got {sp.metric!r}")


def _assign_seedless(mesh: Mesh, labels: np.ndarray, distance: np.ndarray,
                     tie_resolution: float = 0.0) -> None:
    """Give every still unlabelled component, whole, to the bone nearest to it (in place;
    bones equally near within ``tie_resolution`` go by index)."""
    todo = labels < 0
    if not todo.any():
        return
    comp = mesh.face_components
    ids = np.unique(comp[todo])
    for c in ids.tolist():
        members = np.flatnonzero(comp == c)
        labels[members] = int(np.argmin(_tie_key(distance[members].min(axis=0),
                                                 tie_resolution)))


def _wrap(mesh: Mesh, faces: np.ndarray, points: np.ndarray) -> float:
    """How much of a full turn around its bone a piece of a part covers, as seen from the
    bone: 1 when its faces close around the bone (a limb's tube), less for a patch beside
    it (the top of a head the stroke ran over).

    Each face beside the bone (the foot of its centroid on the bone not at one of its ends)
    covers the directions from the bone to its three corners, about the bone's end-to-end
    axis; the result is the part of the turn their union covers.  Faces sharing an edge
    share its corners' directions exactly, so a ring of faces around the bone covers the
    turn with no gap at all, however coarse its tessellation and wherever the bone lies
    inside it; and neither the frame, a turn nor a scale of the model changes it.
    """
    axis = points[-1] - points[0]
    ln = float(np.linalg.norm(axis))
    if ln <= 0 or len(faces) == 0:
        return 0.0
    axis = axis / ln
    _, arc, _ = closest_points_pruned(points, mesh.face_centroids[faces])
    # a foot at an end (the arc clamped there) is not beside the bone; the tolerance keeps
    # the float noise of a turn or a scale of the model from deciding it
    total = float(np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))[-1])
    tol = 1e-9 * total
    faces = faces[(arc > tol) & (arc < total - tol)]
    if len(faces) == 0:
        return 0.0
    corners, tri = np.unique(mesh.faces[faces], return_inverse=True)
    tri = tri.reshape(-1, 3)
    x = mesh.vertices[corners]
    foot, _, _ = closest_points_pruned(points, x)
    e1 = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    ang = np.arctan2((x - foot) @ e2, (x - foot) @ e1)
    # each face's directions: the shorter arc holding its three corners, from the corner
    # after the widest gap between them to the one before it; an arc over -pi is cut in
    # two there, so that every end is a corner's own angle (or +-pi), exactly
    t = np.sort(ang[tri], axis=1)
    gaps = np.column_stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 1], t[:, 0] + 2 * np.pi - t[:, 2]])
    widest = np.argmax(gaps, axis=1)
    rows = np.arange(len(t))
    whole = widest == 2
    cut = ~whole
    lo = np.concatenate([t[whole, 0], t[rows[cut], widest[cut] + 1], np.full(cut.sum(), -np.pi)])
    hi = np.concatenate([t[whole, 2], np.full(cut.sum(), np.pi), t[rows[cut], widest[cut]]])
    order = np.argsort(lo, kind="stable")
    lo, hi = lo[order], hi[order]
    reach = np.maximum.accumulate(hi)
    open_ = np.maximum(lo[1:] - reach[:-1], 0.0).sum() + (lo[0] + np.pi) + (np.pi - reach[-1])
    return float(1.0 - open_ / (2 * np.pi))


def _islands(mesh: Mesh, labels: np.ndarray, seeds: np.ndarray, inputs: SegmentationInputs,
             tie_resolution: float = 0.0, bones=None, wrap: bool = False) -> np.ndarray:
    """Faces of the pieces of each part that are cut off from its main piece.

    Per connected component of the mesh and per part, the main piece is first
    one that closes around its bone (:func:`_wrap` is 1, with seeds of its own;
    ``bones`` the parts' reference bones, ``wrap`` on): a stroke drawn along a
    limb and on over the body next to it (an ear's stroke starting at the
    head's centre) seeds the body beside it as much as the limb, and the limb
    is the piece around the bone.  Then the one holding most of the part's
    seeds: a stroke's rays hit the part it was
    drawn over all along it, while stray seeds (a ray's second layer beyond a
    crossing limb, the end of a stroke that overshoots) are few.  Ties go to
    the piece holding the seed nearest to the bone, then to the larger area,
    both compared after rounding to ``tie_resolution`` (of the metric length, of
    the mesh's area): the two mirror-image pieces of a symmetric model's part
    differ there only by float noise, which a scale of the model by 1 + 1e-9
    flips.  The last tie goes to the piece with the lowest face index.  The
    others are returned.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    ip, ix = inputs.indptr, inputs.indices
    src = np.repeat(np.arange(mesh.n_faces), np.diff(ip))
    same = labels[src] == labels[ix]
    g = csr_matrix((np.ones(int(same.sum()), np.int8), (src[same], ix[same])),
                   shape=(mesh.n_faces, mesh.n_faces))
    n, piece = connected_components(g, directed=False)
    comp = mesh.face_components
    # one row per piece: its part, mesh component, seeds of its part, area
    p_part = np.zeros(n, np.int64)
    p_part[piece] = labels
    p_comp = np.zeros(n, np.int64)
    p_comp[piece] = comp
    own = np.flatnonzero(seeds == labels)
    p_near = np.full(n, np.inf)
    np.minimum.at(p_near, piece[own], inputs.distance[own, labels[own]])
    p_seed = np.bincount(piece[own], minlength=n)
    p_area = np.bincount(piece, weights=mesh.face_areas, minlength=n)
    total = float(p_area.sum())
    p_first = np.full(n, mesh.n_faces, np.int64)
    np.minimum.at(p_first, piece, np.arange(mesh.n_faces))
    # the order after "around": seeds, nearest seed, area, first face
    rest = (p_first, -_tie_key(p_area / (total if total > 0 else 1.0), tie_resolution),
            _tie_key(p_near, tie_resolution), -p_seed)
    # around its bone: only among the seeded pieces of a part split in several.  Only a
    # part's main piece counts, so its seeded pieces are tried in the order of the rest:
    # the first around its bone is the main one (none after it can come before it), and
    # a part with a single seeded piece has it for its main one either way
    around = np.zeros(n, bool)
    if bones is not None and wrap:
        group = p_comp * (labels.max() + 1) + p_part
        seeded = p_seed > 0
        n_seeded = np.bincount(group[seeded], minlength=int(group.max()) + 1)[group]
        try_ = np.flatnonzero(seeded & (n_seeded > 1))
        try_ = try_[np.lexsort(tuple(k[try_] for k in rest) + (group[try_],))]
        by_piece = np.argsort(piece, kind="stable")
        starts = np.searchsorted(piece[by_piece], np.arange(n + 1))
        found = set()
        for q in try_.tolist():
            if group[q] in found:
                continue
            faces = by_piece[starts[q]:starts[q + 1]]
            if _wrap(mesh, faces, bones[p_part[q]].points) >= 1.0:
                around[q] = True
                found.add(group[q])
    order = np.lexsort(rest + (~around, p_part, p_comp))
    grp = p_comp[order] * (labels.max() + 1) + p_part[order]
    main = np.r_[True, grp[1:] != grp[:-1]]
    is_island = np.ones(n, bool)
    is_island[order[main]] = False
    return np.flatnonzero(is_island[piece])


def segment(mesh: Mesh, reference_bones, params=None) -> Segmentation:
    """Segment ``mesh`` into one part per reference bone (5.4.2.3).

    Each bone's end stretches (``params.segmentation.bone_end_margin`` of its
    length) are left out first (:func:`trim_bone_ends`).  Then steps 1-5 of
    5.4.2.3: the bones' seed triangles start the regions (a
    triangle claimed by two bones goes to the nearer one); a priority queue
    holds the unselected neighbours of every region with the metric value of
    joining it; the globally cheapest is taken, joins the region of the
    selected neighbour it was reached from, and pushes its own unselected
    neighbours; until no triangle is left.  The metric is Eq. 5.4.6 by default
    or Eq. 5.4.2 (``params.segmentation.metric``); see :func:`metric_costs`
    and :func:`.growing.boundary_angle_cost`.

    Then:

    * connected components of the mesh that hold no seed join, whole, the
      part whose reference bone is nearest to them;
    * with ``params.segmentation.connected_parts`` (default), a piece of a
      part cut off from its main piece on the same component (its seeds lay
      on both sides of another region, e.g. a stroke's back-layer seeds; the
      main piece is one around the part's bone, else the one with most
      seeds: :func:`_islands`) is
      emptied and grown again from its neighbours, so that on a
      single-component mesh every part is connected;
    * the boundaries are traced (:func:`.boundaries.find_boundaries`).

    Parameters
    ----------
    mesh : Mesh
    reference_bones : sequence of ReferenceBone
        Part ``i`` grows from ``reference_bones[i]``.
    params : Params or SegmentationParams, optional
        Thesis defaults when omitted.

    Returns
    -------
    Segmentation
        ``count == len(reference_bones)``; every face labelled.

    Raises
    ------
    ValueError
        No reference bone, or seed faces outside the mesh.
    """
    sp = _seg_params(params)
    if not 0 <= sp.bone_end_margin < 0.5:
        raise ValueError(f"params.segmentation.bone_end_margin must be in [0, 0.5), got "
                         f"{sp.bone_end_margin!r}")
    bones = trim_bone_ends(mesh, _check_bones(mesh, reference_bones), sp.bone_end_margin)
    inputs = prepare(mesh, bones, sp)
    tie = sp.tie_resolution
    seeds = resolve_seeds(mesh, bones, inputs.distance, tie)
    pair, face, w_f2 = metric_costs(mesh, inputs, sp)
    labels = grow_regions(mesh, seeds, inputs.indptr, inputs.indices, pair, face, w_f2)
    _assign_seedless(mesh, labels, inputs.distance, tie)
    if sp.connected_parts and len(bones) > 1:
        isl = _islands(mesh, labels, seeds, inputs, tie, bones, sp.island_wrap)
        if len(isl):
            labels[isl] = -1
            ip, ix = inputs.indptr, inputs.indices
            # the islands' neighbours: their CSR rows, gathered at once
            n = ip[isl + 1] - ip[isl]
            rows = np.arange(int(n.sum())) + np.repeat(ip[isl] - (np.cumsum(n) - n), n)
            touching = np.unique(ix[rows])
            labels = grow_regions(mesh, labels, ip, ix, pair, face, w_f2,
                                  sources=touching[labels[touching] >= 0])
            _assign_seedless(mesh, labels, inputs.distance, tie)
    return Segmentation(labels, len(bones), find_boundaries(mesh, labels))
