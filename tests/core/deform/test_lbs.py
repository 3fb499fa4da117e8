"""Linear blend skinning (Eq. 2.6.1 / 6.2.2)."""

import numpy as np
import pytest

from skeletor_core.deform import drag, joint_transforms, linear_blend_skinning, select_bone
from skeletor_core.types import Pose, SkinWeights

from .conftest import bend_target


def test_identity_pose_returns_the_rest_mesh_exactly(arm):
    for pose in (None, Pose.identity(arm.skeleton.n_joints)):
        out = linear_blend_skinning(arm.mesh.vertices, arm.skeleton, arm.weights, pose)
        assert np.array_equal(out, arm.mesh.vertices)


def test_matches_the_weighted_sum_of_transforms(arm, rng):
    from scipy.spatial.transform import Rotation

    sk = arm.skeleton
    pose = Pose(Rotation.random(sk.n_joints, random_state=rng).as_matrix())
    T = joint_transforms(sk, pose)
    v = arm.mesh.vertices
    out = linear_blend_skinning(v, sk, arm.weights, pose)
    ref = np.zeros_like(v)
    for k in range(4):
        j = arm.weights.joints[:, k]
        w = arm.weights.weights[:, k]
        ref += w[:, None] * (np.einsum("vab,vb->va", T[j, :, :3], v) + T[j, :, 3])
    assert np.allclose(out, ref, atol=1e-12)


@pytest.mark.parametrize("angle", [45.0, 90.0, 135.0])
def test_a_whole_one_end_part_moves_rigidly(arm, angle):
    """Rotating the forearm about the elbow: every vertex weighted only to it moves rigidly."""
    sk = arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    out = linear_blend_skinning(arm.mesh.vertices, sk, arm.weights, pose)
    sel = select_bone(sk, arm.tip)
    W = arm.weights
    only_dynamic = np.all(np.isin(W.joints, sel.dynamic) | (W.weights == 0), axis=1)
    assert only_dynamic.sum() > 0.4 * arm.mesh.n_vertices
    T = joint_transforms(sk, pose)[sel.first]
    want = arm.mesh.vertices[only_dynamic] @ T[:, :3].T + T[:, 3]
    assert np.abs(out[only_dynamic] - want).max() <= 1e-6 * arm.mesh.scale
    # the fixed part does not move at all
    only_fixed = np.all(np.isin(W.joints, sel.fixed) | (W.weights == 0), axis=1)
    assert np.array_equal(out[only_fixed], arm.mesh.vertices[only_fixed])
    # and the whole part is rotated by the requested angle about the elbow
    rest_dir = np.array([0.0, 1.0, 0.0])
    assert np.isclose(np.degrees(np.arccos(T[:, :3] @ rest_dir @ rest_dir)), angle)


def test_rejects_bad_input(arm):
    v = arm.mesh.vertices
    with pytest.raises(ValueError, match="vertices"):
        linear_blend_skinning(v[:, :2], arm.skeleton, arm.weights)
    with pytest.raises(ValueError, match="one row per mesh vertex"):
        linear_blend_skinning(v[:10], arm.skeleton, arm.weights)
    bad = SkinWeights(np.full_like(arm.weights.joints, 99), arm.weights.weights,
                      arm.weights.nearest)
    with pytest.raises(ValueError, match="weights.joints"):
        linear_blend_skinning(v, arm.skeleton, bad)
    with pytest.raises(TypeError, match="weights"):
        linear_blend_skinning(v, arm.skeleton, np.ones((len(v), 4)))
