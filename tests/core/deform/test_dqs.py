"""Dual quaternion skinning (Kavan et al. 2007)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.deform import (
    deform_mesh,
    drag,
    dual_quaternion_skinning,
    joint_transforms,
    linear_blend_skinning,
)
from skeletor_core.deform.dqs import dual_quaternions
from skeletor_core.deform.intersections import enclosed_volume, occupied_volume
from skeletor_core.types import Pose

from .conftest import bend_target


def test_rest_pose_and_unmoved_joints_are_exact(arm):
    m, sk = arm.mesh, arm.skeleton
    assert np.array_equal(dual_quaternion_skinning(m.vertices, sk, arm.weights), m.vertices)
    pose = drag(sk, None, arm.tip, bend_target(arm, 120))
    out = dual_quaternion_skinning(m.vertices, sk, arm.weights, pose)
    T = joint_transforms(sk, pose)
    still = np.all(T[arm.weights.joints] == joint_transforms(sk, None)[arm.weights.joints],
                   axis=(2, 3)) | (arm.weights.weights == 0)
    still = still.all(axis=1)
    assert still.sum() > 100
    assert np.array_equal(out[still], m.vertices[still])


def test_one_joint_is_its_rigid_transform(arm, rng):
    """A vertex on one joint moves exactly as under LBS; a rigid motion of all is rigid."""
    m, sk = arm.mesh, arm.skeleton
    R = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
    R[0] = Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()
    R[arm.elbow + 1] = Rotation.from_rotvec([0.0, 0.0, 1.9]).as_matrix()
    pose = Pose(R)
    lbs = linear_blend_skinning(m.vertices, sk, arm.weights, pose)
    dqs = dual_quaternion_skinning(m.vertices, sk, arm.weights, pose)
    single = arm.weights.weights.max(axis=1) == 1.0
    assert np.abs(dqs[single] - lbs[single]).max() <= 1e-12 * m.scale
    R[1:] = np.eye(3)
    pose = Pose(R)
    assert np.abs(dual_quaternion_skinning(m.vertices, sk, arm.weights, pose)
                  - linear_blend_skinning(m.vertices, sk, arm.weights, pose)).max() < 1e-12


def test_dual_quaternions_round_trip(rng):
    T = np.zeros((20, 3, 4))
    T[:, :, :3] = Rotation.random(20, random_state=1).as_matrix()
    T[:, :, 3] = rng.normal(size=(20, 3))
    real, dual = dual_quaternions(T)
    assert np.allclose(np.linalg.norm(real, axis=1), 1)
    assert np.allclose(np.einsum("jc,jc->j", real, dual), 0)  # unit dual quaternions
    # the translation back: t = 2 q_d conj(q_r)
    from skeletor_core.deform.dqs import _qmul

    conj = real * [-1, -1, -1, 1]
    assert np.allclose(2 * _qmul(dual, conj)[:, :3], T[:, :, 3])


def test_blend_does_not_depend_on_where_the_rig_is(arm):
    """DQS is coordinate-invariant (Kavan et al.): moving the rig moves the result."""
    from skeletor_core.types import Mesh, Skeleton

    m, sk = arm.mesh, arm.skeleton
    shift = np.array([3.0, -2.0, 5.0])
    sk2 = Skeleton(sk.positions + shift, sk.parents, sk.kinds, sk.parts)
    pose = drag(sk, None, arm.tip, bend_target(arm, 100))
    a = dual_quaternion_skinning(m.vertices, sk, arm.weights, pose)
    b = dual_quaternion_skinning(Mesh(m.vertices + shift, m.faces).vertices, sk2, arm.weights,
                                 pose)
    assert np.abs(b - shift - a).max() < 1e-9


@pytest.mark.parametrize("angle", [90.0, 135.0])
def test_bent_tube_keeps_its_volume(arm, angle):
    """Where LBS collapses the elbow, DQS keeps the tube's volume within 2 %.

    The enclosed (signed) volume: at 135 degrees the inside of DQS's elbow
    folds into itself (the fold counts as the intersections, not as volume);
    the space occupied, overlaps counted once, still shrinks less than LBS's.
    """
    m, sk = arm.mesh, arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    v0 = enclosed_volume(m.vertices, m.faces)
    dqs = deform_mesh(m, sk, arm.weights, pose, method="dqs")
    lbs = deform_mesh(m, sk, arm.weights, pose, method="lbs")
    assert abs(enclosed_volume(dqs, m.faces) / v0 - 1) < 0.02
    assert abs(enclosed_volume(lbs, m.faces) / v0 - 1) > 0.015
    err_dqs = abs(occupied_volume(dqs, m.faces) / v0 - 1)
    err_lbs = abs(occupied_volume(lbs, m.faces) / v0 - 1)
    assert err_dqs < 0.5 * err_lbs


def test_validates(arm):
    v = arm.mesh.vertices
    with pytest.raises(ValueError, match="vertices"):
        dual_quaternion_skinning(v[:, :2], arm.skeleton, arm.weights)
    with pytest.raises(ValueError, match="one row per mesh vertex"):
        dual_quaternion_skinning(v[:10], arm.skeleton, arm.weights)
    with pytest.raises(ValueError, match="transforms"):
        dual_quaternion_skinning(v, arm.skeleton, arm.weights, transforms=np.zeros((2, 3, 4)))
