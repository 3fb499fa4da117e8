"""``skeletor-studio [MESH] [--sketch SESSION]``: start the desktop app.

With no argument it opens the bundled mannequin, so a first-time user has
something to draw on.  MESH may also be a sketch session (it names its mesh)
or a rigged .glb (to pose it again).
"""

from __future__ import annotations

import argparse
import sys
from importlib import resources


def resource(name: str) -> str:
    """The path of a bundled file (package data of ``skeletor_studio.resources``).

    An installed package keeps its data as plain files, so the path is used
    directly; a zipped one has it extracted once for the life of the process.
    """
    entry = resources.files("skeletor_studio.resources") / name
    if isinstance(entry, __import__("pathlib").Path):
        return str(entry)
    import atexit
    from contextlib import ExitStack

    stack = ExitStack()
    atexit.register(stack.close)
    return str(stack.enter_context(resources.as_file(entry)))


#: The model the app opens when it is given none.
DEFAULT_MESH = resource("mannequin.obj")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="skeletor-studio",
        description="Sketch strokes on a 3D character, get a rig, pose it, export it.")
    p.add_argument("mesh", nargs="?", help="a mesh (OBJ, PLY, STL, OFF, glTF), a sketch "
                                           "session or a rigged .glb; default: the bundled "
                                           "mannequin")
    p.add_argument("--sketch", help="a sketch session (skeletor-sketch/1) to open on MESH")
    p.add_argument("--check", action="store_true",
                   help="open the window and the files, print what opened and quit "
                        "(exit status 0 when a mesh is open): checks an installation")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    return p


def _version() -> str:
    from skeletor_core import __version__

    return __version__


def make_window(mesh: str | None = None, sketch: str | None = None, settings=None):
    """Create the window and open the files (:func:`main` minus the event loop).

    A file that does not open leaves the window up with the error shown (and
    the default model, when nothing else could be opened).
    """
    from .settings import Settings
    from .window import MainWindow

    window = MainWindow(settings=settings or Settings())
    c = window.controller
    if mesh:
        c.open_any(mesh)
    if sketch:
        # with MESH given the strokes go on it; alone, the session opens the mesh it names
        c.open_sketch(sketch, on_current_mesh=c.mesh is not None)
    if c.mesh is None:
        c.open_mesh(DEFAULT_MESH)
    return window


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from PySide6 import QtCore, QtWidgets

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    app.setApplicationName("Skeletor Studio")
    app.setOrganizationName("Skeletor")
    window = make_window(args.mesh, args.sketch)
    window.show()
    if args.check:
        return _check(app, window)
    # unsaved strokes from a crash or an unsaved quit: offered once the window is up
    QtCore.QTimer.singleShot(0, window.offer_recovery)
    return app.exec()


def _check(app, window) -> int:
    """Draw the window for two seconds and print what is open; 0 when a mesh is."""
    import time

    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        app.processEvents()
    c = window.controller
    mesh = c.mesh
    ok = mesh is not None
    print(f"{window.windowTitle()}: " + (f"{mesh.n_vertices} vertices, {mesh.n_faces} faces"
                                         if ok else "no mesh open"))
    window.close()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
