"""One tree, rooted where an animator expects it, with a joint wherever a part begins.

The level-set skeleton (ch. 6) is a forest when the mesh has several pieces,
and its root is the junction of the largest part.  An exported rig needs one
root per skin, a biped's root at its hips, and an articulation joint at
every part boundary (the exported skin binds a bone's vertices to the joint
at its head, so a limb must start with a joint of its own).  These steps
change only the tree's bookkeeping, never the geometry:

* :func:`reroot` hangs the tree from another joint;
* :func:`join_roots` parents every other tree to the nearest joint of the
  main one;
* :func:`promote_part_entries` makes the node where a chain enters another
  part an articulation joint;
* :func:`promote_branch_starts` gives a chain between two junctions (a
  spine) a joint of its own near its start, so that bending it does not turn
  the first junction's other branches.

A skin weight on joint ``j`` means "follows the segment ``parent(j) -> j``"
(:class:`~skeletor_core.types.SkinWeights`).  Turning a segment around
re-keys it, so the weights move with it: every vertex follows the same
piece of bone before and after.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..types import Skeleton, SkinWeights

__all__ = ["reroot", "join_roots", "promote_part_entries", "promote_branch_starts",
           "restructure"]


def restructure(skeleton: Skeleton, weights: SkinWeights | None, parents: np.ndarray,
                key_map: np.ndarray | None = None, kinds=None, parts=None):
    """The skeleton with a new tree over the same joints, reordered parents first.

    Parameters
    ----------
    skeleton : Skeleton
    weights : SkinWeights or None
    parents : (J,) int64
        The new parent of each joint (old indices), ``-1`` for roots.
    key_map : (J,) int64, optional
        For each old joint, the old index of the joint that keys its segment
        in the new tree (a turned-around segment is keyed by its other end).
    kinds : sequence of str, optional
        New kinds (old order); the old ones by default.
    parts : (J,) int64, optional
        New segment parts (old order, keyed as in the new tree).

    Returns
    -------
    skeleton : Skeleton
    weights : SkinWeights or None
    order : (J,) int64
        ``order[k]`` is the old index of new joint ``k``.
    """
    n = skeleton.n_joints
    parents = np.asarray(parents, dtype=np.int64)
    children = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    order = []
    for r in np.flatnonzero(parents < 0):
        stack = [int(r)]
        while stack:
            u = stack.pop()
            order.append(u)
            stack.extend(reversed(children[u]))
    if len(order) != n:
        raise ValueError("parents must form a forest over every joint")
    order = np.asarray(order, dtype=np.int64)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    new_parents = np.where(parents[order] >= 0, rank[np.maximum(parents[order], 0)], -1)
    kinds = tuple(skeleton.kinds) if kinds is None else tuple(kinds)
    parts = skeleton.parts if parts is None else np.asarray(parts, dtype=np.int64)
    out = Skeleton(positions=skeleton.positions[order], parents=new_parents,
                   kinds=tuple(kinds[o] for o in order), parts=parts[order],
                   names=tuple(skeleton.names[o] for o in order))
    if weights is None:
        return out, None, order
    keys = np.arange(n) if key_map is None else np.asarray(key_map, dtype=np.int64)
    new_weights = SkinWeights(rank[keys[weights.joints]], weights.weights,
                              rank[weights.nearest])
    return out, new_weights, order


def reroot(skeleton: Skeleton, weights: SkinWeights | None, root: int):
    """Hang the tree containing ``root`` from ``root``; ``(skeleton, weights, order)``.

    The segments on the path from the old root to ``root`` turn around and are
    re-keyed by their other end, so each vertex still follows the same piece of
    bone.  ``root`` keeps its kind and takes the part of its old segment.
    """
    root = int(root)
    parents = skeleton.parents.copy()
    parts = skeleton.parts.copy()
    key_map = np.arange(skeleton.n_joints)
    path = [root]
    while parents[path[-1]] >= 0:
        path.append(int(parents[path[-1]]))
    # path: root, its parent, ..., old root; each (child c, parent p) turns into p under c
    for c, p in itertools.pairwise(path):
        key_map[c] = p
    new_parts = parts.copy()
    for c, p in itertools.pairwise(path):
        new_parts[p] = parts[c]
    new_parts[root] = parts[root]
    for c, p in itertools.pairwise(path):
        parents[p] = c
    parents[root] = -1
    return restructure(skeleton, weights, parents, key_map, parts=new_parts)


def join_roots(skeleton: Skeleton, weights: SkinWeights | None):
    """One tree: every other tree hangs from the main tree's joint nearest to it.

    The main tree carries the most skin weight (the most joints without
    weights).  Each other tree is re-rooted at its joint nearest to the main
    tree and parented to that nearest main-tree joint, so a prop follows the
    body part it sits on; where the two touch, the two joints become one.

    Returns
    -------
    skeleton : Skeleton
    weights : SkinWeights or None
    index_of : (J,) int64
        For each joint of the input, its index in the output (a joint merged
        into another: that one's).
    """
    index_of = np.arange(skeleton.n_joints)
    while len(skeleton.roots) > 1:
        tree = _tree_of(skeleton)
        if weights is not None:
            mass = np.bincount(tree[weights.joints].ravel(), weights=weights.weights.ravel(),
                               minlength=skeleton.n_joints)
        else:
            mass = np.zeros(skeleton.n_joints)
        mass = mass + 1e-9 * np.bincount(tree, minlength=skeleton.n_joints)
        main = int(np.argmax(mass))
        other = int(next(r for r in skeleton.roots if r != main))
        inside, outside = np.flatnonzero(tree == main), np.flatnonzero(tree == other)
        d = np.linalg.norm(skeleton.positions[outside][:, None] -
                           skeleton.positions[inside][None], axis=2)
        a, b = np.unravel_index(np.argmin(d), d.shape)
        skeleton, weights, order = reroot(skeleton, weights, int(outside[a]))
        rank = _rank(order, len(order))
        index_of = rank[index_of]
        joined, anchor = int(rank[outside[a]]), int(rank[inside[b]])
        parents = skeleton.parents.copy()
        parents[joined] = anchor
        extent = float(np.ptp(skeleton.positions, axis=0).max()) or 1.0
        if d[a, b] <= _COINCIDENT * extent:
            # the two trees touch at one point: one joint there, not a bone of no length
            skeleton, weights, rank = _merge_into(skeleton, weights, parents, joined, anchor)
            index_of = rank[index_of]
            continue
        skeleton, weights, order = restructure(skeleton, weights, parents)
        index_of = _rank(order, len(order))[index_of]
    return skeleton, weights, index_of


def _rank(order: np.ndarray, n: int) -> np.ndarray:
    """The inverse of a permutation ``order`` (new index -> old) of ``n`` joints."""
    rank = np.empty(n, dtype=np.int64)
    rank[np.asarray(order, dtype=np.int64)] = np.arange(len(order))
    return rank


#: Joints of two trees closer than this (a fraction of the skeleton's extent) are one.
_COINCIDENT = 1e-6


def _merge_into(skeleton: Skeleton, weights: SkinWeights | None, parents: np.ndarray,
                joint: int, into: int):
    """Drop ``joint`` (at the place of ``into``): its children hang from ``into``.

    Its own segment has no length; a weight on it goes to ``into``'s.  Returns
    ``(skeleton, weights, rank)``, ``rank[j]`` the new index of old joint ``j``
    (``joint``: that of ``into``).
    """
    parents = np.asarray(parents, dtype=np.int64).copy()
    parents[parents == joint] = into
    n = skeleton.n_joints
    children = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if p >= 0 and j != joint:
            children[p].append(j)
    order = []
    for r in np.flatnonzero(parents < 0):
        if r == joint:
            continue
        stack = [int(r)]
        while stack:
            u = stack.pop()
            order.append(u)
            stack.extend(reversed(children[u]))
    order = np.asarray(order, dtype=np.int64)
    rank = np.full(n, -1, dtype=np.int64)
    rank[order] = np.arange(len(order))
    rank[joint] = rank[into]
    out = Skeleton(skeleton.positions[order],
                   np.where(parents[order] >= 0, rank[np.maximum(parents[order], 0)], -1),
                   tuple(skeleton.kinds[k] for k in order), skeleton.parts[order],
                   tuple(skeleton.names[k] for k in order))
    if weights is None:
        return out, None, rank
    from .armature import merge_influences

    j4, w4 = merge_influences(rank[weights.joints], weights.weights)
    return out, SkinWeights(j4, w4, rank[weights.nearest]), rank


def _tree_of(skeleton: Skeleton) -> np.ndarray:
    """(J,) int64: the root of each joint's tree."""
    tree = np.empty(skeleton.n_joints, dtype=np.int64)
    for j in range(skeleton.n_joints):  # parents come first
        p = skeleton.parents[j]
        tree[j] = j if p < 0 else tree[p]
    return tree


def promote_part_entries(skeleton: Skeleton, segmentation=None) -> Skeleton:
    """Make an articulation joint of every node where a chain enters another part.

    ``parts[j]`` is the part of the segment ``parent(j) -> j``.  Where it
    changes from a node's incoming segment to its outgoing one, the node sits
    on the part boundary: it becomes a ``boundary`` joint.  Where a part
    begins right at an articulation joint that other parts meet too (a
    junction on the boundary), a node of the entering chain becomes the
    boundary joint, so the entering limb gets a joint of its own to turn
    about instead of being carried rigidly by the junction: the node nearest
    the centre of the two parts' boundary (``segmentation``), else the first.
    A boundary joint is the entering part's joint already, however many
    parts share it (the one a limb touching its neighbours at its root begins
    at, :func:`.part_bones.limb_from_its_ends`): the parts begin there.
    """
    kinds = list(skeleton.kinds)
    parts = skeleton.parts
    parents = skeleton.parents
    centres = {}
    for b in getattr(segmentation, "boundaries", ()) or ():
        if b.kind == "segment":
            centres.setdefault(tuple(sorted(b.parts)), []).append(b.centre)
    changed = False
    for j in range(skeleton.n_joints):
        p = int(parents[j])
        if p < 0 or parts[j] == parts[p]:
            continue
        if kinds[p] == "node":
            kinds[p] = "boundary"
            changed = True
        elif kinds[j] == "node" and kinds[p] != "boundary" and len(skeleton.children[p]) > 1:
            chain = [j]  # the entering chain's nodes, up to its next articulation
            while kinds[chain[-1]] == "node" and len(skeleton.children[chain[-1]]) == 1 and \
                    parts[skeleton.children[chain[-1]][0]] == parts[j]:
                chain.append(int(skeleton.children[chain[-1]][0]))
            nodes = [c for c in chain if kinds[c] == "node" and len(skeleton.children[c])]
            cut = centres.get(tuple(sorted((int(parts[p]), int(parts[j])))))
            pick = j
            if cut and nodes:
                d = np.min(np.linalg.norm(skeleton.positions[nodes][:, None] -
                                          np.asarray(cut)[None], axis=2), axis=1)
                pick = int(nodes[int(np.argmin(d))])
            kinds[pick] = "boundary"
            changed = True
    if not changed:
        return skeleton
    return Skeleton(skeleton.positions, parents, tuple(kinds), parts, skeleton.names)


def promote_branch_starts(skeleton: Skeleton, fraction: float) -> Skeleton:
    """A joint of its own on every chain between two junctions (a spine), near its start.

    In an exported rig a bone belongs to the joint at its head, and a drag
    turns a bone about its nearest articulation above it
    (``spec/pose-format.md``).  A chain from a junction to the next junction
    (the spine from the hips to the chest) would belong to the first
    junction, and bending it would turn the junction's other branches (the
    legs) too: its node nearest ``fraction`` of the way gets kind ``joint``.
    A limb has its own first joint already where it leaves its parent part
    (:func:`promote_part_entries`).
    """
    kinds = list(skeleton.kinds)
    children = skeleton.children
    pos = skeleton.positions
    changed = False
    for j in range(skeleton.n_joints):
        if kinds[j] == "node" or len(children[j]) < 2:
            continue
        for c in children[j]:
            chain = [int(c)]
            while kinds[chain[-1]] == "node" and len(children[chain[-1]]) == 1:
                chain.append(int(children[chain[-1]][0]))
            end = chain[-1]
            nodes = chain[:-1] if kinds[end] != "node" else []
            if not nodes or len(children[end]) < 2:
                continue  # a limb, or no node to turn
            steps = np.linalg.norm(np.diff(pos[[j] + chain], axis=0), axis=1)
            along = np.cumsum(steps)[:-1]
            pick = nodes[int(np.argmin(np.abs(along - fraction * steps.sum())))]
            kinds[pick] = "joint"
            changed = True
    if not changed:
        return skeleton
    return Skeleton(skeleton.positions, skeleton.parents, tuple(kinds), skeleton.parts,
                    skeleton.names)
