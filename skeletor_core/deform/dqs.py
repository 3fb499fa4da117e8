"""Dual quaternion skinning (Kavan, Collins, Zara, O'Sullivan 2007; not in the thesis).

LBS blends the joints' matrices, and a blend of two rotations far apart is
no rotation: the skin collapses at a bent elbow and twists into a "candy
wrapper" at a turned wrist (thesis Figure 7-4).  Dual quaternion skinning
blends the joints' rigid transforms as unit dual quaternions instead (the
"DLB" of Kavan et al.), so every vertex moves by a rigid transform and the
volume at a joint is kept.  It is what Blender and Maya offer beside LBS.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..types import Pose, Skeleton, SkinWeights
from .lbs import skinning_inputs

__all__ = ["dual_quaternions", "dual_quaternion_skinning"]


def _qmul(a, b):
    """Quaternion products of (..., 4) arrays in ``(x, y, z, w)`` order."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def dual_quaternions(transforms) -> tuple[np.ndarray, np.ndarray]:
    """The unit dual quaternions ``q_r + e q_d`` of rigid transforms ``[R | t]``.

    Parameters
    ----------
    transforms : (J, 3, 4) float64

    Returns
    -------
    real : (J, 4) float64
        The rotation ``q_r`` as ``(x, y, z, w)``; exactly ``(0, 0, 0, 1)`` for
        an exact identity rotation.
    dual : (J, 4) float64
        ``q_d = (t, 0) q_r / 2``.
    """
    T = np.asarray(transforms, dtype=np.float64)
    R = T[:, :, :3]
    real = Rotation.from_matrix(R).as_quat() if len(T) else np.zeros((0, 4))
    real[np.all(np.eye(3) == R, axis=(1, 2))] = (0.0, 0.0, 0.0, 1.0)
    t = np.concatenate([T[:, :, 3], np.zeros((len(T), 1))], axis=1)
    return real, 0.5 * _qmul(t, real)


def dual_quaternion_skinning(vertices, skeleton: Skeleton, weights: SkinWeights,
                             pose: Pose | None = None, transforms: np.ndarray | None = None
                             ) -> np.ndarray:
    """Pose a mesh by dual quaternion skinning (Kavan et al. 2007, DLB).

    Each vertex blends its joints' dual quaternions with its skin weights,
    each turned into the hemisphere of its heaviest joint's (a quaternion and
    its negative are the same rotation, but do not blend alike), normalises
    the blend and applies the rigid transform it stands for.

    Parameters
    ----------
    vertices : (V, 3) float64
        Rest positions.
    skeleton : Skeleton
    weights : SkinWeights
    pose : Pose, optional
        The rest pose when omitted.
    transforms : (J, 3, 4) float64, optional
        :func:`~skeletor_core.deform.pose.joint_transforms` of ``pose``.

    Returns
    -------
    posed : (V, 3) float64
        A vertex whose joints all keep their rest transform stays exactly
        where it is (the rest pose returns the rest positions bit for bit).
    """
    v, transforms = skinning_inputs(vertices, skeleton, weights, pose, transforms)
    real, dual = dual_quaternions(transforms)
    j, w = weights.joints, weights.weights
    qr, qd = real[j], dual[j]                                       # (V, K, 4)
    pivot = qr[np.arange(len(j)), np.argmax(w, axis=1)]            # (V, 4)
    sign = np.where(np.einsum("vkc,vc->vk", qr, pivot) < 0, -w, w)
    br = np.einsum("vk,vkc->vc", sign, qr)
    bd = np.einsum("vk,vkc->vc", sign, qd)
    norm = np.linalg.norm(br, axis=1, keepdims=True)
    norm = np.where(norm > 1e-300, norm, 1.0)
    br /= norm
    bd /= norm
    u, s = br[:, :3], br[:, 3:]
    ud, sd = bd[:, :3], bd[:, 3:]
    # rotation p + 2 s (u x p) + 2 u x (u x p), and Kavan's translation
    # 2 (s u_d - s_d u + u x u_d), which also holds for a blend whose dual part is
    # not orthogonal to its real part; both vanish exactly for the identity
    c = 2.0 * np.cross(u, v)
    out = v + s * c + np.cross(u, c)
    out += 2.0 * (s * ud - sd * u + np.cross(u, ud))
    return out
