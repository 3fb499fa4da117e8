"""The animator's skeleton: articulation joints, each owning the bone that starts at it.

The thesis' skeleton (ch. 6) keeps a node every level band and keys each
piece of bone by the joint at its end (a skin weight on ``j`` follows the
segment ``parent(j) -> j``).  An animator's rig, as Blender, Maya, Mixamo and
glTF viewers expect it, is different:

* its joints are the articulations (every joint but ``node``; the nodes can
  be kept on request);
* a bone belongs to the joint at its **head**, the one whose rotation turns
  it: the segments from a joint down to the next kept joints are that
  joint's, so rotating a joint moves its bone and what hangs below it and
  nothing behind it;
* each joint carries a rest frame whose +Y runs along its bone, with a roll
  fixed by the character's front (+Z of the frame toward the front where the
  bone allows it), so that mirrored bones get mirrored frames;
* there is one root, and no branch turns it.  A drag turns one branch of the
  skeleton's root about the root (``spec/pose-format.md``), and the root's
  own frame (a weight on the root) stays still, so the root's armature joint
  (the root's name: ``hips`` for a biped, whose turn moves the whole body)
  owns no segment, and each branch of the root gets a joint of its own at the
  root's position, kind :data:`BRANCH_KIND`, whose bone is that branch's
  first segments (``hips-spine``, ``hips-leftUpperLeg``: see
  :func:`~skeletor_core.skeleton.names.branch_joint_name`).  An unweighted
  leaf, kind :data:`ROOT_TIP_KIND`, at the end of the root's rest +Y (its
  main branch's first joint) gives the root a child to point at: Blender's
  importer ignores children nearer than 4 mm when it points a bone.

:func:`build_armature` derives it, :func:`armature_weights` re-keys skin
weights to it, and :func:`armature_matrices` gives each joint's world matrix
for a pose of the thesis' skeleton.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import Orientation, Pose, Skeleton, SkinWeights, _frozen_array
from .names import branch_joint_name

__all__ = ["Armature", "BRANCH_KIND", "ROOT_TIP_KIND", "build_armature", "armature_weights",
           "armature_matrices", "merge_influences", "rest_frames"]

#: The kind of an armature joint that carries one branch of the skeleton's root.
BRANCH_KIND = "branch"
#: The kind of the root's unweighted leaf along its rest +Y (its bone's tail).
ROOT_TIP_KIND = "root_tip"

#: Above this |cos| between a bone and the front, the roll is taken from up instead.
_ROLL_FROM_UP = 0.95


@dataclass(frozen=True, eq=False)
class Armature:
    """Joints of an exported rig (see the module notes).

    Parameters
    ----------
    joints : (K,) int64
        The skeleton joint each armature joint is (a branch joint: the root).
    parents : (K,) int64
        Parent armature joint, ``-1`` for the one root (joint 0); parents first.
        The root's children are its branch joints (joints 1 .. B) and its tip
        (joint B + 1).
    heads : (K, 3) float64
        Rest positions.
    tails : (K, 3) float64
        Where each bone ends: its main child's head, or for a tip a point along
        the bone that leads to it.
    frames : (K, 3, 3) float64
        Rest rotations; column 1 (+Y) runs from head to tail.
    owner : (J,) int64
        For each skeleton joint ``j``, the armature joint whose bone holds the
        segment ``parent(j) -> j`` (for the root, the root: its own frame).
    key : (K,) int64
        A skeleton joint whose segment lies on each armature joint's bone (the
        first segment toward its tail); a tip's own incoming segment; for the
        root, the root itself (its own frame, which no drag turns).
    names, kinds : tuple of str
        A branch joint's kind is :data:`BRANCH_KIND`, the root's tip's
        :data:`ROOT_TIP_KIND`.
    """

    joints: np.ndarray
    parents: np.ndarray
    heads: np.ndarray
    tails: np.ndarray
    frames: np.ndarray
    owner: np.ndarray
    key: np.ndarray
    names: tuple
    kinds: tuple

    def __post_init__(self):
        k = len(self.joints)
        for name, dtype, shape in (("joints", np.int64, (k,)), ("parents", np.int64, (k,)),
                                   ("heads", np.float64, (k, 3)), ("tails", np.float64, (k, 3)),
                                   ("frames", np.float64, (k, 3, 3)),
                                   ("owner", np.int64, (None,)), ("key", np.int64, (k,))):
            object.__setattr__(self, name, _frozen_array(getattr(self, name), dtype, name, shape))
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "kinds", tuple(self.kinds))

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def rest_matrices(self) -> np.ndarray:
        """(K, 4, 4): each joint's rest world matrix (frame and head)."""
        m = np.tile(np.eye(4), (self.n_joints, 1, 1))
        m[:, :3, :3] = self.frames
        m[:, :3, 3] = self.heads
        return m

    def children(self, k: int) -> np.ndarray:
        return np.flatnonzero(self.parents == k)

    @property
    def is_branch(self) -> np.ndarray:
        """(K,) bool: the root's branch joints."""
        return np.array([k == BRANCH_KIND for k in self.kinds], dtype=bool)

    @property
    def is_added(self) -> np.ndarray:
        """(K,) bool: the joints the armature adds to the skeleton's (branches, root tip)."""
        return np.array([k in (BRANCH_KIND, ROOT_TIP_KIND) for k in self.kinds], dtype=bool)


def rest_frames(heads: np.ndarray, tails: np.ndarray, orientation: Orientation) -> np.ndarray:
    """(K, 3, 3) frames with +Y along head -> tail and +Z toward the front where it can be.

    A bone pointing (almost) to the front or the back takes its +Z from up
    instead.  Mirror-image bones get mirror-image frames, because front and
    up lie in the mirror plane.
    """
    y = tails - heads
    length = np.linalg.norm(y, axis=1, keepdims=True)
    y = np.where(length > 0, y / np.where(length > 0, length, 1.0), orientation.up_vector)
    front, up = orientation.front_vector, orientation.up_vector
    # a bone along the front takes +Z from up, on the side a slightly drooping one has
    along = (np.abs(y @ front) > _ROLL_FROM_UP)[:, None]
    ref = np.where(along, np.sign(y @ front)[:, None] * up[None, :], front[None, :])
    z = ref - (ref * y).sum(axis=1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=2)


def build_armature(skeleton: Skeleton, orientation: Orientation | None = None,
                   keep_nodes: bool = False) -> Armature:
    """The armature of a one-tree skeleton (:func:`~skeletor_core.skeleton.rooting.join_roots`).

    Parameters
    ----------
    skeleton : Skeleton
        Exactly one root.
    orientation : Orientation, optional
        Up and front, for the roll of the rest frames (glTF's by default).
    keep_nodes : bool
        Keep every bone node as a joint too (each then owns one segment).

    Raises
    ------
    ValueError
        The skeleton is empty or has more than one root.
    """
    orientation = orientation or Orientation()
    n = skeleton.n_joints
    if n == 0:
        raise ValueError("skeleton must have at least one joint")
    if len(skeleton.roots) != 1:
        raise ValueError(f"skeleton must be one tree (one root), got {len(skeleton.roots)} "
                         "roots; join them first (skeleton.rooting.join_roots)")
    keep = np.array([keep_nodes or k != "node" for k in skeleton.kinds])
    keep |= skeleton.parents < 0
    joints = np.flatnonzero(keep)
    index = np.full(n, -1, dtype=np.int64)
    index[joints] = np.arange(len(joints))
    head_of = np.empty(n, dtype=np.int64)  # nearest kept joint at or above each joint
    for j in range(n):
        p = int(skeleton.parents[j])
        head_of[j] = j if keep[j] else head_of[p]
    owner = np.empty(n, dtype=np.int64)
    for j in range(n):
        p = int(skeleton.parents[j])
        owner[j] = index[j] if p < 0 else index[head_of[p]]
    parents = np.array([-1 if skeleton.parents[j] < 0 else index[head_of[skeleton.parents[j]]]
                        for j in joints], dtype=np.int64)
    heads = skeleton.positions[joints]
    # first segment of each kept joint's outgoing bones: the child joint on the way there
    first_step = {}
    for j in range(n):
        p = int(skeleton.parents[j])
        if p < 0:
            continue
        h = int(head_of[p])
        below = j
        while not keep[below]:  # walk down a node chain to the kept joint ending it
            kids = skeleton.children[below]
            if len(kids) == 0:
                break
            below = int(kids[0])
        if p == h:
            first_step[(h, int(head_of[below]) if keep[below] else below)] = j
    tails = heads.copy()
    key = np.empty(len(joints), dtype=np.int64)
    up = orientation.up_vector
    for k, j in enumerate(joints):
        kids = np.flatnonzero(parents == k)
        incoming = heads[k] - heads[parents[k]] if parents[k] >= 0 else up
        norm_in = np.linalg.norm(incoming)
        d_in = incoming / norm_in if norm_in > 0 else up
        best, best_cos = None, -np.inf
        for c in kids:
            d = heads[c] - heads[k]
            length = np.linalg.norm(d)
            if length <= 0:
                continue
            cos = float(d @ d_in) / length
            if cos > best_cos:
                best, best_cos = int(c), cos
        if best is not None:
            tails[k] = heads[best]
            key[k] = first_step.get((int(j), int(joints[best])), int(joints[best]))
        else:
            reach = norm_in if parents[k] >= 0 else skeleton_extent(skeleton)
            tails[k] = heads[k] + d_in * max(0.5 * reach, 1e-9)
            key[k] = j
    names = [skeleton.names[j] for j in joints]
    kinds = [skeleton.kinds[j] for j in joints]
    # the root's branches: a joint each at the root, between the root and the branch's first
    # kept joint, owning the segments from the root to it (the root keeps its own frame)
    root = int(joints[0])
    branch_of = np.full(n, -1, dtype=np.int64)  # the root's child each joint hangs from
    for j in range(n):
        p = int(skeleton.parents[j])
        if p >= 0:
            branch_of[j] = j if p == root else branch_of[p]
    starts = [int(c) for c in skeleton.children[root]]
    nb = len(starts)
    added = nb + 1 if nb else 0  # the branch joints and the root's tip
    shift = np.arange(len(joints)) + added
    shift[0] = 0
    new_parents = np.concatenate([[-1], np.zeros(added, dtype=np.int64),
                                  np.where(parents[1:] >= 0, shift[parents[1:]], -1)])
    new_owner = shift[owner]
    b_heads, b_tails, b_key, b_names = [], [], [], []
    taken = set(names)
    for b, c in enumerate(starts):
        below = c
        while not keep[below] and len(skeleton.children[below]):
            below = int(skeleton.children[below][0])
        in_branch = branch_of == c
        new_owner[in_branch & (owner == 0)] = 1 + b
        hangs = np.flatnonzero((parents == 0) & in_branch[joints])
        new_parents[shift[hangs]] = 1 + b
        b_heads.append(heads[0])
        b_tails.append(skeleton.positions[below])
        b_key.append(c)
        name = branch_joint_name(names[0], skeleton.names[below], taken)
        taken.add(name)
        b_names.append(name)
    if nb:
        # the root's tip: where its rest +Y ends, still with the root, half as long again
        tip_head = tails[0]
        tip_tail = tails[0] + 0.5 * (tails[0] - heads[0])
        tip_name = _free_name(f"{names[0]}_end", taken)
        joints = np.concatenate([[root], np.full(added, root), joints[1:]])
        heads = np.concatenate([heads[:1], np.array(b_heads), [tip_head], heads[1:]])
        tails = np.concatenate([tails[:1], np.array(b_tails), [tip_tail], tails[1:]])
        key = np.concatenate([[root], b_key, [root], key[1:]])
        names = names[:1] + b_names + [tip_name] + names[1:]
        kinds = kinds[:1] + [BRANCH_KIND] * nb + [ROOT_TIP_KIND] + kinds[1:]
    else:
        key = key.copy()
        key[0] = root
    frames = rest_frames(heads, tails, orientation)
    return Armature(joints=joints, parents=new_parents, heads=heads, tails=tails,
                    frames=frames, owner=new_owner, key=key, names=tuple(names),
                    kinds=tuple(kinds))


def _free_name(name: str, taken) -> str:
    out, k = name, 1
    while out in taken:
        out = f"{name}.{k:03d}"
        k += 1
    return out


def skeleton_extent(skeleton: Skeleton) -> float:
    return float(np.ptp(skeleton.positions, axis=0).max()) if skeleton.n_joints > 1 else 1.0


def merge_influences(joints: np.ndarray, weights: np.ndarray):
    """Sum repeated joints of each row, largest weight first, empty slots on joint 0."""
    j = np.array(joints, dtype=np.int64)
    w = np.array(weights, dtype=np.float64)
    w[w <= 0] = 0.0
    for k in range(1, j.shape[1]):
        for m in range(k):
            same = (j[:, m] == j[:, k]) & (w[:, k] > 0)
            w[same, m] += w[same, k]
            w[same, k] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")
    j = np.take_along_axis(j, order, axis=1)
    w = np.take_along_axis(w, order, axis=1)
    j[w == 0] = 0
    return j, w


def armature_weights(armature: Armature, weights: SkinWeights) -> SkinWeights:
    """The skin weights re-keyed to the armature: each segment's weight to its bone's head."""
    if len(armature.owner) <= int(weights.joints.max(initial=0)):
        raise ValueError("weights index joints the armature's skeleton does not have")
    j4, w4 = merge_influences(armature.owner[weights.joints], weights.weights)
    return SkinWeights(j4, w4, armature.owner[weights.nearest])


def armature_matrices(armature: Armature, skeleton: Skeleton, pose: Pose | None) -> np.ndarray:
    """(K, 4, 4): each armature joint's world matrix under a pose of ``skeleton``.

    Joint ``k`` moves with the segment :attr:`Armature.key` of its bone, so
    its matrix is that segment's transform (the deform stage's ``T_j``)
    applied to its rest matrix.  For a pose that turns each bone of the
    armature rigidly (drags do), every joint's local translation stays its
    rest one: the pose is rotations, plus the root's motion.
    """
    from ..deform.pose import joint_transforms

    t = np.tile(np.eye(4), (skeleton.n_joints, 1, 1))
    t[:, :3, :] = joint_transforms(skeleton, pose)
    return t[armature.key] @ armature.rest_matrices
