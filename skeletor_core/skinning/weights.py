"""Skin mapping and blend weights (thesis 6.2.4, Eq. 6.2.2).

Step 1-2 of 6.2.4: every vertex is mapped to the nearest joint or node of its
own part (Euclidean distance, one k-d tree per part instead of the thesis'
O(m n) loop).  Then Eq. 6.2.2 blends the transforms of that node's
neighbours: a vertex follows the bone segments that meet at its node, with
weights that change smoothly along the bone.

A weight on joint ``j`` means "follows the segment ``parent(j) -> j``" (the
:class:`~skeletor_core.types.Pose` convention).  At a node ``n`` the
candidate segments are the ones incident to ``n``:

* one segment (a tip of a bone): weight 1 on it;
* two segments of the same bone (a node, a joint inside a chain): with ``s``
  the vertex's position along the bone, -1 at the middle of the segment
  before ``n`` and +1 at the middle of the segment after it, the segment
  after gets ``smoothstep((s + 1) / 2)`` and the one before the rest, so the
  weights are continuous from one node's cell to the next;
* three or more segments (a junction): each gets
  ``max(u_s, 0)^4`` (normalised), ``u_s`` the vertex's projection on the
  segment in half-lengths, so a vertex follows the branch it lies along.

Across a boundary between two parts the blend zone lies on the parent side:
the child part's vertices (the boundary loop included) follow only the child
part's own segments, and the parent part's vertices near the boundary joint
blend from the parent segment to the child's first segment, reaching the
child's weight exactly at the boundary.  So turning a 1-end part (a hand, the
head) about its boundary joint moves all its vertices rigidly, and the
weights still change smoothly across the boundary.

At most four influences per vertex; weights sum to 1.  Parts of components
without a skeleton (props, loose clothing with no reference bone on them) and
patches labelled with a part whose skeleton lives on another component are
skinned rigidly: weight 1 on the nearest joint of the nearest part.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..params import Params
from ..types import Mesh, Segmentation, Skeleton, SkinWeights

MAX_INFLUENCES = 4


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _validate(mesh, segmentation, skeleton):
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if not isinstance(segmentation, Segmentation):
        raise TypeError(f"segmentation must be a Segmentation, got {type(segmentation).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
    if len(segmentation.face_labels) != mesh.n_faces:
        raise ValueError(
            f"segmentation.face_labels must have shape ({mesh.n_faces},), "
            f"got {segmentation.face_labels.shape}")
    if skeleton.n_joints == 0:
        raise ValueError("skeleton must have at least one joint to skin to")


def segment_joint(skeleton: Skeleton, j: int, part: int) -> int:
    """The joint carrying the transform of ``part``'s segment at joint ``j``.

    The segment ending at ``j`` (weight on ``j``) when it belongs to ``part``,
    else the first segment of ``part`` leaving ``j`` (weight on that child).
    """
    if skeleton.parents[j] >= 0 and skeleton.parts[j] == part:
        return int(j)
    for c in skeleton.children[j]:
        if skeleton.parts[c] == part:
            return int(c)
    return int(j)


def part_nodes(skeleton: Skeleton) -> dict:
    """Joints and nodes of each part: the ends of the part's segments (and roots)."""
    out = {}
    for j in range(skeleton.n_joints):
        p = int(skeleton.parts[j])
        out.setdefault(p, set()).add(j)
        par = int(skeleton.parents[j])
        if par >= 0:
            out[p].add(par)
    return {p: np.array(sorted(s), dtype=np.int64) for p, s in out.items()}


def _vertex_parts(mesh: Mesh, labels: np.ndarray, skeleton: Skeleton, count: int) -> np.ndarray:
    """One part per vertex: of the parts of its faces, the one deepest in the tree.

    A vertex on a boundary loop belongs to the child part, so a child part's
    loop moves with it; the root's host part counts as the shallowest.
    """
    depth = np.zeros(skeleton.n_joints, dtype=np.int64)
    for j in range(skeleton.n_joints):
        p = skeleton.parents[j]
        depth[j] = depth[p] + 1 if p >= 0 else 0
    big = skeleton.n_joints + 2
    rank = np.full(count, -1, dtype=np.int64)
    for j in range(skeleton.n_joints):
        p = int(skeleton.parts[j])
        if p >= count:
            continue
        par = skeleton.parents[j]
        entry = 2 * depth[par] + 1 if par >= 0 else 0  # host of a root ranks lowest
        rank[p] = entry if rank[p] < 0 else min(rank[p], entry)
    rank = np.where(rank < 0, 2 * big, rank)
    key = rank[labels] * (count + 1) + labels
    vkey = np.full(mesh.n_vertices, -1, dtype=np.int64)
    np.maximum.at(vkey, mesh.faces.ravel(), np.repeat(key, 3))
    vp = np.where(vkey >= 0, vkey % (count + 1), -1)
    return vp


def _part_homes(mesh: Mesh, skeleton: Skeleton, vcomp: np.ndarray) -> dict:
    """Component of each part's skeleton: where the vertices nearest its joints are."""
    tree = cKDTree(mesh.vertices)
    _, near = tree.query(skeleton.positions)
    homes = {}
    for p in np.unique(skeleton.parts):
        own = np.flatnonzero(skeleton.parts == p)
        comps = vcomp[near[own]]
        comps = comps[comps >= 0]
        if len(comps):
            homes[int(p)] = int(np.argmax(np.bincount(comps)))
    return homes


def _stencils(skeleton: Skeleton, part: int, nodes: np.ndarray):
    """Per node of ``part``: its candidate segments and how to blend them.

    Returns arrays over the nodes: ``seg`` (K, 4) weight joints (-1 unused),
    ``dirs`` (K, 4, 3) unit directions from the node along each segment,
    ``half`` (K, 4) half segment lengths, ``n_same`` (K,) number of same-part
    segments (first slots), ``other`` (K,) slot of a child-part segment to blend
    toward on the parent side (-1 if none) and ``host_half`` (K,).
    """
    pos = skeleton.positions
    k = len(nodes)
    seg = -np.ones((k, MAX_INFLUENCES), dtype=np.int64)
    dirs = np.zeros((k, MAX_INFLUENCES, 3))
    half = np.ones((k, MAX_INFLUENCES))
    n_same = np.zeros(k, dtype=np.int64)
    other = -np.ones(k, dtype=np.int64)
    host_half = np.ones(k)
    for i, n in enumerate(nodes):
        same = []  # (weight joint, other end)
        par = int(skeleton.parents[n])
        if par >= 0 and skeleton.parts[n] == part:
            same.append((int(n), par))
        others = []
        for c in skeleton.children[n]:
            if skeleton.parts[c] == part:
                same.append((int(c), int(c)))
            else:
                others.append((int(c), int(c)))
        is_host = skeleton.parts[n] == part
        if not same:
            # a part that only touches this joint (should not happen): follow the joint
            same.append((int(n), int(n)))
        same = same[:MAX_INFLUENCES]
        slots = list(same)
        if is_host and others and len(slots) < MAX_INFLUENCES:
            # a boundary joint on the parent side: blend toward the child part
            slots.append(others[0])
            other[i] = len(slots) - 1
        n_same[i] = len(same)
        for s, (wj, end) in enumerate(slots):
            seg[i, s] = wj
            v = pos[end] - pos[n]
            ln = np.linalg.norm(v)
            dirs[i, s] = v / ln if ln > 0 else 0.0
            half[i, s] = max(0.5 * ln, 1e-12)
        host_half[i] = half[i, :len(same)].min()
    return seg, dirs, half, n_same, other, host_half


def _blend(x: np.ndarray, seg, dirs, half, n_same, other, host_half):
    """Weights (N, 4) for offsets ``x`` (N, 3) from their nodes, given stencil rows."""
    n = len(x)
    w = np.zeros((n, MAX_INFLUENCES))
    u = np.einsum("nd,nsd->ns", x, dirs) / half  # projection in half-lengths
    one = n_same == 1
    w[one, 0] = 1.0
    two = n_same == 2
    if two.any():
        d = dirs[two, 1] - dirs[two, 0]
        ln = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.divide(d, ln, out=np.zeros_like(d), where=ln > 0)
        xp = np.einsum("nd,nd->n", x[two], d)
        s = np.where(xp > 0, xp / half[two, 1], xp / half[two, 0])
        w1 = _smoothstep((s + 1.0) / 2.0)
        w[two, 1] = w1
        w[two, 0] = 1.0 - w1
    many = n_same >= 3
    if many.any():
        slot = np.arange(MAX_INFLUENCES)[None, :] < n_same[many, None]
        raw = np.where(slot, np.maximum(u[many], 0.0) ** 4 + 1e-6, 0.0)
        w[many] = raw / raw.sum(axis=1, keepdims=True)
    blend = other >= 0
    if blend.any():
        rows = np.flatnonzero(blend)
        sl = other[rows]
        t = np.maximum(0.0, -np.einsum("nd,nd->n", x[rows], dirs[rows, sl])) / host_half[rows]
        beta = 1.0 - _smoothstep(t)
        w[rows] *= (1.0 - beta)[:, None]
        w[rows, sl] = beta
    return w


def skin(mesh: Mesh, segmentation: Segmentation, skeleton: Skeleton,
         params: Params | None = None) -> SkinWeights:
    """Skin weights of every vertex (thesis 6.2.4, Eq. 6.2.2).

    Parameters
    ----------
    mesh : Mesh
    segmentation : Segmentation
    skeleton : Skeleton
        As built by :func:`skeletor_core.skeleton.extract_skeleton`.
    params : Params, optional
        ``params.skinning.max_influences`` (at most 4) caps the influences.

    Returns
    -------
    SkinWeights
        ``joints`` and ``weights`` (V, 4) sorted by weight, unused slots joint
        0 with weight 0; ``nearest`` the joint or node each vertex was mapped
        to (6.2.4 step 2).
    """
    params = params or Params()
    _validate(mesh, segmentation, skeleton)
    max_inf = int(params.skinning.max_influences)
    if not 1 <= max_inf <= MAX_INFLUENCES:
        raise ValueError(f"params.skinning.max_influences must be in 1..{MAX_INFLUENCES}, "
                         f"got {max_inf}")
    labels = segmentation.face_labels
    count = max(int(segmentation.count), int(skeleton.parts.max()) + 1)
    nv = mesh.n_vertices
    vcomp = np.full(nv, -1, dtype=np.int64)
    vcomp[mesh.faces.ravel()] = np.repeat(mesh.face_components, 3)
    vpart = _vertex_parts(mesh, labels, skeleton, count)
    homes = _part_homes(mesh, skeleton, vcomp)
    nodes_of = part_nodes(skeleton)

    joints = np.zeros((nv, MAX_INFLUENCES), dtype=np.int64)
    weights = np.zeros((nv, MAX_INFLUENCES))
    nearest = np.zeros(nv, dtype=np.int64)
    home_of_part = np.full(count + 1, -2, dtype=np.int64)
    for p, c in homes.items():
        if p < count:
            home_of_part[p] = c
    regular = (vpart >= 0) & (home_of_part[np.where(vpart >= 0, vpart, count)] == vcomp)
    regular &= np.isin(vpart, np.array(sorted(nodes_of), dtype=np.int64))

    pos = skeleton.positions
    for p, nodes in nodes_of.items():
        verts = np.flatnonzero(regular & (vpart == p))
        if len(verts) == 0:
            continue
        tree = cKDTree(pos[nodes])
        _, k = tree.query(mesh.vertices[verts])
        k = np.asarray(k, dtype=np.int64)
        seg, dirs, half, n_same, other, host_half = _stencils(skeleton, p, nodes)
        x = mesh.vertices[verts] - pos[nodes[k]]
        w = _blend(x, seg[k], dirs[k], half[k], n_same[k], other[k], host_half[k])
        joints[verts] = np.maximum(seg[k], 0)
        weights[verts] = np.where(seg[k] >= 0, w, 0.0)
        nearest[verts] = nodes[k]

    _rigid_leftovers(mesh, skeleton, vpart, vcomp, regular, joints, weights, nearest)
    return _finish(joints, weights, nearest, max_inf)


def _rigid_leftovers(mesh, skeleton, vpart, vcomp, regular, joints, weights, nearest):
    """Skin each group of non-regular vertices rigidly to the nearest joint of the nearest part.

    A group is a connected component (or the patch of one part label on a
    component whose skeleton is elsewhere); the nearest part is the regular
    part with the vertex closest to the group.
    """
    todo = np.flatnonzero(~regular)
    if len(todo) == 0:
        return
    reg = np.flatnonzero(regular)
    nodes_of = part_nodes(skeleton)
    if len(reg):
        tree = cKDTree(mesh.vertices[reg])
    groups = {}
    for v in todo:
        groups.setdefault((int(vcomp[v]), int(vpart[v])), []).append(v)
    for verts in groups.values():
        verts = np.asarray(verts, dtype=np.int64)
        if len(reg):
            d, k = tree.query(mesh.vertices[verts])
            i = int(np.argmin(d))
            anchor = reg[k[i]]
            part = int(vpart[anchor])
            point = mesh.vertices[anchor]
            cand = nodes_of.get(part, np.arange(skeleton.n_joints))
        else:
            point = mesh.vertices[verts].mean(axis=0)
            part = None
            cand = np.arange(skeleton.n_joints)
        j = int(cand[np.argmin(np.linalg.norm(skeleton.positions[cand] - point, axis=1))])
        wj = segment_joint(skeleton, j, part) if part is not None else j
        joints[verts] = 0
        weights[verts] = 0.0
        joints[verts, 0] = wj
        weights[verts, 0] = 1.0
        nearest[verts] = j


def _finish(joints, weights, nearest, max_inf) -> SkinWeights:
    """Merge duplicate joints, keep the largest ``max_inf``, renormalise, sort."""
    n = len(joints)
    # merge duplicates (a joint may appear in two slots)
    for a in range(MAX_INFLUENCES):
        for b in range(a + 1, MAX_INFLUENCES):
            same = (joints[:, a] == joints[:, b]) & (weights[:, b] > 0)
            weights[same, a] += weights[same, b]
            weights[same, b] = 0.0
    weights = np.where(weights > 1e-12, weights, 0.0)
    order = np.argsort(-weights, axis=1, kind="stable")
    weights = np.take_along_axis(weights, order, axis=1)
    joints = np.take_along_axis(joints, order, axis=1)
    weights[:, max_inf:] = 0.0
    total = weights.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    weights = np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)
    if empty.any():
        joints[empty] = 0
        joints[empty, 0] = nearest[empty]
        weights[empty] = 0.0
        weights[empty, 0] = 1.0
    joints = np.where(weights > 0, joints, 0)
    return SkinWeights(joints, weights, nearest)
