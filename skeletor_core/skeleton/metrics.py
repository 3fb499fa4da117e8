"""Skeleton evaluation metrics of thesis 6.4.2.

* :func:`smoothness_error`: E_smo, Eq. 6.4.1, per bone and mean.
* :func:`skin_mapping_error`: E_ori, Eq. 6.4.2-6.4.4, per joint and mean.
"""

from __future__ import annotations

import numpy as np

from ..types import Mesh, Skeleton, SkinWeights


def augment(x):
    """The thesis' augment function ``Aug(x) = e^x`` (5.4.1), used by Eq. 6.4.1."""
    return np.exp(x)


def smoothness_error(skeleton: Skeleton) -> tuple[np.ndarray, float]:
    """E_smo (Eq. 6.4.1) of every bone and their mean.

    For a bone with interior points ``j_1..j_n`` (the chain of
    :meth:`Skeleton.bones` between two articulation joints),
    ``E_smo = sum_i |f(cos pi) - f(cos theta_i)| / n`` where ``theta_i`` is the
    angle between ``j_i -> j_{i-1}`` and ``j_i -> j_{i+1}`` (180 degrees on a
    straight bone) and ``f`` is the augment function ``e^x`` the thesis uses
    for its curvature terms.  A bone without interior points is straight: 0.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    per_bone : (B,) float64
        In the order of :meth:`Skeleton.bones`.
    mean : float
        Mean over bones (0.0 for a skeleton without bones).
    """
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
    out = []
    pos = skeleton.positions
    for chain in skeleton.bones():
        if len(chain) < 3:
            out.append(0.0)
            continue
        p = pos[chain]
        u = p[:-2] - p[1:-1]
        w = p[2:] - p[1:-1]
        den = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)
        cos = np.einsum("ij,ij->i", u, w) / np.where(den > 0, den, 1.0)
        cos = np.where(den > 0, np.clip(cos, -1.0, 1.0), -1.0)
        out.append(float(np.mean(np.abs(augment(-1.0) - augment(cos)))))
    per_bone = np.array(out, dtype=np.float64)
    return per_bone, float(per_bone.mean()) if len(per_bone) else 0.0


def joint_axes(mesh: Mesh, skeleton: Skeleton, nearest) -> np.ndarray:
    """The least-squares central axis X of every joint's surface (Eq. 6.4.3-6.4.4).

    ``X`` minimises ``sum_i (N_i . X)^2 + sum_i (N'_i . X)^2`` subject to
    ``|X| = 1``, with ``N_i`` the vertex normals of the vertices mapped to the
    joint and ``N'_i`` the unit vectors from the joint to them: the
    eigenvector of the smallest eigenvalue of ``sum N N^T + sum N' N'^T``.

    Parameters
    ----------
    nearest : (V,) int64
        The joint each vertex is mapped to.

    Returns
    -------
    (J, 3) float64
        NaN rows for joints with fewer than three vertices.
    """
    nearest = np.asarray(nearest, dtype=np.int64)
    nj = skeleton.n_joints
    n = mesh.vertex_normals
    rel = mesh.vertices - skeleton.positions[nearest]
    ln = np.linalg.norm(rel, axis=1, keepdims=True)
    rel = np.divide(rel, ln, out=np.zeros_like(rel), where=ln > 0)
    outer = np.einsum("vi,vj->vij", n, n) + np.einsum("vi,vj->vij", rel, rel)
    m = np.zeros((nj, 3, 3))
    np.add.at(m, nearest, outer)
    counts = np.bincount(nearest, minlength=nj)
    axes = np.full((nj, 3), np.nan)
    ok = counts >= 3
    if ok.any():
        _, vec = np.linalg.eigh(m[ok])
        axes[ok] = vec[:, :, 0]
    return axes


def bone_directions(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """The bone's direction at each joint: the mean of its two adjacent segments.

    Returns
    -------
    directions : (J, 3) float64
        Unit vectors; NaN rows where the joint is not inside a bone.
    interior : (J,) bool
        Joints with exactly one parent and one child (bone nodes and the
        joints inside a chain), where Eq. 6.4.2's "average math vector of the
        two adjacent bone segments" is defined.  Tips (the two end joints of a
        bone, whose surface the thesis leaves out) and junctions are not.
    """
    pos = skeleton.positions
    nj = skeleton.n_joints
    dirs = np.full((nj, 3), np.nan)
    interior = np.zeros(nj, dtype=bool)
    for j in range(nj):
        p = skeleton.parents[j]
        ch = skeleton.children[j]
        if p < 0 or len(ch) != 1:
            continue
        a = pos[j] - pos[p]
        b = pos[ch[0]] - pos[j]
        la, lb = np.linalg.norm(a), np.linalg.norm(b)
        if la == 0 or lb == 0:
            continue
        d = a / la + b / lb
        ld = np.linalg.norm(d)
        if ld == 0:
            continue
        dirs[j] = d / ld
        interior[j] = True
    return dirs, interior


def skin_mapping_error(mesh: Mesh, skeleton: Skeleton,
                       weights: SkinWeights) -> tuple[np.ndarray, float]:
    """E_ori (Eq. 6.4.2): how far each joint's surface axis is from its bone's direction.

    ``E_ori = (1/n) sum_i || mv_ori^i - mv_ori_s^i ||`` over the joints inside
    bones (:func:`bone_directions`), with ``mv_ori`` the bone direction and
    ``mv_ori_s`` the surface axis of :func:`joint_axes` from the vertices the
    skin mapping assigned to the joint (``weights.nearest``).  Both are unit
    vectors and the axis has no sign, so the sign nearer the bone is used:
    0 means perfectly aligned, ``sqrt(2)`` perpendicular.

    Returns
    -------
    per_joint : (J,) float64
        NaN for joints the metric does not cover.
    mean : float
        Mean over covered joints (NaN when none is covered).
    """
    if not isinstance(weights, SkinWeights):
        raise TypeError(f"weights must be SkinWeights, got {type(weights).__name__}")
    if len(weights.nearest) != mesh.n_vertices:
        raise ValueError(f"weights.nearest must have shape ({mesh.n_vertices},), "
                         f"got {weights.nearest.shape}")
    axes = joint_axes(mesh, skeleton, weights.nearest)
    dirs, interior = bone_directions(skeleton)
    dot = np.abs(np.einsum("ij,ij->i", np.nan_to_num(axes), np.nan_to_num(dirs)))
    err = np.sqrt(np.maximum(2.0 - 2.0 * np.minimum(dot, 1.0), 0.0))
    ok = interior & np.all(np.isfinite(axes), axis=1)
    per = np.where(ok, err, np.nan)
    return per, float(per[ok].mean()) if ok.any() else float("nan")
