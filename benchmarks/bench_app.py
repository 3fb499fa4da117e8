"""Speed of Skeletor Studio under a (virtual) display: launch, stroke, pose drag.

Run from the project root (starts its own Xvfb when there is no display)::

    python benchmarks/bench_app.py [--runs 5] [--vertices 20000]
    python benchmarks/bench_app.py --baseline main --rounds 3   # A/B against a git ref

Prints, each as the median of several runs:

* launch: from starting a Python process to an interactive window (the
  mannequin loaded, the first frame drawn, the event loop idle);
* stroke: from the mouse release of a stroke to its sketched bone on screen
  (projection, smoothing, split, clustering, redraw, the frame drawn);
* pose: dragging a bone in Pose mode on a mesh of about ``--vertices``
  vertices (the mannequin contoured finer), with the Laplacian correction and
  with plain LBS:

  - *stepped*: one mouse move, then wait for the frame it causes, repeated
    (``--passes`` half circles of 60 moves): what one frame costs.  Reported
    as frames per second, milliseconds of wall time, of CPU time of the app's
    process (all its threads, the software-GL rasteriser's included) and of
    the X server's CPU time per frame (when the script started the Xvfb);
    the deform-and-update and render parts; and how long the GUI thread was
    blocked by the press that selects the bone (the factorisation);
  - *streamed*: a mouse that sends ``--mouse-hz`` moves a second for two
    seconds, whatever the app is doing (a thread posts the events, so they
    queue up as a real mouse's do): the frame rate reached, CPU per frame,
    and the lag from the last mouse event to the frame that shows it.  The
    shown mesh is checked against the deformation of the last mouse position.

CPU time is the figure to compare on a busy machine (the wall-clock frame rate
depends on what else runs); each pose figure is a median over passes.
``--baseline REF`` runs the stroke and pose sections for the code at git
``REF`` (exported to a temporary folder) and for the working tree,
alternately, ``--rounds`` times each, in fresh processes under the same
display, and prints both with their ratio, so a change is measured against
its baseline under the same load.

Real mouse events go to the viewport (``QTest`` and posted ``QMouseEvent``),
as in the GUI tests.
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
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from xdisplay import ensure_display, stop_display  # noqa: E402

LIMBS = ("spine", "head", "upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r", "thigh_l",
         "shin_l", "thigh_r", "shin_r")


def make_mannequin_module(root: Path = ROOT):
    path = root / "tools" / "make_mannequin.py"
    if not path.exists():  # a baseline from before the script moved out of resources/
        path = root / "resources" / "make_mannequin.py"
    spec = importlib.util.spec_from_file_location("make_mannequin", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def xserver_pid() -> int | None:
    """The pid of the X server of ``DISPLAY`` when it is local and readable, else None."""
    display = os.environ.get("DISPLAY", "")
    if not display.startswith(":"):
        return None
    number = display[1:].split(".")[0]
    try:
        return int(Path(f"/tmp/.X{number}-lock").read_text().strip())
    except (OSError, ValueError):
        return None


def process_cpu_s(pid: int | None) -> float:
    """User + system CPU seconds of process ``pid`` (NaN when unknown)."""
    if pid is None:
        return float("nan")
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------------------- helpers
class Events:
    def __init__(self, app, window):
        from PySide6 import QtCore

        self.app = app
        self.window = window
        self.vp = window.viewport
        # wakes a blocking wait now and then, so waiting for a frame burns no CPU
        self._tick = QtCore.QTimer()
        self._tick.start(5)

    def idle(self, n: int = 3):
        for _ in range(n):
            self.app.processEvents()

    def wait_frame(self, frames_before: int, timeout: float = 10.0) -> bool:
        """Run the event loop (blocking, not spinning) until the viewport drew a new frame."""
        from PySide6.QtCore import QEventLoop

        end = time.perf_counter() + timeout
        while self.vp.frames == frames_before and time.perf_counter() < end:
            self.app.processEvents(QEventLoop.AllEvents | QEventLoop.WaitForMoreEvents)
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

    from skeletor_studio.main import make_window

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
sys.path[:0] = [os.path.join(sys.argv[2], "app"), sys.argv[2]]
from PySide6 import QtWidgets
app = QtWidgets.QApplication(sys.argv[:1])
t_import = time.time()
try:
    from skeletor_studio.main import make_window
except ImportError:  # a baseline from before the GUI package had its own name
    import app
    sys.modules["skeletor_studio"] = app
    from skeletor_studio.main import make_window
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


def bench_launch(runs: int, root: Path = ROOT) -> dict:
    totals, imports, windows = [], [], []
    for _ in range(runs):
        env = dict(os.environ, SKELETOR_STUDIO_HOME=tempfile.mkdtemp(prefix="bench-launch-"))
        t0 = time.time()
        out = subprocess.run([sys.executable, "-c", CHILD, repr(t0), str(root)], cwd=root,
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
def make_pose_files(vertices: int, folder: Path) -> Path:
    """The mannequin contoured to about ``vertices`` vertices and its sketch, in ``folder``."""
    from skeletor_core.io import save_mesh, write_sketch

    session = folder / "fine.sketch.json"
    if session.exists():
        return session
    mm = make_mannequin_module()
    resolution = 0.016 * np.sqrt(10064.0 / vertices)   # the mannequin has 10064 at 0.016
    save_mesh(folder / "mannequin-fine.obj", mm.make_mesh(resolution))
    write_sketch(session, mm.make_session("mannequin-fine.obj"))
    return session


class MouseFeeder(threading.Thread):
    """Posts mouse moves with the left button held to a widget at a fixed rate.

    Posted events queue up while the GUI thread is busy, as a real mouse's do;
    ``posted`` holds (time, pixel) of each.
    """

    def __init__(self, widget, pixels, hz: float, dpr: float):
        super().__init__(daemon=True)
        self.widget = widget
        self.pixels = pixels
        self.period = 1.0 / hz
        self.dpr = dpr
        self.posted = []

    def run(self):
        from PySide6.QtCore import QCoreApplication, QEvent, QPointF, Qt
        from PySide6.QtGui import QMouseEvent

        origin = self.widget.mapToGlobal(self.widget.rect().topLeft())
        start = time.perf_counter()
        for k, px in enumerate(self.pixels):
            wait = start + k * self.period - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            local = QPointF(round(px[0] / self.dpr), round(px[1] / self.dpr))
            glob = QPointF(origin.x() + local.x(), origin.y() + local.y())
            ev = QMouseEvent(QEvent.MouseMove, local, glob, Qt.NoButton, Qt.LeftButton,
                             Qt.NoModifier)
            self.posted.append((time.perf_counter(), np.array([local.x(), local.y()])))
            QCoreApplication.postEvent(self.widget, ev)


def _half_circle(grab, steps: int, radius: float = 110.0, reverse: bool = False):
    k = np.arange(1, steps + 1)
    ang = np.pi * (steps - k if reverse else k) / steps
    return grab + radius * np.column_stack([np.sin(ang), -(1 - np.cos(ang))])


def bench_pose(app, session_file: Path, passes: int = 3, steps: int = 60,
               mouse_hz: float = 125.0, stream_s: float = 2.0) -> dict:
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    from skeletor_studio.picking import drag_target
    from skeletor_studio.viewport import Mode
    from skeletor_studio.window import bone_screen_point
    from skeletor_core.deform import drag

    mm = make_mannequin_module()
    w = new_window(app, sketch=str(session_file))
    c = w.controller
    if not c.wait_for_build(600000) or not c.session.rig_is_current:
        raise RuntimeError(f"no rig: {w.status_text()}")
    build_s = c.last_build_s
    w.set_mode(Mode.POSE)
    ev = Events(app, w)
    vp = w.viewport
    sk = c.session.rig.skeleton
    mesh = c.session.mesh
    bones = {n: (np.array(p[0]), np.array(p[-1])) for n, p in mm.bones()}
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node" and sk.parents[j] >= 0]
    tip = min(art, key=lambda j: np.linalg.norm(sk.positions[j] - bones["forearm_l"][1]))
    xpid = xserver_pid()
    results = {"vertices": mesh.n_vertices, "faces": mesh.n_faces, "build_s": build_s,
               "view_px": list(vp.render_window.GetSize()),
               "software_gl": vp.software_gl, "xserver_cpu": xpid is not None,
               "viewport": getattr(vp, "backend", "qtinteractor")}

    deform_times = []
    orig_drag_to = c.drag_to

    def timed_drag_to(target):
        t0 = time.perf_counter()
        orig_drag_to(target)
        deform_times.append(time.perf_counter() - t0)

    c.drag_to = timed_drag_to
    widget = vp.widget

    def press(grab):
        QTest.mouseMove(widget, ev.q(grab))
        ev.idle()
        t0 = time.perf_counter()
        QTest.mousePress(widget, Qt.LeftButton, Qt.NoModifier, ev.q(grab))
        blocked = time.perf_counter() - t0
        # the Laplacian factor may be made off the GUI thread: wait until it is ready
        ready = getattr(c, "pose_solver_ready", lambda: True)
        while not ready() and time.perf_counter() - t0 < 30:
            ev.wait_frame(vp.frames, timeout=0.05)
        return blocked, time.perf_counter() - t0

    def laplacian_on() -> bool:
        if hasattr(c, "deformation"):
            return c.deformation == "laplacian"
        return c.laplacian      # a baseline from before the session owned the deformation

    for laplacian in (True, False):
        if laplacian_on() != laplacian:
            w.act_laplacian.trigger()
        rows = []
        for rep in range(passes):
            c.reset_pose()
            ev.idle()
            grab = bone_screen_point(w, tip, 0.8)
            blocked, ready_s = press(grab)
            deform_times.clear()
            render_times = []
            frames0 = vp.frames
            x0 = process_cpu_s(xpid)
            t0 = time.perf_counter()
            cpu0 = time.process_time()
            for p in _half_circle(grab, steps, reverse=bool(rep % 2)):
                frames = vp.frames
                QTest.mouseMove(widget, ev.q(p))
                ev.wait_frame(frames)
                render_times.append(vp.last_frame_s)
            elapsed = time.perf_counter() - t0
            cpu = time.process_time() - cpu0
            xcpu = process_cpu_s(xpid) - x0
            n_frames = max(vp.frames - frames0, 1)
            QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, ev.q(p))
            ev.idle()
            assert c.session.is_posed
            rows.append({
                "fps": n_frames / elapsed,
                "frame_ms": 1000 * elapsed / n_frames,
                # CPU time of the whole process (GL threads too) per frame: the frame rate
                # the app would reach with the CPU to itself is about 1000 / cpu_ms
                "cpu_ms": 1000 * cpu / n_frames,
                "xserver_ms": 1000 * xcpu / n_frames,
                "deform_ms": 1000 * statistics.median(deform_times),
                "render_ms": 1000 * statistics.median(render_times),
                "press_blocked_ms": 1000 * blocked,
                "press_ready_ms": 1000 * ready_s,
                "frames": n_frames,
            })
        key = "laplacian" if laplacian else "lbs"
        results[key] = {k: statistics.median(r[k] for r in rows) for k in rows[0]}

        # a mouse sending moves at mouse_hz, whatever the app is doing
        stream = []
        for rep in range(passes):
            c.reset_pose()
            ev.idle()
            grab = bone_screen_point(w, tip, 0.8)
            press(grab)
            anchor = c.posed_joints()[tip].copy()
            camera = vp.camera()
            start_pose = c.session.pose
            n = int(stream_s * mouse_hz)
            path = _half_circle(grab, n, reverse=bool(rep % 2))
            feeder = MouseFeeder(widget, path, mouse_hz, vp.device_pixel_ratio)
            deform_times.clear()
            frames0 = vp.frames
            x0 = process_cpu_s(xpid)
            cpu0 = time.process_time()
            t0 = time.perf_counter()
            feeder.start()
            while feeder.is_alive():
                ev.wait_frame(vp.frames, timeout=0.05)
            t_last = feeder.posted[-1][0]
            # the frames drawn until the one showing the last move (moves still queued
            # are handled first; a frame is then pending until drawn)
            app.sendPostedEvents()
            while vp._render_pending:
                ev.wait_frame(vp.frames, timeout=1.0)
            t_end = time.perf_counter()
            elapsed = t_end - t0
            cpu = time.process_time() - cpu0
            xcpu = process_cpu_s(xpid) - x0
            n_frames = max(vp.frames - frames0, 1)
            n_deforms = len(deform_times)
            last_px = feeder.posted[-1][1] * vp.device_pixel_ratio
            # the mouse has stopped, the button is still down: the mesh shown is the
            # deformation of the last mouse position
            target = drag_target(camera, anchor, last_px)
            expected = drag(sk, start_pose, tip, target)
            shown_ok = bool(np.allclose(c.session.pose.rotations, expected.rotations,
                                        atol=1e-9) and
                            np.allclose(vp.mesh_vertices(), c.posed_vertices(), atol=1e-9))
            QTest.mouseRelease(widget, Qt.LeftButton, Qt.NoModifier, ev.q(last_px))
            ev.idle()
            stream.append({
                "fps": n_frames / elapsed,
                "cpu_ms": 1000 * cpu / n_frames,
                "xserver_ms": 1000 * xcpu / n_frames,
                "lag_ms": 1000 * (t_end - t_last),
                "moves": len(feeder.posted),
                "deforms": n_deforms,
                "frames": n_frames,
                "last_shown": shown_ok,
            })
        results[key + "_stream"] = {k: (statistics.median(r[k] for r in stream)
                                        if k != "last_shown" else all(r[k] for r in stream))
                                    for k in stream[0]}
    c.drag_to = orig_drag_to
    w.close()
    return results


# ---------------------------------------------------------------------------- child runs
def child_main(args) -> int:
    """Run the stroke and pose sections for the code at ``args.root``; JSON on stdout."""
    root = Path(args.root).resolve()
    sys.path[:0] = [str(root / "app"), str(root)]
    try:
        import skeletor_studio  # noqa: F401
    except ImportError:  # a baseline from before the GUI package had its own name
        import app
        sys.modules["skeletor_studio"] = app
    os.environ["SKELETOR_STUDIO_HOME"] = tempfile.mkdtemp(prefix="bench-app-")
    from PySide6 import QtWidgets

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    out = {}
    if "stroke" in args.sections:
        mm = make_mannequin_module(root)
        bones = {n: (np.array(p[0]), np.array(p[-1])) for n, p in mm.bones()}
        out["stroke"] = bench_stroke(app, bones)
    if "pose" in args.sections:
        out["pose"] = bench_pose(app, Path(args.session), passes=args.passes,
                                 mouse_hz=args.mouse_hz)
    print("BENCH-JSON " + json.dumps(out), flush=True)
    import shiboken6

    shiboken6.delete(app)
    return 0


def run_child(root: Path, sections, session: Path, args) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--root", str(root),
           "--sections", ",".join(sections), "--session", str(session),
           "--passes", str(args.passes), "--mouse-hz", str(args.mouse_hz)]
    out = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=1800,
                         check=False)
    for line in out.stdout.splitlines():
        if line.startswith("BENCH-JSON "):
            return json.loads(line[len("BENCH-JSON "):])
    raise RuntimeError(f"benchmark child for {root} failed:\n{out.stderr[-3000:]}")


def _median_tree(runs: list):
    """Element-wise median of a list of equally shaped dicts of numbers."""
    first = runs[0]
    if isinstance(first, dict):
        return {k: _median_tree([r[k] for r in runs]) for k in first}
    if isinstance(first, bool):
        return all(runs)
    if isinstance(first, (int, float)):
        return statistics.median(runs)
    return first


# ---------------------------------------------------------------------------- report
def print_launch(launch, label=""):
    print(f"launch to interactive window{label}: {launch['launch_s']:.2f} s median of "
          f"{launch['runs']} (Qt up {launch['qt_up_s']:.2f} s, window and mesh made "
          f"{launch['window_made_s']:.2f} s)", flush=True)


def print_stroke(stroke, label=""):
    print(f"stroke release to sketched bone shown{label}: "
          f"{1000 * stroke['stroke_to_bone_shown_s']:.0f} ms median of {stroke['strokes']} "
          f"(max {1000 * stroke['stroke_to_bone_shown_max_s']:.0f} ms; projection + "
          f"clustering {1000 * stroke['projection_and_clustering_s']:.0f} ms)", flush=True)


def print_pose(pose, label=""):
    print(f"pose drag{label} on {pose['vertices']} vertices / {pose['faces']} faces, view "
          f"{pose['view_px'][0]}x{pose['view_px'][1]} px, software GL: {pose['software_gl']}, "
          f"viewport: {pose['viewport']} (rig built in {pose['build_s']:.1f} s):")
    xs = pose.get("xserver_cpu")
    for key, name in (("laplacian", "LBS + Laplacian correction"), ("lbs", "plain LBS")):
        r = pose[key]
        xtxt = f" + X server {r['xserver_ms']:.1f}" if xs else ""
        print(f"  {name:27s} stepped {r['fps']:5.1f} fps  {r['frame_ms']:5.1f} ms a frame "
              f"(deform+update {r['deform_ms']:.1f}, render {r['render_ms']:.1f}); CPU "
              f"{r['cpu_ms']:5.1f} ms a frame{xtxt}; press blocks the GUI "
              f"{r['press_blocked_ms']:.0f} ms (solver ready after {r['press_ready_ms']:.0f} ms)")
        s = pose[key + "_stream"]
        xtxt = f" + X server {s['xserver_ms']:.1f}" if xs else ""
        print(f"  {'':27s} streamed {s['fps']:5.1f} fps with a {s['moves']:.0f}-move mouse; "
              f"CPU {s['cpu_ms']:5.1f} ms a frame{xtxt}; {s['deforms']:.0f} deforms; lag after "
              f"the last move {s['lag_ms']:.0f} ms; last position shown: {s['last_shown']}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5, help="launches to time (median)")
    p.add_argument("--vertices", type=int, default=20000,
                   help="size of the mesh for the pose-drag frame rate")
    p.add_argument("--passes", type=int, default=3, help="drags per pose figure (median)")
    p.add_argument("--mouse-hz", type=float, default=125.0,
                   help="event rate of the streamed mouse")
    p.add_argument("--sections", default="launch,stroke,pose",
                   help="comma-separated: launch, stroke, pose")
    p.add_argument("--baseline", help="a git ref to measure alternately with the working tree")
    p.add_argument("--rounds", type=int, default=3,
                   help="with --baseline: fresh processes per tree (median)")
    p.add_argument("--json", help="also write the figures here")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--root", default=str(ROOT), help=argparse.SUPPRESS)
    p.add_argument("--session", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.sections = [s for s in args.sections.split(",") if s]
    if args.child:
        return child_main(args)
    xvfb = ensure_display()
    try:
        figures = run(args)
    finally:
        stop_display(xvfb)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 0


def run(args) -> dict:
    sys.path[:0] = [str(ROOT / "app"), str(ROOT)]
    work = Path(tempfile.mkdtemp(prefix="bench-app-"))
    session = make_pose_files(args.vertices, work) if "pose" in args.sections else work
    trees = {"": ROOT}
    if args.baseline:
        base = work / "baseline"
        base.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        trees = {f" [baseline {args.baseline}]": base, " [working tree]": ROOT}
    figures = {}
    if "launch" in args.sections:
        for label, root in trees.items():
            launch = bench_launch(args.runs, root)
            figures.setdefault(label, {})["launch"] = launch
            print_launch(launch, label)
    rest = [s for s in args.sections if s in ("stroke", "pose")]
    if rest:
        rounds = args.rounds if args.baseline else 1
        runs = {label: [] for label in trees}
        for _ in range(rounds):
            for label, root in trees.items():
                runs[label].append(run_child(root, rest, session, args))
        for label in trees:
            med = _median_tree(runs[label])
            figures.setdefault(label, {}).update(med)
            if "stroke" in med:
                print_stroke(med["stroke"], label)
            if "pose" in med:
                print_pose(med["pose"], label)
    if args.baseline and "pose" in args.sections:
        (_, b), (_, n) = list(figures.items())
        print("working tree / baseline (CPU ms a frame; lower is better):")
        for key in ("laplacian", "lbs", "laplacian_stream", "lbs_stream"):
            print(f"  {key:17s} {n['pose'][key]['cpu_ms'] / b['pose'][key]['cpu_ms']:.2f}  "
                  f"(fps {b['pose'][key]['fps']:.1f} -> {n['pose'][key]['fps']:.1f})")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"  (load average {load:.1f} on {os.cpu_count()} cores while measuring)")
    return figures


if __name__ == "__main__":
    sys.exit(main())
