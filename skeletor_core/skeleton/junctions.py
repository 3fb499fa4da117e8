"""Junctions of multiple-end parts (thesis 6.2.2): where the bones of a part's ends meet.

The junction joint is the point with the least summed distance to all the
part's end bones and its reference bone (a Weiszfeld iteration over the
closest points on them), moved onto the reference bone: the bone the user
drew through a chest or a pelvis is where the limbs attach.  Ends that sit
far apart along the drawn bone (the legs and the arms of a torso stroked from
pelvis to neck) get a junction per group, linked along the drawn bone.  A
junction within a local radius of the one boundary joint at an end of the
drawn bone is that joint.  When every boundary sits at one end of the drawn
bone, its other end is a free end with a bone of its own.  A user who draws a
stroke per bone says where the limbs attach: the junction goes to the drawn
bone's end there when it lies within a few local radii and the limbs' strokes
end there too.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..geometry.polylines import (
    arc_position,
    closest_point,
    closest_point_each,
    point_at_arc_length,
    polyline_distances,
    polyline_length,
    simplify_polyline,
)
from ..geometry.surface import depth, points_inside
from ..params import SkeletonParams
from ..types import Mesh
from .state import State


def free_ends(mesh: Mesh, boundaries: list, ref_bone, sp: SkeletonParams,
              joints=None) -> list:
    """The ends of the part's reference bone that no boundary of the part covers, the
    one farther from the boundaries first (at most two).

    A part whose boundaries all lie toward one end of its bone (a leg touching
    the pelvis and the other leg at the hip, a head stroked from the chest,
    touching both arms) still has a free far end: an end of the bone is free
    when it lies farther than ``free_end_fraction`` of the bone's length, and
    ``free_end_radii`` local radii (its distance to the surface), from every
    boundary centre, and no boundary faces the last ``free_end_arc_gap`` of
    the bone before it.  (A neighbour that grew a little past the bone's
    middle leaves the tip just as free; a part with boundaries at both ends of
    its bone has none, even where the stroke starts off its boundary's
    centre.)  The nearer end is tested only when the farther is free: a torso
    stroked in one go from the pelvis to the head, with both arms leaving it
    between, has two free ends.

    When no end is free of the loops' centres, the same test is made with the
    boundaries' joints (``joints``, (k, 3), where the part's bones start:
    :func:`.part_types.boundary_centre`) in their place, each at the arc
    position it faces along the drawn bone (:func:`_arc_seen_from`: a joint
    may lie off the bone, and the bone may curl, as a hooked tail's does).
    The loops of a head whose neighbours' regions grew up the chest to its
    neck lie near its top, while its stroke and the arms' meet at the chest:
    its top is free all the same.
    """
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    length = polyline_length(ref)
    if not boundaries or length <= 0:
        return []
    centres = np.array([b.centre for b in boundaries])
    free = _free_ends_from(mesh, ref, length, centres,
                           np.array([arc_position(ref, c) for c in centres]), sp)
    if not free and joints is not None and len(joints):
        joints = np.asarray(joints, dtype=np.float64).reshape(-1, 3)
        free = _free_ends_from(mesh, ref, length, joints,
                               np.array([_arc_seen_from(ref, length, j) for j in joints]), sp)
    return free


def _arc_seen_from(ref: np.ndarray, length: float, point) -> float:
    """The arc position along ``ref`` (of ``length``) that ``point`` faces.

    Read on ``ref`` simplified (Ramer-Douglas-Peucker) at the point's own
    distance from it, as a fraction of its length: bends of the bone smaller
    than that distance do not say which part of it a point so far off faces
    (a drawn bone that wanders in depth on a dress's front, behind which the
    part's joints lie), while a point on a bone that curls (a hooked tail)
    faces its nearest point.
    """
    point = np.asarray(point, dtype=np.float64)
    line = ref[simplify_polyline(ref, float(polyline_distances(ref, point[None])[0]))]
    return arc_position(line, point) / max(polyline_length(line), 1e-300) * length


def _free_ends_from(mesh: Mesh, ref, length: float, points, pos, sp: SkeletonParams) -> list:
    """:func:`free_ends`' test against ``points`` (k, 3) at arc positions ``pos`` (k,)."""
    # each end of the bone, its distance to the nearest point, and how much of the bone
    # before it no point faces
    cands = [(ref[0], float(np.linalg.norm(points - ref[0], axis=1).min()), pos.min()),
             (ref[-1], float(np.linalg.norm(points - ref[-1], axis=1).min()),
              length - pos.max())]
    if cands[1][1] >= cands[0][1]:
        cands = cands[::-1]
    out = []
    for end, d, gap in cands:
        if gap < sp.free_end_arc_gap * length or d <= max(
                sp.free_end_fraction * length, sp.free_end_radii * depth(mesh, end)):
            break  # the nearer end is free only when the farther is
        out.append(end)
    return out


def fan_end(mesh: Mesh, ref_bone, strokes, sp: SkeletonParams):
    """The end of ``ref_bone`` that at least ``junction_fan_strokes`` of its strokes are
    drawn from, or None.

    A reference bone merged from several strokes (4.4) that all start (or all
    stop) at one of its ends is a fan: a palm stroked from the wrist to each
    knuckle, the user's statement that the limbs beyond it start there (the
    metacarpals of Figure 4-9a's hand).  A stroke is drawn from an end when
    the ray of its first or last screen point passes within
    ``junction_fan_radii`` local radii (the end's depth inside the mesh) of
    it; the other end must gather fewer strokes (a limb drawn twice, end to
    end, is no fan).
    """
    need = sp.junction_fan_strokes
    ref = np.asarray(ref_bone.points, dtype=np.float64)
    if need <= 0 or strokes is None or len(ref_bone.strokes) < need or len(ref) < 2:
        return None
    ends = ref[[0, -1]]
    reach = sp.junction_fan_radii * depth(mesh, ends)
    # per stroke: the rays of its first and last points, and how far each passes
    # from each end of the bone, (end, stroke end)
    rays = []
    for s in ref_bone.strokes:
        if 0 <= s < len(strokes):
            st = strokes[s]
            origins, dirs = st.camera.rays(st.points[[0, -1]])
            v = ends[:, None] - origins[None]
            off = v - (v * dirs[None]).sum(axis=2)[..., None] * dirs[None]
            rays.append((origins, dirs, np.linalg.norm(off, axis=2)))
    count = sum(((gap.min(axis=1) <= reach).astype(np.int64) for _, _, gap in rays),
                np.zeros(2, dtype=np.int64))
    k = int(np.argmax(count))
    if count[k] < need or count[k] <= count[1 - k]:
        return None
    # a fan's strokes end apart (the knuckles across a palm); a bone drawn over several
    # times, however unevenly, ends along it, in one place or short of it
    axis = ends[1 - k] - ends[k]
    length = float(np.linalg.norm(axis))
    if length <= 0:
        return None
    axis /= length
    far = [_across(origins[i], dirs[i], ends[k], axis)
           for origins, dirs, gap in rays if gap[k].min() <= reach[k]  # drawn from it
           for i in [int(np.argmax(gap[k]))]]  # the stroke's other end
    if len(far) < need:
        return None
    far = np.array(far)
    spread = float(np.linalg.norm(far[:, None] - far[None], axis=2).max())
    if spread <= sp.junction_fan_spread_radii * float(depth(mesh, ends[1 - k])):
        return None
    return ends[k].copy()


def _across(origin, direction, base, axis) -> np.ndarray:
    """Where the ray ``origin + t direction`` passes the line ``base + s axis``, as its
    offset from that line across ``axis`` (the ray's own offset when it runs along it)."""
    w = origin - base
    b = float(direction @ axis)
    denom = 1.0 - b * b
    t = (b * float(w @ axis) - float(w @ direction)) / denom if denom > 1e-9 else 0.0
    q = w + t * direction
    return q - float(q @ axis) * axis


def attachment_groups(polylines: list, ref: np.ndarray, area: float,
                      sp: SkeletonParams) -> list:
    """Group the ends of a multiple-end part by where they sit along its drawn bone.

    Each end (its boundary centre, the first point of its bone) faces the
    part's reference bone somewhere along it.  Ends whose places lie close
    together share one junction; groups farther apart than
    ``attachment_gap_fraction`` of the bone and ``attachment_gap_radii`` part
    radii get a junction each, linked along the bone: a torso stroked from
    the pelvis to the neck gets a junction where the legs attach and another
    where the arms do.  A group of a single end at an end of the drawn bone
    (within that gap of it) is a *terminal*: the drawn bone starts or stops at
    its boundary joint, no junction there.  Any other group of a single end
    joins its nearest group (a junction joins three or more bones).

    Returns
    -------
    groups : list of list of int
        End indices per group.
    terminal : list of bool
        Per group.
    """
    n = len(polylines)
    length = polyline_length(ref)
    if n < 2 or length <= 0:
        return [list(range(n))], [False]
    pos = np.array([arc_position(ref, pl[0]) for pl in polylines])
    radius = area / (2 * np.pi * length)
    gap = max(sp.attachment_gap_fraction * length, sp.attachment_gap_radii * radius)
    order = np.argsort(pos)
    groups = [[int(order[0])]]
    for a, b in itertools.pairwise(order):
        if pos[b] - pos[a] > gap:
            groups.append([int(b)])
        else:
            groups[-1].append(int(b))
    # a single end at an end of the drawn bone is where the bone starts or stops (a
    # neck at the top of a spine whose legs attach at its bottom); other single ends
    # join the nearest group
    terminal = [len(g) == 1 and (pos[g[0]] <= gap or pos[g[0]] >= length - gap)
                for g in groups]
    if all(terminal):
        terminal = [False] * len(groups)
    changed = True
    while changed and len(groups) > 1:
        changed = False
        for gi, g in enumerate(groups):
            if len(g) == 1 and not terminal[gi]:
                centre = pos[g[0]]
                others = [(abs(np.mean(pos[h]) - centre), hi) for hi, h in enumerate(groups)
                          if hi != gi]
                target = min(others)[1]
                groups[target] = groups[target] + g
                terminal[target] = False
                groups.pop(gi)
                terminal.pop(gi)
                changed = True
                break
    return groups, terminal


def group_junction(mesh: Mesh, state: State, polylines: list, joints: list, ref: np.ndarray,
                   only_group: bool, p: int, sp: SkeletonParams, boundaries=()) -> tuple:
    """The junction joint of one group of a part's ends, added to ``state``.

    With one group, the least-distance point of the part's bones and the one
    the user drew for it, taken on the drawn bone (:func:`junction_position`).
    With several, each end's bone crosses the whole part, so the bones of one
    group meet the others' far from the group: its junction is the drawn
    bone's point facing the group's ends.  The junction of bones that meet at
    one of the part's boundary joints (the chest's bones at the neck's joint,
    where the arms attach) is that joint (:func:`coinciding_joint`).  Where a
    part of the group's ``boundaries`` was drawn a stroke per bone (its
    stroke meets another's end to end, ``state.end_to_end``,
    :func:`.splitting.chained_parts` at ``junction_meet_ratio``), the drawn
    bone's attached end near the junction is its place when a neighbour's
    stroke ends there too (:func:`stroke_end_near`); such a junction is noted
    in ``state.meeting_junctions``: its limbs start there.

    Returns
    -------
    joint : int
    position : (3,) float64
    arc : float
        Its arc position along ``ref``.
    """
    if only_group:
        jpos = junction_position(mesh, polylines, ref, sp)
    else:
        arc = float(np.mean([arc_position(ref, pl[0]) for pl in polylines]))
        jpos = point_at_arc_length(ref, arc)
        if not points_inside(mesh, jpos[None])[0]:
            jpos = junction_position(mesh, polylines, ref, sp)
    at_meeting = at_fan = False
    neighbours = {q for b in boundaries for q in b.parts if q != p}
    if neighbours & state.end_to_end:
        others = [state.drawn_ends[q] for q in sorted(neighbours) if q in state.drawn_ends]
        fan = state.fan_ends.get(p) if only_group else None
        moved = stroke_end_near(mesh, ref, jpos, boundaries, sp.junction_stroke_end_radii,
                                sp.stroke_end_depth,
                                np.vstack(others) if others else None, sp.junction_meet_radii,
                                fan)
        # two joints apart on that end would hang from it by bones of no length (a glTF
        # bone of a few millimetres): the junction stays; one joint, or two at one place
        # (the strokes' meeting, one articulation), is where it goes
        crowd = sp.junction_crowd_radii * depth(mesh, moved)
        near = np.array([state.joints[j].position for j in joints
                         if np.linalg.norm(state.joints[j].position - moved) < crowd])
        if len(near) < 2 or np.ptp(near, axis=0).max() <= 0.5 * crowd:
            at_meeting = bool(np.any(moved != jpos))
            at_fan = fan is not None and bool(np.all(moved == fan))
            jpos = moved
    jj = coinciding_joint(mesh, state, joints, jpos, ref, sp.junction_merge_radii)
    if jj is None:
        jj = state.add_joint(jpos, "junction", p)
    else:
        jpos = state.joints[jj].position
        state.joints[jj].kind = "junction"
    if at_meeting:
        state.meeting_junctions.add(jj)
    if at_fan:
        # the fan's bones start at this joint: it is the fan part's, and the limb it
        # coincides with (the forearm below a palm) enters from it
        state.joints[jj].part = p
    return jj, jpos, arc_position(ref, jpos)


def stroke_end_near(mesh: Mesh, ref: np.ndarray, point, boundaries, radii: float,
                    min_depth: float = 0.0, others=None, meet_radii: float = 0.0,
                    fan=None) -> np.ndarray:
    """The attached end of the drawn bone ``ref`` within ``radii`` local radii of a
    junction ``point`` (its depth inside the mesh), or ``point``.

    An attached end lies within a loop radius plus its own depth of the
    centre of one of the junction's ``boundaries``: the limbs' strokes meet it
    there.  The least-distance point of a part's bones slides along where
    they run together (down a tail or a trunk, into a palm); the stroke's end
    where the others meet it is the user's statement of where the limbs
    attach (4.2's bones meet end to end, Figure 4-9a).  An end outside the
    mesh, or less than ``min_depth`` as deep inside it as the junction (a
    stroke ending by the surface, where a limb's own first joint would leave
    the mesh), is not taken; nor, with ``meet_radii``, one farther than that
    many local radii from every point of ``others`` (the ends of the
    neighbouring parts' drawn bones): no limb's stroke meets it there.  A
    ``fan`` end (:func:`fan_end`) is the end taken when attached, however far
    from ``point``: the part's strokes start there.
    """
    point = np.asarray(point, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if radii <= 0 or len(ref) < 2 or not boundaries:
        return point
    ends = np.array([ref[0], ref[-1]])
    centres = np.array([b.centre for b in boundaries])
    reach = np.array([b.perimeter / (2 * np.pi) for b in boundaries])
    to_loop = np.linalg.norm(ends[:, None] - centres[None], axis=2)
    attached = (to_loop <= reach[None] + depth(mesh, ends)[:, None]).any(axis=1)
    gap = np.where(attached, np.linalg.norm(ends - point, axis=1), np.inf)
    k = int(np.argmin(gap))
    r = float(depth(mesh, point))
    if fan is not None:
        at_fan = np.linalg.norm(ends - np.asarray(fan, dtype=np.float64), axis=1) == 0
        if (at_fan & attached).any():
            k = int(np.argmax(at_fan))
            gap[k] = 0.0
    if (gap[k] > radii * r or not points_inside(mesh, ends[k:k + 1])[0]
            or float(depth(mesh, ends[k])) < min_depth * r):
        return point
    if (meet_radii > 0 and others is not None and len(others)
            and np.linalg.norm(others - ends[k], axis=1).min() > meet_radii * r):
        return point
    return ends[k].copy()


def coinciding_joint(mesh: Mesh, state: State, candidates: list, point, ref, radii: float):
    """The boundary joint the junction at ``point`` is, or None.

    A junction closer than ``radii`` local radii (its depth inside the mesh)
    to one of its bones' boundary joints that sits at an end of the part's
    reference bone is that joint: the bones meet where the user ended the
    drawn bone (a chest's bones at the neck's joint, where the arms attach),
    and two joints there would be one articulation twice, joined by a bone
    shorter than the limb is thick.  A boundary joint on the side of the
    drawn bone (a shoulder beside the chest's junction) is a joint of its
    own, and so are two boundary joints that both qualify.
    """
    if radii <= 0 or not candidates:
        return None
    point = np.asarray(point, dtype=np.float64)
    point_depth = depth(mesh, point)
    ref = np.asarray(ref, dtype=np.float64)
    found = []
    for j in candidates:
        q = state.joints[j].position
        d = float(np.linalg.norm(q - point))
        end_gap = float(min(np.linalg.norm(q - ref[0]), np.linalg.norm(q - ref[-1])))
        if d <= radii * point_depth and end_gap <= radii * depth(mesh, q):
            found.append(j)
    # two such joints about the junction (the hips under a pelvis stroked from its
    # middle) are two joints: the junction stays between them
    return found[0] if len(found) == 1 else None


def junction_position(mesh: Mesh, polylines: list, ref: np.ndarray,
                      sp: SkeletonParams) -> np.ndarray:
    """The least-distance point of the bones and the reference bone, on the reference bone.

    Inside the mesh: a point that falls outside a concave part is replaced by
    the nearest bone point inside.
    """
    junction = junction_point(polylines + [ref], sp.junction_iterations)
    junction = closest_point(ref, junction)[0]
    if points_inside(mesh, junction[None])[0]:
        return junction
    allpts = np.vstack([pl[1:] for pl in polylines if len(pl) > 1] + [ref])
    ins = points_inside(mesh, allpts)
    if ins.any():
        cand = allpts[ins]
        return cand[np.argmin(np.linalg.norm(cand - junction, axis=1))]
    return junction


def junction_point(polylines: list, iterations: int) -> np.ndarray:
    """The point with the least summed distance to all polylines (Weiszfeld iteration).

    Starts from the polyline point with the least summed distance and moves
    to the distance-weighted mean of the closest points on the polylines.
    """
    pts = np.vstack(polylines)
    total = sum(polyline_distances(pl, pts) for pl in polylines)
    x = pts[int(np.argmin(total))].copy()
    # their reach from their centroid, not their extent along the file's axes: the floor
    # of a distance below (a point on a polyline) must not turn with the model
    scale = float(np.linalg.norm(pts - pts.mean(axis=0), axis=1).max()) + 1e-300
    for _ in range(iterations):
        closest = []
        dist = []
        for c, _, _, d in closest_point_each(polylines, x):
            closest.append(c)
            dist.append(max(d, 1e-9 * scale))
        w = 1.0 / np.array(dist)
        nx = (np.array(closest) * w[:, None]).sum(axis=0) / w.sum()
        if np.linalg.norm(nx - x) < 1e-9 * scale:
            x = nx
            break
        x = nx
    return x


def trim_at(pl: np.ndarray, jpos: np.ndarray, sp: SkeletonParams) -> np.ndarray:
    """The interior nodes of an end's bone up to its point nearest the junction, without
    those closer to the junction than ``junction_gap_spacing`` of the mean node spacing."""
    _, seg, t, _ = closest_point(pl, jpos)
    keep = pl[1:seg + 1]  # the head is the boundary joint
    if t > 0.5 and seg + 1 < len(pl):
        keep = pl[1:seg + 2]
    spacing = np.linalg.norm(np.diff(pl, axis=0), axis=1).mean() if len(pl) > 1 else 0.0
    return keep[np.linalg.norm(keep - jpos, axis=1) > sp.junction_gap_spacing * spacing]
