"""Skeleton extraction (thesis ch. 6): the public entry, running the steps in order.

Per connected mesh component that holds a reference bone:

1. **Part types** (6.2.2, :mod:`.part_types`): the ends of every part and
   the joints at its boundaries.
2. **Part bones** (6.2.2, :mod:`.part_bones`, :mod:`.levelsets`,
   :mod:`.junctions`): the bones of each part from level-set diagrams of the
   geodesic distance from its boundaries, following the reference bone the
   user drew; junctions where the bones of a multiple-end part meet.  Where
   the strokes of parts on different pieces meet end to end (a limb modelled
   as a piece of its own, :func:`piece_links`), the pieces' trees are
   chained there (:func:`weld_at_meetings`).
3. **Smoothing** (6.2.3, :mod:`.smoothing`): the 4.2.3 operator on every
   bone, kept inside the mesh.
4. **Splitting** (4.3 as used in 6.2.3, :mod:`.splitting`): joints where a
   bone or its stroke bends, folds dropped, short bones collapsed.
5. **Assembly** (6.2.3, :mod:`.assembly`): every limb's own first joint
   where it leaves a junction; then the inner joints of long limbs where
   their section narrows (:func:`.splitting.split_at_inner_joints`); end
   joints left on the skin moved inside their tips
   (:func:`.smoothing.pull_ends_inside`); the nodes of bones that cut the
   corners of their drawn bones moved onto them
   (:func:`.smoothing.nodes_on_drawn_path`); the joints at the strokes'
   bends and the inner joints centred across the limb
   (:func:`.smoothing.joints_at_drawn_bends`,
   :func:`.smoothing.inner_joints_centred`); the end joints of mirrored
   limbs moved to the mean of the two sides
   (:func:`.paired_ends.mirror_paired_ends`); one forest, parents before
   children.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import DisjointSet

from ..checks import check_mesh, check_segmentation
from ..geometry.geodesics import part_mesh
from ..geometry.polylines import arc_lengths
from ..geometry.surface import depth, vertex_components
from ..params import Params
from ..symmetry import find_symmetry_plane
from ..types import Mesh, Segmentation, Skeleton, Stroke
from .assembly import articulate_limb_roots, assemble
from .junctions import fan_end
from .paired_ends import mirror_paired_ends
from .part_bones import part_bones
from .part_types import boundary_centre, open_end_joint, part_homes, select_boundaries
from .smoothing import (
    drop_crowded_nodes,
    fix_tips_inside,
    follow_drawn_bone,
    inner_joints_centred,
    joints_at_drawn_bends,
    nodes_on_drawn_path,
    pull_ends_inside,
    smooth_bones,
    trim_to_joints,
)
from .splitting import (
    chained_parts,
    collapse_short_bones,
    drop_folds,
    split_at_inner_joints,
    split_bones,
    stroke_bends,
)
from .state import State


def extract_skeleton(mesh: Mesh, segmentation: Segmentation, reference_bones,
                     params: Params | None = None, strokes=None) -> Skeleton:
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
    strokes : sequence of Stroke, optional
        The session's strokes (``ReferenceBone.strokes`` index them): where
        given, the bends the user drew on the screen place joints inside a
        part (:func:`.splitting.stroke_bends`); otherwise the reference
        bones' bends do.

    Returns
    -------
    Skeleton
        A forest with one tree per connected component that holds a reference
        bone; kinds ``junction``, ``boundary``, ``end`` and ``node``; names
        ``"<side>part<p>_<i>"`` (see :func:`.assembly.joint_names`).
    """
    params = params or Params()
    strokes = _validate(mesh, segmentation, reference_bones, strokes)
    sp = params.skeleton
    state = State(chained=chained_parts(mesh, reference_bones, sp.chain_meet_radii),
                  end_to_end=chained_parts(mesh, reference_bones, sp.chain_meet_radii,
                                           sp.junction_meet_ratio, sp.junction_twice_ratio,
                                           sp.junction_meet_floor_radii),
                  drawn_ends={p: np.asarray(rb.points, dtype=np.float64)[[0, -1]]
                              for p, rb in enumerate(reference_bones) if len(rb.points) >= 2})
    for p, rb in enumerate(reference_bones):
        end = fan_end(mesh, rb, strokes, sp)
        if end is not None:
            state.fan_ends[p] = end
    homes = part_homes(mesh, segmentation, reference_bones)
    links = piece_links(mesh, reference_bones, homes,
                        sp.chain_meet_radii if sp.piece_link_bone_fraction > 0 else 0.0)
    _bones_of_parts(mesh, segmentation, reference_bones, homes, state, sp, links)
    weld_at_meetings(mesh, state, links, sp.chain_meet_radii)

    fix_tips_inside(mesh, state, sp.tip_on_skin_radii)
    trim_to_joints(state)
    follow_drawn_bone(mesh, state, reference_bones, sp.bone_follow_radii)
    # smoothing draws nodes together at sharp turns: thin them out and smooth again
    for _ in range(sp.smoothing_passes):
        drop_crowded_nodes(state, sp.crowded_node_fraction)
        smooth_bones(mesh, state, params)
    drop_crowded_nodes(state, sp.crowded_node_fraction)

    lines = {}
    for b in state.bones:
        if state.part_kind.get(b.part, 0) <= 2:
            lines.setdefault(b.part, []).append(state.line(b))
    split_bones(mesh, state, params,
                stroke_bends(mesh, reference_bones, strokes, params, state.chained, lines))
    drop_folds(state, sp.dp_split_angle_deg)
    collapse_short_bones(mesh, state, sp.min_bone_radii)
    articulate_limb_roots(mesh, segmentation, state, sp)
    split_at_inner_joints(mesh, state, params)
    pull_ends_inside(mesh, state, sp.end_cap_radii, sp.end_cap_min_bone_radii)
    nodes_on_drawn_path(mesh, state, reference_bones, sp.path_follow_radii,
                        sp.path_follow_tolerance_radii)
    joints_at_drawn_bends(mesh, state, reference_bones, sp.centre_across_radii,
                          sp.dp_split_angle_deg, sp.drawn_bend_radii)
    inner_joints_centred(mesh, state, sp.centre_across_radii, sp.dp_split_angle_deg)
    if sp.end_mirror_reach_radii > 0:
        mirror_paired_ends(mesh, state, find_symmetry_plane(mesh, params),
                           sp.end_mirror_reach_radii, sp.end_mirror_min_radii)
    return assemble(state)


def _bones_of_parts(mesh: Mesh, segmentation: Segmentation, reference_bones,
                    homes: np.ndarray, state: State, sp, links=()) -> None:
    """Steps 1 and 2, per component: the parts' ends and boundary joints, then their bones.

    ``homes`` is each part's component (:func:`.part_types.part_homes`).  A
    part of the component that ``links`` join to a part on another piece may
    be joined to the rest through that meeting rather than through a
    loop far from where its bone meets its neighbours' (``linked`` of
    :func:`.part_types.select_boundaries`, ``piece_link_bone_fraction``).
    """
    labels = segmentation.face_labels
    comp = mesh.face_components
    vcomp = vertex_components(mesh)
    for c in np.unique(homes[homes >= 0]):
        parts_here = [int(p) for p in np.flatnonzero(homes == c)]
        linked = {}
        for p, q, _ in links:
            for a in (p, q):
                if a in parts_here and a not in linked:
                    length = arc_lengths(np.asarray(reference_bones[a].points))[-1]
                    linked[a] = sp.piece_link_bone_fraction * float(length)
        ends = select_boundaries(mesh, segmentation, parts_here, vcomp, int(c),
                                 reference_bones, sp, linked)
        boundary_joint = {}
        for bi in sorted({bi for p in parts_here for bi in ends[p]}):
            b = segmentation.boundaries[bi]
            if b.kind == "segment":
                centre = boundary_centre(mesh, b, [reference_bones[q].points for q in b.parts],
                                         sp, [len(ends[q]) >= 3 for q in b.parts])
                boundary_joint[bi] = state.add_joint(centre, "boundary", b.parts[0])
            else:
                boundary_joint[bi] = state.add_joint(
                    open_end_joint(mesh, segmentation, bi, ends[b.parts[0]],
                                   reference_bones[b.parts[0]].points, sp), "end", b.parts[0])
        for p in parts_here:
            faces = np.flatnonzero((labels == p) & (comp == c))
            if len(faces) == 0:
                continue
            pm = part_mesh(mesh, faces, owner=segmentation)  # the skinning's too
            state.part_area[p] = pm.area
            state.part_kind[p] = len(ends[p])
            part_bones(mesh, pm, p, [segmentation.boundaries[bi] for bi in ends[p]],
                       [boundary_joint[bi] for bi in ends[p]], reference_bones[p], state, sp)


def piece_links(mesh: Mesh, reference_bones, homes: np.ndarray, radii: float) -> list:
    """Where the strokes of parts living on different pieces of the mesh meet end to end.

    A limb modelled as a separate piece (a game asset's arm, a leg sheet over
    the body) is stroked like any other: the user starts the limb's stroke
    where the body's ends, or a stroke per bone down the limb, the joint
    where they meet (4.2's bones drawn one by one, Figure 4-9a's adjacent
    bones).  Two drawn bones' ends on different pieces make a link where each
    is the other's nearest among the ends on the other's piece, closer than
    ``radii`` local radii (the smaller of the two ends' depths,
    ``chain_meet_radii``: a limb's end beside a thick body is no meeting).
    So the body's end where the strokes of two arms, each a piece of its own,
    start meets both arms, as it would on one piece, not only the arm whose
    end happens to lie nearer.

    Returns
    -------
    list of (p, q, point)
        Parts ``p < q`` with ``homes[p] != homes[q]`` (both on a piece), and the
        (3,) midpoint of their meeting ends; nearest meetings first.
    """
    if radii <= 0:
        return []
    ends, owner = [], []
    for p, rb in enumerate(reference_bones):
        ref = np.asarray(rb.points, dtype=np.float64)
        if len(ref) >= 2 and homes[p] >= 0:
            ends += [ref[0], ref[-1]]
            owner += [p, p]
    if len(ends) < 4:
        return []
    ends, owner = np.array(ends), np.array(owner)
    piece = homes[owner]
    reach = radii * depth(mesh, ends)
    gap = np.linalg.norm(ends[:, None] - ends[None], axis=2)
    gap[piece[:, None] == piece[None]] = np.inf
    # each end's nearest on every other piece: a body's end where two limb pieces'
    # strokes start meets both of them
    nearest = np.full(gap.shape, np.inf)
    for c in np.unique(piece):
        on = piece == c
        nearest[:, on] = gap[:, on].min(axis=1, keepdims=True)
    mate = gap <= nearest
    near = (gap <= np.minimum(reach[:, None], reach[None])) & mate & mate.T
    found = {}
    for i, j in zip(*np.nonzero(np.triu(near))):
        key = (int(min(owner[i], owner[j])), int(max(owner[i], owner[j])))
        if key not in found or gap[i, j] < found[key][0]:
            found[key] = (float(gap[i, j]), 0.5 * (ends[i] + ends[j]))
    return [(p, q, m) for (p, q), (_, m) in sorted(found.items(), key=lambda kv: kv[1][0])]


def weld_at_meetings(mesh: Mesh, state: State, links: list, radii: float) -> None:
    """Join the trees of different pieces where the strokes of their parts meet.

    Each piece of the mesh gets a tree of its own (:func:`_bones_of_parts`);
    where a part's stroke meets a part's on another piece (``links``,
    :func:`piece_links`), the free end (kind ``end``) of one part's bones
    within ``radii`` local radii of the meeting becomes the other part's
    joint there: the two are chained where the user's strokes meet (a lower
    leg hangs from the end of its upper leg, a limb from the body's junction
    where its stroke starts), not wherever the trees happen to come nearest
    (:func:`.rooting.join_roots`, which joins what is left).  An end goes to a
    junction or boundary joint first: a boundary between two parts of the other
    piece becomes a junction of the arriving part (where the strokes meet,
    ``state.meeting_junctions``), so that each of the two gets a first joint
    of its own (:func:`.assembly.articulate_limb_roots`).  Two free ends
    become one ``boundary`` joint at their midpoint, and a third part's free
    end at that meeting then makes it a junction.
    """
    if not links:
        return
    trees = DisjointSet(range(len(state.joints)))
    for b in state.bones:
        trees.merge(b.head, b.tail)
    reach = radii * depth(mesh, np.array([m for _, _, m in links]))
    # a free end onto a joint first, then two free ends, then free ends onto the joints
    # those made (three strokes on three pieces meeting at one place)
    for end_to_end in (False, True, False):
        for (p, q, m), r in zip(links, reach):
            at = {}
            for b in state.bones:
                for j in (b.head, b.tail):
                    if b.part in (p, q) and np.linalg.norm(state.joints[j].position - m) <= r:
                        at.setdefault(b.part, set()).add(j)
            pairs = [(a, c) for a in at.get(p, ()) for c in at.get(q, ())
                     if not trees.connected(a, c)]
            pairs = [(a, c) if state.joints[c].kind == "end" else (c, a) for a, c in pairs]
            # (keep, drop): ``drop`` is a free end
            pairs = [(a, c) for a, c in pairs if state.joints[c].kind == "end" and
                     (state.joints[a].kind == "end") == end_to_end]
            if not pairs:
                continue
            keep, drop = min(pairs, key=lambda ac: float(
                np.linalg.norm(state.joints[ac[0]].position - m) +
                np.linalg.norm(state.joints[ac[1]].position - m)))
            kj = state.joints[keep]
            if end_to_end:
                kj.position = 0.5 * (kj.position + state.joints[drop].position)
                kj.kind = "boundary"
            elif kj.kind == "boundary":
                # a boundary between two parts of a piece that a third part's stroke meets:
                # a junction of the arriving part, so that both get a first joint of their own
                kj.kind, kj.part = "junction", state.joints[drop].part
                state.meeting_junctions.add(keep)
            for b in state.bones:
                b.head = keep if b.head == drop else b.head
                b.tail = keep if b.tail == drop else b.tail
            trees.merge(drop, keep)


def _validate(mesh, segmentation, reference_bones, strokes):
    """Check the inputs of :func:`extract_skeleton`; the strokes as a list (or None)."""
    check_segmentation(segmentation, check_mesh(mesh))
    if len(reference_bones) != segmentation.count:
        raise ValueError(
            f"reference_bones must hold one bone per part ({segmentation.count}), "
            f"got {len(reference_bones)}")
    for i, b in enumerate(segmentation.boundaries):
        if len(b.loop) and (b.loop.min() < 0 or b.loop.max() >= mesh.n_vertices):
            raise ValueError(f"segmentation.boundaries[{i}].loop indexes vertices outside "
                             f"0..{mesh.n_vertices - 1}")
    if strokes is None:
        return None
    strokes = list(strokes)
    bad = [i for i, st in enumerate(strokes) if not isinstance(st, Stroke)]
    if bad:
        raise TypeError(f"strokes must be Stroke objects, strokes[{bad[0]}] is "
                        f"{type(strokes[bad[0]]).__name__}")
    return strokes
