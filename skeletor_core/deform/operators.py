"""The differential operators of the Laplacian correction (thesis 2.6.2, Eq. 2.6.3-2.6.5).

Built once on the rest mesh: the vertex adjacency ``A``, the uniform
Laplacian ``I - D^-1 A`` (the thesis' delta coordinates) or the cotangent
one, the edge-length graph the region of interest grows on, and the
"virtual edges" that join touching connected components (eyes, clothes, a
limb modelled apart) so that they bend together.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from ..geometry.laplacian import cotangent_laplacian
from ..types import Mesh

#: weight of the virtual edges that keep touching components together (against 1
#: for the Laplacian rows); this project's own (see docs/deform.md)
GLUE = 3.0

__all__ = [
    "ComponentGlue",
    "cotangent_laplacian",
    "edge_graph",
    "laplacian_matrix",
    "uniform_laplacian",
    "vertex_adjacency",
]


def vertex_adjacency(n_vertices: int, faces) -> sparse.csr_matrix:
    """Vertex-vertex adjacency of a triangle mesh (Eq. 2.6.5's ``A``).

    Parameters
    ----------
    n_vertices : int
    faces : (F, 3) int64

    Returns
    -------
    A : (V, V) scipy.sparse.csr_matrix of float64
        1 where an edge joins two vertices, symmetric, zero diagonal.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    i = f[:, [0, 1, 2, 1, 2, 0]].ravel()
    j = f[:, [1, 2, 0, 0, 1, 2]].ravel()
    a = sparse.csr_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))
    a.data[:] = 1.0  # duplicates summed: back to 1
    a.setdiag(0.0)
    a.eliminate_zeros()
    return a


def uniform_laplacian(n_vertices: int, faces) -> sparse.csr_matrix:
    """The uniform Laplacian ``I - D^-1 A`` (Eq. 2.6.3 and 2.6.5).

    ``(L x)_i = x_i - mean of its neighbours``: the thesis' delta coordinate.
    Isolated vertices get a zero row.

    Returns
    -------
    L : (V, V) scipy.sparse.csr_matrix
    """
    a = vertex_adjacency(n_vertices, faces)
    deg = np.asarray(a.sum(axis=1)).ravel()
    inv = np.divide(1.0, deg, out=np.zeros_like(deg), where=deg > 0)
    eye = sparse.diags((deg > 0).astype(np.float64))
    return (eye - sparse.diags(inv) @ a).tocsr()


def laplacian_matrix(mesh: Mesh, kind: str = "cotangent") -> sparse.csr_matrix:
    """The rest mesh's Laplacian of the given kind (``"uniform"`` or ``"cotangent"``)."""
    if kind == "uniform":
        return uniform_laplacian(mesh.n_vertices, mesh.faces)
    if kind == "cotangent":
        return cotangent_laplacian(mesh.vertices, mesh.faces)
    raise ValueError(f"laplacian must be 'uniform' or 'cotangent', got {kind!r}")



def edge_graph(mesh: Mesh) -> sparse.csr_matrix:
    """The mesh's edges weighted by their rest length, for geodesic (Dijkstra) distances.

    Returns
    -------
    G : (V, V) scipy.sparse.csr_matrix
        Symmetric; lengths floored at ``1e-12`` times the mesh's scale so that
        coincident vertices stay connected.
    """
    scale = mesh.scale if mesh.scale > 0 else 1.0
    e = mesh.edges
    length = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    length = np.maximum(length, 1e-12 * scale)
    return sparse.csr_matrix(
        (np.concatenate([length, length]), (np.concatenate([e[:, 0], e[:, 1]]),
                                             np.concatenate([e[:, 1], e[:, 0]]))),
        shape=(mesh.n_vertices, mesh.n_vertices))


class ComponentGlue:
    """Rows that keep separate parts touching each other together (eyes, clothes).

    Game characters are often several connected components that touch or
    pass into each other.  Solved one by one, each would bend its own way and
    cut through its neighbour, so every solved vertex ``v`` within two median
    edge lengths of another component gets a "virtual edge" to the nearest
    vertex ``u`` there, with the target ``R_v (v - u)`` like any other
    differential coordinate (``R_v`` its blended rotation).  The nearest
    neighbour tree is built once, at the first region that needs it.

    Parameters
    ----------
    mesh : Mesh
    """

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        self._tree = None
        self._distance = None

    def rows(self, idx):
        """The virtual edges of the support ``idx``.

        Parameters
        ----------
        idx : (S,) int64
            Vertices of the system.

        Returns
        -------
        (sparse (E, V) rows, (E,) positions in ``idx`` whose rotation turns them) or None
        """
        mesh = self.mesh
        if mesh.n_components < 2:
            return None
        vcomp = np.full(mesh.n_vertices, -1, dtype=np.int64)
        vcomp[mesh.faces.ravel()] = np.repeat(mesh.face_components, 3)
        if len(np.unique(vcomp[vcomp >= 0])) < 2:
            return None
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(mesh.vertices)
            e = mesh.edges
            self._distance = 2.0 * float(np.median(np.linalg.norm(
                mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)))
        k = min(16, mesh.n_vertices)
        dist, nn = self._tree.query(mesh.vertices[idx], k=k, distance_upper_bound=self._distance)
        dist = dist.reshape(len(idx), k)
        nn = nn.reshape(len(idx), k)
        ok = np.isfinite(dist) & (nn < mesh.n_vertices)
        other = ok & (vcomp[np.minimum(nn, mesh.n_vertices - 1)] != vcomp[idx][:, None])
        has = other.any(axis=1)
        if not has.any():
            return None
        first = np.argmax(other, axis=1)[has]
        v = idx[has]
        u = nn[has][np.arange(has.sum()), first]
        n = len(v)
        rows = sparse.csr_matrix(
            (GLUE * np.concatenate([np.ones(n), -np.ones(n)]),
             (np.concatenate([np.arange(n), np.arange(n)]), np.concatenate([v, u]))),
            shape=(n, mesh.n_vertices))
        return rows, np.flatnonzero(has)
