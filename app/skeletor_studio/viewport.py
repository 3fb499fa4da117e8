"""The 3D viewport: a VTK view (:mod:`app.vtkview`) with the scene and the mouse modes.

The scene has two layers.  Layer 0 holds what lies on the surface (the mesh,
its wireframe, the strokes painted on it); layer 1, drawn over it with its
own depth buffer, holds what lies inside the mesh (sketched and reference
bones, the skeleton's bones and joints) and the live stroke, so the rig is
always visible through the skin.

Mouse modes (:class:`Mode`):

* Navigate: VTK's trackball camera (left turns, middle pans, right and the
  wheel zoom).
* Sketch: a left drag draws a stroke (a 2D overlay while drawing; on release
  :attr:`Viewport.stroke_finished` carries its points and the camera it was
  drawn under); a left click without a drag is a tap (:attr:`Viewport.tapped`,
  a joint edit); right drag turns the model, middle drag pans, wheel zooms.
* Pose: hovering and a left drag go to :attr:`Viewport.pose_handler`; a left
  drag that does not start on a bone turns the model; right, middle and wheel
  as in Sketch mode.
* Edit joints: hovering, a left drag and a right click go to
  :attr:`Viewport.edit_handler` (the joints' handles: drag to move, right
  click to remove); a left drag that does not start on a handle, or a right
  drag, turns the model.

Stroke points are in render-window pixels, origin top-left, y down, and the
recorded camera's ``window_size`` is the render window's size in the same
pixels (Qt's logical pixels times the device pixel ratio), exactly as
``spec/sketch-format.md`` asks.
"""

from __future__ import annotations

import enum
import time
import traceback

import numpy as np
import pyvista as pv
from PySide6 import QtCore, QtGui
from PySide6.QtCore import QEvent, Qt
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkRenderingCore import (
    vtkActor,
    vtkActor2D,
    vtkCoordinate,
    vtkLight,
    vtkPolyDataMapper,
    vtkPolyDataMapper2D,
    vtkRenderer,
)

from skeletor_core.types import Camera, Mesh

from . import colors
from .vtkview import make_view

#: What the display toggles switch, in panel order.
LAYERS = ("mesh", "wireframe", "parts", "bones", "joints", "nodes", "strokes",
          "sketched_bones", "reference_bones")
LAYER_LABELS = {
    "mesh": "Mesh", "wireframe": "Wireframe", "parts": "Parts", "bones": "Bones",
    "joints": "Joints", "nodes": "Bone nodes", "strokes": "Strokes",
    "sketched_bones": "Sketched bones", "reference_bones": "Reference bones",
}


class Mode(str, enum.Enum):
    NAVIGATE = "navigate"
    SKETCH = "sketch"
    POSE = "pose"
    EDIT = "edit"


def camera_from_vtk(vtk_camera, window_size) -> Camera:
    """A :class:`Camera` with the VTK camera's semantics and the window size in pixels."""
    return Camera(
        position=vtk_camera.GetPosition(),
        focal_point=vtk_camera.GetFocalPoint(),
        view_up=vtk_camera.GetViewUp(),
        parallel_projection=bool(vtk_camera.GetParallelProjection()),
        parallel_scale=vtk_camera.GetParallelScale(),
        view_angle=vtk_camera.GetViewAngle(),
        window_size=tuple(int(v) for v in window_size),
    )


def event_pixels(pos: QtCore.QPointF, device_pixel_ratio: float) -> np.ndarray:
    """A Qt mouse position (logical pixels) as render-window pixels, origin top-left."""
    return np.array([pos.x() * device_pixel_ratio, pos.y() * device_pixel_ratio])


def _polylines(polylines, cell_rgb=None) -> pv.PolyData:
    """One line cell per polyline (each (N, 3), N >= 2), with optional uint8 cell colours."""
    polylines = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in polylines]
    polylines = [p for p in polylines if len(p) >= 2]
    poly = pv.PolyData()
    if not polylines:
        return poly
    points = np.concatenate(polylines)
    sizes = np.array([len(p) for p in polylines])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    cells = np.concatenate([np.concatenate([[n], np.arange(s, s + n)])
                            for s, n in zip(starts, sizes)])
    poly = pv.PolyData(points, lines=cells.astype(np.int64))
    if cell_rgb is not None:
        poly.cell_data["rgb"] = colors.to_uint8(cell_rgb).reshape(-1, 3)
    return poly


def vertex_face_incidence(n_vertices: int, faces: np.ndarray):
    """(V, F) sparse 0/1 matrix: which faces each vertex belongs to."""
    from scipy.sparse import csr_matrix

    f = np.asarray(faces)
    rows = f.ravel()
    cols = np.repeat(np.arange(len(f)), 3)
    return csr_matrix((np.ones(len(rows), np.float32), (rows, cols)),
                      shape=(n_vertices, len(f)))


def signed_volume(mesh: Mesh) -> float:
    """Volume enclosed by a closed mesh, positive when its faces wind outward."""
    v = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) float32: each face's edge cross product (twice its area times its normal)."""
    v = np.asarray(vertices, dtype=np.float32)
    a = v[faces[:, 0]]
    return np.cross(v[faces[:, 1]] - a, v[faces[:, 2]] - a)


def normalise_rows(rows: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero), float32."""
    rows = np.asarray(rows, dtype=np.float32)
    length = np.linalg.norm(rows, axis=1, keepdims=True)
    return np.divide(rows, length, out=np.zeros_like(rows), where=length > 0)


class _Layer:
    """One actor with its mapper and data."""

    def __init__(self, renderer, actor=None):
        self.renderer = renderer
        self.mapper = vtkPolyDataMapper()
        self.actor = actor or vtkActor()
        self.actor.SetMapper(self.mapper)
        self.actor.SetPickable(False)
        renderer.AddActor(self.actor)
        self.data = pv.PolyData()
        self.mapper.SetInputData(self.data)

    def set_data(self, data: pv.PolyData, rgb: str | None = None, point_rgb: bool = False):
        self.data = data
        self.mapper.SetInputData(data)
        if rgb and data.n_cells and (rgb in data.cell_data or rgb in data.point_data):
            self.mapper.SetScalarVisibility(True)
            self.mapper.SetColorModeToDirectScalars()
            if point_rgb:
                self.mapper.SetScalarModeToUsePointFieldData()
            else:
                self.mapper.SetScalarModeToUseCellFieldData()
            self.mapper.SelectColorArray(rgb)
        else:
            self.mapper.SetScalarVisibility(False)

    @property
    def prop(self):
        return self.actor.GetProperty()


def decode_image(data: bytes) -> np.ndarray | None:
    """(H, W, 4) uint8 RGBA of encoded image bytes (PNG, JPEG...), top row first; None if Qt
    cannot read them."""
    from PySide6.QtGui import QImage

    img = QImage.fromData(bytes(data))
    if img.isNull():
        return None
    img = img.convertToFormat(QImage.Format_RGBA8888)
    h, w = img.height(), img.width()
    buf = np.frombuffer(img.constBits(), dtype=np.uint8, count=img.sizeInBytes())
    return buf.reshape(h, img.bytesPerLine())[:, :4 * w].reshape(h, w, 4).copy()


def _linear_to_srgb(c) -> np.ndarray:
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


class _Look:
    """The model's own look: one textured actor per primitive of its file (the Mesh layer).

    Each primitive keeps the file's vertices (split along UV and normal
    seams); when the welded mesh is posed, each file vertex follows the
    welded vertex it became (``rows``), and its own normal turns with the
    welded normal there, so hard edges stay hard.
    """

    def __init__(self, renderer, scene, vertex_map, welded_normals):
        self.renderer = renderer
        self.layers = []
        offsets = scene.offsets
        textures = {}
        for k, prim in enumerate(scene.primitives):
            rows = np.asarray(vertex_map[offsets[k]:offsets[k + 1]], dtype=np.int64)
            poly = pv.PolyData.from_regular_faces(prim.positions.astype(np.float32),
                                                  np.asarray(prim.faces))
            rest_n = (np.asarray(prim.normals, dtype=np.float64) if prim.normals is not None
                      else welded_normals[rows])
            arr = numpy_to_vtk(rest_n.astype(np.float32), deep=True)
            arr.SetName("Normals")
            poly.GetPointData().SetNormals(arr)
            layer = _Layer(renderer)
            layer.mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(1.0, 1.0)
            prop = layer.prop
            prop.SetInterpolationToGouraud()
            prop.SetAmbient(0.18)
            prop.SetDiffuse(0.82)
            prop.SetSpecular(0.0)
            material = scene.materials[prim.material] if prim.material is not None and \
                prim.material < len(scene.materials) else {}
            pbr = material.get("pbrMetallicRoughness", {}) if isinstance(material, dict) else {}
            factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])
            texture = None
            ref = pbr.get("baseColorTexture")
            if isinstance(ref, dict) and prim.uvs:
                texture = self._texture(scene, ref, textures)
            if texture is not None:
                uv = np.asarray(prim.uvs[min(int(ref.get("texCoord", 0)), len(prim.uvs) - 1)])
                # glTF's UV origin is the image's top-left, VTK's its bottom-left
                poly.active_texture_coordinates = np.stack([uv[:, 0], 1.0 - uv[:, 1]],
                                                           axis=1).astype(np.float32)
                layer.actor.SetTexture(texture)
                prop.SetColor(*_linear_to_srgb(factor[:3]))
            elif prim.colours is not None:
                rgb = _linear_to_srgb(prim.colours[:, :3] * np.asarray(factor[:3]))
                poly.point_data["rgb"] = (rgb * 255).round().astype(np.uint8)
            else:
                prop.SetColor(*(_linear_to_srgb(factor[:3]) if material else colors.MESH_COLOUR))
            layer.set_data(poly, "rgb" if "rgb" in poly.point_data else None, point_rgb=True)
            if material.get("doubleSided") is False and texture is not None:
                prop.SetBackfaceCulling(False)
            self.layers.append((layer, rows, rest_n, poly, arr))

    @staticmethod
    def _texture(scene, ref, cache):
        index = ref.get("index")
        if not isinstance(index, int) or not 0 <= index < len(scene.textures):
            return None
        source = scene.textures[index].get("source")
        if not isinstance(source, int) or not 0 <= source < len(scene.images):
            return None
        if source not in cache:
            rgba = decode_image(scene.images[source].data)
            tex = None
            if rgba is not None:
                tex = pv.Texture(rgba)  # top row first: pyvista turns it into VTK's order
                tex.SetRepeat(True)
                tex.SetInterpolate(True)
                if hasattr(tex, "SetUseSRGBColorSpace"):
                    tex.SetUseSRGBColorSpace(True)
            cache[source] = tex
        return cache[source]

    def move(self, welded: np.ndarray, turn_normals) -> None:
        """Follow the welded mesh: positions, and normals turned by ``turn_normals(rows, n)``."""
        for _layer, rows, rest_n, poly, arr in self.layers:
            view = vtk_to_numpy(poly.GetPoints().GetData())
            view[:] = welded[rows]
            vtk_to_numpy(arr)[:] = turn_normals(rows, rest_n)
            poly.GetPoints().GetData().Modified()
            poly.GetPoints().Modified()
            arr.Modified()
            poly.Modified()

    def set_visible(self, on: bool) -> None:
        for layer, *_ in self.layers:
            layer.actor.SetVisibility(on)

    def remove(self) -> None:
        for layer, *_ in self.layers:
            self.renderer.RemoveActor(layer.actor)
        self.layers = []


class Viewport(QtCore.QObject):
    """The scene and the mouse modes over one VTK view (:func:`app.vtkview.make_view`).

    Parameters
    ----------
    parent : QWidget
        The widget that will hold :attr:`widget`.
    """

    #: Emitted on the release of a stroke: ``(points (N, 2) pixels, Camera)``.
    stroke_finished = QtCore.Signal(object, object)
    #: Emitted when a left click in Sketch mode drew no stroke (a tap): ``(pixel (2,),
    #: Camera)``.
    tapped = QtCore.Signal(object, object)
    #: Emitted when the mode changes (its value).
    mode_changed = QtCore.Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.view = make_view(parent)
        self.widget = self.view.widget
        self.widget.setMouseTracking(True)
        self.widget.setFocusPolicy(Qt.StrongFocus)
        self.widget.setMinimumSize(320, 240)
        # dropped files go to the window (pyvistaqt would add them to the scene)
        self.widget.setAcceptDrops(False)
        self.render_window = self.view.render_window
        self.renderer = self.view.renderer
        self.renderer.SetBackground(*colors.BACKGROUND_BOTTOM)
        self.renderer.SetBackground2(*colors.BACKGROUND_TOP)
        self.renderer.GradientBackgroundOn()
        self.renderer.AutomaticLightCreationOff()
        self.renderer.RemoveAllLights()
        light = vtkLight()
        light.SetLightTypeToHeadlight()
        light.SetIntensity(0.9)
        self.renderer.AddLight(light)
        # layer 1: drawn over the mesh with its own depth buffer
        self.render_window.SetNumberOfLayers(2)
        self.overlay = vtkRenderer()
        self.overlay.SetLayer(1)
        self.overlay.SetInteractive(False)
        self.overlay.SetActiveCamera(self.renderer.GetActiveCamera())
        self.render_window.AddRenderer(self.overlay)
        self.render_window.AddObserver("StartEvent", self._sync_overlay_camera)
        # no frustum culling: it recomputes the bounds of every actor each frame (all
        # the cells of the posed mesh) to skip what is off screen, and the scene is a
        # handful of actors that are all in view
        for ren in (self.renderer, self.overlay):
            ren.GetCullers().RemoveAllItems()

        self._mode = Mode.NAVIGATE
        self._render_pending = False
        self._closed = False
        self._checked_gl = False
        self.software_gl = False
        self.frames = 0
        self.last_frame_s = 0.0
        self.pose_handler = None
        #: Edit joints mode's handles: an object with ``hover``, ``press``, ``move``,
        #: ``release`` and ``remove`` taking a pixel (``press`` and ``remove`` say whether
        #: a handle was hit)
        self.edit_handler = None
        self._frame_hooks = []
        self._visible = dict.fromkeys(LAYERS, True)
        self._visible["wireframe"] = False
        # the skeleton shown is the animator's: its articulation joints (the export's)
        self._visible["nodes"] = False
        self._mesh: Mesh | None = None
        self._joint_split = None
        self._has_parts = False
        self._check_rgb = None      # (V, 3) uint8: the deformation check's mesh colours
        self._check_joint_rgb = None  # (J, 3) uint8: and its joint colours
        self._look = None           # the model's own look (_Look), when its file has one
        self._rest_normals = None
        self._sketching = None      # dict while a stroke is drawn
        #: In mirror mode, ``mirror_hits(pixels (N, 2), camera) -> (N, 3)``: the mirror
        #: image of each pixel's surface point (NaN where it misses), drawn live beside
        #: the stroke (:func:`skeletor_core.mirror.mirrored_hits`); None: no mirror image
        self.mirror_hits = None
        self._posing = False        # a left drag on a bone is in progress
        self._editing = False       # a left drag on a joint's handle is in progress
        self._forwarded_left = False

        r0, r1 = self.renderer, self.overlay
        self.surface = _Layer(r0)
        self.surface.mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(1.0, 1.0)
        p = self.surface.prop
        p.SetColor(*colors.MESH_COLOUR)
        p.SetInterpolationToGouraud()
        p.SetAmbient(0.18)
        p.SetDiffuse(0.82)
        p.SetSpecular(0.0)
        self.wireframe = _Layer(r0)
        p = self.wireframe.prop
        p.SetRepresentationToWireframe()
        p.SetColor(*colors.WIREFRAME_COLOUR)
        p.SetLighting(False)
        self.strokes = self._line_layer(r0, 3.0, colors.STROKE_COLOUR)
        self.sketched = self._line_layer(r1, 4.0)
        self.reference = self._line_layer(r1, 9.0)
        self.bones = self._line_layer(r1, 6.0)
        self.joints = _Layer(r1)      # articulation joints
        p = self.joints.prop
        p.SetRenderPointsAsSpheres(True)
        p.SetPointSize(12.0 * self.device_pixel_ratio)
        self.nodes = _Layer(r1)       # interior bone nodes: smaller
        p = self.nodes.prop
        p.SetRenderPointsAsSpheres(True)
        p.SetPointSize(6.0 * self.device_pixel_ratio)
        self.live = self._live_layer()

        self.widget.installEventFilter(self)

    # ------------------------------------------------------------------ setup
    def _line_layer(self, renderer, width: float, colour=None) -> _Layer:
        layer = _Layer(renderer)
        p = layer.prop
        p.SetRenderLinesAsTubes(True)
        p.SetLineWidth(width * self.device_pixel_ratio)
        if colour is not None:
            p.SetColor(*colour)
        return layer

    def _live_layer(self):
        self._live_data = pv.PolyData()
        mapper = vtkPolyDataMapper2D()
        coord = vtkCoordinate()
        coord.SetCoordinateSystemToDisplay()
        mapper.SetTransformCoordinate(coord)
        mapper.SetInputData(self._live_data)
        actor = vtkActor2D()
        actor.SetMapper(mapper)
        actor.GetProperty().SetColor(*colors.LIVE_STROKE_COLOUR)
        actor.GetProperty().SetLineWidth(3.0 * self.device_pixel_ratio)
        self.overlay.AddViewProp(actor)
        self._live_mapper = mapper
        return actor

    def _sync_overlay_camera(self, *_):
        cam = self.renderer.GetActiveCamera()
        if self.overlay.GetActiveCamera() is not cam:
            self.overlay.SetActiveCamera(cam)

    @property
    def backend(self) -> str:
        """How frames reach the screen: ``"native"`` or ``"qt"`` (:mod:`app.vtkview`)."""
        return self.view.name

    @property
    def device_pixel_ratio(self) -> float:
        return float(self.widget.devicePixelRatioF())

    def close(self):
        if self._closed:
            return
        self._closed = True
        self.widget.removeEventFilter(self)
        self.view.close()

    # ------------------------------------------------------------------ camera
    def camera(self) -> Camera:
        """The current view as the sketch format records it."""
        return camera_from_vtk(self.renderer.GetActiveCamera(), self.render_window.GetSize())

    def set_camera(self, camera: Camera) -> None:
        """Show the view of ``camera`` (its window size is not changed)."""
        cam = self.renderer.GetActiveCamera()
        cam.SetPosition(*camera.position)
        cam.SetFocalPoint(*camera.focal_point)
        cam.SetViewUp(*camera.view_up)
        cam.SetParallelProjection(bool(camera.parallel_projection))
        cam.SetParallelScale(camera.parallel_scale)
        cam.SetViewAngle(camera.view_angle)
        self.renderer.ResetCameraClippingRange()
        self.render()

    def reset_view(self) -> None:
        """The front view of the model: looking along -z, y up, orthographic, fitted."""
        if self._mesh is None:
            return
        lo, hi = self._mesh.bounds
        centre = 0.5 * (lo + hi)
        size = hi - lo
        w, h = self.render_window.GetSize()
        aspect = w / h if min(w, h) >= 50 else 1.0  # not laid out yet: refit when shown
        scale = 0.56 * max(size[1], size[0] / max(aspect, 1e-6), 1e-9)
        dist = 2.0 * self._mesh.scale + 1e-9
        cam = self.renderer.GetActiveCamera()
        cam.SetFocalPoint(*centre)
        cam.SetPosition(*(centre + np.array([0.0, 0.0, dist])))
        cam.SetViewUp(0.0, 1.0, 0.0)
        cam.SetParallelProjection(True)
        cam.SetParallelScale(scale)
        cam.SetViewAngle(30.0)
        self.renderer.ResetCameraClippingRange()
        self.render()

    def turn(self, azimuth_deg: float = 0.0, elevation_deg: float = 0.0) -> None:
        """Turn the camera about the focal point (as a right drag would)."""
        cam = self.renderer.GetActiveCamera()
        cam.Azimuth(azimuth_deg)
        cam.Elevation(elevation_deg)
        cam.OrthogonalizeViewUp()
        self.renderer.ResetCameraClippingRange()
        self.render()

    # ------------------------------------------------------------------ mode
    @property
    def mode(self) -> Mode:
        return self._mode

    def set_mode(self, mode) -> None:
        mode = Mode(mode)
        if mode == self._mode:
            return
        self._cancel_sketch()
        self._mode = mode
        cursor = {Mode.NAVIGATE: Qt.OpenHandCursor, Mode.SKETCH: Qt.CrossCursor,
                  Mode.POSE: Qt.PointingHandCursor, Mode.EDIT: Qt.SizeAllCursor}[mode]
        self.widget.setCursor(cursor)
        self.mode_changed.emit(mode.value)

    # ------------------------------------------------------------------ scene
    def render(self) -> None:
        """Ask for a frame: drawn once when the event loop is next idle (changes merge)."""
        if not self._render_pending:
            self._render_pending = True
            QtCore.QTimer.singleShot(0, self._deferred_render)

    @property
    def render_pending(self) -> bool:
        """True while a frame has been asked for and not drawn yet."""
        return self._render_pending

    def add_frame_hook(self, hook) -> None:
        """Call ``hook()`` before each frame is drawn, to bring the scene up to date.

        Mouse drags use it to do their work once per frame with the latest
        mouse position, however many moves arrived since the last frame.
        """
        self._frame_hooks.append(hook)

    def _deferred_render(self):
        if self._render_pending:
            self.render_now()

    def render_now(self) -> None:
        """Bring the scene up to date (the frame hooks) and draw a frame now."""
        if self._closed:
            self._render_pending = False
            return
        for hook in list(self._frame_hooks):
            try:
                hook()
            except Exception:  # noqa: BLE001 (a broken hook must not stop the drawing)
                traceback.print_exc()
        self._render_pending = False
        t0 = time.perf_counter()
        if not self.view.render():
            return  # not shown yet: the first paint draws it
        if not self._checked_gl:
            self._checked_gl = True
            self._adapt_to_gl()
        self.frames += 1
        self.last_frame_s = time.perf_counter() - t0

    def _adapt_to_gl(self):
        """Software OpenGL (llvmpipe, a virtual display): drop multisampling, 3x faster."""
        try:
            caps = self.render_window.ReportCapabilities() or ""
        except Exception:  # noqa: BLE001 (not every backend reports)
            caps = ""
        self.software_gl = any(k in caps.lower() for k in ("llvmpipe", "softpipe", "swrast"))
        if self.software_gl and self.render_window.GetMultiSamples() > 0:
            self.render_window.SetMultiSamples(0)
            self.view.render()

    def set_mesh(self, mesh: Mesh, reset_view: bool = True) -> None:
        """Show a new mesh (rest positions); clears parts, bones and strokes."""
        self._mesh = mesh
        self._incidence = vertex_face_incidence(mesh.n_vertices, mesh.faces)
        self._shown = np.array(mesh.vertices, dtype=np.float64)
        self._cross = face_cross(self._shown, mesh.faces)
        self._moved_cache = None
        self._normals = normalise_rows(np.asarray(self._incidence @ self._cross))
        # a closed surface facing outward never shows its back faces: skip drawing them
        # (a quarter of the frame on software GL); open or inside-out meshes keep both sides
        self.surface.prop.SetBackfaceCulling(bool(mesh.is_watertight and
                                                  signed_volume(mesh) > 0))
        self._build_surface(None, 0)
        self._has_parts = False
        self._rest_normals = self._normals.copy()
        if self._look is not None:
            self._look.remove()
            self._look = None
        for layer in (self.strokes, self.sketched, self.reference, self.bones, self.joints,
                      self.nodes):
            layer.set_data(pv.PolyData())
        self._joint_split = None
        self._apply_visibility()
        if reset_view:
            self.reset_view()
        else:
            self.render()

    def set_look(self, scene, vertex_map) -> None:
        """Show the model's own look (textures, materials, colours) as the Mesh layer.

        ``scene`` is the file's :class:`~skeletor_core.io.scene.Scene` and
        ``vertex_map`` its vertices' welded vertices (``LoadedMesh``); a file
        without textures, materials or colours keeps the plain surface.
        """
        if self._look is not None:
            self._look.remove()
            self._look = None
        has_look = scene is not None and vertex_map is not None and (
            scene.images or scene.materials or any(p.colours is not None
                                                   for p in scene.primitives))
        if has_look and self._mesh is not None:
            self._look = _Look(self.renderer, scene, vertex_map, self._rest_normals)
            self._look.move(self._shown, lambda rows, n: n)
        self._apply_visibility()
        self.render()

    @property
    def has_look(self) -> bool:
        return self._look is not None

    def _turn_normals(self, rows: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """``rest`` normals of file vertices turned as their welded vertices' normals turned."""
        a = self._rest_normals[rows]
        b = self._normals[rows]
        axis = np.cross(a, b)
        s = np.linalg.norm(axis, axis=1, keepdims=True)
        c = np.sum(a * b, axis=1, keepdims=True)
        k = np.divide(axis, s, out=np.zeros_like(axis), where=s > 1e-12)
        # Rodrigues: n c + (k x n) s + k (k . n)(1 - c)
        return (rest * c + np.cross(k, rest) * s +
                k * np.sum(k * rest, axis=1, keepdims=True) * (1.0 - c)).astype(np.float32)

    def _build_surface(self, face_labels, count: int) -> None:
        """The surface's polydata, split along part boundaries when parts are coloured.

        Part colours are per-vertex colours of a mesh whose vertices are
        duplicated where parts meet, so each face is one solid colour.  (VTK's
        per-cell colours rebuild the whole vertex buffer on every change of
        the points, which halves the frame rate while posing.)  Normals are
        those of the original mesh, so shading has no seams.
        """
        mesh = self._mesh
        if face_labels is None:
            index = np.arange(mesh.n_vertices)
            faces = np.array(mesh.faces)
            rgb = None
        else:
            labels = np.asarray(face_labels, dtype=np.int64)
            corner_keys = mesh.faces * count + labels[:, None]
            keys, inverse = np.unique(corner_keys.ravel(), return_inverse=True)
            index = keys // count
            faces = inverse.reshape(-1, 3)
            rgb = colors.to_uint8(colors.part_palette(max(count, 1)))[keys % count]
        self._index = index
        self._identity_index = face_labels is None
        # float32 as drawn: the points go to the GPU without a conversion pass
        poly = pv.PolyData.from_regular_faces(self._shown[index].astype(np.float32), faces)
        arr = numpy_to_vtk(self._normals[index], deep=True)
        arr.SetName("Normals")
        poly.GetPointData().SetNormals(arr)
        if rgb is not None:
            poly.point_data["parts"] = rgb
        if self._check_rgb is not None and len(self._check_rgb) == mesh.n_vertices:
            poly.point_data["check"] = self._check_rgb[index]
        self._poly = poly
        # views of the VTK arrays, written in place when vertices move
        self._points_vtk = poly.GetPoints()
        self._points_data = self._points_vtk.GetData()
        self._points_view = vtk_to_numpy(self._points_data)
        self._normals_vtk = arr
        self._normals_view = vtk_to_numpy(arr)
        self._moved_cache = None
        self.surface.set_data(poly)
        self.wireframe.set_data(poly)

    def _rows_of(self, vertices: np.ndarray) -> np.ndarray:
        """The rows of the drawn polydata that show the mesh vertices ``vertices``."""
        if self._identity_index:
            return vertices
        mask = np.zeros(self._mesh.n_vertices, dtype=bool)
        mask[vertices] = True
        return np.flatnonzero(mask[self._index])

    def set_vertices(self, vertices: np.ndarray, render: bool = True) -> None:
        """Move the mesh's vertices (posing); normals follow.

        Parameters
        ----------
        vertices : (V, 3) float64
            In the mesh's vertex order.
        """
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.shape != self._shown.shape:
            raise ValueError(f"vertices must have shape {self._shown.shape}, "
                             f"got {vertices.shape}")
        faces = self._mesh.faces
        moved = np.flatnonzero(np.any(vertices != self._shown, axis=1))
        if len(moved) == 0:
            if render:
                self.render()
            return
        index = self._index
        if len(moved) > len(vertices) // 3:
            self._cross = face_cross(vertices, faces)
            self._normals = normalise_rows(np.asarray(self._incidence @ self._cross))
            self._shown[:] = vertices
            self._points_view[:] = vertices[index]
            self._normals_view[:] = self._normals[index]
        else:
            # posing moves a limb: only the moved vertices and the normals around them
            # change (a drag moves the same vertices every frame: their neighbourhood
            # and its rows in the drawn polydata are kept)
            cached = self._moved_cache
            if cached is None or not np.array_equal(cached[0], moved):
                touched = np.unique(self._incidence[moved].indices)
                around = np.unique(faces[touched])
                rows_moved = self._rows_of(moved)
                rows_around = self._rows_of(around)
                cached = (moved, touched, around, self._incidence[around], rows_moved,
                          index[rows_moved], rows_around, index[rows_around])
                self._moved_cache = cached
            _, touched, around, inc_around, rows_m, src_m, rows_a, src_a = cached
            self._cross[touched] = face_cross(vertices, faces[touched])
            self._normals[around] = normalise_rows(np.asarray(inc_around @ self._cross))
            self._shown[moved] = vertices[moved]
            self._points_view[rows_m] = vertices[src_m]
            self._normals_view[rows_a] = self._normals[src_a]
        self._points_data.Modified()
        self._points_vtk.Modified()
        self._normals_vtk.Modified()
        self._poly.Modified()
        if self._look is not None:
            self._look.move(self._shown, self._turn_normals)
        if render:
            self.render()

    def mesh_vertices(self) -> np.ndarray:
        """(V, 3) float64: the vertex positions shown, in the mesh's order."""
        return self._shown.copy()

    def set_parts(self, face_labels, count: int) -> None:
        """Colour faces by part (``None`` to clear)."""
        self._has_parts = face_labels is not None
        self._build_surface(face_labels, count)
        self._apply_visibility()
        self.render()

    def _poly_arrays(self):
        poly = getattr(self, "_poly", None)
        return () if poly is None else poly.point_data.keys()

    def set_check(self, vertex_rgb=None, joint_rgb=None) -> None:
        """Colour the mesh and the joints by the deformation check (``None``: clear).

        Parameters
        ----------
        vertex_rgb : (V, 3) float, optional
            sRGB in 0..1 per mesh vertex.
        joint_rgb : (J, 3) float, optional
            sRGB in 0..1 per joint of the skeleton shown.
        """
        self._check_rgb = None if vertex_rgb is None else colors.to_uint8(vertex_rgb)
        self._check_joint_rgb = None if joint_rgb is None else colors.to_uint8(joint_rgb)
        if self._mesh is not None:
            poly = self._poly
            if self._check_rgb is not None and len(self._check_rgb) == self._mesh.n_vertices:
                poly.point_data["check"] = self._check_rgb[self._index]
            elif "check" in poly.point_data:
                poly.point_data.remove("check")
        self._colour_joints()
        self._apply_visibility()
        self.render()

    def _colour_joints(self) -> None:
        """The joints layer's colours: the check's when it is shown, else by kind."""
        split = self._joint_split
        if split is None or not len(split[0]):
            return
        data = self.joints.data
        if "rgb" not in data.point_data or data.n_points != len(split[0]):
            return
        rgb = self._check_joint_rgb
        if rgb is not None and len(rgb) > split[0].max():
            data.point_data["rgb"][:] = rgb[split[0]]
        else:
            data.point_data["rgb"][:] = colors.to_uint8(
                [colors.JOINT_COLOURS[self._joint_kinds[i]] for i in split[0]])
        data.Modified()

    def set_strokes(self, polylines, selected=()) -> None:
        """The strokes painted on the surface: one (N, 3) polyline per run of hits."""
        rgb = [colors.STROKE_SELECTED_COLOUR if k in selected else colors.STROKE_COLOUR
               for k in range(len(polylines))]
        keep = [i for i, p in enumerate(polylines) if len(p) >= 2]
        self.strokes.set_data(_polylines([polylines[i] for i in keep], [rgb[i] for i in keep]),
                              "rgb")
        self.render()

    def set_sketch_bones(self, sketched, sketched_rgb, reference, reference_rgb) -> None:
        """Sketched bones (thin) and reference bones (thick), coloured by cluster."""
        self.sketched.set_data(_polylines(sketched, sketched_rgb), "rgb")
        self.reference.set_data(_polylines(reference, reference_rgb), "rgb")
        self.render()

    def set_skeleton(self, positions, parents, kinds, bone_rgb=None, render: bool = True) -> None:
        """The skeleton: a segment per joint with a parent, a sphere per joint."""
        if positions is None:
            for layer in (self.bones, self.joints, self.nodes):
                layer.set_data(pv.PolyData())
            self._joint_split = None
            self._apply_visibility()
            if render:
                self.render()
            return
        # a copy: VTK shares the buffer, and posing moves these points in place
        positions = np.array(positions, dtype=np.float64, copy=True)
        parents = np.asarray(parents)
        child = np.flatnonzero(parents >= 0)
        if len(child):
            lines = np.column_stack([np.full(len(child), 2), parents[child], child]).ravel()
            seg = pv.PolyData(positions, lines=lines.astype(np.int64))
            if bone_rgb is None:
                bone_rgb = np.tile(colors.BONE_COLOUR, (len(child), 1))
            seg.cell_data["rgb"] = colors.to_uint8(bone_rgb).reshape(-1, 3)
            self.bones.set_data(seg, "rgb")
        else:
            self.bones.set_data(pv.PolyData())
        is_node = np.array([k == "node" for k in kinds], dtype=bool)
        self._joint_split = (np.flatnonzero(~is_node), np.flatnonzero(is_node))
        self._joint_kinds = tuple(kinds)
        for layer, idx in zip((self.joints, self.nodes), self._joint_split):
            if len(idx) == 0:
                layer.set_data(pv.PolyData())
                continue
            pts = pv.PolyData(positions[idx])
            pts.point_data["rgb"] = colors.to_uint8([colors.JOINT_COLOURS[kinds[i]]
                                                     for i in idx])
            layer.set_data(pts, "rgb", point_rgb=True)
        self._colour_joints()
        self._apply_visibility()
        if render:
            self.render()

    def move_skeleton(self, positions, render: bool = False) -> None:
        """New joint positions for the skeleton shown (posing), same topology."""
        positions = np.asarray(positions, dtype=np.float64)
        targets = [(self.bones, positions)]
        if self._joint_split is not None:
            targets += [(self.joints, positions[self._joint_split[0]]),
                        (self.nodes, positions[self._joint_split[1]])]
        for layer, pts in targets:
            data = layer.data
            if data.n_points == len(pts) and len(pts):
                data.points[:] = pts
                data.GetPoints().Modified()
                data.Modified()
        if render:
            self.render()

    def set_bone_colours(self, bone_rgb) -> None:
        data = self.bones.data
        if data.n_cells and "rgb" in data.cell_data:
            data.cell_data["rgb"][:] = colors.to_uint8(bone_rgb).reshape(-1, 3)
            data.Modified()
            self.render()

    # ------------------------------------------------------------------ display
    def set_visible(self, name: str, on: bool) -> None:
        if name not in self._visible:
            raise ValueError(f"name must be one of {LAYERS}, got {name!r}")
        self._visible[name] = bool(on)
        self._apply_visibility()
        self.render()

    def visible(self, name: str) -> bool:
        return self._visible[name]

    def set_sketch_layers_shown(self, on: bool) -> None:
        """Show or hide the rest-pose sketch layers (hidden while posing)."""
        self._sketch_layers_shown = bool(on)
        self._apply_visibility()
        self.render()

    def _apply_visibility(self):
        v = self._visible
        sketch = getattr(self, "_sketch_layers_shown", True)
        # the deformation check's colours cover the parts' and the model's look
        check = self._check_rgb is not None and "check" in self._poly_arrays()
        parts = v["parts"] and self._has_parts and not check
        # the model's own look is the Mesh layer; part colours (the Parts layer) cover it
        look = self._look is not None and v["mesh"] and not parts and not check
        self.surface.actor.SetVisibility((v["mesh"] and self._look is None) or parts or check)
        if self._look is not None:
            self._look.set_visible(look)
        if parts or check:
            self.surface.mapper.SetScalarVisibility(True)
            self.surface.mapper.SetColorModeToDirectScalars()
            self.surface.mapper.SetScalarModeToUsePointFieldData()
            self.surface.mapper.SelectColorArray("check" if check else "parts")
        else:
            self.surface.mapper.SetScalarVisibility(False)
        self.wireframe.actor.SetVisibility(v["wireframe"])
        self.strokes.actor.SetVisibility(v["strokes"] and sketch)
        self.sketched.actor.SetVisibility(v["sketched_bones"] and sketch)
        self.reference.actor.SetVisibility(v["reference_bones"] and sketch)
        self.bones.actor.SetVisibility(v["bones"])
        self.joints.actor.SetVisibility(v["joints"])
        self.nodes.actor.SetVisibility(v["nodes"])
        # once a skeleton is shown, the sketch's bones step back (thin) so it stays readable
        rig = self.bones.data.n_cells > 0
        dpr = self.device_pixel_ratio
        self.reference.prop.SetLineWidth((3.0 if rig else 9.0) * dpr)
        self.sketched.prop.SetLineWidth((2.0 if rig else 4.0) * dpr)

    # ------------------------------------------------------------------ pictures
    def screenshot(self, path=None) -> np.ndarray:
        """Render and read the render window: (H, W, 3) uint8; also written to ``path``."""
        self.render_now()
        img = self.view.image()
        if path is not None:
            from PySide6.QtGui import QImage

            h, w, _ = img.shape
            buf = np.ascontiguousarray(img)
            QImage(buf.data, w, h, 3 * w, QImage.Format_RGB888).save(str(path))
        return img

    # ------------------------------------------------------------------ live stroke
    def _set_live(self, points_px, mirror_px=()) -> None:
        h = self.render_window.GetSize()[1]
        lines = [np.asarray(p, dtype=np.float64) for p in
                 ([] if points_px is None else [points_px]) + list(mirror_px)]
        lines = [np.column_stack([p[:, 0], h - p[:, 1], np.zeros(len(p))])
                 for p in lines if len(p) >= 2]
        self._live_data = _polylines(lines) if lines else pv.PolyData()
        self._live_mapper.SetInputData(self._live_data)
        self.render()

    def live_stroke(self) -> np.ndarray | None:
        """The points of the stroke being drawn, or None."""
        return None if self._sketching is None else np.array(self._sketching["points"])

    def live_mirror(self) -> list:
        """The mirror image of the stroke being drawn, as pixel polylines (mirror mode)."""
        s = self._sketching
        if s is None or not s["mirror"]:
            return []
        pts = np.array(s["mirror"], dtype=np.float64)
        ok = np.all(np.isfinite(pts), axis=1)
        px = np.full((len(pts), 2), np.nan)
        if ok.any():
            px[ok] = s["camera"].project(pts[ok])[0]
        runs, start = [], None
        for i, good in enumerate(list(ok) + [False]):
            if good and start is None:
                start = i
            elif not good and start is not None:
                if i - start >= 2:
                    runs.append(px[start:i])
                start = None
        return runs

    def _add_mirror_point(self, px) -> None:
        s = self._sketching
        if self.mirror_hits is None:
            return
        try:
            s["mirror"].append(np.asarray(self.mirror_hits(px[None], s["camera"]))[0])
        except Exception:  # noqa: BLE001 (a live preview only: the stroke itself goes on)
            self.mirror_hits = None

    def _cancel_sketch(self):
        if self._sketching is not None:
            self._sketching = None
            self._set_live(None)

    # ------------------------------------------------------------------ events
    def eventFilter(self, obj, ev):
        if obj is not self.widget:
            return False
        t = ev.type()
        if t in (QEvent.KeyPress, QEvent.KeyRelease):
            # VTK's own keys (w, s, e, q, 3, f...) would fight the app's shortcuts
            return True
        if t not in (QEvent.MouseButtonPress, QEvent.MouseButtonRelease, QEvent.MouseMove,
                     QEvent.MouseButtonDblClick):
            return False
        if self._mode == Mode.NAVIGATE:
            return False
        px = event_pixels(ev.position(), self.device_pixel_ratio)
        button = ev.button() if t != QEvent.MouseMove else Qt.NoButton
        if t == QEvent.MouseButtonDblClick:
            return button == Qt.LeftButton
        if t == QEvent.MouseButtonPress:
            if button == Qt.LeftButton:
                return self._left_press(px, ev)
            if button == Qt.RightButton:
                if self._mode == Mode.EDIT and self._call_edit("remove", px):
                    return True  # a right click on a handle removes its joint
                # in Sketch and Pose the left button is taken: right drag turns the model
                self._forward_as_left(ev)
                return True
            return False
        if t == QEvent.MouseMove:
            if self._sketching is not None:
                self._sketch_move(px)
                return True
            if self._posing:
                self._call_pose("move", px)
                return True
            if self._editing:
                self._call_edit("move", px)
                return True
            if self._mode == Mode.POSE and not ev.buttons():
                self._call_pose("hover", px)
            if self._mode == Mode.EDIT and not ev.buttons():
                self._call_edit("hover", px)
            return False
        if t == QEvent.MouseButtonRelease:
            if button == Qt.LeftButton:
                if self._sketching is not None:
                    self._sketch_release(px)
                    return True
                if self._posing:
                    self._posing = False
                    self._call_pose("release", px)
                    return True
                if self._editing:
                    self._editing = False
                    self._call_edit("release", px)
                    return True
            return False
        return False

    def _forward_as_left(self, ev):
        fake = QtGui.QMouseEvent(QEvent.MouseButtonPress, ev.position(), ev.globalPosition(),
                                 Qt.LeftButton, Qt.LeftButton, ev.modifiers())
        self.widget.mousePressEvent(fake)

    def _left_press(self, px, ev) -> bool:
        if self._mode == Mode.SKETCH:
            self._sketching = {"points": [px], "camera": self.camera(), "mirror": []}
            self._add_mirror_point(px)
            return True
        if self._mode == Mode.POSE:
            if self._call_pose("press", px):
                self._posing = True
                return True
            return False  # not on a bone: VTK turns the camera
        if self._mode == Mode.EDIT:
            if self._call_edit("press", px):
                self._editing = True
                return True
            return False  # not on a handle: VTK turns the camera
        return False

    def _call_pose(self, what: str, px):
        handler = self.pose_handler
        if handler is None:
            return False
        return getattr(handler, what)(px)

    def _call_edit(self, what: str, px):
        handler = self.edit_handler
        if handler is None:
            return False
        return getattr(handler, what)(px)

    def _sketch_move(self, px):
        pts = self._sketching["points"]
        if np.hypot(*(px - pts[-1])) >= 1.0:
            pts.append(px)
            self._add_mirror_point(px)
            self._set_live(pts, self.live_mirror())

    def _sketch_release(self, px):
        s, self._sketching = self._sketching, None
        pts = s["points"]
        if np.hypot(*(px - pts[-1])) >= 1.0:
            pts.append(px)
        points = np.array(pts, dtype=np.float64)
        if len(points) < 2 or np.ptp(points, axis=0).max() < 2.0:
            self._set_live(None)
            self.tapped.emit(points[0], s["camera"])
            return
        # the live line stays up until the stroke's bone is drawn
        self.stroke_finished.emit(points, s["camera"])
        self._set_live(None)
