"""Skin mapping and blend weights (thesis 6.2.4, Eq. 6.2.2).

Step 1-2 of 6.2.4: every vertex is mapped to the nearest joint or node of its
own part (Euclidean distance, one k-d tree per part instead of the thesis'
O(m n) loop).  Then Eq. 6.2.2 blends the transforms of that node's
neighbours: a vertex follows the bone segments that meet at its node, with
weights that change smoothly along the bone.

A weight on joint ``j`` means "follows the segment ``parent(j) -> j``" (the
:class:`~skeletor_core.types.Pose` convention).  The thesis gives no formula
for the ``w_j``; the weights here are built in two layers.

Within a bone (Eq. 6.2.2's neighbours of the vertex's node), among the
node's segments of the vertex's own part:

* one segment (a tip of a bone): weight 1 on it;
* two segments of the same bone (a node): with ``s`` the vertex's position
  along the bone, -1 at the middle of the segment before the node and +1 at
  the middle of the one after it, the segment after gets
  ``smoothstep((s + 1) / 2)`` and the one before the rest, so the weights are
  continuous from one node's cell to the next (a bone can bend node by node,
  the snake-like control the thesis wants for tails);
* two segments of different bones (a joint inside a part): the side the
  vertex is on; the articulation blend below takes over;
* three or more segments (a junction): each gets ``max(u_s, 0)^4``
  (normalised), ``u_s`` the vertex's projection on the segment in
  half-lengths, so a vertex follows the branch it lies along.

Across articulations, over a zone of ``params.skinning.blend_radii`` local
radii:

* at a part boundary the zone lies on the parent side: the child part's
  vertices (the boundary loop included) follow only the child part's own
  segments, and the parent part's vertices blend toward the child's first
  segment by their geodesic distance over the parent part from the boundary
  loop, fully at the loop (where several loops of one part meet, the share
  is the strongest loop's falloff split among them by inverse distance).  The
  blend does not reach the vertices along a bone that ends inside the part
  (``params.skinning.branch_blends``): a short branch beside a sibling's loop
  at a junction bends with its own bone.  So
  turning a 1-end part (a hand, the head) about its boundary joint moves all
  its vertices rigidly, and the weights still change smoothly across the
  boundary;
* at a Douglas-Peucker joint inside a part the two bones share half and half
  at the joint, measured across the plane bisecting them there.

At most four influences per vertex; weights sum to 1.  Parts of components
without a skeleton (props, loose clothing with no reference bone on them) and
patches labelled with a part whose skeleton lives on another component are
skinned rigidly: weight 1 on the nearest joint of the nearest part.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy.spatial import cKDTree

from ..checks import check_mesh, check_segmentation, check_skeleton
from ..geometry.geodesics import geodesic_distance, part_mesh
from ..geometry.surface import depth, vertex_components, vertex_tree
from ..params import Params
from ..types import Mesh, Segmentation, Skeleton, SkinWeights

MAX_INFLUENCES = 4


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _validate(mesh, segmentation, skeleton):
    check_segmentation(segmentation, check_mesh(mesh))
    check_skeleton(skeleton)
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
    _, near = vertex_tree(mesh).query(skeleton.positions)
    homes = {}
    for p in np.unique(skeleton.parts):
        own = np.flatnonzero(skeleton.parts == p)
        comps = vcomp[near[own]]
        comps = comps[comps >= 0]
        if len(comps):
            homes[int(p)] = int(np.argmax(np.bincount(comps)))
    return homes


class _Chains:
    """The bones of a skeleton (chains between articulation joints) as arrays.

    Attributes
    ----------
    chain_of : (J,) int64
        Chain of the segment ``parent(j) -> j`` (-1 for roots).
    arc : (J,) float64
        Arc length of joint ``j`` along that chain, from its first joint.
    length : (C,) float64
    ends : (C, 2) int64
        First and last joint of each chain.
    inward : (C, 2, 3) float64
        Unit direction from each end into the chain (toward its neighbour node).
    """

    def __init__(self, skeleton: Skeleton):
        nj = skeleton.n_joints
        self.chain_of = -np.ones(nj, dtype=np.int64)
        self.arc = np.zeros(nj)
        chains = skeleton.bones()
        self.length = np.zeros(len(chains))
        self.ends = np.zeros((len(chains), 2), dtype=np.int64)
        self.inward = np.zeros((len(chains), 2, 3))
        pos = skeleton.positions
        for c, ch in enumerate(chains):
            seg = np.linalg.norm(np.diff(pos[ch], axis=0), axis=1)
            arc = np.concatenate([[0.0], np.cumsum(seg)])
            self.chain_of[ch[1:]] = c
            self.arc[ch[1:]] = arc[1:]
            self.length[c] = arc[-1]
            self.ends[c] = (ch[0], ch[-1])
            for side, (a, b) in enumerate(((ch[0], ch[1]), (ch[-1], ch[-2]))):
                d = pos[b] - pos[a]
                ln = np.linalg.norm(d)
                self.inward[c, side] = d / ln if ln > 0 else 0.0


def _end_blends(skeleton: Skeleton, chains: _Chains, part_of_chain: np.ndarray,
                radius: np.ndarray, blend_radii: float, tiny: float = 1e-12):
    """How each chain blends into the next bone of its own part at its two ends.

    At an articulation inside a part (a Douglas-Peucker joint) the two bones
    share the weight half and half at the joint and each keeps all of it
    ``zone`` away, measured across the plane that bisects the two bones'
    directions there (so the inner side of a sharp bend is measured right).
    Free ends, junctions (blended by the node stencil) and part boundaries
    (blended by :func:`_boundary_blends`) get factor 0.

    Returns
    -------
    factor : (C, 2) float64
        Weight that flows to the neighbour bone at distance 0 (0.5 or 0).
    target : (C, 2) int64
        The joint carrying the neighbour segment's transform.
    zone : (C, 2) float64
    normal : (C, 2, 3) float64
        Unit normal of the bisecting plane, pointing into the chain.
    """
    pos = skeleton.positions
    nc = len(chains.length)
    factor = np.zeros((nc, 2))
    target = np.zeros((nc, 2), dtype=np.int64)
    zone = np.ones((nc, 2))
    normal = chains.inward.copy()
    for c in range(nc):
        p = part_of_chain[c]
        for side, a in enumerate(chains.ends[c]):
            a = int(a)
            incident = []  # (weight joint, part, other end) of segments at a, not in chain c
            par = int(skeleton.parents[a])
            if par >= 0 and chains.chain_of[a] != c:
                incident.append((a, int(skeleton.parts[a]), par))
            for ch in skeleton.children[a]:
                if chains.chain_of[ch] != c:
                    incident.append((int(ch), int(skeleton.parts[ch]), int(ch)))
            if len(incident) != 1 or incident[0][1] != p:
                continue
            wj, _, other = incident[0]
            d_out = pos[other] - pos[a]
            ln = np.linalg.norm(d_out)
            n = chains.inward[c, side] - (d_out / ln if ln > 0 else 0.0)
            ln = np.linalg.norm(n)
            if ln > 0:
                normal[c, side] = n / ln
            factor[c, side] = 0.5
            target[c, side] = wj
            zone[c, side] = max(min(blend_radii * radius[a], 0.5 * chains.length[c]), tiny)
    return factor, target, zone, normal


def _boundary_blends(mesh: Mesh, segmentation: Segmentation, skeleton: Skeleton,
                     blend_radii: float) -> dict:
    """The blends of part boundaries, on the parent (host) side.

    For every joint between two parts, the segment boundary between them
    nearest to it: the host part's vertices blend toward the child part's first
    segment by their geodesic distance over the host part from the boundary
    loop, fully at the loop and not at all ``blend_radii`` loop radii away.

    Returns
    -------
    dict
        host part -> list of ``(loop, target joint, zone)``.
    """
    out = {}
    bounds = [b for b in segmentation.boundaries if b.kind == "segment"]
    if not bounds:
        return out
    pos = skeleton.positions
    for a in range(skeleton.n_joints):
        host = int(skeleton.parts[a])
        for c in skeleton.children[a]:
            q = int(skeleton.parts[c])
            if q == host:
                continue
            key = (min(host, q), max(host, q))
            cand = [b for b in bounds if tuple(sorted(b.parts)) == key]
            if not cand:
                continue
            b = min(cand, key=lambda b: np.linalg.norm(b.centre - pos[a]))
            zone = max(blend_radii * b.perimeter / (2 * np.pi), 1e-12 * mesh.scale)
            out.setdefault(host, []).append((b.loop, int(c), zone))
    return out


def _node_weights(skeleton: Skeleton, chains: _Chains, part: int, nodes: np.ndarray,
                  k: np.ndarray, x: np.ndarray, tiny: float = 1e-12):
    """Eq. 6.2.2 among the segments at each vertex's node, within its own bone.

    Parameters
    ----------
    nodes : (K,) int64
        The part's joints and nodes.
    k : (N,) int64
        Index into ``nodes`` of each vertex's nearest node.
    x : (N, 3) float64
        Vertex minus node position.

    Returns
    -------
    joints : (N, 4) int64
    weights : (N, 4) float64
    chain : (N,) int64
        The bone the vertex lies along (-1 at a junction: no end blend).
    """
    pos = skeleton.positions
    n = len(k)
    joints = np.zeros((n, MAX_INFLUENCES), dtype=np.int64)
    weights = np.zeros((n, MAX_INFLUENCES))
    chain = -np.ones(n, dtype=np.int64)
    # the segments of this part at each node: (weight joint, other end)
    segs = []
    for nd in nodes:
        nd = int(nd)
        lst = []
        par = int(skeleton.parents[nd])
        if par >= 0 and skeleton.parts[nd] == part:
            lst.append((nd, par))
        for c in skeleton.children[nd]:
            if skeleton.parts[c] == part:
                lst.append((int(c), int(c)))
        if not lst:
            lst.append((nd, nd))
        segs.append(lst)
    counts = np.array([len(lst) for lst in segs])
    cnt = counts[k]

    def seg_arrays(slot):
        wj = np.array([lst[min(slot, len(lst) - 1)][0] for lst in segs], dtype=np.int64)
        other = np.array([lst[min(slot, len(lst) - 1)][1] for lst in segs], dtype=np.int64)
        d = pos[other] - pos[nodes]
        ln = np.linalg.norm(d, axis=1)
        dn = np.divide(d, ln[:, None], out=np.zeros_like(d), where=ln[:, None] > 0)
        return wj, other, dn, np.maximum(0.5 * ln, tiny)

    # one segment: weight 1; the vertex lies along that segment's bone
    for ncount in (1, 2):
        rows = np.flatnonzero(cnt == ncount)
        if len(rows) == 0:
            continue
        w0, _, d0, h0 = (a[k[rows]] for a in seg_arrays(0))
        if ncount == 1:
            joints[rows, 0] = w0
            weights[rows, 0] = 1.0
            chain[rows] = chains.chain_of[w0]
            continue
        w1, _, d1, h1 = (a[k[rows]] for a in seg_arrays(1))
        d = d1 - d0
        ln = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.divide(d, ln, out=np.zeros_like(d), where=ln > 0)
        xp = np.einsum("nd,nd->n", x[rows], d)
        same_chain = chains.chain_of[w0] == chains.chain_of[w1]
        # inside a bone: smooth blend between the two segments (node cells meet at s = +-1)
        sv = np.where(xp > 0, xp / h1, xp / h0)
        wb = _smoothstep((sv + 1.0) / 2.0)
        # at an articulation between two bones: the side the vertex is on; the
        # end blend of its bone takes over across the joint
        wb = np.where(same_chain, wb, (xp > 0).astype(float))
        joints[rows, 0] = w0
        joints[rows, 1] = w1
        weights[rows, 0] = 1.0 - wb
        weights[rows, 1] = wb
        chain[rows] = chains.chain_of[np.where(xp > 0, w1, w0)]
    # a junction: each segment by its projection
    rows = np.flatnonzero(cnt >= 3)
    if len(rows):
        m = min(int(cnt[rows].max()), MAX_INFLUENCES)
        raw = np.zeros((len(rows), m))
        for slot in range(m):
            wj, _, dn, hh = (a[k[rows]] for a in seg_arrays(slot))
            u = np.einsum("nd,nd->n", x[rows], dn) / hh
            valid = slot < cnt[rows]
            raw[:, slot] = np.where(valid, np.maximum(u, 0.0) ** 4 + 1e-6, 0.0)
            joints[rows, slot] = np.where(valid, wj, 0)
        weights[rows, :m] = raw / raw.sum(axis=1, keepdims=True)
    return joints, weights, chain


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
        ``params.skinning.max_influences`` (at most 4) caps the influences;
        ``params.skinning.smoothing`` ``"heat"`` diffuses them across the
        seams between bones (:func:`skeletor_core.skinning.heat.bone_heat`).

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
    vcomp = vertex_components(mesh)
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
    chains = _Chains(skeleton)
    part_of_chain = np.array([int(skeleton.parts[ch[1]]) for ch in skeleton.bones()],
                             dtype=np.int64)
    # local radius at each joint: its distance to the surface
    radius = depth(mesh, pos)
    tiny = 1e-12 * mesh.scale  # a length floor in the mesh's own unit (any unit rigs alike)
    factor, target, zone, normal = _end_blends(skeleton, chains, part_of_chain, radius,
                                               params.skinning.blend_radii, tiny)
    boundary = _boundary_blends(mesh, segmentation, skeleton, params.skinning.blend_radii)
    inner = _inner_branches(skeleton, chains, radius, params.skinning.branch_blend_reach)
    for p, nodes in nodes_of.items():
        verts = np.flatnonzero(regular & (vpart == p))
        if len(verts) == 0:
            continue
        # the part's vertices gathered once, with np.take (faster than fancy indexing)
        xv = np.take(mesh.vertices, verts, axis=0)
        tree = cKDTree(pos[nodes])
        _, k = tree.query(xv)
        k = np.asarray(k, dtype=np.int64)
        x = xv - np.take(pos, nodes[k], axis=0)
        jn, wn, ch = _node_weights(skeleton, chains, p, nodes, k, x, tiny)
        betas, targets = [], []
        # articulations inside the part at the two ends of the vertex's bone
        ok = ch >= 0
        if len(chains.length) and ok.any():
            c = np.where(ok, ch, 0)
            rel = xv[:, None, :] - pos[chains.ends[c]]
            dist = np.maximum(np.einsum("nsd,nsd->ns", rel, normal[c]), 0.0)
            beta = factor[c] * (1.0 - _smoothstep(dist / zone[c]))
            beta = np.where(ok[:, None], beta, 0.0)
            betas += [beta[:, 0], beta[:, 1]]
            targets += [target[c, 0], target[c, 1]]
        # part boundaries where this part is the parent side
        if p in boundary:
            # the child parts' total share is the strongest boundary's falloff (1 on
            # any loop), split among the boundaries by inverse distance, so that it
            # is exactly 1 toward the child at each loop even where loops meet
            pm = _part_geodesics(mesh, segmentation, p)
            local = pm.local(verts)
            falloff, inv = [], []
            for loop, tj, zn in boundary[p]:
                d = pm.distance_from(loop)
                dv = np.where(local >= 0, d[np.maximum(local, 0)], np.inf)
                dv = np.where(np.isfinite(dv), dv, zn)
                f = 1.0 - _smoothstep(dv / zn)
                if params.skinning.branch_blends:
                    f = np.where(inner[ch], 0.0, f)
                falloff.append(f)
                inv.append(f / np.maximum(dv, 1e-12 * zn))
                targets.append(np.full(len(verts), tj, dtype=np.int64))
            falloff = np.stack(falloff, axis=1)
            inv = np.stack(inv, axis=1)
            share = falloff.max(axis=1, keepdims=True)
            split = np.divide(inv, inv.sum(axis=1, keepdims=True), out=np.zeros_like(inv),
                              where=inv.sum(axis=1, keepdims=True) > 0)
            betas += list((share * split).T)
        if betas:
            beta = np.stack(betas, axis=1)
            total = beta.sum(axis=1, keepdims=True)
            beta = np.where(total > 1.0, beta / np.maximum(total, 1e-300), beta)
            tj = np.stack(targets, axis=1)
        else:
            beta = np.zeros((len(verts), 0))
            tj = np.zeros((len(verts), 0), dtype=np.int64)
        keep = 1.0 - beta.sum(axis=1)
        all_j = np.hstack([jn, tj])
        all_w = np.hstack([wn * keep[:, None], beta])
        all_j, all_w = _merge_top(all_j, all_w)
        joints[verts] = all_j
        weights[verts] = all_w
        nearest[verts] = nodes[k]

    _rigid_leftovers(mesh, skeleton, vpart, vcomp, regular, joints, weights, nearest)
    out = _finish(joints, weights, nearest, max_inf)
    if params.skinning.smoothing == "heat":
        from .heat import bone_heat

        out = bone_heat(mesh, skeleton, out, params)
    return out


def _inner_branches(skeleton: Skeleton, chains: _Chains, radius, reach: float) -> np.ndarray:
    """(C + 1,) bool: the short bones that end inside their own part, and False for
    ``ch == -1``.

    A bone whose subtree never leaves its part and stays within ``reach`` local
    radii (``radius`` at the bone's first joint) of its first joint (a short
    branch that ends in the part beside a sibling leaving it, or the bones up to
    such an end) is a limb of its own: no boundary loop of the part blends its
    vertices toward the other parts.  A long one is the part's own body (a torso
    rooted at its junction, with a free end inside it), which the loop blends.
    """
    inner = np.zeros(len(chains.length) + 1, dtype=bool)
    pos = skeleton.positions
    for c, (a, e) in enumerate(chains.ends):
        part = skeleton.parts[e]
        sub = skeleton.subtree(int(e))
        if not np.all(skeleton.parts[sub] == part):
            continue
        far = float(np.linalg.norm(pos[sub] - pos[a], axis=1).max())
        inner[c] = far <= reach * float(radius[a])
    return inner


class _PartGeodesics:
    """A part's mesh and the geodesic distances from its boundary loops, kept with the
    segmentation: the skin of an edited skeleton (a joint edit) measures the same ones."""

    def __init__(self, mesh, faces, segmentation):
        self.pm = part_mesh(mesh, faces, owner=segmentation)  # the skeleton stage's too

    def local(self, vertices):
        return self.pm.local(vertices)

    def distance_from(self, loop) -> np.ndarray:
        # the part mesh keeps the distances it has answered (geodesic_distance)
        return geodesic_distance(self.pm, self.pm.local(loop))


_GEODESICS = weakref.WeakKeyDictionary()


def _part_geodesics(mesh, segmentation, p: int) -> _PartGeodesics:
    """The :class:`_PartGeodesics` of part ``p``, made once per mesh and segmentation."""
    per_mesh = _GEODESICS.setdefault(segmentation, {})
    key = (id(mesh), int(p))
    entry = per_mesh.get(key)
    if entry is None or entry[0]() is not mesh:
        entry = per_mesh[key] = (weakref.ref(mesh), _PartGeodesics(
            mesh, np.flatnonzero(segmentation.face_labels == p), segmentation))
    return entry[1]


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


def _merge_top(j: np.ndarray, w: np.ndarray):
    """Merge duplicate joints of each row of ``(N, M)`` arrays and keep the 4 largest."""
    m = j.shape[1]
    w = w.copy()
    for a in range(m):
        for b in range(a + 1, m):
            same = (j[:, a] == j[:, b]) & (w[:, b] > 0)
            w[same, a] += w[same, b]
            w[same, b] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
    return np.take_along_axis(j, order, axis=1), np.take_along_axis(w, order, axis=1)


def _finish(joints, weights, nearest, max_inf) -> SkinWeights:
    """Merge duplicate joints, keep the largest ``max_inf``, renormalise, sort."""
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
