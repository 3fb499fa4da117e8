"""Posing real rigs end to end: the pipeline's skeleton and weights, and ``skeletor-rig --pose``."""

import subprocess
import sys

import numpy as np
import pytest

from skeletor_core.deform import (
    count_self_intersections,
    deform_mesh,
    drag,
    joint_transforms,
    linear_blend_skinning,
    select_bone,
)
from skeletor_core.io import write_pose
from skeletor_core.params import Params, with_value

from ...conftest import RESOURCES, ROOT


@pytest.fixture(scope="module")
def mannequin_rig(mannequin, mannequin_session):
    from skeletor_core.pipeline import rig

    return rig(mannequin, mannequin_session)


def read_obj(path):
    """Vertices and faces of an OBJ written by ``save_mesh``, in file order."""
    v, f = [], []
    with open(path, encoding="ascii") as fh:
        lines = fh.readlines()
    for line in lines:
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return np.array(v), np.array(f)


def one_end_parts(sk):
    """(boundary joint, end joint, dynamic joints) of each limb tip: a bone from a
    boundary joint straight to an end, with nothing else below."""
    out = []
    for j in range(sk.n_joints):
        if sk.kinds[j] != "end" or sk.parents[j] < 0:
            continue
        sel = select_bone(sk, j)
        if sk.kinds[sel.root] == "boundary":
            out.append((sel.root, j, sel))
    return out


def bend_target(sk, root, tip, angle):
    from scipy.spatial.transform import Rotation

    d = sk.positions[tip] - sk.positions[root]
    axis = np.cross(d, [0.0, 0.0, 1.0])
    if np.linalg.norm(axis) < 1e-6 * np.linalg.norm(d):
        axis = np.cross(d, [1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    return sk.positions[root] + Rotation.from_rotvec(np.radians(angle) * axis).apply(d)


def test_rotating_a_whole_one_end_part_is_rigid_under_lbs(mannequin_rig):
    r = mannequin_rig
    sk, w, mesh = r.skeleton, r.weights, r.mesh
    parts = one_end_parts(sk)
    assert parts, "the mannequin rig should have limb tips"
    for root, tip, sel in parts:
        pose = drag(sk, None, tip, bend_target(sk, root, tip, 60))
        out = linear_blend_skinning(mesh.vertices, sk, w, pose)
        only = np.all(np.isin(w.joints, sel.dynamic) | (w.weights == 0), axis=1)
        assert only.sum() > 20
        T = joint_transforms(sk, pose)[sel.first]
        want = mesh.vertices[only] @ T[:, :3].T + T[:, 3]
        assert np.abs(out[only] - want).max() <= 1e-6 * mesh.scale


def test_identity_and_a_bend_on_the_real_rig(mannequin_rig):
    r = mannequin_rig
    sk, w, mesh = r.skeleton, r.weights, r.mesh
    rest = deform_mesh(mesh, sk, w, None)
    assert np.abs(rest - mesh.vertices).max() <= 1e-9 * mesh.scale
    root, tip, _ = one_end_parts(sk)[0]
    pose = drag(sk, None, tip, bend_target(sk, root, tip, 90))
    lbs = deform_mesh(mesh, sk, w, pose, method="lbs")
    lap = deform_mesh(mesh, sk, w, pose)
    assert count_self_intersections(lap, mesh.faces) <= count_self_intersections(lbs, mesh.faces)


def test_skeletor_rig_writes_the_posed_mesh(mannequin_rig, tmp_path):
    r = mannequin_rig
    sk = r.skeleton
    root, tip, _ = one_end_parts(sk)[0]
    pose_path = tmp_path / "bend.pose.json"
    write_pose(pose_path, [(tip, bend_target(sk, root, tip, 90))])
    outs = {}
    for method, extra in (("lbs", []), ("laplacian", []),
                          ("arap", ["--set", "deform.rotation_iterations=1"])):
        out = tmp_path / f"posed_{method}.obj"
        cmd = [sys.executable, "-m", "skeletor_studio.rig_cli", str(RESOURCES / "mannequin.obj"),
               "--sketch", str(RESOURCES / "mannequin.sketch.json"), "--pose", str(pose_path),
               "--posed", str(out), "--deform", "lbs" if method == "lbs" else "laplacian",
               *extra]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        outs[method] = read_obj(out)
    for v, f in outs.values():
        assert v.shape == r.mesh.vertices.shape
        assert np.array_equal(f, r.mesh.faces)
    pose = drag(sk, None, tip, bend_target(sk, root, tip, 90))
    want = deform_mesh(r.mesh, sk, r.weights, pose)
    assert np.abs(outs["laplacian"][0] - want).max() <= 1e-6 * r.mesh.scale
    # --set reaches the deformation: one rotation refinement gives its own result
    want_arap = deform_mesh(r.mesh, sk, r.weights, pose,
                            params=with_value(Params(), "deform", "rotation_iterations", 1))
    assert np.abs(outs["arap"][0] - want_arap).max() <= 1e-6 * r.mesh.scale
    assert np.abs(want_arap - want).max() > 1e-4 * r.mesh.scale
    want_lbs = linear_blend_skinning(r.mesh.vertices, sk, r.weights, pose)
    assert np.abs(outs["lbs"][0] - want_lbs).max() <= 1e-6 * r.mesh.scale
    # the pose moved the limb and nothing far from it
    moved = np.linalg.norm(want_lbs - r.mesh.vertices, axis=1) > 1e-9 * r.mesh.scale
    assert 0.02 * r.mesh.n_vertices < moved.sum() < 0.5 * r.mesh.n_vertices
