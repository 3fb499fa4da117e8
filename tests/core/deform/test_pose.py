"""The pose model and drags (spec/pose-format.md, thesis 7.1)."""

import numpy as np
import pytest

from skeletor_core.deform import (
    drag,
    joint_transforms,
    pose_from_drags,
    posed_joints,
    reset_bone,
    reset_pose,
    select_bone,
)
from skeletor_core.deform.pose import drag_pivot, rotation_between
from skeletor_core.types import Pose


def rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def apply(T, x):
    return T[:3, :3] @ x + T[:3, 3]


def test_rest_pose_gives_identity_transforms_exactly(branching_skeleton):
    T = joint_transforms(branching_skeleton, None)
    assert T.shape == (7, 3, 4)
    assert np.array_equal(T[:, :, :3], np.broadcast_to(np.eye(3), (7, 3, 3)))
    assert np.array_equal(T[:, :, 3], np.zeros((7, 3)))
    assert np.array_equal(posed_joints(branching_skeleton, None), branching_skeleton.positions)


def test_transforms_compose_down_the_hierarchy(branching_skeleton):
    sk = branching_skeleton
    rng = np.random.default_rng(3)
    from scipy.spatial.transform import Rotation

    R = Rotation.random(sk.n_joints, random_state=rng).as_matrix()
    T = joint_transforms(sk, Pose(R))
    r = sk.positions
    # root: about itself
    x = rng.normal(size=3)
    assert np.allclose(apply(T[0], x), R[0] @ (x - r[0]) + r[0])
    for j in range(1, sk.n_joints):
        p = sk.parents[j]
        expect = apply(T[p], R[j] @ (x - r[p]) + r[p])
        assert np.allclose(apply(T[j], x), expect)
        assert np.allclose(T[j, :, :3] @ T[j, :, :3].T, np.eye(3))
    # a joint sits at the end of its own segment: T_j and T_parent put it at the same place
    P = posed_joints(sk, Pose(R))
    for j in range(1, sk.n_joints):
        assert np.allclose(apply(T[j], r[j]), P[j])


def test_rotation_between():
    u, v = np.array([1.0, 2.0, 0.5]), np.array([-0.3, 0.1, 2.0])
    R = rotation_between(u, v)
    assert np.allclose(R @ (u / np.linalg.norm(u)), v / np.linalg.norm(v))
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
    # smallest: the axis u x v is fixed
    k = np.cross(u, v)
    assert np.allclose(R @ k, k)
    R = rotation_between(u, -u)
    assert np.allclose(R @ u, -u) and np.isclose(np.linalg.det(R), 1)
    with pytest.raises(ValueError):
        rotation_between(u, [0, 0, 0])


def test_pivot_is_the_nearest_non_node_ancestor(branching_skeleton):
    sk = branching_skeleton
    assert drag_pivot(sk, 5) == 3  # 4 is a node
    assert drag_pivot(sk, 4) == 3
    assert drag_pivot(sk, 2) == 0  # 1 is a node
    assert drag_pivot(sk, 3) == 0
    with pytest.raises(ValueError, match="root"):
        drag_pivot(sk, 0)
    sel = select_bone(sk, 5)
    assert (sel.root, sel.tip, sel.first) == (3, 5, 4)
    assert sel.path.tolist() == [4, 5]
    assert sel.dynamic.tolist() == [4, 5]
    assert sel.fixed.tolist() == [0, 1, 2, 3, 6]


def test_drag_turns_the_joint_toward_the_target_about_a_fixed_pivot(branching_skeleton):
    sk = branching_skeleton
    target = np.array([0.5, 0.9, 0.3])
    pose = drag(sk, None, 5, target)
    P0 = sk.positions
    P = posed_joints(sk, pose)
    # pivot and everything not below the first joint after it stay where they were
    for j in (0, 1, 2, 3, 6):
        assert np.allclose(P[j], P0[j], atol=1e-12)
    # the dragged joint lies on the ray pivot -> target, at its old distance
    d = P[5] - P[3]
    want = (target - P[3]) / np.linalg.norm(target - P[3])
    assert np.allclose(d / np.linalg.norm(d), want)
    assert np.isclose(np.linalg.norm(d), np.linalg.norm(P0[5] - P0[3]))
    # the node between follows rigidly
    assert np.isclose(np.linalg.norm(P[4] - P[3]), 0.25)
    # only joint 4's rotation was set (the first joint after the pivot)
    changed = [j for j in range(sk.n_joints) if not np.allclose(pose.rotations[j], np.eye(3))]
    assert changed == [4]
    # only the direction from the pivot matters
    far = P0[3] + 3.7 * (target - P0[3])
    assert np.allclose(drag(sk, None, 5, far).rotations, pose.rotations)


def test_drag_at_a_junction_leaves_the_other_branches(branching_skeleton):
    sk = branching_skeleton
    pose = drag(sk, None, 2, [-0.5, -0.8, 0.0])  # pivot 0 (joint 1 is a node)
    P = posed_joints(sk, pose)
    for j in (0, 3, 4, 5, 6):
        assert np.allclose(P[j], sk.positions[j], atol=1e-12)
    assert np.allclose(np.cross(P[2], [-0.5, -0.8, 0.0]), 0, atol=1e-12)


def test_drags_compose_on_the_current_pose(branching_skeleton):
    sk = branching_skeleton
    drags = [(5, np.array([0.6, 0.5, 0.0])), (3, np.array([0.2, 0.6, -0.1])),
             (5, np.array([0.1, 1.5, 0.4]))]
    pose = None
    for j, t in drags:
        pose = drag(sk, pose, j, t)
    assert np.allclose(pose_from_drags(sk, drags).rotations, pose.rotations)
    P = posed_joints(sk, pose)
    # the last drag put joint 5 on the ray from its (moved) pivot 3
    d = P[5] - P[3]
    want = drags[2][1] - P[3]
    assert np.allclose(d / np.linalg.norm(d), want / np.linalg.norm(want))
    # the second drag moved the bone 3 -> 5 rigidly: its length is kept
    assert np.isclose(np.linalg.norm(P[5] - P[3]), 0.5)
    # after turning the parent bone, the first drag's bend is carried along:
    pose2 = drag(sk, drag(sk, None, 5, drags[0][1]), 3, drags[1][1])
    P2 = posed_joints(sk, pose2)
    bend_rest = np.dot(*(np.diff(posed_joints(sk, drag(sk, None, 5, drags[0][1]))[[0, 3, 5]],
                                 axis=0) / [[0.5], [0.5]]))
    bend_after = np.dot(*(np.diff(P2[[0, 3, 5]], axis=0) / [[0.5], [0.5]]))
    assert np.isclose(bend_rest, bend_after)


def test_drag_rejects_bad_input(branching_skeleton):
    sk = branching_skeleton
    with pytest.raises(ValueError, match="root"):
        drag(sk, None, 0, [1, 1, 1])
    with pytest.raises(ValueError, match="joint index"):
        drag(sk, None, 7, [1, 1, 1])
    with pytest.raises(ValueError, match="pivot"):
        drag(sk, None, 5, sk.positions[3])
    with pytest.raises(ValueError, match="target"):
        drag(sk, None, 5, [1, np.nan, 0])
    with pytest.raises(ValueError, match="rotations"):
        drag(sk, Pose.identity(3), 5, [1, 1, 0])
    with pytest.raises(ValueError, match=r"drags\[1\]"):
        pose_from_drags(sk, [(5, [1, 1, 0]), (0, [1, 1, 1])])


def test_reset_bone_and_pose(branching_skeleton):
    sk = branching_skeleton
    pose = pose_from_drags(sk, [(5, [0.6, 0.5, 0.0]), (2, [-0.5, -0.8, 0.0]),
                                (3, [0.2, 0.6, -0.1])])
    undone = reset_bone(sk, pose, 5)
    assert np.allclose(undone.rotations[[4, 5]], np.eye(3))
    assert np.allclose(undone.rotations[[1, 3]], pose.rotations[[1, 3]])
    # bone 0 -> 3 reset: the bone 3 -> 5 keeps its bend relative to it
    undone = reset_bone(sk, pose, 3)
    assert np.allclose(undone.rotations[3], np.eye(3))
    assert np.allclose(undone.rotations[4], pose.rotations[4])
    rest = reset_pose(sk)
    assert rest.is_identity and rest.rotations.shape == (7, 3, 3)


def test_transform_classes_group_equal_transforms(branching_skeleton):
    from skeletor_core.deform.pose import transform_classes

    sk = branching_skeleton
    assert transform_classes(joint_transforms(sk, None)).tolist() == [0] * 7
    pose = drag(sk, None, 5, [0.6, 0.5, 0.0])  # joints 4 and 5 turn together
    labels = transform_classes(joint_transforms(sk, pose), scale=2.0)
    assert labels.tolist() == [0, 0, 0, 0, 4, 4, 0]
    pose = drag(sk, pose, 2, [-0.5, -0.8, 0.0])  # 1 and 2 turn another way
    labels = transform_classes(joint_transforms(sk, pose), scale=2.0)
    assert labels.tolist() == [0, 1, 1, 0, 4, 4, 0]


# --------------------------------------------------------------------------- reference loops
def _reference_joint_transforms(sk, pose):
    """The plain loop over every joint (what joint_transforms computes, joint by joint)."""
    n = sk.n_joints
    A, t = np.empty((n, 3, 3)), np.empty((n, 3))
    for j in range(n):
        p = int(sk.parents[j])
        c = sk.positions[p] if p >= 0 else sk.positions[j]
        r = pose.rotations[j]
        tr = c - r @ c
        if p < 0:
            A[j], t[j] = r, tr
        else:
            A[j], t[j] = A[p] @ r, A[p] @ tr + t[p]
    return np.concatenate([A, t[:, :, None]], axis=2)


def _reference_transform_classes(T, scale=1.0, tol=1e-10):
    """The scan over every joint (no shortcut for repeated transforms)."""
    n = len(T)
    flat = np.asarray(T, dtype=np.float64).reshape(n, 12).copy()
    flat[:, [3, 7, 11]] /= max(float(scale), 1e-300)
    direction = np.linspace(1.0, 2.0, 12)
    proj = flat @ direction
    slack = tol * direction.sum()
    labels, reps = np.empty(n, dtype=np.int64), []
    for j in np.argsort(proj, kind="stable"):
        label = -1
        for k in range(len(reps) - 1, -1, -1):
            pk, rk = reps[k]
            if proj[j] - pk > slack:
                break
            if np.abs(flat[j] - flat[rk]).max() <= tol:
                label = rk
                break
        if label < 0:
            reps.append((proj[j], int(j)))
            label = int(j)
        labels[j] = label
    first = np.full(n, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    return first[labels]


def _random_tree(rng, n=60):
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n)]
    from skeletor_core.types import Skeleton

    return Skeleton(rng.normal(size=(n, 3)), parents, ("node",) * n,
                    np.zeros(n, dtype=np.int64))


def test_joint_transforms_and_classes_equal_the_joint_by_joint_loops():
    """Only turned joints are composed and repeated transforms labelled at once: the
    results are those of the plain loops, to the last bit."""
    from scipy.spatial.transform import Rotation

    from skeletor_core.deform.pose import transform_classes

    rng = np.random.default_rng(11)
    for trial in range(12):
        sk = _random_tree(rng)
        R = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
        turned = rng.random(sk.n_joints) < (0.05, 0.3, 1.0)[trial % 3]
        R[turned] = Rotation.random(int(turned.sum()), random_state=rng).as_matrix()
        if trial == 4:
            R[5] = R[2]   # the same rotation on two joints
        pose = Pose(R)
        T = joint_transforms(sk, pose)
        ref = _reference_joint_transforms(sk, pose)
        assert np.array_equal(T, ref)
        # equal transforms, and some a hair (within tolerance) from another
        T2 = T.copy()
        T2[3] += 1e-12
        T2[[7, 8]] = np.nan   # never equal to anything, themselves included
        for scale in (1.0, 2.5):
            np.testing.assert_array_equal(transform_classes(T2, scale),
                                          _reference_transform_classes(T2, scale))
