"""Sketch mode with real mouse events: strokes, sketched and reference bones, undo."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtTest import QTest

from app import colors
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
    pal = colors.palette(3)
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
    panel.list.item(1).setSelected(True)
    settle(qtbot)
    assert studio._selected_strokes == [1]
    # the selected stroke's bone is drawn highlighted
    rgb = studio.viewport.sketched.data.cell_data["rgb"]
    np.testing.assert_array_equal(rgb[1], colors.to_uint8(colors.STROKE_SELECTED_COLOUR))
    panel.delete_button.click()
    settle(qtbot)
    assert c.session.n_strokes == 1
    panel.clear_button.click()
    settle(qtbot)
    assert c.session.n_strokes == 0 and panel.empty.isVisible()
    studio.act_undo.trigger()
    assert c.session.n_strokes == 1
