"""Part types (thesis 6.2.2): the ends of every part, and the joints at its boundaries.

The ends of a part are its segment boundaries (shared with another part) and
its open-end boundaries (holes of the mesh) whose perimeter is at least
``open_boundary_min_perimeter`` of the mesh scale; smaller holes (eyes,
Figure 6-3) are ignored, and so are holes the part's reference bone does not
run to (``open_end_needs_bone``).  A part with one end is a *1-end* part, two
ends *2-end*, more *multiple-end*.  Where two parts touch through several
loops, or the parts of a component form a cycle, only the loops of a
spanning tree of the parts count, those that sit best where the two reference
bones meet (:func:`select_boundaries`), so the skeleton is a tree.  The joint
of a segment boundary is where the two parts' bones meet at it
(:func:`boundary_centre`); that of an open end is the loop's centre, or
where the user's drawn bone ends at the hole (:func:`open_end_joint`).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from ..geometry.polylines import (
    arc_lengths,
    arc_position,
    closest_point,
    plane_normal,
    point_at_arc_length,
    polyline_distances,
    unit,
)
from ..geometry.surface import centred_in_section, depth, points_inside
from ..params import SkeletonParams
from ..types import Mesh, Segmentation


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


def select_boundaries(mesh: Mesh, segmentation: Segmentation, parts_here: list,
                      vcomp: np.ndarray, c: int, reference_bones,
                      sp: SkeletonParams, linked: dict | None = None) -> dict:
    """The ends of each part of component ``c``: boundary indices per part.

    Open-end loops shorter than ``open_boundary_min_perimeter`` are dropped,
    and with ``open_end_needs_bone`` so is an open-end loop that the part's
    reference bone does not reach (:func:`_bone_reaches`).  Parts touch in
    more places than their bones connect (two fingers side by side, an arm
    along the chest, a second small loop where a region wrapped round): a
    segment loop counts as a connection when it sits where the two reference
    bones meet, an end of one at the other (Figure 4-9a's adjacent bones: end
    to end, or end to side for a T).  Its score is
    ``min(d_end(p) + d_line(q), d_line(p) + d_end(q))`` for the loop's centre,
    and the loops of a minimum-score spanning tree of the parts are used, so
    the skeleton is a tree connecting every part.  ``linked`` maps a part
    joined to the rest of the rig through another piece of the mesh (its
    stroke meets another's there, :func:`.extract.piece_links`) to what that
    way costs, in the scores' units: the tree may join the part through it
    instead of through a loop scoring worse.
    """
    min_open = sp.open_boundary_min_perimeter * mesh.scale
    needs_bone = sp.open_end_needs_bone
    here = set(parts_here)
    ends = {p: [] for p in parts_here}
    holes = {p: [] for p in parts_here}
    best = {}  # (p, q) -> (score, index)
    for i, b in enumerate(segmentation.boundaries):
        if len(b.loop) == 0 or vcomp[b.loop[0]] != c:
            continue
        if b.kind == "open":
            p = b.parts[0]
            if p in here and b.perimeter >= min_open:
                holes[p].append(i)
            continue
        p, q = b.parts
        if p in here and q in here and p != q:
            key = (min(p, q), max(p, q))
            score = _contact_score(b.centre, reference_bones[key[0]].points,
                                   reference_bones[key[1]].points)
            if key not in best or score < best[key][0]:
                best[key] = (score, i)
    if best:
        keys = sorted(best)
        idx = {p: k for k, p in enumerate(parts_here)}
        rows = [idx[a] for a, _ in keys]
        cols = [idx[b] for _, b in keys]
        sc = np.array([best[k][0] for k in keys])
        n = len(parts_here)
        out = [p for p in parts_here if p in (linked or {})]
        if out:
            # one more node, the rest of the rig, reached through the linked parts
            sc = np.concatenate([sc, [float(linked[p]) for p in out]])
            rows += [idx[p] for p in out]
            cols += [n] * len(out)
            n += 1
        w = sc / max(float(sc.max()), 1e-300) + 1e-6  # > 0: a zero reads as no edge
        g = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        t = minimum_spanning_tree(g).tocoo()
        chosen = {(min(parts_here[a], parts_here[b]), max(parts_here[a], parts_here[b]))
                  for a, b in zip(t.row, t.col) if max(a, b) < len(parts_here)}
        for k in keys:
            if k in chosen:
                i = best[k][1]
                ends[k[0]].append(i)
                ends[k[1]].append(i)
    for p, found in holes.items():
        bone = np.asarray(reference_bones[p].points, dtype=np.float64).reshape(-1, 3)
        segs = [segmentation.boundaries[i].centre for i in ends[p]]
        for i in found:
            if not needs_bone or _bone_reaches(mesh, segmentation.boundaries[i], bone, segs):
                ends[p].append(i)
    for found in ends.values():
        found.sort()
    return ends


def _bone_reaches(mesh: Mesh, boundary, bone, taken=()) -> bool:
    """Whether a reference bone reaches an open-end loop: one of its ends lies
    within the loop's radius plus the local radius (the end's depth) of the
    loop's centre, and no segment boundary of the part (centres ``taken``)
    lies nearer that end (the end is where the part meets its neighbour, and
    the hole beside it, a gap in the surface there, is no end of its own).

    The thesis drops small holes (Figure 6-3) because every open end starts a
    bone; the bone structure is the reference bone's (6.2.2), so a hole the
    user's bone does not run to (the open base of a spike stuck into a body,
    a large gap in a game model's surface) is no end of the part's bone
    either, whatever its size, while an opening at the end of the drawn bone
    (the wrist of the palm in Figure 6-13) still starts one.
    """
    bone = np.asarray(bone, dtype=np.float64).reshape(-1, 3)
    if len(bone) == 0:
        return False
    ends = np.array([bone[0], bone[-1]])
    d = np.linalg.norm(ends - np.asarray(boundary.centre, dtype=np.float64), axis=1)
    reach = d <= boundary.perimeter / (2 * np.pi) + depth(mesh, ends)
    if len(taken):
        nearest = np.linalg.norm(ends[:, None] - np.asarray(taken)[None], axis=2).min(axis=1)
        reach &= nearest >= d
    return bool(np.any(reach))


def open_end_joint(mesh: Mesh, segmentation: Segmentation, bi: int, ends: list, bone,
                   sp: SkeletonParams) -> np.ndarray:
    """The joint of open-end boundary ``bi``: where the part's drawn bone ends at the hole.

    The thesis puts it at the loop's centre (6.2.2, Figure 6-3), on the plane
    of the hole, where the limb's skin stops (a cut-off tail, a wrist without
    a hand); the user who ends the limb's stroke inside, short of the hole,
    says where its last joint is.  A drawn end counts when it lies inside the
    mesh within the loop's radius plus its own depth of the centre, and this
    loop is the nearest of the part's ``ends`` to it (the other end of the
    bone, at a neighbour's boundary, is not the hole's).  The joint is the
    point of the loop's axis (its plane's normal through the centre) at the
    drawn end's depth along it: centred in the limb, where the user stopped.
    Where that point falls outside (a loop cut aslant through a thin limb)
    the drawn end itself is, if at least ``open_end_min_depth`` of the loop's
    radius inside the skin (not a stroke run along the skin past the tip).

    Parameters
    ----------
    mesh : Mesh
    segmentation : Segmentation
    bi : int
        An open-end boundary of ``segmentation``.
    ends : list of int
        The boundaries that are ends of its part (:func:`select_boundaries`).
    bone : (M, 3) float64
        The part's reference bone.
    sp : SkeletonParams

    Returns
    -------
    (3,) float64
    """
    b = segmentation.boundaries[bi]
    centre = np.asarray(b.centre, dtype=np.float64)
    bone = np.asarray(bone, dtype=np.float64).reshape(-1, 3)
    if len(bone) < 2 or len(b.loop) < 3:
        return centre
    radius = b.perimeter / (2 * np.pi)
    tips = bone[[0, -1]]
    centres = np.array([segmentation.boundaries[k].centre for k in ends])
    for tip in tips[np.argsort(np.linalg.norm(tips - centre, axis=1))]:
        gaps = np.linalg.norm(centres - tip, axis=1)
        if ends[int(np.argmin(gaps))] != bi:
            continue
        tip_depth = float(depth(mesh, tip[None])[0])
        if (np.linalg.norm(tip - centre) > radius + tip_depth
                or not points_inside(mesh, tip[None])[0]):
            continue
        normal = plane_normal(mesh.vertices[b.loop])
        on_axis = centre + float((tip - centre) @ normal) * normal
        if points_inside(mesh, on_axis[None])[0]:
            return on_axis
        if tip_depth >= sp.open_end_min_depth * radius:
            return tip.copy()
    return centre


def _contact_score(centre, bone_p, bone_q) -> float:
    """How well a boundary centre sits where two bones meet (0: at an end of both)."""
    centre = np.asarray(centre, dtype=np.float64)[None]

    def d_end(bone):
        return float(min(np.linalg.norm(bone[0] - centre), np.linalg.norm(bone[-1] - centre)))

    def d_line(bone):
        return float(polyline_distances(np.asarray(bone, dtype=np.float64), centre)[0])

    return min(d_end(bone_p) + d_line(bone_q), d_line(bone_p) + d_end(bone_q))


def boundary_centre(mesh: Mesh, boundary, bones, sp: SkeletonParams | None = None,
                    branching=(False, False)) -> np.ndarray:
    """The joint of a segment boundary: where the two parts' bones meet at it.

    The segmentation says which parts meet and roughly where; the joint is
    the centre of the articulation between their bones.  The reference
    bones are the user's statement of where it is (the bone structure of
    6.2.2 is the reference bones'; Figure 4-9a's adjacent bones meet end to
    end, or end to side for a T), and the loop's own centroid is a poor
    centre where three parts meet (the loop is an open chain closed by a
    chord along the surface) or where the cut zig-zags.  So, in order:

    1. *End to end*: when the two bones have ends closer to each other than
       ``joint_meet_radii`` local radii (the depth of their middle inside the
       mesh), the joint is the middle of those two ends (an overshoot of
       both strokes past the joint cancels out), centred in the mesh's
       section across the bisector of the two bones (:func:`_centred_meeting`);
    2. *End to side*: otherwise, the end of one bone nearest the other bone
       (a limb's root on the side of a torso), when it lies within a loop
       radius plus a local radius of the loop.  Where the other part is a
       torso (``branching``: three or more ends), the end lies beside its
       bone (its foot on that bone at least ``side_root_radii`` local radii,
       the end's depth, from the bone's ends: a T, not two bones meeting end
       to end with a gap) and the end is near the skin (the centre of the
       limb's section through it, across the limb's bone, at least
       ``meeting_centre_depth_gain`` times as deep), the user started the
       stroke on the torso's skin: the joint is that centre, or the point
       toward it as far from the end as the torso's bone is
       (:func:`_centred_root`);
    3. otherwise the point where one of the two parts' bones crosses the
       loop's least-squares plane nearest the loop's centroid (within a
       loop radius of it), or the centroid itself; but when that point lies
       at the surface (less than ``surface_loop_depth`` as deep as the end
       of rule 2: the loop of a patch grown on a body's side, no cut across
       a limb), the end of rule 2.

    Parameters
    ----------
    mesh : Mesh
    boundary : Boundary
        A segment boundary.
    bones : sequence of (N, 3) float64
        The reference bones of its two parts.
    sp : SkeletonParams, optional
    branching : pair of bool
        Whether each of the two parts has three or more ends (a torso).

    Returns
    -------
    (3,) float64
    """
    sp = sp or SkeletonParams()
    centre = np.asarray(boundary.centre, dtype=np.float64)
    pts = mesh.vertices[boundary.loop]
    bones = [np.asarray(b, dtype=np.float64).reshape(-1, 3) for b in bones]
    radius = boundary.perimeter / (2 * np.pi)
    side_end = None
    if len(bones) == 2 and all(len(b) for b in bones):
        ea = np.array([bones[0][0], bones[0][-1]])
        eb = np.array([bones[1][0], bones[1][-1]])
        gap = np.linalg.norm(ea[:, None] - eb[None], axis=2)
        i, k = np.unravel_index(int(np.argmin(gap)), gap.shape)
        mid = 0.5 * (ea[i] + eb[k])
        if gap[i, k] <= sp.joint_meet_radii * depth(mesh, mid):
            return _centred_meeting(mesh, mid, bones[0] if i == 1 else bones[0][::-1],
                                    bones[1] if k == 0 else bones[1][::-1], sp)
        best, best_d, limb, torso = None, np.inf, None, None
        for k, (own, other) in enumerate(((ea, bones[1]), (eb, bones[0]))):
            for n, e in enumerate(own):
                d = closest_point(other, e)[3]
                if d < best_d:
                    best, best_d = e, d
                    limb = bones[k] if n == 0 else bones[k][::-1]  # starts at the end
                    torso = other if branching[1 - k] else None
        if best is not None and len(pts):
            to_loop = float(np.linalg.norm(pts - best, axis=1).min())
            best_depth = depth(mesh, best)
            if to_loop <= radius + best_depth:
                if torso is not None and sp.side_root_radii > 0 and \
                        _foot_inside(torso, best) >= sp.side_root_radii * best_depth:
                    return _centred_root(mesh, best, limb, sp, best_d)
                return best.copy()
            side_end = (best.copy(), best_depth)
    point = _cut_centre(centre, pts, bones, radius)
    # a loop whose centre lies at the surface (a patch grown on a body's side, not a
    # cut across a limb) has no cross-section to centre a joint in: the stroke end
    # facing the other part is the better statement of the joint
    if side_end is not None and depth(mesh, point) < sp.surface_loop_depth * side_end[1]:
        return side_end[0]
    return point


def _centred_meeting(mesh: Mesh, point, arriving, leaving, sp: SkeletonParams) -> np.ndarray:
    """The point where two bones meet end to end, centred in the mesh's section.

    ``arriving`` ends at the meeting and ``leaving`` starts there; the section
    is normal to the bisector of their directions there (over a local radius
    or two of each), as a bent limb's cross-section at its joint is.  The
    point moves only when the centre lies farther than ``meeting_centre_radii``
    local radii from it, and no farther than ``meeting_centre_max_shift``
    unless the centre lies at least ``meeting_centre_depth_gain`` times as
    deep: strokes that cut a bend's inside corner run near the surface, and
    their centre is deep inside.  Where a limb leaves a torso at an angle (up
    the chest to the shoulder and out along the arm, the elephant's; up a
    dress from the pelvis to both shoulders, 8184's), the section across the
    bisector is the torso's, and its centre, well away from a point already
    inside, is no joint.
    """
    r = max(float(depth(mesh, point)), 1e-12 * mesh.scale)
    d_in = arriving[-1] - _point_back(arriving[::-1], 2.0 * r)
    d_out = _point_back(leaving, 2.0 * r) - leaving[0]
    normal = unit(d_in) + unit(d_out)
    if np.linalg.norm(normal) <= 1e-9:
        return point
    # a centre far off and no deeper is a torso's section's, not the bend's
    centred, found = centred_in_section(mesh, point[None], normal[None],
                                        sp.meeting_centre_max_shift,
                                        sp.meeting_centre_depth_gain)
    # within the noise of the drawing (the ray middles are centred in depth already),
    # the strokes' point stands; a point well off the centre (strokes cut the inside
    # corner of a bend) moves to it
    if not found[0] or float(np.linalg.norm(centred[0] - point)) <= sp.meeting_centre_radii * r:
        return point
    return centred[0]


def _foot_inside(bone: np.ndarray, point) -> float:
    """How far the foot of ``point`` on ``bone`` lies from the nearer of the bone's ends
    (along it)."""
    if len(bone) < 2:
        return 0.0
    s = arc_position(bone, point)
    return float(min(s, arc_lengths(bone)[-1] - s))


def _centred_root(mesh: Mesh, point, limb: np.ndarray, sp: SkeletonParams,
                  reach: float = np.inf) -> np.ndarray:
    """A limb's root stroked on a torso's skin, moved to the centre of the limb's section.

    ``limb`` is the limb's drawn bone, starting at ``point``; the section is
    normal to its direction over two local radii.  The point moves only when
    that centre lies at least ``meeting_centre_depth_gain`` times as deep as
    the point (the stroke ran near the skin) and farther than
    ``meeting_centre_radii`` local radii from it, as at a meeting end to end
    (:func:`_centred_meeting`); and it moves toward that centre no farther
    than ``reach`` (the torso's bone's distance: a limb's root lies between
    the skin and the body's bone, a hip not past the spine, where a slanted
    section's centre can lie).
    """
    r = max(float(depth(mesh, point)), 1e-12 * mesh.scale)
    direction = _point_back(limb, 2.0 * r) - limb[0]
    if np.linalg.norm(direction) <= 1e-9 * r:
        return point.copy()
    # max_shift 0: only a centre that deep is taken, however far
    centred, found = centred_in_section(mesh, point[None], unit(direction)[None], 0.0,
                                        sp.meeting_centre_depth_gain)
    shift = float(np.linalg.norm(centred[0] - point))
    if not found[0] or shift <= sp.meeting_centre_radii * r:
        return point.copy()
    if shift > reach:
        return point + (centred[0] - point) * (reach / shift)
    return centred[0]


def _point_back(line: np.ndarray, s: float) -> np.ndarray:
    """The point of a polyline at arc length ``s`` from its start (its end if shorter)."""
    return point_at_arc_length(line, s) if len(line) > 1 else line[0]


def _cut_centre(centre, pts, bones, radius) -> np.ndarray:
    """Where a bone crosses the loop's plane nearest its centroid (within a loop
    radius), or the centroid."""
    if len(pts) < 3:
        return centre
    normal = plane_normal(pts)
    best, best_d = None, radius
    for bone in bones:
        sd = (bone - centre) @ normal
        cross = np.flatnonzero((sd[:-1] * sd[1:] <= 0) & (sd[:-1] != sd[1:]))
        for i in cross:
            x = bone[i] + (sd[i] / (sd[i] - sd[i + 1])) * (bone[i + 1] - bone[i])
            d = float(np.linalg.norm(x - centre))
            if d < best_d:
                best, best_d = x, d
    return centre if best is None else best
