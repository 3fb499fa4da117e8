"""Sketch mode with real mouse events: strokes, sketched and reference bones, undo."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtTest import QTest

from skeletor_studio import colors
from tests.app.conftest import MANNEQUIN_BONES, colour_near, draw_stroke, limb_pixels, settle

pytestmark = pytest.mark.gui

LIMBS = ("upper_arm_l", "thigh_r", "spine")


def test_three_strokes_then_a_duplicate_from_a_turned_camera(studio, qtbot):
    c = studio.controller
    c.set_auto_update(False)   # this test is about sketching; building is tested elsewhere
    vp = studio.viewport
    for k, name in enumerate(LIMBS):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
        # the stroke's sketched bone is there at once, inside the limb
        assert c.session.n_strokes == k + 1
        bones = c.session.stroke_bones(k)
        assert len(bones) == 1
        mid = 0.5 * (a + b)
        assert np.linalg.norm(bones[0].points - mid, axis=1).min() < 0.05
        assert vp.sketched.data.n_cells == k + 1
    s = c.session
    assert len(s.sketched_bones) == 3 and len(s.reference_bones) == 3
    # drawn in 3D over the mesh, each in its cluster's colour
    img = vp.screenshot()
    cam = vp.camera()
    pal = colors.part_palette(3)
    cluster = s.cluster_of()
    for b in s.sketched_bones:
        px, _ = cam.project(b.points[len(b.points) // 2][None])
        assert colour_near(img, px[0], pal[cluster[(b.stroke, b.piece)]])
    assert studio.stroke_panel.list.count() == 3

    # the first limb again, from a camera turned 40 degrees: it merges, 3 reference bones
    vp.turn(azimuth_deg=40.0)
    a, b = MANNEQUIN_BONES[LIMBS[0]]
    draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
    s = c.session
    assert s.n_strokes == 4 and len(s.sketched_bones) == 4
    assert s.strokes[3].camera.to_dict() != s.strokes[0].camera.to_dict()
    assert len(s.reference_bones) == 3
    cluster = s.cluster_of()
    assert cluster[(3, 0)] == cluster[(0, 0)]
    assert studio.isWindowModified()

    # undo (Ctrl+Z) removes the last stroke, redo (Ctrl+Shift+Z) brings it back
    vp.widget.setFocus()
    QTest.keyClick(vp.widget, Qt.Key_Z, Qt.ControlModifier)
    settle(qtbot)
    assert c.session.n_strokes == 3 and len(c.session.reference_bones) == 3
    assert vp.sketched.data.n_cells == 3
    QTest.keyClick(vp.widget, Qt.Key_Z, Qt.ControlModifier | Qt.ShiftModifier)
    settle(qtbot)
    assert c.session.n_strokes == 4


def test_recorded_stroke_replays_to_the_same_bone(studio, qtbot):
    """The camera and points saved with a stroke give back the bone the app showed."""
    from skeletor_core.sketch import project_stroke

    c = studio.controller
    c.set_auto_update(False)
    vp = studio.viewport
    vp.turn(azimuth_deg=-25.0, elevation_deg=10.0)
    a, b = MANNEQUIN_BONES["shin_l"]
    size = tuple(vp.render_window.GetSize())
    draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
    assert tuple(vp.render_window.GetSize()) == size  # the panels did not resize the view
    stroke = c.session.strokes[0]
    assert stroke.camera.window_size == size
    again = project_stroke(c.session.mesh, stroke)
    shown = c.session.stroke_bones(0)
    assert len(again) == len(shown) == 1
    np.testing.assert_allclose(again[0].points, shown[0].points)
    # and it runs along the shin it was drawn over
    d = shown[0].points[-1] - shown[0].points[0]
    cos = abs(d @ (b - a)) / np.linalg.norm(d) / np.linalg.norm(b - a)
    assert cos > 0.95


def test_a_stroke_that_misses_says_so(studio, qtbot):
    c = studio.controller
    w, h = studio.viewport.render_window.GetSize()
    pts = np.column_stack([np.linspace(0.02 * w, 0.15 * w, 20), np.full(20, 0.05 * h)])
    draw_stroke(qtbot, studio, pts)
    assert c.session.n_strokes == 1 and c.session.hit == (False,)
    assert "missed" in studio.status_text()
    assert "missed" in studio.stroke_panel.list.item(0).text()
    assert not c.is_building


def test_stroke_list_select_delete_clear(studio, qtbot):
    c = studio.controller
    c.set_auto_update(False)
    for name in ("thigh_l", "thigh_r"):
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
    panel = studio.stroke_panel
    first_x = c.session.strokes[0].points[0, 0]
    panel.list.item(1).setSelected(True)
    settle(qtbot)
    assert studio._selected_strokes == [1]
    # the selected stroke's bone is drawn highlighted
    rgb = studio.viewport.sketched.data.cell_data["rgb"]
    np.testing.assert_array_equal(rgb[1], colors.to_uint8(colors.STROKE_SELECTED_COLOUR))
    studio.viewport.widget.setFocus()
    QTest.keyClick(studio.viewport.widget, Qt.Key_Delete)   # Del deletes the selection
    settle(qtbot)
    assert c.session.n_strokes == 1
    assert c.session.strokes[0].points[0, 0] == pytest.approx(first_x)
    panel.list.item(0).setSelected(True)
    panel.delete_button.click()
    settle(qtbot)
    assert c.session.n_strokes == 0
    studio.act_undo.trigger()
    assert c.session.n_strokes == 1
    panel.clear_button.click()
    settle(qtbot)
    assert c.session.n_strokes == 0 and panel.empty.isVisible()
    studio.act_undo.trigger()
    assert c.session.n_strokes == 1


def test_build_with_only_missed_strokes_says_why(studio, qtbot):
    c = studio.controller
    w, h = studio.viewport.render_window.GetSize()
    pts = np.column_stack([np.linspace(0.02 * w, 0.15 * w, 20), np.full(20, 0.05 * h)])
    draw_stroke(qtbot, studio, pts)
    studio.act_build.trigger()
    settle(qtbot)
    assert not c.is_building
    assert "no stroke hit" in studio.status_text()
    # and the window goes on: a stroke on the model works
    a, b = MANNEQUIN_BONES["thigh_l"]
    c.set_auto_update(False)
    draw_stroke(qtbot, studio, limb_pixels(studio, a, b))
    assert c.session.hit == (False, True)


DPR_SCRIPT = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from PySide6 import QtWidgets
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest
app = QtWidgets.QApplication(sys.argv[:1])
from skeletor_studio.main import make_window
from skeletor_studio.settings import Settings
w = make_window(settings=Settings(sys.argv[2]))
w.resize(900, 700)
w.show()
for _ in range(50):
    app.processEvents()
w.viewport.reset_view()
app.processEvents()
vp = w.viewport
c = w.controller
c.set_auto_update(False)
dpr = vp.device_pixel_ratio
a, b = np.array(json.loads(sys.argv[3]))
t = np.linspace(0, 1, 12)[:, None]
px, _ = vp.camera().project(a + t * (b - a))
pts = [QPoint(int(round(x / dpr)), int(round(y / dpr))) for x, y in px]
QTest.mouseMove(vp.widget, pts[0])
QTest.mousePress(vp.widget, Qt.LeftButton, Qt.NoModifier, pts[0])
for p in pts[1:]:
    QTest.mouseMove(vp.widget, p)
QTest.mouseRelease(vp.widget, Qt.LeftButton, Qt.NoModifier, pts[-1])
app.processEvents()
s = c.session
bones = s.stroke_bones(0) if s.n_strokes else []
out = {"dpr": dpr, "widget": [vp.widget.width(), vp.widget.height()],
       "render_window": list(vp.render_window.GetSize()),
       "camera_size": list(s.strokes[0].camera.window_size) if s.n_strokes else None,
       "first_point": s.strokes[0].points[0].tolist() if s.n_strokes else None,
       "expected_first": [float(pts[0].x() * dpr), float(pts[0].y() * dpr)],
       "bone_mid_distance": float(np.linalg.norm(bones[0].points - (a + b) / 2, axis=1).min())
       if bones else None}
print(json.dumps(out))
w.ask = lambda *a: QtWidgets.QMessageBox.StandardButton.Discard
w.close()
import shiboken6
shiboken6.delete(app)
"""


def test_strokes_are_recorded_in_render_window_pixels_at_device_pixel_ratio_2(tmp_path):
    """With a 2x screen scale the camera's window_size and the points are device pixels."""
    import json
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT

    a, b = MANNEQUIN_BONES["thigh_r"]
    env = dict(os.environ, QT_SCALE_FACTOR="2", QT_QPA_PLATFORM="xcb")
    proc = subprocess.run([sys.executable, "-c", DPR_SCRIPT, str(ROOT), str(tmp_path),
                           json.dumps([a.tolist(), b.tolist()])], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["dpr"] == 2.0
    assert out["render_window"] == [2 * out["widget"][0], 2 * out["widget"][1]]
    assert out["camera_size"] == out["render_window"]
    np.testing.assert_allclose(out["first_point"], out["expected_first"], atol=1.0)
    assert out["bone_mid_distance"] is not None and out["bone_mid_distance"] < 0.05
