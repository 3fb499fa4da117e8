"""The whole rigger on the bundled mannequin and the shared models (sketch -> skin)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import RIGGED_NAMES, RIGNET_IDS, ROOT, shared_data

from .lbs import lbs, rotation


def _rig(mesh, session):
    from skeletor_core.pipeline import rig

    return rig(mesh, session)


@pytest.fixture(scope="module")
def mannequin_rig(mannequin, mannequin_session):
    return _rig(mannequin, mannequin_session)


def _check_rig(mesh, result):
    sk, w = result.skeleton, result.weights
    assert sk.n_joints > 0
    assert np.all(sk.parents < np.arange(sk.n_joints))
    # one tree per component that holds a reference bone
    from skeletor_core.skeleton import part_homes

    homes = part_homes(mesh, result.segmentation, result.analysis.reference_bones)
    assert len(sk.roots) <= len(np.unique(homes[homes >= 0]))
    assert np.all(np.isfinite(w.weights)) and np.all(w.weights >= 0)
    assert np.allclose(w.weights.sum(axis=1), 1.0)
    assert np.all((w.weights > 0).sum(axis=1) <= 4)
    assert np.isfinite(result.metrics["smoothness_error"])


def test_mannequin_rig(mannequin, mannequin_rig):
    r = mannequin_rig
    _check_rig(mannequin, r)
    sk = r.skeleton
    assert len(sk.roots) == 1
    assert mannequin.trimesh().contains(sk.positions).all()
    kinds = np.array(sk.kinds)
    # ten strokes: head, spine, two arms in two bones, two legs in two bones
    assert (kinds == "end").sum() >= 5
    assert (kinds == "junction").sum() >= 1
    # the skeleton reaches the hands, the head and the feet
    top = sk.positions[:, 1].max()
    assert top > 1.55
    assert sk.positions[:, 1].min() < 0.2
    assert np.ptp(sk.positions[:, 0]) > 1.0
    assert r.metrics["smoothness_error"] < 0.05


def test_mannequin_one_end_parts_turn_rigidly(mannequin, mannequin_rig):
    r = mannequin_rig
    sk, w, seg = r.skeleton, r.weights, r.segmentation
    labels = seg.face_labels
    checked = 0
    for p in range(seg.count):
        own = np.flatnonzero(sk.parts == p)
        entry = [j for j in own if sk.parents[j] >= 0 and sk.parts[sk.parents[j]] != p]
        if len(entry) != 1 or any(sk.kinds[j] == "junction" for j in own):
            continue
        child = int(entry[0])
        pivot = int(sk.parents[child])
        rot = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
        rot[child] = rotation([1.0, 0.2, 0.3], 60.0)
        posed = lbs(mannequin.vertices, sk, w, rot)
        verts = np.unique(mannequin.faces[labels == p])
        c = sk.positions[pivot]
        # the part turns rigidly in front of its joint; what of it reaches more than the
        # joint's local radius behind it stays with the part above (skinning.confine)
        tip = child  # along the bone: toward the next articulation joint
        while sk.kinds[tip] == "node" and len(sk.children[tip]) == 1:
            tip = int(sk.children[tip][0])
        axis = sk.positions[tip] - c
        ahead = verts[(mannequin.vertices[verts] - c) @ axis >= 0]
        expect = (mannequin.vertices[ahead] - c) @ rot[child].T + c
        assert np.abs(posed[ahead] - expect).max() < 1e-6 * mannequin.scale
        assert len(ahead) > 0.6 * len(verts)  # most of the part: its joint is near its boundary
        checked += 1
    assert checked >= 3


def test_cli_writes_the_whole_report_and_a_preview(tmp_path):
    report = tmp_path / "r.json"
    preview = tmp_path / "r.png"
    args = [sys.executable, "-m", "skeletor_studio.rig_cli", str(ROOT / "resources" / "mannequin.obj"),
            "--sketch", str(ROOT / "resources" / "mannequin.sketch.json"),
            "--report", str(report)]
    try:
        import pyvista  # noqa: F401

        args += ["--preview", str(preview)]
    except ImportError:
        preview = None
    out = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    rep = json.loads(report.read_text())
    assert rep["format"] == "skeletor-report/1"
    joints = rep["joints"]
    assert joints and all(set(j) >= {"position", "parent", "kind"} for j in joints)
    assert sum(j["parent"] is None for j in joints) == 1
    assert all(j["parent"] is None or j["parent"] < i for i, j in enumerate(joints))
    assert {j["kind"] for j in joints} <= {"junction", "boundary", "end", "node", "joint"}
    assert len({j["name"] for j in joints}) == len(joints)
    assert len(rep["segments"]["face_labels"]) == rep["mesh"]["faces"]
    assert set(rep["metrics"]) >= {"smoothness_error", "skin_mapping_error"}
    assert set(rep["timings_s"]) >= {"sketch", "segmentation", "skeleton", "skinning", "total"}
    if preview is not None:
        assert preview.exists() and preview.stat().st_size > 1000


@pytest.mark.shared_data
@pytest.mark.parametrize("name", RIGNET_IDS + RIGGED_NAMES)
def test_shared_models_rig(name):
    from skeletor_core.io import load_mesh, read_sketch

    if name in RIGNET_IDS:
        mesh_path = shared_data("rignet", f"{name}_remesh.obj")
        sketch = shared_data("rignet", "sketches", f"{name}.quick.sketch.json")
    else:
        mesh_path = shared_data("rigged", f"{name}.obj")
        sketch = shared_data("rigged", "sketches", f"{name}.quick.sketch.json")
    mesh = load_mesh(mesh_path)
    result = _rig(mesh, read_sketch(sketch))
    _check_rig(mesh, result)


@pytest.mark.shared_data
@pytest.mark.parametrize("mid", ["1", "181", "381"])
def test_psb_joints_lie_inside_watertight_meshes(mid):
    from skeletor_core.io import load_mesh, read_sketch

    mesh = load_mesh(shared_data("psb", f"{mid}.off"))
    result = _rig(mesh, read_sketch(shared_data("psb", "sketches", f"{mid}.sketch.json")))
    _check_rig(mesh, result)
    assert mesh.is_watertight
    assert len(result.skeleton.roots) == 1
    assert mesh.trimesh().contains(result.skeleton.positions).all()
