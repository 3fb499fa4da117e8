"""Level-set diagrams (LSD, thesis 2.4.3 and 6.2.2) over one mesh part, and their bones.

A scalar field on the part's vertices (the geodesic distance from a boundary
loop) is cut into level bands.  The connected pieces of each band are the
nodes of the discrete Reeb graph of the field; two pieces of neighbouring
bands are linked when a triangle spans both.  The bone of a boundary is the
chain of piece centroids from the boundary outward (Figure 6-4).

Band pieces are the connected components of the *continuous* band region
``{x : k w <= f(x) < (k + 1) w}`` of the piecewise-linear field, not of the
vertices that fall in the band: a triangle belongs to every band its value
range overlaps, and two triangles sharing an edge are connected in band k
when the edge's value range overlaps band k.  So a band thinner than an edge
still gives one closed ring on a tube, never a scatter of fragments.

The geodesic distance from a boundary loop is cut into as many bands as the
part's length over ``band_width`` mean radii (:func:`band_count`); the bone
of a loop is the chain of piece centroids from its source piece outward
(:func:`lsd_chain`), or between two sources, each half from the diagram
whose source is near (:func:`two_source_chain`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from ..geometry.arrays import sorted_unique
from ..geometry.geodesics import PartMesh, geodesic_distance, symmetric_graph
from ..params import SkeletonParams


@dataclass
class LevelSets:
    """The band pieces of a field and their Reeb graph.

    Attributes
    ----------
    n_bands : int
    width : float
        Band width in the field's units.
    band : (P,) int64
        Band of each piece.
    centroid : (P, 3) float64
        Area-weighted centroid of each piece's band region.
    weight : (P,) float64
        Area of each piece's band region (approximate).
    vertex_piece : (n,) int64
        The piece of each local vertex (-1 where the field is not finite).
    graph : csr_matrix
        Piece adjacency between neighbouring bands, weighted by centroid
        distance; symmetric (both directions of each link).
    """

    n_bands: int
    width: float
    band: np.ndarray
    centroid: np.ndarray
    weight: np.ndarray
    vertex_piece: np.ndarray
    graph: object
    _searched: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_pieces(self) -> int:
        return len(self.band)

    def _search(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Graph distances and predecessors from ``source``: one Dijkstra run per source."""
        out = self._searched.get(source)
        if out is None:
            # the graph holds both directions of every link: a directed search scans
            # the same edges in the same order (an undirected one scans them twice,
            # the second time to no effect), without a transposed copy of the graph
            dist, pred = shortest_path(self.graph, directed=True, indices=[source],
                                       return_predecessors=True)
            out = self._searched[source] = (dist[0], pred[0])
        return out

    def path(self, source: int, target: int) -> list:
        """Pieces on the shortest Reeb-graph path from ``source`` to ``target``."""
        pred = self._search(source)[1]
        if target != source and pred[target] < 0:
            return [source]
        out = [target]
        while out[-1] != source:
            out.append(int(pred[out[-1]]))
        return out[::-1]

    def reachable(self, source: int) -> np.ndarray:
        """(P,) float64 graph distance of every piece from ``source`` (inf if none)."""
        return self._search(source)[0].copy()


def level_sets(part: PartMesh, field: np.ndarray, n_bands: int,
               fmax: float | None = None) -> LevelSets:
    """Cut ``field`` (>= 0) into ``n_bands`` bands over ``[0, fmax]`` and find the pieces.

    Parameters
    ----------
    part : PartMesh
    field : (n,) float64
        Per local vertex; non-finite values exclude the vertex and its faces.
    n_bands : int
        At least 1.
    fmax : float, optional
        Top of the range (default: the field's finite maximum).
    """
    n_bands = max(int(n_bands), 1)
    f = np.asarray(field, dtype=np.float64)
    finite = np.isfinite(f)
    all_finite = bool(finite.all())  # the usual case: no masking below
    if fmax is None:
        fmax = float((f if all_finite else f[finite]).max()) if finite.any() else 1.0
    fmax = max(fmax, 1e-300)
    width = fmax / n_bands
    if all_finite:
        k = np.clip(np.floor(f / width), 0, n_bands - 1).astype(np.int64)
    else:
        k = np.full(len(f), -1, dtype=np.int64)
        k[finite] = np.clip(np.floor(f[finite] / width), 0, n_bands - 1).astype(np.int64)

    # per-face minima and maxima over the three corners by columns: a reduction
    # along a short axis is several times slower, and the values are the same
    lf = part.local_faces
    c0, c1, c2 = lf[:, 0], lf[:, 1], lf[:, 2]
    k0, k1, k2 = k[c0], k[c1], k[c2]
    kmin = np.minimum(np.minimum(k0, k1), k2)
    kmax = np.maximum(np.maximum(k0, k1), k2)
    if all_finite:
        face_ok = None
        count = kmax - kmin + 1
    else:
        face_ok = finite[c0] & finite[c1] & finite[c2]
        kmin = np.where(face_ok, kmin, 0)
        kmax = np.where(face_ok, kmax, -1)
        count = np.maximum(kmax - kmin + 1, 0)
    offset = np.concatenate([[0], np.cumsum(count)])
    n_nodes = int(offset[-1])
    # node of face q in band b: base[q] + b
    base = offset[:-1] - kmin
    node_face = np.repeat(np.arange(len(lf)), count)
    node_band = np.arange(n_nodes) - base[node_face]

    # same-band links between faces that share an edge whose range overlaps the band
    fa, fb = part.face_adjacency[:, 0], part.face_adjacency[:, 1]
    ea, eb = part.adjacency_edge[:, 0], part.adjacency_edge[:, 1]
    if face_ok is not None:
        ok = face_ok[fa] & face_ok[fb]
        fa, fb, ea, eb = fa[ok], fb[ok], ea[ok], eb[ok]
    ka, kb = k[ea], k[eb]
    elo = np.minimum(ka, kb)
    ecount = np.maximum(ka, kb) - elo + 1
    rep = np.repeat(np.arange(len(fa)), ecount)
    eoff = np.concatenate([[0], np.cumsum(ecount)])
    kk = np.arange(int(eoff[-1])) - (eoff[:-1] - elo)[rep]
    na = base[fa][rep] + kk
    nb = base[fb][rep] + kk
    # the links as the rows of a CSR matrix in the types scipy's traversal takes
    # (float64 entries, int32 indices): no conversion, sorting or transposed copy
    # on the way in.  The labels (numbered by their lowest node) are the same.
    row_start = np.zeros(n_nodes + 1, dtype=np.int32)
    np.cumsum(np.bincount(na, minlength=n_nodes), out=row_start[1:])
    g = csr_matrix((np.ones(len(na)), nb[np.argsort(na, kind="stable")].astype(np.int32),
                    row_start), shape=(n_nodes, n_nodes))
    n_pieces, node_piece = connected_components(g, directed=False)
    node_piece = node_piece.astype(np.int64)

    band = np.zeros(n_pieces, dtype=np.int64)
    band[node_piece] = node_band

    # area of each face's share of a band, at the face centroid
    fv = np.take(f, lf) if face_ok is None else np.where(face_ok[:, None], np.take(f, lf), 0.0)
    v0, v1, v2 = fv[:, 0], fv[:, 1], fv[:, 2]
    lo = np.minimum(np.minimum(v0, v1), v2)
    hi = np.maximum(np.maximum(v0, v1), v2)
    b0 = node_band * width
    b1 = b0 + width
    nlo, nhi = lo[node_face], hi[node_face]
    span = nhi - nlo
    frac = np.where(span > 0, (np.minimum(nhi, b1) - np.maximum(nlo, b0)) / np.where(
        span > 0, span, 1.0), 1.0)
    # faces entirely below band 0 / above the top still count for their band
    frac = np.maximum(np.clip(frac, 0.0, 1.0), 1e-9)
    w = part.areas[node_face] * frac
    # position: the face's vertices weighted by closeness to the band's middle
    # rows gathered with np.take: several times faster than fancy indexing of 2-D arrays
    cpos = np.take(part.corners, node_face, axis=0)  # (nodes, 3, 3)
    fvals = np.take(fv, node_face, axis=0)  # (nodes, 3)
    mid = b0 + 0.5 * width
    closeness = 1.0 / (1.0 + np.abs(fvals - mid[:, None]) / width)
    closeness /= ((closeness[:, 0] + closeness[:, 1]) + closeness[:, 2])[:, None]  # = .sum(1)
    npos = np.einsum("nk,nkd->nd", closeness, cpos)
    # float64 even with no nodes (numpy's bincount of an empty array is int64)
    weight = np.bincount(node_piece, weights=w, minlength=n_pieces).astype(np.float64)
    cent = np.stack([np.bincount(node_piece, weights=w * npos[:, d], minlength=n_pieces)
                     for d in range(3)], axis=1).astype(np.float64)
    cent /= np.maximum(weight, 1e-300)[:, None]

    # vertex -> piece (every face around a vertex of band k shares its band-k piece)
    vp = np.full(len(f), -1, dtype=np.int64)
    nodes = base[:, None] + np.take(k, lf)
    if face_ok is not None and not face_ok.all():
        lf, nodes = lf[face_ok], nodes[face_ok]
    vp[lf.ravel()] = node_piece[nodes.ravel()]

    # Reeb edges: consecutive bands of one face
    multi = np.flatnonzero(count > 1)
    if len(multi):
        c = count[multi]
        rep2 = np.repeat(multi, c - 1)
        o2 = np.concatenate([[0], np.cumsum(c - 1)])
        step = np.arange(int(o2[-1])) - o2[np.repeat(np.arange(len(multi)), c - 1)]
        n1 = offset[rep2] + step
        pa, pb = node_piece[n1], node_piece[n1 + 1]
        key = sorted_unique(np.minimum(pa, pb) * np.int64(n_pieces) + np.maximum(pa, pb))
        pairs = np.stack([key // n_pieces, key % n_pieces], axis=1)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    else:
        pairs = np.zeros((0, 2), dtype=np.int64)
    dist = np.linalg.norm(cent[pairs[:, 0]] - cent[pairs[:, 1]], axis=1) + 1e-12 * fmax
    pg = symmetric_graph(pairs[:, 0], pairs[:, 1], dist, n_pieces)
    return LevelSets(n_bands=n_bands, width=width, band=band, centroid=cent, weight=weight,
                     vertex_piece=vp, graph=pg)


# --------------------------------------------------------------------------- bones from diagrams


def band_count(length: float, area: float, part: PartMesh, sp: SkeletonParams) -> int:
    """Bands of a level-set diagram: the part's length over ``band_width`` radii.

    The mean radius of a tube-like part is its area over ``2 pi`` times its
    length.  Bands are never thinner than ``band_min_edges`` mean edge
    lengths, so that every band has vertices to form its pieces from.
    """
    if not np.isfinite(length) or length <= 0:
        return 1
    radius = area / (2 * np.pi * length)
    g = part.graph
    mean_edge = float(g.data.mean()) if g.nnz else length
    width = max(sp.band_width * radius, sp.band_min_edges * mean_edge)
    return int(np.clip(np.ceil(length / width), sp.min_bands, sp.max_bands))


def source_piece(ls: LevelSets, local_sources: np.ndarray) -> int:
    """The piece most of the source vertices fall in (the lowest band if none)."""
    vp = ls.vertex_piece[local_sources[local_sources >= 0]]
    vp = vp[vp >= 0]
    if len(vp) == 0:
        return int(np.argmin(ls.band))
    return int(np.argmax(np.bincount(vp)))


def farthest_piece(ls: LevelSets, source: int) -> int:
    """The largest piece of the highest band reachable from ``source``."""
    reach = np.isfinite(ls.reachable(source))
    cand = np.flatnonzero(reach)
    top = cand[ls.band[cand] == ls.band[cand].max()]
    return int(top[np.argmax(ls.weight[top])])


def leaf_toward(ls: LevelSets, source: int, point) -> int:
    """The leaf piece (no neighbour in a higher band) nearest ``point``, reachable from source."""
    reach = np.isfinite(ls.reachable(source))
    g = ls.graph.tocoo()
    higher = np.zeros(ls.n_pieces, dtype=bool)
    up = ls.band[g.col] > ls.band[g.row]
    higher[g.row[up]] = True
    cand = np.flatnonzero(reach & ~higher)
    if len(cand) == 0:
        return farthest_piece(ls, source)
    d = np.linalg.norm(ls.centroid[cand] - np.asarray(point, float), axis=1)
    return int(cand[np.argmin(d)])


def chain(ls: LevelSets, source: int, target: int) -> np.ndarray:
    """(m, 3): the centroids of the pieces on the Reeb-graph path from source to target."""
    return ls.centroid[ls.path(source, target)]


def distance_diagram(pm: PartMesh, d: np.ndarray, area: float, sp: SkeletonParams):
    """The level sets of the distance field ``d`` over the part, and the field's length."""
    fin = np.isfinite(d)
    length = float(d[fin].max()) if fin.any() else 0.0
    return level_sets(pm, d, band_count(length, area, pm, sp)), length


def lsd_chain(pm: PartMesh, d: np.ndarray, sources, area: float, sp: SkeletonParams):
    """Chain of band centroids of the distance field ``d`` from its sources to its far end,
    and the field's length."""
    ls, length = distance_diagram(pm, d, area, sp)
    src = source_piece(ls, np.asarray(sources, dtype=np.int64))
    return chain(ls, src, farthest_piece(ls, src)), length


def two_source_chain(pm: PartMesh, src_a, src_b, area: float, sp: SkeletonParams):
    """Band centroids from source set A to source set B, half from each side.

    The level sets of the geodesic distance from a loop (or a tip) are closed
    cross-sections near it and follow bends well, but they reach the far end
    obliquely.  So the bone takes the nodes of the distance from A over the
    half of the way nearer A and those of the distance from B over the other
    half: every node is the centroid of a cross-section whose source is near.
    Returns None when A and B are not connected inside the part.
    """
    src_a = np.asarray(src_a, dtype=np.int64)
    src_b = np.asarray(src_b, dtype=np.int64)
    src_a, src_b = src_a[src_a >= 0], src_b[src_b >= 0]
    if len(src_a) == 0 or len(src_b) == 0:
        return None
    da = geodesic_distance(pm, src_a)
    length = float(np.median(da[src_b]))
    if not np.isfinite(length) or length <= 0:
        return None
    db = geodesic_distance(pm, src_b)
    n = band_count(length, area, pm, sp)
    halves = []
    for d, other, s_from, s_to in ((da, db, src_a, src_b), (db, da, src_b, src_a)):
        fin = np.isfinite(d)
        top = float(d[fin].max())
        width = length / n
        ls = level_sets(pm, d, max(int(np.ceil(top / width)), 1), fmax=top)
        path = np.array(ls.path(source_piece(ls, s_from), source_piece(ls, s_to)))
        # a piece belongs to this half when its vertices are nearer this side on average
        vp = ls.vertex_piece
        ok = (vp >= 0) & np.isfinite(other) & fin
        cnt = np.bincount(vp[ok], minlength=ls.n_pieces)
        mine = np.bincount(vp[ok], weights=d[ok], minlength=ls.n_pieces)
        theirs = np.bincount(vp[ok], weights=other[ok], minlength=ls.n_pieces)
        near = mine[path] <= theirs[path]
        near &= cnt[path] > 0
        halves.append(ls.centroid[path[near]])
    return np.vstack([halves[0], halves[1][::-1]])
