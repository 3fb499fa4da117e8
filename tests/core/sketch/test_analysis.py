"""The sketch stage's contract: project_stroke, cluster_bones, analyse_sketch."""

import dataclasses

import numpy as np
import pytest

from tests import shapes
from skeletor_core.params import Params, with_value
from skeletor_core.sketch import SketchAnalysis, analyse_sketch, project_stroke
from skeletor_core.types import Camera, Stroke


def front():
    return shapes.camera_looking_at((0.0, 0.0, 0.0))


def test_l_tube_stroked_in_one_go_splits_at_the_bend(l_tube):
    path = shapes.bent_path(0.9, 0.9, 90.0, 1.5 * 0.15)
    bones = project_stroke(l_tube, shapes.stroke_along(front(), path, n=40, jitter=0.5))
    assert len(bones) == 2
    first, second = bones
    assert np.array_equal(first.points[-1], second.points[0])
    assert np.linalg.norm(first.points[-1, :2] - [0.066, -0.066]) < 0.05  # the bend's middle
    # on the axis of each straight leg (the bend's arc runs within 0.225 of the corner)
    assert np.abs(first.points[first.points[:, 1] < -0.25, 0]).max() < 0.01
    assert np.abs(second.points[second.points[:, 0] > 0.25, 1]).max() < 0.01
    assert [b.piece for b in bones] == [0, 1] and {b.stroke for b in bones} == {0}
    # the seeds of each piece are the faces of its own leg
    c1 = l_tube.face_centroids[first.seed_faces]
    c2 = l_tube.face_centroids[second.seed_faces]
    assert np.median(c1[:, 1]) < -0.3 and np.median(c2[:, 0]) > 0.3


def test_analyse_sketch_result(cylinder):
    cam = front()
    strokes = [shapes.stroke_along(cam, [(0, -0.8, 0), (0, 0.8, 0)]),
               Stroke(cam, [[5.0, 5.0], [20.0, 5.0]]),   # misses
               Stroke(cam, [[400.0, 300.0]])]             # a single point
    an = analyse_sketch(cylinder, strokes)
    assert isinstance(an, SketchAnalysis)
    assert an.hit == (True, False, False)
    assert len(an.sketched_bones) == 1 and len(an.reference_bones) == 1
    assert an.sketched_bones[0].stroke == 0
    assert isinstance(an.sketched_bones, tuple) and isinstance(an.reference_bones, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        an.hit = ()
    empty = analyse_sketch(cylinder, [])
    assert empty.sketched_bones == () and empty.reference_bones == () and empty.hit == ()


def test_stroke_index_is_recorded(cylinder):
    s = shapes.stroke_along(front(), [(0, -0.8, 0), (0, 0.8, 0)])
    assert project_stroke(cylinder, s, stroke_index=7)[0].stroke == 7
    with pytest.raises(ValueError, match="stroke_index"):
        project_stroke(cylinder, s, stroke_index=-1)


@pytest.mark.parametrize("scale, translation", [(3.0, (0, 0, 0)), (1.0, (5.0, -2.0, 7.0)),
                                                (0.01, (0.3, 0.1, -0.2))])
def test_invariant_under_scaling_and_translation(l_tube, scale, translation):
    a = np.radians(30)
    cams = [front(), shapes.camera_looking_at((0, 0, 0), direction=(-np.sin(a), 0, -np.cos(a)))]
    path = shapes.bent_path(0.9, 0.9, 90.0, 0.225)
    strokes = [shapes.stroke_along(cams[0], path, n=40, jitter=0.7, seed=1),
               shapes.stroke_along(cams[1], [(0, -0.9, 0), (0, -0.2, 0)], n=30, jitter=0.7)]
    base = analyse_sketch(l_tube, strokes)
    moved = analyse_sketch(l_tube.transformed(scale, translation),
                           [s.transformed(scale, translation) for s in strokes])
    assert len(base.reference_bones) == len(moved.reference_bones) == 2
    tol = 1e-4 * l_tube.scale * scale
    for r0, r1 in zip(base.reference_bones, moved.reference_bones):
        assert r0.members == r1.members
        assert np.array_equal(r0.seed_faces, r1.seed_faces)
        assert r0.points.shape == r1.points.shape
        assert np.abs(r0.points * scale + np.asarray(translation) - r1.points).max() < tol


def test_bundled_mannequin_session_gives_ten_reference_bones(mannequin, mannequin_session):
    an = analyse_sketch(mannequin, mannequin_session.strokes)
    assert all(an.hit)
    assert len(an.reference_bones) == 10
    assert [r.strokes for r in an.reference_bones] == [(i,) for i in range(10)]
    for r in an.reference_bones:
        assert len(r.seed_faces) > 10


# ----------------------------------------------------------------------------- bad input


def test_bad_mesh_stroke_and_strokes(cylinder):
    s = shapes.stroke_along(front(), [(0, -0.8, 0), (0, 0.8, 0)])
    with pytest.raises(TypeError, match="mesh"):
        project_stroke(np.zeros((3, 3)), s)
    with pytest.raises(TypeError, match="stroke"):
        project_stroke(cylinder, [[1.0, 2.0]])
    with pytest.raises(TypeError, match=r"strokes\[1\]"):
        analyse_sketch(cylinder, [s, "not a stroke"])
    with pytest.raises(TypeError, match="params"):
        analyse_sketch(cylinder, [s], params={"clustering": {}})


def test_strokes_and_cameras_validate_themselves():
    with pytest.raises(ValueError, match="at least one point"):
        Stroke(front(), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="finite"):
        Stroke(front(), [[1.0, np.nan]])
    with pytest.raises(ValueError, match="view_angle"):
        Camera((0, 0, 5), (0, 0, 0), (0, 1, 0), parallel_projection=False, view_angle=180)


BAD_PARAMS = [
    ("projection", "distance_tolerance", 0.0),
    ("projection", "max_screen_step", -1.0),
    ("projection", "min_points", 1),
    ("projection", "min_run_fraction", 1.0),
    ("projection", "max_depth_slope", 0.0),
    ("projection", "coincident_hits", -1e-3),
    ("smoothing", "angle_deg", 0.0),
    ("smoothing", "step", 2.0),
    ("smoothing", "distance", -0.1),
    ("smoothing", "max_iterations", -5),
    ("topology", "split_angle_deg", 190.0),
    ("topology", "min_piece_fraction", 0.5),
    ("clustering", "max_angle_deg", -1.0),
    ("clustering", "overlap_fraction", 0.0),
    ("clustering", "plane_band", -0.01),
    ("clustering", "locality_stations", 0),
    ("clustering", "overlap_longer_fraction", 1.5),
    ("clustering", "same_limb_factor", -1.0),
    ("clustering", "same_limb_quantile", 2.0),
]


@pytest.mark.parametrize("group, name, value", BAD_PARAMS)
def test_bad_params_are_rejected_by_name(cylinder, group, name, value):
    # built around with_value, which refuses them itself, to check the stage's own check
    params = dataclasses.replace(Params(), **{group: dataclasses.replace(
        getattr(Params(), group), **{name: value})})
    with pytest.raises(ValueError, match=f"params.{group}.{name}"):
        with_value(Params(), group, name, value)
    s = shapes.stroke_along(front(), [(0, -0.8, 0), (0, 0.8, 0)])
    with pytest.raises(ValueError, match=f"params.{group}.{name}"):
        analyse_sketch(cylinder, [s], params)
    with pytest.raises(ValueError, match=f"params.{group}.{name}"):
        project_stroke(cylinder, s, params)


def test_non_numeric_and_unknown_params_are_rejected(cylinder):
    p = Params()
    bad = dataclasses.replace(p, smoothing=dataclasses.replace(p.smoothing, angle_deg="wide"))
    with pytest.raises(ValueError, match="params.smoothing.angle_deg"):
        analyse_sketch(cylinder, [], bad)
    bad = dataclasses.replace(p, clustering=dataclasses.replace(p.clustering, overlap_rule="all"))
    with pytest.raises(ValueError, match="params.clustering.overlap_rule"):
        analyse_sketch(cylinder, [], bad)
    with pytest.raises(ValueError, match="overlap_rule"):
        with_value(p, "clustering", "overlap_rule", "all")


def test_every_sketch_parameter_has_a_section_and_a_doc():
    from skeletor_core.params import describe

    rows = [r for r in describe() if r["group"] in ("projection", "smoothing", "topology",
                                                    "clustering")]
    assert len(rows) >= 15
    for r in rows:
        assert r["section"] and r["doc"] and "thesis" in r
    named = {(r["group"], r["name"]): r for r in rows}
    assert named[("topology", "split_angle_deg")]["thesis"] == 100.0
    assert named[("clustering", "max_angle_deg")]["thesis"] == 45.0
    assert named[("clustering", "overlap_fraction")]["thesis"] == 0.5
    assert named[("smoothing", "max_iterations")]["thesis"] == 400


def test_prepare_mesh_builds_the_caches(cylinder):
    from skeletor_core.sketch import prepare_mesh
    from skeletor_core.types import Mesh

    mesh = Mesh(cylinder.vertices, cylinder.faces)
    prepare_mesh(mesh)
    assert "face_neighbors" in mesh.__dict__ and "_normalised_rays" in mesh.__dict__
    s = shapes.stroke_along(front(), [(0, -0.8, 0), (0, 0.8, 0)])
    assert len(project_stroke(mesh, s)) == 1
    with pytest.raises(TypeError, match="mesh"):
        prepare_mesh(None)


def test_unknown_surface_jumps_is_rejected_by_name(cylinder):
    import dataclasses

    p = Params()
    bad = dataclasses.replace(p, projection=dataclasses.replace(p.projection, surface_jumps="x"))
    s = shapes.stroke_along(front(), [(0, -0.8, 0), (0, 0.8, 0)])
    with pytest.raises(ValueError, match="params.projection.surface_jumps"):
        project_stroke(cylinder, s, bad)
