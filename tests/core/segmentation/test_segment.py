"""Multiple-region growing on generated shapes with known answers (thesis ch. 5)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests import shapes
from skeletor_core.params import Params, SegmentationParams
from skeletor_core.segmentation import segment
from skeletor_core.segmentation.segment import _wrap, prepare, resolve_seeds, trim_bone_ends
from skeletor_core.types import Mesh, ReferenceBone, Segmentation

from .helpers import cut_length, part_pieces, scaled_bone, stroke_bone

W546 = (0.4, 0.2, 0.2, 0.2)


def _weights(c=0.4, d=0.2, f1=0.2, f2=0.2, margin=None) -> SegmentationParams:
    p = SegmentationParams(weights_546=(c, d, f1, f2))
    return p if margin is None else dataclasses.replace(p, bone_end_margin=margin)


# the whole bones, for tests of one term or step with bones built to the purpose
WHOLE = SegmentationParams(bone_end_margin=0.0)


def _boundary_y(seg: Segmentation) -> float:
    (b,) = [b for b in seg.boundaries if b.kind == "segment"]
    return float(b.centre[1])


# --------------------------------------------------------------------------- T and tubes


@pytest.fixture(scope="module")
def t_bones(t_shape):
    return [stroke_bone(t_shape, (-0.9, 0, 0), (-0.2, 0, 0)),
            stroke_bone(t_shape, (0.9, 0, 0), (0.2, 0, 0)),
            stroke_bone(t_shape, (0, -0.9, 0), (0, -0.2, 0))]


def test_t_shape_splits_at_the_junction(t_shape, t_bones):
    """Each arm is cut at the junction: every boundary's centre lies within one tube
    radius of the axes' meeting point along the axes of both arms it separates, and
    no boundary vertex is farther than the crotch (the blended crease between two arms
    lies about 1.7 radii from the meeting point, so no surface cut can be nearer)."""
    seg = segment(t_shape, t_bones)
    axes = {0: np.array([-1.0, 0, 0]), 1: np.array([1.0, 0, 0]), 2: np.array([0, -1.0, 0])}
    radius = 0.15
    assert seg.count == 3
    c = t_shape.face_centroids
    # far from the junction every face belongs to its own arm
    assert np.all(seg.face_labels[c[:, 0] < -0.4] == 0)
    assert np.all(seg.face_labels[c[:, 0] > 0.4] == 1)
    assert np.all(seg.face_labels[c[:, 1] < -0.4] == 2)
    pairs = sorted(b.parts for b in seg.boundaries if b.kind == "segment")
    assert pairs == [(0, 1), (0, 2), (1, 2)]
    for b in seg.boundaries:
        for p in b.parts:
            assert abs(b.centre @ axes[p]) < radius, (b.parts, b.centre)
        assert np.linalg.norm(b.centre) < 1.5 * radius
        assert np.linalg.norm(t_shape.vertices[b.loop], axis=1).max() < 2.0 * radius


def test_t_shape_with_eq_542(t_shape, t_bones):
    """The earlier metric also gives three arms, but its normal-change term lets regions
    race along strips of coplanar triangles (the irregular boundaries of Figure 5-4.c
    that Eq. 5.4.6 removes), so only most of each arm's far half is certain."""
    seg = segment(t_shape, t_bones, SegmentationParams(metric="5.4.2"))
    c = t_shape.face_centroids
    a = t_shape.face_areas
    for part, far in ((0, c[:, 0] < -0.5), (1, c[:, 0] > 0.5), (2, c[:, 1] < -0.5)):
        assert a[far & (seg.face_labels == part)].sum() > 0.85 * a[far].sum()
        assert np.all(seg.face_labels[t_bones[part].seed_faces] == part)
    rough = cut_length(t_shape, seg.face_labels)
    assert cut_length(t_shape, segment(t_shape, t_bones).face_labels) < rough


@pytest.mark.parametrize("lower", [-0.3, -0.5])
def test_straight_tube_splits_midway_between_the_bones(cylinder, lower):
    """No concavity: D_B decides, the boundary is halfway between the bones' ends."""
    bones = [stroke_bone(cylinder, (0, -0.9, 0), (0, lower, 0)),
             stroke_bone(cylinder, (0, 0.3, 0), (0, 0.9, 0))]
    seg = segment(cylinder, bones)
    middle = (lower + 0.3) / 2
    assert abs(_boundary_y(seg) - middle) < 0.05  # a quarter of the radius
    (b,) = seg.boundaries
    assert abs(b.perimeter - 2 * np.pi * 0.2) < 0.1 * 2 * np.pi * 0.2  # a clean ring


def test_straight_tube_irregular_mesh_splits_midway():
    """The same on a marching-cubes tube, whose triangles have no regular layout."""
    tube = shapes.implicit_surface(shapes.capsules_sdf([((0, -1, 0), (0, 1, 0), 0.2)]),
                                   [[-0.4, -1.4, -0.4], [0.4, 1.4, 0.4]], 0.035)
    bones = [stroke_bone(tube, (0, -0.9, 0), (0, -0.5, 0)),
             stroke_bone(tube, (0, 0.3, 0), (0, 0.9, 0))]
    seg = segment(tube, bones)
    assert abs(_boundary_y(seg) - (-0.1)) < 0.07


@pytest.mark.parametrize("lower", [-0.5, -0.3])
def test_groove_holds_the_boundary_where_the_midpoint_is_elsewhere(grooved_tube, lower):
    """The minima rule (C): the groove at y = 0.4 wins over the bones' midpoint."""
    bones = [stroke_bone(grooved_tube, (0, -0.9, 0), (0, lower, 0)),
             stroke_bone(grooved_tube, (0, 0.6, 0), (0, 0.9, 0))]
    middle = (lower + 0.6) / 2
    groove = 0.4
    for params in (SegmentationParams(), SegmentationParams(metric="5.4.2"),
                   _weights(f1=0.0, f2=0.0)):  # C and D_B alone
        assert abs(_boundary_y(segment(grooved_tube, bones, params)) - groove) < 0.06
    # without C (D_B alone) the same bones split at their midpoint: the groove is C's doing
    y = _boundary_y(segment(grooved_tube, bones, _weights(c=0.0, f1=0.0, f2=0.0)))
    assert abs(y - middle) < 0.06
    assert abs(y - groove) > 0.2


# --------------------------------------------------------------------------- the terms f1 and f2


@pytest.fixture(scope="module")
def torso_and_arm():
    torso = ((0, -0.6, 0), (0, 0.6, 0), 0.35)
    arm = ((0.3, 0.3, 0), (1.2, 0.3, 0), 0.09)
    mesh = shapes.implicit_surface(shapes.capsules_sdf([torso, arm], 0.08),
                                   [[-0.5, -1.0, -0.5], [1.4, 1.0, 0.5]], 0.035)
    c = mesh.face_centroids
    on_torso = shapes.capsule_sdf(c, *torso) < shapes.capsule_sdf(c, *arm)
    return mesh, on_torso


def test_f1_keeps_a_limb_from_leaking_across_the_body(torso_and_arm):
    """Figure 5-10: torso faces near the shoulder are nearer the arm's bone than the
    torso's axis, so D_B alone lets the arm's region spread over the torso; f1 sees
    that they face sideways to the arm's bone and keeps them with the torso."""
    mesh, on_torso = torso_and_arm
    bones = [stroke_bone(mesh, (0, -0.5, 0), (0, 0.5, 0)),
             stroke_bone(mesh, (0.5, 0.3, 0), (1.15, 0.3, 0))]
    arm_area = mesh.face_areas[~on_torso].sum()

    def leak(params):
        lab = segment(mesh, bones, params).face_labels
        return mesh.face_areas[on_torso & (lab == 1)].sum()

    without = leak(_weights(f1=0.0, margin=0.0))
    with_f1 = leak(WHOLE)
    assert without > 0.5 * arm_area  # the leak is real
    assert with_f1 < 0.1 * without


def test_a_bone_drawn_into_the_body_claims_less_of_it_without_its_ends(torso_and_arm):
    """A stroke drawn past the shoulder onto the torso: the arm's bone and seeds there
    claim torso faces; without its end stretches (bone_end_margin) far fewer."""
    mesh, on_torso = torso_and_arm
    for start, factor in ((0.35, 0.1), (0.2, 0.8)):
        bones = [stroke_bone(mesh, (0, -0.7, 0), (0, 0.7, 0)),
                 stroke_bone(mesh, (start, 0.3, 0), (1.25, 0.3, 0))]

        def claimed(params, bones=bones):
            lab = segment(mesh, bones, params).face_labels
            return mesh.face_areas[on_torso & (lab == 1)].sum()

        assert claimed(SegmentationParams()) < factor * claimed(WHOLE)


def test_trim_bone_ends():
    mesh = shapes.implicit_surface(shapes.capsules_sdf([((0, -1, 0), (0, 1, 0), 0.2)]),
                                   [[-0.4, -1.4, -0.4], [0.4, 1.4, 0.4]], 0.05)
    bone = stroke_bone(mesh, (0, -1, 0), (0, 1, 0))
    (t,) = trim_bone_ends(mesh, [bone], 0.1)
    assert t.points[0, 1] == pytest.approx(-0.8) and t.points[-1, 1] == pytest.approx(0.8)
    y = mesh.face_centroids[t.seed_faces, 1]
    assert y.min() >= -0.8 - 1e-9 and y.max() <= 0.8 + 1e-9
    assert set(t.seed_faces) < set(bone.seed_faces)
    assert trim_bone_ends(mesh, [bone], 0.0)[0] is bone
    # a bone whose seeds all lie at its ends keeps them
    ends = bone.seed_faces[np.abs(mesh.face_centroids[bone.seed_faces, 1]) > 0.9]
    (t,) = trim_bone_ends(mesh, [ReferenceBone(bone.points, ends)], 0.1)
    assert np.array_equal(t.seed_faces, ends)
    with pytest.raises(ValueError, match="margin"):
        trim_bone_ends(mesh, [bone], 0.5)
    with pytest.raises(ValueError, match="params.segmentation.bone_end_margin"):
        segment(mesh, [bone], SegmentationParams(bone_end_margin=-0.1))


def test_f2_smooths_the_boundaries():
    """Eq. 5.4.5: where nothing else separates two regions (a sphere, both bones near
    its centre) the fronts meet along a ragged line unless f2 keeps them smooth."""
    sphere = shapes.implicit_surface(shapes.capsules_sdf([((0, 0, 0), (0, 1e-6, 0), 0.5)]),
                                     [[-0.7] * 3, [0.7] * 3], 0.04)
    bones = [stroke_bone(sphere, (0, 0.1, 0), (0, 0.4, 0)),
             stroke_bone(sphere, (0, -0.1, 0), (0, -0.4, 0))]
    rough = cut_length(sphere, segment(sphere, bones, _weights(f2=0.0)).face_labels)
    smooth = cut_length(sphere, segment(sphere, bones).face_labels)
    assert smooth < 0.85 * rough


# --------------------------------------------------------------------------- invariants


@pytest.mark.parametrize("metric", ["5.4.6", "5.4.2"])
def test_scale_invariance(t_shape, t_bones, metric):
    p = SegmentationParams(metric=metric)
    ref = segment(t_shape, t_bones, p).face_labels
    for scale, shift in ((1000.0, (0, 0, 0)), (0.001, (5.0, -3.0, 2.0))):
        big = t_shape.transformed(scale, shift)
        bones = [scaled_bone(b, scale, shift) for b in t_bones]
        got = segment(big, bones, p)
        np.testing.assert_array_equal(got.face_labels, ref)
        assert len(got.boundaries) == 3


def test_mannequin_every_face_labelled_and_parts_connected(mannequin):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "make_mannequin", Path(__file__).resolve().parents[3] / "tools" / "make_mannequin.py")
    mm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mm)
    bones = [stroke_bone(mannequin, p[0], p[-1], band=0.01) for _, p in mm.bones()]
    assert mannequin.n_components == 1
    for metric in ("5.4.6", "5.4.2"):
        seg = segment(mannequin, bones, SegmentationParams(metric=metric))
        assert seg.face_labels.shape == (mannequin.n_faces,)
        assert seg.face_labels.min() >= 0 and seg.count == len(bones)
        assert np.array_equal(np.unique(seg.face_labels), np.arange(len(bones)))
        np.testing.assert_array_equal(part_pieces(mannequin, seg.face_labels), 1)


def test_split_seeds_give_a_connected_part(cylinder):
    """A bone whose seeds lie on both sides of another region (a stroke's back-layer
    seeds beyond a crossing limb) still gives one connected part."""
    c = cylinder.face_centroids
    a = stroke_bone(cylinder, (0, -0.9, 0), (0, -0.6, 0))
    # a few seeds of bone 0 beyond bone 1, at the far cap
    far = np.flatnonzero((c[:, 1] > 0.85) & (c[:, 2] > 0))[:10]
    assert len(far) < len(a.seed_faces) / 2
    bones = [ReferenceBone(a.points, np.concatenate([a.seed_faces, far])),
             stroke_bone(cylinder, (0, 0.0, 0), (0, 0.6, 0))]
    seg = segment(cylinder, bones, WHOLE)
    np.testing.assert_array_equal(part_pieces(cylinder, seg.face_labels), 1)
    assert np.all(seg.face_labels[far] == 1)
    off = dataclasses.replace(WHOLE, connected_parts=False)
    assert part_pieces(cylinder, segment(cylinder, bones, off).face_labels)[0] == 2


def test_split_part_keeps_the_piece_around_its_bone(cylinder):
    """A bone whose rays seed a patch away from it more than its own tube (9000's ear: the
    stroke starts at the head's centre and runs over the head top before the ear) keeps the
    tube, which goes around the bone, not the patch with more seeds; the patch goes to the
    neighbour.  With the seed count alone the tube is thrown away and the neighbour's part
    takes it."""
    c = cylinder.face_centroids
    a = stroke_bone(cylinder, (0, -0.9, 0), (0, -0.5, 0))
    own = a.seed_faces[np.argsort(c[a.seed_faces, 1], kind="stable")][:4]
    far = np.flatnonzero((c[:, 1] > 0.85) & (c[:, 2] > 0.1))[:12]
    bones = [ReferenceBone(a.points, np.concatenate([own, far])),
             stroke_bone(cylinder, (0, -0.3, 0), (0, 0.7, 0))]
    lab = segment(cylinder, bones, WHOLE).face_labels
    np.testing.assert_array_equal(part_pieces(cylinder, lab), 1)
    assert np.all(lab[c[:, 1] < -0.6] == 0)
    assert np.all(lab[far] == 1)
    seeds_only = dataclasses.replace(WHOLE, island_wrap=False)
    lab = segment(cylinder, bones, seeds_only).face_labels
    assert np.all(lab[c[:, 1] < -0.6] == 1) and np.all(lab[far] == 0)


def test_only_the_pieces_that_can_be_the_main_one_are_measured(cylinder, monkeypatch):
    """A split part's main piece is the first around its bone in the order of the seeds:
    when the piece with most seeds closes around the bone, the others are not measured
    (each measure is a closest point per face and corner: the build's time, issue 12),
    and the answer is the same."""
    import importlib

    module = importlib.import_module("skeletor_core.segmentation.segment")
    c = cylinder.face_centroids
    a = stroke_bone(cylinder, (0, -0.9, 0), (0, -0.6, 0))
    far = np.flatnonzero((c[:, 1] > 0.85) & (c[:, 2] > 0))[:10]
    bones = [ReferenceBone(a.points, np.concatenate([a.seed_faces, far])),
             stroke_bone(cylinder, (0, 0.0, 0), (0, 0.6, 0))]
    measured = []
    real = module._wrap

    def wrap(mesh, faces, points):
        measured.append(np.array(faces))
        return real(mesh, faces, points)

    monkeypatch.setattr(module, "_wrap", wrap)
    lab = segment(cylinder, bones, WHOLE).face_labels
    assert len(measured) == 1 and not np.isin(far, measured[0]).any()  # the tube alone
    assert real(cylinder, measured[0], bones[0].points) == 1.0
    np.testing.assert_array_equal(part_pieces(cylinder, lab), 1)
    assert np.all(lab[far] == 1) and np.all(lab[c[:, 1] < -0.7] == 0)


@pytest.mark.parametrize("sections", [5, 6, 8, 12, 32])
def test_a_tube_closes_around_its_bone_a_patch_does_not(sections):
    """A tube's faces close around its bone exactly, however coarse the tube and wherever
    the bone lies inside it; its front half covers half a turn; a turn of the model changes
    neither."""
    tube_mesh = shapes.cylinder(2.0, 0.15, sections=sections)
    c = tube_mesh.face_centroids
    tube = np.flatnonzero(np.abs(c[:, 1]) < 0.9)
    front = tube[c[tube, 2] > 0]
    turn = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    turned = Mesh(tube_mesh.vertices @ turn.T, tube_mesh.faces)
    for off in (0.0, 0.05, 0.1):
        bone = np.array([[off, -0.8, 0.0], [off, 0.0, 0.01], [off, 0.8, 0.0]])
        assert _wrap(tube_mesh, tube, bone) == 1.0
        assert _wrap(turned, tube, bone @ turn.T) == 1.0
        half = _wrap(tube_mesh, front, bone)
        assert 0.3 < half < 0.9
        assert _wrap(turned, front, bone @ turn.T) == pytest.approx(half, abs=1e-9)


def test_wrap_leaves_out_faces_beyond_the_bone_at_any_scale(cylinder):
    """Faces whose nearest point on the bone is one of its ends are not beside it: a piece
    mostly beyond its bone's end (a cap ring around the axis there) reads the same under a
    scale of 1 + 1e-9, where the arc of those feet equals the bone's length or falls a
    rounding short of it."""
    c = cylinder.face_centroids
    piece = np.flatnonzero((c[:, 1] > -0.3) | ((c[:, 1] > -0.5) & (c[:, 2] > 0)))
    # a stroke's polyline: many uneven steps (their sum in another order is off by a rounding)
    y = np.linspace(-0.9, -0.3, 25)
    bone = np.column_stack([0.01 * np.sin(40 * y), y, 0.01 * np.cos(53 * y)])
    w = _wrap(cylinder, piece, bone)
    assert w < 0.75  # the front strip beside the bone; the ring beyond its end is left out
    for f in (1 + 1e-9, 1 - 1e-9, 3.0):
        scaled = Mesh(cylinder.vertices * f, cylinder.faces)
        assert _wrap(scaled, piece, bone * f) == pytest.approx(w, abs=1e-9)


# --------------------------------------------------------------------------- seeds and components


def test_seed_claimed_by_two_bones_goes_to_the_nearer(cylinder):
    c = cylinder.face_centroids
    shared = np.flatnonzero((np.abs(c[:, 1] - 0.3) < 0.05) & (c[:, 2] > 0))
    bones = [ReferenceBone([[0, -0.9, 0], [0, -0.2, 0]], shared),  # nearer to y=0.3: no
             ReferenceBone([[0, 0.25, 0], [0, 0.9, 0]], shared)]   # this one is
    inputs = prepare(cylinder, bones)
    seeds = resolve_seeds(cylinder, bones, inputs.distance)
    assert np.all(seeds[shared] == 1)
    # bone 0 lost every seed: it is seeded at the unclaimed face nearest to it
    (kept,) = np.flatnonzero(seeds == 0)
    free = np.setdiff1d(np.arange(cylinder.n_faces), shared)
    assert kept == free[np.argmin(inputs.distance[free, 0])]
    seg = segment(cylinder, bones, WHOLE)
    assert np.array_equal(np.unique(seg.face_labels), [0, 1])
    assert np.all(seg.face_labels[c[:, 1] < -0.5] == 0)


def test_bone_without_seeds_still_grows(cylinder):
    bones = [ReferenceBone([[0, -0.9, 0], [0, -0.3, 0]], []),
             stroke_bone(cylinder, (0, 0.3, 0), (0, 0.9, 0))]
    seg = segment(cylinder, bones)
    c = cylinder.face_centroids
    assert np.all(seg.face_labels[c[:, 1] < -0.5] == 0)
    assert np.all(seg.face_labels[c[:, 1] > 0.5] == 1)


def test_component_without_seed_joins_the_nearest_part_whole():
    a = shapes.cylinder(1.0, 0.1, centre=(0, 0, 0))
    b = shapes.cylinder(1.0, 0.1, centre=(0.6, 0, 0))   # seedless, nearer bone 1
    c = shapes.cylinder(1.0, 0.1, centre=(-0.6, 0, 0))  # seedless, nearer bone 0
    mesh = Mesh(np.concatenate([a.vertices, b.vertices, c.vertices]),
                np.concatenate([a.faces, b.faces + a.n_vertices,
                                c.faces + a.n_vertices + b.n_vertices]))
    fa, fb = a.n_faces, b.n_faces
    bones = [stroke_bone(a, (-0.02, -0.45, 0), (-0.02, -0.1, 0)),
             stroke_bone(a, (0.02, 0.1, 0), (0.02, 0.45, 0))]
    bones = [ReferenceBone(bones[0].points, bones[0].seed_faces),
             ReferenceBone(bones[1].points + [0.05, 0, 0], bones[1].seed_faces)]
    seg = segment(mesh, bones)
    assert set(np.unique(seg.face_labels[:fa])) == {0, 1}
    assert np.all(seg.face_labels[fa:fa + fb] == 1)
    assert np.all(seg.face_labels[fa + fb:] == 0)
    assert seg.face_labels.min() >= 0


# --------------------------------------------------------------------------- contract and input


def test_metric_is_selectable_and_params_forms(t_shape, t_bones):
    a = segment(t_shape, t_bones, Params())
    b = segment(t_shape, t_bones, SegmentationParams())
    c = segment(t_shape, t_bones, None)
    np.testing.assert_array_equal(a.face_labels, b.face_labels)
    np.testing.assert_array_equal(a.face_labels, c.face_labels)
    d = segment(t_shape, t_bones, SegmentationParams(metric="5.4.2"))
    assert not np.array_equal(a.face_labels, d.face_labels)
    with pytest.raises(ValueError, match="metric"):
        segment(t_shape, t_bones, SegmentationParams(metric="5.4.1"))


def test_input_validation(t_shape, t_bones):
    with pytest.raises(ValueError, match="reference_bones"):
        segment(t_shape, [])
    with pytest.raises(ValueError, match=r"reference_bones\[1\].seed_faces"):
        segment(t_shape, [t_bones[0], ReferenceBone([[0, 0, 0], [1, 0, 0]],
                                                    [t_shape.n_faces])])
    with pytest.raises(TypeError, match="mesh"):
        segment(t_shape.faces, t_bones)
    with pytest.raises(TypeError, match=r"reference_bones\[0\]"):
        segment(t_shape, [np.zeros((2, 3))])
    with pytest.raises(TypeError, match="params"):
        segment(t_shape, t_bones, {"metric": "5.4.6"})
