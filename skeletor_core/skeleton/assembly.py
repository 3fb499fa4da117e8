"""Assembly (thesis 6.2.3): the joints and bones of every part as one skeleton forest.

Neighbouring parts share the joint at the centre of their common boundary
(:func:`.part_types.boundary_centre`); every bone's node chain was cut to
start and end at its joints, and a limb that leaves a junction of another
part gets a first joint of its own (:func:`articulate_limb_roots`).  The
root of each tree is the junction of its largest part (by area) that has
one, or else the centre-most articulation joint (least eccentricity along
the tree); a boundary joint between two 1-end parts is not chosen, so that
each 1-end part hangs below its boundary joint and can turn rigidly about
it, nor, where another junction is, one at a tip of its part (``state.tips``).
Joints are numbered breadth-first from the root, so parents come before
their children.  On the finished tree (rooted for the animator), a pivot
that repeats another's place and motion is dropped
(:func:`one_pivot_per_place`).
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ..geometry.polylines import arc_lengths, plane_normal, point_at_arc_length
from ..geometry.surface import depth
from ..params import SkeletonParams
from ..types import Mesh, Segmentation, Skeleton, SkinWeights
from .state import Bone, BuiltSkeleton, State


def articulate_limb_roots(mesh: Mesh, segmentation: Segmentation, state: State,
                          sp: SkeletonParams) -> None:
    """Give every limb its own first joint where it leaves a junction of another part.

    A bone of part ``q`` that starts at a joint where three or more bones meet
    and that belongs to another part (a thigh at the pelvis' junction, a neck
    at the chest's) would turn only with that joint: a posing tool and the
    exported glTF move a bone's vertices with the joint at its head, and a
    junction's bones turn together.  So the bone gets an articulation joint
    of its own (kind ``boundary``) where it crosses the plane of the boundary
    loop between the two parts (the least-squares plane of the loop), or,
    without a crossing in its first half, ``limb_root_radii`` local radii
    from the junction along it (at most a quarter of the bone); the short
    bone before it belongs to the junction's part.  From a junction placed
    where the strokes meet (``state.meeting_junctions``) it is at most
    ``meeting_limb_root_radii`` local radii along: the limb's stroke starts
    at the junction, wherever the segmentation's loop lies.  A joint that
    several parts' boundary joints became (a limb touching its neighbours at
    its root, :func:`.part_bones.limb_from_its_ends`) is no junction of
    another part: every bone there starts at its own part's boundary, where the
    user's strokes start, and the exported armature gives each chain leaving
    it a joint of its own (:mod:`.armature`).
    """
    degree = state.degrees()
    # where a limb's boundary joints were made one, the limbs there start at it
    hubs = {state.joint_of(j) for j in state.merged.values()}
    out = []
    for b in state.bones:
        ends = [j for j in (b.head, b.tail) if degree[j] >= 3 and state.joints[j].part != b.part
                and j not in hubs]
        if not ends:
            out.append(b)
            continue
        line = state.line(b)
        at_head = ends[0] == b.head
        if not at_head:
            line = line[::-1]
        jj = ends[0]
        parent = state.joints[jj].part
        k, point = _limb_root(mesh, segmentation, line, parent, b.part, sp,
                              jj in state.meeting_junctions)
        h = state.add_joint(point, "boundary", b.part)
        first = Bone(parent, jj, h, line[1:k].copy())
        rest = line[k:-1].copy()
        other = b.tail if at_head else b.head
        second = Bone(b.part, h, other, rest)
        if not at_head:
            second.nodes = rest[::-1].copy()
            second.head, second.tail = other, h
        out.extend([first, second])
    state.bones = out


def _limb_root(mesh: Mesh, segmentation: Segmentation, line: np.ndarray, parent: int,
               part: int, sp: SkeletonParams, at_meeting: bool = False) -> tuple:
    """Where a limb's own first joint goes on its bone ``line`` (from the junction):
    ``(k, point)``, the point lying between ``line[k - 1]`` and ``line[k]``."""
    arc = arc_lengths(line)
    total = float(arc[-1])
    r = float(depth(mesh, line[0]))
    s = min(sp.limb_root_radii * r, 0.25 * total)
    key = tuple(sorted((parent, part)))
    loops = [b for b in segmentation.boundaries
             if b.kind == "segment" and tuple(sorted(b.parts)) == key and len(b.loop) >= 3]
    if loops:
        b = min(loops, key=lambda b: float(np.linalg.norm(b.centre - line[0])))
        pts = mesh.vertices[b.loop]
        centre = pts.mean(axis=0)
        normal = plane_normal(pts)
        sd = (line - centre) @ normal
        cross = np.flatnonzero((sd[:-1] * sd[1:] <= 0) & (sd[:-1] != sd[1:]))
        for i in cross:
            x = arc[i] + (sd[i] / (sd[i] - sd[i + 1])) * (arc[i + 1] - arc[i])
            if 0.0 < x <= 0.5 * total:
                s = float(x)
                break
    if at_meeting:
        # the junction is where the user's strokes meet: the limb's stroke starts there,
        # so its bone does too (not farther, where the segmentation's loop happens to lie)
        s = min(s, sp.meeting_limb_root_radii * r)
    s = min(max(s, 1e-6 * total), total * (1 - 1e-6))
    k = int(np.searchsorted(arc, s, side="right"))
    k = min(max(k, 1), len(line) - 1)
    return k, point_at_arc_length(line, s)


def assemble(state: State) -> BuiltSkeleton:
    """The skeleton of ``state``: one tree per connected group of bones (with
    ``state.inner``, renumbered, as its ``inner``)."""
    joints = state.joints
    pos = [j.position for j in joints]
    kinds = [j.kind for j in joints]
    parts = [j.part for j in joints]
    edges = []  # (a, b, part)
    for b in state.bones:
        chain = [b.head]
        for q in b.nodes:
            pos.append(q)
            kinds.append("node")
            parts.append(b.part)
            chain.append(len(pos) - 1)
        chain.append(b.tail)
        for a, c in itertools.pairwise(chain):
            if a != c:
                edges.append((a, c, b.part))
    n = len(pos)
    if n == 0:
        return Skeleton(np.zeros((0, 3)), np.zeros(0, np.int64), (), np.zeros(0, np.int64), ())
    pos = np.array(pos)
    adj = [[] for _ in range(n)]
    for a, c, p in edges:
        adj[a].append((c, p))
        adj[c].append((a, p))
    used = np.array([len(a) > 0 for a in adj])
    # joints that ended up on no bone (degenerate parts) are dropped
    comp = -np.ones(n, dtype=np.int64)
    ncomp = 0
    for s in range(n):
        if comp[s] >= 0 or not used[s]:
            continue
        stack = [s]
        comp[s] = ncomp
        while stack:
            u = stack.pop()
            for v, _ in adj[u]:
                if comp[v] < 0:
                    comp[v] = ncomp
                    stack.append(v)
        ncomp += 1

    order, parent, seg_part = [], {}, {}
    for c in range(ncomp):
        members = np.flatnonzero(comp == c)
        root = _choose_root(members, kinds, parts, adj, pos, state)
        parent[root] = -1
        seg_part[root] = _root_part(root, kinds, parts, adj, state)
        queue = [root]
        seen = {root}
        head = 0
        while head < len(queue):
            u = queue[head]
            head += 1
            for v, p in adj[u]:
                if v not in seen:
                    seen.add(v)
                    parent[v] = u
                    seg_part[v] = p
                    queue.append(v)
        order.extend(queue)
    new_index = {old: k for k, old in enumerate(order)}
    positions = pos[order]
    parents = np.array([-1 if parent[o] < 0 else new_index[parent[o]] for o in order],
                       dtype=np.int64)
    kinds_out = []
    for o in order:
        k = kinds[o]
        deg = len(adj[o])
        if k == "node" and deg != 2:
            k = "end" if deg == 1 else "junction"
        kinds_out.append(k)
    parts_out = np.array([seg_part[o] for o in order], dtype=np.int64)
    sk = named_skeleton(positions, parents, kinds_out, parts_out)
    inner = tuple((new_index[j], line) for j, line in state.inner if j in new_index)
    bends = tuple(new_index[j] for j in state.bends if j in new_index)
    return BuiltSkeleton(sk.positions, sk.parents, sk.kinds, sk.parts, sk.names, inner, bends)


def one_pivot_per_place(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights | None,
                        radii: float):
    """The rig with every pivot that repeats another's place and motion dropped.

    Two pivots (boundary or junction joints) closer than ``radii`` local
    radii (the lesser depth of the two inside the mesh), the second a child
    of the first along a bone, turn the same limb about the same point when

    * the first has no other child: a limb's entry joint
      (:func:`articulate_limb_roots`, :func:`.rooting.promote_part_entries`)
      just above the junction of the part it enters; or
    * the first is the root and the second branches: each branch of the
      root turns on its own already (a drag turns one branch about the root,
      and the exported armature gives every branch of the root a joint of
      its own, :mod:`.armature`), so a split at the root's place just below
      it (a spine's first joints by the hips, with a wing off them) adds
      nothing.  A limb's one first joint by the root stays: it starts the
      limb's first bone and names it (a humanoid's upper leg).

    A posing tool shows the two as one handle, so they are one joint: the
    root, else the junction where one is a junction (it takes the parent's
    bone), else the parent, with the nodes between them dropped.  Any other
    pivot with two or more children keeps all of them, however close (in the
    exported rig a joint's bones turn together, so each limb leaving it needs
    its own joint); end joints (where a stroke ended) and inner joints (taps,
    bends) stay.  Run on the finished tree, whose root decides which joint is
    whose child; parents still come before their children.

    Returns
    -------
    skeleton : Skeleton
    weights : SkinWeights or None
        A dropped joint's weight goes to the joint it became.
    index_of : (J,) int64
        For each joint of the input, its index in the output.
    """
    n = skeleton.n_joints
    index_of = np.arange(n)
    if radii <= 0 or n == 0:
        return skeleton, weights, index_of
    parents = np.array(skeleton.parents)
    kinds = list(skeleton.kinds)
    parts = np.array(skeleton.parts)
    into = np.arange(n)  # the joint each joint becomes
    while True:
        merges = _repeated_pivots(mesh, skeleton.positions, parents, kinds, into, radii)
        if not merges:
            break
        for y, x, between in merges:
            if parents[y] >= 0 and kinds[x] == "junction" and kinds[y] != "junction":
                # the junction stays where its bones meet, on the parent's bone
                parents[x], parts[x] = parents[y], parts[y]
                into[[y, *between]] = x
            else:
                parents[parents == x] = y
                into[[x, *between]] = y
                if kinds[x] == "junction":
                    kinds[y] = "junction"
    into = _follow(into)
    keep = np.flatnonzero(into == np.arange(n))
    if len(keep) == n:
        return skeleton, weights, index_of
    rank = -np.ones(n, dtype=np.int64)
    rank[keep] = np.arange(len(keep))
    index_of = rank[into]
    out = Skeleton(skeleton.positions[keep],
                   np.where(parents[keep] >= 0, index_of[np.maximum(parents[keep], 0)], -1),
                   tuple(kinds[k] for k in keep), parts[keep],
                   tuple(skeleton.names[k] for k in keep) if skeleton.names else ())
    if weights is None:
        return out, None, index_of
    from .armature import merge_influences

    j4, w4 = merge_influences(index_of[weights.joints], weights.weights)
    return out, SkinWeights(j4, w4, index_of[weights.nearest]), index_of


_PIVOTS = ("boundary", "junction")


def _follow(into: np.ndarray) -> np.ndarray:
    """``into`` followed to its fixed points (a joint merged into one merged later)."""
    while True:
        nxt = into[into]
        if np.array_equal(nxt, into):
            return into
        into = nxt


def _repeated_pivots(mesh: Mesh, pos, parents, kinds, into, radii: float) -> list:
    """``(parent, child, nodes between)`` per pivot and child pivot closer than ``radii``
    local radii where the parent has no other child, or is the root and the child
    branches; no two share a joint but the root."""
    n = len(pos)
    alive = into == np.arange(n)
    children = [[] for _ in range(n)]
    for j in np.flatnonzero(alive):
        if parents[j] >= 0:
            children[parents[j]].append(int(j))
    out, used = [], set()
    for y in np.flatnonzero(alive):
        y = int(y)
        root = parents[y] < 0
        if kinds[y] not in _PIVOTS or y in used or not (root or len(children[y]) == 1):
            continue
        for c in children[y]:
            x, between = c, []
            while kinds[x] == "node" and len(children[x]) == 1:
                between.append(x)
                x = children[x][0]
            if kinds[x] not in _PIVOTS or x in used or (root and len(children[x]) < 2):
                continue
            gap = float(np.linalg.norm(pos[x] - pos[y]))
            if gap < radii * float(depth(mesh, pos[[x, y]]).min()):
                out.append((y, x, between))
                used.update((x, y))
    return out


def named_skeleton(positions, parents, kinds, parts) -> Skeleton:
    """A :class:`Skeleton` of these joints with their names (:func:`joint_names`).

    Every skeleton the stage hands on is made here, so a change of the names
    reaches the built skeleton and the edited one alike.
    """
    kinds = tuple(kinds)
    positions = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    parts = np.asarray(parts, dtype=np.int64)
    return Skeleton(positions, parents, kinds, parts,
                    joint_names(positions, parents, kinds, parts))


def _choose_root(members, kinds, parts, adj, pos, state) -> int:
    """Junction of the largest part, or the centre-most articulation joint.

    A junction by a part's free end, where its ends' bones ran side by side
    down it (``state.tips``, :func:`.part_bones.multiple_end_bones`), is the
    root only where every junction is one: the rig would hang from a wing's
    or a finger's tip.  Without a junction the root is an end or a boundary
    of a part where there is one: an inner joint (kind ``"joint"``) is where
    a limb bends, and a rig rooted there would hang the body from that
    limb's elbow.
    """
    junctions = [m for m in members if kinds[m] == "junction"]
    # a junction by a part's free end (the tip of a wing whose ends' bones run side by
    # side to it) would hang the rig from that tip
    junctions = [m for m in junctions if m not in state.tips] or junctions
    if junctions:
        return int(max(junctions, key=lambda m: (state.part_area.get(parts[m], 0.0), -m)))
    art = [int(m) for m in members if kinds[m] != "node"]
    if not art:
        return int(members[0])

    def both_one_end(m):
        ps = {p for _, p in adj[m]}
        return kinds[m] == "boundary" and len(ps) == 2 and all(
            state.part_kind.get(p, 0) <= 1 for p in ps)

    cand = [m for m in art if not both_one_end(m)] or art
    # an inner joint of a part (a tap, a bend, a waist: kind "joint") articulates a
    # limb; where a part's end or boundary can be the root, it is not one
    cand = [m for m in cand if kinds[m] != "joint"] or cand
    # eccentricity along the tree, by Euclidean segment lengths
    idx = {int(m): k for k, m in enumerate(members)}
    rows, cols, w = [], [], []
    for m in members:
        for v, _ in adj[m]:
            rows.append(idx[int(m)])
            cols.append(idx[int(v)])
            w.append(np.linalg.norm(pos[m] - pos[v]) + 1e-12)
    g = coo_matrix((w, (rows, cols)), shape=(len(members),) * 2).tocsr()
    d = dijkstra(g, directed=False, indices=[idx[m] for m in cand])
    ecc = d.max(axis=1)
    area = np.array([max(state.part_area.get(p, 0.0) for _, p in adj[m]) for m in cand])
    best = np.lexsort((-area, np.round(ecc / (ecc.max() + 1e-300), 9)))[0]
    return int(cand[best])


def _root_part(root, kinds, parts, adj, state) -> int:
    """The part a root belongs to: its own part, or for a boundary root the part
    that is not a 1-end part (the largest one on a tie)."""
    ps = sorted({p for _, p in adj[root]})
    if kinds[root] in ("junction", "node") or len(ps) <= 1:
        return int(parts[root]) if not ps or parts[root] in ps else int(ps[0])
    return int(max(ps, key=lambda p: (state.part_kind.get(p, 0) > 1,
                                      state.part_area.get(p, 0.0), -p)))


def joint_names(positions: np.ndarray, parents: np.ndarray, kinds: tuple,
                parts: np.ndarray) -> tuple:
    """Readable joint names: ``"<side>part<p>_<i>"``.

    ``p`` is the part of the segment ending at the joint and ``i`` counts the
    part's joints from the root outward.  ``<side>`` is ``"l_"``, ``"r_"`` or
    ``"c_"`` when the part has a mirror image across the skeleton's
    left-right plane (the plane through the root, normal to the axis along
    which the joints spread most symmetrically: the file's x axis for the
    usual characters facing +z), ``c_`` for parts on that plane, and empty
    when the skeleton is not symmetric; the side of x > root is ``l``, a
    character's left when it faces +z.
    """
    n = len(positions)
    if n == 0:
        return ()
    root = int(np.flatnonzero(parents < 0)[0])
    side = _part_sides(positions, parts, positions[root])
    counter = {}
    names = []
    for j in range(n):
        p = int(parts[j])
        i = counter.get(p, 0)
        counter[p] = i + 1
        names.append(f"{side.get(p, '')}part{p}_{i}")
    return tuple(names)


def _part_sides(positions, parts, origin) -> dict:
    """Left/right/centre per part by mirror matching across ``x = origin.x``."""
    ups = np.unique(parts)
    if len(ups) < 2:
        return {}
    cent = np.array([positions[parts == p].mean(axis=0) for p in ups])
    extent = np.ptp(positions, axis=0).max() + 1e-300
    x0 = origin[0]
    mirrored = cent.copy()
    mirrored[:, 0] = 2 * x0 - mirrored[:, 0]
    d = np.linalg.norm(mirrored[:, None] - cent[None], axis=2)
    tol = 0.05 * extent
    out = {}
    matched = 0
    for k, p in enumerate(ups):
        off = (cent[k, 0] - x0) / extent
        if abs(off) < 0.03:
            out[int(p)] = "c_"
            continue
        others = d[k].copy()
        others[k] = np.inf
        if others.min() < tol:
            out[int(p)] = "l_" if off > 0 else "r_"
            matched += 1
    if matched < 2:
        return {}
    return out
