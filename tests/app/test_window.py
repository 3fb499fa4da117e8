"""The window itself: launch, modes and keys, camera recording, live stroke, files, errors."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QMimeData, QPoint, QPointF, Qt, QUrl
from PySide6.QtGui import QDropEvent
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QMessageBox

from skeletor_studio import colors
from skeletor_studio.viewport import Mode
from tests.app.conftest import MANNEQUIN, settle, to_widget

pytestmark = pytest.mark.gui


def background_fraction(img) -> float:
    """Share of pixels that are the gradient background (grey-blue, low saturation)."""
    f = img.astype(float) / 255.0
    top, bottom = np.array(colors.BACKGROUND_TOP), np.array(colors.BACKGROUND_BOTTOM)
    h = img.shape[0]
    t = np.linspace(1.0, 0.0, h)[:, None, None]
    bg = bottom + t * (top - bottom)
    return float((np.abs(f - bg).max(axis=2) < 0.03).mean())


def test_launch_shows_default_model_in_sketch_mode(studio):
    assert studio.controller.mesh_path == str(MANNEQUIN)
    assert "mannequin.obj" in studio.windowTitle()
    assert not studio.isWindowModified()
    assert studio.mode == Mode.SKETCH
    img = studio.viewport.screenshot()
    w, h = studio.viewport.render_window.GetSize()
    assert img.shape == (h, w, 3)
    # the model covers a good part of the view, the rest is background
    frac = background_fraction(img)
    assert 0.5 < frac < 0.95
    # the model is centred: the middle column through the torso is not background
    mid = img[h // 3: 2 * h // 3, w // 2].astype(float) / 255
    assert np.mean(np.abs(mid - np.array(colors.MESH_COLOUR)).max(axis=1) < 0.25) > 0.5


def test_mode_keys_and_toolbar(studio, qtbot):
    studio.viewport.widget.setFocus()
    for key, mode in ((Qt.Key_N, Mode.NAVIGATE), (Qt.Key_P, Mode.POSE), (Qt.Key_S, Mode.SKETCH)):
        QTest.keyClick(studio.viewport.widget, key)
        settle(qtbot, 5)
        assert studio.mode == mode
        assert studio.act_modes[mode].isChecked()
    studio.act_modes[Mode.NAVIGATE].trigger()
    assert studio.viewport.mode == Mode.NAVIGATE
    assert "Navigate" in studio.mode_label.text()


def test_vtk_keys_do_not_reach_the_scene(studio, qtbot):
    """VTK's own 'w' (wireframe everything) and 'e'/'q' (exit) must not act."""
    vp = studio.viewport
    vp.widget.setFocus()
    for key in (Qt.Key_W, Qt.Key_E, Qt.Key_Q, Qt.Key_3):
        QTest.keyClick(vp.widget, key)
    settle(qtbot)
    assert vp.surface.prop.GetRepresentation() == 2  # still surface
    assert studio.isVisible()


@pytest.mark.parametrize("parallel", [True, False])
def test_recorded_camera_projects_like_vtk(studio, parallel):
    """camera() follows the sketch format's VTK semantics: same pixels as VTK's own projection."""
    vp = studio.viewport
    vtk_cam = vp.renderer.GetActiveCamera()
    vtk_cam.SetParallelProjection(parallel)
    vp.turn(azimuth_deg=35.0, elevation_deg=20.0)
    vtk_cam.Roll(12.0)
    vp.render()
    cam = vp.camera()
    w, h = vp.render_window.GetSize()
    assert cam.window_size == (w, h)
    assert cam.parallel_projection is parallel
    pts = studio.controller.session.mesh.vertices[::997]
    ours, _ = cam.project(pts)
    theirs = []
    for p in pts:
        vp.renderer.SetWorldPoint(*p, 1.0)
        vp.renderer.WorldToDisplay()
        x, y, _ = vp.renderer.GetDisplayPoint()
        theirs.append((x, h - y))  # VTK's display y points up from the bottom
    np.testing.assert_allclose(ours, np.array(theirs), atol=0.5)
    # and the rays of those pixels pass through the points
    o, d = cam.rays(ours)
    off = (pts - o) - ((pts - o) * d).sum(1, keepdims=True) * d
    assert np.abs(off).max() < 1e-6 * studio.controller.session.mesh.scale * 1e3


def test_device_pixel_ratio_scales_points_and_window_size():
    from vtkmodules.vtkRenderingCore import vtkCamera

    from skeletor_studio.viewport import camera_from_vtk, event_pixels

    np.testing.assert_allclose(event_pixels(QPointF(100.5, 40.0), 2.0), [201.0, 80.0])
    cam = camera_from_vtk(vtkCamera(), (1600, 1200))
    assert cam.window_size == (1600, 1200)


def test_live_stroke_is_drawn_as_overlay_while_dragging(studio, qtbot):
    vp = studio.viewport
    before = vp.screenshot()
    w, h = vp.render_window.GetSize()
    pts = np.column_stack([np.linspace(0.2 * w, 0.8 * w, 30), np.full(30, 0.1 * h)])
    widget = vp.widget
    q = [QPoint(int(x), int(y)) for x, y in to_widget(studio, pts)]
    QTest.mouseMove(widget, q[0])
    QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, q[0])
    for p in q[1:]:
        QTest.mouseMove(widget, p)
    settle(qtbot, 5)
    live = vp.live_stroke()
    assert live is not None and len(live) >= 20
    during = vp.screenshot()
    row = round(0.1 * h)
    band = during[row - 2: row + 3, int(0.25 * w): int(0.75 * w)].astype(float) / 255
    yellow = np.abs(band - np.array(colors.LIVE_STROKE_COLOUR)).max(axis=2) < 0.2
    assert yellow.any(axis=0).mean() > 0.9  # the line runs along the whole drag
    # Escape-like cancel: switching mode drops the live stroke without adding it
    studio.set_mode(Mode.NAVIGATE)
    QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, q[-1])
    settle(qtbot)
    assert vp.live_stroke() is None
    assert studio.controller.session.n_strokes == 0
    after = vp.screenshot()
    assert np.abs(after.astype(int) - before.astype(int)).max() < 40


def test_right_drag_turns_the_model_in_sketch_mode(studio, qtbot):
    vp = studio.viewport
    cam0 = vp.camera()
    widget = vp.widget
    w, h = widget.width(), widget.height()
    a, b = QPoint(w // 2, h // 2), QPoint(w // 2 + 150, h // 2)
    QTest.mouseMove(widget, a)
    QTest.mousePress(widget, Qt.RightButton, Qt.NoModifier, a)
    for k in range(1, 11):
        QTest.mouseMove(widget, QPoint(a.x() + 15 * k, a.y()))
    QTest.mouseRelease(widget, Qt.RightButton, Qt.NoModifier, b)
    settle(qtbot)
    cam1 = vp.camera()
    d0 = cam0.focal_point - cam0.position
    d1 = cam1.focal_point - cam1.position
    cos = d0 @ d1 / np.linalg.norm(d0) / np.linalg.norm(d1)
    assert cos < np.cos(np.radians(10))  # turned, not zoomed
    assert studio.controller.session.n_strokes == 0
    assert vp.live_stroke() is None


def test_wheel_zooms_in_sketch_mode(studio, qtbot):
    vp = studio.viewport
    s0 = vp.camera().parallel_scale
    widget = vp.widget
    pos = QPointF(widget.width() / 2, widget.height() / 2)
    from PySide6.QtGui import QWheelEvent

    ev = QWheelEvent(pos, widget.mapToGlobal(pos), QPoint(0, 0), QPoint(0, 120), Qt.NoButton,
                     Qt.NoModifier, Qt.NoScrollPhase, False)
    QApplication.sendEvent(widget, ev)
    settle(qtbot)
    assert vp.camera().parallel_scale < s0


def test_corrupt_file_shows_error_and_window_stays_usable(studio, qtbot, tmp_path):
    bad = tmp_path / "broken.obj"
    bad.write_bytes(b"v 0 0 0\nv 1 nan\nf 1 2 3 4 5\n\x00\xff garbage")
    assert not studio.open_mesh(str(bad))
    settle(qtbot)
    box = studio.error_box
    assert box is not None and box.isVisible()
    assert "broken.obj" in box.text() + box.informativeText() + box.windowTitle()
    assert "broken.obj" in studio.status_text()
    # the model shown before is still there and the window still works
    assert studio.controller.mesh_path == str(MANNEQUIN)
    box.close()
    studio.set_mode(Mode.POSE)
    studio.set_mode(Mode.SKETCH)
    assert background_fraction(studio.viewport.screenshot()) < 0.95
    bad_session = tmp_path / "broken.sketch.json"
    bad_session.write_text('{"format": "skeletor-sketch/1", "strokes": [{"camera": 3}]}')
    assert not studio.open_sketch(str(bad_session))
    settle(qtbot)
    assert studio.error_box.isVisible() and "stroke 0" in studio.error_box.text()
    studio.error_box.close()
    assert studio.open_mesh(str(MANNEQUIN))


def test_drop_a_mesh_file_opens_it(studio, qtbot, tmp_path):
    from tests import shapes
    from skeletor_core.io import save_mesh

    path = tmp_path / "tube.obj"
    save_mesh(path, shapes.cylinder(length=2.0, radius=0.2))
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(path))])
    pos = QPointF(studio.width() / 2, studio.height() / 2)
    ev = QDropEvent(pos, Qt.CopyAction, mime, Qt.LeftButton, Qt.NoModifier)
    studio.dropEvent(ev)
    qtbot.waitUntil(lambda: studio.controller.mesh_path == str(path), timeout=5000)
    assert "tube.obj" in studio.windowTitle()
    assert str(path) == studio.settings.recent_files()[0]
    # and the recent-files menu offers it
    texts = [a.text() for a in studio.recent_menu.actions()]
    assert "tube.obj" in texts


def test_screenshot_is_written(studio, tmp_path):
    path = tmp_path / "shot.png"
    assert studio.save_screenshot(str(path))
    from PySide6.QtGui import QImage

    img = QImage(str(path))
    w, h = studio.viewport.render_window.GetSize()
    assert (img.width(), img.height()) == (w, h)


def test_how_to_text_names_the_modes():
    from skeletor_studio.window import HOW_TO

    for word in ("Sketch", "Build", "Pose", "Export"):
        assert word in HOW_TO


def test_error_box_does_not_block(studio, qtbot):
    studio.show_error("Could not open x", "x: no such file")
    settle(qtbot)
    assert studio.error_box.isVisible()
    assert QApplication.activeModalWidget() in (None, studio.error_box)
    # the window keeps handling events while the box is up
    studio.set_mode(Mode.NAVIGATE)
    assert studio.mode == Mode.NAVIGATE
    studio.error_box.close()
    assert isinstance(studio.error_box, QMessageBox)


def test_moving_some_vertices_updates_their_normals_like_a_full_recompute(studio):
    from vtkmodules.util.numpy_support import vtk_to_numpy

    from skeletor_studio.viewport import face_cross, normalise_rows, vertex_face_incidence

    vp = studio.viewport
    mesh = studio.controller.session.mesh
    v = np.array(mesh.vertices)
    arm = v[:, 0] > 0.45                      # the left forearm and hand
    c, s = np.cos(0.6), np.sin(0.6)
    pivot = np.array([0.45, 1.0, 0.0])
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    v[arm] = (v[arm] - pivot) @ rot.T + pivot
    vp.set_vertices(v)
    inc = vertex_face_incidence(mesh.n_vertices, mesh.faces)
    full = normalise_rows(np.asarray(inc @ face_cross(v, mesh.faces)))
    shown = vtk_to_numpy(vp._poly.GetPointData().GetNormals())
    np.testing.assert_allclose(shown, full[vp._index], atol=1e-5)
    np.testing.assert_array_equal(vp.mesh_vertices(), v)
    vp.set_vertices(mesh.vertices)            # back: the rest normals
    rest = normalise_rows(np.asarray(inc @ face_cross(mesh.vertices, mesh.faces)))
    np.testing.assert_allclose(vtk_to_numpy(vp._poly.GetPointData().GetNormals()),
                               rest[vp._index], atol=1e-5)


def test_back_faces_are_culled_only_on_closed_outward_meshes(studio, tmp_path):
    from skeletor_studio.viewport import signed_volume
    from skeletor_core.io import load_mesh
    from skeletor_core.types import Mesh

    mesh = load_mesh(MANNEQUIN)
    assert mesh.is_watertight and signed_volume(mesh) > 0
    assert studio.viewport.surface.prop.GetBackfaceCulling()
    inside_out = Mesh(mesh.vertices, mesh.faces[:, ::-1])
    studio.viewport.set_mesh(inside_out)
    assert not studio.viewport.surface.prop.GetBackfaceCulling()
    holed = Mesh(mesh.vertices, mesh.faces[50:])
    assert not holed.is_watertight
    studio.viewport.set_mesh(holed)
    assert not studio.viewport.surface.prop.GetBackfaceCulling()


def test_the_screen_shows_what_the_viewport_drew(studio, qtbot):
    """The X server's pixels of the viewport are the render window's frame.

    Whichever way frames reach the screen (:mod:`app.vtkview`), what the user
    sees must be the frame VTK drew, not a stale or blank window.
    """
    drawn = studio.viewport.screenshot()
    QApplication.processEvents()
    settle(qtbot, 100)
    widget = studio.viewport.widget
    shot = studio.screen().grabWindow(widget.winId()).toImage()
    h, w, _ = drawn.shape
    if (shot.width(), shot.height()) != (w, h):
        pytest.skip(f"screen grab is {shot.width()}x{shot.height()}, frame {w}x{h} (scaled display)")
    from PySide6.QtGui import QImage

    shot = shot.convertToFormat(QImage.Format.Format_RGB888)
    seen = np.frombuffer(shot.constBits(), np.uint8).reshape(h, shot.bytesPerLine())[:, : 3 * w]
    seen = seen.reshape(h, w, 3).astype(int)
    # only what lies on the screen has pixels (a large window at a high scale can
    # reach past the virtual screen's edge)
    top_left = widget.mapToGlobal(QPoint(0, 0))
    screen = studio.screen().geometry()
    dpr = widget.devicePixelRatioF()
    rows = min(h, int((screen.bottom() + 1 - top_left.y()) * dpr))
    cols = min(w, int((screen.right() + 1 - top_left.x()) * dpr))
    assert rows > h // 2 and cols > w // 2
    seen, drawn = seen[:rows, :cols], drawn[:rows, :cols].astype(int)
    # the model is there (not just background) and the pixels agree with the frame
    assert background_fraction(seen.astype(np.uint8)) < 0.95
    assert np.mean(np.abs(seen - drawn).max(axis=2) > 24) < 0.02


def test_viewport_choice_from_the_environment_falls_back_instead_of_failing(monkeypatch):
    from skeletor_studio import vtkview

    monkeypatch.setenv(vtkview.ENV_VAR, "natvie")
    assert vtkview.choose_view() in ("native", "qt")   # a typo: the automatic choice
    monkeypatch.setenv(vtkview.ENV_VAR, "qt")
    assert vtkview.choose_view() == "qt"
    with pytest.raises(ValueError, match="choice"):
        vtkview.choose_view("natvie")
