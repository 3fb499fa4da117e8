"""Mirror mode (issue 16): strokes drawn on one side apply to both, and the rig is symmetric."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from skeletor_core.mirror import mirror_error, mirror_stroke, plan_mirror
from skeletor_core.pipeline import rig
from skeletor_core.symmetry import SymmetryPlane, find_symmetry_plane
from skeletor_core.types import SketchSession
from tests import shapes

ARM_RADIUS = 0.05  # shapes.figure's arms


def _front():
    return shapes.camera_looking_at((0.0, 0.9, 0.0), direction=(0, 0, -1), distance=5.0,
                                    parallel_scale=1.1, window_size=(800, 600))


def _left_side_strokes(camera):
    """What a user draws in mirror mode on shapes.figure: the spine, the head, the left
    (+x) arm and leg."""
    arm_end = np.array([0.2, 1.36, 0.0]) + 0.6 * np.array([np.sin(np.pi / 4),
                                                          -np.cos(np.pi / 4), 0.0])
    lines = [[(0.0, 0.9, 0.0), (0.0, 1.42, 0.0)],          # spine
             [(0.0, 1.48, 0.0), (0.0, 1.74, 0.0)],         # head
             [(0.22, 1.34, 0.0), tuple(arm_end)],          # left arm
             [(0.09, 0.86, 0.0), (0.11, 0.06, 0.0)]]       # left leg
    return tuple(shapes.stroke_along(camera, line, n=30, jitter=0.7, seed=k)
                 for k, line in enumerate(lines))


@pytest.fixture(scope="module")
def figure():
    return shapes.figure()


@pytest.fixture(scope="module")
def mirrored_rig(figure):
    session = SketchSession(strokes=_left_side_strokes(_front()), mirror=True)
    return rig(figure, session)


def test_mirrored_stroke_casts_the_reflected_rays():
    plane = SymmetryPlane(normal=[0.6, 0.0, 0.8], point=[1.0, 2.0, 3.0], confidence=1.0)
    for parallel in (True, False):
        cam = shapes.camera_looking_at((0.3, 0.2, 0.1), direction=(0.2, -0.3, -1.0),
                                       up=(0.1, 1.0, 0.0), parallel=parallel, view_angle=40.0,
                                       window_size=(640, 480))
        stroke = shapes.stroke_along(cam, [(0.0, 0.0, 0.0), (0.4, 0.3, -0.2)], n=12)
        o, d = stroke.camera.rays(stroke.points)
        mirrored = mirror_stroke(stroke, plane)
        mo, md = mirrored.camera.rays(mirrored.points)
        assert np.allclose(md, plane.reflect_vectors(d), atol=1e-9)
        # the same lines: the mirrored origins lie on the reflected rays
        rel = mo - plane.reflect(o)
        assert np.allclose(rel - (rel * md).sum(axis=1, keepdims=True) * md, 0.0, atol=1e-9)
        assert np.allclose(mirror_stroke(mirrored, plane).points, stroke.points)


def test_one_side_drawn_gives_both_limbs(figure, mirrored_rig):
    r = mirrored_rig
    plan = r.mirror.plan
    # spine and head lie on the plane and are not doubled; the arm and the leg are
    assert plan.on_plane == (0, 1)
    assert plan.mirror_of == (-1, -1, -1, -1, 2, 3)
    refs = r.analysis.reference_bones
    assert len(refs) == 6
    plane = r.mirror.plane
    right = [b for b in refs if np.median(plane.signed_distance(b.points) * plan.side) < -0.05]
    assert len(right) == 2  # the right arm and leg, from the mirrored strokes
    sk = r.skeleton
    art = [j for j in range(sk.n_joints) if sk.is_articulation(j)]
    # both hands and both feet are reached
    ends = sk.positions[[j for j in art if sk.kinds[j] == "end"]]
    for x, y in ((0.62, 0.93), (-0.62, 0.93), (0.11, 0.1), (-0.11, 0.1)):
        assert np.min(np.linalg.norm(ends[:, :2] - [x, y], axis=1)) < 0.12
    # joints within a tenth of the limb radius of each other's reflection
    assert mirror_error(plane, sk).max() < 0.1 * ARM_RADIUS
    assert r.mirror.unpaired_joints == 0


def test_segmentation_and_weights_are_mirror_images(figure, mirrored_rig):
    r = mirrored_rig
    mode, plane = r.mirror, r.mirror.plane
    labels = r.segmentation.face_labels
    mirrored_face = cKDTree(figure.face_centroids).query(plane.reflect(figure.face_centroids))[1]
    agree = mode.part_partner[labels] == labels[mirrored_face]
    assert agree.mean() > 0.97
    # a vertex's weights are its mirror vertex's, moved to the mirrored joints
    w = r.weights
    jp = mode.joint_partner
    assert np.all(jp[jp] == np.arange(len(jp)))
    dense = w.dense(r.skeleton.n_joints)
    mirrored_vertex = cKDTree(figure.vertices).query(plane.reflect(figure.vertices))[1]
    swapped = dense[mirrored_vertex][:, jp]
    diff = np.abs(dense - swapped).sum(axis=1)
    # all but the vertices whose nearest mirror vertex lies across a part boundary
    assert np.quantile(diff, 0.9) < 1e-9 and diff.mean() < 0.1


def test_mirror_needs_a_plane_else_strokes_apply_as_drawn():
    mesh = shapes.chiral_chain()
    cam = shapes.camera_looking_at((0.6, 0.5, 0.3), direction=(0, 0, -1), distance=5.0,
                                   parallel_scale=1.0)
    strokes = (shapes.stroke_along(cam, [(0.05, 0.0, 0.0), (0.95, 0.0, 0.0)], n=30),
               shapes.stroke_along(cam, [(1.0, 0.05, 0.0), (1.0, 0.75, 0.0)], n=30))
    plain = rig(mesh, SketchSession(strokes=strokes))
    mirrored = rig(mesh, SketchSession(strokes=strokes, mirror=True))
    assert find_symmetry_plane(mesh) is None
    assert mirrored.mirror.plane is None and "no mirror-symmetry plane" in mirrored.mirror.notes[0]
    assert np.array_equal(plain.skeleton.positions, mirrored.skeleton.positions)
    assert np.array_equal(plain.segmentation.face_labels, mirrored.segmentation.face_labels)
    assert np.array_equal(plain.weights.weights, mirrored.weights.weights)


def test_plan_reuses_projected_bones(figure):
    from skeletor_core.sketch import project_stroke

    strokes = _left_side_strokes(_front())
    bones = [project_stroke(figure, s, stroke_index=i) for i, s in enumerate(strokes)]
    a, b = plan_mirror(figure, strokes), plan_mirror(figure, strokes, bones=bones)
    assert a.mirror_of == b.mirror_of and a.on_plane == b.on_plane


def test_replay_by_the_rigger_gives_the_same_skeleton(tmp_path, figure):
    """skeletor-rig replays a mirrored session file: the report holds the skeleton the app
    builds (both go through pipeline.rig on the mesh as loaded from its file)."""
    from skeletor_core.cli import main
    from skeletor_core.io import load_mesh, read_sketch, save_mesh, write_sketch

    save_mesh(tmp_path / "figure.obj", figure)
    write_sketch(tmp_path / "half.sketch.json",
                 SketchSession(strokes=_left_side_strokes(_front()), mesh="figure.obj",
                               mirror=True))
    assert json.loads((tmp_path / "half.sketch.json").read_text())["mirror"] is True
    report = tmp_path / "r.json"
    assert main([str(tmp_path / "figure.obj"), "--sketch", str(tmp_path / "half.sketch.json"),
                 "--report", str(report)]) == 0
    r = json.loads(report.read_text())
    app = rig(load_mesh(tmp_path / "figure.obj"), read_sketch(tmp_path / "half.sketch.json"))
    pos = np.array([j["position"] for j in r["joints"]])
    assert np.allclose(pos, app.skeleton.positions, atol=1e-5)
    assert [j["kind"] for j in r["joints"]] == list(app.skeleton.kinds)
    assert [j["parent"] for j in r["joints"]] == [
        None if p < 0 else int(p) for p in app.skeleton.parents]
    m = r["mirror"]
    assert m["plane"]["confidence"] > 0.9 and m["on_plane"] == [0, 1]
    assert [s["mirror_of"] for s in m["mirrored"]] == [2, 3]
    assert r["strokes"]["count"] == 4


def test_report_says_when_there_is_no_plane(tmp_path):
    from skeletor_core.cli import main
    from skeletor_core.io import save_mesh, write_sketch

    mesh = shapes.chiral_chain()
    cam = shapes.camera_looking_at((0.6, 0.5, 0.3), direction=(0, 0, -1), distance=5.0,
                                   parallel_scale=1.0)
    save_mesh(tmp_path / "chain.obj", mesh)
    write_sketch(tmp_path / "s.sketch.json", SketchSession(
        strokes=(shapes.stroke_along(cam, [(0.05, 0.0, 0.0), (0.95, 0.0, 0.0)], n=30),),
        mirror=True))
    report = tmp_path / "r.json"
    assert main([str(tmp_path / "chain.obj"), "--sketch", str(tmp_path / "s.sketch.json"),
                 "--report", str(report), "--until", "skeleton"]) == 0
    m = json.loads(report.read_text())["mirror"]
    assert m["plane"] is None and "no mirror-symmetry plane" in m["note"]
    assert m["mirrored"] == []


@pytest.mark.shared_data
def test_shared_half_session_is_symmetric():
    """A shared half session (one side of the wolf drawn) rigs both sides, symmetric."""
    from skeletor_core.io import load_mesh, read_sketch
    from tests.conftest import shared_data

    mesh = load_mesh(shared_data("rigged", "wolf.obj"))
    half = read_sketch(shared_data("rigged", "sketches", "wolf.half.sketch.json"))
    careful = read_sketch(shared_data("rigged", "sketches", "wolf.careful.sketch.json"))
    r = rig(mesh, half, until="skeleton")
    assert r.mirror.plane is not None and len(half.strokes) < 0.7 * len(careful.strokes)
    side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    assert mirror_error(r.mirror.plane, r.skeleton).mean() < 0.005 * side
    # as many limb ends as the careful session gives
    c = rig(mesh, careful, until="skeleton")
    assert abs(r.skeleton.kinds.count("end") - c.skeleton.kinds.count("end")) <= 1
    # without the flag the same strokes give one side only
    one = rig(mesh, dataclasses.replace(half, mirror=False), until="skeleton")
    assert one.skeleton.kinds.count("end") < r.skeleton.kinds.count("end")



def test_session_mirror_mode(figure):
    """The app's session: the toggle is a setting saved with the strokes, the mirror
    images come and go with the strokes they mirror, and a build from the session's
    analysis is the headless rigger's."""
    from skeletor_core.session import Session

    s = Session(figure)
    seen = []
    s.events.strokes_changed.connect(lambda *_: seen.append("strokes"))
    strokes = _left_side_strokes(_front())
    s.add_stroke(strokes[2])                     # the left arm, mirror off
    assert len(s.analysis.sketched_bones) == 1 and s.mirror_strokes() == []
    seen.clear()
    s.set_mirror(True)
    assert seen == ["strokes"] and s.mirror and s.modified
    assert [m for m, _ in s.mirror_strokes()] == [0]
    assert [b.stroke for b in s.analysis.sketched_bones] == [0, 1]
    s.add_stroke(strokes[0])                     # the spine: on the plane
    assert [m for m, _ in s.mirror_strokes()] == [0] and s.mirror_plan.on_plane == (1,)
    s.add_stroke(strokes[3])                     # the left leg
    assert [m for m, _ in s.mirror_strokes()] == [0, 2]
    assert len(s.analysis.hit) == 5
    s.undo()                                     # the leg and its mirror image go together
    assert s.n_strokes == 2 and [m for m, _ in s.mirror_strokes()] == [0]
    assert len(s.analysis.sketched_bones) == 3
    sketch = s.sketch_session()
    assert sketch.mirror and len(sketch.strokes) == 2
    app = rig(figure, sketch, analysis=s.analysis, until="skeleton")
    headless = rig(figure, sketch, until="skeleton")
    assert np.array_equal(app.skeleton.positions, headless.skeleton.positions)
    s.mark_saved()
    assert not s.modified
    s.set_mirror(False)
    assert s.modified and len(s.analysis.sketched_bones) == 2
    with pytest.raises(TypeError, match="mirror"):
        s.set_mirror("yes")
    assert Session(figure, strokes=strokes, mirror=True).modified is False


def test_joint_edits_are_mirrored(figure, mirrored_rig):
    """A tap on the left arm puts a joint on both arms; a move of the joint on the plane
    between the spine and the head is done once and keeps it on the plane; the rig stays
    symmetric and the report lists the mirrored tap."""
    from skeletor_core.io.report import build_report
    from skeletor_core.types import Stroke

    cam = _front()
    elbow = np.array([0.2, 1.36, 0.0]) + 0.3 * np.array([np.sin(np.pi / 4),
                                                        -np.cos(np.pi / 4), 0.0])
    tap = Stroke(cam, cam.project(elbow[None])[0], kind="joint")
    sk0 = mirrored_rig.skeleton
    plane = mirrored_rig.mirror.plane
    neck = [j for j in range(sk0.n_joints) if sk0.is_articulation(j)
            and abs(plane.signed_distance(sk0.positions[j])[0]) < 1e-6
            and 1.4 < sk0.positions[j, 1] < 1.5]
    assert neck
    at = sk0.positions[neck[0]]
    press = cam.project(at[None])[0][0]
    move = Stroke(cam, [press, press + [12.0, -15.0]], kind="move")  # up and to one side
    session = SketchSession(strokes=_left_side_strokes(cam) + (tap, move), mirror=True)
    r = rig(figure, session)
    sk = r.skeleton
    def elbows(skeleton):
        return [j for j in range(skeleton.n_joints) if skeleton.kinds[j] == "joint"
                and abs(abs(skeleton.positions[j, 0]) - 0.41) < 0.05
                and abs(skeleton.positions[j, 1] - 1.15) < 0.05]

    assert elbows(sk0) == []
    taps = elbows(sk)
    assert len(taps) == 2 and np.sign(sk.positions[taps, 0]).sum() == 0  # both elbows
    assert np.allclose(plane.reflect(sk.positions[taps[0]]), sk.positions[taps[1]], atol=1e-9)
    assert [e.kind for e in r.edits] == ["joint", "move"] and all(e.applied for e in r.edits)
    moved = sk.positions[r.edits[1].joint]
    assert moved[1] > at[1] + 0.02                          # it went up
    assert abs(plane.signed_distance(moved)[0]) < 1e-9      # and stayed on the plane
    assert mirror_error(plane, sk).max() < 1e-6
    m = build_report(r)["mirror"]
    assert [(e["kind"], e["applied"], e["mirror_of"]) for e in m["edits"]] == [("joint", True, 4)]
    # the skin follows the edited, symmetric skeleton
    assert r.weights.joints.max() < sk.n_joints
    jp = r.mirror.joint_partner
    assert len(jp) == sk.n_joints and np.all(jp[jp[jp >= 0]] == np.flatnonzero(jp >= 0))


def test_edit_from_a_base_rig_is_the_full_build(figure, mirrored_rig):
    """The app applies an edit on the rig of the same bone strokes (rig(..., base=)): in
    mirror mode the edit gets its mirror image there too, as a full build gives it."""
    from skeletor_core.types import Stroke

    cam = _front()
    elbow = np.array([0.2, 1.36, 0.0]) + 0.3 * np.array([np.sin(np.pi / 4),
                                                        -np.cos(np.pi / 4), 0.0])
    tap = Stroke(cam, cam.project(elbow[None])[0], kind="joint")
    session = SketchSession(strokes=mirrored_rig.session.strokes + (tap,), mirror=True)
    quick = rig(figure, session, base=mirrored_rig)
    full = rig(figure, session)
    assert np.allclose(quick.skeleton.positions, full.skeleton.positions)
    assert quick.skeleton.kinds == full.skeleton.kinds
    assert [e.to_dict() for e in quick.mirror.edit_outcomes] == [
        e.to_dict() for e in full.mirror.edit_outcomes]
    assert quick.report()["reference_bones"] == full.report()["reference_bones"]
    # the base keeps its own mirror state
    assert mirrored_rig.mirror.edit_outcomes == ()
    assert len(mirrored_rig.mirror.joint_partner) == mirrored_rig.skeleton.n_joints


def test_a_tap_replaces_the_guessed_elbows_of_both_arms_in_replay_and_app():
    # arms 7.7 radii long: the mesh's proportions put an elbow halfway along each.  One tap
    # on the drawn arm says where its joint is, and its mirror image where the other's
    # is: one joint per arm, the same in a replay and in the app (edits after the build)
    from skeletor_core.types import Stroke

    cam = shapes.camera_looking_at((0.0, 0.9, 0.0), direction=(0, 0, -1), distance=5.0,
                                   parallel_scale=1.1, window_size=(800, 600))
    down = np.array([np.sin(np.pi / 4), -np.cos(np.pi / 4), 0.0])
    caps = [((0.0, 0.95, 0.0), (0.0, 1.35, 0.0), 0.15), ((0.0, 1.58, 0.0), (0.0, 1.66, 0.0), 0.11),
            ((0.0, 1.60, 0.09), (0.0, 1.60, 0.14), 0.025)]
    for s in (-1.0, 1.0):
        shoulder = np.array([0.2 * s, 1.36, 0.0])
        hip, ankle = np.array([0.09 * s, 0.9, 0.0]), np.array([0.11 * s, 0.08, 0.0])
        caps += [(shoulder, shoulder + 0.62 * down * [s, 1, 1], 0.075), (hip, ankle, 0.07),
                 (ankle, ankle + np.array([0.0, -0.02, 0.16]), 0.045)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.02),
                                   [[-1.0, -0.1, -0.3], [1.0, 1.9, 0.35]], 0.03)
    lines = [[(0.0, 0.9, 0.0), (0.0, 1.42, 0.0)], [(0.0, 1.48, 0.0), (0.0, 1.74, 0.0)],
             [(0.22, 1.34, 0.0), tuple(np.array([0.2, 1.36, 0]) + 0.6 * down)],
             [(0.09, 0.86, 0.0), (0.11, 0.06, 0.0)]]
    strokes = tuple(shapes.stroke_along(cam, line, n=30, jitter=0.7, seed=k)
                    for k, line in enumerate(lines))
    tap = Stroke(cam, cam.project((np.array([0.2, 1.36, 0.0]) + 0.2 * down)[None])[0],
                 kind="joint")

    def arm(sk, s):
        return sorted(round(float(np.linalg.norm(sk.positions[j] - [0.2 * s, 1.36, 0]) / 0.62), 2)
                      for j in range(sk.n_joints) if sk.kinds[j] == "joint"
                      and s * sk.positions[j, 0] > 0.2 and sk.positions[j, 1] > 0.8)

    built = rig(mesh, SketchSession(strokes=strokes, mirror=True), until="skeleton")
    assert len(arm(built.skeleton, 1)) == 1 and abs(arm(built.skeleton, 1)[0] - 0.5) < 0.05
    session = SketchSession(strokes=strokes + (tap,), mirror=True)
    replay = rig(mesh, session, until="skeleton")
    app = rig(mesh, session, until="skeleton", base=built)
    for r in (replay, app):
        assert [len(arm(r.skeleton, s)) for s in (1, -1)] == [1, 1]
        assert abs(arm(r.skeleton, 1)[0] - 0.32) < 0.03
        assert abs(arm(r.skeleton, -1)[0] - 0.32) < 0.03
    assert np.allclose(replay.skeleton.positions, app.skeleton.positions)
