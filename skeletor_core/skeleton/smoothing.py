"""Smoothing of the bones (thesis 6.2.3), kept inside the mesh.

Before smoothing, tip joints that lie outside move inside
(:func:`fix_tips_inside`), every chain is cut to start and end at its joints
(:func:`trim_to_joints`) and a bone that strays from its part's drawn bone
follows the drawn bone (:func:`follow_drawn_bone`).  Then every bone is
smoothed with the 4.2.3 operator of the sketch stage, tips fixed
(:func:`smooth_bones`): a node that the smoothing moved outside goes back
toward its position before smoothing until it is inside and stays there
while the others continue.  Nodes crowded next to a joint are thinned out
before and between the passes (:func:`drop_crowded_nodes`).
"""

from __future__ import annotations

import numpy as np

from ..geometry.polylines import (
    angle_at,
    arc_lengths,
    arc_position,
    closest_point,
    point_at_arc_length,
    polyline_distances,
    simplify_polyline,
    smooth_polyline,
    sub_polyline,
)
from ..geometry.surface import (
    centred_in_section,
    depth,
    first_hit,
    move_inside,
    points_inside,
    section_radii,
    surface_distance,
)
from ..params import Params
from ..types import Mesh
from .state import Bone, State

# the straight bone of a multiple-end part is checked inside at this many points
_STRAIGHT_SAMPLES = 5
# fractions of the way back to its place before smoothing tried for a node outside
_BACK_OFF = (0.5, 0.25, 0.125, 0.0)


def fix_tips_inside(mesh: Mesh, state: State, on_skin_radii: float = 0.0) -> None:
    """Move tip joints (boundary centres, ends) that lie outside toward their bone.

    A tip that the crossing-parity vote calls outside but that lies within
    ``on_skin_radii`` local radii (the depth of its bone's first node) of the
    skin is on the skin and stays: rays cast from a point on the surface
    cross it or not by rounding, so the vote there changes when the model
    turns, and a tip moved one way at rest and not turned would move the
    rig by the length of a segment (this project's own rule).
    """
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
    out = np.flatnonzero(~inside & np.all(np.isfinite(toward), axis=1))
    if on_skin_radii > 0 and len(out):
        reach = on_skin_radii * depth(mesh, toward[out])
        inside[out[surface_distance(mesh, pos[out], reach) <= reach]] = True
    new = move_inside(mesh, pos, toward=toward, inside=inside.copy())
    for j, q in zip(state.joints, new):
        j.position = q


def pull_ends_inside(mesh: Mesh, state: State, cap_radii: float, min_bone_radii: float) -> None:
    """Move a limb's end joint that lies on the skin to the centre of the limb's tip.

    A stroke drawn past the end of a limb (a quick stroke, run off a paw or a
    head) leaves the end joint where the bone leaves the mesh, on the
    surface; a limb's last joint sits inside its tip, at the centre of the
    cap the skin rounds over it.  An ``end`` joint whose bone, at least
    ``min_bone_radii`` section radii long (the median of its sections), leaves
    the mesh less than ``cap_radii`` radii of the tip's section (one median
    radius in from the end: on a tapering tail the cap is the tail's tip, not
    its root) beyond it (along the bone's direction over its last two radii)
    moves back along its bone until it lies that far inside, by at most half
    the bone.  The bone's nodes beyond its new place are dropped.
    """
    if cap_radii <= 0:
        return
    degree = state.degrees()
    for b in state.bones:
        for at_head in (True, False):
            j = b.head if at_head else b.tail
            if state.joints[j].kind != "end" or degree[j] != 1:
                continue
            line = state.line(b)
            if not at_head:
                line = line[::-1]
            moved = _pulled_end(mesh, line, cap_radii, min_bone_radii)
            if moved is None:
                continue
            state.joints[j].position = moved[0]
            nodes = moved[1:-1]
            b.nodes = nodes if at_head else nodes[::-1].copy()


def _pulled_end(mesh: Mesh, line: np.ndarray, cap_radii: float, min_bone_radii: float):
    """``line`` (from its end joint) with the end moved to ``cap_radii`` section radii
    inside the tip, or None where it lies that deep already (or the bone is short)."""
    arc = arc_lengths(line)
    total = float(arc[-1])
    if total <= 0:
        return None
    pts = point_at_arc_length(line, np.linspace(0.0, total, 6))
    radius = section_radii(mesh, pts, np.gradient(pts, axis=0))
    if not np.isfinite(radius).any():
        return None
    rs = float(np.nanmedian(radius))
    if total < min_bone_radii * rs:
        return None
    u = line[0] - point_at_arc_length(line, min(2.0 * rs, total))
    norm = float(np.linalg.norm(u))
    if norm <= 0:
        return None
    u = u / norm
    hit = first_hit(mesh, line[0], u)
    gap = np.inf if hit is None else float(np.linalg.norm(hit - line[0]))
    # the cap rounds over the tip's own section (one median radius in from the end),
    # which on a tapering limb (a tail, a trunk) is far thinner than the median
    tip = section_radii(mesh, point_at_arc_length(line, min(rs, 0.5 * total))[None], u[None])[0]
    cap = cap_radii * (float(tip) if np.isfinite(tip) else rs)
    if gap >= cap:
        return None
    shift = min(cap - gap, 0.5 * total)
    return np.vstack([point_at_arc_length(line, shift)[None], line[arc > shift]])


#: Where along a segment (0..1) a foot counts as at its end node
#: (:func:`trim_to_joints`): a tolerance of rounding, not of the method (this project's own).
_AT_NODE = 1e-9


def trim_to_joints(state: State) -> None:
    """Start and end every bone's node chain at its joints.

    A level-set chain starts at its boundary loop, but the boundary joint
    sits where the parts' bones meet (:func:`.part_types.boundary_centre`), a
    little before or after the loop along the limb: the nodes of the chain
    before its point nearest the head joint (and after its point nearest the
    tail joint) would make the bone run back and forth there.
    """
    for b in state.bones:
        nodes = b.nodes
        if len(nodes) == 1:
            # a single node: kept only where it lies between the two joints
            h, t_ = state.joints[b.head].position, state.joints[b.tail].position
            ht = t_ - h
            u = float((nodes[0] - h) @ ht) / max(float(ht @ ht), 1e-300)
            if not 0.0 < u < 1.0:
                b.nodes = nodes[:0]
            continue
        if len(nodes) < 2:
            continue
        # a foot within _AT_NODE of a segment's end is at that node: a foot a rounding
        # before it would drop the node in one frame and keep it in a turned or scaled one
        _, seg, t, _ = closest_point(nodes, state.joints[b.head].position)
        start = seg + 1 if t > _AT_NODE else seg
        nodes = nodes[start:]
        if len(nodes) >= 2:
            _, seg, t, _ = closest_point(nodes, state.joints[b.tail].position)
            stop = seg + 1 if t < 1 - _AT_NODE else seg + 2
            nodes = nodes[:stop]
        b.nodes = nodes


def follow_drawn_bone(mesh: Mesh, state: State, reference_bones, radii: float) -> None:
    """Let a bone that strays from its part's drawn bone follow the drawn bone.

    The level sets of a part trace the limb's axis where the part is a tube
    around its stroke.  Where the segmentation grew a part beside its stroke
    (a patch on a torso's surface, a strip of a palm), their centroids trace
    the patch instead: when the nodes of a 1-end or 2-end part's bone lie
    farther than ``radii`` local radii (their depth inside the mesh) from
    the part's reference bone, on the median, the bone's nodes move onto the
    reference bone between its two joints, as many as there were and evenly
    spread (the drawn bone, which 4.2.1 puts between the surface layers,
    inside the limb).  A bone of a multiple-end part (from a limb's root to
    the part's junction, which no drawn bone joins) that strays as far from
    the straight line between its joints becomes that straight bone, where
    it stays inside the mesh.  The joints do not move.
    """
    if radii <= 0:
        return
    for b in state.bones:
        if len(b.nodes) == 0:
            continue
        if state.part_kind.get(b.part, 0) > 2:
            # a bone from a limb's root to the part's junction: the straight bone
            # between them, where that stays inside
            h, t = state.joints[b.head].position, state.joints[b.tail].position
            stray = polyline_distances(np.array([h, t]), b.nodes) / np.maximum(
                depth(mesh, b.nodes), 1e-300)
            if np.median(stray) > radii:
                line = h + np.linspace(0, 1, _STRAIGHT_SAMPLES + 2)[1:-1, None] * (t - h)
                if points_inside(mesh, line).all():
                    b.nodes = b.nodes[:0]
            continue
        ref = np.asarray(reference_bones[b.part].points, dtype=np.float64)
        if len(ref) < 2:
            continue
        stray = polyline_distances(ref, b.nodes) / np.maximum(depth(mesh, b.nodes), 1e-300)
        if np.median(stray) <= radii:
            continue
        sa = arc_position(ref, state.joints[b.head].position)
        sb = arc_position(ref, state.joints[b.tail].position)
        # as many nodes as the level sets gave, evenly along the drawn bone
        b.nodes = point_at_arc_length(ref, np.linspace(sa, sb, len(b.nodes) + 2)[1:-1])


def joints_at_drawn_bends(mesh: Mesh, state: State, reference_bones, radii: float,
                          fold_deg: float, drawn_radii: float = 0.0) -> None:
    """Move each joint a bend of the user's stroke placed to the centre of the limb there.

    :func:`.splitting.split_bones` cuts a bone at its point nearest the drawn
    bend (a point of the part's reference bone), which is where the level
    sets run: where they cut the corner the stroke follows (a neck bending
    under a heavy head) that point lies inside the corner, and along the
    limb as much before or after the bend.  Once every joint is placed and
    the bones follow their drawn bones (the inner joints of long limbs keep
    their clearance from the joints as they were found, and a bone whose
    joint now lies on its drawn bone does not start following a stroke drawn
    over another part's front), each such joint still a ``joint`` moves to
    the drawn bend itself where that lies inside, within ``drawn_radii``
    times its own depth of the joint and deeper inside than the joint and
    than the section's centre below: the
    stroke's point is centred in depth (4.2.1), and a section across a bend
    runs obliquely through both its limbs (a thick knee, whose level sets
    cut the inside of its corner).  Otherwise it moves to the centre of the
    mesh's section at the drawn bend's arc position along the reference bone
    (:func:`centred_across`, sought from the joint): the stroke says where
    along the limb, the mesh where across it.  A centre
    farther across than ``radii`` times the joint's depth is a thick
    neighbour's (a torso the section runs into), and one farther from the
    drawn bend than ``radii`` times its own depth (its section's radius) is
    no round limb's around the drawn point (a section across a head and its
    ears): that joint stays, and so does one whose section has no centre,
    unless the joint lies off the limb the user drew: farther from the drawn
    bend than ``radii`` times its depth there, and farther from the centre of
    the section sought from the drawn bend itself (inside the limb, 4.2.1)
    than ``radii`` times that centre's depth, where the smoothing cut the
    corner of an arch (a tail rising from a rump): it moves to that centre.
    Where one bend cut two bones of its part, only the joint nearest that
    centre moves.  The bones' nodes move with the joint (:func:`_move_joint`).
    The other is no articulation: a limb that reaches the body through two
    boundary loops (a leg touching the chest and the neck) has two bones side
    by side down to where they meet (:func:`.part_bones.multiple_end_bones`),
    and the one elbow the user drew cut both, two pivots a fraction of the
    limb's thickness apart that turn the same skin.  It becomes a node of its
    bone again (:func:`_joint_to_node`); where neither moves, the joint
    nearest the drawn bend stays.
    """
    if radii <= 0:
        return
    used = {j for b in state.bones for j in (b.head, b.tail)}
    best = {}  # (part, bend) -> (distance, joint, centre)
    cut = {}  # (part, bend) -> the joints it placed, still joints on a bone
    for j, (k, q) in state.drawn_bends.items():
        joint = state.joints[j]
        if joint.kind != "joint" or j not in used:
            continue
        cut.setdefault((joint.part, k), []).append(j)
        ref = np.asarray(reference_bones[joint.part].points, dtype=np.float64)
        if len(ref) < 2:
            continue
        c = _bend_target(mesh, ref, q, joint.position, radii, drawn_radii)
        if c is None:
            continue
        d = float(np.linalg.norm(c - joint.position))
        if (joint.part, k) not in best or d < best[joint.part, k][0]:
            best[joint.part, k] = (d, j, c)
    for _, j, c in best.values():
        _move_joint(mesh, state, j, c, fold_deg)
    for key, joints in cut.items():
        if len(joints) < 2:
            continue
        if key in best:
            keep = best[key][1]
        else:
            q = state.drawn_bends[joints[0]][1]
            keep = min(joints, key=lambda j: float(np.linalg.norm(state.joints[j].position - q)))
        for j in joints:
            if j != keep:
                _joint_to_node(state, j)


def _joint_to_node(state: State, j: int) -> None:
    """Make joint ``j`` a node of the one bone its two bones become (same part, its
    place kept); it leaves ``state.bends`` and ``state.drawn_bends``.  A joint on
    other than two bones of one part stays."""
    at = [i for i, b in enumerate(state.bones) if j in (b.head, b.tail)]
    if len(at) != 2:
        return
    first, second = (state.bones[i] for i in at)
    if first.part != second.part or first.head == first.tail or second.head == second.tail:
        return
    a = first.nodes if first.tail == j else first.nodes[::-1]
    start = first.head if first.tail == j else first.tail
    c = second.nodes if second.head == j else second.nodes[::-1]
    end = second.tail if second.head == j else second.head
    if start == end:
        return
    merged = Bone(first.part, start, end,
                  np.vstack([a.reshape(-1, 3), state.joints[j].position[None], c.reshape(-1, 3)]))
    state.bones[at[0]] = merged
    del state.bones[at[1]]
    state.bends = [k for k in state.bends if k != j]
    state.drawn_bends.pop(j, None)


def _bend_target(mesh: Mesh, ref: np.ndarray, q: np.ndarray, joint: np.ndarray,
                 radii: float, drawn_radii: float):
    """Where the joint a drawn bend ``q`` placed at ``joint`` goes
    (:func:`joints_at_drawn_bends`), or None where it stays.

    The drawn bend itself where it lies inside, within ``drawn_radii`` of its
    own depth of the joint and at least as deep inside as the joint, and,
    where the section's centre (below) is found, deeper than it: the stroke's
    point lies between the surface layers (4.2.1), centred in depth, and the
    user drew the bend there (4.3), where a section across a bend runs
    obliquely through both its limbs.  Otherwise the centre of the section at
    the bend's arc position, sought from the joint; failing that, the centre
    sought from the drawn bend when the joint lies off the limb drawn there.
    """
    dq = float(depth(mesh, q))
    drawn = (drawn_radii > 0 and points_inside(mesh, q[None])[0]
             and np.linalg.norm(q - joint) <= drawn_radii * dq
             and dq >= float(depth(mesh, joint)))
    s = [arc_position(ref, q)]
    centre, found = centred_across(mesh, ref, s, joint[None], radii)
    c = centre[0]
    if found[0] and np.linalg.norm(c - q) <= radii * depth(mesh, c):
        return q.copy() if drawn and dq > float(depth(mesh, c)) else c
    if drawn:
        return q.copy()
    # the drawn bend lies inside the limb the user drew: its section's centre there,
    # when the joint lies off that limb, farther from the drawn bend and from that
    # centre than the limb is deep there (the smoothing cut the corner of an arch,
    # out of the limb or into a neighbour)
    if np.linalg.norm(joint - q) <= radii * dq:
        return None
    centre, found = centred_across(mesh, ref, s, q[None], radii)
    c = centre[0]
    r = depth(mesh, c)
    if (not found[0] or np.linalg.norm(c - q) > radii * r
            or np.linalg.norm(joint - c) <= radii * r):
        return None
    return c


def inner_joints_centred(mesh: Mesh, state: State, radii: float, fold_deg: float) -> None:
    """Move each inner joint of a long limb to the centre of the limb's section there.

    :func:`.splitting.split_at_inner_joints` places a limb's elbow or knee
    (a waist, a step, a bend, its proportions) on the bone as it ran then:
    where that bone follows the drawn bone (:func:`follow_drawn_bone`), the
    joint lies where the hand drew, off the limb's axis.  The mesh says
    where across the limb its joint is: each such joint still a ``joint``
    moves to the centre of the section through it normal to that bone
    (:func:`centred_across`: no farther than ``radii`` times its depth), its
    nodes with it (:func:`_move_joint`); its place along the limb stays.
    """
    if radii <= 0:
        return
    used = {j for b in state.bones for j in (b.head, b.tail)}
    for j, line in state.inner:
        joint = state.joints[j]
        if joint.kind != "joint" or j not in used:
            continue
        centre, found = centred_across(mesh, line, [arc_position(line, joint.position)],
                                       joint.position[None], radii)
        if found[0]:
            _move_joint(mesh, state, j, centre[0], fold_deg)


def nodes_on_drawn_path(mesh: Mesh, state: State, reference_bones, radii: float,
                        tolerance: float) -> None:
    """Let a bone that strays from its part's drawn bone run along it; joints stay.

    The level sets of a part (6.2.2) are centred in its mass, not on the path
    the user drew: where a part bends under a heavy end (a neck under a head
    with ears), their centroids cut the corner the stroke follows, by a
    local radius or more.  The reference bone is the stroke placed between
    the surface layers (4.2.1), inside the limb.  So once the joints are
    placed, each run of a 1-end or 2-end part's bone's nodes lying farther
    than ``radii`` local radii (their depth inside the mesh) from the
    reference bone is replaced by the reference bone between the arc
    positions of the run's two neighbours (a near node or a joint), see
    :func:`_along_drawn_bone`.  Only a bone one of whose joints lies on the
    reference bone (within as many radii) follows it: a bone whose both
    joints the strokes did not place there (a short stroke drawn on a
    dress's front, between the boundaries of a torso) keeps its level-set
    nodes.  The joints, and so the articulations the rig has, do not change.
    """
    if radii <= 0:
        return
    for b in state.bones:
        if len(b.nodes) == 0 or state.part_kind.get(b.part, 0) > 2:
            continue
        ref = np.asarray(reference_bones[b.part].points, dtype=np.float64)
        if len(ref) < 2:
            continue
        far = polyline_distances(ref, b.nodes) > radii * depth(mesh, b.nodes)
        if not far.any():
            continue
        ends = np.array([state.joints[b.head].position, state.joints[b.tail].position])
        if not np.any(polyline_distances(ref, ends) <= radii * depth(mesh, ends)):
            continue
        b.nodes = _along_drawn_bone(mesh, ref, ends, b.nodes, far, tolerance)


def _along_drawn_bone(mesh: Mesh, ref: np.ndarray, ends: np.ndarray, nodes: np.ndarray,
                      far: np.ndarray, tolerance: float) -> np.ndarray:
    """(M, 3): ``nodes`` (N, 3) with each run of ``far`` (N,) ones replaced by ``ref``'s path.

    A run of far nodes lies between two kept points: a near node, or a joint
    (``ends``: the head and the tail).  It becomes the points of the reference
    bone ``ref`` between the arc positions of those two, in the bone's order:
    as many evenly spread as the run had, and the points of ``ref`` that keep
    the bone within ``tolerance`` local radii of it (Ramer-Douglas-Peucker), so
    every corner and curve the user drew stays on the bone.  (Moving each
    node to its nearest point instead piles the nodes on the two runs of a
    bend and leaves one segment across its inside.)  A new point outside the
    mesh is left out.
    """
    pts = np.vstack([ends[:1], nodes, ends[1:]])
    kept = np.concatenate([[True], ~far, [True]])
    out = []
    k = 0
    while k < len(pts) - 1:
        j = k + 1
        while not kept[j]:
            j += 1
        if j > k + 1:
            s0, s1 = arc_position(ref, pts[k]), arc_position(ref, pts[j])
            lo, hi = min(s0, s1), max(s0, s1)
            path = sub_polyline(ref, lo, hi)
            corners = simplify_polyline(path, tolerance * depth(mesh, path))[1:-1]
            s = np.concatenate([np.linspace(s0, s1, j - k + 1)[1:-1],
                                lo + arc_lengths(path)[corners]])
            new = point_at_arc_length(ref, np.sort(s) if s1 >= s0 else -np.sort(-s))
            out.extend(new[points_inside(mesh, new)])
        if j < len(pts) - 1:
            out.append(pts[j])
        k = j
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def centred_across(mesh: Mesh, line: np.ndarray, s, starts, max_shift: float) -> tuple:
    """The centre of the mesh's cross-section at each arc length ``s`` (K,) of ``line``,
    normal to ``line`` there, found from ``starts`` (K, 3).

    A stroke says *where along* a limb a joint or a bend is, not where across
    it: the reference bone (4.2.1) is centred in depth only, and across the
    screen it lies where the hand drew it, a radius or so off the limb's axis.
    The section through ``line``'s point, normal to ``line`` (its chord over
    the point's depth on each side, the bisector at a bend), keeps the arc
    position.  Its centre is sought from each start moved into that section
    (a joint where the level sets placed it, inside the limb), under
    :func:`~skeletor_core.geometry.surface.centred_in_section`'s guard: no
    farther than ``max_shift`` times the start's depth, so that a section
    running into a thick neighbour cannot pull a joint out of a thin limb.

    Returns
    -------
    centre : (K, 3) float64
        The start itself where ``found`` is False.
    found : (K,) bool
        Whether the start lies inside and its section has a centre, within
        the guard and inside.
    """
    line = np.asarray(line, dtype=np.float64)
    s = np.atleast_1d(np.asarray(s, dtype=np.float64))
    start = np.array(starts, dtype=np.float64).reshape(-1, 3)
    found = np.zeros(len(start), dtype=bool)
    if len(start) == 0 or len(line) < 2:
        return start, found
    p = point_at_arc_length(line, s)
    reach = depth(mesh, p)
    tangent = point_at_arc_length(line, s + reach) - point_at_arc_length(line, s - reach)
    t = tangent / np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
    start = start - np.einsum("ij,ij->i", start - p, t)[:, None] * t  # into the section
    ok = points_inside(mesh, start)
    centre = start.copy()
    if ok.any():
        centre[ok], found[ok] = centred_in_section(mesh, start[ok], tangent[ok], max_shift)
    if found.any():
        found[np.flatnonzero(found)[~points_inside(mesh, centre[found])]] = False
    centre[~found] = start[~found]
    return centre, found


def _move_joint(mesh: Mesh, state: State, j: int, target: np.ndarray,
                fold_deg: float) -> None:
    """Move joint ``j`` to ``target``, its bones' nodes with it, and drop the folds.

    Each node of a bone at ``j`` follows the move fully beside the joint and
    less with its arc length from it, not at all beyond twice the joint's
    depth there or twice the move: a bone keeps its shape, without a spike at
    the moved joint.  Then the nodes beside it that fold back past it go
    (their angle between the joint and the next point below ``fold_deg``: a
    corner of the drawn path the bone followed, beside a joint that moved
    across the limb).
    """
    target = np.asarray(target, dtype=np.float64)
    old = state.joints[j].position
    delta = target - old
    reach = 2.0 * max(float(depth(mesh, target)), float(np.linalg.norm(delta)))
    state.joints[j].position = target.copy()
    for b in state.bones:
        if len(b.nodes) == 0 or j not in (b.head, b.tail):
            continue
        forward = b.head == j
        nodes = b.nodes if forward else b.nodes[::-1]
        if reach > 0:
            s = arc_lengths(np.vstack([old[None], nodes]))[1:]
            nodes = nodes + np.clip(1.0 - s / reach, 0.0, 1.0)[:, None] * delta[None]
        other = state.joints[b.tail if forward else b.head].position
        line = np.vstack([target[None], nodes, other[None]])
        k = 1
        while k < len(line) - 1 and angle_at(line[[0, k, k + 1]], 1) < fold_deg:
            k += 1
        nodes = line[k:-1]
        b.nodes = nodes.copy() if forward else nodes[::-1].copy()


def drop_crowded_nodes(state: State, fraction: float) -> None:
    """Drop bone nodes closer than ``fraction`` of the bone's median spacing to the
    previous point (or to the tail): where a chain was cut at a junction or at the
    end of its stroke, a node can sit right next to a joint, and the kink there is
    too short for the smoothing's distance test to straighten."""
    for b in state.bones:
        if len(b.nodes) == 0:
            continue
        line = state.line(b)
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


def smooth_bones(mesh: Mesh, state: State, params: Params) -> None:
    """4.2.3 smoothing of every bone (the sketch stage's operator), kept inside the mesh.

    Each bone is smoothed with its tips fixed; the nodes that end up outside
    the mesh go back toward where they were until inside and are fixed there,
    and the others are smoothed again (at most ``inside_rounds`` rounds).
    """
    sm = params.smoothing
    lines = [state.line(b) for b in state.bones]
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
    for _round in range(params.skeleton.inside_rounds):
        # every bone on its own, all in one pass (pieces)
        cur = smooth_polyline(pts, angle_deg=sm.angle_deg, step=sm.step, distance=eps,
                              max_iterations=sm.max_iterations, fixed=~free, pieces=sizes)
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
        for frac in _BACK_OFF:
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
