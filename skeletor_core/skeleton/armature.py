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
  importer ignores children nearer than 4 mm when it points a bone;
* every other junction (a joint with two or more child chains: a chest with
  its neck and arms, an elbow with a stub) is a hub the same way.  A drag of
  one of its children turns that chain alone about the junction, so each
  chain has a branch joint at the junction, parented to it (``chest-neck``,
  ``chest-leftShoulder``), owning its first segments, and the junction's
  joint owns none: it follows the bone that leads to it, so turning it in an
  animation tool turns all its chains, as a drag of the junction itself does.
  It keeps its own rest frame (+Y toward its main chain) and needs no tip:
  Blender points a bone with no child farther than 4 mm as its parent.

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

#: The kind of an armature joint that carries one branch of the root or of a junction.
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
        The skeleton joint each armature joint is (a branch joint: its hub's).
    parents : (K,) int64
        Parent armature joint, ``-1`` for the one root (joint 0); parents first.
        The root's children are its branch joints (joints 1 .. B) and its tip
        (joint B + 1); a junction's children are its branch joints, which
        follow it.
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
        root, the root itself (its own frame, which no drag turns); for a
        junction, the junction itself (the bone that leads to it).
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
        """(K,) bool: the branch joints of the root and of the junctions."""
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
    # the branches of the root and of every junction: a joint each at the hub, between the
    # hub and the branch's first kept joint, owning the segments from the hub to it (the hub
    # keeps its own frame, which moves with the bone leading to it)
    start = np.full(n, -1, dtype=np.int64)  # the child of a segment's bone head toward it
    for j in range(n):
        p = int(skeleton.parents[j])
        if p >= 0:
            start[j] = j if keep[p] else start[p]
    hubs = [k for k, j in enumerate(joints)
            if len(skeleton.children[j]) >= (1 if k == 0 else 2)]
    hub_set = set(hubs)
    new_index = np.empty(len(joints), dtype=np.int64)
    order = []  # ("joint", k) or ("branch", hub, first child) or ("tip", 0)
    branch_index = {}
    for k in range(len(joints)):
        new_index[k] = len(order)
        order.append(("joint", k))
        if k in hub_set:
            for c in skeleton.children[joints[k]]:
                branch_index[(k, int(c))] = len(order)
                order.append(("branch", k, int(c)))
            if k == 0:
                order.append(("tip", 0))
    taken = set(names)
    a_joints, a_parents, a_heads, a_tails, a_key, a_names, a_kinds = [], [], [], [], [], [], []
    for entry in order:
        if entry[0] == "joint":
            k = entry[1]
            j = int(joints[k])
            h = int(parents[k])
            if h < 0:
                parent = -1
            elif h in hub_set:
                parent = branch_index[(h, int(start[j]))]
            else:
                parent = int(new_index[h])
            a_joints.append(j)
            a_parents.append(parent)
            a_heads.append(heads[k])
            a_tails.append(tails[k])
            a_key.append(j if k in hub_set or k == 0 else int(key[k]))
            a_names.append(names[k])
            a_kinds.append(kinds[k])
        elif entry[0] == "branch":
            _, k, c = entry
            below = c
            while not keep[below] and len(skeleton.children[below]):
                below = int(skeleton.children[below][0])
            name = branch_joint_name(names[k], skeleton.names[below], taken)
            taken.add(name)
            a_joints.append(int(joints[k]))
            a_parents.append(int(new_index[k]))
            a_heads.append(heads[k])
            a_tails.append(skeleton.positions[below])
            a_key.append(c)
            a_names.append(name)
            a_kinds.append(BRANCH_KIND)
        else:
            # the root's tip: where its rest +Y ends, still with the root, half as long again
            a_joints.append(int(joints[0]))
            a_parents.append(0)
            a_heads.append(tails[0])
            a_tails.append(tails[0] + 0.5 * (tails[0] - heads[0]))
            a_key.append(int(joints[0]))
            a_names.append(_free_name(f"{names[0]}_end", taken))
            taken.add(a_names[-1])
            a_kinds.append(ROOT_TIP_KIND)
    new_owner = new_index[owner]
    for j in range(n):
        h = int(owner[j])
        if skeleton.parents[j] >= 0 and h in hub_set:
            new_owner[j] = branch_index[(h, int(start[j]))]
    joints = np.array(a_joints, dtype=np.int64)
    new_parents = np.array(a_parents, dtype=np.int64)
    heads, tails = np.array(a_heads), np.array(a_tails)
    key = np.array(a_key, dtype=np.int64)
    names, kinds = a_names, a_kinds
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
