"""Linear blend skinning (thesis Eq. 2.6.1 and its joint/node form, Eq. 6.2.2).

``p' = sum_k w_k M_k p``: each vertex is moved by the weighted sum of the
transforms of the joints it is weighted to (a weight on joint ``j`` means the
transform ``T_j`` of the segment ending at ``j``, see
:mod:`skeletor_core.deform.pose`).  Written as ``p' = p + sum_k w_k (M_k - I) p``
so that the rest pose returns the rest positions bit for bit.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from ..checks import check_skeleton, check_transforms, check_vertices, check_weights
from ..types import Pose, Skeleton, SkinWeights
from .pose import joint_transforms

__all__ = ["weight_matrix", "linear_blend_skinning", "blend_transforms", "apply_blended"]


def skinning_inputs(vertices, skeleton: Skeleton, weights: SkinWeights, pose: Pose | None,
                    transforms) -> tuple[np.ndarray, np.ndarray]:
    """The checked inputs of a skinning method: (V, 3) vertices and (J, 3, 4) transforms.

    ``transforms`` wins over ``pose`` when given; otherwise they are the
    :func:`~skeletor_core.deform.pose.joint_transforms` of ``pose``.
    """
    v = check_vertices(vertices)
    check_skeleton(skeleton)
    check_weights(weights, len(v), skeleton.n_joints)
    if transforms is None:
        return v, joint_transforms(skeleton, pose)
    return v, check_transforms(transforms, skeleton.n_joints)


def weight_matrix(weights: SkinWeights, n_joints: int) -> sparse.csr_matrix:
    """The skin weights as a sparse matrix.

    Parameters
    ----------
    weights : SkinWeights
    n_joints : int

    Returns
    -------
    W : (V, J) scipy.sparse.csr_matrix
        ``W[v, j]`` is the weight of vertex ``v`` on joint ``j`` (duplicate
        slots added, zero weights dropped).
    """
    n = len(weights.joints)
    rows = np.repeat(np.arange(n), weights.joints.shape[1])
    w = sparse.csr_matrix((weights.weights.ravel(), (rows, weights.joints.ravel())),
                          shape=(n, n_joints))
    w.sum_duplicates()
    w.eliminate_zeros()
    return w


def blend_transforms(W: sparse.spmatrix, transforms: np.ndarray) -> np.ndarray:
    """Per-vertex blended transform minus the identity, ``sum_k w_k (T_k - [I|0])``.

    Parameters
    ----------
    W : (V, J) sparse matrix
        From :func:`weight_matrix`.
    transforms : (J, 3, 4) float64

    Returns
    -------
    blended : (V, 3, 4) float64
    """
    d = np.array(transforms, dtype=np.float64)
    d[:, :, :3] -= np.eye(3)
    return np.asarray(W @ d.reshape(len(d), 12)).reshape(-1, 3, 4)


def apply_blended(vertices: np.ndarray, blended: np.ndarray) -> np.ndarray:
    """``p + B p + b`` for the blended transforms of :func:`blend_transforms`.

    Parameters
    ----------
    vertices : (V, 3) float64
    blended : (V, 3, 4) float64

    Returns
    -------
    (V, 3) float64
    """
    return vertices + np.einsum("vab,vb->va", blended[:, :, :3], vertices) + blended[:, :, 3]


def linear_blend_skinning(vertices, skeleton: Skeleton, weights: SkinWeights,
                          pose: Pose | None = None, transforms: np.ndarray | None = None
                          ) -> np.ndarray:
    """Pose a mesh by linear blend skinning (Eq. 2.6.1 / 6.2.2).

    Parameters
    ----------
    vertices : (V, 3) float64
        Rest positions.
    skeleton : Skeleton
    weights : SkinWeights
        One row per vertex; rows sum to 1.
    pose : Pose, optional
        The rest pose when omitted.
    transforms : (J, 3, 4) float64, optional
        :func:`~skeletor_core.deform.pose.joint_transforms` of ``pose``, when
        already computed.

    Returns
    -------
    posed : (V, 3) float64
        The rest positions themselves (bit for bit) under the rest pose.
    """
    v, transforms = skinning_inputs(vertices, skeleton, weights, pose, transforms)
    W = weight_matrix(weights, skeleton.n_joints)
    return apply_blended(v, blend_transforms(W, transforms))


# -- a drag: one rigid motion changes ---------------------------------------------------

#: rotation entries, and translations relative to the mesh scale, within this are equal
SAME_MOTION = 1e-9


def drag_columns(vertices: np.ndarray, W: sparse.spmatrix, transforms: np.ndarray,
                 dynamic: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's part of a drag's LBS: ``[Q, s, X_s]``, for the rows that move.

    During a drag only one rigid motion changes (7.1: the dynamic joints turn
    as one body about the bone's root): with ``G`` the motion since the drag
    started, a vertex moves to ``X_s + (G - I) [Q; s]``, where ``X_s`` is its
    LBS position at the start, ``s`` its weight on the dynamic joints and
    ``Q = sum_dynamic w_k T_k(s) p``; so a frame is ``D @ M.T`` with the
    ``M`` of :func:`drag_motion`, one small product per vertex.

    Parameters
    ----------
    vertices : (V, 3) float64
        Rest positions.
    W : (V, J) sparse matrix
        :func:`weight_matrix`.
    transforms : (J, 3, 4) float64
        The joint transforms when the drag starts.
    dynamic : (D,) int64
        The joints the drag turns.
    base : (V, 3) float64
        LBS under ``transforms``.

    Returns
    -------
    rows : (R,) int64
        The vertices with weight on the dynamic joints (the others do not move).
    D : (R, 7) float64
        ``[Q, s, X_s]`` of those rows.
    """
    mask = np.zeros(W.shape[1])
    mask[dynamic] = 1.0
    share = np.asarray(W @ mask).ravel()                  # weight on dynamic joints
    rows = np.flatnonzero(share > 0)
    Wd = W[rows] @ sparse.diags(mask)                     # dynamic columns only
    p = vertices[rows]
    # sum_dynamic w_k T_k p = s p + sum_dynamic w_k (T_k - [I|0]) p
    Q = apply_blended(p, blend_transforms(Wd, transforms))
    Q -= p * (1.0 - share[rows])[:, None]
    # [Q, s, X_s] as columns, so that a frame is one small matrix product that also adds
    # the base: X_s + (G - I) [Q; s] = [Q, s, X_s] [G - I | I]^T (one pass over the rows
    # instead of a product, then an add through a transposed operand)
    return rows, np.ascontiguousarray(np.hstack([Q, share[rows, None], base[rows]]))


def drag_motion(transforms: np.ndarray, start: np.ndarray, dynamic: np.ndarray,
                scale: float) -> np.ndarray | None:
    """``M = [A - I | g | I]`` (3, 7) of a drag frame, or None when ``transforms`` is no
    drag of ``start``: the fixed joints must keep their transforms and the dynamic ones
    all move by one rigid motion ``G = (A, g)``, within :data:`SAME_MOTION`.

    Parameters
    ----------
    transforms, start : (J, 3, 4) float64
        This frame's joint transforms, and the drag's first.
    dynamic : (D,) int64
    scale : float
        The mesh's size (the translations' tolerance is relative to it).
    """
    T, T0 = transforms, start
    fixed = np.ones(len(T), dtype=bool)
    fixed[dynamic] = False
    if not _close(T[fixed], T0[fixed], scale):
        return None
    # the dynamic joints' common motion G = T_j o T0_j^-1, checked on all of them
    dyn = np.asarray(dynamic)
    A0, t0 = T0[dyn[0], :, :3], T0[dyn[0], :, 3]
    A = T[dyn[0], :, :3] @ A0.T
    g = T[dyn[0], :, 3] - A @ t0
    pred = np.empty_like(T[dyn])
    pred[:, :, :3] = A @ T0[dyn, :, :3]
    pred[:, :, 3] = (A @ T0[dyn, :, 3].T).T + g
    if not _close(T[dyn], pred, scale):
        return None
    return np.hstack([A - np.eye(3), g[:, None], np.eye(3)])


def _close(a: np.ndarray, b: np.ndarray, scale: float) -> bool:
    """Whether transforms are equal: rotations within ``SAME_MOTION``, translations within
    ``SAME_MOTION * scale``."""
    return bool(np.abs(a[..., :3] - b[..., :3]).max(initial=0.0) <= SAME_MOTION
                and np.abs(a[..., 3] - b[..., 3]).max(initial=0.0) <= SAME_MOTION * scale)
