"""The deformation check (issue 13): ``skeletor-rig --check-deform`` and its flags."""

import json
import subprocess
import sys

import numpy as np
import pytest

from skeletor_core.deform import select_bone
from skeletor_core.deform.check import bend_axes, check_deformation
from skeletor_core.types import SkinWeights

from ...conftest import RESOURCES, ROOT


@pytest.fixture(scope="module")
def mannequin_rig(mannequin, mannequin_session):
    from skeletor_core.pipeline import rig

    return rig(mannequin, mannequin_session)


def test_bend_axes_are_perpendicular_to_the_bone(branching_skeleton):
    sk = branching_skeleton
    for root, tip in ((0, 2), (3, 5), (0, 6)):
        a = bend_axes(sk, root, tip)
        bone = sk.positions[tip] - sk.positions[root]
        assert np.allclose(a @ bone, 0, atol=1e-12)
        assert np.allclose(a @ a.T, np.eye(2))


def test_skeletor_rig_check_deform_lists_every_articulation_joint(mannequin_rig, tmp_path):
    out = tmp_path / "check.json"
    cmd = [sys.executable, "-m", "skeletor_studio.rig_cli", str(RESOURCES / "mannequin.obj"),
           "--sketch", str(RESOURCES / "mannequin.sketch.json"), "--check-deform", str(out),
           "--deform", "dqs"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    sk = mannequin_rig.skeleton
    assert report["format"] == "skeletor-deform-check/1" and report["deform"] == "dqs"
    want = [sk.names[j] for j in range(sk.n_joints) if sk.kinds[j] != "node"]
    assert [j["name"] for j in report["joints"]] == want
    bent = [j for j in report["joints"] if j["bones"]]
    assert len(bent) >= 8
    for j in bent:
        # both ways about two axes for each bone
        assert len(j["bends"]) == 4 * len(j["bones"])
        assert {abs(b["angle_deg"]) for b in j["bends"]} == {report["angle_deg"]}
        assert j["flagged"] == (j["badness"] > 1)
    assert report["flagged"] == [j["name"] for j in report["joints"] if j["flagged"]]
    assert report["seconds"] > 0
    # bad input: a check file name the writer does not know
    bad = subprocess.run(cmd[:-4] + ["--check-deform", str(tmp_path / "c.txt")], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "--check-deform" in bad.stderr


def test_the_check_flags_a_joint_whose_weights_were_broken(mannequin_rig):
    """A limb joint that bends well, whose limb's skin next to it is then weighted to
    another limb's end: flagged there."""
    r = mannequin_rig
    sk, w = r.skeleton, r.weights
    healthy = {c.joint: c for c in check_deformation(r.mesh, sk, w, "lbs")}
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end" and sk.parents[j] >= 0]
    tip = next(e for e in ends if not healthy[select_bone(sk, e).root].flagged)
    joint = select_bone(sk, tip).root
    other = max(ends, key=lambda e: np.linalg.norm(sk.positions[e] - sk.positions[tip]))
    below = select_bone(sk, tip).dynamic
    on_limb = (np.isin(w.joints, below) & (w.weights > 0)).any(axis=1)
    near = np.zeros(len(on_limb), bool)
    near[healthy[joint].near] = True
    dist = np.linalg.norm(r.mesh.vertices - sk.positions[joint], axis=1)
    broken = on_limb & near & (dist < np.median(dist[on_limb & near]))
    joints = w.joints.copy()
    weights = w.weights.copy()
    joints[broken] = other
    weights[broken] = [1.0, 0.0, 0.0, 0.0]
    checks = {c.joint: c for c in check_deformation(
        r.mesh, sk, SkinWeights(joints, weights, np.where(broken, other, w.nearest)), "lbs")}
    assert checks[joint].flagged
    assert checks[joint].edge_stretch > 2 * healthy[joint].edge_stretch
    assert set(checks) == set(healthy)


def test_the_laplacian_check_has_the_figures_of_full_counts(mannequin_rig, monkeypatch):
    """The check counts the correction's pairs only where it moved a face from LBS: every
    figure and flag is the one a full count of each posed mesh gives."""
    from skeletor_core.deform import check
    from skeletor_core.deform.intersections import self_intersecting_pairs

    r = mannequin_rig

    def figures():
        return [(c.joint, c.new_pairs, c.volume_change, c.edge_stretch, c.badness, c.flagged,
                 c.near.tolist(), c.bends)
                for c in check_deformation(r.mesh, r.skeleton, r.weights, "laplacian")]

    fast = figures()

    class FullCounts:
        def __init__(self, faces, among, rest=None, motions=None):
            self.faces, self.among = faces, among

        def __call__(self, vertices):
            return self_intersecting_pairs(vertices, self.faces, among=self.among)

    monkeypatch.setattr(check, "PosedPairs", FullCounts)
    assert figures() == fast
    assert any(b.new_pairs for f in fast for b in f[-1])
    assert any(f[5] for f in fast) and not all(f[5] for f in fast)


def test_check_validates(mannequin_rig):
    r = mannequin_rig
    with pytest.raises(ValueError, match="method"):
        check_deformation(r.mesh, r.skeleton, r.weights, "fancy")


def test_each_vertex_takes_the_badness_of_the_nearest_joint_that_holds_it():
    from skeletor_core.deform.check import JointCheck, vertex_badness

    positions = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    vertices = np.array([[0.1, 0, 0], [0.6, 0, 0], [0.9, 0, 0], [1.9, 0, 0], [5.0, 0, 0]])
    bend = ("a bend",)
    checks = [JointCheck(0, bend, 0, 0.0, 0.0, 0.3, np.array([0, 1, 2])),
              JointCheck(1, bend, 0, 0.0, 0.0, 2.5, np.array([1, 2])),
              JointCheck(2, (), 0, 0.0, 0.0, 0.0, np.array([2, 3]))]   # an end: not bent
    out = vertex_badness(checks, vertices, positions)
    assert np.array_equal(out[:3], [0.3, 2.5, 2.5])
    assert np.isnan(out[3]) and np.isnan(out[4])


def test_the_checks_volume_is_the_sum_of_every_face_term():
    """The check recomputes a face's volume term only where a vertex moved: the volume is
    bit for bit the one of all faces' terms (volume.py's ``piece_volumes``)."""
    from skeletor_core.deform.check import _Volume
    from skeletor_core.deform.volume import piece_volumes

    from .conftest import bend_target, tube_rig
    from skeletor_core.deform import LaplacianDeformer, drag

    r = tube_rig()
    d = LaplacianDeformer(r.mesh, r.skeleton, r.weights)
    volume = _Volume(r.mesh.vertices, r.mesh.faces)
    assert volume.rest == piece_volumes(r.mesh.vertices, r.mesh.faces)[0]
    for angle in (45.0, 90.0, 135.0):
        x = d.deform(drag(r.skeleton, None, r.tip, bend_target(r, angle)))
        assert volume(x) == piece_volumes(x, r.mesh.faces)[0] != volume.rest
