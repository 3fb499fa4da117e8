"""A virtual X display for the scripts that drive the app (screenshots, benchmarks).

The embedded VTK viewport needs a real GL surface: Qt's ``offscreen``
platform cannot give one, so the scripts run on ``xcb``, on the desktop's
display when ``DISPLAY`` is set and else on an Xvfb they start.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time


def ensure_display(size: str = "1920x1200x24"):
    """Use ``DISPLAY`` or start an Xvfb; returns the Xvfb process (or None) to stop later."""
    os.environ["QT_QPA_PLATFORM"] = "xcb"
    if os.environ.get("DISPLAY"):
        return None
    if shutil.which("Xvfb") is None:
        sys.exit("this script needs an X display: set DISPLAY or install Xvfb")
    start = 180 + os.getpid() % 500
    for number in range(start, start + 60):
        if os.path.exists(f"/tmp/.X11-unix/X{number}") or os.path.exists(f"/tmp/.X{number}-lock"):
            continue
        proc = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", size, "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(300):
            if os.path.exists(f"/tmp/.X11-unix/X{number}") or proc.poll() is not None:
                break
            time.sleep(0.05)
        if proc.poll() is None:
            os.environ["DISPLAY"] = f":{number}"
            # the server stops once this process is gone (a crash included), after every
            # X connection in it has closed: VTK's GLX loader keeps one until the very
            # end, and a server that goes first makes it end the process with an X error
            subprocess.Popen([sys.executable, "-c", _WATCHDOG, str(os.getpid()), str(proc.pid)],
                             start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
            return proc
    sys.exit("could not start Xvfb")


_WATCHDOG = """
import os, signal, sys, time
parent, server = int(sys.argv[1]), int(sys.argv[2])
def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
while alive(parent):
    time.sleep(0.2)
if alive(server):
    os.kill(server, signal.SIGTERM)
"""


def stop_display(proc) -> None:
    """Close the app's X connection; the Xvfb of :func:`ensure_display` stops when this
    process exits (its watchdog stops it then), not before."""
    try:
        from PySide6.QtWidgets import QApplication

        app = QApplication.instance()
        if app is not None:
            import shiboken6

            shiboken6.delete(app)
    except ImportError:
        pass
    del proc
