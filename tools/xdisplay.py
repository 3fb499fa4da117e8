"""A virtual X display for the scripts that drive the app (screenshots, benchmarks).

The embedded VTK viewport needs a real GL surface: Qt's ``offscreen``
platform cannot give one, so the scripts run on ``xcb``, on the desktop's
display when ``DISPLAY`` is set and else on an Xvfb they start.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import time


def start_xvfb(size: str = "1600x1200x24", first: int | None = None):
    """Start Xvfb on a free display number; ``(process, ":N")``.

    Numbers are tried from ``first`` (default: one derived from this process's id,
    since other runs on the machine may be starting their own); a server that
    exits at once (number taken) is retried on the next number.  A small watchdog
    stops the server once this process is gone (a crash included), after every X
    connection in it has closed: Qt's and VTK's GLX loader keep theirs until the
    very end, and a server that went first would end the process with an X error.
    """
    if first is None:
        first = 180 + random.Random(os.getpid()).randrange(700)
    for number in range(first, first + 40):
        if os.path.exists(f"/tmp/.X{number}-lock") or \
                os.path.exists(f"/tmp/.X11-unix/X{number}"):
            continue
        proc = subprocess.Popen(
            ["Xvfb", f":{number}", "-screen", "0", size, "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and proc.poll() is None:
            if os.path.exists(f"/tmp/.X11-unix/X{number}"):
                break
            time.sleep(0.05)
        if proc.poll() is not None:
            continue  # lost a race for this number
        if not os.path.exists(f"/tmp/.X11-unix/X{number}"):
            proc.kill()
            raise RuntimeError("Xvfb did not come up within 15 s")
        subprocess.Popen([sys.executable, "-c", _WATCHDOG, str(os.getpid()), str(proc.pid)],
                         start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
        return proc, f":{number}"
    raise RuntimeError("found no free X display number")


def ensure_display(size: str = "1920x1200x24"):
    """Use ``DISPLAY`` or start an Xvfb; returns the Xvfb process (or None)."""
    os.environ["QT_QPA_PLATFORM"] = "xcb"
    if os.environ.get("DISPLAY"):
        return None
    if shutil.which("Xvfb") is None:
        sys.exit("this script needs an X display: set DISPLAY or install Xvfb")
    try:
        proc, display = start_xvfb(size)
    except (OSError, RuntimeError) as exc:
        sys.exit(f"could not start Xvfb: {exc}")
    os.environ["DISPLAY"] = display
    return proc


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
