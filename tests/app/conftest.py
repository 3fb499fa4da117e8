"""GUI test setup: an X display (Xvfb when there is none) and a real Studio window.

The embedded VTK viewport needs a real GL surface, which Qt's ``offscreen``
platform does not give, so the tests run on ``xcb``: on the desktop's X
display when ``DISPLAY`` is set, else on an Xvfb this session starts (and
stops).  With neither, every ``gui`` test skips with a message saying so.
"""

from __future__ import annotations

import os
import random
import shutil
import sys

import numpy as np
import pytest

from tests.conftest import RESOURCES

sys.path.insert(0, str(RESOURCES.parent / "tools"))
from xdisplay import start_xvfb

_DISPLAY_PROBLEM: str | None = None


def _display_reachable(display: str) -> bool:
    """Whether a local X display (":N") answers on its socket; remote ones are trusted."""
    import re
    import socket

    m = re.fullmatch(r"(?:unix)?:(\d+)(?:\.\d+)?", display.strip())
    if not m:
        return True
    path = f"/tmp/.X11-unix/X{m.group(1)}"
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(2.0)
            s.connect(path)
        return True
    except OSError:
        return False


@pytest.fixture(scope="session", autouse=True)
def x_display():
    """An X display for Qt's xcb platform, set up before the QApplication exists."""
    global _DISPLAY_PROBLEM
    proc = None
    if os.environ.get("DISPLAY") and not _display_reachable(os.environ["DISPLAY"]):
        del os.environ["DISPLAY"]   # a stale DISPLAY: Qt would abort on it
    if not os.environ.get("DISPLAY"):
        if shutil.which("Xvfb") is None:
            _DISPLAY_PROBLEM = ("the GUI tests need an X display: set DISPLAY, or install "
                                "Xvfb (apt-get install xvfb) and they start one themselves")
        else:
            try:
                proc, display = start_xvfb(first=random.Random(os.getpid()).randrange(100, 900))
                os.environ["DISPLAY"] = display
            except (OSError, RuntimeError) as exc:
                _DISPLAY_PROBLEM = f"could not start Xvfb: {exc}"
    # the embedded VTK viewport cannot render on Qt's offscreen platform
    os.environ["QT_QPA_PLATFORM"] = "xcb"
    yield os.environ.get("DISPLAY")
    from PySide6.QtWidgets import QApplication

    if proc is not None and QApplication.instance() is None:
        proc.terminate()  # no Qt connection to it: stop it now (else the watchdog does)


@pytest.fixture(autouse=True)
def _skip_without_display(request):
    if request.node.get_closest_marker("gui") and _DISPLAY_PROBLEM:
        pytest.skip(_DISPLAY_PROBLEM)


@pytest.fixture
def studio_home(tmp_path):
    """A settings and autosave folder of the test's own."""
    home = tmp_path / "studio-home"
    home.mkdir()
    return home


def _discard(*_args, **_kwargs):
    from PySide6.QtWidgets import QMessageBox

    return QMessageBox.StandardButton.Discard


@pytest.fixture
def make_studio(qtbot, studio_home):
    """Factory of real Studio windows (shown, laid out, fitted); closed at teardown."""
    from skeletor_studio.main import make_window
    from skeletor_studio.settings import Settings

    windows = []

    def make(mesh=None, sketch=None, home=None, answer=None):
        w = make_window(mesh, sketch, settings=Settings(str(home or studio_home)))
        w.ask = answer or _discard
        w.resize(1180, 820)
        w.show()
        qtbot.waitExposed(w)
        w.activateWindow()
        qtbot.waitUntil(w.isActiveWindow, timeout=3000)
        settle(qtbot)
        w.viewport.reset_view()
        windows.append(w)
        return w

    yield make
    for w in windows:
        w.ask = _discard
        w.controller.wait_for_build()
        w.close()


@pytest.fixture
def studio(make_studio):
    """The app as a first-time user sees it: the bundled mannequin, Sketch mode."""
    return make_studio()


def settle(qtbot, ms: int = 30):
    """Let queued events (layout, paints, signals) run."""
    from PySide6.QtWidgets import QApplication

    QApplication.processEvents()
    qtbot.wait(ms)
    QApplication.processEvents()


def to_widget(window, pixels) -> np.ndarray:
    """Render-window pixels (the sketch format's) to the viewport's logical Qt pixels."""
    return np.asarray(pixels, dtype=np.float64) / window.viewport.device_pixel_ratio


def draw_stroke(qtbot, window, pixels, button=None):
    """Drag the mouse through ``pixels`` (render-window pixels) on the viewport."""
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    button = button or Qt.LeftButton
    widget = window.viewport.widget
    pts = [QPoint(round(x), round(y)) for x, y in to_widget(window, pixels)]
    QTest.mouseMove(widget, pts[0])
    QTest.mousePress(widget, button, Qt.NoModifier, pts[0])
    for p in pts[1:]:
        QTest.mouseMove(widget, p)
    QTest.mouseRelease(widget, button, Qt.NoModifier, pts[-1])
    settle(qtbot, 10)


def limb_pixels(window, a, b, n: int = 12) -> np.ndarray:
    """Screen points along the 3D segment a -> b under the viewport's current camera."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))
    px, _ = window.viewport.camera().project(pts)
    return px


MANNEQUIN = RESOURCES / "mannequin.obj"
MANNEQUIN_SESSION = RESOURCES / "mannequin.sketch.json"


def _mannequin_bones() -> dict:
    """The bones the bundled mannequin was built around (name -> (start, end))."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_mannequin",
                                                  RESOURCES.parent / "tools" / "make_mannequin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return {name: (np.array(p[0], float), np.array(p[-1], float)) for name, p in mod.bones()}


MANNEQUIN_BONES = _mannequin_bones()


def colour_near(img, pixel, rgb, radius: int = 4, tol: float = 0.08) -> bool:
    """Whether a pixel of hue ``rgb`` (any shade of it) is within ``radius`` of ``pixel``."""
    h, w, _ = img.shape
    x, y = round(pixel[0]), round(pixel[1])
    patch = img[max(0, y - radius): min(h, y + radius + 1),
                max(0, x - radius): min(w, x + radius + 1)].reshape(-1, 3).astype(float)
    return bool(np.any(chroma_distance(patch, rgb) < tol))


def chroma_distance(pixels, rgb) -> np.ndarray:
    """Distance between the chromaticities (colour directions) of pixels and a colour."""
    p = np.asarray(pixels, float).reshape(-1, 3)
    c = np.asarray(rgb, float)
    n = np.linalg.norm(p, axis=1, keepdims=True)
    pn = np.divide(p, n, out=np.zeros_like(p), where=n > 20.0)  # too dark: no hue
    return np.linalg.norm(pn - c / np.linalg.norm(c), axis=1) + (n[:, 0] <= 20.0) * 10.0


@pytest.fixture
def built(make_studio, qtbot):
    """The mannequin with its 10-stroke session, rig built in the worker thread."""
    w = make_studio(sketch=str(MANNEQUIN_SESSION))
    assert w.controller.wait_for_build(120000)
    settle(qtbot)
    assert w.controller.session.rig_is_current, w.status_text()
    return w


def forearm_tip(window) -> int:
    """The articulation joint nearest the left hand: the tip of the left forearm bone."""
    sk = window.controller.session.rig.skeleton
    wrist = MANNEQUIN_BONES["forearm_l"][1]
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node" and sk.parents[j] >= 0]
    return min(art, key=lambda j: np.linalg.norm(sk.positions[j] - wrist))
