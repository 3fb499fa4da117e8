"""Input checks shared by the public entries of the stages (posing, export).

Each public function validates its input once, as scikit-image does, with
these checks: a message names the parameter, the expected shape and what was
found.  The dataclasses of :mod:`skeletor_core.types` already fix dtypes and
array shapes; what is checked here is how the inputs fit together (one weight
row per vertex, joint indices inside the skeleton, one rotation per joint).
"""

from __future__ import annotations

import numpy as np

from .types import Mesh, Pose, Segmentation, Skeleton, SkinWeights

__all__ = [
    "check_mesh",
    "check_segmentation",
    "check_skeleton",
    "check_vertices",
    "check_weights",
    "check_pose",
    "check_joint",
    "check_transforms",
]

#: a rotation matrix whose ``R R^T`` is farther than this from the identity is not one
ROTATION_TOLERANCE = 1e-6


def check_mesh(mesh, name: str = "mesh") -> Mesh:
    """``mesh`` itself when it is a :class:`~skeletor_core.types.Mesh`; TypeError otherwise."""
    if not isinstance(mesh, Mesh):
        raise TypeError(f"{name} must be a Mesh, got {type(mesh).__name__}")
    return mesh


def check_segmentation(segmentation, mesh: Mesh) -> Segmentation:
    """``segmentation`` itself when it is a Segmentation with one label per face of ``mesh``."""
    if not isinstance(segmentation, Segmentation):
        raise TypeError(f"segmentation must be a Segmentation, got {type(segmentation).__name__}")
    if len(segmentation.face_labels) != mesh.n_faces:
        raise ValueError(
            f"segmentation.face_labels must have shape ({mesh.n_faces},) (one label per face), "
            f"got {segmentation.face_labels.shape}")
    return segmentation


def check_skeleton(skeleton, name: str = "skeleton") -> Skeleton:
    """``skeleton`` itself when it is a :class:`~skeletor_core.types.Skeleton`."""
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"{name} must be a Skeleton, got {type(skeleton).__name__}")
    return skeleton


def check_vertices(vertices, name: str = "vertices") -> np.ndarray:
    """``vertices`` as a (V, 3) float64 array (not copied when it already is one)."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name} must have shape (V, 3), got {v.shape}")
    return v


def check_weights(weights, n_vertices: int | None, n_joints: int) -> SkinWeights:
    """Skin weights that fit a mesh of ``n_vertices`` and a skeleton of ``n_joints``.

    Parameters
    ----------
    weights : SkinWeights
    n_vertices : int or None
        The rows ``weights`` must have (``None``: any number).
    n_joints : int
        ``weights.joints`` must index ``0..n_joints - 1``.

    Returns
    -------
    SkinWeights
        ``weights`` itself.

    Raises
    ------
    TypeError
        Not a SkinWeights.
    ValueError
        Wrong row count, joint indices out of range, negative or non-finite
        weights, or a vertex with no weight at all (it would follow nothing).
    """
    if not isinstance(weights, SkinWeights):
        raise TypeError(f"weights must be a SkinWeights, got {type(weights).__name__}")
    if n_vertices is not None and len(weights.joints) != n_vertices:
        raise ValueError(f"weights must have one row per mesh vertex ({n_vertices}), "
                         f"got weights.joints of shape {weights.joints.shape}")
    j = weights.joints
    if j.size and (j.min() < 0 or j.max() >= n_joints):
        raise ValueError(f"weights.joints must index the skeleton's {n_joints} joints "
                         f"(0..{n_joints - 1}), found {int(j.min())}..{int(j.max())}")
    w = weights.weights
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("weights.weights must be finite and non-negative")
    empty = np.flatnonzero(w.sum(axis=1) <= 0)
    if len(empty):
        raise ValueError(f"weights: {len(empty)} vertices have no weight (first: vertex "
                         f"{int(empty[0])}); every vertex must follow some joint")
    return weights


def check_pose(pose, n_joints: int) -> Pose:
    """A pose for a skeleton of ``n_joints``: ``None`` is the rest pose.

    Parameters
    ----------
    pose : Pose or None
    n_joints : int

    Returns
    -------
    Pose
        ``pose`` itself, or :meth:`Pose.identity` for ``None``.

    Raises
    ------
    TypeError
        Not a Pose.
    ValueError
        Not one rotation per joint, or a matrix that is not a proper rotation
        (non-finite, not orthonormal within ``ROTATION_TOLERANCE``, or a
        reflection).
    """
    if pose is None:
        return Pose.identity(n_joints)
    if not isinstance(pose, Pose):
        raise TypeError(f"pose must be a Pose, got {type(pose).__name__}")
    r = pose.rotations
    if r.shape != (n_joints, 3, 3):
        raise ValueError(f"pose.rotations must have shape ({n_joints}, 3, 3) for this "
                         f"skeleton, got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("pose.rotations must be finite")
    err = np.abs(np.einsum("jab,jcb->jac", r, r) - np.eye(3)).max(axis=(1, 2), initial=0.0)
    bad = np.flatnonzero((err > ROTATION_TOLERANCE) | (np.linalg.det(r) < 0))
    if len(bad):
        raise ValueError(f"pose.rotations[{int(bad[0])}] is not a proper rotation matrix")
    return pose


def check_joint(joint, n_joints: int, name: str = "joint") -> int:
    """``joint`` as an int index in ``0..n_joints - 1`` (bools and floats refused)."""
    if isinstance(joint, (bool, np.bool_)) or not isinstance(joint, (int, np.integer)):
        raise TypeError(f"{name} must be an int joint index, got {joint!r}")
    j = int(joint)
    if not 0 <= j < n_joints:
        raise ValueError(f"{name} must be a joint index in 0..{n_joints - 1}, got {j}")
    return j


def check_transforms(transforms, n_joints: int) -> np.ndarray:
    """``transforms`` as a (J, 3, 4) float64 array of joint transforms (rotation | translation)."""
    t = np.asarray(transforms, dtype=np.float64)
    if t.shape != (n_joints, 3, 4):
        raise ValueError(f"transforms must have shape ({n_joints}, 3, 4), got {t.shape}")
    return t
