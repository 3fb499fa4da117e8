"""LBS with the Laplacian correction (Eq. 2.6.5-2.6.7, thesis 7.1)."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.deform import (
    LaplacianDeformer,
    count_self_intersections,
    deform_mesh,
    drag,
    enclosed_volume,
    linear_blend_skinning,
)
from skeletor_core.deform.intersections import occupied_volume
from skeletor_core.deform.operators import (
    cotangent_laplacian,
    uniform_laplacian,
    vertex_adjacency,
)
from skeletor_core.deform.roi import mixed_vertices
from skeletor_core.deform.solvers import available_backends, factorize
from skeletor_core.params import Params
from skeletor_core.types import Mesh, Pose

from .conftest import bend_target, tube_rig


def params_with(**deform):
    p = Params()
    return dataclasses.replace(p, deform=dataclasses.replace(p.deform, **deform))


# --------------------------------------------------------------------------- operators


def test_uniform_laplacian_gives_the_thesis_delta_coordinates(arm):
    m = arm.mesh
    L = uniform_laplacian(m.n_vertices, m.faces)
    A = vertex_adjacency(m.n_vertices, m.faces)
    i = 100
    nb = A[i].indices
    assert np.allclose((L @ m.vertices)[i], m.vertices[i] - m.vertices[nb].mean(axis=0))
    assert np.allclose(L @ np.ones(m.n_vertices), 0)


def test_cotangent_laplacian_is_symmetric_and_exact_on_linear_functions():
    # a flat, irregular grid: interior rows vanish on linear functions
    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(np.arange(8.0), np.arange(8.0)), axis=-1).reshape(-1, 2)
    g[(g[:, 0] > 0) & (g[:, 0] < 7) & (g[:, 1] > 0) & (g[:, 1] < 7)] += \
        rng.uniform(-0.2, 0.2, size=(36, 2))
    v = np.column_stack([g, np.zeros(len(g))])
    faces = []
    for r in range(7):
        for c in range(7):
            a, b, d, e = r * 8 + c, r * 8 + c + 1, (r + 1) * 8 + c, (r + 1) * 8 + c + 1
            faces += [[a, b, e], [a, e, d]]
    L = cotangent_laplacian(v, np.array(faces))
    assert abs(L - L.T).max() < 1e-12
    assert np.allclose(L @ np.ones(len(v)), 0)
    interior = np.flatnonzero((g[:, 0] > 0.5) & (g[:, 0] < 6.5) & (g[:, 1] > 0.5) & (g[:, 1] < 6.5))
    f = 2.0 * v[:, 0] - 3.0 * v[:, 1] + 1.0
    assert np.abs((L @ f)[interior]).max() < 1e-10


def test_mixed_vertices_are_where_moved_and_unmoved_weights_meet(arm):
    d = LaplacianDeformer(arm.mesh, arm.skeleton, arm.weights)
    n = arm.skeleton.n_joints
    labels = np.where(np.arange(n) > arm.elbow, 1, 0)
    mixed = d.mixed(labels)
    y = arm.mesh.vertices[:, 1]
    assert mixed.any()
    assert np.all(np.abs(y[mixed]) < 0.15)
    assert mixed[np.abs(y) < 0.1].all()
    assert not d.mixed(np.zeros(n, dtype=int)).any()
    # hard weights: the seam itself
    from skeletor_core.deform.lbs import weight_matrix

    hard = (y > 0).astype(int) + 3  # joint 3 above the elbow, joint 2 below... as labels:
    W = np.zeros((len(y), n))
    W[np.arange(len(y)), np.where(y > 0, 3, 2)] = 1.0
    from scipy import sparse

    seam = mixed_vertices(sparse.csr_matrix(W), vertex_adjacency(len(y), arm.mesh.faces), labels)
    assert seam.any() and np.all(np.abs(y[seam]) < 0.05)
    del hard, weight_matrix


def test_row_argmax_is_scipys_argmax():
    """The vectorised row argmax of the ROI seeds gives SciPy's answer, ties and all."""
    from scipy import sparse

    from skeletor_core.deform.roi import _row_argmax

    rng = np.random.default_rng(3)
    dense = rng.integers(0, 4, size=(300, 7)).astype(np.float64) / 3.0   # many ties
    dense[rng.random(dense.shape) < 0.5] = 0.0
    dense[10] = 0.0                                   # an empty row
    dense[11] = [-1.0, 0, 0, -2.0, 0, 0, 0]           # negative with implicit zeros
    dense[12] = [-1.0, -3.0, -1.0, -2.0, -1.0, -1.0, -5.0]  # full and negative
    dense[13] = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]   # full, all tied
    C = sparse.csr_matrix(dense)
    C.sum_duplicates()
    np.testing.assert_array_equal(_row_argmax(C), np.asarray(C.argmax(axis=1)).ravel())
    np.testing.assert_array_equal(_row_argmax(sparse.csr_matrix(np.zeros((4, 3)))), 0)


# --------------------------------------------------------------------------- identity


@pytest.mark.parametrize("laplacian", ["uniform", "cotangent"])
def test_identity_pose_returns_the_rest_positions(arm, laplacian):
    m = arm.mesh
    p = params_with(laplacian=laplacian)
    rest = Pose.identity(arm.skeleton.n_joints)
    out = deform_mesh(m, arm.skeleton, arm.weights, rest, method="laplacian", params=p)
    assert np.abs(out - m.vertices).max() <= 1e-9 * m.scale
    assert np.array_equal(deform_mesh(m, arm.skeleton, arm.weights, rest, method="lbs"),
                          m.vertices)
    # with a bone selected the solve really runs on the ROI, and still gives the rest mesh,
    # also after dragging away and back
    d = LaplacianDeformer(m, arm.skeleton, arm.weights, p)
    d.select(arm.tip)
    assert len(d.roi) > 100
    assert np.abs(d.deform(rest) - m.vertices).max() <= 1e-9 * m.scale
    d.deform(drag(arm.skeleton, None, arm.tip, bend_target(arm, 70)))
    assert np.abs(d.deform(None) - m.vertices).max() <= 1e-9 * m.scale


def test_a_rigid_motion_of_everything_stays_rigid(arm):
    sk = arm.skeleton
    R = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
    R[0] = Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()
    pose = Pose(R)
    lbs = linear_blend_skinning(arm.mesh.vertices, sk, arm.weights, pose)
    out = deform_mesh(arm.mesh, sk, arm.weights, pose)
    assert np.abs(out - lbs).max() <= 1e-9 * arm.mesh.scale


# --------------------------------------------------------------------------- quality


@pytest.mark.parametrize("angle", [90.0, 135.0])
@pytest.mark.parametrize("preserve_volume", [False, True])
def test_bent_tube_has_fewer_intersections(arm, angle, preserve_volume):
    m, sk = arm.mesh, arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    lbs = linear_blend_skinning(m.vertices, sk, arm.weights, pose)
    lap = deform_mesh(m, sk, arm.weights, pose,
                      params=params_with(preserve_volume=preserve_volume))
    n_lbs = count_self_intersections(lbs, m.faces)
    n_lap = count_self_intersections(lap, m.faces)
    assert n_lbs >= 40  # LBS folds the inside of the elbow
    assert n_lap <= 0.2 * n_lbs
    # the rigid parts far from the elbow are LBS's
    far = np.abs(m.vertices[:, 1]) > 0.8
    assert np.abs(lap[far] - lbs[far]).max() <= 1e-9 * m.scale


@pytest.mark.parametrize("angle", [90.0, 135.0])
def test_bent_tube_keeps_its_volume_with_the_volume_option(arm, angle):
    """Volume: the space enclosed, overlaps counted once (the signed volume would
    count LBS's interpenetration twice and so reward it)."""
    m, sk = arm.mesh, arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    lbs = linear_blend_skinning(m.vertices, sk, arm.weights, pose)
    lap = deform_mesh(m, sk, arm.weights, pose, params=params_with(preserve_volume=True))
    plain = deform_mesh(m, sk, arm.weights, pose, params=params_with(preserve_volume=False))
    v0 = enclosed_volume(m.vertices, m.faces)
    err_lbs = abs(occupied_volume(lbs, m.faces) / v0 - 1)
    err_lap = abs(occupied_volume(lap, m.faces) / v0 - 1)
    err_plain = abs(occupied_volume(plain, m.faces) / v0 - 1)
    assert err_lbs > 0.015
    assert err_lap < 0.5 * err_lbs
    # without it the rebuilt bend rounds the corner and the tube loses more than LBS
    # (thesis 2.6.3: Laplacian deformation does not keep volume)
    assert err_plain > err_lbs


@pytest.mark.parametrize("angle", [90.0, 135.0])
def test_the_volume_is_kept_inside_the_solve_without_adding_intersections(angle):
    """A short thick limb (``cylinder(0.8, 0.3)``), unguarded: the volume option keeps the
    rest volume as a constraint of the solve, so it swells where the energy lets it.

    The old restoration afterwards pushed the region away from the skeleton: at 90
    degrees it overshot to +1.7 %, and at 135 degrees it still lost 13 % and had 175
    intersecting pairs, more than LBS's 130.
    """
    from skeletor_core.deform import LaplacianDeformer, drag
    from tests import shapes

    from .conftest import tube_rig

    rig = tube_rig(mesh=shapes.cylinder(0.8, 0.3), length=0.8, radius=0.3)
    m = rig.mesh
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, angle))
    d = LaplacianDeformer(m, rig.skeleton, rig.weights, params_with(preserve_volume=True))
    d.select(rig.tip)
    lbs = d.lbs(pose)
    x = d.deform(pose, guard=False)
    v0 = occupied_volume(m.vertices, m.faces)
    err_lbs = abs(occupied_volume(lbs, m.faces) / v0 - 1)
    err = abs(occupied_volume(x, m.faces) / v0 - 1)
    n_lbs = count_self_intersections(lbs, m.faces)
    n = count_self_intersections(x, m.faces)
    assert n <= n_lbs
    if angle == 90.0:
        assert err < 0.005 and n == 0
    else:
        assert err < 0.4 * err_lbs


def _detail_error(mesh, x, roi):
    """Relative error of the normal part of each ROI vertex's uniform Laplacian coordinate."""
    L = uniform_laplacian(mesh.n_vertices, mesh.faces)

    def h(pos):
        return np.einsum("ij,ij->i", L @ pos, Mesh(pos, mesh.faces).vertex_normals)

    h0, h1 = h(mesh.vertices)[roi], h(x)[roi]
    return np.median(np.abs(h1 - h0)) / np.median(np.abs(h0)), np.corrcoef(h0, h1)[0, 1]


def test_rotated_coordinates_keep_surface_detail_under_a_120_degree_bend(ridged_arm):
    rig = ridged_arm
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, 120))
    out = {}
    for rotate in (True, False):
        d = LaplacianDeformer(rig.mesh, rig.skeleton, rig.weights,
                              params_with(rotate_coordinates=rotate, preserve_volume=False))
        d.select(rig.tip)
        # (the correction itself: the guard would show LBS for the sheared one)
        out[rotate] = _detail_error(rig.mesh, d.deform(pose, guard=False), d.roi)
    (err_rot, corr_rot), (err_plain, corr_plain) = out[True], out[False]
    # (the ROI is the moving side only: the fixed side keeps its LBS positions, and the
    # ridges next to it, where the bend is held at the fixed side's edge, turn less well)
    assert err_rot < 0.17
    assert err_plain > 3 * err_rot
    assert corr_rot > 0.8
    assert corr_plain < 0.5


# --------------------------------------------------------------------------- factor once


def test_dragging_through_20_angles_factors_once(arm):
    sk = arm.skeleton
    d = LaplacianDeformer(arm.mesh, sk, arm.weights)
    d.select(arm.tip)
    assert d.n_factorizations == 1
    previous = None
    for angle in np.linspace(5, 140, 20):
        pose = drag(sk, None, arm.tip, bend_target(arm, angle))
        x = d.deform(pose)
        assert previous is None or not np.allclose(x, previous)
        previous = x
    assert d.n_factorizations == 1
    # without select, the first frame factors and the rest only solve
    d2 = LaplacianDeformer(arm.mesh, sk, arm.weights)
    pose = None
    for angle in np.linspace(5, 140, 20):
        pose = drag(sk, None, arm.tip, bend_target(arm, angle))
        d2.deform(pose)
    assert d2.n_factorizations == 1
    assert np.allclose(d2.deform(pose), d.deform(pose), atol=1e-9 * arm.mesh.scale)


def test_blended_rotations_of_shared_joints_equal_the_general_blend():
    # the smooth rotation weights give every row the same joints (a broadcast view): that
    # path must give the general path's quaternions bit for bit, hemisphere flips included
    from skeletor_core.deform.rotations import blended_rotations

    rng = np.random.default_rng(3)
    R = Rotation.random(6, random_state=4).as_matrix()
    R[2] = np.eye(3)
    joints = np.broadcast_to(np.array([4, 0, 2, 5, 1]), (500, 5))
    w = rng.random((500, 5)) * (rng.random((500, 5)) < 0.7)
    w[7] = 0.0  # a row with nothing: its heaviest joint's quaternion
    w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    got = blended_rotations(joints, w, R)
    want = blended_rotations(joints.copy(), w, R)
    np.testing.assert_array_equal(got, want)
    assert np.allclose(np.linalg.norm(got, axis=1), 1.0)


def test_drag_rotations_are_the_blended_rotations_of_each_frame():
    # a drag turns joints 1 and 4 by one rotation, through a full turn (the hemisphere
    # signs change on the way); the blend per frame is blended_rotations', up to sign
    from skeletor_core.deform.rotations import DragRotations, blended_rotations

    rng = np.random.default_rng(5)
    start = Rotation.random(5, random_state=6).as_matrix()
    start[0] = np.eye(3)
    dynamic = np.array([1, 4])
    w = rng.random((300, 4))
    w /= w.sum(axis=1, keepdims=True)
    for joints in (np.broadcast_to(np.array([0, 1, 3, 4]), (300, 4)),
                   rng.integers(0, 5, size=(300, 4))):
        blend = DragRotations(joints, w, start, dynamic)
        assert blend.shared == (joints.strides[0] == 0)
        for angle in np.linspace(0.0, 2 * np.pi, 13):
            turn = Rotation.from_rotvec(angle * np.array([0.6, 0.0, 0.8])).as_matrix()
            R = start.copy()
            R[dynamic] = turn @ start[dynamic]
            got, want = blend(R, turn), blended_rotations(joints, w, R)
            same = np.sign(np.einsum("nc,nc->n", got, want))[:, None]
            np.testing.assert_allclose(same * got, want, atol=1e-14)


def test_deform_and_lbs_are_the_correction_and_its_lbs(arm):
    sk = arm.skeleton
    d = LaplacianDeformer(arm.mesh, sk, arm.weights)
    d.select(arm.tip)
    pose = drag(sk, None, arm.tip, bend_target(arm, 90.0))
    x, lbs = d.deform_and_lbs(pose)
    np.testing.assert_array_equal(x, d.deform(pose))
    np.testing.assert_array_equal(lbs, d.lbs(pose))
    assert not np.shares_memory(x, lbs) and np.abs(x - lbs).max() > 1e-3


@pytest.mark.parametrize("preserve_volume", [False, True])
def test_a_drag_frame_solves_the_correction_alone(arm, preserve_volume):
    # drag_correction (the LBS part of the right-hand side made once per drag) is what
    # deform returns minus LBS, to rounding, with the volume constraint too; None for a
    # frame that is no drag of the selection
    sk = arm.skeleton
    d = LaplacianDeformer(arm.mesh, sk, arm.weights,
                          params_with(preserve_volume=preserve_volume))
    start = drag(sk, None, 1, [0.3, -0.9, 0.2])
    d.select(arm.tip, start)
    for angle in (0.0, 45.0, 130.0):
        pose = drag(sk, start, arm.tip, bend_target(arm, angle))
        rows, values = d.drag_correction(pose)
        got = np.zeros_like(arm.mesh.vertices)
        got[rows] = values
        want = d.deform(pose, guard=False) - d.lbs(pose)
        assert np.abs(want).max() > 1e-3
        assert np.abs(got - want).max() <= 1e-12 * arm.mesh.scale
    assert d.n_factorizations == 1
    assert d.drag_correction(drag(sk, pose, 1, [0.2, -0.9, -0.3])) is None
    # dragged back to rest: exactly no correction, as deform keeps the rest mesh
    d.select(arm.tip)
    d.drag_correction(drag(sk, None, arm.tip, bend_target(arm, 60.0)))
    rows, values = d.drag_correction(drag(sk, None, arm.tip, sk.positions[arm.tip]))
    assert len(rows) and np.all(values == 0)


def test_a_drag_frame_keeps_the_volume_as_deform_does(arm):
    # the volume constraint changes the correction, and drag_correction applies it too
    sk = arm.skeleton
    dv = LaplacianDeformer(arm.mesh, sk, arm.weights, params_with(preserve_volume=True))
    d = LaplacianDeformer(arm.mesh, sk, arm.weights, params_with(preserve_volume=False))
    dv.select(arm.tip)
    d.select(arm.tip)
    for angle in (60.0, 120.0):
        pose = drag(sk, None, arm.tip, bend_target(arm, angle))
        got = dv.drag_correction(pose)
        assert got is not None
        want = dv.deform(pose, guard=False) - dv.lbs(pose)
        np.testing.assert_array_equal(want[np.setdiff1d(np.arange(len(want)), got[0])], 0)
        assert np.abs(want[got[0]] - got[1]).max() <= 1e-12 * arm.mesh.scale
        plain = d.drag_correction(pose)[1]
        assert np.abs(plain - got[1]).max() > 1e-3 * arm.mesh.scale
    assert dv.n_factorizations == 1


def test_a_drag_frame_shows_the_solve_without_the_contact_push():
    # a frame of a drag is LBS plus drag_correction: the solve and its volume constraint,
    # not the contact step, which deform runs (and the guarded deform at the drag's end);
    # on a thick elbow at 135 degrees the push takes the crossing pairs away
    rig = tube_rig(radius=0.3, blend=0.2)
    m, sk = rig.mesh, rig.skeleton
    d = LaplacianDeformer(m, sk, rig.weights)
    d.select(rig.tip)
    for angle in (60.0, 135.0):
        pose = drag(sk, None, rig.tip, bend_target(rig, angle))
        frame = d.drag_frame(pose)
        rows, values = d.drag_correction(pose)
        lbs = d.lbs(pose)
        want = lbs.copy()
        want[rows] += values
        assert np.abs(frame - want).max() <= 1e-12 * m.scale
        # its LBS moves only what the dragged joints move: the rest stays exactly at rest
        on = np.where(rig.weights.joints > rig.elbow, rig.weights.weights, 0.0).sum(axis=1)
        assert (on == 0).sum() > 0.3 * m.n_vertices
        np.testing.assert_array_equal(frame[on == 0], m.vertices[on == 0])
        pushed = d.deform(pose, guard=False)
        if angle == 60.0:
            assert np.abs(frame - pushed).max() <= 1e-12 * m.scale
        else:
            assert count_self_intersections(frame, m.faces) > 50
            assert count_self_intersections(pushed, m.faces) == 0
    assert d.n_factorizations == 1
    # a pose that is no drag of the selection: deform's unguarded frame
    other = drag(sk, pose, 1, [0.2, -0.9, -0.3])
    np.testing.assert_array_equal(d.drag_frame(other), d.deform(other, guard=False))


def test_a_pose_beyond_the_factored_region_factors_again(arm):
    sk = arm.skeleton
    d = LaplacianDeformer(arm.mesh, sk, arm.weights)
    d.select(arm.tip)
    pose = drag(sk, None, arm.tip, bend_target(arm, 60))
    R = np.array(pose.rotations)
    R[2] = Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix()  # the segment node 1 -> elbow
    pose = Pose(R)
    x = d.deform(pose)
    assert d.n_factorizations == 2
    fresh = deform_mesh(arm.mesh, sk, arm.weights, pose)
    assert np.abs(x - fresh).max() <= 1e-6 * arm.mesh.scale
    # selecting with the current pose keeps the earlier bend corrected too
    d.select(arm.tip, pose)
    assert d.n_factorizations == 3
    assert np.abs(d.deform(pose) - fresh).max() <= 1e-6 * arm.mesh.scale


# --------------------------------------------------------------------------- solvers


@pytest.mark.parametrize("backend", ["cholmod", "cholespy"])
def test_optional_solvers_give_the_same_result(arm, backend):
    if backend not in available_backends():
        pytest.skip(f"{backend} is not installed")
    sk = arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, 110))
    ref = LaplacianDeformer(arm.mesh, sk, arm.weights, params_with(solver="superlu"))
    ref.select(arm.tip)
    other = LaplacianDeformer(arm.mesh, sk, arm.weights, params_with(solver=backend))
    other.select(arm.tip)
    assert other.backend == backend and ref.backend == "superlu"
    assert np.abs(other.deform(pose) - ref.deform(pose)).max() <= 1e-9 * arm.mesh.scale


def test_factorize_validates():
    from scipy import sparse

    with pytest.raises(ValueError, match="backend"):
        factorize(sparse.identity(3), "magic")
    f = factorize(sparse.identity(3) * 2.0, "superlu")
    assert np.allclose(f.solve(np.ones((3, 3))), 0.5)
    with pytest.raises(ValueError, match="rhs"):
        f.solve(np.ones(4))


def test_deform_mesh_validates(arm):
    with pytest.raises(ValueError, match="method"):
        deform_mesh(arm.mesh, arm.skeleton, arm.weights, None, method="fancy")
    with pytest.raises(ValueError, match="laplacian"):
        LaplacianDeformer(arm.mesh, arm.skeleton, arm.weights, params_with(laplacian="fancy"))
    with pytest.raises(ValueError, match="constraint_weight"):
        LaplacianDeformer(arm.mesh, arm.skeleton, arm.weights, params_with(constraint_weight=0))


def test_touching_components_are_glued_and_rest_is_exact(arm):
    """A sleeve (a second component) around the elbow: virtual edges tie it to the arm."""
    from tests import shapes

    from .conftest import tube_rig

    sleeve = shapes.tube([[0.0, -0.35, 0.0], [0.0, 0.35, 0.0]], 0.165, sections=32,
                         caps="flat")
    open_faces = sleeve.faces[(sleeve.faces < sleeve.n_vertices - 2).all(axis=1)]
    v = np.concatenate([arm.mesh.vertices, sleeve.vertices])
    f = np.concatenate([arm.mesh.faces, open_faces + arm.mesh.n_vertices])
    mesh = Mesh(v, f)
    assert mesh.n_components == 2 and count_self_intersections(v, f) == 0
    rig = tube_rig(mesh=mesh)
    d = LaplacianDeformer(mesh, rig.skeleton, rig.weights)
    d.select(rig.tip)
    n_rows = d._L_S.shape[0]
    assert n_rows > len(d._idx)  # glue rows were added
    glue = d._L_S[len(d._idx):]
    comp = np.repeat(mesh.face_components, 3)
    vcomp = np.empty(mesh.n_vertices, dtype=np.int64)
    vcomp[mesh.faces.ravel()] = comp
    for r in range(glue.shape[0]):
        a, b = glue[r].indices
        assert vcomp[a] != vcomp[b]
    assert np.abs(d.deform(None) - v).max() <= 1e-9 * mesh.scale
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, 90))
    lbs = linear_blend_skinning(v, rig.skeleton, rig.weights, pose)
    assert count_self_intersections(d.deform(pose), f) < count_self_intersections(lbs, f)


# --------------------------------------------------------------------------- rotation refinement


def _nearest_rotations_by_svd(A):
    U, _, Vt = np.linalg.svd(A)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones((len(A), 3))
    D[:, 2] = d
    return np.einsum("nij,nj,njk->nik", U, D, Vt)


def test_fit_rotations_is_the_svds_nearest_rotation_without_reflections():
    from skeletor_core.deform.rotations import fit_rotations

    rng = np.random.default_rng(3)
    n = 400
    truth = Rotation.random(n, random_state=4)
    # one-ring covariances: turned and stretched (singular values 0.5 .. 1.5), some
    # flat (rank 2) and some reflected (det < 0)
    frame = Rotation.random(n, random_state=5).as_matrix()
    sing = rng.uniform(0.5, 1.5, size=(n, 3))
    sing[:50, 2] = 1e-9
    sing[50:100, 2] *= -0.2
    stretch = np.einsum("nij,nj,nkj->nik", frame, sing, frame)
    A = np.einsum("nij,njk->nik", truth.as_matrix(), stretch)
    assert (np.linalg.det(A[50:100]) < 0).any()
    start = truth * Rotation.from_rotvec(0.3 * rng.normal(size=(n, 3)) / np.sqrt(3))
    q = fit_rotations(A, start.as_quat())
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    R = Rotation.from_quat(q).as_matrix()
    assert np.all(np.linalg.det(R) > 0)
    best = _nearest_rotations_by_svd(A)
    err = np.abs(R - best).max(axis=(1, 2))
    assert np.median(err[100:]) < 1e-9
    assert np.median(err[:100]) < 1e-5  # flat or reflected: slower
    assert np.quantile(err, 0.95) < 1e-4
    # where the nearest rotation is nearly ambiguous, the fit is still nearly as close
    gap = (np.einsum("nij,nij->n", best, A) - np.einsum("nij,nij->n", R, A))
    assert np.all(gap <= 1e-5 * np.linalg.norm(A, axis=(1, 2)))
    # a symmetric matrix (an unturned one-ring) from the identity gives it exactly
    S = 0.5 * (stretch[100:110] + np.swapaxes(stretch[100:110], 1, 2))
    q = fit_rotations(S, np.tile([0.0, 0.0, 0.0, 1.0], (10, 1)))
    assert np.array_equal(q, np.tile([0.0, 0.0, 0.0, 1.0], (10, 1)))
    with pytest.raises(ValueError, match="A must"):
        fit_rotations(np.ones((3, 3)), np.ones((1, 4)))
    with pytest.raises(ValueError, match="initial"):
        fit_rotations(A, np.ones((n, 3)))


def test_rotation_iterations_keep_rest_and_rigid_motions_exact(arm):
    m, sk = arm.mesh, arm.skeleton
    p = params_with(rotation_iterations=3)
    d = LaplacianDeformer(m, sk, arm.weights, p)
    d.select(arm.tip)
    assert d._rigidity is not None and len(d.roi) > 100
    rest = Pose.identity(sk.n_joints)
    assert np.abs(d.deform(rest) - m.vertices).max() <= 1e-9 * m.scale
    d.deform(drag(sk, None, arm.tip, bend_target(arm, 110)))
    assert np.abs(d.deform(None) - m.vertices).max() <= 1e-9 * m.scale
    # every joint turned alike, with the bent bone's factor still in place: rigid
    R = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
    R[0] = Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()
    pose = Pose(R)
    lbs = linear_blend_skinning(m.vertices, sk, arm.weights, pose)
    assert np.abs(d.deform(pose) - lbs).max() <= 1e-9 * m.scale
    assert d.n_factorizations == 1
    with pytest.raises(ValueError, match="rotation_iterations"):
        LaplacianDeformer(m, sk, arm.weights, params_with(rotation_iterations=-1))


@pytest.mark.parametrize("angle", [90.0, 135.0])
def test_rotation_iterations_keep_the_bent_tube_more_rigid(arm, angle):
    """The ARAP refinement: no more self-intersections, edges near the elbow
    stretched or squeezed less, less volume lost, and the factor reused."""
    from skeletor_core.deform import edge_length_change

    m, sk = arm.mesh, arm.skeleton
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    near = np.abs(m.vertices[:, 1]) < 0.3
    e = m.edges
    near_edges = e[near[e[:, 0]] & near[e[:, 1]]]
    v0 = enclosed_volume(m.vertices, m.faces)
    out = {}
    for k in (0, 2):
        # the volume constraint off: it is the refinement's own volume that is compared
        d = LaplacianDeformer(m, sk, arm.weights,
                              params_with(rotation_iterations=k, preserve_volume=False))
        d.select(arm.tip)
        x = d.deform(pose)
        assert d.n_factorizations == 1
        out[k] = (count_self_intersections(x, m.faces),
                  edge_length_change(m.vertices, x, near_edges).max(),
                  abs(occupied_volume(x, m.faces) / v0 - 1))
    (n0, edge0, vol0), (n2, edge2, vol2) = out[0], out[2]
    assert n2 <= n0
    assert edge2 < 0.85 * edge0
    assert vol2 < 0.8 * vol0


def test_rotation_iterations_on_a_tube_with_obtuse_triangles():
    """Rings jittered along the axis make obtuse triangles (negative cotangent
    weights); the refinement must still help there, not fold the elbow.  (One
    iteration: with the fixed side held, a second one folds the inside of the
    135-degree elbow into the upper arm, which the guard then replaces by LBS.)"""
    from .conftest import tube_rig

    base = tube_rig().mesh
    v = base.vertices.copy()
    e = base.edges
    h = np.median(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1))
    side = np.abs(v[:, 1]) < 0.95
    v[side, 1] += np.random.default_rng(0).uniform(-0.45, 0.45, side.sum()) * h
    mesh = Mesh(v, base.faces)
    assert (cotangent_laplacian(v, mesh.faces).data > 1e-12).sum() > 0.1 * len(e)
    rig = tube_rig(mesh=mesh)
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, 135))
    v0 = enclosed_volume(v, mesh.faces)
    out = {}
    for k in (0, 1):
        x = deform_mesh(mesh, rig.skeleton, rig.weights, pose,
                        params=params_with(rotation_iterations=k))
        out[k] = (count_self_intersections(x, mesh.faces),
                  abs(occupied_volume(x, mesh.faces) / v0 - 1))
    assert out[1][0] <= out[0][0]
    assert out[1][1] < 0.8 * out[0][1]


def test_a_volume_step_moves_no_vertex_past_its_bound():
    """The volume constraint's Newton step ``A^-1 g lambda`` has no bound of its own: a
    region whose shape is far off (here the solved vertices of a bent short limb drawn to a
    tenth of their size about their centre) was swelled by up to 2.9 in one restore, ten
    times the limb's radius (0.3).  Each step now moves no solved vertex farther than
    ``volume_step_cap`` (5) times the region's median distance to the nearest joint (1.5
    here; on the shared artist rigs the largest step is 3.5 times that distance), and the
    volume still grows."""
    from skeletor_core.deform import LaplacianDeformer, drag, joint_transforms
    from tests import shapes

    from .conftest import tube_rig

    rig = tube_rig(mesh=shapes.cylinder(0.8, 0.3), length=0.8, radius=0.3)
    m = rig.mesh
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, 90.0))
    d = LaplacianDeformer(m, rig.skeleton, rig.weights, params_with(preserve_volume=True))
    d.select(rig.tip)
    x = d.deform(pose, guard=False)
    cols = d._cols
    centre = x[cols].mean(axis=0)
    x[cols] = centre + 0.1 * (x[cols] - centre)
    before = x.copy()
    d._volume.restore(x, cols, d._factor, joint_transforms(rig.skeleton, pose))
    move = np.linalg.norm(x[cols] - before[cols], axis=1)
    reach = np.linalg.norm(m.vertices[cols][:, None] - rig.skeleton.positions[None],
                           axis=2).min(axis=1)
    bound = 5.0 * np.median(reach)
    assert d._volume.n_capped > 0
    assert move.max() <= 2 * bound + 1e-12  # two Newton steps
    assert move.max() < 2.0
    assert occupied_volume(x, m.faces) > occupied_volume(before, m.faces)
