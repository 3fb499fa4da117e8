"""Mirror mode in the window (issue 16): M turns it on, one arm drawn shows both, undo
removes both, and the saved session replays headless to the app's skeleton."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest

from skeletor_studio import colors
from tests.app.conftest import (
    MANNEQUIN,
    MANNEQUIN_BONES,
    colour_near,
    draw_stroke,
    limb_pixels,
    settle,
    to_widget,
)
from tests.conftest import ROOT

pytestmark = pytest.mark.gui


def _press_m(studio, qtbot):
    studio.viewport.widget.setFocus()
    QTest.keyClick(studio.viewport.widget, Qt.Key_M)
    settle(qtbot)


def test_mirror_one_arm_shows_both_and_undo_removes_both(studio, qtbot):
    c, vp = studio.controller, studio.viewport
    c.set_auto_update(False)   # this test is about sketching
    assert not c.mirror and not studio.act_mirror.isChecked()
    _press_m(studio, qtbot)
    assert c.mirror and studio.act_mirror.isChecked()
    assert "Mirror on" in studio.status_text()

    # stroke the left upper arm; while the mouse is down its mirror image is drawn live
    a, b = MANNEQUIN_BONES["upper_arm_l"]
    ra, rb = MANNEQUIN_BONES["upper_arm_r"]
    pixels = limb_pixels(studio, a, b)
    pts = [QPoint(round(x), round(y)) for x, y in to_widget(studio, pixels)]
    QTest.mouseMove(vp.widget, pts[0])
    QTest.mousePress(vp.widget, Qt.LeftButton, Qt.NoModifier, pts[0])
    for p in pts[1:]:
        QTest.mouseMove(vp.widget, p)
    settle(qtbot, 10)
    live = vp.live_mirror()
    assert len(live) == 1
    target = limb_pixels(studio, ra, rb)
    # the live mirror image runs along the right arm on screen
    d = np.linalg.norm(live[0][:, None] - target[None], axis=2).min(axis=1)
    assert np.median(d) < 12.0
    QTest.mouseRelease(vp.widget, Qt.LeftButton, Qt.NoModifier, pts[-1])
    settle(qtbot)

    s = c.session
    assert s.n_strokes == 1 and len(c.mirror_strokes()) == 1
    sketched = s.analysis.sketched_bones
    assert len(sketched) == 2 and vp.sketched.data.n_cells == 2
    right = next(bone for bone in sketched if bone.stroke == 1)
    assert np.linalg.norm(right.points - 0.5 * (ra + rb), axis=1).min() < 0.05
    assert "mirror image" in studio.status_text()
    # both arms' sketched bones are on screen, each in its cluster's colour
    img = vp.screenshot()
    cam = vp.camera()
    pal = colors.part_palette(len(s.reference_bones))
    cluster = s.cluster_of()
    for bone in sketched:
        px, _ = cam.project(bone.points[len(bone.points) // 2][None])
        assert colour_near(img, px[0], pal[cluster[(bone.stroke, bone.piece)]])
    assert "mirror image" in studio.stroke_panel.list.item(0).text()

    # one undo removes both halves of the gesture
    QTest.keyClick(vp.widget, Qt.Key_Z, Qt.ControlModifier)
    settle(qtbot)
    assert c.session.n_strokes == 0 and not c.mirror_strokes()
    assert vp.sketched.data.n_cells == 0
    img = vp.screenshot()
    px, _ = cam.project(right.points[len(right.points) // 2][None])
    assert not colour_near(img, px[0], pal[cluster[(right.stroke, right.piece)]])
    assert c.mirror  # undo takes back strokes, not the setting

    # M again: off, strokes apply as drawn
    _press_m(studio, qtbot)
    assert not c.mirror and "Mirror off" in studio.status_text()
    draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
    assert len(c.session.analysis.sketched_bones) == 1


def test_mirrored_session_saved_by_the_app_replays_with_skeletor_rig(make_studio, qtbot,
                                                                    tmp_path):
    """One side drawn in mirror mode, built, saved, replayed headless: the same skeleton,
    and a symmetric one."""
    from skeletor_core.mirror import mirror_error

    w = make_studio()
    c = w.controller
    c.set_auto_update(False)
    _press_m(w, qtbot)
    for name in ("spine", "head", "upper_arm_l", "forearm_l", "thigh_l", "shin_l"):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, w, limb_pixels(w, a, b))
    assert c.session.mirror_plan.on_plane == (0, 1)   # the spine and head are not doubled
    c.build()
    assert c.wait_for_build(120000)
    settle(qtbot)
    sk = c.session.rig.skeleton
    assert mirror_error(c.mirror_plane, sk).max() < 1e-6
    assert sk.kinds.count("end") >= 5   # head, both hands, both feet
    path = tmp_path / "half.sketch.json"
    assert w.save_sketch(str(path))
    assert json.loads(path.read_text())["mirror"] is True
    report = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli", str(MANNEQUIN),
                           "--sketch", str(path), "--report", str(report)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(report.read_text())
    joints = r["joints"]
    assert len(joints) == sk.n_joints
    np.testing.assert_allclose([j["position"] for j in joints], sk.positions, atol=2e-6)
    assert [j["parent"] if j["parent"] is not None else -1 for j in joints] == sk.parents.tolist()
    assert r["mirror"]["plane"] is not None and r["strokes"]["count"] == 6


def test_a_tap_in_mirror_mode_puts_a_joint_on_both_arms(make_studio, qtbot):
    from skeletor_core.mirror import mirror_error

    w = make_studio()
    c, vp = w.controller, w.viewport
    c.set_auto_update(False)
    _press_m(w, qtbot)
    for name in ("spine", "head", "upper_arm_l", "forearm_l", "thigh_l", "shin_l"):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, w, limb_pixels(w, a, b))
    c.build()
    assert c.wait_for_build(120000)
    settle(qtbot)
    plane = c.mirror_plane

    a, b = MANNEQUIN_BONES["forearm_l"]
    mid = 0.5 * (a + b)

    def taps():
        """Tapped joints at the middle of either forearm."""
        sk = c.rig.skeleton
        return [j for j in range(sk.n_joints) if sk.kinds[j] == "joint"
                and min(np.linalg.norm(sk.positions[j] - mid),
                        np.linalg.norm(sk.positions[j] - plane.reflect(mid)[0])) < 0.06]

    assert taps() == []
    px = vp.camera().project(mid[None])[0][0]
    QTest.mouseClick(vp.widget, Qt.LeftButton, Qt.NoModifier,
                     QPoint(*np.round(to_widget(w, px)).astype(int)))
    settle(qtbot)
    assert c.session.rig_is_current and not c.is_building
    sk = c.rig.skeleton
    both = taps()
    assert len(both) == 2
    assert np.allclose(plane.reflect(sk.positions[both[0]]), sk.positions[both[1]], atol=1e-9)
    assert mirror_error(plane, sk).max() < 1e-6
    # the other forearm's joint is on screen too
    img = vp.screenshot()
    for j in both:
        at = vp.camera().project(sk.positions[j][None])[0][0]
        assert colour_near(img, at, colors.JOINT_COLOURS["joint"], radius=3)
    QTest.keyClick(vp.widget, Qt.Key_Z, Qt.ControlModifier)   # one undo: both go
    settle(qtbot)
    assert taps() == []
