"""The installed ``skeletor-rig`` command: the core's headless rigger plus ``--preview``.

:func:`skeletor_core.cli.main` does the rigging; this wrapper only hands it
the app's off-screen renderer, so the core never imports the GUI package.
Rendering needs the ``app`` extra (pyvista, VTK); without it every other
option still works and ``--preview`` says what to install.
"""

from __future__ import annotations

import os
import sys


def render_preview(path, result) -> None:
    """:func:`skeletor_studio.preview.render_preview`, imported only when asked for.

    Without an X display (a server, CI), VTK's default X window only prints a
    "bad X server connection" warning before it falls back; off-screen EGL is
    asked for up front instead, unless the user chose a window class.
    """
    if (sys.platform.startswith("linux") and not os.environ.get("DISPLAY")
            and not os.environ.get("WAYLAND_DISPLAY")):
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
