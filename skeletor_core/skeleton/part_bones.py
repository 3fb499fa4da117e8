"""Bones by level-set diagrams (thesis 6.2.2, Figure 6-4), one function per part type.

The far end of a part is where its reference bone points: the thesis' bone
structure is the reference bone's (6.2.2), so the bone follows the branch of
the diagram the drawn bone goes to (the snout, not an ear) and stops where
the drawn bone stops; when the drawn bone's end lies well inside the part,
the end joint is put there.

* a part without any end (a whole component stroked once,
  :func:`whole_component_bone`): the bone runs between the part's two tips (a
  double geodesic sweep, refined along the body's direction), cut where the
  drawn bone's ends are, both ``end`` joints;
* 1-end part (:func:`one_end_bone`): from its boundary to its far end, where
  an ``end`` joint is placed; the bone's last half comes from a second
  diagram, the distance from the tip (found by following the body's
  direction out of the mesh, :func:`tip_vertex`);
* 2-end part (:func:`two_end_bone`): from one boundary centre to the other,
  each half from the diagram of the nearer loop;
* multiple-end part (:func:`multiple_end_bones`): a bone from every end
  toward the part's far side, meeting at junctions (:mod:`.junctions`);
* a part whose ends all lie at one place, with a free end far beyond them
  (:func:`limb_from_its_ends`): one joint there and a 1-end bone from it;
* a part too small for a diagram: with one end (:func:`stub_bone`), a bone
  from its boundary to where its stroke ends; with two, a bone straight
  between its two boundary joints.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools

import numpy as np

from ..geometry.geodesics import PartMesh, geodesic_distance
from ..geometry.polylines import (arc_lengths, arc_position, closest_point, cut_at,
                                  point_at_arc_length, points_between)
from ..geometry.surface import depth, first_hit, move_inside, points_inside, surface_distance
from ..params import SkeletonParams
from ..types import Mesh
from . import junctions
from .levelsets import (
    chain,
    distance_diagram,
    farthest_piece,
    leaf_toward,
    lsd_chain,
    source_piece,
    two_source_chain,
)
from .state import Bone, State


def part_bones(mesh: Mesh, pm: PartMesh, p: int, boundaries: list, joints: list, ref_bone,
               state: State, sp: SkeletonParams) -> None:
    """Append the bones of part ``p`` (and its end / junction joints) to ``state``.

    ``boundaries`` are the part's ends (:func:`.part_types.select_boundaries`)
    and ``joints`` their joints in ``state``.
    """
    n_ends = len(boundaries)
    joints = [state.joint_of(j) for j in joints]
    if n_ends == 0:
        whole_component_bone(mesh, pm, p, ref_bone, state, sp)
        return
    loops = [pm.local(b.loop) for b in boundaries]
    if n_ends == 2 and len(pm.faces) < sp.min_part_faces and joints[0] != joints[1]:
        # too small for a level-set diagram (a forearm of a few big faces on a coarse
        # mesh): straight from one neighbour to the other.  A junction at its stroke's
        # start, or a bone to a free end of its stroke beyond its faces, would move no
        # vertex of its own
        state.bones.append(Bone(p, joints[0], joints[1], np.zeros((0, 3))))
        return
    if n_ends == 1:
        one_end_bone(mesh, pm, p, loops[0], joints[0], boundaries[0].centre, ref_bone,
                     state, sp)
        return
    free = junctions.free_ends(mesh, boundaries, ref_bone, sp,
                               [state.joints[j].position for j in joints])
    if len(free) == 1 and ends_at_one_place(mesh, state, joints, free[0], ref_bone, sp):
        if not _junction_by_its_tip(mesh, pm, p, loops, joints, boundaries, ref_bone, free,
                                    state, sp):
            return
        limb_from_its_ends(mesh, pm, p, loops, joints, ref_bone, state, sp)
        return
    if n_ends == 2 and not free:
        two_end_bone(mesh, pm, p, loops, joints, boundaries, ref_bone, state, sp)
        return
    multiple_end_bones(mesh, pm, p, loops, joints, boundaries, ref_bone, free, state, sp)


def whole_component_bone(mesh: Mesh, pm: PartMesh, p: int, ref_bone, state: State,
                         sp: SkeletonParams) -> None:
    """The bone of a part without ends: a whole component stroked once.

    A double sweep finds a first extremity; the chain from it gives both
    ends' directions, and the field between the two tips found along them is
    symmetric, so the bone runs tip to tip.  It is cut where the reference
    bone ends (the extent the user drew).
    """
    area = pm.area
    start = pm.local(_nearest_vertex(pm, ref_bone.points[-1]))
    d0 = geodesic_distance(pm, [int(start)])
    a = int(np.argmax(np.where(np.isfinite(d0), d0, -1)))
    da = geodesic_distance(pm, [a])
    line, length = lsd_chain(pm, da, [a], area, sp)
    if len(line) < 2:
        drawn_bone(ref_bone, p, state)
        return
    radius = area / (2 * np.pi * max(length, 1e-300))
    far = int(np.argmax(np.where(np.isfinite(da), da, -1)))
    # the first chain is distorted near the off-axis extremity
    for _ in range(sp.tip_sweeps):
        ta = tip_vertex(mesh, pm, line[::-1], radius, a, sp)
        tb = tip_vertex(mesh, pm, line, radius, far, sp)
        new = two_source_chain(pm, ta, tb, area, sp)
        if new is None or len(new) < 2:
            break
        line = new
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    if np.linalg.norm(line[0] - ref[0]) > np.linalg.norm(line[0] - ref[-1]):
        ref = ref[::-1]
    line = cut_at(cut_at(line, ref[-1])[::-1], ref[0])[::-1]
    if len(line) < 2:
        # the stroke covers too little of the component for a level-set bone to remain
        drawn_bone(ref_bone, p, state)
        return
    if well_inside(mesh, ref[0], line[0], sp):
        line = np.vstack([ref[0][None], line])
    if well_inside(mesh, ref[-1], line[-1], sp):
        line = np.vstack([line, ref[-1][None]])
    h = state.add_joint(line[0], "end", p)
    t = state.add_joint(line[-1], "end", p)
    state.bones.append(Bone(p, h, t, line[1:-1]))


def drawn_bone(ref_bone, p: int, state: State) -> None:
    """The reference bone itself as part ``p``'s bone: what the user drew, end to end.

    The fallback where a part's level sets give no bone (a short stroke over
    a whole component): the sketched points lie inside the mesh (4.2.1), so
    the rig follows the stroke rather than having no joint at all.
    """
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    if len(ref) < 2 or not np.any(ref[-1] != ref[0]):
        return
    h = state.add_joint(ref[0], "end", p)
    t = state.add_joint(ref[-1], "end", p)
    state.bones.append(Bone(p, h, t, ref[1:-1]))


def one_end_bone(mesh: Mesh, pm: PartMesh, p: int, loop, joint: int, centre, ref_bone,
                 state: State, sp: SkeletonParams) -> None:
    """Bone of a 1-end part: from its boundary loop to its far end, ending in an end joint.

    The far end is the branch of the level-set diagram the part's reference
    bone points to (the leaf piece nearest the bone's far end: the snout, not
    an ear), and the bone stops where the reference bone stops, the point of
    the chain nearest the bone's far end: the extent of the bone the user
    drew (a stroke that overshoots the mesh ends at its tip).  When the
    reference bone's end lies inside the mesh on this part, the end joint is
    put there, where the user's stroke ended.
    """
    area = pm.area
    d = geodesic_distance(pm, loop)
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    # the far end of the drawn bone: the one farther from the boundary's joint (the
    # loop's centroid can lie anywhere on a loop that wraps round a limb's root)
    near = state.joints[joint].position
    far_ref = ref[0] if (np.linalg.norm(ref[0] - near) > np.linalg.norm(ref[-1] - near)) \
        else ref[-1]
    if not np.isfinite(d).any() or len(pm.faces) < sp.min_part_faces:
        stub_bone(mesh, pm, p, joint, far_ref, state)
        return
    fin = np.isfinite(d)
    ls, length = distance_diagram(pm, d, area, sp)
    src = source_piece(ls, loop)
    line = chain(ls, src, leaf_toward(ls, src, far_ref))
    radius = area / (2 * np.pi * max(length, 1e-300))
    tip = tip_vertex(mesh, pm, line, radius, int(np.argmax(np.where(fin, d, -1))), sp)
    line2 = two_source_chain(pm, loop, tip, area, sp)
    if line2 is not None and len(line2) >= 2:
        line = line2
    line = cut_at(np.vstack([centre[None], line]), far_ref)[1:]
    if len(line) == 0:
        stub_bone(mesh, pm, p, joint, far_ref, state)
        return
    end = line[-1]
    if well_inside(mesh, far_ref, end, sp):
        # the stroke's end lies inside this part: the user put the end joint there
        end = far_ref
        line = np.vstack([line, end[None]])
    t = state.add_joint(end, "end", p)
    state.bones.append(Bone(p, joint, t, line[:-1]))


def two_end_bone(mesh: Mesh, pm: PartMesh, p: int, loops: list, joints: list,
                 boundaries: list, ref_bone, state: State, sp: SkeletonParams) -> None:
    """Bone of a 2-end part: from one boundary centre to the other, each half from the
    diagram of the nearer loop; where the two ends are not connected inside the part,
    a 1-end bone from each."""
    line = two_source_chain(pm, loops[0], loops[1], pm.area, sp)
    if line is None:
        for loop, j, b in zip(loops, joints, boundaries):
            one_end_bone(mesh, pm, p, loop, j, b.centre, ref_bone, state, sp)
        return
    state.bones.append(Bone(p, joints[0], joints[1], line))


def ends_at_one_place(mesh: Mesh, state: State, joints: list, free, ref_bone,
                      sp: SkeletonParams) -> bool:
    """Whether a part's boundary ``joints`` all lie at one place, with its ``free`` end
    far beyond them, out of the body there.

    At one place: within ``ends_at_one_place_radii`` local radii (the deepest
    joint's depth ``r`` inside the mesh) of one another.  Far: the free end
    leaves the body round the joints, lying at least
    ``ends_at_one_place_reach_radii`` of the part's own radii (the median depth
    of the points of its drawn bone ``ref_bone`` inside the mesh; of its middle
    where none is) beyond the body's depth ``r`` there
    (reach - r).  A limb stroked from the body's middle reaches out of it (an
    elephant's arm from the chest's middle: twice the chest's depth, 2.5 of
    its own radii beyond it; a stubby hind leg from the pelvis' middle: 1.7
    of the pelvis' depth, 1.4 of its own radii beyond it).  A free end about
    the body's depth from the joints is the body's own surface: the tip of a
    short part (a chest's front beyond the legs' roots, a palm), whose
    junction there is where the artist's joint is.  But a free end that lies
    deep inside the mesh, at least ``ends_at_one_place_deep_fraction`` as far
    from the skin (exact distances to the surface) as the deepest joint, is no
    surface: the stroke ends inside a mass beyond
    the joints, as a big head's stroke from the chest's middle to the head's
    centre does (17364: 0.46-0.52 of the chest's depth from the skin, its reach
    only 0.23 of its own radii beyond the chest's depth), and built as a
    multiple-end part the chest would hang from the head's centre.
    """
    radii = sp.ends_at_one_place_radii
    if radii <= 0 or len(joints) < 2:
        return False
    pos = np.array([state.joints[j].position for j in joints])
    r = float(depth(mesh, pos).max())
    spread = float(np.linalg.norm(pos[:, None] - pos[None], axis=2).max())
    reach = float(np.linalg.norm(pos.mean(axis=0) - np.asarray(free, dtype=np.float64)))
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    inside = ref[points_inside(mesh, ref)]
    own = float(np.median(depth(mesh, inside))) if len(inside) else float(
        depth(mesh, point_at_arc_length(ref, 0.5 * float(arc_lengths(ref)[-1]))
              if len(ref) > 1 else ref[0]))
    if spread > radii * r:
        return False
    if reach - r >= sp.ends_at_one_place_reach_radii * own:
        return True
    deep = sp.ends_at_one_place_deep_fraction
    free = np.asarray(free, dtype=np.float64)
    if deep <= 0 or not points_inside(mesh, free[None])[0]:
        return False
    # exact distances to the surface (the nearest vertex is as near as the mesh is fine):
    # the nearest vertex's distance bounds each from above
    points = np.vstack([free[None], pos])
    near = depth(mesh, points) * (1 + 1e-9) + 1e-12 * mesh.scale
    skin = surface_distance(mesh, points, near)
    return float(skin[0]) >= deep * float(skin[1:].max())


def _junction_by_its_tip(mesh: Mesh, pm: PartMesh, p: int, loops: list, joints: list,
                         boundaries: list, ref_bone, free: list, state: State,
                         sp: SkeletonParams) -> bool:
    """Build part ``p`` as a multiple-end part (:func:`multiple_end_bones`), unless its
    junction falls by its free end (``state.tips``): then ``state`` is left as it was
    and True is returned.

    Where the junction goes to the place the strokes meet
    (:func:`.junctions.group_junction`), at the ends, the part is built so.  The
    build is tried on a copy of the state, which replaces it when kept.
    """
    trial = copy.deepcopy(state)
    multiple_end_bones(mesh, pm, p, loops, joints, boundaries, ref_bone, free, trial, sp)
    if trial.tips != state.tips:
        return True
    for f in dataclasses.fields(state):
        setattr(state, f.name, getattr(trial, f.name))
    return False


def limb_from_its_ends(mesh: Mesh, pm: PartMesh, p: int, loops: list, joints: list,
                       ref_bone, state: State, sp: SkeletonParams) -> None:
    """Bone of a part whose boundary joints lie at one place and whose drawn bone runs on
    far beyond them to a free end: a limb touching its neighbours at its root.

    The user's strokes start there (an arm stroked from the chest's middle, whose
    region grew over the neck; a finger from the wrist between its neighbours), so
    the boundary joints are one joint, at their mean, its neighbours' bones meet
    there (``state.merged``), and the part is a 1-end part from it
    (:func:`one_end_bone`, from all its loops): its bone bends and gets inner
    joints as a limb's.  Built as a multiple-end part, its ends' bones would run
    side by side down it to a junction by its tip, and its neighbours would hang
    from there (a head from an arm's hand).
    """
    pos = np.array([state.joints[j].position for j in joints])
    # a junction among them keeps its kind: an earlier part's bones meet there already
    joints = sorted(joints, key=lambda j: state.joints[j].kind != "junction")
    joint = state.merge_joints(joints, pos.mean(axis=0))
    state.part_kind[p] = 1
    loop = np.unique(np.concatenate([np.asarray(lp) for lp in loops]))
    one_end_bone(mesh, pm, p, loop, joint, state.joints[joint].position, ref_bone, state, sp)


def multiple_end_bones(mesh: Mesh, pm: PartMesh, p: int, loops: list, joints: list,
                       boundaries: list, ref_bone, free: list, state: State,
                       sp: SkeletonParams) -> None:
    """Bones of a multiple-end part: a bone from every end, junction joints where they meet.

    Each end's bone runs from its boundary centre toward the part's far side
    (its level-set chain).  The ends are grouped by where they face the drawn
    bone (:func:`.junctions.attachment_groups`); each group meets at a
    junction (:func:`.junctions.group_junction`), each of its bones is cut at
    its point nearest the junction (:func:`.junctions.trim_at`) and the
    junctions are linked along the drawn bone; a part whose strokes fan out
    from one end (:func:`.junctions.fan_end`) is one group.  Each free end of
    the drawn bone (:func:`.junctions.free_ends`) gets a bone of its own from
    the nearest junction, along the diagram of the end farthest from it.  A
    part's one junction that lies nearer a free end than its ends (their
    bones ran side by side down it) is noted in ``state.tips``: no root
    (:func:`.assembly.assemble`).
    """
    area = pm.area
    polylines = []
    free_chains = [None] * len(free)
    far_from_free = [-1.0] * len(free)
    for loop, b in zip(loops, boundaries):
        ls, _ = distance_diagram(pm, geodesic_distance(pm, loop), area, sp)
        if ls.n_pieces == 0:
            # no vertex of the part is reached from this end (a loop outside it on a
            # broken mesh): its bone is the boundary centre alone, collapsed later
            polylines.append(np.vstack([b.centre, b.centre]))
            continue
        src = source_piece(ls, loop)
        polylines.append(np.vstack([b.centre[None], chain(ls, src, farthest_piece(ls, src))]))
        for i, f in enumerate(free):
            # a free end's bone follows the diagram of the end farthest from it
            dist = float(np.linalg.norm(b.centre - f))
            if dist > far_from_free[i]:
                far_from_free[i] = dist
                free_chains[i] = chain(ls, src, leaf_toward(ls, src, f))
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    groups, terminal = junctions.attachment_groups(polylines, ref, area, sp)
    if p in state.fan_ends:
        # the part's strokes fan out from one end of it: every end's bone starts there
        groups, terminal = [list(range(len(polylines)))], [False]
    found = []  # (joint index, position, arc position on the reference bone)
    for members, end in zip(groups, terminal):
        if end:
            jpos = state.joints[joints[members[0]]].position
            found.append((joints[members[0]], jpos, arc_position(ref, jpos)))
            continue
        jj, jpos, arc = junctions.group_junction(mesh, state, [polylines[k] for k in members],
                                                 [joints[k] for k in members], ref,
                                                 len(groups) == 1, p, sp,
                                                 [boundaries[k] for k in members])
        found.append((jj, jpos, arc))
        for k in members:
            if joints[k] != jj:
                state.bones.append(Bone(p, joints[k], jj,
                                        junctions.trim_at(polylines[k], jpos, sp)))
    # junctions along the part's bone are linked by it, in order
    found.sort(key=lambda x: x[2])
    for (ja, _, sa), (jb, _, sb) in itertools.pairwise(found):
        state.bones.append(Bone(p, ja, jb, points_between(ref, sa, sb)))
    for f, free_chain in zip(free, free_chains):
        if free_chain is not None and len(free_chain) >= 1:
            _free_end_bone(mesh, p, free_chain, f, found, state, sp)
    if len(found) == 1 and free:
        # one junction nearer a free end than its ends (their bones side by side): a tip
        jj, _, arc = found[0]
        ends = float(np.mean([arc_position(ref, pl[0]) for pl in polylines]))
        if min(abs(arc_position(ref, f) - arc) for f in free) < abs(arc - ends):
            state.tips.add(jj)


def _free_end_bone(mesh: Mesh, p: int, free_chain, free, found: list, state: State,
                   sp: SkeletonParams) -> None:
    """From the junction nearest the free end along the diagram to where the part's
    stroke ends."""
    jj, jpos, _ = min(found, key=lambda x: np.linalg.norm(x[1] - free))
    _, seg, _, _ = closest_point(free_chain, jpos) if len(free_chain) > 1 else (
        None, 0, 0.0, None)
    tail = free_chain[seg + 1:] if len(free_chain) > 1 else free_chain
    tail = cut_at(np.vstack([jpos[None], tail]), free)[1:]
    if len(tail):
        end = tail[-1]
        if well_inside(mesh, free, end, sp):
            end = free
            tail = np.vstack([tail, free[None]])
        t_end = state.add_joint(end, "end", p)
        state.bones.append(Bone(p, jj, t_end, tail[:-1]))


def stub_bone(mesh: Mesh, pm: PartMesh, p: int, joint: int, far_ref, state: State) -> None:
    """A part too small for a level-set diagram still gets its bone: from its
    boundary joint to where its stroke ends (or the part's centroid, inside)."""
    end = np.asarray(far_ref, dtype=np.float64)
    if not points_inside(mesh, end[None])[0]:
        centroid = (pm.positions.mean(axis=0))[None]
        end = move_inside(mesh, centroid, toward=state.joints[joint].position[None])[0]
    if np.linalg.norm(end - state.joints[joint].position) <= 1e-12 * mesh.scale:
        return
    t = state.add_joint(end, "end", p)
    state.bones.append(Bone(p, joint, t, np.zeros((0, 3))))


def tip_vertex(mesh: Mesh, pm: PartMesh, line: np.ndarray, radius: float, fallback: int,
               sp: SkeletonParams) -> np.ndarray:
    """The part vertices around the point where the bone's end direction leaves the surface.

    The geodesic level sets of a loop (or a point) reach a part's far cap
    obliquely when the part bends or the source is off its axis, so the
    farthest vertex, and the nodes near it, are off the axis.  The tip is
    found instead by following the body's direction (between the nodes
    ``tip_direction_radii`` and twice that many radii before the end, at most
    ``tip_direction_fraction`` and twice that of the bone) out of the mesh
    with a ray from inside.
    """
    if len(line) < 2:
        return np.array([fallback])
    arc = arc_lengths(line)
    total = arc[-1]
    if total <= 0:
        return np.array([fallback])
    # the direction of the body just before the cap (whose nodes are off the axis)
    near, frac = sp.tip_direction_radii, sp.tip_direction_fraction
    k1 = _node_at(arc, total - min(near * radius, frac * total))
    k2 = _node_at(arc, total - min(2 * near * radius, 2 * frac * total))
    k1 = min(max(k1, 1), len(line) - 1)
    k2 = min(k2, k1 - 1)
    origin = line[k1]
    u = line[k1] - line[k2]
    nu = np.linalg.norm(u)
    if nu <= 0:
        return np.array([fallback])
    hit = first_hit(mesh, origin, u / nu)
    if hit is None:
        return np.array([fallback])
    # a small patch around the exit point, not one vertex: its distance field is
    # symmetric about the axis whatever vertex happens to lie nearest the hit
    d = np.linalg.norm(pm.positions - hit, axis=1)
    return np.flatnonzero(d <= max(sp.tip_patch_radii * radius, d.min()))


def _node_at(arc: np.ndarray, s: float) -> int:
    return int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(arc) - 1))


def well_inside(mesh: Mesh, point, axis_point, sp: SkeletonParams) -> bool:
    """Whether a point (a stroke's end) lies well inside the mesh.

    "Well inside": at least ``stroke_end_depth`` as deep as ``axis_point`` (a
    bone node nearby), so a stroke end on the surface does not make a joint
    there.  Which part's surface is nearest is not asked: where the
    segmentation left a part as a patch beside its stroke (a short spine
    stroke whose region grew over the belly), the part's far tip is not
    where the user ended the bone, the stroke's end is.
    """
    point = np.asarray(point, dtype=np.float64)
    axis_depth = depth(mesh, axis_point)
    if (depth(mesh, point) < sp.stroke_end_depth * axis_depth and np.linalg.norm(
            point - axis_point) < sp.stroke_end_beyond_radii * axis_depth):
        return False
    return bool(points_inside(mesh, point[None])[0])


def _nearest_vertex(pm: PartMesh, point) -> int:
    d = np.linalg.norm(pm.positions - np.asarray(point, float), axis=1)
    return int(pm.vertices[int(np.argmin(d))])
