"""Skeleton extraction (thesis 6.2.2-6.2.3): bones per part, junctions, smoothing, assembly.

The steps, per connected mesh component that holds a reference bone:

1. **Part types** (6.2.2).  The ends of a part are its segment boundaries
   (shared with another part) and its open-end boundaries (holes of the mesh)
   whose perimeter is at least ``params.skeleton.open_boundary_min_perimeter``
   of the mesh scale; smaller holes (eyes, Figure 6-3) are ignored.  A part
   with one end is a *1-end* part, two ends *2-end*, more *multiple-end*.
   Parts are linked through their segment boundaries; where two parts touch
   through several loops, or the parts of a component form a cycle, only the
   boundaries of a spanning tree of the parts count, the loops that sit best
   where the two reference bones meet (:func:`_select_boundaries`), so the
   skeleton is a tree (the other loops stay ordinary surface).
2. **Bones by level-set diagrams** (6.2.2, Figure 6-4).  The geodesic distance
   over the part from a boundary loop (multi-source Dijkstra on the part's
   edge graph) is cut into level bands, as many as the part's length divided
   by ``band_width`` times its mean radius (so the count follows the part's
   size); each band's connected pieces become nodes at their centroids, and
   the bone is the chain of nodes from the boundary's centre outward along the
   Reeb graph of the bands (:mod:`.levelsets`).

   The far end of a part is where its reference bone points: the thesis'
   bone structure is the reference bone's (6.2.2), so the bone follows the
   branch of the diagram the drawn bone goes to (the snout, not an ear) and
   stops where the drawn bone stops; when the drawn bone's end lies well
   inside the part, the end joint is put there.

   * 1-end part: from its boundary to its far end, where an ``end`` joint is
     placed.  The level sets of one loop reach the far cap obliquely when
     the part bends, so the bone's last half comes from a second diagram,
     the distance from the tip (found by following the body's direction out
     of the mesh), each half from the diagram whose source is near.
   * 2-end part: from one boundary centre to the other, the first half from
     the first loop's diagram and the second from the other's.
   * multiple-end part: a bone from every end toward the part's far side; the
     junction joint is the point with the least summed distance to all these
     bones and the part's reference bone (a Weiszfeld iteration over the
     closest points on them), moved onto the reference bone (the bone the
     user drew through a chest or a pelvis is where the limbs attach), and
     each bone is cut at its point nearest the junction and connected to it.
     Ends that sit far apart along the drawn bone (the legs and the arms of
     a torso stroked from pelvis to neck) get a junction per group, linked
     along the drawn bone (:func:`_attachment_groups`).  When every boundary
     sits at one end of the drawn bone, its other end is a free end with a
     bone of its own from the junction (:func:`_free_end`).
   * a part without any end (a whole component stroked once): the bone runs
     between the part's two tips (a double geodesic sweep, refined along the
     body's direction), cut where the drawn bone's ends are, both ``end``
     joints.
   * a part too small for a diagram: a bone from its boundary to where its
     stroke ends.
3. **Smoothing** (6.2.3) of every bone with the 4.2.3 operator of the
   sketch stage (tips fixed), constrained so that no node leaves the mesh: a
   node that the smoothing moved outside goes back toward its position before
   smoothing until it is inside and stays there while the others continue.
   Centroids that lie outside to begin with (the band of a bent, concave
   part) are first moved inside; nodes crowded next to a joint are thinned
   out before and between two smoothing passes.
4. **Douglas-Peucker split** (4.3 as used in 6.2.3) of the bones of 1-end
   and 2-end parts: where a bone bends by more than ``dp_split_angle_deg`` a
   node becomes a joint (the ankle of Figure 4-8), unless a piece would be
   shorter than ``dp_min_piece_radii`` local radii or the bone folds back on
   itself.  Such a joint splits the part's bone in two exactly as a segment
   boundary would, so its kind is ``boundary`` (the report format has no
   other kind for an articulation between two bones of one chain).
5. **Assembly** (6.2.3).  Neighbouring parts share the joint at the centre of
   their common boundary (where their bone crosses it, :func:`boundary_centre`).
   The root of each tree is the junction of its largest part (by area) that
   has one, or else the centre-most articulation joint (least eccentricity
   along the tree); a boundary joint between two
   1-end parts is not chosen, so that each 1-end part hangs below its
   boundary joint and can turn rigidly about it.  Joints are numbered
   breadth-first from the root, so parents come before their children.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree
from scipy.sparse import coo_matrix

from ..params import Params
from ..types import Mesh, Segmentation, Skeleton
from ..sketch.smoothing import smooth_polyline
from ..sketch.topology import douglas_peucker_split
from .geometry import first_hit, move_inside, points_inside, polyline_closest
from .levelsets import LevelSets, PartMesh, geodesic_distance, level_sets, part_mesh


# --------------------------------------------------------------------------- containers


@dataclass
class _Joint:
    position: np.ndarray
    kind: str
    part: int


@dataclass
class _Bone:
    part: int
    head: int  # joint index
    tail: int  # joint index
    nodes: np.ndarray  # (m, 3) interior points, head to tail order


@dataclass
class _State:
    joints: list = field(default_factory=list)
    bones: list = field(default_factory=list)
    part_kind: dict = field(default_factory=dict)  # part -> number of ends
    part_area: dict = field(default_factory=dict)

    def add_joint(self, position, kind, part) -> int:
        self.joints.append(_Joint(np.asarray(position, dtype=np.float64), kind, int(part)))
        return len(self.joints) - 1


# --------------------------------------------------------------------------- validation


def _validate(mesh, segmentation, reference_bones):
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if not isinstance(segmentation, Segmentation):
        raise TypeError(f"segmentation must be a Segmentation, got {type(segmentation).__name__}")
    if len(segmentation.face_labels) != mesh.n_faces:
        raise ValueError(
            f"segmentation.face_labels must have shape ({mesh.n_faces},) (one label per face), "
            f"got {segmentation.face_labels.shape}")
    if len(reference_bones) != segmentation.count:
        raise ValueError(
            f"reference_bones must hold one bone per part ({segmentation.count}), "
            f"got {len(reference_bones)}")
    for i, b in enumerate(segmentation.boundaries):
        if len(b.loop) and (b.loop.min() < 0 or b.loop.max() >= mesh.n_vertices):
            raise ValueError(f"segmentation.boundaries[{i}].loop indexes vertices outside "
                             f"0..{mesh.n_vertices - 1}")


def part_homes(mesh: Mesh, segmentation: Segmentation, reference_bones) -> np.ndarray:
    """The connected component each part's skeleton lives on.

    A part lives on the component that holds most of its reference bone's
    seed triangles (4.2.1: the triangles its strokes' rays hit), or, for a
    bone without seeds, most of its faces.  Faces of the part on other
    components (a whole seedless component joined to the nearest bone by the
    segmentation) get no bone of their own.

    Returns
    -------
    (count,) int64
        Component per part, -1 for a part without faces.
    """
    comp = mesh.face_components
    labels = segmentation.face_labels
    homes = np.full(segmentation.count, -1, dtype=np.int64)
    nc = mesh.n_components
    for p in range(segmentation.count):
        seeds = np.asarray(reference_bones[p].seed_faces, dtype=np.int64)
        seeds = seeds[(seeds >= 0) & (seeds < mesh.n_faces)]
        seeds = seeds[labels[seeds] == p] if len(seeds) else seeds
        if len(seeds):
            homes[p] = int(np.argmax(np.bincount(comp[seeds], minlength=nc)))
        else:
            own = comp[labels == p]
            if len(own):
                homes[p] = int(np.argmax(np.bincount(own, minlength=nc)))
    return homes


# --------------------------------------------------------------------------- main entry


def extract_skeleton(mesh: Mesh, segmentation: Segmentation, reference_bones,
                     params: Params | None = None) -> Skeleton:
    """Build the skeleton of a segmented mesh (thesis ch. 6).

    Parameters
    ----------
    mesh : Mesh
    segmentation : Segmentation
        One part per reference bone, with its boundary loops.
    reference_bones : sequence of ReferenceBone
        ``reference_bones[i]`` grew part ``i``; their seed triangles tell which
        connected component a part's bone lives on.
    params : Params, optional

    Returns
    -------
    Skeleton
        A forest with one tree per connected component that holds a reference
        bone; kinds ``junction``, ``boundary``, ``end`` and ``node``; names
        ``"<side>part<p>_<i>"`` (see :func:`joint_names`).
    """
    params = params or Params()
    _validate(mesh, segmentation, reference_bones)
    sp = params.skeleton
    scale = mesh.scale
    labels = segmentation.face_labels
    comp = mesh.face_components
    vcomp = _vertex_components(mesh)
    homes = part_homes(mesh, segmentation, reference_bones)
    state = _State()

    for c in np.unique(homes[homes >= 0]):
        parts_here = [int(p) for p in np.flatnonzero(homes == c)]
        ends = _select_boundaries(segmentation, parts_here, vcomp, int(c),
                                  sp.open_boundary_min_perimeter * scale, reference_bones)
        boundary_joint = {}
        for bi in sorted({bi for p in parts_here for bi in ends[p]}):
            b = segmentation.boundaries[bi]
            if b.kind == "segment":
                centre = boundary_centre(mesh, b, [reference_bones[q].points for q in b.parts])
                boundary_joint[bi] = state.add_joint(centre, "boundary", b.parts[0])
            else:
                boundary_joint[bi] = state.add_joint(b.centre, "end", b.parts[0])
        for p in parts_here:
            faces = np.flatnonzero((labels == p) & (comp == c))
            if len(faces) == 0:
                continue
            pm = part_mesh(mesh, faces)
            state.part_area[p] = pm.area
            state.part_kind[p] = len(ends[p])
            _part_bones(mesh, pm, p, [segmentation.boundaries[bi] for bi in ends[p]],
                        [boundary_joint[bi] for bi in ends[p]], reference_bones[p], state, sp)

    _fix_tips_inside(mesh, state)
    # smoothing draws nodes together at sharp turns: thin them out and smooth again
    for _ in range(2):
        _drop_crowded_nodes(state)
        _smooth_bones(mesh, state, params)
    _drop_crowded_nodes(state)
    _split_bones(mesh, state, params)
    return _assemble(mesh, state)


def _drop_crowded_nodes(state: _State, fraction: float = 0.4) -> None:
    """Drop bone nodes closer than ``fraction`` of the bone's median spacing to the
    previous point (or to the tail): where a chain was cut at a junction or at the
    end of its stroke, a node can sit right next to a joint, and the kink there is
    too short for the smoothing's distance test to straighten."""
    for b in state.bones:
        if len(b.nodes) == 0:
            continue
        line = np.vstack([state.joints[b.head].position[None], b.nodes,
                          state.joints[b.tail].position[None]])
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        limit = fraction * float(np.median(seg))
        keep = []
        last = line[0]
        for q in b.nodes:
            if np.linalg.norm(q - last) >= limit:
                keep.append(q)
                last = q
        while keep and np.linalg.norm(keep[-1] - line[-1]) < limit:
            keep.pop()
        b.nodes = np.array(keep).reshape(-1, 3)


# --------------------------------------------------------------------------- part types


def _vertex_components(mesh: Mesh) -> np.ndarray:
    vc = np.full(mesh.n_vertices, -1, dtype=np.int64)
    vc[mesh.faces.ravel()] = np.repeat(mesh.face_components, 3)
    return vc


def _select_boundaries(segmentation: Segmentation, parts_here: list, vcomp: np.ndarray,
                       c: int, min_open: float, reference_bones) -> dict:
    """The ends of each part of component ``c``: boundary indices per part.

    Open-end loops shorter than ``min_open`` are dropped.  Parts touch in more
    places than their bones connect (two fingers side by side, an arm along
    the chest, a second small loop where a region wrapped round): a segment
    loop counts as a connection when it sits where the two reference bones
    meet, an end of one at the other (Figure 4-9a's adjacent bones: end to
    end, or end to side for a T).  Its score is
    ``min(d_end(p) + d_line(q), d_line(p) + d_end(q))`` for the loop's centre,
    and the loops of a minimum-score spanning tree of the parts are used, so
    the skeleton is a tree connecting every part.
    """
    from .geometry import polyline_distances

    here = set(parts_here)
    ends = {p: [] for p in parts_here}
    best = {}  # (p, q) -> (score, index)
    for i, b in enumerate(segmentation.boundaries):
        if len(b.loop) == 0 or vcomp[b.loop[0]] != c:
            continue
        if b.kind == "open":
            p = b.parts[0]
            if p in here and b.perimeter >= min_open:
                ends[p].append(i)
            continue
        p, q = b.parts
        if p in here and q in here and p != q:
            key = (min(p, q), max(p, q))
            score = _contact_score(b.centre, reference_bones[key[0]].points,
                                   reference_bones[key[1]].points, polyline_distances)
            if key not in best or score < best[key][0]:
                best[key] = (score, i)
    if best:
        keys = sorted(best)
        idx = {p: k for k, p in enumerate(parts_here)}
        rows = [idx[a] for a, _ in keys]
        cols = [idx[b] for _, b in keys]
        sc = np.array([best[k][0] for k in keys])
        w = sc / max(float(sc.max()), 1e-300) + 1e-6  # > 0: a zero reads as no edge
        g = coo_matrix((w, (rows, cols)), shape=(len(parts_here),) * 2).tocsr()
        t = minimum_spanning_tree(g).tocoo()
        chosen = {(min(parts_here[a], parts_here[b]), max(parts_here[a], parts_here[b]))
                  for a, b in zip(t.row, t.col)}
        for k in keys:
            if k in chosen:
                i = best[k][1]
                ends[k[0]].append(i)
                ends[k[1]].append(i)
    for p in ends:
        ends[p].sort()
    return ends


def _contact_score(centre, bone_p, bone_q, polyline_distances) -> float:
    """How well a boundary centre sits where two bones meet (0: at an end of both)."""
    centre = np.asarray(centre, dtype=np.float64)[None]

    def d_end(bone):
        return float(min(np.linalg.norm(bone[0] - centre), np.linalg.norm(bone[-1] - centre)))

    def d_line(bone):
        return float(polyline_distances(np.asarray(bone, dtype=np.float64), centre)[0])

    return min(d_end(bone_p) + d_line(bone_q), d_line(bone_p) + d_end(bone_q))


def boundary_centre(mesh: Mesh, boundary, bones) -> np.ndarray:
    """The centre of a segment boundary: where the parts' bone crosses it.

    The centre of a cross-section is where the limb's axis passes through
    it.  The centroid of the boundary loop is that point only when the loop
    is a planar ring; on the oblique, jagged loops of coarse meshes it falls
    off the axis.  The reference bones run along the axis (between the first
    two surface layers, 4.2.1), so the joint is put where one of the two
    parts' reference bones crosses the loop's least-squares plane, the
    crossing nearest the loop's centroid; the centroid itself when no bone
    crosses within a loop radius of it.  When both parts' reference bones
    end within a loop radius of that point, the user drew two bones meeting
    there (Figure 4-9a's adjacent bones) and the joint is the middle of their
    two ends: the segmentation decides which parts meet and roughly where,
    the strokes where exactly.

    Parameters
    ----------
    mesh : Mesh
    boundary : Boundary
        A segment boundary.
    bones : sequence of (N, 3) float64
        The reference bones of its two parts.

    Returns
    -------
    (3,) float64
    """
    centre = np.asarray(boundary.centre, dtype=np.float64)
    pts = mesh.vertices[boundary.loop]
    if len(pts) < 3:
        return centre
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    normal = vt[2]
    radius = boundary.perimeter / (2 * np.pi)
    best, best_d = None, radius
    for bone in bones:
        bone = np.asarray(bone, dtype=np.float64)
        sd = (bone - centre) @ normal
        cross = np.flatnonzero((sd[:-1] * sd[1:] <= 0) & (sd[:-1] != sd[1:]))
        for i in cross:
            x = bone[i] + (sd[i] / (sd[i] - sd[i + 1])) * (bone[i + 1] - bone[i])
            d = float(np.linalg.norm(x - centre))
            if d < best_d:
                best, best_d = x, d
    point = centre if best is None else best
    # where both parts' strokes end within a loop radius of it, the user drew the
    # two bones meeting there (adjacent bones, Figure 4-9a): the joint is the
    # middle of the two bone ends
    ends = []
    for bone in bones:
        bone = np.asarray(bone, dtype=np.float64)
        e = np.array([bone[0], bone[-1]])
        d = np.linalg.norm(e - point, axis=1)
        if d.min() > radius:
            return point
        ends.append(e[int(np.argmin(d))])
    if len(ends) == 2:
        return 0.5 * (ends[0] + ends[1])
    return point


# --------------------------------------------------------------------------- bones of a part


def _band_count(length: float, area: float, part: PartMesh, sp) -> int:
    """Bands of a level-set diagram: the part's length over ``band_width`` radii.

    The mean radius of a tube-like part is its area over ``2 pi`` times its
    length.  Bands are never thinner than 1.5 mean edge lengths, so that every
    band has vertices to form its pieces from.
    """
    if not np.isfinite(length) or length <= 0:
        return 1
    radius = area / (2 * np.pi * length)
    g = part.graph
    mean_edge = float(g.data.mean()) if g.nnz else length
    width = max(sp.band_width * radius, 1.5 * mean_edge)
    return int(np.clip(np.ceil(length / width), 2, sp.max_bands))


def _source_piece(ls: LevelSets, local_sources: np.ndarray) -> int:
    vp = ls.vertex_piece[local_sources[local_sources >= 0]]
    vp = vp[vp >= 0]
    if len(vp) == 0:
        return int(np.argmin(ls.band))
    return int(np.argmax(np.bincount(vp)))


def _farthest_piece(ls: LevelSets, source: int) -> int:
    reach = np.isfinite(ls.reachable(source))
    cand = np.flatnonzero(reach)
    top = cand[ls.band[cand] == ls.band[cand].max()]
    return int(top[np.argmax(ls.weight[top])])


def _chain(ls: LevelSets, source: int, target: int) -> np.ndarray:
    return ls.centroid[ls.path(source, target)]


def _part_bones(mesh, pm: PartMesh, p: int, boundaries: list, joints: list, ref_bone,
                state: _State, sp) -> None:
    """Append the bones of part ``p`` (and its end / junction joints) to ``state``."""
    n_ends = len(boundaries)
    area = pm.area
    if n_ends == 0:
        # a whole component: a double sweep finds a first extremity; the chain
        # from it gives both ends' directions, and the field between the two
        # tips found along them is symmetric, so the bone runs tip to tip
        start = pm.local(_nearest_vertex(mesh, pm, ref_bone.points[-1]))
        d0 = geodesic_distance(pm, [int(start)])
        a = int(np.argmax(np.where(np.isfinite(d0), d0, -1)))
        da = geodesic_distance(pm, [a])
        chain, length = _lsd_chain(pm, da, [a], area, sp)
        if len(chain) < 2:
            return
        radius = area / (2 * np.pi * max(length, 1e-300))
        far = int(np.argmax(np.where(np.isfinite(da), da, -1)))
        # twice: the first chain is distorted near the off-axis extremity
        for _ in range(2):
            ta = _tip_vertex(mesh, pm, chain[::-1], radius, fallback=a)
            tb = _tip_vertex(mesh, pm, chain, radius, fallback=far)
            new = _two_source_chain(pm, ta, tb, area, sp)
            if new is None or len(new) < 2:
                break
            chain = new
        # both ends where the reference bone ends (the extent the user drew)
        ref = np.asarray(ref_bone.points, dtype=np.float64)
        if np.linalg.norm(chain[0] - ref[0]) > np.linalg.norm(chain[0] - ref[-1]):
            ref = ref[::-1]
        chain = _cut_at(_cut_at(chain, ref[-1])[::-1], ref[0])[::-1]
        if len(chain) < 2:
            return
        if _inside_part(mesh, pm, ref[0], chain[0]):
            chain = np.vstack([ref[0][None], chain])
        if _inside_part(mesh, pm, ref[-1], chain[-1]):
            chain = np.vstack([chain, ref[-1][None]])
        h = state.add_joint(chain[0], "end", p)
        t = state.add_joint(chain[-1], "end", p)
        state.bones.append(_Bone(p, h, t, chain[1:-1]))
        return

    loops = [pm.local(b.loop) for b in boundaries]
    if n_ends == 1:
        _one_end_bone(mesh, pm, p, loops[0], joints[0], boundaries[0].centre, ref_bone, area,
                      state, sp)
        return

    free = _free_end(mesh, boundaries, ref_bone)
    if n_ends == 2 and free is None:
        chain = _two_source_chain(pm, loops[0], loops[1], area, sp)
        if chain is None:
            # the two ends are not connected inside the part: one bone each
            for loop, j, b in zip(loops, joints, boundaries):
                _one_end_bone(mesh, pm, p, loop, j, b.centre, ref_bone, area, state, sp)
            return
        state.bones.append(_Bone(p, joints[0], joints[1], chain))
        return

    # multiple-end part: a bone from every end, a junction joint where they meet
    polylines = []
    free_chain = None
    far_from_free = -1.0
    for loop, b in zip(loops, boundaries):
        d = geodesic_distance(pm, loop)
        fin = np.isfinite(d)
        length = float(d[fin].max()) if fin.any() else 0.0
        ls = level_sets(pm, d, _band_count(length, area, pm, sp))
        src = _source_piece(ls, loop)
        chain = _chain(ls, src, _farthest_piece(ls, src))
        polylines.append(np.vstack([b.centre[None], chain]))
        if free is not None:
            # the free end's bone follows the diagram of the end farthest from it
            dist = float(np.linalg.norm(b.centre - free))
            if dist > far_from_free:
                far_from_free = dist
                free_chain = _chain(ls, src, _leaf_toward(ls, src, free))
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    groups = _attachment_groups(polylines, ref, area)
    junctions = []  # (joint index, position, arc position on the reference bone)
    for members in groups:
        if len(groups) == 1:
            # the least-distance point of the part's bones and the one the user drew
            # for it, taken on the drawn bone: the user's bone through a
            # multiple-end part (a chest, a pelvis) is where its limbs attach
            jpos = _junction_position(mesh, [polylines[k] for k in members], ref)
        else:
            # each end's bone crosses the whole part, so the bones of one group meet
            # the others' far from the group: its junction is the drawn bone's point
            # facing the group's ends
            arc = float(np.mean([_arc_position(ref, polylines[k][0]) for k in members]))
            jpos = _point_at_arc(ref, arc)
            if not points_inside(mesh, jpos[None])[0]:
                jpos = _junction_position(mesh, [polylines[k] for k in members], ref)
        jj = state.add_joint(jpos, "junction", p)
        junctions.append((jj, jpos, _arc_position(ref, jpos)))
        for k in members:
            state.bones.append(_Bone(p, joints[k], jj, _trim_at(polylines[k], jpos)))
    # junctions along the part's bone are linked by it, in order
    junctions.sort(key=lambda x: x[2])
    for (ja, pa, sa), (jb, pb, sb) in zip(junctions[:-1], junctions[1:]):
        state.bones.append(_Bone(p, ja, jb, _ref_between(ref, sa, sb)))
    if free_chain is not None and len(free_chain) >= 1:
        # from the junction nearest the free end along the diagram to where the
        # part's stroke ends
        jj, jpos, _ = min(junctions, key=lambda x: np.linalg.norm(x[1] - free))
        _, seg, t, _ = polyline_closest(free_chain, jpos) if len(free_chain) > 1 else (
            None, 0, 0.0, None)
        tail = free_chain[seg + 1:] if len(free_chain) > 1 else free_chain
        tail = _cut_at(np.vstack([jpos[None], tail]), free)[1:]
        if len(tail):
            end = tail[-1]
            if _inside_part(mesh, pm, free, end):
                end = free
                tail = np.vstack([tail, free[None]])
            t_end = state.add_joint(end, "end", p)
            state.bones.append(_Bone(p, jj, t_end, tail[:-1]))


def _arc_position(line: np.ndarray, point) -> float:
    """Arc length along a polyline of its point nearest ``point``."""
    _, seg, t, _ = polyline_closest(line, np.asarray(point, dtype=np.float64))
    lengths = np.linalg.norm(np.diff(line, axis=0), axis=1)
    return float(lengths[:seg].sum() + t * lengths[seg]) if len(lengths) else 0.0


def _point_at_arc(line: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` along a polyline (clamped to its ends)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    s = float(np.clip(s, 0.0, arc[-1]))
    return np.array([np.interp(s, arc, line[:, k]) for k in range(line.shape[1])])


def _ref_between(ref: np.ndarray, sa: float, sb: float) -> np.ndarray:
    """The reference bone's points strictly between arc positions ``sa < sb``."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))])
    sel = (arc > sa) & (arc < sb)
    return ref[sel].copy()


def _attachment_groups(polylines: list, ref: np.ndarray, area: float) -> list:
    """Group the ends of a multiple-end part by where they sit along its drawn bone.

    Each end (its boundary centre, the first point of its bone) faces the
    part's reference bone somewhere along it.  Ends whose places lie close
    together share one junction; groups farther apart than a quarter of the
    bone and two part radii get a junction each, linked along the bone: a
    torso stroked from the pelvis to the neck gets a junction where the legs
    attach and another where the arms do.  A group of a single end joins its
    nearest group (a junction joins three or more bones).
    """
    n = len(polylines)
    length = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum())
    if n < 2 or length <= 0:
        return [list(range(n))]
    pos = np.array([_arc_position(ref, pl[0]) for pl in polylines])
    radius = area / (2 * np.pi * length)
    gap = max(0.25 * length, 2.0 * radius)
    order = np.argsort(pos)
    groups = [[int(order[0])]]
    for a, b in zip(order[:-1], order[1:]):
        if pos[b] - pos[a] > gap:
            groups.append([int(b)])
        else:
            groups[-1].append(int(b))
    # single ends join the nearest group
    changed = True
    while changed and len(groups) > 1:
        changed = False
        for gi, g in enumerate(groups):
            if len(g) == 1:
                centre = pos[g[0]]
                others = [(abs(np.mean(pos[h]) - centre), hi) for hi, h in enumerate(groups)
                          if hi != gi]
                target = min(others)[1]
                groups[target] = groups[target] + g
                groups.pop(gi)
                changed = True
                break
    return groups


def _junction_position(mesh: Mesh, polylines: list, ref: np.ndarray) -> np.ndarray:
    """The least-distance point of the bones and the reference bone, on the reference bone.

    Inside the mesh: a point that falls outside a concave part is replaced by
    the nearest bone point inside.
    """
    junction = _junction_point(polylines + [ref])
    junction = polyline_closest(ref, junction)[0]
    if points_inside(mesh, junction[None])[0]:
        return junction
    allpts = np.vstack([pl[1:] for pl in polylines if len(pl) > 1] + [ref])
    ins = points_inside(mesh, allpts)
    if ins.any():
        cand = allpts[ins]
        return cand[np.argmin(np.linalg.norm(cand - junction, axis=1))]
    return junction


def _trim_at(pl: np.ndarray, jpos: np.ndarray) -> np.ndarray:
    """The interior nodes of an end's bone up to its point nearest the junction."""
    _, seg, t, _ = polyline_closest(pl, jpos)
    keep = pl[1:seg + 1]  # the head is the boundary joint
    if t > 0.5 and seg + 1 < len(pl):
        keep = pl[1:seg + 2]
    spacing = np.linalg.norm(np.diff(pl, axis=0), axis=1).mean() if len(pl) > 1 else 0.0
    return keep[np.linalg.norm(keep - jpos, axis=1) > 0.5 * spacing]


def _free_end(mesh: Mesh, boundaries: list, ref_bone):
    """The end of the part's reference bone that no boundary of the part covers, or None.

    A part whose boundaries all lie at one end of its bone (a leg touching the
    pelvis and the other leg at the hip, a head touching the chest and a
    front leg) still has a free far end: when every boundary centre faces the
    same half of the reference bone, the bone's other end is free, provided it
    lies farther than a third of the bone's length, and two local radii (its
    distance to the surface), from every boundary centre.
    """
    from .geometry import _vertex_tree

    ref = np.asarray(ref_bone.points, dtype=np.float64)
    length = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum())
    if not boundaries or length <= 0:
        return None
    centres = np.array([b.centre for b in boundaries])
    # where the boundaries sit along the bone: all in one half leaves the other end free
    pos = np.array([_arc_position(ref, c) for c in centres])
    if pos.max() < 0.5 * length:
        best = ref[-1]
    elif pos.min() > 0.5 * length:
        best = ref[0]
    else:
        return None
    best_d = float(np.linalg.norm(centres - best, axis=1).min())
    depth, _ = _vertex_tree(mesh).query(best)
    if best_d > max(length / 3.0, 2.0 * depth):
        return best
    return None


def _lsd_chain(pm: PartMesh, d: np.ndarray, sources, area: float, sp):
    """Chain of band centroids of the distance field ``d`` from its sources to its far end."""
    fin = np.isfinite(d)
    length = float(d[fin].max()) if fin.any() else 0.0
    ls = level_sets(pm, d, _band_count(length, area, pm, sp))
    src = _source_piece(ls, np.asarray(sources, dtype=np.int64))
    return _chain(ls, src, _farthest_piece(ls, src)), length


def _two_source_chain(pm: PartMesh, src_a, src_b, area: float, sp):
    """Band centroids from source set A to source set B, half from each side.

    The level sets of the geodesic distance from a loop (or a tip) are closed
    cross-sections near it and follow bends well, but they reach the far end
    obliquely.  So the bone takes the nodes of the distance from A over the
    half of the way nearer A and those of the distance from B over the other
    half: every node is the centroid of a cross-section whose source is near.
    Returns None when A and B are not connected inside the part.
    """
    src_a = np.asarray(src_a, dtype=np.int64)
    src_b = np.asarray(src_b, dtype=np.int64)
    src_a, src_b = src_a[src_a >= 0], src_b[src_b >= 0]
    if len(src_a) == 0 or len(src_b) == 0:
        return None
    da = geodesic_distance(pm, src_a)
    length = float(np.median(da[src_b]))
    if not np.isfinite(length) or length <= 0:
        return None
    db = geodesic_distance(pm, src_b)
    n = _band_count(length, area, pm, sp)
    halves = []
    for d, other, s_from, s_to in ((da, db, src_a, src_b), (db, da, src_b, src_a)):
        fin = np.isfinite(d)
        top = float(d[fin].max())
        width = length / n
        ls = level_sets(pm, d, max(int(np.ceil(top / width)), 1), fmax=top)
        path = np.array(ls.path(_source_piece(ls, s_from), _source_piece(ls, s_to)))
        # a piece belongs to this half when its vertices are nearer this side on average
        vp = ls.vertex_piece
        ok = (vp >= 0) & np.isfinite(other) & fin
        cnt = np.bincount(vp[ok], minlength=ls.n_pieces)
        mine = np.bincount(vp[ok], weights=d[ok], minlength=ls.n_pieces)
        theirs = np.bincount(vp[ok], weights=other[ok], minlength=ls.n_pieces)
        near = mine[path] <= theirs[path]
        near &= cnt[path] > 0
        halves.append(ls.centroid[path[near]])
    return np.vstack([halves[0], halves[1][::-1]])


def _tip_vertex(mesh: Mesh, pm: PartMesh, chain: np.ndarray, radius: float,
                fallback: int) -> np.ndarray:
    """The part vertices around the point where the bone's end direction leaves the surface.

    The geodesic level sets of a loop (or a point) reach a part's far cap
    obliquely when the part bends or the source is off its axis, so the
    farthest vertex, and the nodes near it, are off the axis.  The tip is
    found instead by following the body's direction (between the nodes two
    and four radii before the end, at most 30% and 60% of the bone) out of
    the mesh with a ray from inside.
    """
    if len(chain) < 2:
        return np.array([fallback])
    seg = np.linalg.norm(np.diff(chain, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1]
    if total <= 0:
        return np.array([fallback])
    # the direction of the body just before the cap (whose nodes are off the axis)
    k1 = _node_at(arc, total - min(2.0 * radius, 0.3 * total))
    k2 = _node_at(arc, total - min(4.0 * radius, 0.6 * total))
    k1 = min(max(k1, 1), len(chain) - 1)
    k2 = min(k2, k1 - 1)
    origin = chain[k1]
    u = chain[k1] - chain[k2]
    nu = np.linalg.norm(u)
    if nu <= 0:
        return np.array([fallback])
    u = u / nu
    hit = first_hit(mesh, origin, u)
    if hit is None:
        return np.array([fallback])
    # a small patch around the exit point, not one vertex: its distance field is
    # symmetric about the axis whatever vertex happens to lie nearest the hit
    d = np.linalg.norm(pm.positions - hit, axis=1)
    patch = np.flatnonzero(d <= max(0.5 * radius, d.min()))
    return patch


def _node_at(arc: np.ndarray, s: float) -> int:
    return int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(arc) - 1))


def _one_end_bone(mesh, pm, p, loop, joint, centre, ref_bone, area, state, sp):
    """Bone of a 1-end part: from its boundary loop to its far end, ending in an end joint.

    The far end is the branch of the level-set diagram the part's reference
    bone points to (the leaf piece nearest the bone's far end: the snout, not
    an ear), and the bone stops where the reference bone stops, the point of
    the chain nearest the bone's far end: the extent of the bone the user
    drew (a stroke that overshoots the mesh ends at its tip).  When the
    reference bone's end lies inside the mesh on this part, the end joint is
    put there, where the user's stroke ended.
    """
    d = geodesic_distance(pm, loop)
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    far_ref = ref[0] if (np.linalg.norm(ref[0] - centre) > np.linalg.norm(ref[-1] - centre)) \
        else ref[-1]
    if not np.isfinite(d).any() or len(pm.faces) < 8:
        _stub_bone(mesh, pm, p, joint, far_ref, state)
        return
    fin = np.isfinite(d)
    length = float(d[fin].max())
    ls = level_sets(pm, d, _band_count(length, area, pm, sp))
    src = _source_piece(ls, loop)
    leaf = _leaf_toward(ls, src, far_ref)
    chain = _chain(ls, src, leaf)
    radius = area / (2 * np.pi * max(length, 1e-300))
    tip = _tip_vertex(mesh, pm, chain, radius,
                      fallback=int(np.argmax(np.where(fin, d, -1))))
    chain2 = _two_source_chain(pm, loop, tip, area, sp)
    if chain2 is not None and len(chain2) >= 2:
        chain = chain2
    chain = _cut_at(np.vstack([centre[None], chain]), far_ref)[1:]
    if len(chain) == 0:
        _stub_bone(mesh, pm, p, joint, far_ref, state)
        return
    end = chain[-1]
    if _inside_part(mesh, pm, far_ref, end):
        # the stroke's end lies inside this part: the user put the end joint there
        end = far_ref
        chain = np.vstack([chain, end[None]])
    t = state.add_joint(end, "end", p)
    state.bones.append(_Bone(p, joint, t, chain[:-1]))


def _inside_part(mesh: Mesh, pm: PartMesh, point, axis_point) -> bool:
    """Whether a point lies well inside the mesh, nearer this part's surface than any other's.

    "Well inside": at least 30% as deep as ``axis_point`` (a bone node
    nearby), so a stroke end on the surface does not make a joint there.
    """
    from .geometry import _vertex_tree

    point = np.asarray(point, dtype=np.float64)
    tree = _vertex_tree(mesh)
    depth, v = tree.query(point)
    axis_depth, _ = tree.query(np.asarray(axis_point, dtype=np.float64))
    if pm.local([int(v)])[0] < 0 or depth < 0.3 * axis_depth:
        return False
    return bool(points_inside(mesh, point[None])[0])


def _stub_bone(mesh: Mesh, pm: PartMesh, p: int, joint: int, far_ref, state: _State) -> None:
    """A part too small for a level-set diagram still gets its bone: from its
    boundary joint to where its stroke ends (or the part's centroid, inside)."""
    end = np.asarray(far_ref, dtype=np.float64)
    if not points_inside(mesh, end[None])[0]:
        centroid = (pm.positions.mean(axis=0))[None]
        end = move_inside(mesh, centroid, toward=state.joints[joint].position[None])[0]
    if np.linalg.norm(end - state.joints[joint].position) <= 1e-12 * mesh.scale:
        return
    t = state.add_joint(end, "end", p)
    state.bones.append(_Bone(p, joint, t, np.zeros((0, 3))))


def _leaf_toward(ls: LevelSets, source: int, point) -> int:
    """The leaf piece (no neighbour in a higher band) nearest ``point``, reachable from source."""
    reach = np.isfinite(ls.reachable(source))
    g = ls.graph.tocoo()
    higher = np.zeros(ls.n_pieces, dtype=bool)
    up = ls.band[g.col] > ls.band[g.row]
    higher[g.row[up]] = True
    cand = np.flatnonzero(reach & ~higher)
    if len(cand) == 0:
        return _farthest_piece(ls, source)
    d = np.linalg.norm(ls.centroid[cand] - np.asarray(point, float), axis=1)
    return int(cand[np.argmin(d)])


def _cut_at(chain: np.ndarray, point) -> np.ndarray:
    """The chain from its start up to its point nearest ``point`` (that point last)."""
    if len(chain) < 2:
        return chain
    c, seg, t, _ = polyline_closest(chain, np.asarray(point, dtype=np.float64))
    if seg == len(chain) - 2 and t >= 1.0:
        return chain
    head = chain[:seg + 1]
    if np.linalg.norm(c - head[-1]) > 1e-9 * (np.ptp(chain, axis=0).max() + 1e-300):
        head = np.vstack([head, c[None]])
    return head


def _nearest_vertex(mesh: Mesh, pm: PartMesh, point) -> int:
    d = np.linalg.norm(pm.positions - np.asarray(point, float), axis=1)
    return int(pm.vertices[int(np.argmin(d))])


def _junction_point(polylines: list, iterations: int = 50) -> np.ndarray:
    """The point with the least summed distance to all polylines (Weiszfeld iteration).

    Starts from the polyline point with the least summed distance and moves
    to the distance-weighted mean of the closest points on the polylines.
    """
    from .geometry import polyline_distances

    pts = np.vstack(polylines)
    total = sum(polyline_distances(pl, pts) for pl in polylines)
    x = pts[int(np.argmin(total))].copy()
    scale = np.ptp(pts, axis=0).max() + 1e-300
    for _ in range(iterations):
        closest = []
        dist = []
        for pl in polylines:
            c, _, _, d = polyline_closest(pl, x)
            closest.append(c)
            dist.append(max(d, 1e-9 * scale))
        w = 1.0 / np.array(dist)
        nx = (np.array(closest) * w[:, None]).sum(axis=0) / w.sum()
        if np.linalg.norm(nx - x) < 1e-9 * scale:
            x = nx
            break
        x = nx
    return x


# --------------------------------------------------------------------------- smoothing, DP


def _fix_tips_inside(mesh: Mesh, state: _State) -> None:
    """Move tip joints (boundary centres, ends) that lie outside toward their bone."""
    if not state.joints:
        return
    pos = np.array([j.position for j in state.joints])
    inside = points_inside(mesh, pos)
    if inside.all():
        return
    toward = np.full_like(pos, np.nan)
    for b in state.bones:
        if len(b.nodes):
            toward[b.head] = b.nodes[0]
            toward[b.tail] = b.nodes[-1]
        else:
            toward[b.head] = state.joints[b.tail].position
            toward[b.tail] = state.joints[b.head].position
    new = move_inside(mesh, pos, toward=toward, inside=inside.copy())
    for j, q in zip(state.joints, new):
        j.position = q


def _smooth_bones(mesh: Mesh, state: _State, params: Params) -> None:
    """4.2.3 smoothing of every bone (the sketch stage's operator), kept inside the mesh.

    Each bone is smoothed with its tips fixed; the nodes that end up outside
    the mesh go back toward where they were until inside and are fixed there,
    and the others are smoothed again (at most four rounds).
    """
    sm = params.smoothing
    lines = []
    for b in state.bones:
        lines.append(np.vstack([state.joints[b.head].position[None], b.nodes,
                                state.joints[b.tail].position[None]]))
    if not lines:
        return
    sizes = np.array([len(line) for line in lines])
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    pts = np.vstack(lines)
    n = len(pts)
    first = np.zeros(n, bool)
    last = np.zeros(n, bool)
    first[start] = True
    last[start + sizes - 1] = True
    movable = ~(first | last)
    # centroids of bands that lie outside (a concave cross-section) start inside
    ins = np.ones(n, bool)
    ins[movable] = points_inside(mesh, pts[movable])
    if not ins.all():
        toward = np.full_like(pts, np.nan)
        pts = move_inside(mesh, pts, toward=toward, inside=ins)
    original = pts.copy()
    eps = sm.distance * mesh.scale
    free = movable.copy()
    for _round in range(4):
        cur = pts.copy()
        for s0, m in zip(start, sizes):
            if m < 3 or not free[s0:s0 + m].any():
                continue
            cur[s0:s0 + m] = smooth_polyline(
                pts[s0:s0 + m], angle_deg=sm.angle_deg, step=sm.step, distance=eps,
                max_iterations=sm.max_iterations, fixed=~free[s0:s0 + m])
        check = np.flatnonzero(free & np.any(cur != pts, axis=1))
        if len(check) == 0:
            pts = cur
            break
        ok = points_inside(mesh, cur[check])
        if ok.all():
            pts = cur
            break
        bad = check[~ok]
        # pull the offenders back toward where they were before smoothing, and fix them
        for frac in (0.5, 0.25, 0.125, 0.0):
            trial = original[bad] + frac * (cur[bad] - original[bad])
            good = points_inside(mesh, trial) if frac > 0 else np.ones(len(bad), bool)
            cur[bad[good]] = trial[good]
            bad = bad[~good]
            if len(bad) == 0:
                break
        fixed_now = check[~ok]
        free[fixed_now] = False
        pts = cur
    for b, s, m in zip(state.bones, start, sizes):
        b.nodes = pts[s + 1:s + m - 1].copy()


def _angle_at(line: np.ndarray, k: int) -> float:
    u = line[0] - line[k]
    w = line[-1] - line[k]
    den = np.linalg.norm(u) * np.linalg.norm(w)
    return float(np.degrees(np.arccos(np.clip(u @ w / den, -1.0, 1.0)))) if den > 0 else 180.0


def _split_bones(mesh: Mesh, state: _State, params: Params) -> None:
    """Douglas-Peucker split of bones at large bends: nodes there become joints.

    The bones of 1-end and 2-end parts (limbs, the ankle of Figure 4-8) are
    checked.  A split where the bone folds back on itself (an angle below
    ``dp_min_angle_deg`` between its ends) is not made.  A split is kept
    only when both pieces it leaves are at least
    ``dp_min_piece_radii`` local radii long (the split point's distance to
    the surface): a bend over less than the limb's thickness is the wobble
    of the level-set centroids where a part is thick, not an articulation.
    """
    from .geometry import _vertex_tree

    angle = params.skeleton.dp_split_angle_deg
    frac = params.topology.min_piece_fraction
    min_radii = params.skeleton.dp_min_piece_radii
    tree = _vertex_tree(mesh)
    out = []
    for b in state.bones:
        if state.part_kind.get(b.part, 0) > 2:
            # the bones of a multiple-end part bend where they were cut at the
            # junction; that is no articulation
            out.append(b)
            continue
        line = np.vstack([state.joints[b.head].position[None], b.nodes,
                          state.joints[b.tail].position[None]])
        splits = [a for a, _ in douglas_peucker_split(line, angle, frac)[1:]]
        # a bone folding back on itself (between two boundaries side by side) is no
        # articulation either
        splits = [k for k in splits if _angle_at(line, k) >= params.skeleton.dp_min_angle_deg]
        if splits and min_radii > 0:
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0),
                                                                   axis=1))])
            radius, _ = tree.query(line[splits])
            kept = []
            last = 0.0
            for k, r in zip(splits, radius):
                nxt = arc[-1]
                if arc[k] - last >= min_radii * r and nxt - arc[k] >= min_radii * r:
                    kept.append(k)
                    last = arc[k]
            splits = kept
        if not splits:
            out.append(b)
            continue
        cuts = [0] + splits + [len(line) - 1]
        ids = {0: b.head, len(line) - 1: b.tail}
        for k in splits:
            ids[k] = state.add_joint(line[k], "boundary", b.part)
        for s, e in zip(cuts[:-1], cuts[1:]):
            out.append(_Bone(b.part, ids[s], ids[e], line[s + 1:e].copy()))
    state.bones = out


# --------------------------------------------------------------------------- assembly


def _assemble(mesh: Mesh, state: _State) -> Skeleton:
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
        for a, c in zip(chain[:-1], chain[1:]):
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
    names = joint_names(positions, parents, tuple(kinds_out), parts_out)
    return Skeleton(positions, parents, tuple(kinds_out), parts_out, names)


def _choose_root(members, kinds, parts, adj, pos, state) -> int:
    """Junction of the largest part, or the centre-most articulation joint."""
    junctions = [m for m in members if kinds[m] == "junction"]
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
