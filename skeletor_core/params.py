"""Every threshold of the method, in one place, with its thesis default.

Each field carries metadata: ``section`` (the thesis section that introduces
it), ``thesis`` (the value the thesis states, or ``None`` where it gives none
and we chose one) and ``doc``.  Lengths are fractions of the mesh's bounding
box diagonal (:attr:`skeletor_core.types.Mesh.scale`) unless a field says
otherwise, so that results do not change when the mesh is scaled.

Every number has a valid ``range`` ``(lo, hi)``, closed unless ``open`` names
the open end(s) (``"lo"``, ``"hi"`` or ``"both"``); a choice has ``choices``.
The upper ends also bound the work a value can ask for (iterations, bands,
stations).  :func:`check_params` checks a whole :class:`Params` once, at the
public entry of the pipeline; :func:`with_value` checks the one value it sets.

Use :func:`describe` to list them (the app's parameter panel does) and
:func:`with_value` (or ``dataclasses.replace``) to change one::

    p = with_value(Params(), "clustering", "max_angle_deg", 30)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np


def _p(default, section: str, doc: str, thesis=..., **extra):
    """A parameter field: ``thesis`` defaults to ``default`` (the thesis' own value)."""
    meta = {"section": section, "doc": doc, "thesis": default if thesis is ... else thesis}
    meta.update(extra)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ProjectionParams:
    """Deriving sketched bones from strokes (4.2.1-4.2.2, footnote 4)."""

    distance_tolerance: float = _p(
        0.2, "4.2.2",
        "delta of the reference-count vote: ds[j] counts for ds[i] when |ds[j] - ds[i]| < "
        "delta*ds[i]; a point whose layer distance exceeds the voted distance by more than "
        "this fraction is re-placed from the front layer",
        thesis=None, range=(0, 10), open="lo")
    suitable_at_most_mean: bool = _p(
        True, "4.2.2",
        "only a layer distance not above the stroke's mean (footnote 5's d-bar, the thesis' "
        "first rule: points farther than the mean lose their back layer) can win the vote; "
        "False: any distance can",
        thesis=None)
    replace_after_jumps: bool = _p(
        True, "4.2.2",
        "only points whose layer distance is reached from the suitable one through a jump "
        "('great change in some position') are re-placed; a limb thickening gradually toward "
        "the body keeps its back layer.  False: every point farther than the tolerance is",
        thesis=None)
    mirror_midline_tolerance: float = _p(
        0.2, "4.2.2",
        "a point whose back layer lies within this fraction of its layer distance of its front "
        "layer's mirror image across the mesh's symmetry plane is on a part lying across the "
        "plane (a torso or a tail seen from the side) and keeps its midpoint: it is not "
        "re-placed from the front layer, in a run drawn along such points "
        "(mirror_midline_fraction).  0: off, as in the thesis (this project's own)",
        thesis=None, range=(0, 1))
    mirror_midline_fraction: float = _p(
        0.7, "4.2.2",
        "with mirror_midline_tolerance: the fewest of a run's rays whose layers mirror each "
        "other for the run to count as drawn along a part lying across the mirror plane.  "
        "Below it the mirrored rays are a near limb, the body and the far limb merged, and are "
        "re-placed onto the near limb (Figure 4-4) (this project's own)",
        thesis=None, range=(0, 1), open="lo")
    end_on_tip_depth: float = _p(
        2.0, "4.2.2",
        "a run ending in a thin stretch past a jump in d (a fin seen along a fish, free of the "
        "body only at its tip) whose middle lies at least this many of its thicknesses behind "
        "the other rays' front layer was drawn through the body onto a part inside it: the "
        "other rays take the tip's depth, clamped into their spans.  A limb in front of a "
        "merged body (Figure 4-4) lies about 0.5 behind.  0: off, as in the thesis (this "
        "project's own)",
        thesis=None, range=(0, 1000))
    end_on_tip_inside: float = _p(
        0.5, "4.2.2",
        "with end_on_tip_depth: the fewest of the other rays whose span holds the tip's depth "
        "(a thin sheet grazed at a limb's end lies behind the limb, not inside it) (this "
        "project's own)",
        thesis=None, range=(0, 1))
    merged_tip_behind: float = _p(
        2.0, "4.2.2",
        "a run ending in a thin stretch past a jump in d, whose rays there meet, behind a gap, "
        "a part at least this many of the stretch's thicknesses thick, where the ray next to "
        "the stretch spans from the stretch's front to that part's back (a limb in front of a "
        "part it merges with further in: a fish's two fins joined at their root, seen at a "
        "slant), was drawn along the limb: the other rays take the depth along the line from "
        "the run's other end to the tip's middle, clamped into their spans.  A fold of skin, "
        "or a sleeve over the limb the stroke follows, is thinner than that.  0: off, as in "
        "the thesis (this project's own)",
        thesis=None, range=(0, 1000))
    middle_end_balance: float = _p(
        0.6, "4.2.2",
        "a block of re-placed rays at a run's end keeps its middles when, at its edge, the "
        "next ray's span sits inside the block's with the front and the back stepping in "
        "alike (the smaller step at least this fraction of the larger): a stroke drawn from "
        "inside a body out along a limb leaving the body's side in the middle of its depth "
        "(an arm stroked from the hips).  Figure 4-4's limb in front of a merged body steps "
        "in at the back only, a far limb behind one at the front only.  0: off, as in the "
        "thesis (this project's own)",
        thesis=None, range=(0, 1))
    middle_end_thickness: float = _p(
        2.5, "4.2.2",
        "such a block keeps its middles only when its median span is at least this many "
        "times the span of the next ray: it crosses a body far thicker than the limb, not "
        "the thick end of a part that tapers along the stroke (this project's own)",
        thesis=None, range=(1, 100))
    flap_ends: bool = _p(
        True, "4.2.2",
        "a run whose end rays are thinner than the voted distance, meet a layer behind a gap "
        "that continues the back of the rest of the run, and close toward the end (an "
        "overhang's edge, a chin over the neck) takes the span from their front layer to that "
        "one: the overhang and the part behind it are one.  A limb leaving a body keeps its "
        "thickness and its pair.  False: the first two layers, as in the thesis (this "
        "project's own)",
        thesis=None)
    sheet_flatness: float = _p(
        5.0, "4.2.2",
        "a run whose end rays cross a body standing in front of the part the rest of the run "
        "follows (their front layers lie farther before that part than their back layers lie "
        "behind it) keeps those rays' middles, instead of re-placing them from the front "
        "layer, when that part's section is at least this many times as wide as it is thick: "
        "a sheet such as a wing behind a chest, not a round limb whose root hides behind a "
        "chest or a hip (docs/sketch-skeleton.md has the measurements).  0: off, as in the "
        "thesis (this project's own)",
        thesis=None, range=(0, 1000))
    sheet_lead_rays: int = _p(
        2, "4.2.2",
        "the body-before-a-sheet block (sheet_flatness) may start at most this many rays from "
        "its end of the run, and those few rays join the block when a layer of theirs "
        "continues the block's back (a sliver of skin on the body's front); 0: only a block "
        "at the run's very end, and no rays join it (this project's own)",
        thesis=None, range=(0, 10))
    max_screen_step: float = _p(
        3.0, "4.2.1",
        "stroke points are resampled so that consecutive points are at most this many "
        "pixels apart before projection",
        thesis=None, range=(0, 100), open="lo")
    max_stroke_rays: int = _p(
        20000, "4.2.1",
        "at most this many rays per stroke: a stroke whose resampling would give more (a huge "
        "or far-flung one, or tens of thousands of points) is sampled only where it passes "
        "over the mesh, and evenly at a longer step if still too long (this project's own "
        "bound on time and memory; normal strokes give a few hundred)",
        thesis=None, range=(100, 1000000))
    min_points: int = _p(
        2, "4.2.1",
        "a run of consecutive hitting rays shorter than this is dropped (a stroke is split "
        "where its rays miss the mesh)",
        thesis=None, range=(2, 1000))
    min_run_fraction: float = _p(
        0.1, "4.2.1",
        "a run holding less than this fraction of the stroke's (resampled) points is dropped: "
        "a stroke that grazes a silhouette or crosses an occluder for a moment makes no bone",
        thesis=None, range=(0, 1), open="hi")
    max_bridged_miss: float = _p(
        0.2, "4.2.1",
        "two runs of a stroke split by rays that miss the mesh stay one bone when at most this "
        "fraction of the stroke's (resampled) points miss between them and the runs lie on "
        "different pieces of the mesh and meet without a jump in depth (max_depth_slope): a "
        "limb modelled as a separate piece beside the body.  0: every miss splits the stroke, "
        "as in the thesis (this project's own)",
        thesis=None, range=(0, 1), open="hi")
    max_depth_slope: float = _p(
        10.0, "4.2.1",
        "the front layer jumps (the stroke left the surface it was drawn on) where two "
        "neighbouring front hits lie farther apart along the ray than this many times their "
        "distance across it",
        thesis=None, range=(0, 1000000.0), open="lo")
    end_in_front_fraction: float = _p(
        0.3, "4.2.1",
        "with surface_jumps 'drop': a stroke whose last piece lies nearer the eye than its "
        "largest, over more of the mesh behind it, and holds at least this fraction as many "
        "rays keeps the last piece instead (drawn from a part onto a short one lying over it, "
        "as an ear card over a head).  0: the largest piece always (this project's own)",
        thesis=None, range=(0, 1))
    surface_jumps: str = _p(
        "drop", "4.2.1",
        "what becomes of the pieces of a stroke beyond a jump onto another part in front or "
        "behind: 'drop' (only the run's main surface is kept: an overshooting end or an "
        "occluder crossed is not the bone drawn) or 'split' (each piece its own run)",
        thesis=None, choices=("drop", "split"))
    layer_pairs: str = _p(
        "continuous", "4.2.1",
        "which two layers a ray's point lies between: 'continuous' (the pair chosen for the "
        "whole stroke at once: the front pair where it continues its neighbours, one behind it "
        "where that spares a jump in depth: an occluder crossed, a flap split off a body's "
        "front) or 'behind_occluders' (the front pair, and the one behind an occluder crossed "
        "in front of the stroke's longest stretch)",
        thesis=None, choices=("continuous", "behind_occluders"))
    depth_break_cost: float = _p(
        0.15, "4.2.1",
        "with layer_pairs 'continuous': one jump in depth between neighbouring rays costs as "
        "much as this fraction of the stroke's rays lying behind the surface under the pen "
        "(this project's own: a flap or occluder over less of the stroke than this, per jump "
        "it spares, is looked behind; a part drawn over for longer is the one drawn)",
        thesis=None, range=(0, 10), open="lo")
    coincident_hits: float = _p(
        1e-6, "footnote 4",
        "hits along one ray closer than this (fraction of the mesh scale) are one surface "
        "layer (a ray through an edge or a vertex reports every face there)",
        thesis=None, range=(0, 0.1))


@dataclass(frozen=True)
class SmoothingParams:
    """Sketched-bone smoothing (4.2.3), also used for skeleton bones (6.2.3)."""

    angle_deg: float = _p(
        160.0, "4.2.3",
        "theta: a point whose angle v[i-1] v[i] v[i+1] is below this is moved", thesis=None,
        range=(0, 180), open="lo")
    step: float = _p(
        0.5, "4.2.3",
        "delta: a point moves delta*d toward the chord v[i-1] v[i+1] (d its distance to it)",
        thesis=None, range=(0, 1), open="lo")
    distance: float = _p(
        0.002, "4.2.3",
        "epsilon: a point still farther than this from its chord after a move is moved again "
        "(fraction of the mesh scale)", thesis=None, range=(0, 1))
    max_iterations: int = _p(400, "4.2.3", "iteration limit of the smoothing loop",
        range=(0, 10000))


@dataclass(frozen=True)
class TopologyParams:
    """Douglas-Peucker topology check (4.3)."""

    split_angle_deg: float = _p(
        100.0, "4.3",
        "ang: a polyline is split at its farthest point from the chord when the angle there "
        "is below this", range=(0, 180), open="lo")
    min_piece_fraction: float = _p(
        0.1, "4.3",
        "a split is not made when a piece would be shorter than this fraction of the whole "
        "polyline (a flick at a stroke's end is not a bone)",
        thesis=None, range=(0, 0.5), open="hi")


@dataclass(frozen=True)
class ClusteringParams:
    """Clustering sketched bones into reference bones (4.4, merging 4.5)."""

    max_angle_deg: float = _p(
        45.0, "4.4", "orientation: bones whose end-to-end lines form at most this angle group",
        range=(0, 90))
    overlap_fraction: float = _p(
        0.5, "4.4",
        "overlapping: the closest points on the base bone to the active bone's ends must be "
        "at least this fraction of a bone's length apart (which bone: overlap_rule)",
        range=(0, 1), open="lo")
    overlap_rule: str = _p(
        "either", "4.4",
        "how '50% of the length of either line' reads: 'either' (of the shorter bone's "
        "length), 'both' (of the longer's) or 'contained' ('either' when the shorter bone's "
        "ends both fall inside the longer one, 'both' otherwise)",
        choices=("either", "both", "contained"))
    overlap_mutual: bool = _p(
        True, "4.4",
        "the overlap is the shorter of the two bones' overlapping segments (each bone has "
        "one, as the locality test needs), not the longer", thesis=None)
    overlap_longer_fraction: float = _p(
        1 / 3, "4.4",
        "the overlap must also be at least this fraction of the longer bone: a short stroke "
        "inside a long one's extent (a neck in the torso stroke's overshoot, a breast beside "
        "the sternum) draws another part, a redrawn bone covers much of the bone; 0: off",
        thesis=None, range=(0, 1))
    same_limb_factor: float = _p(
        0.5, "4.4",
        "overlapping bones must run inside the same limb: the same_limb_quantile of the "
        "distances from each bone's overlap to the other bone at most this many layer "
        "distances of the thicker bone (0.5: within the limb's radius); 0: off",
        thesis=None, range=(0, 100))
    same_limb_quantile: float = _p(
        0.25, "4.4",
        "which quantile of the node-to-bone distances over the overlap is compared (a low "
        "one: a redrawn chain whose part inside the body lies elsewhere from each view still "
        "runs inside the same limb along the rest)",
        thesis=None, range=(0, 1))
    plane_band: float = _p(
        0.003, "4.4",
        "locality: triangles within this distance of the cutting plane (fraction of the mesh "
        "scale) form a bone's cross-section", thesis=None, range=(0, 1))
    locality_stations: int = _p(
        3, "4.4",
        "locality is tested at this many points evenly spread along the overlap (1: its "
        "middle, as in the thesis; 3: also its quarter points, so that strokes fanning out "
        "from a shared root do not merge) and must hold at every one", thesis=1, range=(1, 64))
    max_group_pair_tests: int = _p(
        8, "4.4",
        "two groups stop being compared once this many pairs of their members (nearest "
        "first) failed the tests: exact single linkage while no two groups have more pairs, "
        "and a bound on the work of a session with hundreds of strokes over one limb "
        "(this project's own)", thesis=None, range=(1, 1000000))
    merge_candidates: int = _p(
        8, "4.5",
        "each merge step of a group rescores at most this many of the members left (those "
        "that overlapped the merged bone most the step before): exact for groups of up to "
        "this many members, linear in the size of larger ones (this project's own)",
        thesis=None, range=(1, 1000000))


@dataclass(frozen=True)
class SegmentationParams:
    """Multiple-region growing (ch. 5)."""

    metric: str = _p(
        "5.4.6", "5.4.6", "which metric orders the region growing: '5.4.6' or '5.4.2'",
        choices=("5.4.6", "5.4.2"))
    weights_546: tuple = _p(
        (0.4, 0.2, 0.2, 0.2), "5.4.6",
        "w1..w4 of Eq. 5.4.6: curvature C, bone distance D_B, orientation f1, boundary f2 "
        "(footnote 12)", range=(0, 1000000.0))
    weights_542: tuple = _p(
        (0.2, 0.4, 0.2, 0.2), "5.4.2",
        "w1..w4 of Eq. 5.4.2: centre distance, normal change, curvature C, bone distance D_B "
        "(footnote 10)", range=(0, 1000000.0))
    distance_unit: str = _p(
        "scale", "5.4.2",
        "the length D_B and |p-q| are divided by, so the metric is scale-free: 'scale' (the "
        "bounding-box diagonal) or 'edge' (the mean edge length)",
        thesis=None, choices=("scale", "edge"))
    bone_tolerance: float = _p(
        0.001, "5.4.2",
        "reference bones are simplified (Douglas-Peucker) to this deviation (fraction of the "
        "mesh scale) before distances to them are measured; 0 for exact", thesis=None, range=(0, 1))
    bone_end_margin: float = _p(
        0.1, "5.4.2.3",
        "fraction of each reference bone's length at each end that the distance and "
        "orientation terms and the seeds leave out: a stroke's ends over- or undershoot, and "
        "a bone poking into the neighbouring part claims its faces while one stopping short "
        "still floods to its end; 0: the whole bone",
        thesis=None, range=(0, 0.5), open="hi")
    connected_parts: bool = _p(
        True, "5.4.2.3",
        "a piece of a part cut off from the rest of it on the same connected component (its "
        "seeds split by another region) is given back to its neighbours by growing again",
        thesis=None)
    island_wrap: bool = _p(
        True, "5.4.2.3",
        "with connected_parts, the piece of a split part kept as its main one is first a "
        "piece whose faces close around the part's bone (a limb's tube around its stroke, "
        "not a patch of the body beside it that the stroke also ran over), then the one "
        "with most seeds; this project's own; False: seeds only",
        thesis=None)
    tie_resolution: float = _p(
        1e-6, "5.4.2.3",
        "choices between candidates the thesis leaves equal (which piece of a part is its "
        "main one, which bone a seed or a seedless component goes to) compare distances in "
        "units of the metric length and areas as fractions of the mesh's area after "
        "rounding to this step, then break ties by face and bone index: mirror-image "
        "pieces of a symmetric model differ only by float noise, which a scale or a turn "
        "of the model flips; 0: exact comparison",
        thesis=None, range=(0, 0.01))


@dataclass(frozen=True)
class SkeletonParams:
    """Bones by level-set diagrams and skeleton construction (ch. 6)."""

    open_boundary_min_perimeter: float = _p(
        0.05, "6.2.2",
        "open-end boundaries shorter than this (fraction of the mesh scale) are ignored "
        "(Figure 6-3)", thesis=None, range=(0, 10))
    open_end_needs_bone: bool = _p(
        True, "6.2.2",
        "an open-end boundary starts a bone only when the part's reference bone reaches it (an "
        "end within the loop's radius plus the local radius of its centre): the bone "
        "structure is the reference bone's; False: every large enough hole does (Figure 6-3)",
        thesis=False)
    open_end_min_depth: float = _p(
        0.25, "6.2.2",
        "an open end's joint goes where the part's drawn bone ends at the hole (on the "
        "loop's axis at the drawn end's depth, or the drawn end itself where that axis "
        "point lies outside): when the end lies inside the mesh within the loop's radius "
        "plus its depth of the loop's centre; the drawn end itself only when at least this "
        "fraction of the loop's radius deep (nearer the skin it is a stroke run past the "
        "tip); the thesis: the loop's centre (this project's own)",
        thesis=None, range=(0, 10))
    band_width: float = _p(
        0.5, "6.2.2",
        "width of a level band as a fraction of the part's mean radius: the number of bands "
        "follows the part's size", thesis=None, range=(0, 100), open="lo")
    dp_split_angle_deg: float = _p(
        100.0, "6.2.3", "Douglas-Peucker joint insertion on bones (4.3 applied in 6.2.3)",
        range=(0, 180), open="lo")
    dp_stroke_angle_deg: float = _p(
        170.0, "6.2.3",
        "a joint is also inserted where the user's stroke bends below this angle on the screen "
        "(Douglas-Peucker on the stroke drawn along a limb chain: a bend of 10 degrees or "
        "more; on the reference bone when no strokes are given), if its pieces are "
        "dp_min_piece_radii long; 0 or at most dp_split_angle_deg: only the skeleton bone's "
        "own bends count", thesis=None, range=(0, 180))
    dp_min_angle_deg: float = _p(
        30.0, "6.2.3",
        "no Douglas-Peucker joint where a bone folds back on itself (angle between its ends "
        "at the split point below this)", thesis=None, range=(0, 180))
    dp_min_piece_radii: float = _p(
        2.0, "6.2.3",
        "a Douglas-Peucker joint is inserted only where both pieces are at least this many "
        "local radii (the joint's distance to the surface) long", thesis=None, range=(0, 100))
    max_bands: int = _p(
        256, "6.2.2", "upper limit on the level bands of one level-set diagram", thesis=None,
        range=(2, 4096))
    junction_merge_radii: float = _p(
        1.0, "6.2.2",
        "a junction closer than this many local radii (its depth inside the mesh) to one of "
        "its bones' boundary joints is that joint: the bones meet there (0: never merge)",
        thesis=None, range=(0, 100))
    bone_follow_radii: float = _p(
        1.0, "6.2.2",
        "a 1-end or 2-end part's level-set bone whose nodes lie farther than this many local "
        "radii from the part's reference bone (median) follows the reference bone instead: "
        "the part grew beside its stroke and its level sets trace a patch; a multiple-end "
        "part's bone that far from the line between its joints becomes straight, where "
        "inside (0: never)",
        thesis=None, range=(0, 100))
    path_follow_radii: float = _p(
        0.75, "6.2.3",
        "after the joints are placed, a run of a 1-end or 2-end part's bone's nodes lying "
        "farther than this many local radii (their depth inside the mesh) from the part's "
        "reference bone is replaced by the reference bone between the run's neighbours, "
        "where inside the mesh, when one of the bone's two joints lies within as many radii "
        "of the reference bone: the bone follows the path the user drew where the level sets "
        "cut its corners (0: never)",
        thesis=None, range=(0, 100))
    path_follow_tolerance_radii: float = _p(
        0.1, "6.2.3",
        "where path_follow_radii moves a bone onto its reference bone, the bone keeps the "
        "reference bone's points needed to stay within this many local radii of it "
        "(Ramer-Douglas-Peucker): its corners and curves, not every point of a straight run",
        thesis=None, range=(0.001, 10))
    centre_across_radii: float = _p(
        1.0, "6.2.3",
        "after the joints are placed, a joint a bend of the user's stroke placed moves to the "
        "centre of the mesh's section at the drawn bend's arc position along the reference "
        "bone, and an inner joint of a long limb (a waist, its proportions) to the centre of "
        "the section through it, when that centre lies no farther across than this many of "
        "the joint's local radii (its depth) and, for a bend, within this many of its own of "
        "the drawn bend: the stroke says where along the limb, the mesh where across it; a "
        "bend's joint farther than this many radii off the limb the user drew (from the drawn "
        "bend and from the centre sought from it) moves to that centre "
        "(0: never) (this project's own)",
        thesis=None, range=(0, 100))
    drawn_bend_radii: float = _p(
        1.0, "4.2.1",
        "before that centring, a joint a bend of the user's stroke placed moves to the drawn "
        "bend itself (the reference bone's point there, centred in depth between the surface "
        "layers) where that lies inside, within this many of its own local radii (its depth) "
        "of the joint, and deeper inside than the joint and than the centre of the section "
        "there: a section across a bend runs obliquely through both its limbs (a thick knee "
        "whose level sets cut the inside of its corner); 0: never (this project's own)",
        thesis=None, range=(0, 100))
    min_bone_radii: float = _p(
        0.5, "6.2.3",
        "a bone shorter than this many local radii (the depth of its joints inside the mesh) "
        "is collapsed: its two joints are one articulation (0: keep every bone)", thesis=None,
        range=(0, 100))
    joint_meet_radii: float = _p(
        1.0, "6.2.2",
        "two parts' reference bones meet end to end at their boundary when their nearest ends "
        "are closer than this many local radii (the depth of their middle); the boundary "
        "joint is then the middle of the two ends", thesis=None, range=(0, 100))
    meeting_centre_radii: float = _p(
        0.5, "6.2.2",
        "where two parts' strokes meet end to end, the joint moves to the centre of the "
        "mesh's section across the bisector of the two bones when that centre lies farther "
        "than this many local radii from the strokes' point (the strokes cut the inside "
        "corner of a bend); nearer, the strokes' point stands", thesis=None, range=(0, 100))
    meeting_centre_max_shift: float = _p(
        1.0, "6.2.2",
        "with meeting_centre_radii: the joint moves no farther than this many local radii to "
        "the section's centre unless that centre lies meeting_centre_depth_gain times as deep "
        "(a limb leaving a torso at an angle: the section across the bisector is the torso's) "
        "(this project's own)", thesis=None, range=(0, 1000), open="lo")
    meeting_centre_depth_gain: float = _p(
        2.0, "6.2.2",
        "with meeting_centre_max_shift: a centre at least this many times as deep inside the "
        "mesh (its distance to the nearest vertex) as the strokes' point is reached however "
        "far: the strokes ran near the surface (this project's own)", thesis=None,
        range=(0, 1000))
    side_root_radii: float = _p(
        1.0, "6.2.2",
        "a limb's stroke that starts on a torso's skin (the end facing a part of three or "
        "more ends, beside its bone: the end's foot on that bone at least this many local "
        "radii, the end's depth, from the bone's ends) puts the joint at the centre of the "
        "limb's section there when that centre lies meeting_centre_depth_gain times as deep; "
        "0: the stroke end stands (this project's own)", thesis=None, range=(0, 1000))
    surface_loop_depth: float = _p(
        0.3, "6.2.2",
        "a segment boundary whose cut centre is less than this fraction as deep inside the "
        "mesh as the stroke end facing the other part lies at the surface (a patch grown on "
        "a body's side, no cut across a limb): the joint goes to that stroke end",
        thesis=None, range=(0, 100))
    min_bands: int = _p(
        2, "6.2.2", "a level-set diagram has at least this many bands", thesis=None,
        range=(2, 4096))
    band_min_edges: float = _p(
        1.5, "6.2.2",
        "a level band is never thinner than this many mean edge lengths of the part, so that "
        "every band has vertices to form its pieces from", thesis=None, range=(0, 100))
    min_part_faces: int = _p(
        8, "6.2.2",
        "a 1-end or 2-end part of fewer faces is too small for a level-set diagram: its "
        "bone runs straight from its boundary joint to where its stroke ends, or between "
        "its two boundary joints", thesis=None,
        range=(1, 1000000))
    tip_direction_radii: float = _p(
        2.0, "6.2.2",
        "the far tip of a part is where the body's direction leaves the mesh, the direction "
        "taken between the chain's nodes this many and twice this many local radii before "
        "its end (the cap's own nodes are off the axis)", thesis=None, range=(0, 100))
    tip_direction_fraction: float = _p(
        0.3, "6.2.2",
        "... but at most this fraction (and twice it) of the chain's length before its end",
        thesis=None, range=(0, 0.5), open="lo")
    tip_patch_radii: float = _p(
        0.5, "6.2.2",
        "the tip is the patch of part vertices within this many local radii of the exit "
        "point, not one vertex, so that its distance field is symmetric about the axis",
        thesis=None, range=(0, 100))
    tip_sweeps: int = _p(
        2, "6.2.2",
        "a whole component stroked once: how many times its bone is rebuilt between the two "
        "tips found along the previous bone (the first is distorted near an off-axis "
        "extremity)", thesis=None, range=(0, 10))
    stroke_end_depth: float = _p(
        0.3, "6.2.2",
        "a stroke end lying inside the mesh becomes a part's end joint when it is at least "
        "this fraction as deep as the bone's node nearby (a stroke end on the surface does "
        "not)", thesis=None, range=(0, 100))
    stroke_end_beyond_radii: float = _p(
        1.5, "6.2.2",
        "... or, however shallow, when it lies this many of that node's local radii beyond "
        "it: the chain stopped short of where the user drew (a foot turning at the heel)",
        thesis=None, range=(0, 100))
    attachment_gap_fraction: float = _p(
        0.25, "6.2.2",
        "the ends of a multiple-end part get a junction per group when the groups sit "
        "farther apart along its drawn bone than this fraction of the bone (and "
        "attachment_gap_radii part radii): the legs and the arms of a torso stroked from "
        "pelvis to neck", thesis=None, range=(0, 1))
    attachment_gap_radii: float = _p(
        2.0, "6.2.2", "... and farther than this many mean radii of the part", thesis=None,
        range=(0, 100))
    free_end_fraction: float = _p(
        1 / 3, "6.2.2",
        "the end of a multiple-end part's drawn bone that no boundary covers is a free end "
        "with a bone of its own when it lies farther than this fraction of the drawn bone "
        "(and free_end_radii local radii) from every boundary centre", thesis=None, range=(0, 1))
    free_end_radii: float = _p(
        2.0, "6.2.2", "... and farther than this many local radii", thesis=None, range=(0, 100))
    free_end_arc_gap: float = _p(
        0.2, "6.2.2",
        "... and when no boundary centre faces the last this fraction of the drawn bone "
        "before that end (a part with boundaries at both ends of its bone has no free end, "
        "wherever the stroke starts)", thesis=None, range=(0, 1))
    ends_at_one_place_radii: float = _p(
        0.5, "6.2.2",
        "a part with one free end whose boundary joints all lie within this many local "
        "radii (the deepest one's depth) of one another, and whose multiple-end junction "
        "would fall by that free end, is a limb from there: the joints are one, its "
        "neighbours hang from it and one bone runs to the free end; 0: never (this "
        "project's own)", thesis=None, range=(0, 100))
    ends_at_one_place_reach_radii: float = _p(
        1.0, "6.2.2",
        "... when the free end leaves the body there: it lies at least this many of the "
        "part's own radii (the median depth of its drawn bone's points inside the mesh) beyond the body's depth at "
        "the joints, from the joints' mean (a limb reaches out of the body, a chest's front "
        "or a palm ends at its surface; this project's own)", thesis=None, range=(0, 1000))
    ends_at_one_place_deep_fraction: float = _p(
        0.4, "6.2.2",
        "... or when the drawn bone ends deep inside the mesh, at least this fraction of "
        "the deepest joint's distance from the skin (exact distances to the surface): the "
        "stroke ends inside a mass beyond them (a big head stroked from the chest's middle "
        "to its centre: 0.46-0.52), not at the surface, where a chest's front or a palm "
        "ends (0.00-0.30 on every row); 0: the reach alone (this project's own)",
        thesis=None, range=(0, 1))
    junction_stroke_end_radii: float = _p(
        4.0, "6.2.2",
        "a junction of a part that touches a part drawn a stroke per bone (junction_meet_ratio) "
        "moves to the end of its part's drawn bone where the limbs attach (within a loop "
        "radius and its depth of one of the junction's boundaries) when that end lies within "
        "this many local radii (the junction's depth inside the mesh): the least-distance "
        "point of the bones slides along where they run together; 0: never (this project's "
        "own)",
        thesis=None, range=(0, 100))
    junction_meet_ratio: float = _p(
        3.0, "6.2.2",
        "... where a neighbouring part's drawn bone meets another stroke's end to end: the "
        "two ends each other's nearest, within chain_meet_radii, and every third bone's end "
        "at least this many times as far from them as they are apart (a knee; a thick "
        "limb's short bones put the third end within a few radii); 0: no third end within "
        "chain_meet_radii (this project's own)", thesis=None, range=(0, 1000))
    junction_twice_ratio: float = _p(
        3.0, "6.2.2",
        "... but two such bones with another pair of ends within this many times the gap "
        "between the meeting ends are one limb drawn twice (a second stroke drawn back the "
        "other way puts its far ends about twice the gap apart); 0: only where those ends "
        "coincide (this project's own)", thesis=None, range=(0, 1000))
    junction_meet_floor_radii: float = _p(
        0.02, "6.2.2",
        "... and in both tests the gap counts as at least this many local radii (the depth "
        "of the meeting ends): ends that coincide are one point, and a third end beside "
        "them makes a pelvis, not a knee; 0: the gap as it is (this project's own)",
        thesis=None, range=(0, 100))
    junction_meet_radii: float = _p(
        1.0, "6.2.2",
        "... and only where a neighbouring part's drawn bone ends within this many local "
        "radii (the junction's depth) of that end: the strokes meet there; 0: wherever "
        "(this project's own)", thesis=None, range=(0, 100))
    junction_crowd_radii: float = _p(
        0.25, "6.2.2",
        "... but not when two or more of the junction's boundary joints, apart by more than "
        "half this, lie closer than this many local radii to that end: the bones from it to "
        "them would have no length (this project's own)", thesis=None, range=(0, 100))
    junction_fan_strokes: int = _p(
        3, "6.2.2",
        "... and a one-junction part whose reference bone merges at least this many strokes, "
        "each drawn from one end of it (a palm stroked from the wrist to every knuckle), "
        "has its junction at that end, however far: the limbs fan out where the user "
        "started them; 0: never (this project's own)", thesis=None, range=(0, 1000))
    junction_fan_radii: float = _p(
        1.0, "6.2.2",
        "... a stroke is drawn from an end of the reference bone when the ray of its first "
        "or last point passes within this many local radii (the end's depth) of it "
        "(this project's own)", thesis=None, range=(0, 100), open="lo")
    junction_fan_spread_radii: float = _p(
        2.0, "6.2.2",
        "... and the strokes' other ends must lie farther apart than this many local radii "
        "(the depth at the reference bone's far end), measured across the bone: a fan ends "
        "apart (knuckles across a palm), a bone drawn over several times ends along it "
        "(this project's own)", thesis=None, range=(0, 1000))
    junction_iterations: int = _p(
        50, "6.2.2",
        "Weiszfeld iterations for the junction point, the least summed distance to the "
        "bones of a multiple-end part and its drawn bone", thesis=None, range=(1, 1000))
    junction_gap_spacing: float = _p(
        0.5, "6.2.2",
        "the nodes of a bone cut at a junction that lie closer to the junction than this "
        "fraction of the bone's mean node spacing are dropped", thesis=None, range=(0, 100))
    smoothing_passes: int = _p(
        2, "6.2.3",
        "the bones are smoothed this many times, crowded nodes thinned out before each pass "
        "(the smoothing draws nodes together at sharp turns)", thesis=None, range=(0, 100))
    crowded_node_fraction: float = _p(
        0.4, "6.2.3",
        "a bone node closer than this fraction of the bone's median node spacing to the "
        "previous point (or to the tail) is dropped: a node next to a joint makes a kink too "
        "short for the smoothing's distance test", thesis=None, range=(0, 1), open="hi")
    inside_rounds: int = _p(
        4, "6.2.3",
        "rounds of the keep-inside smoothing: the nodes the smoothing moved outside go back "
        "toward their place before smoothing and are fixed, the others are smoothed again",
        thesis=None, range=(0, 100))
    stroke_bend_radii: float = _p(
        1.0, "6.2.3",
        "a bend of the screen stroke places a joint on the part's drawn bone when the bend's "
        "ray passes within this many local radii of it", thesis=None, range=(0, 100))
    stroke_bend_merge_radii: float = _p(
        1.0, "6.2.3",
        "bends of two strokes of one part (a limb drawn over twice) that lie within this "
        "many local radii of each other along its drawn bone are one bend, placed between "
        "them; 0: each stroke's bend is kept as found (this project's own)",
        thesis=None, range=(0, 100))
    stroke_bend_min_jitter: float = _p(
        1.0, "6.2.3",
        "a bend of the screen stroke (dp_stroke_angle_deg) is a joint only when it lies "
        "farther from the chord of the bends beside it than this many times the stroke's "
        "wobble (the median length of its second differences, in pixels, those at the bends "
        "left out): a shaky careful stroke's zigzag is no elbow (docs/sketch-skeleton.md has "
        "the measurements).  0: every bend (this project's own)",
        thesis=None, range=(0, 100))
    stroke_bend_strong_jitter: float = _p(
        3.0, "6.2.3",
        "a bend of the screen stroke no farther from the chord of its neighbours than this "
        "many times the stroke's wobble (stroke_bend_min_jitter's measure) is weak: a joint "
        "only where the mesh agrees (stroke_bend_centre_turn_deg).  The shared messy "
        "sessions' wobble bends over straight limbs stand 1.5-3.5 times their wobble; "
        "the quick wolf's wrist, a real joint on a straight leg, 3.4 (this project's own)",
        thesis=None, range=(0, 100))
    stroke_bend_centre_turn_deg: float = _p(
        8.0, "6.2.3",
        "a weak stroke bend (stroke_bend_strong_jitter) is a joint only where the part's "
        "skeleton bone, its level-set centreline, turns by at least this many degrees "
        "between the chords one section radius before and after a point within half a "
        "radius of its point nearest the bend (splitting.centreline_turn): a hand's wobble "
        "over a straight limb leaves that centreline straight; where that radius does not "
        "fit on the bone the bend is kept.  On the shared sessions the weak bends at artist "
        "joints turn 9.9 degrees or more there, the wobble's it drops 6.7 or less; 10 drops "
        "17364's messy elbow.  "
        "0: every bend past stroke_bend_min_jitter (this project's own)",
        thesis=None, range=(0, 180))
    stroke_bend_turn_chord_radii: float = _p(
        1.0, "6.2.3",
        "stroke_bend_centre_turn_deg's turn is the angle between the bone's chords this many "
        "section radii before and after a point (splitting.centreline_turn); the weak bends "
        "at artist joints and the wobble separate best at 1 (ROC AUC .82 on the messy joints "
        "made; 2 radii .79).  Where half of it does not fit on the bone the bend is kept "
        "(this project's own)",
        thesis=None, range=(0, 100), open="lo")
    stroke_bend_turn_reach_radii: float = _p(
        0.5, "6.2.3",
        "... read at the bone's point nearest the bend and at points up to this many section "
        "radii before and after it, the largest: a shaky stroke's bend lands up to half a "
        "radius from the limb's corner (a tube bent 12 or 15 degrees lost its joint at 0) "
        "(this project's own)",
        thesis=None, range=(0, 100))
    chain_meet_radii: float = _p(
        2.5, "6.2.3",
        "where the drawn bones of two strokes meet end to end, their ends closer than this "
        "many local radii (the ends' depth) and no third bone's end that near, the user "
        "started a new stroke at a joint and draws a stroke per bone: the bends inside those "
        "two parts' strokes are no joints (dp_stroke_angle_deg); 0: every stroke bend is one "
        "(this project's own)",
        thesis=None, range=(0, 100))
    inner_min_length_radii: float = _p(
        4.0, "6.2.3",
        "a limb bone stroked in one go gets inner joints from the mesh (inner_narrowing, "
        "inner_step, inner_bend_deg) only when it is at least this many times as long as "
        "its section radius (the lower quartile along it): a shorter part is one bone "
        "(this project's own)", thesis=None, range=(0, 1000))
    inner_window_radii: float = _p(
        2.0, "6.2.3",
        "the narrowing, the step and the bend of a limb bone are measured over this many "
        "section radii (the lower quartile of the bone's) on each side of a point (this "
        "project's own)",
        thesis=None, range=(0, 100), open="lo")
    inner_clearance_radii: float = _p(
        1.0, "6.2.3",
        "an inner joint from the mesh lies at least this many section radii along its bone "
        "from the joints the bone already has (the user's, Douglas-Peucker's, a limb's "
        "root) and from the other inner joints; nearer, it is the same articulation (this "
        "project's own)", thesis=None,
        range=(0, 100))
    inner_step_clearance_radii: float = _p(
        2.5, "6.2.3",
        "... and an inner_step joint this many: a hip's or a shoulder's widening ends a few "
        "radii into the limb, by its root's joint (this project's own)", thesis=None,
        range=(0, 100))
    inner_narrowing: float = _p(
        0.26, "6.2.3",
        "a point of a long limb bone whose section radius is the least within "
        "inner_window_radii and at least this fraction below the largest on each side of it "
        "there (the waist of an elbow or a knee) becomes a joint; 0: none (this project's "
        "own)", thesis=None, range=(0, 1))
    inner_step: float = _p(
        0.5, "6.2.3",
        "a point of a long limb bone where its section radius grows by more than this "
        "fraction within inner_window_radii on one side and stays within a third of it on "
        "the other (a palm giving way to a finger) becomes a joint; 0: none (this project's "
        "own)", thesis=None, range=(0, 100))
    inner_bend_deg: float = _p(
        0.0, "6.2.3",
        "a point of a long limb bone where its direction turns by more than this over "
        "inner_window_radii on each side (the most within that reach) becomes a joint, a "
        "gentler bend than dp_split_angle_deg sees; 0: none (this project's own)",
        thesis=None, range=(0, 180))
    inner_limb_max_radii: float = _p(
        8.0, "6.2.3",
        "the bone ending at the free end of a limb on a multiple-end part (a torso), from the "
        "limb's root joint or a joint already on the limb, at most this many section radii long (and at least inner_min_length_radii: an "
        "arm or a leg; a longer, thinner part is a tail, a trunk or a finger), that the mesh "
        "gives no inner joint within inner_limb_tolerance of inner_limb_fraction, "
        "gets one there (its elbow or knee); not for a part drawn a stroke per bone "
        "(chain_meet_radii); 0: none (this project's own)", thesis=None, range=(0, 1000))
    inner_limb_fraction: float = _p(
        0.5, "6.2.3",
        "where that joint lies along the limb bone, from its root joint toward its free end "
        "(the elbow's and the knee's place in the proportions of a limb; this project's own)",
        thesis=None, range=(0, 1))
    inner_limb_narrowing: float = _p(
        0.2, "6.2.3",
        "a waist shallower than inner_narrowing but at least this fraction below the "
        "largest radius on each side is a joint too where it lies within "
        "inner_limb_tolerance of inner_limb_fraction along its bone (from the root joint; "
        "from either end on a bone with no free end): a limb's proportions expect an elbow "
        "or a knee there, and a tapering limb narrows little at it.  On every bone "
        "inner_joints looks at, not only inner_limb_max_radii's limbs on a torso: the "
        "waist is the mesh's evidence, the proportions only say where a shallow one counts; "
        "0: none (this project's own)", thesis=None, range=(0, 1))
    inner_knee_narrowing: float = _p(
        0.1, "6.2.3",
        "a waist within inner_limb_tolerance of inner_limb_fraction that lies at least "
        "inner_narrowing below the largest radius on one side (a thigh) and at least this "
        "fraction below it on the other (a calf) is a joint too: a knee between a thick "
        "thigh and a calf barely thicker than it; 0: none (this project's own)",
        thesis=None, range=(0, 1))
    inner_limb_tolerance: float = _p(
        0.15, "6.2.3",
        "how near inner_limb_fraction (a fraction of the bone) a shallow waist must lie "
        "(inner_limb_narrowing), and a joint from the mesh must lie to stand in for the "
        "elbow or knee of inner_limb_max_radii (this project's own)", thesis=None,
        range=(0, 0.5))
    inner_digit_min_radii: float = _p(
        8.0, "6.2.3",
        "the rest of a limb bone beyond a step (inner_step: a palm giving way to a finger), "
        "toward its free end, at least this many of its own section radii long and no "
        "longer than inner_digit_max_radii, that the mesh gives no inner joint, gets joints "
        "at inner_digit_near and inner_digit_far of it (a finger's two inner joints); 0: "
        "none (this project's own)", thesis=None, range=(0, 1000))
    inner_digit_max_radii: float = _p(
        30.0, "6.2.3", "see inner_digit_min_radii (this project's own)", thesis=None,
        range=(0, 1000))
    inner_digit_flatness: float = _p(
        2.0, "6.2.3", "see inner_digit_min_radii: the section inner_window_radii before the "
        "step, on its thick side, is at least this many times as wide as it is thick (a "
        "palm; section_flatness). Chosen between shared models: the shared hand's palm "
        "reads 2.4-3.2, the other sections of the shared models that reach this test "
        "1.2-1.3; no second hand has been measured (this project's own)",
        thesis=None, range=(1, 100))
    flatness_min_hits: float = _p(
        0.75, "6.2.3",
        "inner_digit_flatness reads a section from the rays that hit (section_flatness) "
        "when at least this fraction of them do: the rest leave through a hole in the "
        "mesh (a scan, a game asset), and a straight edge across the gap stands in for "
        "the outline there; fewer, and the section has no flatness (not a palm).  1: "
        "every ray must hit (this project's own)", thesis=None, range=(0, 1), open="lo")
    inner_digit_near: float = _p(
        0.4, "6.2.3", "see inner_digit_min_radii: the first inner joint of a digit, a "
        "fraction of it from the step (this project's own)", thesis=None, range=(0, 1))
    inner_digit_far: float = _p(
        0.75, "6.2.3", "see inner_digit_min_radii: the second (this project's own)",
        thesis=None, range=(0, 1))
    tip_on_skin_radii: float = _p(
        0.05, "6.2.3",
        "a tip joint (a boundary centre, an end) that the crossing-parity vote calls outside "
        "but that lies within this many local radii (its bone's first node's depth) of the "
        "skin is on it and stays, in every orientation: rays from a point on the surface "
        "cross it by rounding; 0: every such tip moves inside (this project's own)",
        thesis=None, range=(0, 1))
    end_cap_radii: float = _p(
        0.5, "6.2.3",
        "an end joint whose bone leaves the mesh less than this many section radii "
        "beyond it (a stroke run past the tip) moves back along its bone to lie that far "
        "inside: a limb's last joint sits inside the cap of its tip, not on its skin; 0: "
        "the end stays (this project's own)", thesis=None, range=(0, 10))
    end_cap_min_bone_radii: float = _p(
        5.0, "6.2.3",
        "... only on a bone at least this many section radii long: a short end bone "
        "(a toe, an ear) keeps its end (this project's own)", thesis=None, range=(0, 1000))
    limb_root_radii: float = _p(
        0.5, "6.2.3",
        "a limb that leaves a junction of another part gets its own first joint where its "
        "bone crosses the plane of the two parts' boundary loop, or else this many local "
        "radii from the junction along it (at most a quarter of the bone)", thesis=None,
        range=(0, 100), open="lo")
    meeting_limb_root_radii: float = _p(
        0.2, "6.2.3",
        "... but a limb that leaves a junction placed where the strokes meet "
        "(junction_stroke_end_radii) gets it at most this many local radii from the "
        "junction along its bone, nearer where the loop's plane crosses it: its stroke "
        "starts there (this project's own)", thesis=None, range=(0, 100), open="lo")
    pivot_merge_radii: float = _p(
        0.5, "6.2.3",
        "an articulation joint whose one child joint lies closer than this many local radii "
        "(the lesser depth of the two) is one pivot with it: both turn the same limb about "
        "the same point; 0: keep both (this project's own)", thesis=None, range=(0, 100))
    edit_reach_radii: float = _p(
        1.5, "6.2.3",
        "a joint edit (a tap, a move or a removal, sketch-format 'Stroke kinds') reaches the "
        "skeleton where its ray passes within this many local radii of a bone or a joint (a "
        "tap on a limb's surface passes within one); farther, it does nothing", thesis=None,
        range=(0, 100), open="lo")
    tap_merge_radii: float = _p(
        1.0, "6.2.3",
        "a tap within this many local radii of an articulation joint leaves the rig as it is "
        "(sketch-format: one local radius)", thesis=None, range=(0, 100))
    tap_bend_radii: float = _p(
        2.0, "6.2.3",
        "a tap that makes a joint this close (local radii) to a joint a bend placed at an "
        "end of the same bone (a quick stroke's elbow, tapped a little beside it), or to an "
        "inner joint the mesh guessed on any bone, replaces that joint: one articulation, "
        "not two, where the user tapped (within tap_merge_radii too: a guess is no joint "
        "already there); 0: the bend's joint stays",
        thesis=None, range=(0, 100))
    tap_miss_pixels: float = _p(
        3.0, "6.2.3",
        "a tap whose ray misses the mesh but passes within this many pixels of its "
        "silhouette (a foot's sole tapped a pixel or two below it) means the limb the "
        "nearest ray that hits shows, to choose the bone it puts a joint on; 0: the bone "
        "nearest the eye, as for a tap in the void (this project's own)", thesis=None,
        range=(0, 100))
    tap_snap_radii: float = _p(
        0.25, "6.2.3",
        "a tap this close (local radii) to a bone node makes that node the joint, moved to "
        "the tap's point, instead of adding a joint beside it", thesis=None, range=(0, 100))
    end_mirror_reach_radii: float = _p(
        3.0, "6.2.2",
        "on a mesh with a mirror plane, two free end joints on either side of it, each the "
        "other's nearest after reflection and within this many of their local radii of the "
        "other's image (a left and a right hand, each stroke over- or undershooting its tip), "
        "both move to their mean: one joint seen twice; 0: each stays where its stroke "
        "ended (this project's own)", thesis=None, range=(0, 100))
    end_mirror_min_radii: float = _p(
        0.1, "6.2.2",
        "... but a pair that mirrors within this many local radii already stays: the plane, "
        "fitted to the surface, is itself only about that sure (this project's own)",
        thesis=None, range=(0, 100))
    piece_link_bone_fraction: float = _p(
        0.5, "6.2.2",
        "a part whose stroke meets, end to end (within chain_meet_radii), the stroke of a "
        "part living on another piece of the mesh (a limb modelled as a separate piece) is "
        "joined to the rig there: on its own piece, the spanning tree of the parts' loops "
        "joins it through that meeting instead of through a loop whose contact score "
        "(select_boundaries) exceeds this fraction of its drawn bone's length, and after "
        "the parts' bones are built its free end there is welded to the other part's joint; "
        "0: every part of a piece is joined to the others through its loops (this "
        "project's own)", thesis=None, range=(0, 100))


@dataclass(frozen=True)
class SkinningParams:
    """Skin mapping and blend weights (6.2.4)."""

    max_influences: int = _p(4, "6.2.4", "influences per vertex", thesis=None, range=(1, 4))
    blend_radii: float = _p(
        1.5, "6.2.4",
        "length of the blend zone at an articulation, in local radii (the joint's distance "
        "to the surface); on the parent side only at a part boundary", thesis=None, range=(0, 100))
    confine_radii: float = _p(
        1.0, "6.2.4",
        "how far behind a joint, in its local radii, a vertex of the parts above it may still "
        "follow the bones at and below it (their weight fades to the bone into the joint "
        "there), so that turning a joint moves nothing farther behind it; this project's own "
        "(an exported rig binds each bone to its head joint); 0 turns it off", thesis=None,
        range=(0, 100))
    confine_root: bool = _p(
        True, "6.2.4",
        "confine_radii also holds back each branch of the skeleton's root: a vertex more "
        "than that far behind the root along where a branch goes keeps none of the "
        "branch's weight (it goes to the root's own frame), so a hand rooted at its wrist "
        "does not turn with the forearm; False: the root is left out, as before. This "
        "project's own", thesis=None)
    branch_blends: bool = _p(
        True, "6.2.4",
        "a part boundary's blend on the parent side leaves out the parent part's vertices "
        "along a bone that ends inside the part (a short branch beside a sibling's loop at "
        "a junction), so that such a branch bends with its own bone; False: every vertex "
        "within the zone. This project's own", thesis=None)
    branch_blend_reach: float = _p(
        3.0, "6.2.4",
        "branch_blends leaves out only a branch that stays within this many local radii (at "
        "its first joint) of where it starts: a longer one ending inside the part is the "
        "part's own body (a torso rooted at its junction), which the loop blends as "
        "before; this project's own", thesis=None, range=(0.0, 100.0))
    smoothing: str = _p(
        "none", "6.2.4",
        "'none': the thesis' nearest-node weights as they are, which jump from bone to bone "
        "along the seams where one part's bones meet; 'heat': the weights diffuse across "
        "those seams (bone heat, Baran & Popovic 2007, attached to each vertex's bone under "
        "the thesis' weights; skeletor_core.skinning.heat). An option, off by default: "
        "benchmarks/deform_quality.py decides. This project's own, not the thesis'",
        thesis="none", choices=("none", "heat"))
    heat_strength: float = _p(
        1.0, "6.2.4",
        "Baran & Popovic's c: how strongly each vertex keeps its own bone, H = c / d^2 with d "
        "its distance to the nearest bone; smaller blends over a wider band. This project's "
        "own", thesis=None, range=(0.01, 100.0))
    heat_drop: float = _p(
        0.05, "6.2.4",
        "bone weights under this are cut (continuously: every weight loses it) so that a "
        "vertex has no far-away influences. This project's own", thesis=None,
        range=(0.0, 0.2))


@dataclass(frozen=True)
class DeformParams:
    """Posing: LBS with Laplacian correction (2.6, 7.1)."""

    constraint_weight: float = _p(
        1.0, "2.6.2", "omega of Eq. 2.6.7: weight of the positional constraints", thesis=None,
        range=(0, 1000000.0), open="lo")
    laplacian: str = _p(
        "cotangent", "2.6.2", "'uniform' (Eq. 2.6.5, D - A) or 'cotangent'", thesis="uniform",
        choices=("uniform", "cotangent"))
    roi_rings: int = _p(
        3, "7.1",
        "the region of interest grows this many edge rings beyond the vertices whose "
        "weights blend affected and unaffected joints", thesis=None, range=(0, 1000))
    blend_tolerance: float = _p(
        0.05, "7.1",
        "a vertex seeds the region of interest when no rigidly moving set of joints holds more "
        "than 1 - this of its skin weight (or it sits on a seam between hard weights)",
        thesis=None, range=(0, 1))
    roi_extent: float = _p(
        2.5, "7.1",
        "the region of interest also holds every vertex within this many local limb radii "
        "(geodesic distance) of the blending vertices, so that the rigid LBS pieces left "
        "outside it do not overlap at large bends", thesis=None, range=(0, 100))
    rotation_weights: str = _p(
        "smooth", "7.1",
        "weights that blend the joint rotations turning each differential coordinate: "
        "'skin' (the vertex's own skin weights) or 'smooth' (the skin weights filled in "
        "smoothly over the region of interest from its border)", thesis=None,
        choices=("smooth", "skin"))
    rotate_coordinates: bool = _p(
        True, "7.1",
        "rotate each vertex's Laplacian coordinate by its blended LBS rotation before solving "
        "(plain coordinates do not turn with the limb and shear the surface)", thesis=None)
    rotation_iterations: int = _p(
        0, "7.1",
        "local-global (as-rigid-as-possible, Sorkine & Alexa 2007; not from the thesis) "
        "refinements of the rotations of the differential coordinates: each fits every "
        "support vertex's rotation to its one-ring in the current solution and solves "
        "again with the same factor for the ARAP targets; 0 (default): the blended LBS "
        "rotations only. 1 keeps more volume and meets the 1/5-of-LBS intersection goal in "
        "more bends of the shared models, but each iteration adds about 10 ms per frame at "
        "20k vertices; more let low-poly limb ends swing away from LBS", thesis=None, range=(0, 20))
    preserve_volume: bool = _p(
        True, "2.6.3",
        "keep each closed component's rest volume, which Laplacian deformation alone loses "
        "(2.6.3), as a constraint of the solve: the least-squares solution of that volume "
        "(a Lagrange multiplier per component with the same factor, the squeezed inside of a "
        "bend swelling least; deform/volume.py); two more solves a frame, in the drag too "
        "(docs/deform.md gives the cost)", thesis=None)
    volume_step_cap: float = _p(
        5.0, "2.6.3",
        "a safeguard of preserve_volume: each Newton step of the volume constraint is "
        "shortened so that no solved vertex moves farther than this many times the region's "
        "median rest distance of its solved vertices to the nearest skeleton point, joint or "
        "bone node (a tiny rate of volume change against the deficit would throw "
        "vertices); this project's own",
        thesis=None, range=(0.0, 100.0), open="lo")
    volume_steps: int = _p(
        2, "2.6.3",
        "Newton steps of preserve_volume's linearised volume constraint, each one solve of "
        "three right-hand sides per closed component (in the drag too); this project's own",
        thesis=None, range=(1, 20))
    squeeze_smoothing: int = _p(
        10, "2.6.3",
        "ring-averaging passes over the squeeze ratio (the rest area the surface kept) that "
        "weights preserve_volume's gradient; this project's own", thesis=None, range=(0, 100))
    squeeze_power: float = _p(
        4.0, "2.6.3",
        "preserve_volume's gradient is scaled by the smoothed squeeze ratio (at most 1) to "
        "this power, so that the squeezed inside of a bend, where there is no room, swells "
        "least; 0: evenly. This project's own", thesis=None, range=(0.0, 16.0))
    contact: bool = _p(
        True, "7.1",
        "after the solve, push the skin of the two sides of a bend apart where their "
        "triangles cross: each solved vertex behind a crossing triangle moves out to "
        "contact_offset in front of it, the skin around it with it (the smoothest "
        "correction of the solve's own energy that does so; implicit skinning's contact, "
        "Vaillant et al. 2013, simplified; deform/contact.py); in deform() only, not in the "
        "drag's frames; not from the thesis", thesis=None)
    contact_offset: float = _p(
        0.1, "7.1",
        "how far in front of the crossing triangle's plane the contact step puts a pushed "
        "vertex, in median edge lengths of the region; this project's own", thesis=None,
        range=(0.0, 10.0))
    contact_depth: float = _p(
        1.0, "7.1",
        "the contact step leaves vertices deeper than this many local radii (the region's "
        "median distance to the skeleton's joints) behind the crossing triangle; this "
        "project's own", thesis=None, range=(0.0, 10.0), open="lo")
    contact_over: float = _p(
        1.5, "7.1",
        "the contact step pushes a vertex only where it lies over the crossing triangle: "
        "within this many of the triangle's radii of its centre, along its plane; this "
        "project's own", thesis=None, range=(0.0, 100.0), open="lo")
    contact_max_pushed: int = _p(
        400, "7.1",
        "the most vertices the contact step pushes in one round (the farthest behind "
        "first), each one right-hand side of a solve; this project's own", thesis=None,
        range=(1, 100000))
    contact_rounds: int = _p(
        3, "7.1",
        "rounds of the contact step, each on the crossing pairs the last one left; this "
        "project's own", thesis=None, range=(1, 20))
    limb_hold: float = _p(
        0.95, "7.1",
        "when the correction's limb misses its rigid turn by more than guard_follow (a short "
        "limb the region of interest covers lags behind), the guard solves again with the "
        "region's vertices that have at least this much weight on the moving joints drawn "
        "to their LBS positions, before it falls back to LBS; 0: never; this project's own",
        thesis=None, range=(0.0, 1.0))
    guard: bool = _p(
        True, "7.1",
        "show LBS instead of a correction that does not follow the skeleton (its limb misses "
        "the rigid turn of its joints by more than guard_follow, and by more than LBS) or "
        "that has more new self-intersecting triangle pairs (not the rest mesh's own) near "
        "the joint than LBS, and drop a "
        "volume restoration that adds pairs; not from the thesis", thesis=None)
    guard_follow: float = _p(
        0.1, "7.1",
        "the guard's limit on how far the limb (the vertices with at least half their weight "
        "on the turned joints) may miss the rigid turn of its joints, as a fraction of the "
        "distance that turn moves it (issue 13's failed bend); this project's own",
        thesis=None, range=(1e-3, 1.0))
    guard_volume: float = _p(
        0.2, "7.1",
        "the guard also does not show a correction that changes the volume of a closed piece "
        "it moves by more than LBS does plus this fraction of the piece's rest volume (a "
        "thin closed sheet or an eye the region reaches half-anchored swells); this "
        "project's own", thesis=None, range=(1e-3, 10.0))
    check_angle_deg: float = _p(
        90.0, "7.1",
        "the deformation check bends each articulation joint this far both ways about two "
        "axes perpendicular to each of its bones (skeletor-rig --check-deform); not from the "
        "thesis", thesis=None, range=(1.0, 180.0))
    check_pairs: float = _p(
        0.25, "7.1",
        "the check flags a joint where a bend makes more new self-intersecting triangle pairs "
        "than this fraction of the faces near the joint; this project's own", thesis=None,
        range=(1e-4, 1.0))
    check_volume: float = _p(
        0.5, "7.1",
        "the check flags a joint where a bend changes the enclosed volume by more than this "
        "fraction of the volume near the joint; this project's own", thesis=None,
        range=(1e-3, 10.0))
    check_stretch: float = _p(
        3.0, "7.1",
        "the check flags a joint where a bend stretches or squeezes an edge near the joint by "
        "more than this fraction of its length; this project's own", thesis=None,
        range=(1e-3, 100.0))
    solver: str = _p(
        "auto", "7.1",
        "sparse solver for the factored system: 'auto' (CHOLMOD, then cholespy, when "
        "installed, else SuperLU), 'superlu', 'cholmod' or 'cholespy'", thesis="cholmod",
        choices=("auto", "superlu", "cholmod", "cholespy"))


@dataclass(frozen=True)
class SymmetryParams:
    """The mesh's mirror plane for drawing one side (issue 16; this project's own, not the
    thesis')."""

    samples: int = _p(
        4000, "issue 16",
        "area-uniform surface samples the plane is matched on (more: a finer residual, "
        "slower)", thesis=None, range=(200, 20000))
    fit_samples: int = _p(
        1000, "issue 16",
        "of those, how many are reflected at each refinement step", thesis=None,
        range=(50, 20000))
    coarse_samples: int = _p(
        250, "issue 16",
        "of those, how many score each candidate direction of the coarse search",
        thesis=None, range=(20, 5000))
    directions: int = _p(
        300, "issue 16",
        "candidate plane normals spread over a hemisphere for the coarse search (the "
        "principal axes and the file's axes are added)", thesis=None, range=(0, 1000))
    refine: int = _p(
        4, "issue 16",
        "the best this many distinct candidates are refined (reflective ICP)", thesis=None,
        range=(1, 10))
    distinct_deg: float = _p(
        15.0, "issue 16",
        "refined candidates differ by at least this angle", thesis=None, range=(0.0, 90.0))
    shrink_steps: int = _p(
        5, "issue 16",
        "refinement steps over which the matching distance shrinks from "
        "coarse_tolerance_factor tolerances to one (each candidate gets these on the coarse "
        "samples, the best one then up to 'iterations' on the fit samples)", thesis=None,
        range=(1, 20))
    iterations: int = _p(
        20, "issue 16",
        "refinement steps of the best candidate at most (it stops once the plane holds "
        "still)", thesis=None, range=(1, 100))
    tolerance: float = _p(
        0.01, "issue 16",
        "a surface sample mirrors onto the surface when its mirror image lies within this "
        "distance (fraction of the mesh scale) of another sample facing the same way",
        thesis=None, range=(1e-5, 0.5))
    coarse_tolerance_factor: float = _p(
        4.0, "issue 16",
        "matching distance of the coarse search and the first refinement steps, in "
        "tolerances (a plane through the centroid may sit off the true one)", thesis=None,
        range=(1.0, 100.0))
    max_normal_angle_deg: float = _p(
        45.0, "issue 16",
        "a mirrored sample and its match must face the same way within this angle",
        thesis=None, range=(0.0, 180.0))
    min_confidence: float = _p(
        0.75, "issue 16",
        "a mesh has a mirror plane when at least this fraction of its surface area mirrors "
        "onto the surface; below, strokes apply as drawn", thesis=None, range=(0.0, 1.0))
    part_match: float = _p(
        0.02, "issue 16",
        "mirror mode: a part whose mirrored strokes clustered differently is paired with the "
        "part whose reference bone lies nearest its reflection, within this mean distance "
        "(fraction of the mesh scale)", thesis=None, range=(0.0, 1.0))
    joint_on_plane: float = _p(
        0.02, "issue 16",
        "mirror mode: a skeleton joint whose parts are all their own mirror images (a torso, "
        "a head) lies on the plane, and is its own mirror image, within this distance of it "
        "(fraction of the mesh scale)", thesis=None, range=(0.0, 0.5))


@dataclass(frozen=True)
class NamingParams:
    """Which joint is which, for humanoid and structural names (this project's own, not the
    thesis'; lengths are fractions of the skeleton's largest extent)."""

    spine_joint_fraction: float = _p(
        0.2, "names", "a chain between two junctions (a spine) gets a joint of its own this "
        "far along it (a fraction of its length), so that bending it leaves the first "
        "junction's other branches still", thesis=None, range=(0.0, 1.0))
    foot_height_band: float = _p(
        0.15, "names", "a tip at most this much above the lowest tip can be the other foot; "
        "tips this low are legs in structural names", thesis=None, range=(0.0, 1.0))
    min_lateral: float = _p(
        0.03, "names", "the two feet are at least this far apart sideways", thesis=None,
        range=(0.0, 1.0))
    min_leg_height: float = _p(
        0.1, "names", "the hips are at least this far above the feet (a chibi figure's legs "
        "are an eighth of its height)", thesis=None,
        range=(0.0, 1.0))
    max_spine_tilt_deg: float = _p(
        45.0, "names", "a biped's spine, hips to head, leans at most this far from up (degrees; "
        "a quadruped's runs along the ground)", thesis=None, range=(0.0, 90.0))
    min_hand_height: float = _p(
        0.25, "names", "a biped's hands are at least this far above its feet (arms that reach "
        "the ground are front legs)", thesis=None, range=(0.0, 1.0))
    min_arm_length: float = _p(
        0.15, "names", "each arm, from the spine to its tip, is at least this long",
        thesis=None, range=(0.0, 1.0))
    elbow_fraction: float = _p(
        0.52, "names", "where the elbow lies along the arm, from the chest junction to the tip "
        "(human proportions)", thesis=None, range=(0.0, 1.0))
    wrist_fraction: float = _p(
        0.8, "names", "where the wrist lies along the arm, from the chest junction to the tip",
        thesis=None, range=(0.0, 1.0))
    knee_fraction: float = _p(
        0.5, "names", "where the knee lies along the leg, from the hips to the tip",
        thesis=None, range=(0.0, 1.0))
    ankle_fraction: float = _p(
        0.9, "names", "where the ankle lies along the leg, from the hips to the tip",
        thesis=None, range=(0.0, 1.0))
    limb_fraction_tolerance: float = _p(
        0.2, "names", "a joint this far (as a fraction of the limb) from the expected place of "
        "an elbow, wrist, knee or ankle is not taken for it", thesis=None, range=(0.0, 1.0))
    midline_tolerance: float = _p(
        0.04, "names", "a chain whose ends lie this close to the symmetry plane is on the "
        "midline (a spine, a tail, a head: no .L / .R)", thesis=None, range=(0.0, 1.0))
    mirror_tolerance: float = _p(
        0.1, "names", "a chain's tip mirrored across the plane lies this close to its "
        "partner's tip for the two to be a .L / .R pair", thesis=None, range=(0.0, 1.0))


@dataclass(frozen=True)
class ProxyParams:
    """High-poly models: the method runs on a simplified copy, the rig is delivered at full
    resolution (issue 14; this project's own, not the thesis')."""

    max_faces: int = _p(
        50000, "issue 14",
        "a mesh with more faces than this is rigged on a quadric-simplified copy (the proxy) "
        "of this many faces; the weights and the parts are carried back to every vertex and "
        "face of the mesh as loaded, and posing runs its correction on the proxy",
        thesis=None, range=(1000, 10000000))
    candidates: int = _p(
        4, "issue 14",
        "each full-resolution vertex is tied to the nearest point of the proxy faces whose "
        "centroids lie nearest to it, this many (more: fewer misplaced ties on thin, folded "
        "parts, slower)", thesis=None, range=(1, 64))
    jitter: float = _p(
        0.001, "issue 14",
        "before simplifying, every vertex is moved by up to this fraction of the median edge "
        "length (a fixed pseudo-random pattern, so the proxy is the same every time): on "
        "exactly flat or straight stretches (a subdivided low-poly model) the simplifier "
        "refuses almost every collapse and stops far above its target",
        thesis=None, range=(0, 0.1))
    flip_angle_deg: float = _p(
        10.0, "issue 14",
        "the proxy's triangles are made Delaunay by edge flips where two faces meet at most "
        "this far from flat (the simplifier leaves slivers on flat stretches, which break the "
        "cotangent weights and the intersection checks); 0: no flips", thesis=None,
        range=(0, 60))


@dataclass(frozen=True)
class Params:
    """All parameters of the pipeline, grouped by stage."""

    projection: ProjectionParams = field(default_factory=ProjectionParams)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)
    topology: TopologyParams = field(default_factory=TopologyParams)
    clustering: ClusteringParams = field(default_factory=ClusteringParams)
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    skeleton: SkeletonParams = field(default_factory=SkeletonParams)
    skinning: SkinningParams = field(default_factory=SkinningParams)
    deform: DeformParams = field(default_factory=DeformParams)
    symmetry: SymmetryParams = field(default_factory=SymmetryParams)
    naming: NamingParams = field(default_factory=NamingParams)
    proxy: ProxyParams = field(default_factory=ProxyParams)


@dataclass(frozen=True)
class SurfaceParams:
    """Meshes made of several pieces, the union of their solids (``geometry/surface.py``).

    Not a group of :class:`Params`: the geometry reads them through :data:`SURFACE`,
    and caches what they decide on the mesh (its skin vertices), once per mesh and
    not per run, so they cannot be set for one rig.  Their defaults lie in their
    ranges (``tests/core/test_params_ranges.py``).
    """

    touch_gap: float = _p(
        1e-4, "6.2.3",
        "surfaces of two pieces closer than this (fraction of the mesh scale) along a ray "
        "touch there (a plate lying on a face, pieces that meet): neither lies inside the "
        "other, and both are skin (this project's own)",
        thesis=None, range=(0, 0.1))
    shell_crossings: int = _p(
        4, "6.2.3",
        "a section ray whose first hit is on another piece than the section's own (an eye "
        "in an open head, a tooth) is followed through at most this many crossings to reach "
        "its own piece's surface behind (this project's own)",
        thesis=None, range=(1, 64))


#: The fixed values of :class:`SurfaceParams` that the geometry reads.
SURFACE = SurfaceParams()


@dataclass(frozen=True)
class InputParams:
    """Bounds the readers hold every input file to (``io/mesh.py``, ``io/scene.py``,
    ``io/pose.py``; issue 14, robustness; this project's own, not the thesis').

    Not a group of :class:`Params`: a file is read before any rig's parameters
    apply, and the same file must load the same way whatever is set.  The
    readers read them through :data:`INPUT`; their defaults lie in their ranges
    (``tests/core/test_params_ranges.py``).
    """

    max_coordinate: float = _p(
        1e30, "issue 14",
        "largest coordinate of a mesh vertex a face uses, or of a pose file's target: beyond "
        "it squared lengths and areas overflow double precision, and glTF's 32-bit floats "
        "(at most 3.4e38) cannot hold the export; a larger one is refused, naming it (this "
        "project's own)", thesis=None, range=(1.0, 1e38))
    min_extent: float = _p(
        1e-30, "issue 14",
        "smallest bounding-box diagonal of the vertices the faces use: below it products of "
        "lengths underflow double precision; a smaller model is refused, naming it (this "
        "project's own)", thesis=None, range=(0.0, 1e-6))
    instance_factor: int = _p(
        16, "issue 14",
        "a glTF scene may place at most this many times the vertices the file stores (every "
        "node that names a mesh copies it), beyond instanced_floor: a character placed a few "
        "times, or one buffer shared by a dozen materials' primitives, stays far below; a "
        "small file that places one mesh 10^4 times (gigabytes of vertices) is refused "
        "before any is placed (this project's own)", thesis=None, range=(1, 10000))
    instanced_floor: int = _p(
        1_000_000, "issue 14",
        "vertices a glTF scene may place whatever the file stores (a small prop copied many "
        "times) (this project's own)", thesis=None, range=(1, 100_000_000))


#: The fixed values of :class:`InputParams` that the readers read.
INPUT = InputParams()


def describe(params: Params | None = None) -> list[dict]:
    """Every parameter as a dict: ``group``, ``name``, ``value``, ``default``,
    ``thesis``, ``section``, ``doc``, and ``range`` (and ``open``) or ``choices``."""
    params = params or Params()
    out = []
    for group in fields(params):
        sub = getattr(params, group.name)
        for f in fields(sub):
            row = {
                "group": group.name,
                "name": f.name,
                "value": getattr(sub, f.name),
                "default": f.default,
            }
            row.update(f.metadata)
            out.append(row)
    return out


def interval(meta) -> str:
    """A valid range as text, e.g. ``(0, 180]``, from a field's metadata or a
    :func:`describe` row."""
    lo, hi = meta["range"]
    opening = meta.get("open", "")
    left = "(" if opening in ("lo", "both") else "["
    right = ")" if opening in ("hi", "both") else "]"
    return f"{left}{lo:g}, {hi:g}{right}"


def _in_range(spec, v: float) -> bool:
    lo, hi = spec.metadata["range"]
    opening = spec.metadata.get("open", "")
    above = v > lo if opening in ("lo", "both") else v >= lo
    below = v < hi if opening in ("hi", "both") else v <= hi
    return above and below


def _real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def check_value(group: str, spec, value):
    """``value`` for the field ``spec`` of ``group``, converted to the field's type.

    Raises
    ------
    ValueError
        The value is of the wrong kind or outside the field's range; the
        message names ``params.GROUP.NAME``, its range and the value.
    """
    name = f"params.{group}.{spec.name}"
    default, meta = spec.default, spec.metadata
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        return bool(value)
    if "choices" in meta or isinstance(default, str):
        choices = meta.get("choices", ())
        if value not in choices:
            raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, "
                             f"got {value!r}")
        return value
    if isinstance(default, tuple):
        try:
            items = tuple(value)
        except TypeError:
            items = (value,)
        if len(items) != len(default) or not all(_real(x) for x in items):
            raise ValueError(f"{name} must be {len(default)} finite numbers, got {value!r}")
        if not all(_in_range(spec, x) for x in items) or not sum(items) > 0:
            raise ValueError(f"{name} must be {len(default)} numbers in {interval(spec.metadata)}, "
                             f"not all zero, got {value!r}")
        return tuple(float(x) for x in items)
    if isinstance(value, np.generic):
        value = value.item()
    integer = isinstance(default, int)
    kind = "an integer" if integer else "a number"
    if not _real(value) or (integer and float(value) != int(value)):
        raise ValueError(f"{name} must be {kind} in {interval(spec.metadata)}, got {value!r}")
    if not _in_range(spec, value):
        shown = int(value) if integer else value
        raise ValueError(f"{name} must be in {interval(spec.metadata)}, got {shown!r}")
    return int(value) if integer else float(value)


def check_params(params, groups=None) -> None:
    """Check every parameter of ``params`` (or of the named groups) against its range.

    Also the relations between parameters (``skeleton.min_bands`` at most
    ``skeleton.max_bands``).  Called once at each public entry of the
    pipeline, so a bad value is refused before any work with a message that
    names it, not deep inside a stage.

    Raises
    ------
    TypeError
        ``params`` is not a :class:`Params`.
    ValueError
        A value is out of its range; the message names the parameter.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be a skeletor_core.params.Params, got "
                        f"{type(params).__name__}")
    for group in fields(params):
        if groups is not None and group.name not in groups:
            continue
        sub = getattr(params, group.name)
        for spec in fields(sub):
            check_value(group.name, spec, getattr(sub, spec.name))
    sk = params.skeleton
    if (groups is None or "skeleton" in groups) and sk.min_bands > sk.max_bands:
        raise ValueError(f"params.skeleton.min_bands must be at most params.skeleton.max_bands "
                         f"({sk.max_bands}), got {sk.min_bands}")


def with_value(params: Params, group: str, name: str, value) -> Params:
    """A copy of ``params`` with one parameter changed, checked by type and range.

    A number may be given as text (``"0.5"``, ``"1e3"``), as the command line
    and text fields do; a tuple as a sequence of numbers.
    """
    if not any(f.name == group for f in fields(params)):
        raise ValueError(f"unknown parameter group {group!r}")
    sub = getattr(params, group)
    spec = {f.name: f for f in fields(sub)}
    if name not in spec:
        raise ValueError(f"unknown parameter {group}.{name}")
    default = spec[name].default
    if isinstance(value, str) and not isinstance(default, (str, bool)) \
            and "choices" not in spec[name].metadata:
        try:
            value = (tuple(float(x) for x in value.split(",")) if isinstance(default, tuple)
                     else float(value))
        except ValueError:
            pass  # check_value names the parameter and the text
    value = check_value(group, spec[name], value)
    new = replace(params, **{group: replace(sub, **{name: value})})
    check_params(new, groups=(group,))  # the relations with the group's other values
    return new
