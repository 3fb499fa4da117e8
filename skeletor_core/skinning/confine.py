"""Keep each joint's influence in front of it: turning a joint moves nothing far behind it.

The thesis' articulation blend (6.2.4, :mod:`skeletor_core.skinning.weights`)
lets a parent part's vertices follow the child part's first segment over a
zone measured from the boundary loop, and a boundary loop is often oblique (a
hip's loop runs from the crotch to high on the flank).  In an animator's rig
a bone's vertices belong to the joint at its head, so every vertex with
weight on a joint's bones, or on the bones below it, moves when that joint
turns; with the zone measured from the loop, vertices well behind the joint
(the flank above a hip joint) turn with the leg.

This step, this project's own, moves the weight that a vertex lying more
than ``skinning.confine_radii`` local radii behind a joint gives to the bones
at and below that joint onto the bone that leads into the joint, fading in
between: the flank above a hip follows the pelvis, even where the thigh's
part reaches up to it.  A vertex nearest to a bone farther down (below the
joint's own bone) belongs there wherever it lies: an arm hangs below the
spine's joint.  Behind is along the
joint's own bone (toward its one articulation child; at a junction, whose
branches go every way, along the bone into it).  The root has no bone into
it: each of its branches is held back behind it along the branch's first
bone, onto the root's own frame (``skinning.confine_root``), so a hand rooted
at its wrist stays still when the forearm turns.  The exported rig keeps the
root's own frame still too, whichever branch turns: its root joint owns no
segment, each branch of the root has a joint of its own
(:func:`~skeletor_core.skeleton.armature.build_armature`).  The local radius
is the joint's distance to the surface.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.surface import vertex_tree
from ..params import Params
from ..skeleton.armature import merge_influences
from ..types import Mesh, Skeleton, SkinWeights

__all__ = ["confine_to_joints"]


def confine_to_joints(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                      params: Params | None = None) -> SkinWeights:
    """The weights with no influence of a joint's bones beyond its reach behind it.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
        Articulation joints are the joints whose kind is not ``node``.
    weights : SkinWeights
        One row per mesh vertex; a weight on ``j`` follows the segment
        ``parent(j) -> j``.
    params : Params, optional
        ``params.skinning.confine_radii``: the reach behind a joint in local
        radii (0 turns the step off).

    Returns
    -------
    SkinWeights
        Rows still sum to 1, with at most four influences.
    """
    params = params or Params()
    reach = float(params.skinning.confine_radii)
    root_branches = bool(params.skinning.confine_root)
    n = skeleton.n_joints
    if reach <= 0 or n < 2 or mesh.n_vertices == 0:
        return weights
    joints = np.array(weights.joints)
    w = np.array(weights.weights)
    x = mesh.vertices
    radius = vertex_tree(mesh).query(skeleton.positions)[0]  # the mesh's own, cached
    # the joint or node nearest each vertex (the nodes lie a level band apart along the bones)
    closest = cKDTree(skeleton.positions).query(x)[1]
    kinds = skeleton.kinds
    parents = skeleton.parents
    # up[j]: nearest articulation ancestor; below: the subtree of each joint, as a mask row
    up = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        p = int(parents[j])
        if p >= 0:
            up[j] = p if kinds[p] != "node" or parents[p] < 0 else up[p]
    downs = {}
    for j in range(n):
        if up[j] >= 0 and kinds[j] != "node":
            downs.setdefault(int(up[j]), []).append(j)
    children = skeleton.children

    def own_bone(a: int) -> list:
        """``a`` and the nodes of the bones that start at it (up to the next joints)."""
        out, stack = [a], [int(c) for c in children[a]]
        while stack:
            c = stack.pop()
            if kinds[c] == "node":
                out.append(c)
                stack.extend(int(k) for k in children[c])
        return out
    def hold_back(a: int, axis: np.ndarray, turning: np.ndarray, deeper: np.ndarray,
                  home: int, r: float) -> None:
        """Fade the weight on ``turning`` of the vertices more than ``r`` behind ``a`` (along
        ``axis``) onto ``home``, except for the vertices nearest to a ``deeper`` joint or
        node."""
        length = float(np.linalg.norm(axis))
        if length <= 0 or r <= 0:
            return
        in_sub = turning[joints] & (w > 0)
        # any influence in the subtree, by columns: a reduction along the short axis of
        # (V, 4) is several times slower
        rows = ~deeper[closest]
        rows &= np.logical_or.reduce([in_sub[:, c] for c in range(in_sub.shape[1])])
        rows = np.flatnonzero(rows)
        if len(rows) == 0:
            return
        s = (x[rows] - skeleton.positions[a]) @ (axis / length)
        keep = np.clip((s + reach * r) / (reach * r), 0.0, 1.0)
        moving = keep < 1.0
        if not moving.any():
            return
        rows, keep = rows[moving], keep[moving]
        sub = in_sub[rows]
        moved = np.where(sub, w[rows] * (1.0 - keep)[:, None], 0.0)
        w[rows] -= moved
        # of five influences the four largest stay (the rows are renormalised at the end)
        merged_j, merged_w = merge_influences(
            np.concatenate([joints[rows], np.full((len(rows), 1), home, dtype=np.int64)],
                           axis=1),
            np.concatenate([w[rows], moved.sum(axis=1, keepdims=True)], axis=1))
        joints[rows], w[rows] = merged_j[:, :4], merged_w[:, :4]

    # a skeleton of several trees is re-rooted on export, so its roots are left out
    root_branches &= len(skeleton.roots) == 1
    for a in range(n - 1, -1, -1):  # the deepest first: moved weight climbs to the ancestors
        h = int(up[a])
        if kinds[a] == "node":
            continue
        if h < 0:
            if parents[a] < 0 and root_branches:
                # a root has no bone into it: each branch is held back behind the root
                # along where the branch goes (its chain a local radius out, past a stub
                # bone, which may point anywhere), onto the root's own frame; the local
                # radius is the larger of the root's and the branch's first joint's (a
                # root on the surface has none)
                for c in children[a]:
                    first = int(c)
                    while kinds[first] == "node" and len(children[first]) == 1:
                        first = int(children[first][0])
                    r = max(float(radius[a]), float(radius[first]))
                    out = int(c)
                    while (np.linalg.norm(skeleton.positions[out] - skeleton.positions[a]) < r
                           and len(children[out]) == 1):
                        out = int(children[out][0])
                    branch = np.zeros(n, dtype=bool)
                    branch[skeleton.subtree(int(c))] = True
                    deeper = np.zeros(n, dtype=bool)
                    if kinds[first] != "node":
                        deeper[skeleton.subtree(first)] = True
                    hold_back(a, skeleton.positions[out] - skeleton.positions[a], branch,
                              deeper, a, r)
            continue
        # along the joint's own bone (to its one articulation child), else the bone into it
        ahead = downs.get(a, [])
        tip = skeleton.positions[ahead[0]] if len(ahead) == 1 else None
        axis = (tip - skeleton.positions[a] if tip is not None
                else skeleton.positions[a] - skeleton.positions[h])
        below = np.zeros(n, dtype=bool)
        below[skeleton.subtree(a)] = True
        below_keys = below.copy()
        below_keys[a] = False        # the segment into ``a`` does not turn with it
        # a vertex nearest to a bone farther down belongs there wherever it lies (an arm
        # hangs below the spine's joint); the rest is held back behind ``a``, onto the
        # segment into ``a``
        deeper = below.copy()
        deeper[own_bone(a)] = False
        hold_back(a, axis, below_keys, deeper, a, float(radius[a]))
    total = w.sum(axis=1, keepdims=True)
    w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
    j4, w4 = merge_influences(joints, w)
    return SkinWeights(j4, w4, weights.nearest)
