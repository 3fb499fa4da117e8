"""Build, Pose, replay and export with the real window and real mouse events."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest

from skeletor_studio import colors
from skeletor_studio.viewport import Mode
from skeletor_studio.window import bone_screen_point
from tests.app.conftest import (
    MANNEQUIN,
    MANNEQUIN_BONES,
    MANNEQUIN_SESSION,
    chroma_distance,
    colour_near,
    forearm_tip,
    settle,
    to_widget,
)
from tests.conftest import ROOT

pytestmark = pytest.mark.gui


def part_colours_seen(img, count: int, min_pixels: int = 150) -> int:
    """How many of the first ``count`` part colours cover at least ``min_pixels`` pixels."""
    pal = colors.part_palette(count)
    px = img.reshape(-1, 3)
    dist = np.stack([chroma_distance(px, c) for c in pal])     # (count, N)
    nearest = dist.argmin(axis=0)
    close = dist.min(axis=0) < 0.06
    return int(sum(np.count_nonzero(close & (nearest == k)) >= min_pixels
                   for k in range(count)))


def test_build_runs_in_a_worker_and_shows_parts_bones_and_joints(make_studio, qtbot):
    w = make_studio()
    c = w.controller
    c.set_auto_update(False)
    from skeletor_core.io import read_sketch

    c.session.replace_strokes(read_sketch(MANNEQUIN_SESSION).strokes, "Load")
    ticks = []
    from PySide6.QtCore import QTimer

    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(1))
    timer.start(20)
    progress = []
    c.progress.connect(lambda stage, f: progress.append(stage))
    w.act_build.trigger()
    assert c.is_building and w.progress_bar.isVisible()
    assert c.wait_for_build(120000)
    timer.stop()
    settle(qtbot)
    # the window kept handling events while the rig was built
    assert len(ticks) >= 5
    assert {"sketch", "segmentation", "skeleton", "skinning"} <= set(progress)
    assert not w.progress_bar.isVisible()
    rig = c.session.rig
    seg, sk = rig.segmentation, rig.skeleton
    vp = w.viewport
    assert seg.count == len(c.session.reference_bones)
    assert vp.bones.data.n_cells == int((sk.parents >= 0).sum())
    assert vp.joints.data.n_points + vp.nodes.data.n_points == sk.n_joints
    assert "parts" in w.status_text() or "Rig built" in w.status_text()

    # joints coloured by kind, over the mesh
    img = vp.screenshot()
    cam = vp.camera()
    px, _ = cam.project(sk.positions)
    for kind in ("junction", "boundary", "end"):
        idx = [j for j in range(sk.n_joints) if sk.kinds[j] == kind]
        if idx:
            assert sum(colour_near(img, px[j], colors.JOINT_COLOURS[kind], radius=3)
                       for j in idx) >= 0.6 * len(idx), kind

    # a picture of the parts alone shows at least as many distinct colours as parts
    for name in ("bones", "joints", "sketched_bones", "reference_bones", "strokes"):
        w.display_panel.boxes[name].setChecked(False)
    settle(qtbot)
    img = vp.screenshot()
    assert part_colours_seen(img, seg.count) >= seg.count
    # the parts toggle brings back the plain mesh colour
    w.display_panel.boxes["parts"].setChecked(False)
    assert part_colours_seen(vp.screenshot(), seg.count) == 0


def test_pose_drag_moves_that_limb_only_and_reset_restores(built, qtbot):
    w = built
    c = w.controller
    vp = w.viewport
    rest = np.array(c.session.mesh.vertices)
    w.set_mode(Mode.POSE)
    tip = forearm_tip(w)
    sk = c.session.rig.skeleton
    grab = bone_screen_point(w, tip, 0.7)
    widget = vp.widget
    g = QPoint(*np.round(to_widget(w, grab)).astype(int))
    # hovering highlights the bone
    QTest.mouseMove(widget, g)
    settle(qtbot)
    tool = vp.pose_handler
    assert tool.hover_tip == tip
    hover = colors.to_uint8(colors.BONE_HOVER_COLOUR)
    rgb = vp.bones.data.cell_data["rgb"]
    child = np.flatnonzero(sk.parents >= 0)
    assert np.all(rgb[np.flatnonzero(child == tip)[0]] == hover)
    # drag the hand upward by 120 pixels
    QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, g)
    for k in range(1, 9):
        QTest.mouseMove(widget, QPoint(g.x(), g.y() - 15 * k))
        settle(qtbot, 1)
    QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, QPoint(g.x(), g.y() - 120))
    settle(qtbot)
    assert c.session.is_posed and c.session.undo_label.startswith("Pose")
    shown = vp.mesh_vertices()
    moved = np.linalg.norm(shown - rest, axis=1)
    wrist, elbow = MANNEQUIN_BONES["forearm_l"][1], MANNEQUIN_BONES["forearm_l"][0]
    hand = np.linalg.norm(rest - wrist, axis=1) < 0.05
    assert hand.sum() > 20 and np.median(moved[hand]) > 0.05
    # the rest of the body (farther than 0.15 from the left arm) does not move
    sh = MANNEQUIN_BONES["upper_arm_l"][0]
    t = np.clip((rest - sh) @ (wrist - sh) / np.sum((wrist - sh) ** 2), 0.0, 1.0)
    to_arm = np.linalg.norm(rest - (sh + t[:, None] * (wrist - sh)), axis=1)
    others = to_arm > 0.15
    assert others.sum() > 0.7 * len(rest)
    assert np.abs(moved[others]).max() < 1e-6
    # the posed joint moved toward the mouse: up on screen
    cam = vp.camera()
    before, _ = cam.project(sk.positions[[tip]])
    after, _ = cam.project(c.posed_joints()[[tip]])
    assert after[0, 1] < before[0, 1] - 30
    assert elbow is not None
    # reset pose restores the rest mesh exactly
    w.act_reset_pose.trigger()
    settle(qtbot)
    np.testing.assert_array_equal(vp.mesh_vertices(), rest)
    # and undo brings the pose back
    w.act_undo.trigger()
    settle(qtbot)
    assert c.session.is_posed
    assert np.abs(vp.mesh_vertices() - shown).max() < 1e-9


def test_laplacian_toggle_changes_the_deformation_near_the_joint(built, qtbot):
    w = built
    c = w.controller
    tip = forearm_tip(w)
    sk = c.session.rig.skeleton
    root = sk.bone_root(tip)
    c.begin_drag(tip)
    target = sk.positions[root] + (sk.positions[tip] - sk.positions[root]) @ np.eye(3)[[1, 0, 2]]
    c.drag_to(target)
    c.end_drag()
    w.set_mode(Mode.POSE)
    with_lap = w.viewport.mesh_vertices()
    w.act_laplacian.trigger()            # off: plain LBS
    settle(qtbot)
    lbs = w.viewport.mesh_vertices()
    assert c.deformation == "lbs"
    diff = np.linalg.norm(with_lap - lbs, axis=1)
    assert diff.max() > 1e-4             # the correction does something...
    assert np.count_nonzero(diff > 1e-9) < 0.2 * len(diff)   # ...near the joint only


def test_session_saved_by_the_app_replays_with_skeletor_rig(make_studio, qtbot, tmp_path):
    """Strokes drawn in the app, saved, replayed headless: the same skeleton."""
    from tests.app.conftest import draw_stroke, limb_pixels

    w = make_studio()
    c = w.controller
    c.set_auto_update(False)
    for name in ("spine", "head", "upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r",
                 "thigh_l", "shin_l", "thigh_r", "shin_r"):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, w, limb_pixels(w, a, b))
    c.build()
    assert c.wait_for_build(120000)
    settle(qtbot)
    sk = c.session.rig.skeleton
    path = tmp_path / "drawn.sketch.json"
    assert w.save_sketch(str(path))
    report = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli", str(MANNEQUIN), "--sketch",
                           str(path), "--report", str(report)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    joints = json.loads(report.read_text())["joints"]
    assert len(joints) == sk.n_joints
    np.testing.assert_allclose([j["position"] for j in joints], sk.positions, atol=2e-6)
    assert [j["parent"] if j["parent"] is not None else -1 for j in joints] == sk.parents.tolist()
    assert [j["kind"] for j in joints] == list(sk.kinds)


def _validator():
    from tests.gltf_validator import problems, require_validator, validate

    require_validator()
    return problems, validate


def test_export_glb_passes_the_validator(built, qtbot, tmp_path):
    problems, validate = _validator()
    w = built
    plain = tmp_path / "rig.glb"
    assert w.export_glb(str(plain))
    assert plain.stat().st_size > 1000
    for summary in validate(plain):
        assert problems(summary) == [], summary
    # the rigged file opens again, with its skeleton: the articulation joints, by name
    built_sk = w.controller.session.rig.skeleton
    art = [j for j in range(built_sk.n_joints) if built_sk.kinds[j] != "node"]
    assert w.open_rigged(str(plain))
    settle(qtbot)
    sk = w.controller.session.rig.skeleton
    assert sk.names == tuple(built_sk.names[j] for j in art)
    assert sk.kinds == tuple(built_sk.kinds[j] for j in art)
    np.testing.assert_allclose(sk.positions, built_sk.positions[art], atol=1e-5)
    assert "rig.glb" in w.windowTitle()
    assert w.viewport.bones.data.n_cells == int((sk.parents >= 0).sum())


def test_a_rigged_glb_opened_again_shows_its_parts(built, make_studio, qtbot, tmp_path):
    """``skeletor-studio rig.glb``: the mesh comes back coloured by part, like the fresh rig."""
    layers = ("bones", "joints", "sketched_bones", "reference_bones", "strokes")
    w = built
    seg = w.controller.session.rig.segmentation
    for name in layers:
        w.display_panel.boxes[name].setChecked(False)
    settle(qtbot)
    fresh_seen = part_colours_seen(w.viewport.screenshot(), seg.count)
    path = tmp_path / "rig.glb"
    assert w.export_glb(str(path))
    assert w.close()
    w2 = make_studio(mesh=str(path))
    settle(qtbot)
    s = w2.controller.session
    assert s.imported and s.rig is not None
    seg2 = s.rig.segmentation
    assert seg2 is not None and seg2.count == seg.count
    # each face's dominant joint's part is the part the face was built in, but at a
    # few faces along the part boundaries, where the skin weights blend
    assert np.mean(seg2.face_labels == seg.face_labels) > 0.95
    for name in layers:
        w2.display_panel.boxes[name].setChecked(False)
    settle(qtbot)
    seen = part_colours_seen(w2.viewport.screenshot(), seg2.count)
    assert seen > 1 and seen >= fresh_seen - 1, (seen, fresh_seen)
    # the colours are the Parts layer's: without it the mesh is plain
    w2.display_panel.boxes["parts"].setChecked(False)
    assert part_colours_seen(w2.viewport.screenshot(), seg2.count) == 0
    # File > Open rigged glTF gives the same parts
    w2.display_panel.boxes["parts"].setChecked(True)
    assert w2.open_rigged(str(path))
    settle(qtbot)
    np.testing.assert_array_equal(w2.controller.session.rig.segmentation.face_labels,
                                  seg2.face_labels)
    assert part_colours_seen(w2.viewport.screenshot(), seg2.count) >= seen - 1 > 0


def test_a_pose_drag_that_pauses_is_shown_settled_until_the_next_move(built, qtbot):
    # the moving frames are the deformer's drag_frame; a pause of SETTLE_MS shows the
    # pose as the guarded deform(pose), with the contact step, until the mouse moves
    w = built
    c = w.controller
    vp = w.viewport
    w.set_mode(Mode.POSE)
    tip = forearm_tip(w)
    widget = vp.widget
    g = QPoint(*np.round(to_widget(w, bone_screen_point(w, tip, 0.7))).astype(int))
    QTest.mouseMove(widget, g)
    settle(qtbot)
    QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, g)
    s = c.session
    d = s.deformer()
    for k in range(1, 4):
        QTest.mouseMove(widget, QPoint(g.x() + 20 * k, g.y() - 25 * k))
        settle(qtbot, 1)
        if not s._settled():
            np.testing.assert_array_equal(vp.mesh_vertices(), d.drag_frame(s.pose))
    qtbot.waitUntil(s._settled, timeout=5000)
    settle(qtbot)
    np.testing.assert_array_equal(vp.mesh_vertices(), d.deform(s.pose))
    QTest.mouseMove(widget, QPoint(g.x() + 70, g.y() - 80))
    qtbot.waitUntil(lambda: not s._settled(), timeout=5000)
    QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, QPoint(g.x() + 70, g.y() - 80))
    settle(qtbot)
    assert s.dragging is None
    np.testing.assert_array_equal(vp.mesh_vertices(), d.deform(s.pose))


def test_export_posed_and_animated_glb_and_pose_it_again(built, qtbot, tmp_path):
    problems, validate = _validator()
    w = built
    c = w.controller
    tip = forearm_tip(w)
    sk = c.session.rig.skeleton
    c.begin_drag(tip)
    c.drag_to(sk.positions[tip] + [0.0, 0.2, 0.0])
    c.end_drag()
    posed_tip = c.posed_joints()[tip]
    baked = tmp_path / "rig-posed.glb"
    assert w.export_glb(str(baked))
    assert "current pose" in w.status_text()
    animated = tmp_path / "rig-anim.glb"
    assert w.export_glb(str(animated), animate=True)
    for summary in validate(baked, animated):
        assert problems(summary) == [], summary
    # the rigged file opens again to be posed, in the pose its animation ends in
    assert w.open_rigged(str(animated))
    settle(qtbot)
    s = w.controller.session
    assert s.rig is not None and sk.names[tip] in s.rig.skeleton.names
    assert s.is_posed
    again = s.rig.skeleton.names.index(sk.names[tip])
    np.testing.assert_allclose(w.controller.posed_joints()[again], posed_tip, atol=1e-4)
    w.set_mode(Mode.POSE)
    assert w.controller.begin_drag(again)
    w.controller.drag_to(sk.positions[tip] + [0.0, -0.2, 0.0])
    w.controller.end_drag()
    settle(qtbot)
    assert np.abs(w.viewport.mesh_vertices() - s.mesh.vertices).max() > 0.01


def test_the_rig_follows_each_stroke_when_asked(make_studio, qtbot):
    from tests.app.conftest import draw_stroke, limb_pixels

    w = make_studio()
    c = w.controller
    assert c.auto_update and w.auto_box.isChecked()
    for name in ("spine", "thigh_l", "thigh_r"):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, w, limb_pixels(w, a, b))
    # builds asked for while one runs are merged: the last one is for all three strokes
    assert c.is_building or c.session.rig_is_current
    assert c.wait_for_build(120000)
    settle(qtbot)
    assert c.session.rig_is_current
    assert c.session.rig.segmentation.count == 3
    assert w.viewport.bones.data.n_cells > 0


def test_reset_bone_on_the_highlighted_bone(built, qtbot):
    w = built
    c = w.controller
    tip = forearm_tip(w)
    sk = c.session.rig.skeleton
    c.begin_drag(tip)
    c.drag_to(sk.positions[tip] + [0.0, 0.25, 0.0])
    c.end_drag()
    w.set_mode(Mode.POSE)
    settle(qtbot)
    QTest.mouseMove(w.viewport.widget,
                    QPoint(*np.round(to_widget(w, bone_screen_point(w, tip, 0.6))).astype(int)))
    settle(qtbot)
    assert w.viewport.pose_handler.hover_tip == tip
    w.act_reset_bone.trigger()
    settle(qtbot)
    assert not c.session.is_posed
    np.testing.assert_allclose(w.viewport.mesh_vertices(), c.session.mesh.vertices, atol=1e-9)
    assert c.session.undo_label.startswith("Reset")


def test_drop_a_sketch_session_opens_it_with_its_mesh(studio, qtbot):
    from PySide6.QtCore import QMimeData, QPointF, QUrl
    from PySide6.QtGui import QDropEvent

    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(MANNEQUIN_SESSION))])
    ev = QDropEvent(QPointF(20, 20), Qt.CopyAction, mime, Qt.LeftButton, Qt.NoModifier)
    studio.dropEvent(ev)
    qtbot.waitUntil(lambda: studio.controller.session.n_strokes == 10, timeout=5000)
    assert studio.controller.session_path == str(MANNEQUIN_SESSION)
    assert studio.controller.wait_for_build(120000)
