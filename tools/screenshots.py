"""Take the README's screenshots of Skeletor Studio, driving the real window with mouse events.

Run from the project root (it starts its own Xvfb when there is no display)::

    python tools/screenshots.py [--out docs]

It writes ``studio-sketch.png`` (Sketch mode: strokes, their bones, a stroke
being drawn), ``studio-build.png`` (the rig: parts, bones, joints),
``studio-pose.png`` (Pose mode: a bone dragged, the mesh following) and
``studio-hero.png`` (the picture at the top of the README).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "app"))
sys.path.insert(0, str(ROOT / "tools"))

from xdisplay import ensure_display, stop_display  # noqa: E402 (after the path setup)

STROKES = ("spine", "head", "upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r",
           "thigh_l", "shin_l", "thigh_r", "shin_r")


def mannequin_bones() -> dict:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_mannequin",
                                                  ROOT / "tools" / "make_mannequin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return {name: (np.array(p[0], float), np.array(p[-1], float)) for name, p in mod.bones()}


class Driver:
    """Real mouse events on the window's viewport."""

    def __init__(self, app, window):
        self.app = app
        self.window = window

    def idle(self, seconds: float = 0.05):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self.app.processEvents()
            time.sleep(0.005)
        self.app.processEvents()

    def qpoint(self, pixel):
        from PySide6.QtCore import QPoint

        p = np.asarray(pixel, float) / self.window.viewport.device_pixel_ratio
        return QPoint(round(p[0]), round(p[1]))

    def limb(self, a, b, n: int = 24, wobble: float = 1.5, seed: int = 0):
        t = np.linspace(0.0, 1.0, n)[:, None]
        pts = a + t * (b - a)
        px, _ = self.window.viewport.camera().project(pts)
        rng = np.random.default_rng(seed)
        return px + rng.normal(0.0, wobble, px.shape)  # a hand is never quite straight

    def press_drag(self, pixels, release: bool = True):
        from PySide6.QtCore import Qt
        from PySide6.QtTest import QTest

        widget = self.window.viewport.widget
        pts = [self.qpoint(p) for p in pixels]
        QTest.mouseMove(widget, pts[0])
        QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, pts[0])
        for p in pts[1:]:
            QTest.mouseMove(widget, p)
            self.idle(0.005)
        if release:
            QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, pts[-1])
            self.idle(0.05)

    def release(self, pixel):
        from PySide6.QtCore import Qt
        from PySide6.QtTest import QTest

        QTest.mouseRelease(self.window.viewport.widget, Qt.LeftButton, Qt.NoModifier,
                           self.qpoint(pixel))
        self.idle(0.05)

    def hover(self, pixel):
        from PySide6.QtTest import QTest

        QTest.mouseMove(self.window.viewport.widget, self.qpoint(pixel))
        self.idle(0.05)


def save_window(window, path: Path, width: int = 1200):
    from PySide6.QtWidgets import QApplication

    window.viewport.render_now()
    QApplication.processEvents()
    # the pixels the X server shows: the viewport draws into its own native window,
    # which QWidget.grab() (Qt's own painting) does not contain
    img = window.screen().grabWindow(window.winId()).toImage()
    if img.width() > width:
        from PySide6.QtCore import Qt

        img = img.scaledToWidth(width, Qt.SmoothTransformation)
    img.save(str(path))
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "docs"), help="folder for the pictures")
    args = p.parse_args(argv)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    xvfb = ensure_display()
    os.environ["SKELETOR_STUDIO_HOME"] = tempfile.mkdtemp(prefix="skeletor-shots-")
    try:
        return run(out)
    finally:
        stop_display(xvfb)


def run(out: Path) -> int:
    from PySide6 import QtWidgets

    from skeletor_studio.main import make_window
    from skeletor_studio.viewport import Mode
    from skeletor_studio.window import bone_screen_point

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    w = make_window()
    w.ask = lambda *a: QtWidgets.QMessageBox.StandardButton.Discard
    w.resize(1400, 880)
    w.show()
    d = Driver(app, w)
    d.idle(0.5)
    w.viewport.reset_view()
    c = w.controller
    c.set_auto_update(False)
    bones = mannequin_bones()

    # 1. Sketch: six strokes, a seventh being drawn
    w.set_mode(Mode.SKETCH)
    for i, name in enumerate(STROKES[:6]):
        d.press_drag(d.limb(*bones[name], seed=i))
    live = d.limb(*bones["thigh_l"], seed=6)
    d.press_drag(live, release=False)
    w.show_message("Sketch: drag the left button along a limb; right drag turns the model")
    save_window(w, out / "studio-sketch.png")
    d.release(live[-1])

    # 2. Build: the rest of the limbs, then Build
    for i, name in enumerate(STROKES[7:], start=7):
        d.press_drag(d.limb(*bones[name], seed=i))
    w.act_build.trigger()
    if not c.wait_for_build(300000) or not c.session.rig_is_current:
        print(f"the rig was not built: {w.status_text()}", file=sys.stderr)
        return 1
    d.idle(0.2)
    w.set_mode(Mode.NAVIGATE)
    seg = c.session.rig.segmentation
    w.show_message(f"Rig built: {seg.count} parts in colour, bones, joints by kind (red "
                   "junction, yellow boundary, green end, blue node)")
    save_window(w, out / "studio-build.png")

    # 3. Pose: drag the forearms and a shin, hover the last bone
    w.set_mode(Mode.POSE)
    sk = c.session.rig.skeleton
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node" and sk.parents[j] >= 0]

    def tip_near(point):
        return min(art, key=lambda j: np.linalg.norm(sk.positions[j] - point))

    for name, (dx, dy) in (("forearm_l", (-10, -150)), ("forearm_r", (40, -90)),
                           ("shin_r", (-60, -40))):
        tip = tip_near(bones[name][1])
        grab = bone_screen_point(w, tip, 0.75)
        path = [grab + k / 10 * np.array([dx, dy]) for k in range(11)]
        d.press_drag(path)
    d.hover(bone_screen_point(w, tip_near(bones["upper_arm_l"][1]), 0.5))
    w.show_message("Pose: the highlighted bone follows the mouse; the mesh deforms "
                   "(LBS with the Laplacian correction)")
    save_window(w, out / "studio-pose.png")

    # 4. The picture at the top of the README: the posed rig, turned a little
    w.viewport.turn(azimuth_deg=-28.0, elevation_deg=8.0)
    d.hover(np.array([5.0, 5.0]))
    w.viewport.screenshot(out / "studio-hero.png")
    print(f"wrote {(out / 'studio-hero.png')}")
    w.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
