"""Every threshold of the method, in one place, with its thesis default.

Each field carries metadata: ``section`` (the thesis section that introduces
it), ``thesis`` (the value the thesis states, or ``None`` where it gives none
and we chose one) and ``doc``.  Lengths are fractions of the mesh's bounding
box diagonal (:attr:`skeletor_core.types.Mesh.scale`) unless a field says
otherwise, so that results do not change when the mesh is scaled.

Use :func:`describe` to list them (the app's parameter panel does) and
``dataclasses.replace`` to change one::

    p = Params()
    p = dataclasses.replace(p, clustering=dataclasses.replace(p.clustering, max_angle_deg=30))
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace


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
        thesis=None)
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
    max_screen_step: float = _p(
        3.0, "4.2.1",
        "stroke points are resampled so that consecutive points are at most this many "
        "pixels apart before projection",
        thesis=None)
    min_points: int = _p(
        2, "4.2.1",
        "a run of consecutive hitting rays shorter than this is dropped (a stroke is split "
        "where its rays miss the mesh)",
        thesis=None)
    min_run_fraction: float = _p(
        0.1, "4.2.1",
        "a run holding less than this fraction of the stroke's (resampled) points is dropped: "
        "a stroke that grazes a silhouette or crosses an occluder for a moment makes no bone",
        thesis=None)
    max_depth_slope: float = _p(
        10.0, "4.2.1",
        "the front layer jumps (the stroke left the surface it was drawn on) where two "
        "neighbouring front hits lie farther apart along the ray than this many times their "
        "distance across it",
        thesis=None)
    surface_jumps: str = _p(
        "drop", "4.2.1",
        "what becomes of the pieces of a stroke beyond a jump onto another part in front or "
        "behind: 'drop' (only the run's main surface is kept: an overshooting end or an "
        "occluder crossed is not the bone drawn) or 'split' (each piece its own run)",
        thesis=None, choices=("drop", "split"))
    coincident_hits: float = _p(
        1e-6, "footnote 4",
        "hits along one ray closer than this (fraction of the mesh scale) are one surface "
        "layer (a ray through an edge or a vertex reports every face there)",
        thesis=None)


@dataclass(frozen=True)
class SmoothingParams:
    """Sketched-bone smoothing (4.2.3), also used for skeleton bones (6.2.3)."""

    angle_deg: float = _p(
        160.0, "4.2.3",
        "theta: a point whose angle v[i-1] v[i] v[i+1] is below this is moved", thesis=None)
    step: float = _p(
        0.5, "4.2.3",
        "delta: a point moves delta*d toward the chord v[i-1] v[i+1] (d its distance to it)",
        thesis=None)
    distance: float = _p(
        0.002, "4.2.3",
        "epsilon: a point still farther than this from its chord after a move is moved again "
        "(fraction of the mesh scale)", thesis=None)
    max_iterations: int = _p(400, "4.2.3", "iteration limit of the smoothing loop")


@dataclass(frozen=True)
class TopologyParams:
    """Douglas-Peucker topology check (4.3)."""

    split_angle_deg: float = _p(
        100.0, "4.3",
        "ang: a polyline is split at its farthest point from the chord when the angle there "
        "is below this")
    min_piece_fraction: float = _p(
        0.1, "4.3",
        "a split is not made when a piece would be shorter than this fraction of the whole "
        "polyline (a flick at a stroke's end is not a bone)",
        thesis=None)


@dataclass(frozen=True)
class ClusteringParams:
    """Clustering sketched bones into reference bones (4.4, merging 4.5)."""

    max_angle_deg: float = _p(
        45.0, "4.4", "orientation: bones whose end-to-end lines form at most this angle group")
    overlap_fraction: float = _p(
        0.5, "4.4",
        "overlapping: the closest points on the base bone to the active bone's ends must be "
        "at least this fraction of a bone's length apart (which bone: overlap_rule)")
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
        thesis=None)
    same_limb_factor: float = _p(
        0.5, "4.4",
        "overlapping bones must run inside the same limb: the same_limb_quantile of the "
        "distances from each bone's overlap to the other bone at most this many layer "
        "distances of the thicker bone (0.5: within the limb's radius); 0: off",
        thesis=None)
    same_limb_quantile: float = _p(
        0.25, "4.4",
        "which quantile of the node-to-bone distances over the overlap is compared (a low "
        "one: a redrawn chain whose part inside the body lies elsewhere from each view still "
        "runs inside the same limb along the rest)",
        thesis=None)
    plane_band: float = _p(
        0.003, "4.4",
        "locality: triangles within this distance of the cutting plane (fraction of the mesh "
        "scale) form a bone's cross-section", thesis=None)
    locality_stations: int = _p(
        3, "4.4",
        "locality is tested at this many points evenly spread along the overlap (1: its "
        "middle, as in the thesis; 3: also its quarter points, so that strokes fanning out "
        "from a shared root do not merge) and must hold at every one", thesis=1)


@dataclass(frozen=True)
class SegmentationParams:
    """Multiple-region growing (ch. 5)."""

    metric: str = _p(
        "5.4.6", "5.4.6", "which metric orders the region growing: '5.4.6' or '5.4.2'",
        choices=("5.4.6", "5.4.2"))
    weights_546: tuple = _p(
        (0.4, 0.2, 0.2, 0.2), "5.4.6",
        "w1..w4 of Eq. 5.4.6: curvature C, bone distance D_B, orientation f1, boundary f2 "
        "(footnote 12)")
    weights_542: tuple = _p(
        (0.2, 0.4, 0.2, 0.2), "5.4.2",
        "w1..w4 of Eq. 5.4.2: centre distance, normal change, curvature C, bone distance D_B "
        "(footnote 10)")
    distance_unit: str = _p(
        "scale", "5.4.2",
        "the length D_B and |p-q| are divided by, so the metric is scale-free: 'scale' (the "
        "bounding-box diagonal) or 'edge' (the mean edge length)",
        thesis=None, choices=("scale", "edge"))
    bone_tolerance: float = _p(
        0.001, "5.4.2",
        "reference bones are simplified (Douglas-Peucker) to this deviation (fraction of the "
        "mesh scale) before distances to them are measured; 0 for exact", thesis=None)
    bone_end_margin: float = _p(
        0.1, "5.4.2.3",
        "fraction of each reference bone's length at each end that the distance and "
        "orientation terms and the seeds leave out: a stroke's ends over- or undershoot, and "
        "a bone poking into the neighbouring part claims its faces while one stopping short "
        "still floods to its end; 0: the whole bone",
        thesis=None)
    connected_parts: bool = _p(
        True, "5.4.2.3",
        "a piece of a part cut off from the rest of it on the same connected component (its "
        "seeds split by another region) is given back to its neighbours by growing again",
        thesis=None)


@dataclass(frozen=True)
class SkeletonParams:
    """Bones by level-set diagrams and skeleton construction (ch. 6)."""

    open_boundary_min_perimeter: float = _p(
        0.05, "6.2.2",
        "open-end boundaries shorter than this (fraction of the mesh scale) are ignored "
        "(Figure 6-3)", thesis=None)
    open_end_needs_bone: bool = _p(
        True, "6.2.2",
        "an open-end boundary starts a bone only when the part's reference bone reaches it (an "
        "end within the loop's radius plus the local radius of its centre): the bone "
        "structure is the reference bone's; False: every large enough hole does (Figure 6-3)",
        thesis=False)
    band_width: float = _p(
        0.5, "6.2.2",
        "width of a level band as a fraction of the part's mean radius: the number of bands "
        "follows the part's size", thesis=None)
    dp_split_angle_deg: float = _p(
        100.0, "6.2.3", "Douglas-Peucker joint insertion on bones (4.3 applied in 6.2.3)")
    dp_stroke_angle_deg: float = _p(
        170.0, "6.2.3",
        "a joint is also inserted where the user's stroke bends below this angle on the screen "
        "(Douglas-Peucker on the stroke drawn along a limb chain: a bend of 10 degrees or "
        "more; on the reference bone when no strokes are given), if its pieces are "
        "dp_min_piece_radii long; 0 or at most dp_split_angle_deg: only the skeleton bone's "
        "own bends count", thesis=None)
    dp_min_angle_deg: float = _p(
        30.0, "6.2.3",
        "no Douglas-Peucker joint where a bone folds back on itself (angle between its ends "
        "at the split point below this)", thesis=None)
    dp_min_piece_radii: float = _p(
        2.0, "6.2.3",
        "a Douglas-Peucker joint is inserted only where both pieces are at least this many "
        "local radii (the joint's distance to the surface) long", thesis=None)
    max_bands: int = _p(
        256, "6.2.2", "upper limit on the level bands of one level-set diagram", thesis=None)
    junction_merge_radii: float = _p(
        1.0, "6.2.2",
        "a junction closer than this many local radii (its depth inside the mesh) to one of "
        "its bones' boundary joints is that joint: the bones meet there (0: never merge)",
        thesis=None)
    bone_follow_radii: float = _p(
        1.0, "6.2.2",
        "a 1-end or 2-end part's level-set bone whose nodes lie farther than this many local "
        "radii from the part's reference bone (median) follows the reference bone instead: "
        "the part grew beside its stroke and its level sets trace a patch; a multiple-end "
        "part's bone that far from the line between its joints becomes straight, where "
        "inside (0: never)",
        thesis=None)
    min_bone_radii: float = _p(
        0.5, "6.2.3",
        "a bone shorter than this many local radii (the depth of its joints inside the mesh) "
        "is collapsed: its two joints are one articulation (0: keep every bone)", thesis=None)
    joint_meet_radii: float = _p(
        1.0, "6.2.2",
        "two parts' reference bones meet end to end at their boundary when their nearest ends "
        "are closer than this many local radii (the depth of their middle); the boundary "
        "joint is then the middle of the two ends", thesis=None)
    surface_loop_depth: float = _p(
        0.3, "6.2.2",
        "a segment boundary whose cut centre is less than this fraction as deep inside the "
        "mesh as the stroke end facing the other part lies at the surface (a patch grown on "
        "a body's side, no cut across a limb): the joint goes to that stroke end",
        thesis=None)
    min_bands: int = _p(
        2, "6.2.2", "a level-set diagram has at least this many bands", thesis=None)
    band_min_edges: float = _p(
        1.5, "6.2.2",
        "a level band is never thinner than this many mean edge lengths of the part, so that "
        "every band has vertices to form its pieces from", thesis=None)
    min_part_faces: int = _p(
        8, "6.2.2",
        "a 1-end part of fewer faces is too small for a level-set diagram: its bone runs "
        "straight from its boundary joint to where its stroke ends", thesis=None)
    tip_direction_radii: float = _p(
        2.0, "6.2.2",
        "the far tip of a part is where the body's direction leaves the mesh, the direction "
        "taken between the chain's nodes this many and twice this many local radii before "
        "its end (the cap's own nodes are off the axis)", thesis=None)
    tip_direction_fraction: float = _p(
        0.3, "6.2.2",
        "... but at most this fraction (and twice it) of the chain's length before its end",
        thesis=None)
    tip_patch_radii: float = _p(
        0.5, "6.2.2",
        "the tip is the patch of part vertices within this many local radii of the exit "
        "point, not one vertex, so that its distance field is symmetric about the axis",
        thesis=None)
    tip_sweeps: int = _p(
        2, "6.2.2",
        "a whole component stroked once: how many times its bone is rebuilt between the two "
        "tips found along the previous bone (the first is distorted near an off-axis "
        "extremity)", thesis=None)
    stroke_end_depth: float = _p(
        0.3, "6.2.2",
        "a stroke end lying inside the mesh becomes a part's end joint when it is at least "
        "this fraction as deep as the bone's node nearby (a stroke end on the surface does "
        "not)", thesis=None)
    attachment_gap_fraction: float = _p(
        0.25, "6.2.2",
        "the ends of a multiple-end part get a junction per group when the groups sit "
        "farther apart along its drawn bone than this fraction of the bone (and "
        "attachment_gap_radii part radii): the legs and the arms of a torso stroked from "
        "pelvis to neck", thesis=None)
    attachment_gap_radii: float = _p(
        2.0, "6.2.2", "... and farther than this many mean radii of the part", thesis=None)
    free_end_fraction: float = _p(
        1 / 3, "6.2.2",
        "the end of a multiple-end part's drawn bone that no boundary covers is a free end "
        "with a bone of its own when it lies farther than this fraction of the drawn bone "
        "(and free_end_radii local radii) from every boundary centre", thesis=None)
    free_end_radii: float = _p(
        2.0, "6.2.2", "... and farther than this many local radii", thesis=None)
    junction_iterations: int = _p(
        50, "6.2.2",
        "Weiszfeld iterations for the junction point, the least summed distance to the "
        "bones of a multiple-end part and its drawn bone", thesis=None)
    junction_gap_spacing: float = _p(
        0.5, "6.2.2",
        "the nodes of a bone cut at a junction that lie closer to the junction than this "
        "fraction of the bone's mean node spacing are dropped", thesis=None)
    smoothing_passes: int = _p(
        2, "6.2.3",
        "the bones are smoothed this many times, crowded nodes thinned out before each pass "
        "(the smoothing draws nodes together at sharp turns)", thesis=None)
    crowded_node_fraction: float = _p(
        0.4, "6.2.3",
        "a bone node closer than this fraction of the bone's median node spacing to the "
        "previous point (or to the tail) is dropped: a node next to a joint makes a kink too "
        "short for the smoothing's distance test", thesis=None)
    inside_rounds: int = _p(
        4, "6.2.3",
        "rounds of the keep-inside smoothing: the nodes the smoothing moved outside go back "
        "toward their place before smoothing and are fixed, the others are smoothed again",
        thesis=None)
    stroke_bend_radii: float = _p(
        1.0, "6.2.3",
        "a bend of the screen stroke places a joint on the part's drawn bone when the bend's "
        "ray passes within this many local radii of it", thesis=None)


@dataclass(frozen=True)
class SkinningParams:
    """Skin mapping and blend weights (6.2.4)."""

    max_influences: int = _p(4, "6.2.4", "influences per vertex", thesis=None)
    blend_radii: float = _p(
        1.5, "6.2.4",
        "length of the blend zone at an articulation, in local radii (the joint's distance "
        "to the surface); on the parent side only at a part boundary", thesis=None)


@dataclass(frozen=True)
class DeformParams:
    """Posing: LBS with Laplacian correction (2.6, 7.1)."""

    constraint_weight: float = _p(
        1.0, "2.6.2", "omega of Eq. 2.6.7: weight of the positional constraints", thesis=None)
    laplacian: str = _p(
        "cotangent", "2.6.2", "'uniform' (Eq. 2.6.5, D - A) or 'cotangent'", thesis="uniform",
        choices=("uniform", "cotangent"))
    roi_rings: int = _p(
        3, "7.1",
        "the region of interest grows this many edge rings beyond the vertices whose "
        "weights blend affected and unaffected joints", thesis=None)
    blend_tolerance: float = _p(
        0.05, "7.1",
        "a vertex seeds the region of interest when no rigidly moving set of joints holds more "
        "than 1 - this of its skin weight (or it sits on a seam between hard weights)",
        thesis=None)
    roi_extent: float = _p(
        2.5, "7.1",
        "the region of interest also holds every vertex within this many local limb radii "
        "(geodesic distance) of the blending vertices, so that the rigid LBS pieces left "
        "outside it do not overlap at large bends", thesis=None)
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
        "20k vertices; more let low-poly limb ends swing away from LBS", thesis=None)
    preserve_volume: bool = _p(
        False, "2.6.3",
        "after the solve, move the region of interest away from the skeleton (most at the "
        "blending vertices, nothing at the anchors) so that each closed component keeps its "
        "rest volume, which Laplacian deformation alone loses (2.6.3); off by default: on "
        "real characters the swelling adds self-intersections", thesis=None)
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
        "slower)", thesis=None, range=(200, 200000))
    fit_samples: int = _p(
        1000, "issue 16",
        "of those, how many are reflected at each refinement step", thesis=None,
        range=(50, 200000))
    coarse_samples: int = _p(
        250, "issue 16",
        "of those, how many score each candidate direction of the coarse search",
        thesis=None, range=(20, 200000))
    directions: int = _p(
        300, "issue 16",
        "candidate plane normals spread over a hemisphere for the coarse search (the "
        "principal axes and the file's axes are added)", thesis=None, range=(0, 5000))
    refine: int = _p(
        4, "issue 16",
        "the best this many distinct candidates are refined (reflective ICP)", thesis=None,
        range=(1, 50))
    distinct_deg: float = _p(
        15.0, "issue 16",
        "refined candidates differ by at least this angle", thesis=None, range=(0.0, 90.0))
    shrink_steps: int = _p(
        5, "issue 16",
        "refinement steps over which the matching distance shrinks from "
        "coarse_tolerance_factor tolerances to one (each candidate gets these on the coarse "
        "samples, the best one then up to 'iterations' on the fit samples)", thesis=None,
        range=(1, 100))
    iterations: int = _p(
        20, "issue 16",
        "refinement steps of the best candidate at most (it stops once the plane holds "
        "still)", thesis=None, range=(1, 1000))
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


def describe(params: Params | None = None) -> list[dict]:
    """Every parameter as a dict: ``group``, ``name``, ``value``, ``default``,
    ``thesis``, ``section``, ``doc`` (and ``choices`` where it has them)."""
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


def with_value(params: Params, group: str, name: str, value) -> Params:
    """A copy of ``params`` with one parameter changed, validated by type."""
    if not any(f.name == group for f in fields(params)):
        raise ValueError(f"unknown parameter group {group!r}")
    sub = getattr(params, group)
    spec = {f.name: f for f in fields(sub)}
    if name not in spec:
        raise ValueError(f"unknown parameter {group}.{name}")
    default = spec[name].default
    choices = spec[name].metadata.get("choices")
    if choices is not None and value not in choices:
        raise ValueError(f"{group}.{name} must be one of {choices}, got {value!r}")
    if isinstance(default, bool):
        value = bool(value)
    elif isinstance(default, int):
        value = int(value)
    elif isinstance(default, float):
        value = float(value)
    elif isinstance(default, tuple):
        value = tuple(float(x) for x in value)
        if len(value) != len(default):
            raise ValueError(f"{group}.{name} must hold {len(default)} numbers")
    return replace(params, **{group: replace(sub, **{name: value})})

