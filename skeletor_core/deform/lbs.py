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
