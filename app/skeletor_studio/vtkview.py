"""How the viewport's VTK frames reach the screen: a native window, or Qt compositing.

Two ways, the same scene and mouse handling:

* ``"native"`` (:class:`NativeView`, the default on X11): VTK draws straight
  into the viewport's own X window (VTK's classic ``QVTKRenderWindowInteractor``
  on a ``vtkXOpenGLRenderWindow``).  A frame is VTK's render and one buffer
  swap of the viewport's area; the rest of the window is not touched.
* ``"qt"`` (:class:`QtView`, every other platform, e.g. Wayland, where a
  native X window is not available): ``pyvistaqt.QtInteractor``, a
  ``QOpenGLWidget``.  VTK draws into a framebuffer that Qt then composites
  into the whole top-level window with OpenGL on every frame; under software
  OpenGL (a virtual display, a machine without a GPU) that compositing costs
  as much as drawing the scene.

``SKELETOR_STUDIO_VIEWPORT=native|qt`` overrides the choice (``auto``, the
default, takes ``native`` on the ``xcb`` platform when VTK has its X window).

Both give: ``widget`` (the QWidget that takes the mouse), ``render_window``,
``renderer`` (layer 0), ``render()`` (False when the window cannot be drawn
yet: not shown), ``image()`` and ``close()``.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

#: Qt's event for a change of a window's device pixel ratio (Qt 6.6 and later)
_DPR_CHANGE = getattr(QtCore.QEvent.Type, "DevicePixelRatioChange", None)

#: The environment variable that chooses the display path.
ENV_VAR = "SKELETOR_STUDIO_VIEWPORT"
CHOICES = ("auto", "native", "qt")


def _has_x_render_window() -> bool:
    try:
        from vtkmodules.vtkRenderingOpenGL2 import vtkXOpenGLRenderWindow  # noqa: F401
    except ImportError:
        return False
    return True


def choose_view(choice: str | None = None) -> str:
    """``"native"`` or ``"qt"``: the display path for this platform and ``choice``.

    Parameters
    ----------
    choice : {"auto", "native", "qt"}, optional
        Default: the ``SKELETOR_STUDIO_VIEWPORT`` environment variable, else
        ``"auto"`` (``"native"`` on X11 when VTK was built with X, else ``"qt"``).
    """
    from_env = choice is None
    if from_env:
        choice = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"
    if choice not in CHOICES:
        if not from_env:
            raise ValueError(f"choice must be one of {CHOICES}, got {choice!r}")
        # a typo in the environment must not stop the app from starting
        print(f"skeletor-studio: {ENV_VAR}={choice!r} is not one of {CHOICES}; "
              "using 'auto'", file=sys.stderr)
        choice = "auto"
    app = QtGui.QGuiApplication.instance()
    platform = app.platformName() if app is not None else ""
    native_ok = platform == "xcb" and _has_x_render_window()
    if choice == "native" and not native_ok:
        print(f"skeletor-studio: {ENV_VAR}=native needs X11 (Qt platform 'xcb', this is "
              f"{platform!r}); using 'qt'", file=sys.stderr)
        return "qt"
    if choice != "auto":
        return choice
    return "native" if native_ok else "qt"


def make_view(parent: QtWidgets.QWidget, choice: str | None = None):
    """A :class:`NativeView` or a :class:`QtView` in ``parent`` (see :func:`choose_view`)."""
    kind = choose_view(choice)
    return NativeView(parent) if kind == "native" else QtView(parent)


def _image_of(render_window) -> np.ndarray:
    """(H, W, 3) uint8 of the render window's last frame, top row first."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter

    grab = vtkWindowToImageFilter()
    grab.SetInput(render_window)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.ShouldRerenderOff()    # drawn just before (VTK's own re-render crashes here)
    grab.Update()
    data = grab.GetOutput()
    w, h, _ = data.GetDimensions()
    img = vtk_to_numpy(data.GetPointData().GetScalars()).reshape(h, w, -1)[..., :3]
    return np.ascontiguousarray(img[::-1])


class QtView:
    """``pyvistaqt.QtInteractor``: VTK's frames composited by Qt (any platform)."""

    name = "qt"

    def __init__(self, parent):
        from pyvistaqt import QtInteractor

        self.plotter = QtInteractor(parent, auto_update=False, lighting="none")
        self.widget = self.plotter
        self.render_window = self.plotter.ren_win
        self.renderer = self.plotter.renderer

    def render(self) -> bool:
        # pyvista draws nothing before the widget has been shown once
        if getattr(self.plotter, "_first_time", False):
            return False
        self.plotter.render()
        return True

    def image(self) -> np.ndarray:
        return np.asarray(self.plotter.screenshot(filename=None, return_img=True))[..., :3]

    def close(self) -> None:
        self.plotter.close()


def _qt_x_display() -> int:
    """The address of Qt's Xlib ``Display`` (0 when Qt is not on X11)."""
    app = QtGui.QGuiApplication.instance()
    try:
        native = app.nativeInterface() if app is not None else None
        return int(native.display()) if native is not None else 0
    except (AttributeError, TypeError, RuntimeError):
        return 0


def _native_widget_class():
    """VTK's classic Qt widget (a QWidget VTK draws into), with the widget's own pixel ratio."""
    import vtkmodules.qt

    if getattr(vtkmodules.qt, "PyQtImpl", None) is None:
        vtkmodules.qt.PyQtImpl = "PySide6"
    vtkmodules.qt.QVTKRWIBase = "QWidget"
    from vtkmodules.qt.QVTKRenderWindowInteractor import QVTKRenderWindowInteractor
    from vtkmodules.vtkRenderingCore import vtkRenderWindow

    class NativeWidget(QVTKRenderWindowInteractor):
        """The viewport's native window; VTK renders into it, Qt never paints it."""

        def __init__(self, parent, render_window):
            super().__init__(parent, rw=render_window)
            self._ready = False
            self._closed = False

        def _getPixelRatio(self):  # VTK's name: this widget's, not the cursor's screen's
            return float(self.devicePixelRatioF())

        def showEvent(self, ev):
            super().showEvent(ev)
            if not self._ready and not self._closed:
                self._ready = True
                self._Iren.Initialize()

        def paintEvent(self, ev):
            # an expose or resize: draw the scene again (nothing to draw once closed)
            if self._ready and not self._closed:
                self._Iren.Render()

        def resizeEvent(self, ev):
            # VTK's own handler rounds half to even (Python's round) where Qt sizes the
            # X window rounding half up: at a fractional scale the frame came out one
            # pixel short of the window
            if self._closed:
                return
            scale = self._getPixelRatio()
            w = math.floor(scale * self.width() + 0.5)
            h = math.floor(scale * self.height() + 0.5)
            self._RenderWindow.SetDPI(math.floor(72 * scale + 0.5))
            vtkRenderWindow.SetSize(self._RenderWindow, w, h)
            self._Iren.SetSize(w, h)
            self._Iren.ConfigureEvent()
            self.update()

        def event(self, ev):
            # moved to a screen of another scale: the logical size stays, the pixels change
            if ev.type() == _DPR_CHANGE and not self._closed:
                self.resizeEvent(None)
            return super().event(ev)

        def finalize(self):
            if not self._closed:
                self._closed = True
                self._RenderWindow.Finalize()

        def closeEvent(self, ev):
            self.finalize()

    return NativeWidget


class NativeView:
    """VTK draws straight into the viewport's own X window (no Qt compositing)."""

    name = "native"

    def __init__(self, parent):
        import vtkmodules.vtkInteractionStyle  # noqa: F401 (the interactor styles)
        from vtkmodules.vtkInteractionStyle import vtkInteractorStyleTrackballCamera
        from vtkmodules.vtkRenderingCore import vtkRenderer
        from vtkmodules.vtkRenderingOpenGL2 import vtkXOpenGLRenderWindow

        self.render_window = vtkXOpenGLRenderWindow()
        display = _qt_x_display()
        if display:
            # Qt's own X connection: VTK would open one of its own and never close it,
            # so a script that stops its X server before it exits would die of it
            self.render_window.SetDisplayId(f"_{display:016x}_p_void")
        self.widget = _native_widget_class()(parent, self.render_window)
        self.renderer = vtkRenderer()
        self.render_window.AddRenderer(self.renderer)
        self.interactor = self.render_window.GetInteractor()
        self._style = vtkInteractorStyleTrackballCamera()
        self.interactor.SetInteractorStyle(self._style)

    def render(self) -> bool:
        widget = self.widget
        if not (widget._ready and not widget._closed and widget.isVisible()):
            return False
        self.render_window.Render()
        return True

    def image(self) -> np.ndarray:
        if not self.widget._closed:
            self.render_window.Render()
        return _image_of(self.render_window)

    def close(self) -> None:
        self.widget.finalize()


__all__ = ["CHOICES", "ENV_VAR", "NativeView", "QtView", "choose_view", "make_view"]
