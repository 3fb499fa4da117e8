"""The cotangent Laplacian and the lumped vertex areas of a triangle mesh.

Shared by the skin weights' heat diffusion (:mod:`skeletor_core.skinning.heat`)
and the Laplacian correction of posing (:mod:`skeletor_core.deform`).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

__all__ = ["cotangent_laplacian", "vertex_areas"]


def cotangent_laplacian(vertices, faces) -> sparse.csr_matrix:
    """The cotangent Laplacian: ``L_ij = -(cot a_ij + cot b_ij) / 2``, rows summing to 0.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64

    Returns
    -------
    L : (V, V) scipy.sparse.csr_matrix
        Symmetric; ``(L x)_i`` approximates ``area_i * H_i n_i`` (twice the
        area-weighted mean curvature normal).  Degenerate triangles add no
        weight.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]  # edge i-j opposite o
        e1 = v[i] - v[o]
        e2 = v[j] - v[o]
        cross = np.linalg.norm(np.cross(e1, e2), axis=1)
        dot = np.einsum("ij,ij->i", e1, e2)
        cot = np.divide(dot, cross, out=np.zeros_like(dot), where=cross > 1e-300)
        w = 0.5 * cot
        rows += [i, j]
        cols += [j, i]
        vals += [-w, -w]
    rows = np.concatenate(rows)
    cols = np.concatenate(cols)
    vals = np.concatenate(vals)
    off = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n))
    diag = -np.asarray(off.sum(axis=1)).ravel()
    return (off + sparse.diags(diag)).tocsr()


def vertex_areas(vertices, faces) -> np.ndarray:
    """(V,) lumped (barycentric) areas: a third of each incident triangle's area."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    out = np.zeros(len(v))
    np.add.at(out, f.ravel(), np.repeat(a / 3.0, 3))
    return out
