"""The main window of Skeletor Studio: menus, toolbar, panels, status bar.

The window wires the views (viewport, panels) to the :class:`Controller` and
redraws the viewport when the controller's signals say what changed, reading
the model through the controller's read-only properties (never the session
itself).  It holds no state of its own beyond what is on screen.
"""

from __future__ import annotations

import os

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets
from PySide6.QtCore import Qt

from skeletor_core.io import MESH_EXTENSIONS

from . import colors, scene
from .controller import Controller
from .panels import DisplayPanel, ExportDialog, JointsPanel, ParamsPanel, StrokePanel
from .picking import bone_chain, drag_target, pick_joint, pick_segment
from .settings import Settings
from .viewport import LAYERS, Mode, Viewport

APP_NAME = "Skeletor Studio"
MESH_FILTER = "Meshes (" + " ".join(f"*{e}" for e in MESH_EXTENSIONS) + ")"
SKETCH_FILTER = "Sketch sessions (*.sketch.json *.json)"
GLB_FILTER = "Rigged glTF (*.glb *.gltf)"
ANY_FILTER = ("Meshes, sketch sessions and rigged glTF ("
              + " ".join(f"*{e}" for e in MESH_EXTENSIONS) + " *.json)")

HOW_TO = """<h3>How to rig a character</h3>
<ol>
<li><b>Sketch</b> (S): drag the left button along each limb, the spine and the head,
one stroke per bone. Each stroke's bone appears inside the model at once.
Turn the model with the right button, pan with the middle one, zoom with the wheel;
a stroke drawn again from another side merges with the first.</li>
<li><b>Build</b> (Ctrl+B, or automatically after each stroke): the model is split into
coloured parts, and bones and joints appear.</li>
<li><b>Fix the joints</b>: in Sketch mode a click on a bone puts a joint there (the elbow
of an arm stroked in one go); in <b>Edit joints</b> (E) drag a joint to move it, right
click it or press Delete to remove it. No new segmentation: the rig follows at once.</li>
<li><b>Pose</b> (P): point at a bone (it lights up) and drag it; the mesh follows.</li>
<li><b>Export</b> (Ctrl+E): a rigged glTF for Blender, three.js or a game engine.</li>
</ol>
<p><b>Mirror</b> (M): on a symmetric model, draw one side only; every stroke also
applies mirrored across the model's own symmetry plane, and the rig is symmetric.</p>
<p>Ctrl+Z undoes a stroke, a joint edit or a drag; your strokes are autosaved while you
work.</p>"""

MODE_HINTS = {
    Mode.NAVIGATE: "Navigate: left drag turns, middle drag pans, wheel zooms",
    Mode.SKETCH: "Sketch: drag the left button along a limb, click to put a joint on a bone; "
                 "right drag turns the model",
    Mode.POSE: "Pose: point at a bone and drag it; right drag turns the model",
    Mode.EDIT: "Edit joints: drag a joint to move it; right click or Delete removes it; "
               "right drag turns the model",
}


class PoseTool:
    """Pose mode's mouse handling: hover highlights a bone, a drag turns it.

    The drag target is where the mouse ray meets the plane through the
    bone's tip parallel to the screen (the tip as it was when the drag
    began), and the pose follows :func:`skeletor_core.deform.drag`.

    Mouse moves only record the latest position and ask for a frame; the
    mesh is deformed once per frame drawn (:meth:`apply_pending`, a frame
    hook of the viewport), for the latest position, however many moves came
    in since the last frame.  When no move has come for :attr:`SETTLE_MS`,
    the drag is settled (:meth:`Session.settle_drag`): the pose is shown as
    the release will show it, with the correction's contact step and its
    whole guard, which the moving frames leave out.  The
    release deforms for its own position at once, so the drag ends exactly
    where the mouse let go.
    """

    TOLERANCE_PX = 10.0
    #: a drag that has not moved for this long is shown settled (with the contact step)
    SETTLE_MS = 150

    def __init__(self, window: MainWindow):
        self.window = window
        self.hover_tip: int | None = None
        self.active: dict | None = None
        self._settle = QtCore.QTimer()
        self._settle.setSingleShot(True)
        self._settle.setInterval(self.SETTLE_MS)
        self._settle.timeout.connect(self._settle_drag)

    def _settle_drag(self) -> None:
        if self.active is not None and self.active.get("pending") is None:
            self.window.controller.settle_drag()

    def _pick(self, px) -> int | None:
        c = self.window.controller
        rig = c.rig
        if rig is None:
            return None
        vp = self.window.viewport
        j = pick_segment(vp.camera(), rig.skeleton, c.posed_joints(), px,
                         self.TOLERANCE_PX * vp.device_pixel_ratio)
        return None if j is None else c.drag_joint_of(j)

    def hover(self, px) -> bool:
        tip = self._pick(px)
        if tip != self.hover_tip:
            self.hover_tip = tip
            self.window.colour_bones()
            if tip is not None:
                sk = self.window.controller.rig.skeleton
                root = sk.bone_root(tip)
                head = sk.names[root] if root >= 0 else sk.names[tip]
                self.window.show_message(f"Bone {head} (to {sk.names[tip]}): drag to turn it",
                                         "info")
        return False

    def press(self, px) -> bool:
        self.hover(px)
        tip = self.hover_tip
        if tip is None:
            return False
        if not self.window.controller.begin_drag(tip):
            return False
        vp = self.window.viewport
        anchor = self.window.controller.posed_joints()[tip]
        self.active = {"tip": tip, "anchor": anchor, "camera": vp.camera()}
        self.window.colour_bones()
        return True

    def move(self, px) -> bool:
        if self.active is None:
            return False
        self.active["pending"] = np.array(px, dtype=np.float64)
        self.window.viewport.render()
        return True

    def apply_pending(self) -> None:
        """Deform for the latest mouse position of the drag, if it has not been yet."""
        active = self.active
        if active is None or active.get("pending") is None:
            return
        px, active["pending"] = active["pending"], None
        target = drag_target(active["camera"], active["anchor"], px)
        self.window.controller.drag_to(target)
        self._settle.start()           # restarted by every move

    def release(self, px) -> bool:
        if self.active is None:
            return False
        self.active["pending"] = np.array(px, dtype=np.float64)
        self.apply_pending()
        self._settle.stop()
        self.active = None
        self.window.controller.end_drag()
        self.window.colour_bones()
        return True

    def highlighted(self) -> tuple[int | None, bool]:
        """The bone tip to highlight and whether it is being dragged."""
        if self.active is not None:
            return self.active["tip"], True
        return self.hover_tip, False


class EditTool:
    """Edit joints mode's handles: the rig's articulation joints, as drawn.

    Hovering marks the joint under the mouse (:attr:`hover_joint`, the one
    Delete removes); a left drag moves it, shown live on the plane through it
    parallel to the screen, and its release records a ``move`` edit from the
    handle's pixel to the release's; a right click on a handle records a
    ``remove`` edit (``spec/sketch-format.md``, stroke kinds).
    """

    TOLERANCE_PX = 12.0

    def __init__(self, window: MainWindow):
        self.window = window
        self.hover_joint: int | None = None
        self.active: dict | None = None

    def _pick(self, px) -> int | None:
        rig = self.window.controller.rig
        if rig is None or self.window.controller.session.imported:
            return None
        vp = self.window.viewport
        return pick_joint(vp.camera(), rig.skeleton, px,
                          self.TOLERANCE_PX * vp.device_pixel_ratio)

    def _handle_pixel(self, j: int) -> np.ndarray:
        sk = self.window.controller.rig.skeleton
        return self.window.viewport.camera().project(sk.positions[j][None])[0][0]

    def hover(self, px) -> bool:
        self.hover_joint = self._pick(px)
        return False

    def press(self, px) -> bool:
        j = self._pick(px)
        self.hover_joint = j
        if j is None:
            return False
        vp = self.window.viewport
        sk = self.window.controller.rig.skeleton
        self.active = {"joint": j, "camera": vp.camera(), "from": self._handle_pixel(j),
                       "press": np.array(px, dtype=np.float64),
                       "positions": np.array(sk.positions, dtype=np.float64)}
        return True

    def move(self, px) -> bool:
        a = self.active
        if a is None:
            return False
        shown = a["positions"].copy()
        shown[a["joint"]] = drag_target(a["camera"], shown[a["joint"]], px)
        self.window.viewport.move_skeleton(shown, render=True)
        return True

    def release(self, px) -> bool:
        a, self.active = self.active, None
        if a is None:
            return False
        if np.hypot(*(np.asarray(px, float) - a["press"])) < 2.0:
            self.window.viewport.move_skeleton(a["positions"], render=True)
            return True  # a click on a handle: it is the one Delete removes
        offset = np.asarray(px, dtype=np.float64) - a["press"]
        self.window.controller.add_edit("move", np.vstack([a["from"], a["from"] + offset]),
                                        a["camera"])
        self.window._show_pose()
        return True

    def remove(self, px) -> bool:
        j = self._pick(px)
        if j is None:
            return False
        self.remove_joint(j)
        return True

    def remove_joint(self, j: int) -> None:
        self.hover_joint = None
        self.window.controller.add_edit("remove", self._handle_pixel(j)[None],
                                        self.window.viewport.camera())


class MainWindow(QtWidgets.QMainWindow):
    """Skeletor Studio's window.

    Parameters
    ----------
    settings : Settings, optional
        Recent files and the autosave folder (per-user defaults when omitted).
    """

    def __init__(self, settings: Settings | None = None, parent=None):
        super().__init__(parent)
        self.settings = settings or Settings()
        self.controller = Controller(autosave_dir=self.settings.autosave_dir, parent=self)
        self.viewport = Viewport(self)
        self.viewport.pose_handler = PoseTool(self)
        self.viewport.edit_handler = EditTool(self)
        self.viewport.add_frame_hook(self.viewport.pose_handler.apply_pending)
        self.setCentralWidget(self.viewport.widget)
        self.setAcceptDrops(True)
        self.setWindowTitle(APP_NAME)
        self.resize(1280, 820)
        self.error_box: QtWidgets.QMessageBox | None = None
        self._discarded_autosave: str | None = None   # see maybe_save
        self._painted: dict = {}       # id(stroke) -> (stroke, polylines)
        self._selected_strokes: list = []
        self._shown_rig = None
        self._shown_names = None
        self._make_actions()
        self._make_menus()
        self._make_toolbar()
        self._make_docks()
        self._make_status()
        self._connect()
        self.set_mode(Mode.SKETCH)
        self._refresh_recent()

    # ================================================================== building
    def _action(self, text, slot=None, shortcut=None, tip=None, checkable=False,
                checked=False, icon=None) -> QtGui.QAction:
        act = QtGui.QAction(text, self)
        if icon is not None:
            act.setIcon(self.style().standardIcon(icon))
        if shortcut is not None:
            if isinstance(shortcut, (list, tuple)):
                act.setShortcuts([QtGui.QKeySequence(s) for s in shortcut])
            else:
                act.setShortcut(QtGui.QKeySequence(shortcut))
        if tip:
            act.setStatusTip(tip)
            act.setToolTip(tip + (f" ({act.shortcut().toString()})" if shortcut else ""))
        act.setCheckable(checkable)
        if checkable:
            act.setChecked(checked)
        if slot is not None:
            (act.toggled if checkable else act.triggered).connect(slot)
        act.setShortcutContext(Qt.WindowShortcut)
        self.addAction(act)
        return act

    def _make_actions(self):
        sp = QtWidgets.QStyle.StandardPixmap
        a = self._action
        self.act_open = a("&Open mesh…", lambda: self.open_mesh(), QtGui.QKeySequence.Open,
                          "Open a mesh (OBJ, PLY, STL, OFF, glTF)", icon=sp.SP_DialogOpenButton)
        self.act_open_sketch = a("Open &sketch session…", lambda: self.open_sketch(),
                                 "Ctrl+Shift+O", "Open strokes saved as a sketch session")
        self.act_open_rig = a("Open rigged &glTF…", lambda: self.open_rigged(), None,
                              "Open a rigged .glb to pose it again")
        self.act_save = a("&Save sketch session", lambda: self.save_sketch(),
                          QtGui.QKeySequence.Save, "Save the strokes (replays with skeletor-rig)",
                          icon=sp.SP_DialogSaveButton)
        self.act_save_as = a("Save sketch session &as…", lambda: self.save_sketch(ask=True),
                             "Ctrl+Shift+S", "Save the strokes under a new name")
        self.act_export = a("&Export rigged glTF…", lambda: self.export_glb(animate=False),
                            "Ctrl+E", "Export the model with its look, skeleton and skin "
                            "weights as .glb or .gltf")
        self.act_export_anim = a("Export rigged glTF with the pose as an &animation…",
                                 lambda: self.export_glb(animate=True), "Ctrl+Shift+E",
                                 "Export the rig with an animation from rest to the pose")
        self.act_screenshot = a("Save screens&hot…", lambda: self.save_screenshot(), "F12",
                                "Save a picture of the viewport")
        self.act_quit = a("&Quit", self.close, QtGui.QKeySequence.Quit)

        self.act_undo = a("&Undo", self.controller.undo, ["Ctrl+Z"], "Undo the last edit",
                          icon=sp.SP_ArrowBack)
        self.act_redo = a("&Redo", self.controller.redo, ["Ctrl+Shift+Z", "Ctrl+Y"],
                          "Redo the last undone edit", icon=sp.SP_ArrowForward)
        self.act_clear = a("&Clear all strokes", self.controller.clear_strokes, None,
                           "Remove every stroke (undo brings them back)")
        self.act_delete = a("&Delete selected strokes", self.delete_selected_strokes,
                            QtGui.QKeySequence.Delete,
                            "Remove the strokes selected in the Strokes panel")

        self.mode_group = QtGui.QActionGroup(self)
        self.act_modes = {}
        for mode, text, key, tip in (
                (Mode.NAVIGATE, "&Navigate", "N", "Turn, pan and zoom the view"),
                (Mode.SKETCH, "&Sketch", "S", "Draw strokes along the limbs"),
                (Mode.POSE, "&Pose", "P", "Drag bones to pose the model"),
                (Mode.EDIT, "&Edit joints", "E", "Drag the rig's joints to move them; "
                 "right click or Delete removes one")):
            act = a(text, None, key, tip, checkable=True)
            act.triggered.connect(lambda _=False, m=mode: self.set_mode(m))
            self.mode_group.addAction(act)
            self.act_modes[mode] = act
        self.act_reset_view = a("&Reset view", self.viewport.reset_view, "R",
                                "Back to the front view of the model")
        self.act_mirror = a("&Mirror", self.controller.set_mirror, "M",
                            "Draw one side: every stroke also applies mirrored across the "
                            "model's own symmetry plane", checkable=True)

        self.act_build = a("&Build rig", self.controller.build, "Ctrl+B",
                           "Segment the mesh, extract the skeleton and skin it")
        self.act_auto = a("&Update the rig after each stroke", self.controller.set_auto_update,
                          None, "Rebuild the rig after every stroke", checkable=True,
                          checked=True)
        self.act_laplacian = a("&Laplacian correction", self._set_laplacian, "L",
                               "Pose with LBS plus the Laplacian correction (off: plain LBS)",
                               checkable=True,
                               checked=self.controller.deformation == "laplacian")
        # the Deformation menu: three exclusive choices (L above toggles the correction)
        self.deform_group = QtGui.QActionGroup(self)
        self.deform_group.setExclusive(True)
        self.act_deform = {}
        for method, text, tip in (
                ("lbs", "Plain &LBS", ("Linear blend skinning: the fastest; joints fold and "
                                       "thin at sharp bends")),
                ("laplacian", "LBS with the &Laplacian correction",
                 ("Rebuild the skin near the bent joints from its rest shape (thesis 2.6, "
                  "7.1); L toggles it with plain LBS")),
                ("dqs", "&Dual quaternion skinning",
                 ("Blend the joints' rotations, not their matrices (Kavan et al. 2007, as "
                  "Blender and Maya offer): keeps the volume at bends and twists"))):
            act = a(text, None, None, tip, checkable=True,
                    checked=self.controller.deformation == method)
            act.triggered.connect(lambda _=False, m=method: self.controller.set_deformation(m))
            self.deform_group.addAction(act)
            self.act_deform[method] = act
        self.act_check = a("Check &deformation", self.controller.check_deformation, "Ctrl+D",
                           "Bend every joint ±90° with the chosen deformation and colour the "
                           "joints and the mesh near them by how badly they deform (green: "
                           "well, yellow: at the limit, red: a stroke or joint edit is needed)")
        self.act_clear_check = a("Clear the deformation c&heck", self.controller.clear_check,
                                 None, "Back to the mesh's own colours")
        self.act_clear_check.setEnabled(False)
        self.act_reset_bone = a("Reset &bone", self.reset_bone, "Ctrl+R",
                                "Put the highlighted bone back in its rest orientation")
        self.act_reset_pose = a("Reset &pose", self.controller.reset_pose, "Ctrl+Shift+R",
                                "Back to the rest pose")
        self.act_howto = a("&How to…", self.show_how_to, QtGui.QKeySequence.HelpContents)

    def _make_menus(self):
        mb = self.menuBar()
        m = mb.addMenu("&File")
        m.addAction(self.act_open)
        m.addAction(self.act_open_sketch)
        m.addAction(self.act_open_rig)
        self.recent_menu = m.addMenu("Open &recent")
        m.addSeparator()
        m.addAction(self.act_save)
        m.addAction(self.act_save_as)
        m.addSeparator()
        m.addAction(self.act_export)
        m.addAction(self.act_export_anim)
        m.addAction(self.act_screenshot)
        m.addSeparator()
        m.addAction(self.act_quit)
        m = mb.addMenu("&Edit")
        m.addAction(self.act_undo)
        m.addAction(self.act_redo)
        m.addSeparator()
        m.addAction(self.act_delete)
        m.addAction(self.act_clear)
        m.addSeparator()
        m.addAction(self.act_mirror)
        m = mb.addMenu("&View")
        for act in self.act_modes.values():
            m.addAction(act)
        m.addSeparator()
        m.addAction(self.act_reset_view)
        self.view_menu = m
        m = mb.addMenu("&Rig")
        m.addAction(self.act_build)
        m.addAction(self.act_auto)
        m.addSeparator()
        m.addAction(self.act_laplacian)
        m.addAction(self.act_reset_bone)
        m.addAction(self.act_reset_pose)
        m.addSeparator()
        m.addAction(self.act_check)
        m.addAction(self.act_clear_check)
        self.rig_menu = m
        m = mb.addMenu("&Deformation")
        for act in self.act_deform.values():
            m.addAction(act)
        self.deformation_menu = m
        m = mb.addMenu("&Help")
        m.addAction(self.act_howto)

    def _make_toolbar(self):
        tb = self.addToolBar("Main")
        tb.setObjectName("main_toolbar")
        tb.setToolButtonStyle(Qt.ToolButtonTextBesideIcon)
        tb.addAction(self.act_open)
        tb.addAction(self.act_save)
        tb.addSeparator()
        for act in self.act_modes.values():
            tb.addAction(act)
        tb.addAction(self.act_mirror)
        tb.addSeparator()
        tb.addAction(self.act_undo)
        tb.addAction(self.act_redo)
        tb.addSeparator()
        tb.addAction(self.act_build)
        self.auto_box = QtWidgets.QCheckBox("after each stroke")
        self.auto_box.setChecked(True)
        self.auto_box.setToolTip(self.act_auto.toolTip())
        self.auto_box.toggled.connect(self.act_auto.setChecked)
        self.act_auto.toggled.connect(self.auto_box.setChecked)
        tb.addWidget(self.auto_box)
        tb.addSeparator()
        tb.addAction(self.act_laplacian)
        tb.addAction(self.act_reset_bone)
        tb.addAction(self.act_reset_pose)
        tb.addSeparator()
        tb.addAction(self.act_export)
        self.toolbar = tb

    def _make_docks(self):
        self.stroke_panel = StrokePanel(self.act_undo, self.act_redo)
        dock = QtWidgets.QDockWidget("Strokes", self)
        dock.setObjectName("strokes_dock")
        dock.setWidget(self.stroke_panel)
        self.addDockWidget(Qt.LeftDockWidgetArea, dock)
        self.display_panel = DisplayPanel({n: self.viewport.visible(n) for n in LAYERS})
        dock2 = QtWidgets.QDockWidget("Display", self)
        dock2.setObjectName("display_dock")
        dock2.setWidget(self.display_panel)
        self.addDockWidget(Qt.RightDockWidgetArea, dock2)
        self.params_panel = ParamsPanel()
        dock3 = QtWidgets.QDockWidget("Parameters", self)
        dock3.setObjectName("params_dock")
        dock3.setWidget(self.params_panel)
        self.addDockWidget(Qt.RightDockWidgetArea, dock3)
        self.joints_panel = JointsPanel()
        dock4 = QtWidgets.QDockWidget("Joints", self)
        dock4.setObjectName("joints_dock")
        dock4.setWidget(self.joints_panel)
        self.addDockWidget(Qt.LeftDockWidgetArea, dock4)
        self.view_menu.addSeparator()
        for d in (dock, dock2, dock3, dock4):
            self.view_menu.addAction(d.toggleViewAction())

    def _make_status(self):
        sb = self.statusBar()
        self.status_label = QtWidgets.QLabel()
        self.status_label.setTextInteractionFlags(Qt.TextSelectableByMouse)
        sb.addWidget(self.status_label, 1)
        self.progress_bar = QtWidgets.QProgressBar()
        self.progress_bar.setRange(0, 100)
        self.progress_bar.setMaximumWidth(220)
        self.progress_bar.setFormat("Building: %p%")
        self.progress_bar.hide()
        sb.addPermanentWidget(self.progress_bar)
        # the deformation check's legend, while its colours are shown
        good, limit, bad = ("#{:02x}{:02x}{:02x}".format(*colors.to_uint8(c))
                            for c in colors.CHECK_COLOURS)
        self.check_legend = QtWidgets.QLabel(
            f"Check: <b style='color:{good}'>&#9679;</b> bends well "
            f"<b style='color:{limit}'>&#9679;</b> at the limit "
            f"<b style='color:{bad}'>&#9679;</b> deforms badly")
        self.check_legend.setToolTip("Colours of the last deformation check (Rig menu)")
        self.check_legend.hide()
        sb.addPermanentWidget(self.check_legend)
        self.mode_label = QtWidgets.QLabel()
        sb.addPermanentWidget(self.mode_label)

    def _connect(self):
        c = self.controller
        c.session_replaced.connect(self._on_session_replaced)
        c.strokes_changed.connect(self._on_strokes_changed)
        c.rig_changed.connect(self._on_rig_changed)
        c.pose_changed.connect(self._on_pose_changed)
        c.deformation_changed.connect(self._on_deformation_changed)
        c.check_changed.connect(self._on_check_changed)
        c.checking.connect(lambda on: self.act_check.setEnabled(not on))
        c.state_changed.connect(self._on_state_changed)
        c.building.connect(self._on_building)
        c.progress.connect(self._on_progress)
        c.message.connect(self.show_message)
        c.failed.connect(self.show_error)
        c.params_changed.connect(lambda: self.params_panel.set_params(c.params))
        c.file_used.connect(self._on_file_used)
        self.viewport.stroke_finished.connect(self._on_stroke)
        self.viewport.tapped.connect(self._on_tap)
        self.stroke_panel.selection_changed.connect(self._on_stroke_selection)
        self.stroke_panel.delete_requested.connect(c.delete_stroke)
        self.stroke_panel.clear_requested.connect(c.clear_strokes)
        self.display_panel.toggled.connect(self.viewport.set_visible)
        self.params_panel.edited.connect(c.set_param)
        self.joints_panel.renamed.connect(self._rename_joint)
        self.params_panel.reset_requested.connect(c.reset_params)

    # ================================================================== modes
    @property
    def mode(self) -> Mode:
        return self.viewport.mode

    def set_mode(self, mode) -> None:
        mode = Mode(mode)
        self.act_modes[mode].setChecked(True)
        self.viewport.set_mode(mode)
        self.mode_label.setText(f"  {mode.value.capitalize()} mode  ")
        self.viewport.set_sketch_layers_shown(mode != Mode.POSE)
        if mode == Mode.POSE:
            if self.controller.rig is None:
                self.show_message("There is no rig to pose yet: draw strokes in Sketch mode "
                                  "(S), then Build (Ctrl+B)", "warning")
            else:
                self.show_message(MODE_HINTS[mode], "info")
        else:
            self.show_message(MODE_HINTS[mode], "info")
        self._show_pose()
        self.colour_bones()

    # ================================================================== messages
    def show_message(self, text: str, level: str = "info") -> None:
        colour = {"info": "", "warning": "color: #b8860b;", "error": "color: #c0392b;"}
        self.status_label.setStyleSheet(colour.get(level, ""))
        self.status_label.setText(text)
        self._last_message = (text, level)

    def status_text(self) -> str:
        return self.status_label.text()

    def show_error(self, title: str, text: str) -> None:
        """A dialog in plain words that does not block the window."""
        if self.error_box is not None:
            self.error_box.close()
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Warning, title, text,
                                    QtWidgets.QMessageBox.Ok, self)
        box.setWindowModality(Qt.WindowModal)
        box.setAttribute(Qt.WA_DeleteOnClose, False)
        self.error_box = box
        box.open()

    def ask(self, title: str, text: str, buttons, default):
        """A question with standard buttons; returns the button pressed (tests replace it)."""
        return QtWidgets.QMessageBox.question(self, title, text, buttons, default)

    def get_open_path(self, title: str, file_filter: str) -> str | None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, title, self._last_dir(),
                                                        file_filter)
        return path or None

    def get_save_path(self, title: str, file_filter: str, suggestion: str) -> str | None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, title, os.path.join(self._last_dir(), suggestion), file_filter)
        return path or None

    def _last_dir(self) -> str:
        recent = self.settings.recent_files()
        return os.path.dirname(recent[0]) if recent else os.getcwd()

    def show_how_to(self):
        QtWidgets.QMessageBox.information(self, "How to", HOW_TO)

    # ================================================================== files
    def maybe_save(self) -> bool:
        """Ask before unsaved strokes are dropped; False when the user cancels.

        On Discard the autosave of those strokes is noted, and removed by
        :meth:`_drop_discarded` once they are really gone (the window closes
        or another file opened); until then, and after a crash or a quit
        nobody answered, it stays to be offered back at the next start.
        """
        self._discarded_autosave = None
        if not self.controller.modified:
            return True
        n = len(self.controller.strokes)
        B = QtWidgets.QMessageBox.StandardButton
        answer = self.ask("Unsaved strokes",
                          f"The {n} strokes on {self.controller.display_name} are not saved.\n"
                          "Save them as a sketch session first?",
                          B.Save | B.Discard | B.Cancel, B.Save)
        if answer == B.Cancel:
            return False
        if answer == B.Save:
            return self.save_sketch()
        self._discarded_autosave = self.controller.autosave_file()
        return True

    def _drop_discarded(self, dropped: bool = True) -> None:
        """The strokes the user discarded are gone (``dropped``): remove their autosave.

        With ``dropped`` False (the file to open instead did not open, so the
        strokes are still on screen) the autosave is kept.
        """
        path, self._discarded_autosave = self._discarded_autosave, None
        if dropped and path:
            self.controller.forget_autosave(path)

    def _opened(self, ok: bool) -> bool:
        """After asking and opening: drop what was discarded, offer a recovery."""
        self._drop_discarded(ok)
        if ok:
            self.offer_recovery()
        return ok

    def open_path(self, path: str) -> bool:
        """Open a mesh, a sketch session or a rigged glTF, by its kind."""
        if not self.maybe_save():
            return False
        return self._opened(self.controller.open_any(path))

    def open_mesh(self, path: str | None = None) -> bool:
        path = path or self.get_open_path("Open mesh", MESH_FILTER)
        if not path or not self.maybe_save():
            return False
        return self._opened(self.controller.open_mesh(path))

    def open_sketch(self, path: str | None = None) -> bool:
        path = path or self.get_open_path("Open sketch session", SKETCH_FILTER)
        if not path or not self.maybe_save():
            return False
        return self._opened(self.controller.open_sketch(path))

    def open_rigged(self, path: str | None = None) -> bool:
        path = path or self.get_open_path("Open rigged glTF", GLB_FILTER)
        if not path or not self.maybe_save():
            return False
        return self._opened(self.controller.open_rigged(path))

    def save_sketch(self, path: str | None = None, ask: bool = False) -> bool:
        c = self.controller
        if c.mesh is None:
            return False
        if path is None and (ask or not c.session_path):
            stem = os.path.splitext(os.path.basename(c.mesh_path or "untitled"))[0]
            path = self.get_save_path("Save sketch session", SKETCH_FILTER,
                                      f"{stem}.sketch.json")
            if not path:
                return False
        return c.save_sketch(path)

    def export_glb(self, path: str | None = None, animate: bool = False,
                   keep_nodes: bool = False, part_colours: bool = False) -> bool:
        """Export the rigged model; without ``path`` the export dialog asks for the file and
        the options (the pose as an animation, bone nodes, part colours, up and front)."""
        c = self.controller
        if c.rig is None:
            self.show_message("There is no rig to export yet: draw strokes and Build first",
                              "warning")
            return False
        if path is None:
            stem = os.path.splitext(os.path.basename(c.mesh_path or "rig"))[0]
            folder = os.path.dirname(c.mesh_path or "") or os.getcwd()
            dialog = ExportDialog(os.path.join(folder, f"{stem}-rigged.glb"), c.is_posed,
                                  c.orientation, self)
            dialog.animate.setChecked(animate and c.is_posed)
            if dialog.exec() != QtWidgets.QDialog.Accepted:
                return False
            opts = dialog.options()
            path, animate = opts["path"], opts["animate"]
            keep_nodes, part_colours = opts["keep_nodes"], opts["part_colours"]
            # left and right follow a new orientation: rebuild before writing
            if ((opts["up"], opts["front"]) != (c.orientation.up, c.orientation.front)
                    and not (c.set_orientation(opts["up"], opts["front"]) and c.build_now())):
                return False
        return c.export_glb(path, animate=animate, keep_nodes=keep_nodes,
                            part_colours=part_colours)

    def _rename_joint(self, joint: int, name: str) -> None:
        if not self.controller.rename_joint(joint, name):
            self._on_rig_changed(force=True)  # put the refused name back in the list

    def save_screenshot(self, path: str | None = None) -> bool:
        if path is None:
            path = self.get_save_path("Save screenshot", "PNG images (*.png)", "skeletor.png")
            if not path:
                return False
        try:
            self.viewport.screenshot(path)
        except (OSError, RuntimeError, ValueError) as exc:
            self.show_message(f"Could not save the screenshot: {exc}", "error")
            return False
        self.show_message(f"Saved a screenshot to {os.path.basename(path)}", "info")
        return True

    def offer_recovery(self):
        """Offer back strokes autosaved for the open mesh and never saved."""
        sketch = self.controller.pending_recovery()
        if sketch is None:
            return
        B = QtWidgets.QMessageBox.StandardButton
        answer = self.ask("Recover strokes",
                          f"{len(sketch.strokes)} strokes on {self.controller.display_name} "
                          "were not saved last time (the app was closed or stopped before "
                          "they were saved).\nBring them back?",
                          B.Yes | B.No, B.Yes)
        if answer == B.Yes:
            self.controller.recover(sketch)
        else:
            self.controller.discard_recovery()

    def _on_file_used(self, path: str):
        self.settings.add_recent(path)
        self._refresh_recent()

    def _refresh_recent(self):
        self.recent_menu.clear()
        files = self.settings.recent_files()
        for path in files:
            act = self.recent_menu.addAction(os.path.basename(path))
            act.setToolTip(path)
            act.setStatusTip(path)
            act.triggered.connect(lambda _=False, p=path: self.open_path(p))
        if not files:
            act = self.recent_menu.addAction("(none yet)")
            act.setEnabled(False)
        else:
            self.recent_menu.addSeparator()
            self.recent_menu.addAction("Clear the list", self._clear_recent)

    def _clear_recent(self):
        self.settings.clear_recent()
        self._refresh_recent()

    # -- drag and drop ------------------------------------------------------------
    def dragEnterEvent(self, ev):
        if any(u.isLocalFile() for u in ev.mimeData().urls()):
            ev.acceptProposedAction()

    def dragMoveEvent(self, ev):
        if ev.mimeData().hasUrls():
            ev.acceptProposedAction()

    def dropEvent(self, ev):
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        if not paths:
            return
        ev.acceptProposedAction()
        # a mesh and its session dropped together: open the session (it names the mesh)
        sessions = [p for p in paths if p.lower().endswith(".json")]
        QtCore.QTimer.singleShot(0, lambda p=(sessions or paths)[0]: self.open_path(p))

    def showEvent(self, ev):
        super().showEvent(ev)
        if not getattr(self, "_fitted", False):
            self._fitted = True
            # the viewport has its real size only now: fit the model to it
            QtCore.QTimer.singleShot(0, self.viewport.reset_view)

    # -- closing ------------------------------------------------------------------------
    def closeEvent(self, ev):
        if not self.maybe_save():
            ev.ignore()
            return
        self.controller.shutdown()
        self._drop_discarded()
        self.viewport.close()
        ev.accept()

    # ================================================================== redraw
    def _on_session_replaced(self):
        c = self.controller
        self._painted.clear()
        self._shown_rig = None
        self._shown_names = None
        self.viewport.set_mesh(c.mesh)
        source = c.source
        self.viewport.set_look(getattr(source, "scene", None), getattr(source, "vertex_map", None))
        self.params_panel.set_params(c.params)
        self._on_deformation_changed()
        self._on_strokes_changed()
        self._on_rig_changed()

    def _on_state_changed(self):
        c = self.controller
        self.setWindowTitle(f"{c.display_name}[*] — {APP_NAME}")
        self.setWindowModified(c.modified)
        undo, redo = c.undo_label, c.redo_label
        self.act_undo.setEnabled(undo is not None)
        self.act_redo.setEnabled(redo is not None)
        self.act_undo.setText(f"&Undo {undo}" if undo else "&Undo")
        self.act_redo.setText(f"&Redo {redo}" if redo else "&Redo")
        self.act_undo.setToolTip(f"Undo {undo} (Ctrl+Z)" if undo else "Nothing to undo")
        self.act_redo.setToolTip(f"Redo {redo} (Ctrl+Shift+Z)" if redo else "Nothing to redo")
        self.act_auto.blockSignals(True)
        self.act_auto.setChecked(c.auto_update)
        self.act_auto.blockSignals(False)
        self.auto_box.blockSignals(True)
        self.auto_box.setChecked(c.auto_update)
        self.auto_box.blockSignals(False)
        has_rig = c.rig is not None
        for act in (self.act_export, self.act_export_anim, self.act_reset_pose,
                    self.act_reset_bone):
            act.setEnabled(has_rig)
        self.act_mirror.blockSignals(True)
        self.act_mirror.setChecked(c.mirror)
        self.act_mirror.blockSignals(False)
        self._set_live_mirror()

    def _set_live_mirror(self):
        """In mirror mode the stroke being drawn shows its mirror image (where the mesh
        has a plane)."""
        c = self.controller
        plane = c.mirror_plane if c.mirror else None
        if plane is None:
            self.viewport.mirror_hits = None
            return
        from skeletor_core.mirror import mirrored_hits

        mesh = c.mesh
        self.viewport.mirror_hits = lambda px, cam: mirrored_hits(mesh, plane, cam, px)

    def _painted_stroke(self, stroke):
        entry = self._painted.get(id(stroke))
        if entry is None or entry[0] is not stroke:
            entry = (stroke, scene.painted_stroke(self.controller.mesh, stroke))
            self._painted[id(stroke)] = entry
        return entry[1]

    def _on_strokes_changed(self):
        c = self.controller
        if c.mesh is None:
            return
        strokes = c.strokes
        # mirror mode: each doubled stroke's mirror image, painted and listed with it
        images = c.mirror_strokes()
        owner_of = list(range(len(strokes))) + [m for m, _ in images]
        live = {id(s) for s in strokes} | {id(s) for _, s in images}
        for k in [k for k in self._painted if k not in live]:
            del self._painted[k]
        selected = {i for i in self._selected_strokes if i < len(strokes)}
        analysis = c.analysis
        sketched, reference = analysis.sketched_bones, analysis.reference_bones
        cluster = c.cluster_of()
        s_rgb = scene.sketched_bone_colours(sketched, cluster, len(reference))
        for k, b in enumerate(sketched):
            if owner_of[b.stroke] in selected:
                s_rgb[k] = colors.STROKE_SELECTED_COLOUR
        r_rgb = colors.darker(scene.cluster_colours(len(reference)), 0.75)
        self.viewport.set_sketch_bones([b.points for b in sketched], s_rgb,
                                       [r.points for r in reference], r_rgb)
        polylines, owner = [], []
        for i, s in list(enumerate(strokes)) + images:
            for run in self._painted_stroke(s):
                polylines.append(run)
                owner.append(i)
        sel_runs = {k for k, i in enumerate(owner) if i in selected}
        self.viewport.set_strokes(polylines, selected=sel_runs)
        rows = []
        pal = colors.part_palette(len(reference))
        per_stroke = [[] for _ in strokes]
        mirrored = {m for m, _ in images}
        for b in sketched:
            if b.stroke < len(strokes):
                per_stroke[b.stroke].append(b)
        for i, bones in enumerate(per_stroke):
            if not bones:
                rows.append(("missed the model", None, False))
                continue
            refs = sorted({cluster.get((b.stroke, b.piece)) for b in bones} - {None})
            text = f"{len(bones)} bone{'s' if len(bones) != 1 else ''}"
            if i in mirrored:
                text += " + mirror image"
            if refs:
                text += " → reference " + ", ".join(str(r + 1) for r in refs)
            rows.append((text, pal[refs[0]] if refs else None, True))
        self.stroke_panel.set_strokes(rows)

    def _on_stroke_selection(self, rows):
        self._selected_strokes = list(rows)
        self._on_strokes_changed()

    def _on_rig_changed(self, force: bool = False):
        c = self.controller
        if c.mesh is None:
            return
        rig = c.rig
        names = None if rig is None else rig.skeleton.names
        if force or names != self._shown_names:
            self._shown_names = names
            self.joints_panel.set_skeleton(None if rig is None else rig.skeleton)
        if rig is not self._shown_rig:
            self._shown_rig = rig
            seg = getattr(rig, "segmentation", None) if rig is not None else None
            if seg is not None:
                self.viewport.set_parts(seg.face_labels, seg.count)
            else:
                self.viewport.set_parts(None, 0)
            if rig is not None:
                sk = rig.skeleton
                self.viewport.set_skeleton(sk.positions, sk.parents, sk.kinds, render=False)
            else:
                self.viewport.set_skeleton(None, None, None, render=False)
            tool = self.viewport.pose_handler
            tool.hover_tip = None
            tool.active = None
            edit = self.viewport.edit_handler
            edit.hover_joint = None
            edit.active = None
        self._show_pose()
        self.colour_bones()
        self._on_state_changed()

    def _show_pose(self):
        """Show the posed mesh and skeleton (rest in Sketch mode, where strokes are drawn)."""
        c = self.controller
        if c.mesh is None:
            return
        rig = c.rig
        rest = self.viewport.mode in (Mode.SKETCH, Mode.EDIT) or rig is None
        vertices = None if rest else c.posed_vertices()
        self.viewport.set_vertices(c.mesh.vertices if vertices is None else vertices,
                                   render=False)
        if rig is not None:
            joints = rig.skeleton.positions if rest else c.posed_joints()
            self.viewport.move_skeleton(joints)
        self.viewport.render()

    def _on_pose_changed(self):
        self._show_pose()

    def _on_deformation_changed(self):
        method = self.controller.deformation
        for act, on in [(self.act_laplacian, method == "laplacian")] + [
                (act, m == method) for m, act in self.act_deform.items()]:
            act.blockSignals(True)
            act.setChecked(on)
            act.blockSignals(False)

    def _on_check_changed(self):
        """Colour the joints and the mesh near them by the deformation check, or clear."""
        check = self.controller.check
        self.act_clear_check.setEnabled(check is not None)
        self.check_legend.setVisible(check is not None)
        if check is None:
            self.viewport.set_check(None, None)
            return
        sk = check.rig.skeleton
        badness = np.zeros(sk.n_joints)
        for c in check.checks:
            badness[c.joint] = c.badness
        joint_rgb = colors.badness_colours(badness)
        # joints with nothing to bend (ends, nodes) keep a neutral colour
        bent = np.zeros(sk.n_joints, dtype=bool)
        bent[[c.joint for c in check.checks if c.bends]] = True
        joint_rgb[~bent] = colors.MESH_COLOUR
        vb = check.vertex_badness
        vertex_rgb = np.tile(np.asarray(colors.MESH_COLOUR, dtype=np.float64), (len(vb), 1))
        near = np.isfinite(vb)
        vertex_rgb[near] = colors.badness_colours(vb[near])
        self.viewport.set_check(vertex_rgb, joint_rgb)

    def _set_laplacian(self, on: bool):
        self.controller.set_deformation("laplacian" if on else "lbs")

    def colour_bones(self):
        rig = self.controller.rig
        if rig is None:
            return
        tip, dragging = self.viewport.pose_handler.highlighted()
        sk = rig.skeleton
        chain = bone_chain(sk, tip) if (tip is not None and self.mode == Mode.POSE) else ()
        rgb = scene.bone_colours(sk, chain, colors.BONE_DRAG_COLOUR if dragging
                                 else colors.BONE_HOVER_COLOUR)
        self.viewport.set_bone_colours(rgb)

    def _on_building(self, running: bool):
        self.progress_bar.setVisible(running)
        self.act_build.setEnabled(True)
        if running:
            self.progress_bar.setValue(0)

    def _on_progress(self, stage: str, fraction: float):
        self.progress_bar.setValue(round(100 * fraction))
        if stage != "done":
            self.progress_bar.setFormat(f"{stage.capitalize()}: %p%")

    def _on_stroke(self, points, camera):
        self.controller.add_stroke(points, camera)

    def _on_tap(self, pixel, camera):
        """A click in Sketch mode: a joint on the bone under it (a ``joint`` edit)."""
        if self.controller.rig is None:
            self.show_message("Drag to draw a stroke along a limb; a click puts a joint on a "
                              "bone once there is a rig", "info")
            return
        self.controller.add_edit("joint", np.asarray(pixel, dtype=np.float64)[None], camera)

    def delete_selected_strokes(self):
        tool = self.viewport.edit_handler
        if self.mode == Mode.EDIT and tool is not None and tool.hover_joint is not None:
            tool.remove_joint(tool.hover_joint)
            return
        rows = self.stroke_panel.selected()
        if not rows:
            self.show_message("Select strokes in the Strokes panel to delete them", "info")
            return
        for row in reversed(rows):
            self.controller.delete_stroke(row)

    # ================================================================== pose actions
    def reset_bone(self):
        tool = self.viewport.pose_handler
        tip = tool.hover_tip
        if tip is None:
            self.show_message("Point at a bone in Pose mode, then Reset bone (Ctrl+R)",
                              "info")
            return
        self.controller.reset_bone(tip)


def bone_screen_point(window: MainWindow, tip: int, fraction: float = 0.6) -> np.ndarray:
    """A pixel on the bone ending at ``tip`` as it is shown (for tests and scripts)."""
    c = window.controller
    sk = c.rig.skeleton
    joints = c.posed_joints()
    root = sk.bone_root(tip)
    px, _ = window.viewport.camera().project(joints[[root, tip]])
    return px[0] + fraction * (px[1] - px[0])
