"""The installed ``skeletor-rig`` command: the core's headless rigger plus ``--preview``.

:func:`skeletor_core.cli.main` does the rigging; this wrapper only hands it
the app's off-screen renderer, so the core never imports the GUI package.
Rendering needs the ``app`` extra (pyvista, VTK); without it every other
option still works and ``--preview`` says what to install.
"""

from __future__ import annotations

import os
import sys


def _x_server_answers(display: str, timeout: float = 1.0) -> bool:
    """Whether an X server accepts a connection at ``display`` (``[host]:N[.S]``)."""
    import re
    import socket

    m = re.fullmatch(r"(?P<host>[^:]*):(?P<n>\d+)(?:\.\d+)?", display)
    if m is None:
        return False
    host, n = m["host"], int(m["n"])
    if host in ("", "unix"):
        # the server's socket, in the file system or (Linux) the abstract namespace
        for address in (f"/tmp/.X11-unix/X{n}", f"\0/tmp/.X11-unix/X{n}"):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
                sock.settimeout(timeout)
                try:
                    sock.connect(address)
                    return True
                except OSError:
                    continue
        if host == "unix":
            return False
        host = "localhost"
    try:
        socket.create_connection((host, 6000 + n), timeout=timeout).close()
        return True
    except OSError:
        return False


def render_preview(path, result) -> None:
    """:func:`skeletor_studio.preview.render_preview`, imported only when asked for.

    Without an X display (a server, CI, or a ``DISPLAY`` no server answers
    at, as an ssh session without X forwarding has), VTK's default X window
    only prints a "bad X server connection" warning before it falls back;
    off-screen EGL is asked for up front instead, unless the user chose a
    window class.
    """
    if (sys.platform.startswith("linux") and not os.environ.get("WAYLAND_DISPLAY")
            and not _x_server_answers(os.environ.get("DISPLAY", ""))):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    from skeletor_core.errors import SkeletorError

    try:
        from .preview import render_preview as render
    except ImportError as exc:
        raise SkeletorError(f"--preview needs pyvista and VTK (pip install "
                            f"'skeletor-studio[app]'): {exc}") from None
    render(path, result)


def main(argv=None) -> int:
    try:
        # the core (numpy, scipy, trimesh) takes a second to import: a Ctrl-C in
        # that second is an interruption like any later one, not a traceback
        from skeletor_core.cli import main as core_main
    except KeyboardInterrupt:
        print("skeletor-rig: interrupted; no output was written", file=sys.stderr)
        return 130
    return core_main(argv, render_preview=render_preview)


if __name__ == "__main__":
    sys.exit(main())
