"""Speed of Skeletor Studio under a (virtual) display: launch, stroke, pose drag.

Run from the project root (starts its own Xvfb when there is no display)::

    python benchmarks/bench_app.py [--runs 5] [--vertices 20000]

Prints, each as the median of several runs:

* launch: from starting a Python process to an interactive window (the
  mannequin loaded, the first frame drawn, the event loop idle);
* stroke: from the mouse release of a stroke to its sketched bone on screen
  (projection, smoothing, split, clustering, redraw, the frame drawn);
* pose: frames per second while a bone is dragged in Pose mode on a mesh of
  about ``--vertices`` vertices (the mannequin contoured finer), with the
  Laplacian correction and with plain LBS, and where a frame's time goes.

Real mouse events go to the viewport (``QTest``), as in the GUI tests.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from xdisplay import ensure_display, stop_display

LIMBS = ("spine", "head", "upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r", "thigh_l",
         "shin_l", "thigh_r", "shin_r")


def make_mannequin_module():
    spec = importlib.util.spec_from_file_location("make_mannequin",
                                                  ROOT / "resources" / "make_mannequin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------------- helpers
class Events:
    def __init__(self, app, window):
        self.app = app
        self.window = window
        self.vp = window.viewport

    def idle(self):
        self.app.processEvents()

    def wait_frame(self, frames_before: int, timeout: float = 10.0):
        """Run the event loop until the viewport has drawn a new frame."""
        end = time.perf_counter() + timeout
        while self.vp.frames == frames_before and time.perf_counter() < end:
            self.app.processEvents()
        return self.vp.frames > frames_before

    def q(self, pixel):
        from PySide6.QtCore import QPoint

        p = np.asarray(pixel, float) / self.vp.device_pixel_ratio
        return QPoint(round(p[0]), round(p[1]))


def limb_pixels(window, a, b, n=20):
    t = np.linspace(0, 1, n)[:, None]
    px, _ = window.viewport.camera().project(a + t * (b - a))
    return px


def new_window(app, **kwargs):
    from PySide6 import QtWidgets

    from app.main import make_window

    w = make_window(**kwargs)
    w.ask = lambda *a: QtWidgets.QMessageBox.StandardButton.Discard
    w.resize(1280, 820)
    w.show()
    end = time.perf_counter() + 1.0
    while time.perf_counter() < end:
        app.processEvents()
    w.viewport.reset_view()
    app.processEvents()
    return w


# ---------------------------------------------------------------------------- launch
CHILD = r"""
import os, sys, time
t0 = float(sys.argv[1])
sys.path.insert(0, sys.argv[2])
from PySide6 import QtWidgets
app = QtWidgets.QApplication(sys.argv[:1])
t_import = time.time()
from app.main import make_window
w = make_window()
w.show()
t_window = time.time()
vp = w.viewport
while vp.frames == 0 or not w.isVisible():
    app.processEvents()
for _ in range(3):
    app.processEvents()
t_ready = time.time()
print(f"{t_ready - t0:.4f} {t_import - t0:.4f} {t_window - t0:.4f}")
w.ask = lambda *a: QtWidgets.QMessageBox.StandardButton.Discard
w.close()
import shiboken6
shiboken6.delete(app)
"""


def bench_launch(runs: int) -> dict:
    totals, imports, windows = [], [], []
    for _ in range(runs):
        env = dict(os.environ, SKELETOR_STUDIO_HOME=tempfile.mkdtemp(prefix="bench-launch-"))
        t0 = time.time()
        out = subprocess.run([sys.executable, "-c", CHILD, repr(t0), str(ROOT)], cwd=ROOT,
                             env=env, capture_output=True, text=True, timeout=120, check=False)
        if out.returncode != 0:
            raise RuntimeError(out.stderr[-2000:])
        total, imp, win = (float(x) for x in out.stdout.split()[-3:])
        totals.append(total)
        imports.append(imp)
        windows.append(win)
    return {"launch_s": statistics.median(totals), "qt_up_s": statistics.median(imports),
            "window_made_s": statistics.median(windows), "runs": runs}


# ---------------------------------------------------------------------------- stroke
def bench_stroke(app, bones) -> dict:
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    w = new_window(app)
    c = w.controller
    c.set_auto_update(False)      # measure the stroke, not the rig build
    ev = Events(app, w)
    widget = w.viewport.widget
    shown, project = [], []
    for name in LIMBS:
        pts = [ev.q(p) for p in limb_pixels(w, *bones[name])]
        QTest.mouseMove(widget, pts[0])
        QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, pts[0])
        for p in pts[1:]:
            QTest.mouseMove(widget, p)
        ev.idle()
        ev.wait_frame(w.viewport.frames - 1)
        frames = w.viewport.frames
        t0 = time.perf_counter()
        QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, pts[-1])
        assert ev.wait_frame(frames), "no frame after the stroke"
        shown.append(time.perf_counter() - t0)
        project.append(c.last_stroke_s)
    assert len(c.session.reference_bones) == len(LIMBS), c.session.reference_bones
    w.close()
    return {"stroke_to_bone_shown_s": statistics.median(shown),
            "stroke_to_bone_shown_max_s": max(shown),
            "projection_and_clustering_s": statistics.median(project),
            "strokes": len(shown)}


# ---------------------------------------------------------------------------- pose
def bench_pose(app, mm, vertices: int, steps: int = 60) -> dict:
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    from app.viewport import Mode
    from app.window import bone_screen_point
    from skeletor_core.io import save_mesh, write_sketch

    resolution = 0.016 * np.sqrt(10064.0 / vertices)   # the mannequin has 10064 at 0.016
    mesh = mm.make_mesh(resolution)
    folder = Path(tempfile.mkdtemp(prefix="bench-pose-"))
    save_mesh(folder / "mannequin-fine.obj", mesh)
    write_sketch(folder / "fine.sketch.json", mm.make_session("mannequin-fine.obj"))
    w = new_window(app, sketch=str(folder / "fine.sketch.json"))
    c = w.controller
    t = time.perf_counter()
    if not c.wait_for_build(600000) or not c.session.rig_is_current:
        raise RuntimeError(f"no rig: {w.status_text()}")
    build_s = c.last_build_s
    w.set_mode(Mode.POSE)
    ev = Events(app, w)
    sk = c.session.rig.skeleton
    bones = {n: (np.array(p[0]), np.array(p[-1])) for n, p in mm.bones()}
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node" and sk.parents[j] >= 0]
    tip = min(art, key=lambda j: np.linalg.norm(sk.positions[j] - bones["forearm_l"][1]))
    results = {"vertices": mesh.n_vertices, "faces": mesh.n_faces, "build_s": build_s,
               "view_px": list(w.viewport.render_window.GetSize()),
               "software_gl": w.viewport.software_gl}

    deform_times = []
    orig_drag_to = c.drag_to

    def timed_drag_to(target):
        t0 = time.perf_counter()
        orig_drag_to(target)
        deform_times.append(time.perf_counter() - t0)

    c.drag_to = timed_drag_to
    widget = w.viewport.widget
    for laplacian in (True, False):
        if c.laplacian != laplacian:
            w.act_laplacian.trigger()
        c.reset_pose()
        ev.idle()
        grab = bone_screen_point(w, tip, 0.8)
        # select (factor) on press, then a half circle of moves
        t_press = time.perf_counter()
        QTest.mouseMove(widget, ev.q(grab))
        QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, ev.q(grab))
        press_s = time.perf_counter() - t_press
        deform_times.clear()
        render_times = []
        frames0 = w.viewport.frames
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        for k in range(1, steps + 1):
            ang = np.pi * k / steps
            p = grab + 110.0 * np.array([np.sin(ang), -(1 - np.cos(ang))])
            frames = w.viewport.frames
            QTest.mouseMove(widget, ev.q(p))
            ev.wait_frame(frames)
            render_times.append(w.viewport.last_frame_s)
        elapsed = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        n_frames = w.viewport.frames - frames0
        QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, ev.q(p))
        ev.idle()
        assert c.session.is_posed
        key = "laplacian" if laplacian else "lbs"
        results[key] = {
            "fps": n_frames / elapsed,
            "frame_ms": 1000 * elapsed / max(n_frames, 1),
            # CPU time of the whole process (GL threads too) per frame: the frame rate
            # the app would reach with the CPU to itself is about 1000 / cpu_ms
            "cpu_ms": 1000 * cpu / max(n_frames, 1),
            "deform_ms": 1000 * statistics.median(deform_times),
            "render_ms": 1000 * statistics.median(render_times),
            "press_select_ms": 1000 * press_s,
            "frames": n_frames,
        }
    c.drag_to = orig_drag_to
    w.close()
    _ = t
    return results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5, help="launches to time (median)")
    p.add_argument("--vertices", type=int, default=20000,
                   help="size of the mesh for the pose-drag frame rate")
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    xvfb = ensure_display()
    os.environ["SKELETOR_STUDIO_HOME"] = tempfile.mkdtemp(prefix="bench-app-")
    try:
        figures = run(args)
    finally:
        stop_display(xvfb)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 0


def run(args) -> dict:
    from PySide6 import QtWidgets

    mm = make_mannequin_module()
    bones = {n: (np.array(p[0]), np.array(p[-1])) for n, p in mm.bones()}
    launch = bench_launch(args.runs)
    print(f"launch to interactive window: {launch['launch_s']:.2f} s median of {args.runs} "
          f"(Qt up {launch['qt_up_s']:.2f} s, window and mesh made "
          f"{launch['window_made_s']:.2f} s)", flush=True)
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    stroke = bench_stroke(app, bones)
    print(f"stroke release to sketched bone shown: {1000 * stroke['stroke_to_bone_shown_s']:.0f} ms"
          f" median of {stroke['strokes']} (max {1000 * stroke['stroke_to_bone_shown_max_s']:.0f}"
          f" ms; projection + clustering {1000 * stroke['projection_and_clustering_s']:.0f} ms)",
          flush=True)
    pose = bench_pose(app, make_mannequin_module(), args.vertices)
    print(f"pose drag on {pose['vertices']} vertices / {pose['faces']} faces, view "
          f"{pose['view_px'][0]}x{pose['view_px'][1]} px, software GL: {pose['software_gl']} "
          f"(rig built in {pose['build_s']:.1f} s):")
    for key, label in (("laplacian", "LBS + Laplacian correction"), ("lbs", "plain LBS")):
        r = pose[key]
        print(f"  {label:28s} {r['fps']:5.1f} fps  ({r['frame_ms']:.0f} ms a frame: deform "
              f"{r['deform_ms']:.0f} ms, render {r['render_ms']:.0f} ms; {r['cpu_ms']:.0f} ms "
              f"of CPU a frame; select on press {r['press_select_ms']:.0f} ms)")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"  (load average {load:.1f} on {os.cpu_count()} cores while measuring)")
    return {"launch": launch, "stroke": stroke, "pose": pose}


if __name__ == "__main__":
    sys.exit(main())
