"""A model rigs the same in any unit (metres, millimetres, microns), and coordinates
beyond what the rigger computes with are refused in words (issue 14, part 2)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.deform import deform_mesh, pose_from_drags
from skeletor_core.errors import MeshLoadError
from skeletor_core.geometry.rays import ray_engine
from skeletor_core.io import load_mesh
from skeletor_core.pipeline import rig
from skeletor_core.types import SketchSession, Stroke
from tests import shapes

OFFSET = np.array([3.0, -2.0, 1.0])


@pytest.fixture(scope="module")
def original():
    # an L of unequal arms: no mirror symmetry whose ties rounding could break either way
    mesh = shapes.bent_tube(1.0, 0.7, 80.0, radius=0.15)
    cam = shapes.camera_looking_at((0.3, -0.5, 0), parallel_scale=1.2)
    session = SketchSession((shapes.stroke_along(cam, [(0, -1, 0), (0, 0, 0)]),
                             shapes.stroke_along(cam, [(0, 0, 0), (0.69, 0.12, 0)])))
    return mesh, session, rig(mesh, session)


def scaled(mesh, session, k):
    return (mesh.transformed(k, OFFSET * k),
            SketchSession(tuple(Stroke(s.camera.transformed(k, OFFSET * k), s.points)
                                for s in session.strokes)))


def test_the_ray_engine_hits_the_same_faces_at_any_scale(original):
    mesh, session, _ = original
    cam = session.strokes[0].camera
    o, d = cam.rays(session.strokes[0].points)
    ref = ray_engine(mesh).intersects_id(o, d, multiple_hits=True)
    for k in (1e-6, 1e-9, 1e6):
        mk, sk = scaled(mesh, session, k)
        ok, dk = sk.strokes[0].camera.rays(sk.strokes[0].points)
        tri, ray = ray_engine(mk).intersects_id(ok, dk, multiple_hits=True)
        assert sorted(zip(ray, tri)) == sorted(zip(ref[1], ref[0])), k
    # trimesh's own engine at 1e-6: no hit (its tolerances are absolute)
    m6, s6 = scaled(mesh, session, 1e-6)
    o6, d6 = s6.strokes[0].camera.rays(s6.strokes[0].points)
    assert len(m6.trimesh().ray.intersects_id(o6, d6)[0]) == 0


@pytest.mark.parametrize("k", [1e-6, 1e-9, 1e-30, 1e30])
def test_a_scaled_model_rigs_and_poses_like_the_original(original, k):
    mesh, session, ref = original
    mk, sk = scaled(mesh, session, k)
    r = rig(mk, sk)
    assert r.segmentation.count == ref.segmentation.count
    assert np.array_equal(r.segmentation.face_labels, ref.segmentation.face_labels)
    assert r.skeleton.n_joints == ref.skeleton.n_joints
    np.testing.assert_allclose((r.skeleton.positions - OFFSET * k) / k, ref.skeleton.positions,
                               atol=1e-9 * mesh.scale)
    np.testing.assert_allclose(r.weights.weights, ref.weights.weights, atol=1e-9)
    tip = ref.skeleton.n_joints - 1
    target = ref.skeleton.positions[tip] + np.array([0.0, 0.5, 0.3])
    posed_ref = deform_mesh(mesh, ref.skeleton, ref.weights,
                            pose_from_drags(ref.skeleton, [(tip, target)]), method="lbs")
    posed = deform_mesh(mk, r.skeleton, r.weights,
                        pose_from_drags(r.skeleton, [(tip, target * k + OFFSET * k)]),
                        method="lbs")
    np.testing.assert_allclose((posed - OFFSET * k) / k, posed_ref, atol=1e-7 * mesh.scale)


def test_coordinates_too_large_are_named_not_called_degenerate(tmp_path):
    (tmp_path / "huge.obj").write_text("v 0 0 0\nv 1e308 0 0\nv 0 1e308 0\nv 0 0 1\n"
                                       "f 1 2 3\nf 1 2 4\n")
    with pytest.raises(MeshLoadError, match=r"huge.obj: coordinates reach 1e\+308.*scale the "
                                            r"model down") as err:
        load_mesh(tmp_path / "huge.obj")
    assert "degenerate" not in str(err.value)
    (tmp_path / "tiny.obj").write_text("v 0 0 0\nv 1e-40 0 0\nv 0 1e-40 0\nf 1 2 3\n")
    with pytest.raises(MeshLoadError, match="tiny.obj: the model is only .* across"):
        load_mesh(tmp_path / "tiny.obj")
    # an unused far vertex is no reason to refuse the mesh
    (tmp_path / "junk.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1e308 0 0\nf 1 2 3\n")
    assert load_mesh(tmp_path / "junk.obj").n_vertices == 3


@pytest.mark.parametrize("k", [1e-6, 1e6])
def test_the_outputs_of_a_scaled_model_keep_its_shape(original, k, tmp_path):
    """The report rounded every length to six decimals (a micron-sized model's joints all
    fell onto a few values) and the OFF writer to ten (5e-5 of a micron model's size
    off); both keep a millionth of the model's size now, whatever its unit."""
    from skeletor_core.io import save_mesh
    from skeletor_core.io.report import build_report

    mesh, session, ref = original
    mk, sk = scaled(mesh, session, k)
    report = build_report(rig(mk, sk))
    joints = (np.array([j["position"] for j in report["joints"]]) - OFFSET * k) / k
    np.testing.assert_allclose(joints, ref.skeleton.positions, atol=1e-6 * mesh.scale)
    bone = (np.array(report["reference_bones"][0]["points"]) - OFFSET * k) / k
    np.testing.assert_allclose(bone, ref.analysis.reference_bones[0].points,
                               atol=1e-6 * mesh.scale)
    for ext in (".obj", ".off", ".ply"):
        save_mesh(tmp_path / f"m{ext}", mk)
        back = load_mesh(tmp_path / f"m{ext}")
        assert back.n_vertices == mk.n_vertices, ext
        np.testing.assert_allclose(back.vertices, mk.vertices, atol=1e-6 * mk.scale,
                                   err_msg=ext)
