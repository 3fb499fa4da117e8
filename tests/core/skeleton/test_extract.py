"""Skeleton extraction on generated shapes with known answers (thesis 6.2.2-6.2.3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests import shapes
from skeletor_core.params import Params
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.skeleton.metrics import smoothness_error
from skeletor_core.types import ReferenceBone, Segmentation

from .synthetic import reference_bones_for, segmentation_from_labels


def _articulations(sk):
    return [j for j in range(sk.n_joints) if sk.kinds[j] != "node"]


def _inside(mesh, points):
    return mesh.trimesh().contains(np.asarray(points))


def _connected(sk):
    return len(sk.roots) == 1 and np.all(sk.parents[1:] >= 0)


@pytest.fixture(scope="module")
def cylinder_skeleton(cylinder_case):
    mesh, seg, bones = cylinder_case
    return extract_skeleton(mesh, seg, bones)


def test_straight_tube_gives_one_bone_tip_to_tip(cylinder_skeleton):
    sk = cylinder_skeleton
    art = _articulations(sk)
    assert sorted(sk.kinds[j] for j in art) == ["end", "end"]
    assert len(sk.bones()) == 1
    tips = sk.positions[art]
    # the tube runs from y = -1.2 to 1.2 (caps included), radius 0.2; its end joints lie
    # half a radius inside the tips (end_cap_radii)
    assert np.allclose(np.sort(tips[:, 1]), [-1.1, 1.1], atol=0.06)
    assert np.all(np.linalg.norm(tips[:, [0, 2]], axis=1) < 0.01)


def test_straight_tube_nodes_lie_on_the_axis(cylinder_skeleton):
    sk = cylinder_skeleton
    nodes = sk.positions[[j for j in range(sk.n_joints) if sk.kinds[j] == "node"]]
    assert len(nodes) >= 5
    off_axis = np.linalg.norm(nodes[:, [0, 2]], axis=1)
    assert off_axis.max() < 0.05 * 0.2
    # nodes spread along the whole tube
    assert nodes[:, 1].min() < -0.8 and nodes[:, 1].max() > 0.8


def test_straight_tube_is_smooth(cylinder_skeleton):
    per_bone, mean = smoothness_error(cylinder_skeleton)
    assert len(per_bone) == 1
    assert mean < 1e-3


def test_bone_stops_where_the_user_stopped_the_stroke(cylinder, l_tube):
    # a tube stroked over its lower half only: the bone ends where the stroke does (and
    # half a radius inside the tip where the stroke starts on its skin, end_cap_radii)
    labels = np.zeros(cylinder.n_faces, dtype=np.int64)
    sk = extract_skeleton(cylinder, segmentation_from_labels(cylinder, labels),
                          reference_bones_for(cylinder, labels, [[[0, -1.2, 0], [0, 0.1, 0]]]))
    ends = sk.positions[[j for j in range(sk.n_joints) if sk.kinds[j] == "end"]]
    assert np.allclose(np.sort(ends[:, 1]), [-1.1, 0.1], atol=0.06)
    # a 1-end part whose stroke stops short of the tip
    c = l_tube.face_centroids
    labels = (c[:, 0] + c[:, 1] > 0).astype(np.int64)
    sk = extract_skeleton(l_tube, segmentation_from_labels(l_tube, labels), reference_bones_for(
        l_tube, labels, [[[0, -1.15, 0], [0, 0, 0]], [[0, 0, 0], [0.6, 0, 0]]]))
    tip = sk.positions[[j for j in range(sk.n_joints) if sk.kinds[j] == "end"]]
    assert np.min(np.linalg.norm(tip - [0.6, 0, 0], axis=1)) < 0.05


def test_band_count_follows_the_part_size():
    short = shapes.cylinder(1.0, 0.2)
    long = shapes.cylinder(3.0, 0.2)
    counts = []
    for mesh in (short, long):
        labels = np.zeros(mesh.n_faces, dtype=np.int64)
        sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                              reference_bones_for(mesh, labels, [[[0, -2, 0], [0, 2, 0]]]))
        counts.append(sk.n_joints)
    assert counts[1] > 2 * counts[0]


def test_l_tube_split_at_the_bend_gives_a_joint_there(l_case):
    mesh, seg, bones = l_case
    sk = extract_skeleton(mesh, seg, bones)
    art = _articulations(sk)
    kinds = sorted(sk.kinds[j] for j in art)
    assert kinds == ["boundary", "end", "end"]
    bend = sk.positions[next(j for j in art if sk.kinds[j] == "boundary")]
    # the bend's cross-section centre: the arc's middle, (R(1 - 1/sqrt 2), -R(1 - 1/sqrt 2))
    r_bend = 1.5 * 0.15
    expect = np.array([r_bend * (1 - 2 ** -0.5), -r_bend * (1 - 2 ** -0.5), 0.0])
    assert np.linalg.norm(bend - expect) < 0.5 * 0.15
    assert _connected(sk)


def test_sharp_bend_in_one_part_is_split_by_douglas_peucker():
    # a tube turning by 120 degrees (60 between its legs), stroked once: one part
    mesh = shapes.bent_tube(1.0, 1.0, 120.0, radius=0.15)
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    d2 = np.array([np.sin(np.radians(120)), np.cos(np.radians(120)), 0.0])
    bones = reference_bones_for(mesh, labels, [[[0, -1.15, 0], [0, 0, 0], 1.15 * d2]])
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels), bones)
    art = _articulations(sk)
    inner = [j for j in art if sk.kinds[j] != "end"]
    assert len(inner) == 1, [sk.kinds[j] for j in art]
    # the inserted joint sits in the bend, within a tube radius of the corner's arc
    # the arc's middle: centre (R, -R tan 60) turned back by 60 degrees, R = 0.225
    assert np.linalg.norm(sk.positions[inner[0]][:2] - [0.1125, -0.195]) < 0.15
    assert len(sk.bones()) == 2
    # a 90 degree bend stays one bone: the thesis' 100 degree threshold at the
    # rounded corner's farthest point is not met (its angle is about 100 degrees)
    assert _inside(mesh, sk.positions).all()


def test_t_gives_one_junction_joint(t_case):
    mesh, seg, bones = t_case
    sk = extract_skeleton(mesh, seg, bones)
    junctions = [j for j in range(sk.n_joints) if sk.kinds[j] == "junction"]
    assert len(junctions) == 1
    assert np.linalg.norm(sk.positions[junctions[0]]) < 0.15
    assert len(sk.children[junctions[0]]) + (sk.parents[junctions[0]] >= 0) == 3
    # the junction of the largest part is the root
    assert sk.parents[junctions[0]] == -1
    ends = sk.positions[[j for j in range(sk.n_joints) if sk.kinds[j] == "end"]]
    assert len(ends) == 3
    assert _connected(sk)


@pytest.mark.parametrize("case", ["cylinder_case", "l_case", "t_case", "mannequin_case"])
def test_skeleton_is_one_tree_inside_the_mesh(case, request):
    mesh, seg, bones = request.getfixturevalue(case)[:3]
    sk = extract_skeleton(mesh, seg, bones)
    assert _connected(sk)
    assert np.all(sk.parents < np.arange(sk.n_joints))
    assert mesh.is_watertight
    assert _inside(mesh, sk.positions).all()
    assert len(set(sk.names)) == sk.n_joints


def test_mannequin_structure(mannequin_case):
    mesh, seg, bones, names = mannequin_case
    sk = extract_skeleton(mesh, seg, bones)
    kinds = np.array(sk.kinds)
    # two junctions in the spine part: where the legs attach (the pelvis) and where
    # the arms and the head do (the chest); the root is one of them
    junctions = np.flatnonzero(kinds == "junction")
    assert len(junctions) == 2
    assert np.all(sk.parts[junctions] == names.index("spine"))
    heights = np.sort(sk.positions[junctions, 1])
    assert abs(heights[0] - 0.92) < 0.08 and abs(heights[1] - 1.33) < 0.1
    assert kinds[0] == "junction" and sk.parts[0] == names.index("spine")
    # free ends: head, two hands, two feet
    assert (kinds == "end").sum() == 5
    # a boundary joint per segment boundary: two shoulders, two elbows, two hips, two
    # knees, and the head's, which is the chest's junction (the spine stroke ends where
    # the head's starts, and the spine's bones meet there)
    assert (kinds == "boundary").sum() >= 8
    neck = sk.positions[junctions[np.argmax(sk.positions[junctions, 1])]]
    assert np.linalg.norm(neck - [0, 1.43, 0]) < 0.05
    # left/right names on mirrored limbs
    lefts = [n for n in sk.names if n.startswith("l_")]
    rights = [n for n in sk.names if n.startswith("r_")]
    assert lefts and len(lefts) == pytest.approx(len(rights), abs=4)


@pytest.mark.parametrize("scale, shift", [(1000.0, (0, 0, 0)), (1.0, (3.0, -2.0, 5.0)),
                                          (0.01, (0.5, 0.5, -0.25))])
def test_moving_or_scaling_the_input_moves_the_skeleton_alike(t_case, scale, shift):
    mesh, seg, bones = t_case
    base = extract_skeleton(mesh, seg, bones)
    shift = np.asarray(shift, float)
    moved_mesh = mesh.transformed(scale, shift)
    moved_bones = [ReferenceBone(b.points * scale + shift, b.seed_faces, b.strokes, b.members)
                   for b in bones]
    moved_seg = Segmentation(seg.face_labels, seg.count, tuple(
        dataclasses.replace(b, centre=b.centre * scale + shift, perimeter=b.perimeter * scale)
        for b in seg.boundaries))
    sk = extract_skeleton(moved_mesh, moved_seg, moved_bones)
    assert sk.kinds == base.kinds
    assert np.array_equal(sk.parents, base.parents)
    assert np.allclose(sk.positions, base.positions * scale + shift,
                       atol=1e-6 * moved_mesh.scale)


def test_small_open_end_boundaries_are_ignored_and_large_ones_start_bones(cylinder):
    # punch a small hole in the side of the tube and cut a large one at one cap
    c = cylinder.face_centroids
    small = np.flatnonzero(np.linalg.norm(c - [0.2, 0.4, 0.0], axis=1) < 0.03)
    large = np.flatnonzero(c[:, 1] > 1.1)
    keep = np.setdiff1d(np.arange(cylinder.n_faces), np.concatenate([small, large]))
    from skeletor_core.types import Mesh

    holed = Mesh(cylinder.vertices, cylinder.faces[keep])
    labels = np.zeros(holed.n_faces, dtype=np.int64)
    seg = segmentation_from_labels(holed, labels)
    opens = sorted(b.perimeter for b in seg.boundaries if b.kind == "open")
    assert len(opens) == 2
    bones = reference_bones_for(holed, labels, [[[0, -1.2, 0], [0, 1.2, 0]]])

    def with_threshold(perimeter, needs_bone=False):
        p = Params()
        return dataclasses.replace(p, skeleton=dataclasses.replace(
            p.skeleton, open_boundary_min_perimeter=perimeter / holed.scale,
            open_end_needs_bone=needs_bone))

    # threshold between the two: one bone from the large opening to the far tip
    sk = extract_skeleton(holed, seg, bones, with_threshold(0.5 * (opens[0] + opens[1])))
    art = _articulations(sk)
    assert sorted(sk.kinds[j] for j in art) == ["end", "end"]
    assert len(sk.bones()) == 1
    top = sk.positions[art][np.argmax(sk.positions[art][:, 1])]
    assert abs(top[1] - 1.1) < 0.1 and np.linalg.norm(top[[0, 2]]) < 0.02
    # threshold below both: the small hole starts a bone as well, an extra branch
    # off the tube's bone (the extra bones of Figure 6-3)
    sk = extract_skeleton(holed, seg, bones, with_threshold(0.5 * opens[0]))
    art = _articulations(sk)
    kinds = [sk.kinds[j] for j in art]
    assert kinds.count("junction") == 1 and kinds.count("end") == 3
    assert min(np.linalg.norm(sk.positions[art] - [0.2, 0.4, 0.0], axis=1)) < 0.1
    # with open ends only where the reference bone reaches them (the default), the
    # side hole starts no bone whatever the threshold, while the cut cap at the
    # stroke's end still does
    for threshold in (0.5 * opens[0], 0.5 * (opens[0] + opens[1])):
        sk = extract_skeleton(holed, seg, bones, with_threshold(threshold, needs_bone=True))
        art = _articulations(sk)
        assert sorted(sk.kinds[j] for j in art) == ["end", "end"]
        top = sk.positions[art][np.argmax(sk.positions[art][:, 1])]
        assert abs(top[1] - 1.1) < 0.1


def test_a_limb_stroked_short_of_its_cut_end_ends_where_the_stroke_does(cylinder):
    # the tube cut open at y = 1.1 (a hole of the tube's radius); the user's stroke
    # stops inside, at y = 0.9, a little off the axis: the end joint is the stroke's
    # end centred on the hole's axis, not the hole's centre (the thesis' 6.2.2 joint)
    from skeletor_core.types import Mesh

    c = cylinder.face_centroids
    cut = Mesh(cylinder.vertices, cylinder.faces[c[:, 1] <= 1.1])
    labels = np.zeros(cut.n_faces, dtype=np.int64)
    seg = segmentation_from_labels(cut, labels)
    hole = [b for b in seg.boundaries if b.kind == "open"]
    assert len(hole) == 1 and abs(hole[0].centre[1] - 1.1) < 0.05

    def end_joint(tip):
        bones = reference_bones_for(cut, labels, [[[0, -1.2, 0], tip]])
        sk = extract_skeleton(cut, seg, bones)
        art = _articulations(sk)
        assert sorted(sk.kinds[j] for j in art) == ["end", "end"]
        return sk.positions[art][np.argmax(sk.positions[art][:, 1])]

    top = end_joint([0.05, 0.9, 0.0])
    assert abs(top[1] - 0.9) < 0.03 and np.linalg.norm(top[[0, 2]]) < 0.01
    # a stroke run out through the hole says nothing of where inside it ends: the
    # hole's centre
    top = end_joint([0.0, 1.3, 0.0])
    assert abs(top[1] - 1.1) < 0.05


def test_bad_input_is_rejected(cylinder_case):
    mesh, seg, bones = cylinder_case
    with pytest.raises(ValueError, match="reference_bones"):
        extract_skeleton(mesh, seg, bones + bones)
    with pytest.raises(ValueError, match="face_labels"):
        extract_skeleton(mesh, Segmentation(np.zeros(3, dtype=np.int64), 1), bones)
    with pytest.raises(TypeError, match="mesh"):
        extract_skeleton("mesh.obj", seg, bones)
    with pytest.raises(TypeError, match=r"strokes\[0\]"):
        extract_skeleton(mesh, seg, bones, strokes=[np.zeros((3, 2))])
