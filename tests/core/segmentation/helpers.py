"""Reference bones for segmentation tests, built directly (no sketch stage).

A bone is a straight polyline from ``a`` to ``b``; its seed triangles are the
ones a stroke drawn over it would hit on the near side: faces that face the
viewer and whose centroid projects onto the bone's span and lies within
``band`` of its line on the screen.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from skeletor_core.types import Mesh, ReferenceBone


def stroke_bone(mesh: Mesh, a, b, view=(0.0, 0.0, -1.0), band: float | None = None,
                n: int = 20) -> ReferenceBone:
    view = np.asarray(view, float) / np.linalg.norm(view)
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ab = b - a
    c = mesh.face_centroids
    t = ((c - a) @ ab) / (ab @ ab)
    lat = c - (a + np.clip(t, 0, 1)[:, None] * ab)
    lat -= np.outer(lat @ view, view)
    band = 0.02 * mesh.scale if band is None else band
    ok = (t >= 0) & (t <= 1) & (np.linalg.norm(lat, axis=1) < band) & (mesh.face_normals @ view < 0)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * ab
    return ReferenceBone(pts, np.flatnonzero(ok))


def scaled_bone(bone: ReferenceBone, scale: float, translation=(0.0, 0.0, 0.0)) -> ReferenceBone:
    return ReferenceBone(bone.points * scale + np.asarray(translation, float), bone.seed_faces)


def part_pieces(mesh: Mesh, labels: np.ndarray) -> np.ndarray:
    """Number of edge-connected pieces of each part."""
    nb = mesh.face_neighbors
    rows = np.repeat(np.arange(mesh.n_faces), 3)
    cols = nb.ravel()
    ok = (cols >= 0) & (labels[rows] == labels[np.maximum(cols, 0)])
    g = csr_matrix((np.ones(ok.sum()), (rows[ok], cols[ok])), shape=(mesh.n_faces,) * 2)
    _, piece = connected_components(g, directed=False)
    return np.array([len(np.unique(piece[labels == p])) for p in range(labels.max() + 1)])


def cut_length(mesh: Mesh, labels: np.ndarray) -> float:
    """Total length of the edges between faces of different parts."""
    nb = mesh.face_neighbors
    f = mesh.faces
    total = 0.0
    for k in range(3):
        ok = (nb[:, k] >= 0) & (labels[np.maximum(nb[:, k], 0)] != labels)
        total += np.linalg.norm(mesh.vertices[f[ok, k]] - mesh.vertices[f[ok, (k + 1) % 3]],
                                axis=1).sum()
    return total / 2.0
