"""Joint edits in the window: a tap in Sketch mode, Edit joints (E) drag and remove, undo."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest

from skeletor_studio import colors
from skeletor_studio.viewport import Mode
from tests import shapes
from tests.app.conftest import colour_near, draw_stroke, limb_pixels, settle, to_widget

pytestmark = pytest.mark.gui


@pytest.fixture
def tube_studio(make_studio, tmp_path, qtbot):
    """A tube along y stroked once from end to end, its rig built."""
    path = tmp_path / "tube.obj"
    shapes.cylinder(2.0, 0.2).trimesh().export(path)
    w = make_studio(str(path))
    c = w.controller
    draw_stroke(qtbot, w, limb_pixels(w, [0, -1.05, 0], [0, 1.05, 0], n=24))
    assert c.wait_for_build(120000)
    settle(qtbot)
    assert c.session.rig_is_current and len(c.rig.skeleton.bones()) == 1
    return w


def joint_pixels(w, kind):
    sk = w.controller.rig.skeleton
    idx = [j for j in range(sk.n_joints) if sk.kinds[j] == kind]
    return idx, w.viewport.camera().project(sk.positions[idx])[0]


def click(widget, w, pixel, button=Qt.LeftButton):
    QTest.mouseClick(widget, button, Qt.NoModifier, QPoint(*np.round(to_widget(w, pixel)).astype(int)))


def test_tap_a_joint_then_drag_it_in_edit_joints_and_undo(tube_studio, qtbot):
    w = tube_studio
    c, vp = w.controller, w.viewport
    widget = vp.widget
    builds = c.last_build_s
    # Sketch mode: a click without a drag on the tube's middle puts a joint there
    middle = vp.camera().project(np.array([[0.0, 0.1, 0.0]]))[0][0]
    click(widget, w, middle)
    settle(qtbot)
    assert c.session.rig_is_current and not c.is_building
    assert c.last_build_s == builds            # no build ran: the edit applied at once
    assert c.last_edit_s is not None
    (j,), (px,) = joint_pixels(w, "joint")
    assert np.linalg.norm(px - middle) < 3.0
    assert len(c.rig.skeleton.bones()) == 2
    img = vp.screenshot()
    assert colour_near(img, px, colors.JOINT_COLOURS["joint"], radius=3)
    assert "joint" in w.status_text().lower()

    # Edit joints (E): drag that joint's handle 60 pixels to the right and 40 up
    QTest.keyClick(w, Qt.Key_E)
    settle(qtbot)
    assert w.mode == Mode.EDIT
    start = QPoint(*np.round(to_widget(w, px)).astype(int))
    QTest.mouseMove(widget, start)
    settle(qtbot)
    assert vp.edit_handler.hover_joint == j
    QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, start)
    for k in range(1, 7):
        QTest.mouseMove(widget, start + QPoint(4 * k, -6 * k))
        settle(qtbot, 1)
    end = start + QPoint(24, -36)
    QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, end)
    settle(qtbot)
    sk = c.rig.skeleton
    (j2,), (moved,) = joint_pixels(w, "joint")
    target = np.array([end.x(), end.y()], float) * vp.device_pixel_ratio
    assert np.linalg.norm(moved - target) < 4.0
    assert np.linalg.norm(moved - px) > 20.0
    img = vp.screenshot()
    assert colour_near(img, moved, colors.JOINT_COLOURS["joint"], radius=3)
    assert not colour_near(img, px, colors.JOINT_COLOURS["joint"], radius=2)
    from skeletor_core.geometry.surface import points_inside

    assert points_inside(c.session.mesh, sk.positions[j2][None])[0]

    # undo brings the joint back where it was tapped; undo again removes it
    QTest.keyClick(w, Qt.Key_Z, Qt.ControlModifier)
    settle(qtbot)
    (_,), (back,) = joint_pixels(w, "joint")
    assert np.linalg.norm(back - px) < 1.0
    assert colour_near(vp.screenshot(), back, colors.JOINT_COLOURS["joint"], radius=3)
    QTest.keyClick(w, Qt.Key_Z, Qt.ControlModifier)
    settle(qtbot)
    assert joint_pixels(w, "joint")[0] == [] and len(c.rig.skeleton.bones()) == 1
    # redo, then a right click on the handle removes the joint again
    QTest.keyClick(w, Qt.Key_Z, Qt.ControlModifier | Qt.ShiftModifier)
    settle(qtbot)
    (_,), (px,) = joint_pixels(w, "joint")
    click(widget, w, px, Qt.RightButton)
    settle(qtbot)
    assert c.rig.skeleton.kinds.count("joint") == 0 and len(c.rig.skeleton.bones()) == 1
    # every edit is in the session: the saved file replays them
    kinds = [s.kind for s in c.session.strokes]
    assert kinds == ["bone", "joint", "remove"]
