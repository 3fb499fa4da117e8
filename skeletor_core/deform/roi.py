"""The region of interest of the Laplacian correction, its anchors and rings (thesis 7.1).

Seeds: the vertices where LBS blends transforms that differ (no rigidly
moving set of joints holds more than ``1 - blend_tolerance`` of their weight,
or they sit on a seam between hard weights).  The seeds grow geodesically by
``roi_extent`` local limb radii, then by ``roi_rings`` edge rings: at a bend of
angle ``a`` the rigid LBS pieces left outside overlap out to about
``r tan(a / 2)`` from the joint, so the region must reach past that.  The one
ring around it are the anchors, held at their LBS positions; every rigid
piece the region reaches is held somewhere, so the solve follows its motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components, dijkstra

from ..types import Skeleton

__all__ = [
    "Region",
    "RegionFinder",
    "grow_rings",
    "mixed_vertices",
    "dominant_class",
    "canonical_labels",
    "refine_labels",
    "is_coarser_or_equal",
    "bone_lengths",
]


def grow_rings(adjacency: sparse.spmatrix, mask, rings: int) -> np.ndarray:
    """``mask`` grown by ``rings`` edge rings.

    Parameters
    ----------
    adjacency : (V, V) sparse matrix
    mask : (V,) bool
    rings : int

    Returns
    -------
    (V,) bool
    """
    out = np.asarray(mask, dtype=bool).copy()
    for _ in range(int(rings)):
        grown = out | (adjacency @ out.astype(np.float64) > 0)
        if np.array_equal(grown, out):
            break
        out = grown
    return out


def mixed_vertices(W: sparse.spmatrix, adjacency: sparse.spmatrix, labels,
                   tolerance: float = 0.0) -> np.ndarray:
    """Vertices where LBS blends transforms that differ: the seeds of the ROI.

    A vertex is mixed when no single transform class holds more than
    ``1 - tolerance`` of its weight, or when an edge joins it to a vertex
    whose heaviest class is another one (a seam between hard weights).

    Parameters
    ----------
    W : (V, J) sparse matrix
        Skin weights (:func:`~skeletor_core.deform.lbs.weight_matrix`).
    adjacency : (V, V) sparse matrix
    labels : (J,) int
        Transform class of each joint (equal labels: equal transforms), with
        values in ``0..J-1`` (:func:`~skeletor_core.deform.pose.transform_classes`).
    tolerance : float
        Weight outside the heaviest class that still counts as rigid.

    Returns
    -------
    (V,) bool
    """
    W = sparse.csr_matrix(W)
    if W.nnz == 0:
        return np.zeros(W.shape[0], dtype=bool)
    dominant, heaviest = dominant_class(W, labels)
    mixed = heaviest < 1.0 - tolerance - 1e-12
    a = sparse.triu(adjacency, k=1).tocoo()
    seam = dominant[a.row] != dominant[a.col]
    mixed[a.row[seam]] = True
    mixed[a.col[seam]] = True
    return mixed


def dominant_class(W: sparse.csr_matrix, labels):
    """Per vertex: the transform class holding most of its weight, and that weight."""
    labels = np.asarray(labels, dtype=np.int64)
    C = sparse.csr_matrix((W.data.copy(), labels[W.indices], W.indptr.copy()), shape=W.shape)
    C.sum_duplicates()
    heaviest = np.asarray(C.max(axis=1).todense()).ravel()
    dominant = _row_argmax(C)
    return dominant, heaviest


def _row_argmax(C: sparse.csr_matrix) -> np.ndarray:
    """``C.argmax(axis=1)`` of a canonical CSR matrix, vectorised (SciPy loops over rows).

    The column of each row's largest entry, the first in storage order among
    equal ones, 0 for an empty row; rows whose stored maximum is not positive
    and that have implicit zeros (never skin weights) are left to SciPy, so
    the result is SciPy's exactly.

    Parameters
    ----------
    C : (R, N) scipy.sparse.csr_matrix
        With no duplicate entries (``sum_duplicates`` done).

    Returns
    -------
    (R,) int64
    """
    n_rows, n_cols = C.shape
    counts = np.diff(C.indptr)
    out = np.zeros(n_rows, dtype=np.int64)
    filled = np.flatnonzero(counts > 0)
    if len(filled) == 0:
        return out
    row_max = np.full(n_rows, -np.inf)
    row_max[filled] = np.maximum.reduceat(C.data, C.indptr[filled])
    row_of = np.repeat(np.arange(n_rows), counts)
    at_max = np.flatnonzero(C.data == row_max[row_of])
    rows, first = np.unique(row_of[at_max], return_index=True)
    out[rows] = C.indices[at_max[first]]
    odd = np.flatnonzero((counts > 0) & ~(row_max > 0) & (counts < n_cols))
    if len(odd):
        out[odd] = np.asarray(C[odd].argmax(axis=1)).ravel()
    return out


def canonical_labels(keys: np.ndarray) -> np.ndarray:
    """For (J, k) keys: the smallest index with the same key, per row."""
    keys = np.asarray(keys).reshape(len(keys), -1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first[np.asarray(inverse).ravel()].astype(np.int64)


def refine_labels(a, b) -> np.ndarray:
    """The common refinement of two joint partitions (canonical labels)."""
    return canonical_labels(np.stack([np.asarray(a), np.asarray(b)], axis=1))


def is_coarser_or_equal(new, old) -> bool:
    """True when every class of ``old`` (canonical labels) lies inside one class of ``new``."""
    new = np.asarray(new)
    return bool(np.all(new[np.asarray(old)] == new))



def bone_lengths(skeleton: Skeleton) -> np.ndarray:
    """(J,) float64: the length of the bone (articulation to articulation) each
    segment ``parent(j) -> j`` belongs to; 0 for roots."""
    out = np.zeros(skeleton.n_joints)
    for chain in skeleton.bones():
        length = float(np.linalg.norm(np.diff(skeleton.positions[chain], axis=0), axis=1).sum())
        out[chain[1:]] = length
    return out


@dataclass(frozen=True, eq=False)
class Region:
    """A region of interest and its anchors.

    Attributes
    ----------
    mixed : (V,) bool
        The seeds: vertices that blend transforms that differ.
    grown : (V,) bool
        The seeds grown geodesically and by rings, less the fixed vertices
        (some may be held below).
    constrained : (V,) bool
        Soft anchors: drawn to their LBS positions (the ring around ``grown``).
    fixed : (V,) bool
        Hard anchors: vertices of the support that keep their LBS position
        exactly (they follow no joint that moves, or they hold a rigid piece
        the region swallowed).
    support : (S,) int64
        The system's vertices, ``grown`` and its ring, ascending.
    """

    mixed: np.ndarray
    grown: np.ndarray
    constrained: np.ndarray
    fixed: np.ndarray
    support: np.ndarray

    @property
    def free(self) -> np.ndarray:
        """(R,) int64: the solved vertices."""
        return np.flatnonzero(self.grown & ~self.constrained & ~self.fixed)

    @property
    def anchors(self) -> np.ndarray:
        """(A,) int64: the held vertices of the support, soft or hard."""
        return self.support[self.constrained[self.support] | self.fixed[self.support]]


class RegionFinder:
    """Finds the region of interest for a partition of the joints into rigid classes.

    Parameters
    ----------
    vertices : (V, 3) float64
        The rest mesh's vertices.
    skeleton : Skeleton
    W : (V, J) sparse matrix
        Skin weights (:func:`~skeletor_core.deform.lbs.weight_matrix`).
    adjacency : (V, V) sparse matrix
        :func:`~skeletor_core.deform.operators.vertex_adjacency`.
    graph : (V, V) sparse matrix
        :func:`~skeletor_core.deform.operators.edge_graph`.
    extent : float
        Geodesic growth in local radii (``params.deform.roi_extent``).
    rings : int
        Edge rings grown after that (``params.deform.roi_rings``).
    tolerance : float
        ``params.deform.blend_tolerance``.
    """

    def __init__(self, vertices, skeleton: Skeleton, W, adjacency, graph, extent: float,
                 rings: int, tolerance: float):
        self.vertices = vertices
        self.skeleton = skeleton
        self.W = sparse.csr_matrix(W)
        self.adjacency = adjacency
        self.graph = graph
        self.extent = float(extent)
        self.rings = int(rings)
        self.tolerance = float(tolerance)
        self._bones = bone_lengths(skeleton)

    def mixed(self, labels) -> np.ndarray:
        """(V,) bool: the vertices that blend joints of different classes ``labels``."""
        return mixed_vertices(self.W, self.adjacency, labels, self.tolerance)

    def find(self, labels, fixed=None) -> Region | None:
        """The region for the joint classes ``labels`` (canonical), or None when no
        vertex blends joints of different classes.

        Parameters
        ----------
        labels : (J,) int64
        fixed : (V,) bool, optional
            Vertices that must keep their LBS position exactly (those that
            follow only joints that do not move): never solved, and the region
            does not grow into them.
        """
        mixed = self.mixed(labels)
        if not mixed.any():
            return None
        adj = self.adjacency
        fixed = np.zeros(len(mixed), dtype=bool) if fixed is None else np.asarray(fixed, bool)
        roi = grow_rings(adj, self._grow_geodesic(mixed), self.rings) & ~fixed
        if not roi.any():
            return None
        support = grow_rings(adj, roi, 1)
        hard = support & fixed
        constrained = support & ~roi & ~fixed
        idx = np.flatnonzero(support)
        # a connected piece of the support with no anchor (the ROI swallowed a
        # whole component) would float: constrain its vertices that do not
        # blend, or all of them when every one does
        sub = adj[idx][:, idx]
        n_comp, comp = connected_components(sub, directed=False)
        has_anchor = np.zeros(n_comp, dtype=bool)
        has_anchor[comp[(constrained | hard)[idx]]] = True
        for c in np.flatnonzero(~has_anchor):
            members = idx[comp == c]
            calm = members[~mixed[members]]
            constrained[calm if len(calm) else members] = True
        # every rigid piece the ROI reaches must be held somewhere, or the solve
        # would ignore its motion: where the ROI swallowed the whole end of a limb
        # (a hand, a low-poly forearm), hold the half of it farthest from the blend
        self._hold_swallowed_pieces(labels, mixed, roi, constrained | hard, idx, comp,
                                    out=hard)
        return Region(mixed, roi, constrained, hard, idx)

    def _hold_swallowed_pieces(self, labels, mixed, roi, held, idx, comp, out) -> None:
        """Hold (in ``out``) part of every rigid piece the region swallowed whole.

        A piece is the vertices of the region, in one connected part of the
        support, whose weight lies (within the tolerance) on one transform
        class that no anchor holds yet.  Its half farthest from the blending
        vertices is held (by distance and by count, ties included), from its
        vertices that do not blend; on a coarse limb end where most of them
        sit on a seam, the whole piece.  A class that is the heaviest
        somewhere in the region but nowhere pure has its heaviest vertices
        held.
        """
        W = self.W
        dominant, heaviest = dominant_class(W, labels)
        pure = np.where(heaviest >= 1.0 - self.tolerance - 1e-12, dominant, -1)
        vcomp = np.full(W.shape[0], -1, dtype=np.int64)
        vcomp[idx] = comp
        free = roi & ~held & (pure >= 0)
        key_held = set(zip(vcomp[held & (pure >= 0)].tolist(), pure[held & (pure >= 0)].tolist()))
        for c, k in set(zip(vcomp[free].tolist(), pure[free].tolist())):
            if (c, k) in key_held:
                continue
            key_held.add((c, k))
            piece = np.flatnonzero(free & (vcomp == c) & (pure == k))
            calm = piece[~mixed[piece]]
            base = calm if len(calm) else piece
            sources = np.flatnonzero(mixed & (vcomp == c) & (pure != k))
            keep = base
            if len(sources):
                d = dijkstra(self.graph, indices=sources, min_only=True)[base]
                finite = np.isfinite(d)
                if finite.any():
                    # a distance cut alone may hold a single vertex of a coarse piece,
                    # about which it would turn: at least half of it, ties included
                    median = np.sort(d[finite])[(finite.sum() - 1) // 2]
                    keep = base[(d >= min(0.5 * d[finite].max(), median)) | ~finite]
            if 2 * len(keep) < len(piece):
                keep = piece
            out[keep] = True
        # classes of the region that are nowhere pure: hold their heaviest vertices
        rest = roi & ~held & ~out
        key_dom = set(zip(vcomp[held | out].tolist(), dominant[held | out].tolist()))
        for c, k in set(zip(vcomp[rest].tolist(), dominant[rest].tolist())):
            if (c, k) in key_held or (c, k) in key_dom:
                continue
            cand = rest & (vcomp == c) & (dominant == k)
            out[cand & (heaviest >= heaviest[cand].max() - 1e-9)] = True

    def _grow_geodesic(self, mixed: np.ndarray) -> np.ndarray:
        """``mixed`` and every vertex within ``extent`` local radii of it (geodesically).

        The local radius of a connected piece of ``mixed`` is the median
        distance of its vertices to their nearest joint: about the limb's
        radius at the joint.
        """
        if self.extent <= 0 or not mixed.any():
            return mixed
        from scipy.spatial import cKDTree

        seeds = np.flatnonzero(mixed)
        dist, _ = cKDTree(self.skeleton.positions).query(self.vertices[seeds])
        sub = self.adjacency[seeds][:, seeds]
        n_comp, comp = connected_components(sub, directed=False)
        out = mixed.copy()
        bone = self._bones
        W = self.W
        for c in range(n_comp):
            members = seeds[comp == c]
            radius = float(np.median(dist[comp == c]))
            if radius <= 0:
                continue
            # never past half of the shortest bone blended here, or the ROI of a
            # thick, short limb would swallow it whole and leave it unconstrained
            sub_w = W[members]
            joints = np.unique(sub_w.indices[sub_w.data >= 0.1])
            lengths = bone[joints]
            lengths = lengths[lengths > 0]
            limit = self.extent * radius
            if len(lengths):
                limit = min(limit, 0.5 * float(lengths.min()))
            d = dijkstra(self.graph, indices=members, min_only=True, limit=limit)
            out |= np.isfinite(d)
        return out
