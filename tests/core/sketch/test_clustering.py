"""Clustering sketched bones into reference bones (thesis 4.4) and merging them (4.5)."""

import numpy as np
import pytest

from tests import shapes
from skeletor_core.params import ClusteringParams, Params
from skeletor_core.sketch import analyse_sketch, cluster_bones, project_stroke
from skeletor_core.sketch.clustering import (
    chord_angle_deg,
    cross_section_faces,
    group_bones,
    merge_group,
    merge_two,
    overlap_lengths,
    overlapping,
    same_group,
    same_limb,
)
from skeletor_core.types import SketchedBone


def view(angle_deg, target=(0.0, 0.0, 0.0), **kw):
    a = np.radians(angle_deg)
    return shapes.camera_looking_at(target, direction=(-np.sin(a), 0.0, -np.cos(a)), **kw)


def line(a, b, n=30):
    t = np.linspace(0, 1, n)[:, None]
    return np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))


def bone(points, stroke=0, piece=0, seeds=()):
    points = np.asarray(points, float)
    return SketchedBone(points, np.ones(len(points)), np.asarray(seeds, int), stroke, piece)


def test_two_overlapping_strokes_from_views_40_degrees_apart_merge(cylinder):
    s1 = shapes.stroke_along(view(0), [(0, -0.9, 0), (0, 0.6, 0)], n=40, jitter=1.0, seed=1)
    s2 = shapes.stroke_along(view(40), [(0, 0.8, 0), (0, -0.5, 0)], n=40, jitter=1.0, seed=2)
    an = analyse_sketch(cylinder, [s1, s2])
    assert len(an.sketched_bones) == 2
    assert len(an.reference_bones) == 1
    ref = an.reference_bones[0]
    assert ref.strokes == (0, 1) and sorted(ref.members) == [(0, 0), (1, 0)]
    union = np.union1d(an.sketched_bones[0].seed_faces, an.sketched_bones[1].seed_faces)
    assert np.array_equal(ref.seed_faces, union)
    # the merged bone spans both strokes and stays on the axis
    assert ref.points[:, 1].min() < -0.85 and ref.points[:, 1].max() > 0.75
    assert np.hypot(ref.points[:, 0], ref.points[:, 2]).max() < 0.03


def test_two_parallel_nearby_fingers_do_not_merge(two_fingers):
    mesh, fingers = two_fingers
    cam = shapes.camera_looking_at((0, 0.5, 0), parallel_scale=1.0)
    strokes = [shapes.stroke_along(cam, [a, b], n=30) for a, b in fingers]
    an = analyse_sketch(mesh, strokes)
    assert len(an.sketched_bones) == 2
    # orientation and overlapping hold: only locality tells the fingers apart (Figure 4-9c)
    p, q = (b.points for b in an.sketched_bones)
    info = {}
    assert not same_group(mesh, p, q, details=info)
    assert info["angle_deg"] < 5 and info["overlap"] > 0.5 * info["reference_length"]
    assert info["shared_faces"][0] == 0
    assert len(an.reference_bones) == 2
    assert [r.strokes for r in an.reference_bones] == [(0,), (1,)]


def test_adjacent_bones_do_not_merge(l_tube, cylinder):
    # collinear bones end to end (an upper arm and a forearm): no overlap
    cam = view(0)
    strokes = [shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.0, 0)], n=30),
               shapes.stroke_along(cam, [(0, 0.02, 0), (0, 0.9, 0)], n=30)]
    assert len(analyse_sketch(cylinder, strokes).reference_bones) == 2
    # the two legs of an L overlap in extent but not in orientation
    strokes = [shapes.stroke_along(cam, [(0, -0.9, 0), (0, -0.1, 0)], n=30),
               shapes.stroke_along(cam, [(0.1, 0, 0), (0.9, 0, 0)], n=30)]
    assert len(analyse_sketch(l_tube, strokes).reference_bones) == 2


def test_fingers_drawn_from_a_shared_root_do_not_merge():
    # strokes fanning out from the palm share it at their middle, not further on
    mesh, fingers = shapes.hand_with_fingers(n_fingers=2, gap=0.12, finger_length=0.6)
    cam = shapes.camera_looking_at((0, 0.4, 0), parallel_scale=1.0)
    strokes = [shapes.stroke_along(cam, [(0.0, -0.2, 0.0), (a[0], b[1] - 0.05, 0)], n=40)
               for a, b in fingers]
    an = analyse_sketch(mesh, strokes)
    p, q = (b.points for b in an.sketched_bones)
    assert same_group(mesh, p, q, ClusteringParams(locality_stations=1))
    assert len(an.reference_bones) == 2


def test_a_stroke_redrawn_in_reverse_merges(cylinder):
    s1 = shapes.stroke_along(view(0), [(0, -0.8, 0), (0, 0.8, 0)], n=30)
    s2 = shapes.stroke_along(view(25), [(0, 0.8, 0), (0, -0.8, 0)], n=30, jitter=1.0)
    assert len(analyse_sketch(cylinder, [s1, s2]).reference_bones) == 1


def test_three_duplicates_form_one_group_in_stroke_order(cylinder):
    strokes = [shapes.stroke_along(view(a), [(0, -0.8, 0), (0, 0.8, 0)], n=30, jitter=1.0, seed=i)
               for i, a in enumerate((0, 30, -30))]
    other = shapes.stroke_along(view(0), [(0, 0.9, 0), (0, 0.95, 0)], n=5)
    an = analyse_sketch(cylinder, strokes + [other])
    assert an.reference_bones[0].strokes == (0, 1, 2)


def test_reference_bones_keep_their_index_as_strokes_are_added(cylinder, l_tube):
    cam = view(0)
    bones = project_stroke(l_tube, shapes.stroke_along(cam, [(0, -0.9, 0), (0, -0.1, 0)]), None, 0)
    bones += project_stroke(l_tube, shapes.stroke_along(cam, [(0.1, 0, 0), (0.9, 0, 0)]), None, 1)
    first = cluster_bones(l_tube, bones)
    bones += project_stroke(l_tube, shapes.stroke_along(view(30), [(0, -0.8, 0), (0, -0.2, 0)]),
                            None, 2)
    second = cluster_bones(l_tube, bones)
    assert [r.strokes for r in first] == [(0,), (1,)]
    assert [r.strokes for r in second] == [(0, 2), (1,)]


def test_cross_section_picks_the_piece_around_the_point(two_fingers):
    mesh, fingers = two_fingers
    (a0, b0), (a1, b1) = fingers
    mid0, mid1 = (a0 + b0) / 2, (a1 + b1) / 2
    band = 0.01 * mesh.scale
    f0 = cross_section_faces(mesh, mid0, b0 - a0, band)
    f1 = cross_section_faces(mesh, mid1, b1 - a1, band)
    assert len(f0) and len(f1) and not np.intersect1d(f0, f1).size
    c0 = mesh.face_centroids[f0]
    assert np.all(np.abs(c0[:, 0] - a0[0]) < 0.1) and np.all(np.abs(c0[:, 1] - mid0[1]) < 0.05)
    assert len(cross_section_faces(mesh, (0, 50, 0), (0, 1, 0), band)) == 0
    with pytest.raises(ValueError, match="normal"):
        cross_section_faces(mesh, mid0, (0, 0, 0), band)


def test_overlapping_rules():
    long_ = line((0, 0, 0), (1, 0, 0))
    inside = line((0.3, 0.05, 0), (0.6, 0.05, 0))      # a short redraw over part of it
    beyond = line((0.8, 0.05, 0), (1.1, 0.05, 0))      # runs on past its end
    assert overlapping(long_, inside, 0.5, "either")
    assert not overlapping(long_, inside, 0.5, "both")
    assert overlapping(long_, inside, 0.5, "contained")
    assert overlapping(long_, beyond, 0.5, "either")   # 0.2 >= half of 0.3
    assert not overlapping(long_, beyond, 0.5, "contained")
    assert not overlapping(long_, line((1.1, 0, 0), (2, 0, 0)), 0.5, "either")
    with pytest.raises(ValueError, match="rule"):
        overlapping(long_, inside, 0.5, "sometimes")


def test_orientation_is_undirected():
    a = line((0, 0, 0), (1, 0, 0))
    assert chord_angle_deg(a, a[::-1]) == pytest.approx(0.0)
    assert chord_angle_deg(a, line((0, 0, 0), (1, 1, 0))) == pytest.approx(45.0)
    assert chord_angle_deg(a, line((0, 0, 0), (0, 0, 0))) == 90.0


def test_overlap_lengths():
    p = line((0, 0, 0), (2, 0, 0), n=3)
    on_p, on_q = overlap_lengths(p, line((0.5, 0.1, 0), (1.5, 0.1, 0)))
    assert on_p == pytest.approx(1.0) and on_q == pytest.approx(1.0)


def test_merge_two_averages_the_overlap_and_keeps_the_rest():
    p = line((0, 0, 0), (1, 0, 0), n=11)
    q = line((1.5, 0.1, 0), (0.5, 0.1, 0), n=11)  # drawn the other way
    m = merge_two(p, q)
    assert m[0, 0] == pytest.approx(0.0) and m[-1, 0] == pytest.approx(1.5)
    assert np.all(np.diff(m[:, 0]) > 0)
    middle = (m[:, 0] > 0.55) & (m[:, 0] < 0.95)
    assert np.allclose(m[middle, 1], 0.05)
    assert np.allclose(m[m[:, 0] < 0.45, 1], 0.0) and np.allclose(m[m[:, 0] > 1.05, 1], 0.1)
    # weights: the mean of all members
    assert np.allclose(merge_two(p, q, 3.0, 1.0)[middle, 1], 0.025)


def test_merge_group_of_three_is_their_mean():
    bones = [line((0, y, 0), (1, y, 0), n=21) for y in (0.0, 0.03, 0.09)]
    merged = merge_group(bones)
    assert np.allclose(merged[:, 1], 0.04)
    assert merged[0, 0] == pytest.approx(0) and merged[-1, 0] == pytest.approx(1)


def test_cluster_bones_on_explicit_bones(cylinder):
    a = bone(line((0, -0.8, 0), (0, 0.8, 0)), stroke=3, seeds=[1, 2])
    b = bone(line((0.02, -0.7, 0), (0.02, 0.7, 0)), stroke=1, piece=2, seeds=[2, 5])
    c = bone(line((0, 0.9, 0), (0, 1.1, 0)), stroke=0, seeds=[9])
    refs = cluster_bones(cylinder, [a, b, c])
    assert len(refs) == 2
    assert refs[0].members == ((3, 0), (1, 2)) and refs[0].strokes == (1, 3)
    assert refs[0].seed_faces.tolist() == [1, 2, 5]
    assert refs[1].members == ((0, 0),)
    assert cluster_bones(cylinder, []) == []
    assert group_bones(cylinder, []) == []


def test_cluster_bones_rejects_bad_input(cylinder):
    with pytest.raises(TypeError, match=r"sketched_bones\[0\]"):
        cluster_bones(cylinder, [np.zeros((3, 3))])
    with pytest.raises(TypeError, match="mesh"):
        cluster_bones("mesh.obj", [])
    bad = Params(clustering=ClusteringParams(max_angle_deg=100))
    with pytest.raises(ValueError, match="params.clustering.max_angle_deg"):
        cluster_bones(cylinder, [], bad)


def test_remembered_verdicts_follow_the_parameters():
    mesh, fingers = shapes.hand_with_fingers(n_fingers=2, gap=0.12, finger_length=0.6)
    cam = shapes.camera_looking_at((0, 0.4, 0), parallel_scale=1.0)
    strokes = [shapes.stroke_along(cam, [(0.0, -0.2, 0.0), (a[0], b[1] - 0.05, 0)], n=40)
               for a, b in fingers]
    bones = [b for i, s in enumerate(strokes) for b in project_stroke(mesh, s, None, i)]
    thesis = Params(clustering=ClusteringParams(locality_stations=1))
    for _ in range(2):  # the second round answers from the memo
        assert len(cluster_bones(mesh, bones)) == 2
        assert len(cluster_bones(mesh, bones, thesis)) == 1


def test_overlap_is_measured_on_both_bones():
    # the ends of p project onto a stretch of q, but both ends of q onto p's end
    p = np.array([[0.6, 0, 0], [1.0, 0, 0]])
    q = np.array([[1.2, -0.5, 0], [2.0, 0.5, 0]])
    assert overlap_lengths(p, q)[0] == 0.0 and overlap_lengths(p, q)[1] > 0.2
    assert overlapping(p, q, 0.5, "either", mutual=False)
    assert not overlapping(p, q, 0.5, "either")


def test_a_short_stroke_within_a_long_ones_extent_needs_a_third_of_it():
    long_ = line((0, 0, 0), (1, 0, 0))
    neck = line((0.8, 0.02, 0), (0.95, 0.02, 0))      # inside the long stroke's overshoot
    redraw = line((0.2, 0.02, 0), (0.7, 0.02, 0))     # half of it drawn again
    assert overlapping(long_, neck, 0.5, "either")
    assert not overlapping(long_, neck, 0.5, "either", longer_fraction=1 / 3)
    assert overlapping(long_, redraw, 0.5, "either", longer_fraction=1 / 3)


def test_same_limb_needs_the_bones_within_the_limb_radius():
    p = line((0, 0, 0), (1, 0, 0))
    thick = np.full(len(p), 0.2)  # a limb 0.2 across: radius 0.1
    info = {}
    assert same_limb(p, line((0, 0.05, 0), (1, 0.05, 0)), thick, thick, info=info)
    assert info["separation"] == pytest.approx(0.05) and info["thickness"] == pytest.approx(0.2)
    assert not same_limb(p, line((0, 0.3, 0), (1, 0.3, 0)), thick, thick)
    # a redrawn chain whose part inside the body lies elsewhere still passes
    chain = line((0, 0, 0), (1, 0, 0))
    chain[:18, 1] = 0.3
    assert same_limb(p, chain, thick, thick)
    assert not same_limb(p, chain, thick, thick, quantile=0.5)


@pytest.fixture(scope="module")
def chest():
    caps = [((0.0, -0.6, 0.0), (0.0, 0.6, 0.0), 0.3)]
    return shapes.implicit_surface(shapes.capsules_sdf(caps, 0.0),
                                   [[-0.4, -1.0, -0.4], [0.4, 1.0, 0.4]], 0.03)


def test_strokes_of_parts_lying_within_the_torso_do_not_merge_with_it(chest):
    # a stroke down the torso and two short ones over the breasts, from the front
    cam = view(0)
    torso = shapes.stroke_along(cam, [(0, -0.8, 0.3), (0, 0.8, 0.3)], n=60)
    left = shapes.stroke_along(cam, [(-0.15, 0.1, 0.3), (-0.15, 0.35, 0.3)], n=15)
    right = shapes.stroke_along(cam, [(0.15, 0.1, 0.3), (0.15, 0.35, 0.3)], n=15)
    an = analyse_sketch(chest, [torso, left, right])
    assert [r.strokes for r in an.reference_bones] == [(0,), (1,), (2,)]
    t, a, b = an.sketched_bones
    info = {}
    # each breast lies inside the torso's limb, but covers too little of it
    assert not same_group(chest, t.points, a.points, None, info, t.layer_distance,
                          a.layer_distance)
    torso_length = np.linalg.norm(np.diff(t.points, axis=0), axis=1).sum()
    assert info["overlap"] < torso_length / 3 and "separation" not in info
    # the two breasts cover each other but lie a breast apart, beyond the radius
    info = {}
    assert not same_group(chest, a.points, b.points, None, info, a.layer_distance,
                          b.layer_distance)
    assert info["separation"] > 0.5 * info["thickness"] and "shared_faces" not in info
    # a redraw of most of the torso from 40 degrees away still merges with it
    redo = shapes.stroke_along(view(40), [(0, -0.5, 0), (0, 0.5, 0)], n=40, jitter=1.0)
    an = analyse_sketch(chest, [torso, left, right, redo])
    assert [r.strokes for r in an.reference_bones] == [(0, 3), (1,), (2,)]


def test_cross_section_takes_the_ring_around_the_point_not_the_nearest_piece():
    # a tube with a small separate ball inside it, near its axis (an eye in a head)
    from skeletor_core.types import Mesh

    tube = shapes.implicit_surface(shapes.capsules_sdf([((0, -0.8, 0), (0, 0.8, 0), 0.3)], 0),
                                   [[-0.4, -1.2, -0.4], [0.4, 1.2, 0.4]], 0.04)
    ball = shapes.implicit_surface(shapes.capsules_sdf([((0.12, -0.01, 0), (0.12, 0.01, 0), 0.05)], 0),
                                   [[0.0, -0.1, -0.1], [0.24, 0.1, 0.1]], 0.01)
    mesh = Mesh(np.vstack([tube.vertices, ball.vertices]),
                np.vstack([tube.faces, ball.faces + len(tube.vertices)]))
    faces = cross_section_faces(mesh, (0, 0, 0), (0, 1, 0), 0.01 * mesh.scale)
    assert len(faces) and np.all(faces < tube.n_faces)
    r = np.hypot(mesh.face_centroids[faces, 0], mesh.face_centroids[faces, 2])
    assert np.all(r > 0.25)
    # from inside the ball, its own ring
    faces = cross_section_faces(mesh, (0.12, 0, 0), (0, 1, 0), 0.01 * mesh.scale)
    assert len(faces) and np.all(faces >= tube.n_faces)
    # outside the mesh: the nearest piece, as before
    faces = cross_section_faces(mesh, (0.6, 0, 0), (0, 1, 0), 0.01 * mesh.scale)
    assert len(faces) and np.all(faces < tube.n_faces)
