"""Level-set diagrams (LSD, thesis 2.4.3 and 6.2.2) over one mesh part.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra, shortest_path


@dataclass
class PartMesh:
    """One part of a mesh with local vertex numbering.

    Attributes
    ----------
    faces : (F,) int64
        Global face indices of the part.
    vertices : (n,) int64
        Global vertex indices (sorted) used by those faces.
    local_faces : (F, 3) int64
        The faces over ``0..n-1``.
    positions : (n, 3) float64
    face_adjacency : (A, 2) int64
        Pairs of local face indices sharing an edge (each pair once).
    adjacency_edge : (A, 2) int64
        The shared edge of each pair, as local vertex indices.
    graph : csr_matrix
        The edge graph over local vertices, weighted by length.
    areas : (F,) float64
    """

    faces: np.ndarray
    vertices: np.ndarray
    local_faces: np.ndarray
    positions: np.ndarray
    face_adjacency: np.ndarray
    adjacency_edge: np.ndarray
    graph: object
    areas: np.ndarray

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    def local(self, global_vertices) -> np.ndarray:
        """Local indices of global vertices (-1 where not in the part)."""
        g = np.asarray(global_vertices, dtype=np.int64)
        pos = np.searchsorted(self.vertices, g)
        pos = np.clip(pos, 0, len(self.vertices) - 1)
        ok = self.vertices[pos] == g
        return np.where(ok, pos, -1)


def part_mesh(mesh, faces: np.ndarray) -> PartMesh:
    """Build the :class:`PartMesh` of the given global faces of ``mesh``."""
    from .geometry import edge_graph

    faces = np.asarray(faces, dtype=np.int64)
    fv = mesh.faces[faces]
    verts, inv = np.unique(fv.ravel(), return_inverse=True)
    local_faces = inv.reshape(-1, 3)
    pos = mesh.vertices[verts]
    # face adjacency inside the part, from the mesh's global neighbours
    glob_to_local = np.full(mesh.n_faces, -1, dtype=np.int64)
    glob_to_local[faces] = np.arange(len(faces))
    nb = mesh.face_neighbors[faces]  # (F, 3), across edge k = (v_k, v_k+1)
    nb_local = np.where(nb >= 0, glob_to_local[np.maximum(nb, 0)], -1)
    rows = np.repeat(np.arange(len(faces)), 3)
    cols = nb_local.ravel()
    kk = np.tile(np.arange(3), len(faces))
    keep = (cols >= 0) & (rows < cols)
    rows, cols, kk = rows[keep], cols[keep], kk[keep]
    ea = local_faces[rows, kk]
    eb = local_faces[rows, (kk + 1) % 3]
    return PartMesh(
        faces=faces, vertices=verts, local_faces=local_faces, positions=pos,
        face_adjacency=np.stack([rows, cols], axis=1),
        adjacency_edge=np.stack([ea, eb], axis=1),
        graph=edge_graph(pos, local_faces, len(verts)),
        areas=np.asarray(mesh.face_areas)[faces],
    )


def geodesic_distance(part: PartMesh, sources) -> np.ndarray:
    """Multi-source Dijkstra distance over the part's edge graph.

    Parameters
    ----------
    sources : (S,) int64
        Local vertex indices (a boundary loop, or one vertex).

    Returns
    -------
    (n,) float64
        ``inf`` for vertices not connected to any source inside the part.
    """
    src = np.unique(np.asarray(sources, dtype=np.int64))
    src = src[src >= 0]
    if len(src) == 0:
        return np.full(len(part.vertices), np.inf)
    return dijkstra(part.graph, directed=False, indices=src, min_only=True)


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
        distance.
    """

    n_bands: int
    width: float
    band: np.ndarray
    centroid: np.ndarray
    weight: np.ndarray
    vertex_piece: np.ndarray
    graph: object

    @property
    def n_pieces(self) -> int:
        return len(self.band)

    def path(self, source: int, target: int) -> list:
        """Pieces on the shortest Reeb-graph path from ``source`` to ``target``."""
        _, pred = shortest_path(self.graph, directed=False, indices=[source],
                                return_predecessors=True)
        pred = pred[0]
        if target != source and pred[target] < 0:
            return [source]
        out = [target]
        while out[-1] != source:
            out.append(int(pred[out[-1]]))
        return out[::-1]

    def reachable(self, source: int) -> np.ndarray:
        """(P,) float64 graph distance of every piece from ``source`` (inf if none)."""
        return shortest_path(self.graph, directed=False, indices=[source])[0]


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
    if fmax is None:
        fmax = float(f[finite].max()) if finite.any() else 1.0
    fmax = max(fmax, 1e-300)
    width = fmax / n_bands
    k = np.full(len(f), -1, dtype=np.int64)
    k[finite] = np.clip(np.floor(f[finite] / width), 0, n_bands - 1).astype(np.int64)

    lf = part.local_faces
    face_ok = np.all(finite[lf], axis=1)
    fk = k[lf]
    kmin = np.where(face_ok, fk.min(axis=1), 0)
    kmax = np.where(face_ok, fk.max(axis=1), -1)
    count = np.maximum(kmax - kmin + 1, 0)
    offset = np.concatenate([[0], np.cumsum(count)])
    n_nodes = int(offset[-1])
    node_face = np.repeat(np.arange(len(lf)), count)
    node_band = kmin[node_face] + (np.arange(n_nodes) - offset[node_face])

    # same-band links between faces that share an edge whose range overlaps the band
    fa, fb = part.face_adjacency[:, 0], part.face_adjacency[:, 1]
    ea, eb = part.adjacency_edge[:, 0], part.adjacency_edge[:, 1]
    ok = face_ok[fa] & face_ok[fb]
    fa, fb, ea, eb = fa[ok], fb[ok], ea[ok], eb[ok]
    elo = np.minimum(k[ea], k[eb])
    ehi = np.maximum(k[ea], k[eb])
    ecount = ehi - elo + 1
    rep = np.repeat(np.arange(len(fa)), ecount)
    eoff = np.concatenate([[0], np.cumsum(ecount)])
    kk = elo[rep] + (np.arange(int(eoff[-1])) - eoff[rep])
    na = offset[fa[rep]] + kk - kmin[fa[rep]]
    nb = offset[fb[rep]] + kk - kmin[fb[rep]]
    g = coo_matrix((np.ones(len(na), dtype=np.int8), (na, nb)), shape=(n_nodes, n_nodes))
    n_pieces, node_piece = connected_components(g, directed=False)
    node_piece = node_piece.astype(np.int64)

    band = np.zeros(n_pieces, dtype=np.int64)
    band[node_piece] = node_band

    # area of each face's share of a band, at the face centroid
    fv = np.where(face_ok[:, None], f[lf], 0.0)
    lo = fv.min(axis=1)
    hi = fv.max(axis=1)
    b0 = node_band * width
    b1 = b0 + width
    nlo, nhi = lo[node_face], hi[node_face]
    span = nhi - nlo
    frac = np.where(span > 0, (np.minimum(nhi, b1) - np.maximum(nlo, b0)) / np.where(
        span > 0, span, 1.0), 1.0)
    frac = np.clip(frac, 0.0, 1.0)
    # faces entirely below band 0 / above the top still count for their band
    frac = np.maximum(frac, 1e-9)
    w = part.areas[node_face] * frac
    # position: the face's vertices weighted by closeness to the band's middle
    cpos = part.positions[lf[node_face]]  # (nodes, 3, 3)
    fvals = fv[node_face]  # (nodes, 3)
    mid = b0 + 0.5 * width
    closeness = 1.0 / (1.0 + np.abs(fvals - mid[:, None]) / width)
    closeness /= closeness.sum(axis=1, keepdims=True)
    npos = np.einsum("nk,nkd->nd", closeness, cpos)
    weight = np.bincount(node_piece, weights=w, minlength=n_pieces)
    cent = np.stack([np.bincount(node_piece, weights=w * npos[:, d], minlength=n_pieces)
                     for d in range(3)], axis=1)
    cent /= np.maximum(weight, 1e-300)[:, None]

    # vertex -> piece (every face around a vertex of band k shares its band-k piece)
    vp = np.full(len(f), -1, dtype=np.int64)
    rows = np.repeat(np.arange(len(lf)), 3)[np.repeat(face_ok, 3)]
    verts = lf[face_ok].ravel()
    nodes = offset[rows] + k[verts] - kmin[rows]
    vp[verts] = node_piece[nodes]

    # Reeb edges: consecutive bands of one face
    multi = np.flatnonzero(count > 1)
    if len(multi):
        c = count[multi]
        rep2 = np.repeat(multi, c - 1)
        o2 = np.concatenate([[0], np.cumsum(c - 1)])
        step = np.arange(int(o2[-1])) - o2[np.repeat(np.arange(len(multi)), c - 1)]
        n1 = offset[rep2] + step
        pa, pb = node_piece[n1], node_piece[n1 + 1]
        key = np.unique(np.minimum(pa, pb) * np.int64(n_pieces) + np.maximum(pa, pb))
        pairs = np.stack([key // n_pieces, key % n_pieces], axis=1)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    else:
        pairs = np.zeros((0, 2), dtype=np.int64)
    dist = np.linalg.norm(cent[pairs[:, 0]] - cent[pairs[:, 1]], axis=1) + 1e-12 * fmax
    pg = coo_matrix((np.concatenate([dist, dist]),
                     (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                      np.concatenate([pairs[:, 1], pairs[:, 0]]))),
                    shape=(n_pieces, n_pieces)).tocsr()
    return LevelSets(n_bands=n_bands, width=width, band=band, centroid=cent, weight=weight,
                     vertex_piece=vp, graph=pg)
