"""High-poly models rig on a proxy and are delivered at full resolution (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.deform import drag, linear_blend_skinning
from skeletor_core.deform.proxy import ProxyDeformer, make_deformer
from skeletor_core.params import Params, with_value
from skeletor_core.pipeline import rig
from skeletor_core.proxy import (
    Proxy,
    carry_segmentation,
    carry_weights,
    delaunay_flips,
    make_proxy,
    nearest_surface_points,
    proxy_of,
    simplify,
    work_mesh,
)
from skeletor_core.session import Session
from skeletor_core.types import Mesh, Segmentation, SketchSession, SkinWeights
from tests.shapes import camera_looking_at, stroke_along, t_shape

#: a proxy small enough for a quick test (the default is 50k faces)
PROXY_FACES = 20000


def _subdivided(mesh: Mesh, faces: int) -> Mesh:
    import trimesh

    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    while len(f) < faces:
        v, f = trimesh.remesh.subdivide(v, f)
    return Mesh(v, f)


@pytest.fixture(scope="module")
def big_t():
    """A T of three tubes, subdivided to about 280k faces (the shape unchanged)."""
    return _subdivided(t_shape(resolution=0.15 / 7), 250000)


@pytest.fixture(scope="module")
def t_strokes():
    cam = camera_looking_at((0, -0.2, 0), parallel_scale=1.4)
    return (stroke_along(cam, [(-0.95, 0, 0), (-0.1, 0, 0)]),
            stroke_along(cam, [(0.1, 0, 0), (0.95, 0, 0)]),
            stroke_along(cam, [(0, -0.1, 0), (0, -0.95, 0)]))


@pytest.fixture(scope="module")
def params():
    return with_value(Params(), "proxy", "max_faces", PROXY_FACES)


@pytest.fixture(scope="module")
def big_rig(big_t, t_strokes, params):
    return rig(big_t, SketchSession(t_strokes), params)


def test_the_high_poly_shape_rigs_through_the_proxy(big_t, big_rig):
    assert big_t.n_faces > 250000
    r = big_rig
    assert r.proxy is not None
    small = r.proxy.proxy.mesh
    assert PROXY_FACES * 0.9 <= small.n_faces <= PROXY_FACES
    assert small.is_watertight and small.n_components == 1  # closed as the T is
    # delivered at full resolution: the mesh as given, a part per face, weights per vertex
    assert r.mesh is big_t
    assert r.segmentation.face_labels.shape == (big_t.n_faces,)
    assert r.weights.joints.shape == (big_t.n_vertices, 4)
    assert r.segmentation.count == 3
    # each arm's part holds that arm's tip region
    tips = {(-0.95, 0, 0), (0.95, 0, 0), (0, -0.95, 0)}
    parts = {int(r.segmentation.face_labels[np.argmin(np.linalg.norm(
        big_t.face_centroids - np.array(tip), axis=1))]) for tip in tips}
    assert parts == {0, 1, 2}
    # the proxy's own rig is kept for posing, a row per proxy vertex
    assert r.proxy.weights.joints.shape == (small.n_vertices, 4)
    assert r.proxy.segmentation.face_labels.shape == (small.n_faces,)
    # the boundaries are traced on the full mesh: their loops index its vertices
    for b in r.segmentation.boundaries:
        assert b.loop.max() < big_t.n_vertices


def test_carried_weights_sum_to_one_with_at_most_four_influences(big_rig):
    w = big_rig.weights
    assert np.all(w.weights >= 0)
    np.testing.assert_allclose(w.weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all((w.weights > 0).sum(axis=1) <= 4)
    assert w.joints.min() >= 0 and w.joints.max() < big_rig.skeleton.n_joints
    # unused slots hold joint 0 with weight 0, as SkinWeights says
    assert np.all(w.joints[w.weights == 0] == 0)


def test_the_pose_moves_the_full_mesh_as_the_proxys_rig_says(big_t, big_rig):
    r = big_rig
    sk, small = r.skeleton, r.proxy.proxy
    tip = int(np.argmin(np.linalg.norm(sk.positions - [0.95, 0, 0], axis=1)))
    pose = drag(sk, None, tip, sk.positions[tip] + [0.0, 0.6, 0.2])
    full = r.deform(pose, method="lbs")
    coarse = linear_blend_skinning(small.mesh.vertices, sk, r.proxy.weights, pose)
    # every full vertex moves as the proxy surface point it is tied to
    carried = small.carry(coarse - small.mesh.vertices)
    err = np.linalg.norm((full - big_t.vertices) - carried, axis=1) / big_t.scale
    assert err.mean() < 1e-3 and err.max() < 0.02
    # the arm really moved, and the other arm stayed
    moved = np.linalg.norm(full - big_t.vertices, axis=1)
    assert moved[big_t.vertices[:, 0] > 0.8].min() > 0.1
    assert moved[big_t.vertices[:, 0] < -0.5].max() == 0.0


def test_the_correction_is_solved_on_the_proxy_and_carried(big_t, big_rig, params):
    r = big_rig
    sk = r.skeleton
    d = make_deformer(big_t, r, params)
    assert isinstance(d, ProxyDeformer)
    tip = int(np.argmin(np.linalg.norm(sk.positions - [0.95, 0, 0], axis=1)))
    d.select(tip)
    pose = drag(sk, None, tip, sk.positions[tip] + [0.0, 0.6, 0.2])
    lbs = d.lbs(pose)
    x = d.deform(pose)
    assert x.shape == big_t.vertices.shape
    changed = np.flatnonzero(np.any(x != lbs, axis=1))
    assert len(changed) > 0 and set(changed) <= set(d.corrected)
    # the correction is the proxy's, carried: its size matches the proxy's own
    inner = d.inner.deform(pose) - d.inner.lbs(pose)
    big = np.linalg.norm(x - lbs, axis=1).max()
    assert big == pytest.approx(np.linalg.norm(inner, axis=1).max(), rel=0.2)
    # the carry's matrix has a row per full vertex, empty outside the reach; the whole
    # carry matrix (every row filled) gives the same numbers
    support, reach, carry = d._carry
    assert carry.shape == (big_t.n_vertices, r.proxy.proxy.mesh.n_vertices)
    np.testing.assert_array_equal(np.flatnonzero(np.diff(carry.indptr)), reach)
    assert len(reach) < big_t.n_vertices
    d._carry = (support, reach, r.proxy.proxy.carry_matrix())
    np.testing.assert_array_equal(d.deform(pose), x)
    # the far arm is not touched, the rest pose is the rest mesh
    assert np.all(x[big_t.vertices[:, 0] < -0.5] == big_t.vertices[big_t.vertices[:, 0] < -0.5])
    np.testing.assert_array_equal(d.deform(None), big_t.vertices)


def test_the_drag_shortcut_is_linear_blend_skinning(big_t, big_rig, params):
    r = big_rig
    sk = r.skeleton
    d = ProxyDeformer(big_t, sk, r.weights, r.proxy, params)
    tip = int(np.argmin(np.linalg.norm(sk.positions - [0, -0.95, 0], axis=1)))
    start = drag(sk, None, int(np.argmin(np.linalg.norm(sk.positions - [0.95, 0, 0], axis=1))),
                 [0.7, 0.5, 0.0])
    d.select(tip, start)
    for target in ([0.3, -0.8, 0.1], [-0.4, -0.7, 0.3]):
        pose = drag(sk, start, tip, target)
        got = d.lbs(pose)
        assert d._drag is not None  # the shortcut applied
        want = linear_blend_skinning(big_t.vertices, sk, r.weights, pose)
        np.testing.assert_allclose(got, want, atol=1e-9 * big_t.scale)


def test_the_drag_shortcut_when_most_of_the_mesh_moves(cylinder, tube_rig):
    # the tube's two-bone rig on a proxy of a quarter of its faces: turning the lower bone
    # moves every vertex (the whole-array path of the shortcut), the upper bone half of them
    from skeletor_core.proxy import ProxyRig

    params = with_value(Params(), "proxy", "max_faces", cylinder.n_faces // 4)
    proxy = make_proxy(cylinder, params)
    upper = proxy.mesh.vertices[:, 1] >= 0
    j = np.where(upper, 2, 1)
    on_proxy = SkinWeights(np.column_stack([j, np.zeros((len(j), 3), int)]),
                           np.column_stack([np.ones(len(j)), np.zeros((len(j), 3))]), j)
    sk, w = tube_rig.skeleton, tube_rig.weights
    d = ProxyDeformer(cylinder, sk, w, ProxyRig(proxy, None, on_proxy), params)
    for joint, targets in ((1, ([0.5, -0.2, 0.0], [0.3, -0.1, 0.6])),
                           (2, ([0.7, 0.4, 0.0], [-0.2, 0.5, 0.6]))):
        d.select(joint)
        assert (d._drag["rows"] is None) == (joint == 1)
        for target in targets:
            pose = drag(sk, None, joint, target)
            got = d.lbs(pose)
            assert d._drag is not None and not got.flags.writeable
            want = linear_blend_skinning(cylinder.vertices, sk, w, pose)
            np.testing.assert_allclose(got, want, atol=1e-9 * cylinder.scale)
            assert np.linalg.norm(got - cylinder.vertices, axis=1).max() > 0.1


def _reference_frame(d, mesh, sk, weights, pose, guard=False):
    """A frame by the definitions, no shortcut, in float64: LBS blended afresh at every
    full vertex, plus the proxy's correction (``guard`` as for ``deform``) carried by
    :meth:`Proxy.carry`."""
    lbs = linear_blend_skinning(mesh.vertices, sk, weights, pose)
    return lbs + d.proxy.carry(d.inner.deform(pose, guard=guard) - d.inner.lbs(pose))


def test_drag_frames_equal_the_definitions_within_float32_rounding(
        big_t, big_rig, params, monkeypatch):
    # a frame shown during a drag (guard=False: the shortcut's one product per vertex from
    # float32 columns, the correction added into it in place) is the plain blend plus the
    # carried correction to within a few float32 roundings of the model's size, which is
    # what the viewport's float32 points round to (an error of 1e-4 of the size fails it);
    # the drag's guarded frames, the end of a drag, read the float64 columns and are the
    # definitions to within 1e-12 of the size. Both paths of the shortcut (the arm's tip
    # moves part of the T, the stem's first bone most of it), and the public product.
    from skeletor_core.deform import proxy as proxy_deform

    sk = big_rig.skeleton
    d = make_deformer(big_t, big_rig, params)
    arm = int(np.argmin(np.linalg.norm(sk.positions - [0.95, 0, 0], axis=1)))
    stem = int(np.flatnonzero(sk.parents == 0)[0])
    shown_tol = 8 * float(np.finfo(np.float32).eps) * big_t.scale  # 1e-6 of the size
    paths = []
    for kernel in (proxy_deform._csr_matvecs, None):
        monkeypatch.setattr(proxy_deform, "_csr_matvecs", kernel)
        for joint in (arm, stem):
            d.select(joint)
            paths.append(d._drag["rows"] is None)
            pivot = sk.positions[sk.bone_root(joint)]
            for a in (0.4, 0.8):
                turn = np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0],
                                 [0, 0, 1.0]])
                pose = drag(sk, None, joint, pivot + (sk.positions[joint] - pivot) @ turn)
                got = d.deform(pose, guard=False)
                assert got.dtype == np.float64
                assert d._drag is not None and len(d.corrected) > 0
                want = _reference_frame(d, big_t, sk, big_rig.weights, pose)
                assert np.abs(got - want).max() <= shown_tol
                for guard in (True, None):   # before lbs(), whose positions deform reuses
                    exact = d.deform(pose, guard=guard)
                    assert d._drag is not None
                    want = _reference_frame(d, big_t, sk, big_rig.weights, pose, guard)
                    assert np.abs(exact - want).max() <= 1e-12 * big_t.scale
                assert np.abs(got - d.lbs(pose)).max() > 1e-4 * big_t.scale
    assert paths == [False, True, False, True]


def test_a_drag_frame_through_the_proxy_passes_the_inner_guards_cheap_tests(
        big_t, big_rig, params):
    # the proxy's moving frame carries the inner deformer's drag_guard'ed correction (a
    # limb that lags shows LBS plus the share of the correction that follows); with the
    # guard's follow limit at its least (1e-3 of the travel) the arm's correction is cut,
    # where deform(guard=False) shows it whole
    sk = big_rig.skeleton
    tight = with_value(params, "deform", "guard_follow", 1e-3)
    d = make_deformer(big_t, big_rig, tight)
    arm = int(np.argmin(np.linalg.norm(sk.positions - [0.95, 0, 0], axis=1)))
    d.select(arm)
    pivot = sk.positions[sk.bone_root(arm)]
    a = 0.8
    turn = np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    pose = drag(sk, None, arm, pivot + (sk.positions[arm] - pivot) @ turn)
    inner = d.inner
    cut = inner.drag_frame(pose) - inner.lbs(pose)
    assert inner.last_result in ("blend", "lbs")
    whole = inner.deform(pose, guard=False) - inner.lbs(pose)
    assert np.abs(whole).max() > 2 * np.abs(cut).max() + 1e-4 * big_t.scale
    got = d.drag_frame(pose)
    want = linear_blend_skinning(big_t.vertices, sk, big_rig.weights, pose) + d.proxy.carry(cut)
    tol = 8 * float(np.finfo(np.float32).eps) * big_t.scale
    assert np.abs(got - want).max() <= tol
    assert np.abs(got - d.deform(pose, guard=False)).max() > 1e-4 * big_t.scale


def test_a_small_mesh_has_no_proxy(cylinder, params):
    assert make_proxy(cylinder, params) is None
    assert work_mesh(cylinder, params) is cylinder


def test_proxy_is_made_once_per_mesh_and_parameters(big_t, params):
    assert proxy_of(big_t, params) is proxy_of(big_t, params)
    assert work_mesh(big_t, params) is proxy_of(big_t, params).mesh


def test_the_session_projects_strokes_on_the_proxy(big_t, big_rig, t_strokes, params):
    s = Session(big_t, params)
    assert s.work_mesh is proxy_of(big_t, params).mesh
    for stroke in t_strokes:
        assert s.add_stroke(stroke)
    # the app's analysis is the one the command line builds the rig from
    ref = big_rig.analysis.reference_bones
    got = s.analysis.reference_bones
    assert len(got) == len(ref)
    for a, b in zip(got, ref):
        np.testing.assert_array_equal(a.seed_faces, b.seed_faces)
    built = rig(big_t, s.sketch_session(), params, analysis=s.analysis)
    assert s.set_rig(built, s.rig_key())
    assert isinstance(s.deformer(), ProxyDeformer)
    tip = int(np.argmin(np.linalg.norm(built.skeleton.positions - [0.95, 0, 0], axis=1)))
    s.begin_drag(tip)
    s.drag_to(built.skeleton.positions[tip] + [0.0, 0.5, 0.0])
    posed = s.posed_vertices()
    assert posed.shape == big_t.vertices.shape
    assert np.linalg.norm(posed - big_t.vertices, axis=1).max() > 0.1


# --------------------------------------------------------------------------- the ties


def test_the_carry_matrix_is_carry_bit_for_bit(big_rig):
    proxy = big_rig.proxy.proxy
    values = np.random.default_rng(0).normal(size=(proxy.mesh.n_vertices, 3))
    some = np.arange(0, proxy.n_vertices, 7)
    np.testing.assert_array_equal(proxy.carry_matrix(some) @ values, proxy.carry(values, some))
    np.testing.assert_array_equal(proxy.carry_matrix() @ values[:, 0], proxy.carry(values[:, 0]))


def test_nearest_surface_points_of_known_points():
    tri = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 0], [6, 5, 0], [5, 6, 0]],
               [[0, 1, 2], [3, 4, 5]])
    pts = [[0.2, 0.2, 1.0],     # above the first face's inside
           [0.5, -1.0, 0.0],    # beside its edge 0-1
           [-1.0, -1.0, 0.5],   # beyond its vertex 0
           [5.1, 5.1, -0.3]]    # below the second face
    face, bary = nearest_surface_points(tri, pts, candidates=2)
    np.testing.assert_array_equal(face, [0, 0, 0, 1])
    np.testing.assert_allclose(bary, [[0.6, 0.2, 0.2], [0.5, 0.5, 0.0], [1, 0, 0],
                                      [0.8, 0.1, 0.1]], atol=1e-12)


def test_carry_weights_blends_renormalises_and_keeps_the_heaviest_four():
    # a proxy of one triangle, each corner on two joints of its own (six joints in all)
    small = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    weights = SkinWeights(joints=[[0, 1, 0, 0], [2, 3, 0, 0], [4, 5, 0, 0]],
                          weights=[[0.7, 0.3, 0, 0], [0.6, 0.4, 0, 0], [0.9, 0.1, 0, 0]],
                          nearest=[0, 2, 4])
    bary = np.array([[1.0, 0, 0], [0.5, 0.5, 0], [0.2, 0.3, 0.5]])
    proxy = Proxy(mesh=small, vertex_face=np.zeros(3, np.int64), vertex_bary=bary, n_faces=1)
    out = carry_weights(proxy, weights)
    dense = out.dense(6)
    np.testing.assert_allclose(dense[0], [0.7, 0.3, 0, 0, 0, 0])
    np.testing.assert_allclose(dense[1], [0.35, 0.15, 0.3, 0.2, 0, 0])
    # six influences 0.14 .06 .18 .12 .45 .05: the heaviest four, renormalised
    keep = np.array([0.14, 0, 0.18, 0.12, 0.45, 0])
    np.testing.assert_allclose(dense[2], keep / keep.sum())
    np.testing.assert_array_equal(out.nearest, [0, 0, 4])
    one = carry_weights(proxy, weights, max_influences=1)
    np.testing.assert_array_equal(one.dense(6)[2], [0, 0, 0, 0, 1, 0])


def test_carry_segmentation_takes_the_part_of_most_vertices():
    small = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    full = Mesh([[0.1, 0.1, 0], [0.4, 0.1, 0], [0.1, 0.4, 0], [0.9, 0.9, 0]],
                [[0, 1, 2], [1, 3, 2]])
    face, bary = nearest_surface_points(small, full.vertices)
    proxy = Proxy(small, face, bary, full.n_faces)
    seg = carry_segmentation(proxy, Segmentation([0, 1], 2), full)
    # face 0: three vertices on part 0; face 1: two of its three on part 0
    np.testing.assert_array_equal(face, [0, 0, 0, 1])
    np.testing.assert_array_equal(seg.face_labels, [0, 0])


def test_a_flat_sliver_is_flipped_and_a_fold_is_not():
    # a cap: c lies just above the edge a-b, d well below it; the angles facing a-b
    # sum past 180 degrees, so a-b becomes c-d
    v = np.array([[0, 0, 0], [2, 0, 0], [1, 0.1, 0], [1, -1, 0]], float)
    faces = np.array([[0, 1, 2], [1, 0, 3]])
    flipped = delaunay_flips(v, faces)
    assert {tuple(sorted(f)) for f in flipped} == {(0, 2, 3), (1, 2, 3)}
    # the same pair folded 60 degrees out of flat keeps its edge (the shape would change)
    v[3] = [1, -0.5, 0.87]
    np.testing.assert_array_equal(delaunay_flips(v, faces), faces)


def test_a_subdivided_flat_mesh_simplifies_to_its_target():
    import trimesh

    # a low-poly ball with every triangle split in four, four times: flat everywhere, and
    # without the jitter the simplifier stops above 60k faces
    ball = trimesh.creation.icosphere(1)
    mesh = _subdivided(Mesh(ball.vertices, ball.faces), 250000)
    small = simplify(mesh, 5000)
    assert 4500 <= small.n_faces <= 5000
    assert small.is_watertight
