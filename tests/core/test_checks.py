"""The shared input checks: each names the parameter and what is wrong."""

import numpy as np
import pytest

from skeletor_core.checks import (
    check_joint,
    check_mesh,
    check_pose,
    check_segmentation,
    check_skeleton,
    check_transforms,
    check_vertices,
    check_weights,
)
from skeletor_core.types import Mesh, Pose, Segmentation, SkinWeights


def weights(n, joints=0):
    j = np.full((n, 4), joints, dtype=np.int64)
    w = np.zeros((n, 4))
    w[:, 0] = 1.0
    return SkinWeights(j, w, j[:, 0])


def test_check_weights():
    w = weights(5, 2)
    assert check_weights(w, 5, 3) is w
    assert check_weights(w, None, 3) is w
    with pytest.raises(TypeError, match="weights must be a SkinWeights"):
        check_weights(np.ones((5, 4)), 5, 3)
    with pytest.raises(ValueError, match=r"one row per mesh vertex \(6\)"):
        check_weights(w, 6, 3)
    with pytest.raises(ValueError, match=r"weights.joints must index the skeleton's 2 joints"):
        check_weights(w, 5, 2)
    neg = SkinWeights(w.joints, w.weights * -1.0, w.nearest)
    with pytest.raises(ValueError, match="finite and non-negative"):
        check_weights(neg, 5, 3)
    empty = w.weights.copy()
    empty[3] = 0.0
    with pytest.raises(ValueError, match="first: vertex 3"):
        check_weights(SkinWeights(w.joints, empty, w.nearest), 5, 3)


def test_check_pose():
    assert check_pose(None, 4).rotations.shape == (4, 3, 3)
    p = Pose.identity(4)
    assert check_pose(p, 4) is p
    with pytest.raises(TypeError, match="pose must be a Pose"):
        check_pose(np.eye(3), 4)
    with pytest.raises(ValueError, match=r"pose.rotations must have shape \(3, 3, 3\)"):
        check_pose(p, 3)
    r = np.tile(np.eye(3), (4, 1, 1))
    r[2] = np.diag([1.0, 1.0, -1.0])  # a reflection
    with pytest.raises(ValueError, match=r"pose.rotations\[2\] is not a proper rotation"):
        check_pose(Pose(r), 4)
    r[2] = 2 * np.eye(3)
    with pytest.raises(ValueError, match=r"pose.rotations\[2\]"):
        check_pose(Pose(r), 4)
    r[2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        check_pose(Pose(r), 4)


def test_check_joint_mesh_skeleton_vertices():
    assert check_joint(np.int64(2), 3) == 2
    for bad in (True, 1.0, "1"):
        with pytest.raises(TypeError, match="tip must be an int joint index"):
            check_joint(bad, 3, name="tip")
    with pytest.raises(ValueError, match=r"joint index in 0..2, got 3"):
        check_joint(3, 3)
    with pytest.raises(TypeError, match="mesh must be a Mesh"):
        check_mesh(None)
    with pytest.raises(TypeError, match="skeleton must be a Skeleton"):
        check_skeleton("x")
    with pytest.raises(ValueError, match=r"vertices must have shape \(V, 3\), got \(4, 2\)"):
        check_vertices(np.zeros((4, 2)))


def test_check_segmentation_and_transforms():
    mesh = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [0, 3, 1]])
    seg = Segmentation([0, 1], 2)
    assert check_segmentation(seg, mesh) is seg
    with pytest.raises(TypeError, match="segmentation must be a Segmentation, got list"):
        check_segmentation([0, 1], mesh)
    with pytest.raises(ValueError, match=r"face_labels must have shape \(2,\) .*got \(3,\)"):
        check_segmentation(Segmentation([0, 1, 1], 2), mesh)
    t = np.zeros((3, 3, 4))
    assert check_transforms(t, 3).shape == (3, 3, 4)
    with pytest.raises(ValueError, match=r"transforms must have shape \(2, 3, 4\), got \(3, 3, 4\)"):
        check_transforms(t, 2)
