"""``skeletor-studio [MESH] [--sketch SESSION]``: start the desktop app.

With no argument it opens the bundled mannequin, so a first-time user has
something to draw on.  MESH may also be a sketch session (it names its mesh)
or a rigged .glb (to pose it again).
"""

from __future__ import annotations

import argparse
import os
import sys

DEFAULT_MESH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            "resources", "mannequin.obj")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="skeletor-studio",
        description="Sketch strokes on a 3D character, get a rig, pose it, export it.")
    p.add_argument("mesh", nargs="?", help="a mesh (OBJ, PLY, STL, OFF, glTF), a sketch "
                                           "session or a rigged .glb; default: the bundled "
                                           "mannequin")
    p.add_argument("--sketch", help="a sketch session (skeletor-sketch/1) to open on MESH")
    return p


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
        c.open_sketch(sketch, on_current_mesh=c.session is not None)
    if c.session is None:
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
    # unsaved strokes from a crash or an unsaved quit: offered once the window is up
    QtCore.QTimer.singleShot(0, window.offer_recovery)
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())
