"""Skeleton extraction (thesis ch. 6): the public entry, running the steps in order.

Per connected mesh component that holds a reference bone:

1. **Part types** (6.2.2, :mod:`.part_types`): the ends of every part and
   the joints at its boundaries.
2. **Part bones** (6.2.2, :mod:`.part_bones`, :mod:`.levelsets`,
   :mod:`.junctions`): the bones of each part from level-set diagrams of the
   geodesic distance from its boundaries, following the reference bone the
   user drew; junctions where the bones of a multiple-end part meet.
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

from ..checks import check_mesh, check_segmentation
from ..geometry.geodesics import part_mesh
from ..geometry.surface import vertex_components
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
    _bones_of_parts(mesh, segmentation, reference_bones, state, sp)

    fix_tips_inside(mesh, state)
    trim_to_joints(state)
    follow_drawn_bone(mesh, state, reference_bones, sp.bone_follow_radii)
    # smoothing draws nodes together at sharp turns: thin them out and smooth again
    for _ in range(sp.smoothing_passes):
        drop_crowded_nodes(state, sp.crowded_node_fraction)
        smooth_bones(mesh, state, params)
    drop_crowded_nodes(state, sp.crowded_node_fraction)

    split_bones(mesh, state, params,
                stroke_bends(mesh, reference_bones, strokes, params, state.chained))
    drop_folds(state, sp.dp_split_angle_deg)
    collapse_short_bones(mesh, state, sp.min_bone_radii)
    articulate_limb_roots(mesh, segmentation, state, sp)
    split_at_inner_joints(mesh, state, params)
    pull_ends_inside(mesh, state, sp.end_cap_radii, sp.end_cap_min_bone_radii)
    nodes_on_drawn_path(mesh, state, reference_bones, sp.path_follow_radii,
                        sp.path_follow_tolerance_radii)
    joints_at_drawn_bends(mesh, state, reference_bones, sp.centre_across_radii,
                          sp.dp_split_angle_deg)
    inner_joints_centred(mesh, state, sp.centre_across_radii, sp.dp_split_angle_deg)
    if sp.end_mirror_reach_radii > 0:
        mirror_paired_ends(mesh, state, find_symmetry_plane(mesh, params),
                           sp.end_mirror_reach_radii, sp.end_mirror_min_radii)
    return assemble(state)


def _bones_of_parts(mesh: Mesh, segmentation: Segmentation, reference_bones, state: State,
                    sp) -> None:
    """Steps 1 and 2, per component: the parts' ends and boundary joints, then their bones."""
    labels = segmentation.face_labels
    comp = mesh.face_components
    vcomp = vertex_components(mesh)
    homes = part_homes(mesh, segmentation, reference_bones)
    for c in np.unique(homes[homes >= 0]):
        parts_here = [int(p) for p in np.flatnonzero(homes == c)]
        ends = select_boundaries(mesh, segmentation, parts_here, vcomp, int(c),
                                 reference_bones, sp)
        boundary_joint = {}
        for bi in sorted({bi for p in parts_here for bi in ends[p]}):
            b = segmentation.boundaries[bi]
            if b.kind == "segment":
                centre = boundary_centre(mesh, b, [reference_bones[q].points for q in b.parts],
                                         sp)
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
