"""The pose model: rotations composed down the skeleton, drags, bone selection (7.1).

A :class:`~skeletor_core.types.Pose` holds one rotation per joint and node.
``rotations[j]`` turns the segment ``parent(j) -> j`` and the whole subtree
of ``j`` about the rest position of ``parent(j)``, in the parent's rest frame,
and the transforms compose down the hierarchy::

    T_root = Rot(R_root about r_root)
    T_j    = T_parent(j) o Rot(R_j about r_parent(j))

A vertex weighted to joint ``j`` moves by ``T_j`` (the segment ending at ``j``).

Posing in the thesis (7.1): selecting a bone gives its *root joint* (fixed)
and its *tip joint* (rotated about the root); the root divides the bones into
fixed ones and the *dynamic* ones below it, which move.  A drag
(``spec/pose-format.md``) turns the tip toward a 3D point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import check_joint, check_pose, check_skeleton
from ..types import Pose, Skeleton

__all__ = [
    "BoneSelection",
    "joint_transforms",
    "posed_joints",
    "rotation_between",
    "drag_pivot",
    "select_bone",
    "drag",
    "pose_from_drags",
    "reset_bone",
    "reset_pose",
    "transform_classes",
]


# --------------------------------------------------------------------------- transforms


def joint_transforms(skeleton: Skeleton, pose: Pose | None = None) -> np.ndarray:
    """The rigid transform ``T_j`` of every joint under a pose.

    Parameters
    ----------
    skeleton : Skeleton
    pose : Pose, optional
        The rest pose when omitted.

    Returns
    -------
    transforms : (J, 3, 4) float64
        ``[A_j | t_j]``: a point ``x`` of the segment ending at ``j`` goes to
        ``A_j @ x + t_j``.  ``A_j`` is a rotation.  The rest pose gives
        ``[I | 0]`` exactly.
    """
    check_skeleton(skeleton)
    pose = check_pose(pose, skeleton.n_joints)
    n = skeleton.n_joints
    rot = pose.rotations
    rest = skeleton.positions
    parents = skeleton.parents.tolist()
    out = np.zeros((n, 3, 4))
    out[:, :, :3] = np.eye(3)
    # A joint whose rotation is the identity has its parent's transform (or [I | 0] at a
    # root): T_p o Rot(I about c) is T_p itself, entry for entry (x 1 and + 0 are exact),
    # so only the turned joints are composed, in order (parents come first), and the
    # others copy the transform of their nearest turned ancestor.
    turned = np.any(rot != np.eye(3), axis=(1, 2)).tolist()
    if not any(turned):
        return out
    source = [-1] * n   # the joint whose transform j has (-1: the identity)
    for j in range(n):
        p = parents[j]
        if turned[j]:
            s = source[p] if p >= 0 else -1
            c = rest[p] if p >= 0 else rest[j]
            r = rot[j]
            # Rot(R about c): x -> R x + (c - R c)
            tr = c - r @ c
            if s < 0:
                out[j, :, :3] = r
                out[j, :, 3] = tr
            else:
                a = out[s, :, :3]
                out[j, :, :3] = a @ r
                out[j, :, 3] = a @ tr + out[s, :, 3]
            source[j] = j
        elif p >= 0:
            source[j] = source[p]
    source = np.array(source)
    copied = np.flatnonzero((source >= 0) & (source != np.arange(n)))
    out[copied] = out[source[copied]]
    return out


def posed_joints(skeleton: Skeleton, pose: Pose | None = None,
                 transforms: np.ndarray | None = None) -> np.ndarray:
    """Posed joint positions ``T_j(r_j)``.

    Parameters
    ----------
    skeleton : Skeleton
    pose : Pose, optional
    transforms : (J, 3, 4) float64, optional
        Already computed :func:`joint_transforms` of ``pose``.

    Returns
    -------
    positions : (J, 3) float64
    """
    if transforms is None:
        transforms = joint_transforms(skeleton, pose)
    r = skeleton.positions
    return np.einsum("jab,jb->ja", transforms[:, :, :3], r) + transforms[:, :, 3]


def transform_classes(transforms: np.ndarray, scale: float = 1.0, tol: float = 1e-10) -> np.ndarray:
    """Label joints whose transforms are equal (they move as one rigid body).

    Parameters
    ----------
    transforms : (J, 3, 4) float64
    scale : float
        Length that makes the translation tolerance scale-free.
    tol : float
        Rotation entries and translations (relative to ``scale``) within this
        are equal.

    Returns
    -------
    labels : (J,) int64
        ``labels[a] == labels[b]`` exactly when ``T_a`` equals ``T_b``; the
        label of a class is its smallest joint index.
    """
    T = np.asarray(transforms, dtype=np.float64)
    n = len(T)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    flat = T.reshape(n, 12).copy()
    flat[:, [3, 7, 11]] /= max(float(scale), 1e-300)
    # equal transforms have equal projections on any direction: sort by one and
    # compare each joint with the class representatives among its neighbours in
    # that order (no J x J table)
    direction = np.linspace(1.0, 2.0, 12)
    proj = flat @ direction
    order = np.argsort(proj, kind="stable")
    slack = tol * direction.sum()
    labels = np.empty(n, dtype=np.int64)
    # a joint with the very same transform (bit for bit, finite) as one met since the
    # last new representative gets its label, which the scan below would find: posed skeletons have only a few
    # distinct transforms, so most joints skip the scan
    raw = np.ascontiguousarray(flat).tobytes()
    width = flat.shape[1] * flat.itemsize
    same = [raw[k * width:(k + 1) * width] for k in range(n)]
    finite = np.isfinite(flat).all(axis=1).tolist()
    seen = {}
    reps = []  # (projection, joint) of the classes met so far, in sorted order
    for j in order:
        known = seen.get(same[j])
        if known is not None:
            labels[j] = known
            continue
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
            # the scan's answer depends on the representatives only: a new one may be
            # nearer to a transform met before ("within tol" is not transitive)
            seen.clear()
        labels[j] = label
        if finite[j]:
            seen[same[j]] = label
    # the label of a class is its smallest joint index
    first = np.full(n, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    return first[labels]


# --------------------------------------------------------------------------- rotations


def rotation_between(u, v) -> np.ndarray:
    """The smallest rotation turning direction ``u`` into direction ``v``.

    Parameters
    ----------
    u, v : (3,) float64
        Non-zero vectors; only their directions matter.

    Returns
    -------
    R : (3, 3) float64
        ``R @ u/|u| == v/|v|``; about ``u x v`` by the angle between them.
        Opposite vectors give a half turn about an axis perpendicular to ``u``.
    """
    u = np.asarray(u, dtype=np.float64).reshape(3)
    v = np.asarray(v, dtype=np.float64).reshape(3)
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if not (nu > 0 and nv > 0 and np.isfinite(nu) and np.isfinite(nv)):
        raise ValueError("rotation_between needs two finite non-zero vectors")
    a, b = u / nu, v / nv
    c = float(a @ b)
    k = np.cross(a, b)
    if c < -1.0 + 1e-12:
        # half turn about any axis perpendicular to a
        helper = np.eye(3)[int(np.argmin(np.abs(a)))]
        axis = np.cross(a, helper)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + (K @ K) / (1.0 + c)


def _orthonormalise(r: np.ndarray) -> np.ndarray:
    """The nearest rotation (polar factor), to stop drift over many drags."""
    u, _, vt = np.linalg.svd(r)
    out = u @ vt
    if np.linalg.det(out) < 0:
        u[:, -1] *= -1
        out = u @ vt
    return out


# --------------------------------------------------------------------------- selection


@dataclass(frozen=True)
class BoneSelection:
    """What selecting a bone means for posing (7.1).

    Attributes
    ----------
    root : int
        The root joint of the bone: the fixed pivot of the rotation (the
        nearest ancestor of the tip that is not a ``node``).
    tip : int
        The joint that is dragged.
    first : int
        The first joint after ``root`` on the path to ``tip``: its rotation is
        the one a drag sets, so that the root's other branches stay still.
    path : (K,) int64
        Joints from ``first`` down to ``tip``.
    dynamic : (D,) int64
        Joints whose transform a drag changes: ``first`` and its subtree
        (the dynamic bones end at them).
    fixed : (J - D,) int64
        Every other joint (the fixed bones).
    """

    root: int
    tip: int
    first: int
    path: np.ndarray
    dynamic: np.ndarray
    fixed: np.ndarray


def drag_pivot(skeleton: Skeleton, joint: int) -> int:
    """The pivot of a drag of ``joint``: its nearest ancestor whose kind is not ``node``.

    When every ancestor is a node, the tree's root is the pivot (it does not
    move either).

    Raises
    ------
    ValueError
        ``joint`` is a root: no bone ends at it.
    """
    check_skeleton(skeleton)
    j = check_joint(joint, skeleton.n_joints)
    parents = skeleton.parents
    if parents[j] < 0:
        raise ValueError(f"joint {j} is a root of the skeleton: no bone ends at it to drag")
    p = int(parents[j])
    while skeleton.kinds[p] == "node" and parents[p] >= 0:
        p = int(parents[p])
    return p


def select_bone(skeleton: Skeleton, joint: int) -> BoneSelection:
    """Select the bone that ends at (or passes through) ``joint`` (7.1).

    Parameters
    ----------
    skeleton : Skeleton
    joint : int
        The tip joint to drag; a bone node selects the bone it lies on, with
        itself as the tip.

    Returns
    -------
    BoneSelection
    """
    root = drag_pivot(skeleton, joint)
    tip = int(joint)
    path = [tip]
    while int(skeleton.parents[path[-1]]) != root:
        path.append(int(skeleton.parents[path[-1]]))
    path = np.array(path[::-1], dtype=np.int64)
    first = int(path[0])
    dynamic = skeleton.subtree(first)
    fixed = np.setdiff1d(np.arange(skeleton.n_joints), dynamic)
    return BoneSelection(root=root, tip=tip, first=first, path=path, dynamic=dynamic,
                         fixed=fixed)


# --------------------------------------------------------------------------- drags


def drag(skeleton: Skeleton, pose: Pose | None, joint: int, target) -> Pose:
    """Turn ``joint`` toward ``target`` about its bone's root (``spec/pose-format.md``).

    The pivot is the nearest ancestor of ``joint`` that is not a ``node``;
    it stays fixed.  The rotation is the smallest one turning the posed
    direction pivot -> joint into pivot -> target.  It is applied to the first
    joint after the pivot on the path to ``joint`` (composed with the rotation
    it already has), so ``joint`` and everything below that first joint
    follow, and the pivot's other branches do not move.

    Parameters
    ----------
    skeleton : Skeleton
    pose : Pose or None
        The current pose (``None``: the rest pose); drags compose on it.
    joint : int
        The joint to drag (not a root).
    target : (3,) float64
        A point in mesh coordinates; only its direction from the pivot matters.

    Returns
    -------
    Pose
        A new pose; ``pose`` is not changed.

    Raises
    ------
    ValueError
        ``joint`` is a root or out of range, ``target`` is not 3 finite
        numbers, or ``target`` (or ``joint``) lies on the pivot so the
        direction is undefined.
    """
    check_skeleton(skeleton)
    pose = check_pose(pose, skeleton.n_joints)
    sel = select_bone(skeleton, joint)
    tgt = np.asarray(target, dtype=np.float64)
    if tgt.shape != (3,) or not np.all(np.isfinite(tgt)):
        raise ValueError(f"target must be 3 finite numbers, got shape {tgt.shape}")
    T = joint_transforms(skeleton, pose)
    P = posed_joints(skeleton, transforms=T)
    pivot = P[sel.root]
    u = P[sel.tip] - pivot
    v = tgt - pivot
    # "on the pivot" relative to the skeleton's own size: a model in microns poses as one in
    # metres does
    extent = float(np.ptp(skeleton.positions, axis=0).max(initial=0.0)) if skeleton.n_joints \
        else 0.0
    eps = 1e-12 * (extent or float(np.abs(skeleton.positions).max(initial=0.0)))
    if np.linalg.norm(v) <= eps:
        raise ValueError(f"target lies on the pivot joint {sel.root}: no direction to turn to")
    if np.linalg.norm(u) <= eps:
        raise ValueError(f"joint {sel.tip} lies on its pivot joint {sel.root}: it cannot turn")
    r_world = rotation_between(u, v)
    # T_first = T_root o Rot(R_first about r_root); turning its subtree by r_world
    # about the posed pivot gives R_first' = A_root^T r_world A_root R_first.
    a_root = T[sel.root, :, :3]
    rotations = np.array(pose.rotations)
    rotations[sel.first] = _orthonormalise(a_root.T @ r_world @ a_root @ rotations[sel.first])
    return Pose(rotations)


def pose_from_drags(skeleton: Skeleton, drags) -> Pose:
    """Apply drags in order, starting from the rest pose (``spec/pose-format.md``).

    Parameters
    ----------
    skeleton : Skeleton
    drags : sequence of (int or str, (3,) float64)
        ``(joint, target)`` pairs as :func:`skeletor_core.io.read_pose` returns;
        ``joint`` is an index or a name of :attr:`Skeleton.names`.

    Returns
    -------
    Pose
    """
    check_skeleton(skeleton)
    pose = Pose.identity(skeleton.n_joints)
    for i, item in enumerate(drags):
        try:
            joint, target = item
        except (TypeError, ValueError):
            raise ValueError(f"drags[{i}] must be a (joint, target) pair, got {item!r}") from None
        if isinstance(joint, str):
            joint = joint_index(skeleton, joint, f"drags[{i}]")
        try:
            pose = drag(skeleton, pose, joint, target)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"drags[{i}]: {exc}") from None
    return pose


def joint_index(skeleton: Skeleton, name: str, where: str = "joint") -> int:
    """The index of the joint called ``name`` (``spec/pose-format.md``: a name survives a
    rebuild of the rig, an index may not)."""
    try:
        return skeleton.names.index(name)
    except ValueError:
        close = [n for n in skeleton.names if n.lower() == name.lower()]
        hint = f"; did you mean {close[0]!r}?" if close else _export_hint(skeleton, name)
        raise ValueError(f"{where}: the rig has no joint named {name!r}{hint}") from None


def _export_hint(skeleton: Skeleton, name: str) -> str:
    """What to drag instead, when ``name`` is a joint only the exported armature has: a
    branch joint ``hub-first`` (it turns the hub's branch toward ``first``) or the root's
    tip ``root_end`` (the pose format names the report's joints)."""
    names = set(skeleton.names)
    for i, c in enumerate(name):
        if c == "-" and name[:i] in names and name[i + 1:] in names:
            return (f"; {name!r} is a branch joint of the export: drag {name[i + 1:]!r}, "
                    f"the joint it leads to")
    roots = [skeleton.names[int(r)] for r in skeleton.roots]
    if name in {f"{r}_end" for r in roots}:
        return f"; {name!r} is the root's tip in the export: drag the root's children"
    return ""


def reset_bone(skeleton: Skeleton, pose: Pose, joint: int) -> Pose:
    """Undo the rotations of the bone ``joint`` lies on (it ends at or passes through it).

    Every joint of that bone after its root (the first joint, the nodes and
    the bone's end joint) gets the identity rotation back; the bones below
    keep their own rotations, relative to it.

    Parameters
    ----------
    skeleton : Skeleton
    pose : Pose
    joint : int
        Any joint of the bone other than its root.

    Returns
    -------
    Pose
    """
    check_skeleton(skeleton)
    pose = check_pose(pose, skeleton.n_joints)
    sel = select_bone(skeleton, joint)
    # the whole bone: from first down through nodes to the next articulation
    chain = [sel.first]
    while skeleton.kinds[chain[-1]] == "node" and len(skeleton.children[chain[-1]]) == 1:
        chain.append(int(skeleton.children[chain[-1]][0]))
    chain = set(chain) | {int(k) for k in sel.path}
    rotations = np.array(pose.rotations)
    rotations[sorted(chain)] = np.eye(3)
    return Pose(rotations)


def reset_pose(skeleton: Skeleton) -> Pose:
    """The rest pose of ``skeleton`` (every rotation the identity)."""
    check_skeleton(skeleton)
    return Pose.identity(skeleton.n_joints)
