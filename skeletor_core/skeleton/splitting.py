"""Joints inside a part (thesis 6.2.3): the Douglas-Peucker split, folds, short bones.

Douglas-Peucker (4.3 as used in 6.2.3) on the bones of 1-end and 2-end
parts: where a bone bends by more than ``dp_split_angle_deg`` a node becomes
a joint (the ankle of Figure 4-8), and so does the bone's point nearest a
bend of the part's stroke on the screen sharper than ``dp_stroke_angle_deg``
(the elbow of an arm stroked in one go, :func:`stroke_bends`), unless a piece
would be shorter than ``dp_min_piece_radii`` local radii or the bone folds
back on itself (:func:`split_bones`).  Nodes where a bone still kinks sharper
than the DP angle within one node are dropped (:func:`drop_folds`), and a
bone between two articulations shorter than ``min_bone_radii`` local radii is
collapsed into one joint (:func:`collapse_short_bones`).  A Douglas-Peucker
joint is an articulation inside a part's bone: its kind is ``joint``, as a
tapped joint's (``skeletor-report/1``).  So is an inner joint of a long limb
where its section narrows or a thick part ends (:func:`inner_joints`: the
elbow of a straight arm stroked in one go), added once every limb has its
own root joint (:func:`split_at_inner_joints`), a finger's knuckles past a flat
palm, and, where the mesh says nothing, an arm's or a leg's joint halfway along
it (its proportions).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..geometry.polylines import (
    angle_at,
    arc_lengths,
    arc_position,
    douglas_peucker_split,
    insert_nearest,
    point_at_arc_length,
    polyline_distances,
    polyline_length,
    ray_closest,
)
from ..geometry.surface import depth, points_inside, section_flatness, section_radii
from ..params import Params
from ..types import Mesh
from .state import Bone, State

_KIND_RANK = {"junction": 3, "boundary": 2, "joint": 2, "end": 1}
# the most samples of one bone's section-radius profile (bounds the rays cast per bone)
_MAX_SAMPLES = 400

#: Lengths closer than this (a fraction of Mesh.scale) are one length to
#: :func:`collapse_short_bones`'s order: a tolerance of rounding (this project's own).
_EQUAL_LENGTH = 1e-9
#: Where :func:`centreline_turn` looks, as fractions of its reach
#: (``stroke_bend_turn_reach_radii``) before and after the bone's point nearest a bend.
_TURN_STEPS = (-1.0, -0.5, 0.0, 0.5, 1.0)


def stroke_bends(mesh: Mesh, reference_bones, strokes, params: Params,
                 chained=None, lines=None) -> dict:
    """Where the user's strokes bend, per part: the joints a stroke along a
    limb chain asks for inside one part.

    A stroke drawn along a whole limb chain bends where the user saw the
    limb bend (an elbow or a knee bent by a few tens of degrees), which the
    100 degrees of 4.3, meant to cut a stroke into separate parts, do not
    see.  Douglas-Peucker (4.3) at the gentler ``dp_stroke_angle_deg`` finds
    them.  On the screen stroke itself where the strokes are given: the
    drawing is free there of the depth noise of the projection and of the
    rounding of the 4.2.3 smoothing and the 4.5 merging; a bend's ray is
    then taken to the nearest point of the part's reference bone, kept when
    the ray passes within ``stroke_bend_radii`` local radii of it.  A bend
    that lies no farther from the chord of its neighbours than
    ``stroke_bend_min_jitter`` times the stroke's own zigzag
    (:func:`bend_offsets`, :func:`stroke_jitter`) is the wobble of the hand,
    not a joint.  A weak bend, no farther than ``stroke_bend_strong_jitter``
    times that zigzag, is one only where the mesh agrees: where the part's
    skeleton bone (``lines``: part -> the polylines of its bones, the level-set
    centreline of 6.2.2) turns by at least ``stroke_bend_centre_turn_deg``
    near its point nearest the bend (:func:`centreline_turn`); the wobble of
    a hand over a straight limb leaves that centreline straight.  Without
    strokes the reference bone's own bends are used.  A part whose drawn
    bone continues another stroke's end to end (:func:`chained_parts`) has
    none: that user starts a new stroke at each joint.  ``chained`` gives those
    parts where the caller has them already.

    Returns
    -------
    dict
        Part index -> (K, 3) float64 bend points (parts without bends absent).
    """
    sp = params.skeleton
    angle = sp.dp_stroke_angle_deg
    if angle <= sp.dp_split_angle_deg:
        return {}
    frac = params.topology.min_piece_fraction
    if chained is None:
        chained = chained_parts(mesh, reference_bones, sp.chain_meet_radii)
    out = {}
    for p, rb in enumerate(reference_bones):
        ref = np.asarray(rb.points, dtype=np.float64)
        if len(ref) < 2 or p in chained:
            continue
        found = []
        if strokes is None:
            if len(ref) >= 3:
                found = [ref[a] for a, _ in douglas_peucker_split(ref, angle, frac)[1:]]
        else:
            drawn = []  # (bend point on the drawn bone, stroke)
            for si in rb.strokes:
                if not 0 <= si < len(strokes):
                    continue
                st = strokes[si]
                pts = np.asarray(st.points, dtype=np.float64)
                if len(pts) < 3:
                    continue
                flat = np.column_stack([pts, np.zeros(len(pts))])
                idx = [a for a, _ in douglas_peucker_split(flat, angle, frac)[1:]]
                wobble = stroke_jitter(pts, idx)
                offsets = bend_offsets(pts, idx)
                keep = [k for k, dev in enumerate(offsets)
                        if dev > sp.stroke_bend_min_jitter * wobble]
                if not keep:
                    continue
                weak = [offsets[k] <= sp.stroke_bend_strong_jitter * wobble for k in keep]
                origins, dirs = st.camera.rays(pts[[idx[k] for k in keep]])
                for o, d, w in zip(origins, dirs, weak):
                    q, dist = ray_closest(ref, o, d)
                    if dist > sp.stroke_bend_radii * depth(mesh, q):
                        continue
                    if w and lines is not None and sp.stroke_bend_centre_turn_deg > 0:
                        turn = centreline_turn(mesh, lines.get(p, ()), q,
                                               sp.stroke_bend_turn_chord_radii,
                                               sp.stroke_bend_turn_reach_radii)
                        if turn is not None and turn < sp.stroke_bend_centre_turn_deg:
                            continue
                    drawn.append((q, si))
            found = one_bend_per_place(mesh, ref, drawn, sp.stroke_bend_merge_radii)
        if found:
            out[p] = np.array(found)
    return out


def centreline_turn(mesh: Mesh, lines, q, chord: float = 1.0, reach: float = 0.5):
    """How far the skeleton bone nearest ``q`` turns near there, in degrees.

    Of the polylines ``lines`` (a part's bones) the one passing nearest the
    point ``q``; at its point nearest ``q``, and at points half and all of
    ``reach`` section radii (:func:`~skeletor_core.geometry.surface.section_radii`
    across the bone there, the depth where that has no value) before and
    after it, the angle between the chords to the bone's points ``chord``
    radii before and after (each cut short at the bone's ends): the largest
    (``stroke_bend_turn_chord_radii``, ``stroke_bend_turn_reach_radii``).  A
    stroke's bend lands up to half a radius from the limb's bend (the hand's
    wobble moves it).  ``None`` (no evidence) when there is no bone, or every
    such point lies within half a chord of an end.
    """
    best = None
    for line in lines:
        line = np.asarray(line, dtype=np.float64)
        if len(line) < 2:
            continue
        d = float(polyline_distances(line, q[None])[0])
        if best is None or d < best[0]:
            best = (d, line)
    if best is None:
        return None
    line = best[1]
    total = polyline_length(line)
    if total <= 0:
        return None
    s0 = arc_position(line, q)
    eps = 1e-3 * total
    at = point_at_arc_length(line, np.array([s0]))
    tangent = (point_at_arc_length(line, np.array([min(total, s0 + eps)]))
               - point_at_arc_length(line, np.array([max(0.0, s0 - eps)])))
    r = float(section_radii(mesh, at, tangent)[0])
    if not np.isfinite(r) or r <= 0:
        r = float(depth(mesh, at)[0])
    turns = []
    c = chord * r
    for s in s0 + reach * r * np.array(_TURN_STEPS):
        a, b = max(0.0, s - c), min(total, s + c)
        if not 0.0 <= s <= total or s - a < 0.5 * c or b - s < 0.5 * c:
            continue
        p = point_at_arc_length(line, np.array([a, s, b]))
        u, v = p[1] - p[0], p[2] - p[1]
        den = float(np.linalg.norm(u) * np.linalg.norm(v))
        if den > 0:
            turns.append(float(np.degrees(np.arccos(np.clip(float(u @ v) / den, -1.0, 1.0)))))
    return max(turns) if turns else None


def one_bend_per_place(mesh: Mesh, ref: np.ndarray, bends: list, radii: float) -> list:
    """The bends of a part's strokes, those of different strokes at one place made one.

    A limb drawn over twice (the strokes merged into one reference bone, 4.4)
    bends twice at its elbow, once in each stroke, a little apart: one
    articulation seen twice, best placed between the two marks.  Bends of
    different strokes (``bends``: (point on the drawn bone ``ref``, stroke)
    pairs) that lie within ``radii`` local radii (the first one's depth) of
    each other along ``ref`` are one bend, at their mean arc position; a
    stroke's own bends, and bends farther apart, stay as they are.

    Returns
    -------
    list of (3,) float64
    """
    if radii <= 0 or len({s for _, s in bends}) < 2:
        return [q for q, _ in bends]
    arc = [arc_position(ref, q) for q, _ in bends]
    order = np.argsort(arc, kind="stable")
    out, group, strokes, reach = [], [], set(), 0.0
    for k in order:
        q, s = bends[k]
        if group and s not in strokes and arc[k] - arc[group[0]] <= reach:
            group.append(k)
            strokes.add(s)
            continue
        if group:
            out.append(_mean_bend(ref, bends, arc, group))
        group, strokes, reach = [k], {s}, radii * float(depth(mesh, q))
    out.append(_mean_bend(ref, bends, arc, group))
    return out


def _mean_bend(ref, bends, arc, group):
    if len(group) == 1:
        return bends[group[0]][0]
    return point_at_arc_length(ref, float(np.mean([arc[k] for k in group])))


def bend_offsets(points, cuts) -> np.ndarray:
    """How far each cut of a polyline lies from the chord of the cuts beside it.

    ``cuts`` are inner point indices in order (Douglas-Peucker's split
    points); the chord of cut ``k`` runs from the cut before it (or the first
    point) to the one after it (or the last point).

    Returns
    -------
    (K,) float64
        In the units of ``points``.
    """
    p = np.asarray(points, dtype=np.float64)
    ends = [0, *cuts, len(p) - 1]
    return np.array([polyline_distances(p[[ends[k - 1], ends[k + 1]]], p[ends[k]])[0]
                     for k in range(1, len(ends) - 1)], dtype=np.float64)


def stroke_jitter(points, cuts=()) -> float:
    """The wobble of a drawn polyline: the median length of its second differences.

    A steady hand's stroke, smooth at its sampling, gives about 0 (a pixel at
    most, from rounding); a careful but shaky one gives the size of its
    zigzag (15930's head stroke: 2 pixels).  The second differences at the
    ``cuts`` (inner point indices: the bends being judged) are left out:
    they hold the bend's own turn, and a sparse stroke (3 points: its one
    second difference is twice its elbow's offset) would otherwise never
    keep its bend.  0 when no second difference is left.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return 0.0
    second = np.linalg.norm(np.diff(p, 2, axis=0), axis=1)
    keep = np.ones(len(second), dtype=bool)
    cut = np.asarray(cuts, dtype=np.int64) - 1  # second difference k is centred on point k + 1
    keep[cut[(cut >= 0) & (cut < len(second))]] = False
    if not keep.any():
        return 0.0
    return float(np.median(second[keep]))


def chained_parts(mesh: Mesh, reference_bones, radii: float, ratio: float = 0.0,
                  twice: float = 0.0, floor: float = 0.0) -> set:
    """The parts whose drawn bone continues another stroke's end to end.

    Where the drawn bones of two strokes meet end to end (their ends closer
    than ``radii`` local radii, the ends' depth, and no third bone's end that
    near: a knee, not a pelvis where a torso and two legs start), the user
    started a new stroke at a joint (4.2's bones drawn one by one, Figure
    4-9a's adjacent bones): such a user draws a stroke per bone, and a bend
    inside either stroke is the wobble of the hand, not a joint.  With a
    ``ratio``, the two ends need only be each other's nearest, with every
    third bone's end at least ``ratio`` times as far from them as they are
    apart: a thick limb's short bones put a knee's third end within a few
    radii.  Two bones meeting at both ends are one limb drawn twice (without
    a ratio: both within reach; with one: another pair of their ends within
    ``twice`` times the gap, as a second stroke drawn back the other way
    puts its far ends), and the pieces of one stroke (split by the
    projection or Douglas-Peucker) no new stroke.  With a ratio the gap
    counts as at least ``floor`` local radii: ends that coincide are one
    point, and a third end beside them makes it a pelvis.

    Parameters
    ----------
    mesh : Mesh
    reference_bones : sequence of ReferenceBone
    radii : float
        ``params.skeleton.chain_meet_radii``; 0: none is chained.
    ratio, twice, floor : float
        ``junction_meet_ratio``, ``junction_twice_ratio`` and
        ``junction_meet_floor_radii``; a ratio of 0 is the test without one.

    Returns
    -------
    set of int
        Part indices (into ``reference_bones``).
    """
    if radii <= 0:
        return set()
    ends, owner = [], []
    for p, rb in enumerate(reference_bones):
        ref = np.asarray(rb.points, dtype=np.float64)
        if len(ref) >= 2:
            ends += [ref[0], ref[-1]]
            owner += [p, p]
    if len(ends) < 4:
        return set()
    ends = np.array(ends)
    owner = np.array(owner)
    first = np.arange(len(ends)) % 2 == 0  # the end where the stroke starts
    radius = depth(mesh, ends)
    reach = radii * radius
    gap = np.linalg.norm(ends[:, None] - ends[None], axis=2)
    gap[owner[:, None] == owner[None]] = np.inf
    near = gap <= np.maximum(reach[:, None], reach[None])
    mate = np.argmin(gap, axis=1)
    out = set()
    for i in range(len(ends)):
        if ratio > 0:
            j = int(mate[i])
            a, b = owner[i], owner[j]
            apart = max(gap[i, j], floor * max(radius[i], radius[j]))
            third = np.minimum(gap[i], gap[j])[(owner != a) & (owner != b)]
            if (mate[j] != i or not near[i, j] or first[i] == first[j]
                    or (third.size and third.min() < ratio * apart)):
                continue
            # a limb drawn twice meets at both ends: another pair of its ends as close, to
            # within ``twice`` (not reach: a thick limb's far end lies within a few radii)
            # (i ^ 1: the other end of i's bone, the ends come in pairs)
            if np.any(gap[[i, i ^ 1, i ^ 1], [j ^ 1, j, j ^ 1]] <= twice * apart):
                continue
        else:
            # the one end near it (not its nearest: the reach is the larger end's depth)
            mates = np.flatnonzero(near[i])
            if len(mates) != 1 or np.count_nonzero(near[mates[0]]) != 1:
                continue
            j = int(mates[0])
            a, b = owner[i], owner[j]
            if np.count_nonzero(near[owner == a][:, owner == b]) > 1:
                continue  # a limb drawn twice meets at both ends
        if set(reference_bones[a].strokes) & set(reference_bones[b].strokes):
            continue
        out.add(int(a))
    return out


def inner_joints(mesh: Mesh, state: State, params: Params) -> dict:
    """Where the mesh says a long limb bone articulates: its waists, steps and bends.

    A limb stroked in one go (shoulder to hand) is one part with one bone,
    and neither the 100 degrees of 4.3 nor a straight stroke puts its elbow
    on it.  The mesh may, along the profile of the section radius across the
    bone (:func:`~skeletor_core.geometry.surface.section_radii`), measured
    over ``inner_window_radii`` radii (the profile's lower quartile, the
    limb's own thickness) on each side of a point: where it narrows (least
    there and ``inner_narrowing`` below the largest on each side: an elbow's
    or a knee's waist; one only ``inner_limb_narrowing`` below them where
    the limb's proportions expect an elbow or a knee, within
    ``inner_limb_tolerance`` of ``inner_limb_fraction`` along it: a tapering
    limb narrows little there; or there ``inner_narrowing`` below one side and
    only ``inner_knee_narrowing`` below the other: a knee between a thick thigh
    and a calf barely thicker than it; on any bone looked at, unlike the proportions
    joint below, since the waist is the mesh's own evidence and the
    proportions only say where a shallow one counts), where a thick part ends (``inner_step``: a palm
    giving way to a finger, the thick side never toward a free end), or
    where the bone turns by more than ``inner_bend_deg``.  A long thin digit
    beyond a step out of a flat part (a finger past the palm) gets its two
    knuckles (:func:`_digit_joints`).  Where the mesh
    says nothing, a limb's proportions do (Pinocchio's prior, Baran and
    Popovic 2007): the bone that ends at the free end of a limb on a torso
    (a part with three or more ends), at most ``inner_limb_max_radii`` radii
    long (an arm or a leg, not a tail or a finger), gets a joint at
    ``inner_limb_fraction`` of it unless one lies near there already
    (``inner_limb_tolerance``).  The bone starts at the limb's root joint
    (the joint is its elbow or knee) or, where a stroke bend or a waist
    already split the limb, at that joint (the new joint then often marks a
    wrist or an ankle); not where the user
    drew a stroke per bone (:func:`chained_parts`).  Only the bones of
    1-end and 2-end parts at least ``inner_min_length_radii`` times as long
    as they are thick are looked at.  :func:`split_at_inner_joints` makes
    the joints; where the user taps such a bone, the taps say where its
    joints are instead (the edits make these guesses nodes,
    :mod:`.edits`).

    Returns
    -------
    dict
        Index into ``state.bones`` -> ``(points, clearance)``: (K, 3) float64 points on
        that bone, and (K,) how far along it each must lie from the bone's ends and
        its other joints.
    """
    sp = params.skeleton
    if (sp.inner_narrowing <= 0 and sp.inner_bend_deg <= 0 and sp.inner_step <= 0
            and sp.inner_limb_max_radii <= 0):
        return {}
    limbs = _limbs_on_body(state) - state.chained if sp.inner_limb_max_radii > 0 else set()
    out = {}
    for i, b in enumerate(state.bones):
        if state.part_kind.get(b.part, 0) > 2:
            continue
        line = state.line(b)
        arc = arc_lengths(line)
        total = float(arc[-1])
        if total <= 0:
            continue
        # a first look at the thickness, then samples a quarter radius apart
        coarse = point_at_arc_length(line, np.linspace(0.0, total, 9))
        r0 = section_radii(mesh, coarse, np.gradient(coarse, axis=0))
        r0 = float(np.nanmin(r0)) if np.isfinite(r0).any() else np.nan
        if not np.isfinite(r0) or r0 <= 0 or total < sp.inner_min_length_radii * r0:
            continue
        n = int(np.clip(np.ceil(total / (0.25 * r0)), 8, _MAX_SAMPLES))
        s = np.linspace(0.0, total, n + 1)
        pts = point_at_arc_length(line, s)
        tangent = point_at_arc_length(line, s + 0.5 * r0) - point_at_arc_length(line, s - 0.5 * r0)
        radius = section_radii(mesh, pts, tangent)
        rm = float(np.nanpercentile(radius, 25)) if np.isfinite(radius).any() else np.nan
        if not np.isfinite(rm) or rm <= 0 or total < sp.inner_min_length_radii * rm:
            continue
        reach = sp.inner_window_radii * rm
        clear = {}  # sample -> how far it must lie from the bone's joints
        if sp.inner_narrowing > 0:
            clear.update(dict.fromkeys(_waists(s, radius, reach, sp.inner_narrowing),
                                       sp.inner_clearance_radii * rm))
        if 0 < sp.inner_limb_narrowing < sp.inner_narrowing:
            free = (state.joints[b.head].kind == "end", state.joints[b.tail].kind == "end")
            shallow = _waists(s, radius, reach, sp.inner_limb_narrowing)
            if 0 < sp.inner_knee_narrowing < sp.inner_limb_narrowing:
                # a knee: a waist as deep as inner_narrowing below the thigh, and only
                # inner_knee_narrowing below the calf, which may be short (the ankle
                # within reach, narrower than the knee)
                shallow += _waists(s, radius, reach, sp.inner_knee_narrowing,
                                   sp.inner_narrowing, prominent=True)
            for k in sorted(set(shallow)):
                if (_near_limb_fraction(s[k] / total, free, sp.inner_limb_fraction,
                                        sp.inner_limb_tolerance)
                        and all(abs(s[k] - s[j]) > reach for j in clear)):
                    clear[k] = sp.inner_clearance_radii * rm
        if sp.inner_bend_deg > 0:
            clear.update(dict.fromkeys(_bends(line, s, reach, sp.inner_bend_deg),
                                       sp.inner_clearance_radii * rm))
        if sp.inner_step > 0:
            # a limb thins away from the body: the thick side is the one not at a free end
            # (either, on a bone free at both ends)
            free = (state.joints[b.head].kind == "end", state.joints[b.tail].kind == "end")
            if all(free):
                free = (False, False)
            steps = _steps(s, radius, reach, sp.inner_step, free)
            for k in steps:
                clear.setdefault(k, sp.inner_step_clearance_radii * rm)
        else:
            steps = []
        found = sorted(clear)
        points, gaps = pts[found], [clear[k] for k in found]
        digits = (_digit_joints(mesh, state, b, line, s, radius, steps, found, rm, sp)
                  if sp.inner_digit_min_radii > 0 and steps else [])
        if digits:
            points = np.vstack([points, point_at_arc_length(line, np.asarray(digits))])
            gaps += [sp.inner_clearance_radii * rm] * len(digits)
        if b.part in limbs:
            # a point too near the bone's ends to become a joint there
            # (split_at_inner_joints' clearance: a step by the limb's root) stands in for no
            # elbow or knee
            kept = [float(s[k]) for k in found if clear[k] <= s[k] <= total - clear[k]]
            at = _limb_joint(state, b, kept + digits, sp.inner_limb_fraction,
                             sp.inner_limb_tolerance, total, rm,
                             sp.inner_limb_max_radii)
            if at is not None:
                points = np.vstack([points, point_at_arc_length(line, np.array([at]))])
                gaps.append(sp.inner_clearance_radii * rm)
        if len(points):
            # a waist outside the mesh is the bone leaving a thin shell, not a limb's
            ok = points_inside(mesh, points)
            if ok.any():
                out[i] = (points[ok], np.array(gaps)[ok])
    return out


def _digit_joints(mesh: Mesh, state: State, b: Bone, line, s, radius, steps, found, rm,
                  sp) -> list:
    """Arc lengths along bone ``b`` (``line``, sampled at ``s`` with section radii
    ``radius``; ``rm`` their lower quartile) of a digit's inner joints.

    A finger leaves a flat palm at a step of the section (:func:`_steps` at the
    sample indices ``steps``) and runs on long and thin, with no waist at its
    knuckles: the rest of the bone beyond the step, toward its one free end,
    ``inner_digit_min_radii`` to ``inner_digit_max_radii`` of its own section
    radii long, gets joints at ``inner_digit_near`` and ``inner_digit_far`` of
    it, where the section ``inner_window_radii`` before the step is at least
    ``inner_digit_flatness`` times as wide as thick (a palm, not a thigh before
    a shin; read from the rays that hit where a few leave through a hole,
    ``flatness_min_hits``) and the mesh (``found``) gives the rest no joint of its
    own.  Steps
    within ``inner_step_clearance_radii`` of the bone's root are the body the
    limb leaves (a flat torso by an arm's shoulder), not a palm.
    """
    free = [state.joints[j].kind == "end" for j in (b.head, b.tail)]
    if sum(free) != 1:
        return []
    total = float(s[-1])
    # a step by the bone's root is the body the limb leaves (a flat torso's side where an
    # arm stroked from just inside it starts), no palm of its own: as far from the root
    # as a step joint must lie
    root = 0.0 if free[1] else total
    reach = sp.inner_step_clearance_radii * rm
    steps = [k for k in steps if abs(s[k] - root) > reach]
    if not steps:
        return []
    # the step nearest the free end: where the digit starts
    k = max(steps, key=lambda k: s[k]) if free[1] else min(steps, key=lambda k: s[k])
    start = float(s[k])
    rest = (s > start) if free[1] else (s < start)
    length = total - start if free[1] else start
    r = radius[rest]
    if not np.isfinite(r).any() or length <= 0:
        return []
    rd = float(np.nanpercentile(r, 25))
    if not (sp.inner_digit_min_radii * rd <= length <= sp.inner_digit_max_radii * rd):
        return []
    # the mesh says where the digit's joints are
    if any((s[j] > start + sp.inner_clearance_radii * rd) if free[1]
           else (s[j] < start - sp.inner_clearance_radii * rd) for j in found):
        return []
    sign = 1.0 if free[1] else -1.0
    # the part the digit leaves is flat (a palm)
    back = np.array([start - sign * sp.inner_window_radii * rm])
    back = np.clip(back, 0.0, total)
    tangent = (point_at_arc_length(line, back + 0.5 * rm)
               - point_at_arc_length(line, back - 0.5 * rm))
    flat = section_flatness(mesh, point_at_arc_length(line, back), tangent,
                            min_hits=sp.flatness_min_hits)
    if not flat[0] >= sp.inner_digit_flatness:
        return []
    return [start + sign * f * length for f in (sp.inner_digit_near, sp.inner_digit_far)]


def _limbs_on_body(state: State) -> set:
    """The 1-end and 2-end parts that meet a multiple-end part (a torso) at a joint."""
    parts_at = {}
    for b in state.bones:
        for j in (b.head, b.tail):
            parts_at.setdefault(j, set()).add(b.part)
    out = set()
    for ps in parts_at.values():
        if any(state.part_kind.get(q, 0) > 2 for q in ps):
            out |= {q for q in ps if state.part_kind.get(q, 0) <= 2}
    return out


def _limb_joint(state: State, b: Bone, found, fraction: float, tolerance: float,
                total: float, radius: float, max_radii: float):
    """The arc length along a limb bone where its elbow or knee goes: ``fraction`` of
    it from its root joint toward its one free end, where the bone is at most
    ``max_radii`` times ``radius`` long and none of the arc lengths ``found`` lies
    within ``tolerance`` (a fraction of the bone) of that place; else None."""
    free = [state.joints[j].kind == "end" for j in (b.head, b.tail)]
    if sum(free) != 1 or total > max_radii * radius:
        return None
    at = fraction * total if free[1] else (1.0 - fraction) * total
    if any(abs(f - at) <= tolerance * total for f in found):
        return None
    return at


def _near_limb_fraction(t: float, free, fraction: float, tolerance: float) -> bool:
    """Whether ``t`` (a fraction of a bone from its head) lies within ``tolerance`` of
    ``fraction`` measured from the bone's root end: the end that is not free (``free``:
    head, tail), either end where neither or both are."""
    if free[1] and not free[0]:
        return abs(t - fraction) <= tolerance
    if free[0] and not free[1]:
        return abs(1.0 - t - fraction) <= tolerance
    return min(abs(t - fraction), abs(1.0 - t - fraction)) <= tolerance


def _windows(s, radius, reach):
    """Per sample ``k`` of a radius profile at arc lengths ``s``, at least half ``reach``
    from both ends and with a finite radius: ``(k, left, right)``, the radii within
    ``reach`` before and after it (each with a finite value)."""
    for k in range(1, len(s) - 1):
        if not np.isfinite(radius[k]) or s[k] < 0.5 * reach or s[-1] - s[k] < 0.5 * reach:
            continue
        left = radius[(s >= s[k] - reach) & (s < s[k])]
        right = radius[(s > s[k]) & (s <= s[k] + reach)]
        if np.isfinite(left).any() and np.isfinite(right).any():
            yield k, left, right


def _up_to_below(side, value):
    """The radii of ``side`` (nearest first) before the first one below ``value``."""
    below = np.flatnonzero(side < value)
    return side[:below[0]] if len(below) else side


def _waists(s, radius, reach, narrowing, thick: float = 0.0, prominent: bool = False) -> list:
    """Sample indices where ``radius`` is least within ``reach`` and ``narrowing`` below
    the largest on each side within it, and ``thick`` below the largest on one side
    (interior points only, one per waist).  ``prominent``: each side is read only up
    to where the profile first falls below the point again, which must be at least
    half the reach away (a short calf above an ankle narrower than the knee, within
    the reach; not a one-sample spike)."""
    out = []
    r = radius
    for k, left, right in _windows(s, radius, reach):
        if prominent:
            # each side up to where the profile first falls below the waist again
            n_left, n_right = len(left), len(right)
            left, right = _up_to_below(left[::-1], r[k]), _up_to_below(right, r[k])
            # for at least half the reach on each side (a calf, not one spike)
            if 2 * len(left) < n_left or 2 * len(right) < n_right:
                continue
            if not (np.isfinite(left).any() and np.isfinite(right).any()):
                continue
        elif r[k] > np.nanmin(left) or r[k] > np.nanmin(right):
            continue
        sides = (np.nanmax(left), np.nanmax(right))
        if (r[k] <= (1.0 - narrowing) * min(sides) and r[k] <= (1.0 - thick) * max(sides)
                and (not out or s[k] - s[out[-1]] > reach)):
            out.append(k)
    return out


def _steps(s, radius, reach, step, free=(False, False)) -> list:
    """Sample indices where the section grows by more than ``step`` (a fraction)
    within ``reach`` on one side and stays within a third of that on the other: where
    a thick part gives way to a thinner limb (a palm to a finger).  ``free`` says
    which ends (start, end of ``s``) are free ends: the thick side is never toward
    one (a hand widening from the wrist into the palm is no joint)."""
    r = radius
    score = np.zeros(len(s))
    for k, left, right in _windows(s, radius, reach):
        for grow, flat, toward_free in ((left, right, free[0]), (right, left, free[1])):
            if toward_free:
                continue
            g = np.nanmax(grow) / r[k] - 1.0
            f = max(np.nanmax(flat) / r[k] - 1.0, 1.0 - np.nanmin(flat) / r[k])
            if g > step and f <= step / 3.0:
                score[k] = max(score[k], g)
    out = []
    for k in np.argsort(-score):
        if score[k] <= 0:
            break
        if all(abs(s[k] - s[j]) > reach for j in out):
            out.append(int(k))
    return out


def _bends(line, s, reach, angle_deg) -> list:
    """Sample indices where the polyline turns by more than ``angle_deg`` between the
    chords ``reach`` before and after, the sharpest within ``reach``."""
    inner = (s >= reach) & (s <= s[-1] - reach)
    if not inner.any():
        return []
    p = point_at_arc_length(line, s)
    a = p - point_at_arc_length(line, s - reach)
    b = point_at_arc_length(line, s + reach) - p
    den = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    cos = np.einsum("ij,ij->i", a, b) / np.where(den > 0, den, 1.0)
    turn = np.where(inner & (den > 0), np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), 0.0)
    out = []
    for k in np.argsort(-turn):
        if turn[k] <= angle_deg:
            break
        if all(abs(s[k] - s[j]) > reach for j in out):
            out.append(int(k))
    return out


def split_bones(mesh: Mesh, state: State, params: Params, bends=None) -> None:
    """Douglas-Peucker split of bones at large bends: nodes there become joints.

    The bones of 1-end and 2-end parts (limbs, the ankle of Figure 4-8) are
    checked, at ``dp_split_angle_deg`` (the thesis' 100 degrees of 4.3).
    The bends of the part's strokes (``bends``, part -> points, from
    :func:`stroke_bends`) become joints too, at the points of the skeleton
    bone nearest them.  A split where the bone folds back on itself (an
    angle below ``dp_min_angle_deg`` between its ends) is not made.  A split
    is kept only when both pieces it leaves are at least
    ``dp_min_piece_radii`` local radii long (the split point's distance to
    the surface): a bend over less than the limb's thickness is the wobble
    of the level-set centroids where a part is thick, not an articulation.
    The new joints are listed in ``state.bends`` (a tap beside one replaces
    it, :func:`.edits.apply_edits`).
    """
    sp = params.skeleton
    angle = sp.dp_split_angle_deg
    frac = params.topology.min_piece_fraction
    min_radii = sp.dp_min_piece_radii
    bends = bends or {}
    out = []
    for b in state.bones:
        if state.part_kind.get(b.part, 0) > 2:
            # the bones of a multiple-end part bend where they were cut at the
            # junction; that is no articulation
            out.append(b)
            continue
        line = state.line(b)
        drawn = bends.get(b.part, ())
        line, marks = _insert_marks(line, drawn)
        splits = [a for a, _ in douglas_peucker_split(line, angle, frac)[1:]]
        splits = sorted(set(splits) | set(marks))
        # a bone folding back on itself (between two boundaries side by side) is no
        # articulation either
        splits = [k for k in splits if angle_at(line, k) >= sp.dp_min_angle_deg]
        if splits and min_radii > 0:
            arc = arc_lengths(line)
            radius = depth(mesh, line[splits])
            kept = []
            last = 0.0
            for k, r in zip(splits, radius):
                nxt = arc[-1]
                if arc[k] - last >= min_radii * r and nxt - arc[k] >= min_radii * r:
                    kept.append(k)
                    last = arc[k]
            splits = kept
        before = len(state.joints)
        out.extend(_cut(state, b, line, splits))
        state.bends.extend(range(before, len(state.joints)))
        for j, k in zip(range(before, len(state.joints)), splits):
            if k in marks:
                state.drawn_bends[j] = (marks[k], np.asarray(drawn[marks[k]], dtype=np.float64))
    state.bones = out


def split_at_inner_joints(mesh: Mesh, state: State, params: Params) -> None:
    """Joints where the mesh says a long limb bone articulates (:func:`inner_joints`).

    Run once every limb has its own first joint (:func:`.assembly.articulate_limb_roots`),
    so that a point is kept only ``inner_clearance_radii`` section radii along
    the bone from all of the joints it already has and from the inner joints
    before it (``inner_step_clearance_radii`` for a step: a thick part's end
    near a limb's root is that root's joint), and only where the bone does
    not fold back there (``dp_min_angle_deg``).  Each new joint is listed in
    ``state.inner`` with the bone it was found on.
    """
    inner = inner_joints(mesh, state, params)
    if not inner:
        return
    out = []
    for i, b in enumerate(state.bones):
        if i not in inner:
            out.append(b)
            continue
        points, clearance = inner[i]
        line, marks = _insert_marks(state.line(b), points)
        arc = arc_lengths(line)
        splits = []
        for k, which in sorted(marks.items()):
            c = clearance[which]
            if (c <= arc[k] <= arc[-1] - c and all(arc[k] - arc[m] >= c for m in splits)
                    and angle_at(line, k) >= params.skeleton.dp_min_angle_deg):
                splits.append(k)
        before = len(state.joints)
        out.extend(_cut(state, b, line, splits))
        whole = state.line(b)
        state.inner.extend((j, whole) for j in range(before, len(state.joints)))
    state.bones = out


def _insert_marks(line, points) -> tuple:
    """``line`` with each point inserted at its nearest place, and ``{index in the new
    line: index in points}`` of the inserted points that lie strictly inside it."""
    marks = {}
    for j, q in enumerate(points):
        before = len(line)
        line, k = insert_nearest(line, q)
        if len(line) > before:
            marks = {m + (m >= k): i for m, i in marks.items()}
        if 0 < k < len(line) - 1 and k not in marks:
            marks[k] = j
    return line, marks


def _cut(state: State, b: Bone, line, splits) -> list:
    """The bones of ``b`` (as ``line``) cut at the node indices ``splits``, each a new
    ``joint``; ``[b]`` without splits."""
    if not splits:
        return [b]
    cuts = [0] + list(splits) + [len(line) - 1]
    ids = {0: b.head, len(line) - 1: b.tail}
    for k in splits:
        ids[k] = state.add_joint(line[k], "joint", b.part)
    return [Bone(b.part, ids[s], ids[e], line[s + 1:e].copy())
            for s, e in itertools.pairwise(cuts)]


def drop_folds(state: State, min_angle_deg: float) -> None:
    """Drop bone nodes where the bone kinks sharply within one node.

    A node whose angle between its two neighbours is below ``min_angle_deg``
    (the Douglas-Peucker angle: the bone turns back on itself there, as a
    chain cut at a junction or at a moved joint leaves a node beyond it) is
    no point of the bone, and the 4.2.3 smoothing cannot undo it (it moves a
    node toward the line through its neighbours, and a node beyond both stays
    beyond them).  Bends that sharp over lengths that make an articulation
    have become joints already (:func:`split_bones`); what is left is a
    kink shorter than the limb is thick.  The sharpest kink goes first, then
    the angles are measured again.
    """
    cos_max = np.cos(np.radians(min_angle_deg))
    for b in state.bones:
        nodes = b.nodes
        while len(nodes):
            line = np.vstack([state.joints[b.head].position[None], nodes,
                              state.joints[b.tail].position[None]])
            u = line[:-2] - line[1:-1]
            w = line[2:] - line[1:-1]
            den = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)
            cos = np.where(den > 0, np.einsum("ij,ij->i", u, w) / np.where(den > 0, den, 1.0),
                           1.0)
            k = int(np.argmax(cos))
            if cos[k] <= cos_max:
                break
            nodes = np.delete(nodes, k, axis=0)
        b.nodes = nodes


def collapse_short_bones(mesh: Mesh, state: State, radii: float) -> None:
    """Merge the two joints of every bone shorter than ``radii`` local radii.

    A bone between two articulations (boundary or junction joints) shorter
    than the limb is thick there (the depth inside the mesh of the thinner
    of its two joints) is no bone: its two joints are one articulation seen
    twice (where three strokes meet, each pair of parts puts a joint there).
    The joint kept is the one of the higher kind (a junction over a
    boundary joint), at its own place; two of one kind meet halfway.  End
    joints stay: they are where the user ended a stroke (a toe's short
    bone), and so does the last bone of a part (its skin maps to its own
    joints, 6.2.4).  Bones left between the same two joints are kept once,
    and a junction where the strokes meet that merges into another makes
    that one the meeting (``state.meeting_junctions``).
    """
    if radii <= 0 or not state.bones:
        return
    alias = list(range(len(state.joints)))

    def find(j):
        while alias[j] != j:
            alias[j] = alias[alias[j]]
            j = alias[j]
        return j

    # shortest first; bones of one length to rounding (two parts' bones between the same
    # two joints) go in their own order, not in the order a turn or a scale rounds them to
    tie = _EQUAL_LENGTH * mesh.scale
    order = sorted(range(len(state.bones)), key=lambda i: (
        round(polyline_length(state.line(state.bones[i])) / tie), i))
    # a part keeps at least one bone (its skin maps to its own joints, 6.2.4)
    per_part = {}
    for b in state.bones:
        per_part[b.part] = per_part.get(b.part, 0) + 1
    dead = set()
    for i in order:
        b = state.bones[i]
        h, t = find(b.head), find(b.tail)
        if h == t:
            dead.add(i)
            continue
        if "end" in (state.joints[h].kind, state.joints[t].kind) or per_part[b.part] < 2:
            continue
        ph, pt = state.joints[h].position, state.joints[t].position
        length = polyline_length(np.vstack([ph[None], b.nodes, pt[None]]))
        thin = float(min(depth(mesh, ph), depth(mesh, pt)))
        if length >= radii * thin:
            continue
        rh = _KIND_RANK.get(state.joints[h].kind, 0)
        rt = _KIND_RANK.get(state.joints[t].kind, 0)
        keep, drop = (h, t) if rh >= rt else (t, h)
        if rh == rt:
            state.joints[keep].position = 0.5 * (ph + pt)
        alias[drop] = keep
        dead.add(i)
        per_part[b.part] -= 1
    bones = []
    seen = {}
    for i, b in enumerate(state.bones):
        if i in dead:
            continue
        b.head, b.tail = find(b.head), find(b.tail)
        if b.head == b.tail:
            continue
        key = (min(b.head, b.tail), max(b.head, b.tail))
        if key in seen:
            # two bones between the same joints: the one with more nodes stays
            k = seen[key]
            if len(b.nodes) > len(bones[k].nodes):
                bones[k] = b
            continue
        seen[key] = len(bones)
        bones.append(b)
    state.bones = bones
    # a junction where the strokes meet merged into another: that one is where they meet
    state.meeting_junctions = {find(j) for j in state.meeting_junctions}
