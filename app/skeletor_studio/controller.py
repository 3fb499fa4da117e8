"""The Qt controller: the one place that owns the signals and the rig worker thread.

The window and the viewport never touch the core directly: they call the
controller, which calls the headless :class:`skeletor_core.session.Session`,
and read the model through the controller's read-only properties
(:attr:`Controller.mesh`, :attr:`~Controller.analysis`, :attr:`~Controller.rig`,
:meth:`~Controller.posed_vertices`...).  The session announces its own
changes (:data:`skeletor_core.session.EVENTS`); the controller turns each into
the Qt signal of the same name, on the GUI thread, and adds the app's own
(files, builds, messages).  Building the rig (:func:`skeletor_core.pipeline.rig`
on the session's sketch analysis: segmentation, skeleton, skinning) runs in a
:class:`RigWorker` thread with progress, so the window keeps responding; a
build asked for while one runs is queued and merged.

Errors the user can act on (a file that does not load, a stroke that misses,
a build that fails) come out as :attr:`Controller.message` (status bar) or
:attr:`Controller.failed` (a dialog) in plain words; the session is left as
it was, so the window keeps working.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
import traceback

import numpy as np
from PySide6 import QtCore

from skeletor_core.errors import SkeletorError
from skeletor_core.params import Params, with_value
from skeletor_core.session import ImportedRig, Session
from skeletor_core.types import SketchSession, Stroke

#: A build that takes longer than this (seconds) turns "update after each stroke" off.
AUTO_UPDATE_LIMIT_S = 1.0

#: The Qt signal of :class:`Controller` each session event
#: (:data:`skeletor_core.session.EVENTS`) becomes.
QT_SIGNAL_OF = {"params_changed": "params_changed", "strokes_changed": "strokes_changed",
                "history_changed": "state_changed", "rig_changed": "rig_changed",
                "deformation_changed": "deformation_changed", "pose_changed": "pose_changed"}

#: Extensions of sketch-session files.
SKETCH_SUFFIXES = (".json",)
GLTF_SUFFIXES = (".glb", ".gltf")


def autosave_path(folder: str, mesh_path: str) -> str:
    """The autosave file of a mesh: one per mesh file, in the autosave folder."""
    full = os.path.abspath(mesh_path)
    stem = os.path.splitext(os.path.basename(full))[0] or "mesh"
    digest = hashlib.sha1(full.encode("utf-8")).hexdigest()[:10]
    return os.path.join(folder, f"{stem}-{digest}.autosave.json")


class RigWorker(QtCore.QThread):
    """Runs the pipeline on a snapshot of the session, off the GUI thread.

    Signals carry the ``key`` it was started with, so that a result for
    strokes that have changed since is recognised.
    """

    progressed = QtCore.Signal(str, float)
    succeeded = QtCore.Signal(object, object, float, object)  # result, key, seconds, deformer
    failed = QtCore.Signal(str, object)                # message, key

    def __init__(self, mesh, sketch: SketchSession, params: Params, key, analysis=None,
                 parent=None):
        super().__init__(parent)
        self.mesh = mesh
        self.sketch = sketch
        self.params = params
        self.key = key
        self.analysis = analysis

    def run(self):
        from skeletor_core.pipeline import rig

        t0 = time.perf_counter()
        try:
            result = rig(self.mesh, self.sketch, self.params, analysis=self.analysis,
                         progress=lambda stage, frac: self.progressed.emit(stage, float(frac)))
        except SkeletorError as exc:
            self.failed.emit(str(exc), self.key)
        except Exception as exc:  # noqa: BLE001 (a bug in a stage: say so, keep the window)
            traceback.print_exc()
            self.failed.emit(f"the rig could not be built ({type(exc).__name__}: {exc})",
                             self.key)
        else:
            seconds = time.perf_counter() - t0
            self.succeeded.emit(result, self.key, seconds, self._deformer(result))

    def _deformer(self, result):
        """The posing solver of the new rig, made here so the first drag does not wait
        (the session keeps it: :meth:`Session.set_rig`)."""
        try:
            from skeletor_core.deform.proxy import make_deformer

            return make_deformer(self.mesh, result, self.params)
        except Exception:  # noqa: BLE001 (posing reports its own errors when used)
            return None


class CheckWorker(QtCore.QThread):
    """Runs the deformation check (:func:`skeletor_core.deform.check.check_deformation`)
    on a snapshot of the rig, off the GUI thread: it bends every articulation joint."""

    succeeded = QtCore.Signal(object, float)   # the JointChecks, seconds
    failed = QtCore.Signal(str)

    def __init__(self, mesh, skeleton, weights, method: str, params: Params, parent=None):
        super().__init__(parent)
        self.mesh = mesh
        self.skeleton = skeleton
        self.weights = weights
        self.method = method
        self.params = params

    def run(self):
        from skeletor_core.deform.check import check_deformation

        t0 = time.perf_counter()
        try:
            checks = check_deformation(self.mesh, self.skeleton, self.weights, self.method,
                                       self.params)
        except (SkeletorError, ValueError) as exc:
            self.failed.emit(str(exc))
        except Exception as exc:  # noqa: BLE001 (a bug: say so, keep the window)
            traceback.print_exc()
            self.failed.emit(f"unexpected error ({type(exc).__name__}: {exc})")
        else:
            self.succeeded.emit(checks, time.perf_counter() - t0)


class DeformationCheck:
    """The result of the last deformation check, for the rig it was made on.

    Attributes
    ----------
    rig : RigResult or ImportedRig
    method : str
        The deformation it bent the joints with.
    checks : list of skeletor_core.deform.check.JointCheck
    seconds : float
    vertex_badness : (V,) float64
        Per vertex of the mesh shown: the badness of the nearest joint whose
        neighbourhood (:attr:`JointCheck.near`) holds it, NaN where none does
        (a torso vertex near the chest and the head takes the nearer one's).
    """

    def __init__(self, rig, method, checks, seconds, vertices, vertex_map=None):
        self.rig = rig
        self.method = method
        self.checks = checks
        self.seconds = seconds
        from skeletor_core.deform.check import vertex_badness

        bad = vertex_badness(checks, vertices, rig.skeleton.positions)
        self.vertex_badness = bad if vertex_map is None else bad[vertex_map]

    @property
    def flagged(self) -> list:
        """The names of the joints that deform badly, worst first."""
        names = self.rig.skeleton.names
        return [names[c.joint] for c in sorted(self.checks, key=lambda c: -c.badness)
                if c.flagged]


class WarmUp(QtCore.QThread):
    """Builds a new mesh's proxy (a big mesh's simplified copy), ray engine and caches
    off the GUI thread, so the first stroke is as quick as the next ones
    (:attr:`Session.work_mesh`, :func:`skeletor_core.sketch.prepare_mesh`)."""

    def __init__(self, session, parent=None):
        super().__init__(parent)
        self.session = session

    def run(self):
        try:
            from skeletor_core.sketch import prepare_mesh
        except ImportError:
            return
        try:
            prepare_mesh(self.session.work_mesh)
        except Exception:  # noqa: BLE001 (only a warm-up: the first stroke builds it)
            traceback.print_exc()


class Controller(QtCore.QObject):
    """Owns the session, the worker thread, autosave and the signals of the app.

    Parameters
    ----------
    autosave_dir : str, optional
        Where autosaved strokes go; no autosave when ``None``.
    """

    #: A new mesh or session replaced the old one: redraw everything.
    session_replaced = QtCore.Signal()
    #: Strokes, sketched bones or reference bones changed (the session's event).
    strokes_changed = QtCore.Signal()
    #: The rig (parts, skeleton) changed or went in or out of date (the session's event).
    rig_changed = QtCore.Signal()
    #: The pose or the posed mesh changed (the session's event).
    pose_changed = QtCore.Signal()
    #: How the pose deforms the mesh changed (the session's event).
    deformation_changed = QtCore.Signal()
    #: Undo/redo availability, modified flag (the session's history_changed), file
    #: name or the auto-update setting changed.
    state_changed = QtCore.Signal()
    #: A build started (True) or ended (False).
    building = QtCore.Signal(bool)
    #: Build progress: stage name, fraction done.
    progress = QtCore.Signal(str, float)
    #: A message for the status bar: text, level ("info", "warning", "error").
    message = QtCore.Signal(str, str)
    #: Something the user asked for failed: summary, plain-words reason (for a dialog).
    failed = QtCore.Signal(str, str)
    #: The parameters changed (the session's event).
    params_changed = QtCore.Signal()
    #: A file was opened or saved (its path), for the recent-files list.
    file_used = QtCore.Signal(str)
    #: A deformation check started (True) or ended (False); :attr:`Controller.check`.
    checking = QtCore.Signal(bool)
    #: :attr:`Controller.check` changed: a new check, or the old one is gone with its rig.
    check_changed = QtCore.Signal()
    #: A session event (session, event type), from any thread; handled on the GUI thread.
    _session_event = QtCore.Signal(object, str)

    def __init__(self, autosave_dir: str | None = None, parent=None):
        super().__init__(parent)
        self.session: Session | None = None
        self.mesh_path: str | None = None
        self.session_path: str | None = None
        self.autosave_dir = autosave_dir
        self.auto_update = True
        self.auto_update_chosen = False
        self.last_build_s: float | None = None
        self.last_stroke_s: float | None = None
        #: Seconds the last joint edit took to apply (its edits and the skinning).
        self.last_edit_s: float | None = None
        self._worker: RigWorker | None = None
        self._check_worker: CheckWorker | None = None
        self._check: DeformationCheck | None = None
        self._pending = False
        self._warmups = []
        self._strokes_announced = None  # perf_counter() of the last strokes_changed
        # a session event emitted in another thread is queued to this object's (the GUI's)
        self._session_event.connect(self._relay)

    # ------------------------------------------------------------------ helpers
    def _guard(self, what: str, fn, *args, dialog: bool = True, **kwargs):
        """Run ``fn``; an error becomes a plain message and the state is kept."""
        try:
            return fn(*args, **kwargs)
        except (SkeletorError, OSError, ValueError) as exc:
            text = str(exc) or type(exc).__name__
            self.message.emit(f"Could not {what}: {text}", "error")
            if dialog:
                self.failed.emit(f"Could not {what}", text)
        except Exception as exc:  # noqa: BLE001 (a bug: say it in plain words, go on)
            traceback.print_exc(file=sys.stderr)
            text = f"unexpected error ({type(exc).__name__}: {exc})"
            self.message.emit(f"Could not {what}: {text}", "error")
            if dialog:
                self.failed.emit(f"Could not {what}", text)
        return None

    @property
    def display_name(self) -> str:
        """The name the window title shows: the session file, else the mesh file."""
        path = self.session_path or self.mesh_path
        return os.path.basename(path) if path else "untitled"

    @property
    def modified(self) -> bool:
        return self.session is not None and self.session.modified

    @property
    def is_building(self) -> bool:
        return self._worker is not None

    # ------------------------------------------------------------------ the model, read-only
    @property
    def mesh(self):
        """The open Mesh, or None."""
        return self.session.mesh if self.session is not None else None

    @property
    def source(self):
        """The open file with its look (:class:`skeletor_core.io.LoadedMesh`), or None."""
        return self.session.source if self.session is not None else None

    @property
    def strokes(self) -> tuple:
        """The strokes in drawing order."""
        return self.session.strokes if self.session is not None else ()

    @property
    def analysis(self):
        """The strokes' SketchAnalysis (sketched and reference bones, hits), or None."""
        return self.session.analysis if self.session is not None else None

    def cluster_of(self) -> dict:
        """``(stroke, piece) -> reference bone index`` of every merged sketched bone."""
        return self.session.cluster_of() if self.session is not None else {}

    @property
    def rig(self):
        """The rig shown and posed (RigResult or ImportedRig), or None."""
        return self.session.rig if self.session is not None else None

    @property
    def undo_label(self) -> str | None:
        return self.session.undo_label if self.session is not None else None

    @property
    def redo_label(self) -> str | None:
        return self.session.redo_label if self.session is not None else None

    @property
    def deformation(self) -> str:
        """How the pose deforms the mesh (:data:`skeletor_core.session.DEFORMATIONS`)."""
        return self.session.deformation if self.session is not None else "laplacian"

    @property
    def is_posed(self) -> bool:
        """True when the rig is in a pose other than its rest pose."""
        return self.session is not None and self.session.rig is not None and \
            self.session.is_posed

    def posed_vertices(self):
        """(V, 3) of the mesh as posed, or None in the rest pose (or when posing fails)."""
        if self.session is None:
            return None
        return self._guard("pose the mesh", self.session.posed_vertices, dialog=False)

    def posed_joints(self):
        """(J, 3) joint positions under the current pose, or None without a rig."""
        return self.session.posed_joints() if self.session is not None else None

    def drag_joint_of(self, joint: int) -> int:
        """The joint a drag on the bone ending at ``joint`` moves (its tip)."""
        return self._require_session().drag_joint_of(joint)

    # ------------------------------------------------------------------ session events
    def _on_session_event(self, event) -> None:
        """A callback of the session: hand the event to the GUI thread (now, if on it)."""
        self._session_event.emit(event.source, event.type)

    def _relay(self, session, kind: str) -> None:
        """A session event, on the GUI thread: the app's part, then the Qt signal."""
        if session is not self.session:
            return                      # queued from a session that has been replaced
        if kind == "strokes_changed":
            self._strokes_announced = time.perf_counter()
            self._autosave()
        getattr(self, QT_SIGNAL_OF[kind]).emit()
        if kind == "rig_changed" and self._check is not None and self.check is None:
            self.clear_check()          # the check was of the rig before

    # ------------------------------------------------------------------ files
    def open_mesh(self, path: str) -> bool:
        """Open a mesh file (no strokes). False, with a message, when it fails."""
        return bool(self._guard(f"open {os.path.basename(path)}", self._open_mesh, path))

    def _open_mesh(self, path, strokes=(), session_path=None, rig=None, mirror=None,
                   sketch=None):
        from skeletor_core.io import load_mesh_detailed

        loaded = load_mesh_detailed(path)
        # mirror mode carries over to a mesh opened alone; a session file says its own
        mirror = self.mirror if mirror is None else mirror
        extras = {} if sketch is None else {"orientation": sketch.orientation,
                                            "joint_names": sketch.joint_names}
        self._replace(Session(loaded.mesh, strokes=strokes, rig=rig, mirror=mirror,
                              source=loaded, **extras), path, session_path)
        notes = "; ".join(loaded.notes)
        msg = f"Opened {os.path.basename(path)}: {loaded.mesh.n_vertices} vertices, " \
              f"{loaded.mesh.n_faces} faces"
        self.message.emit(msg + (f" ({notes})" if notes else ""), "info")
        self.file_used.emit(os.path.abspath(session_path or path))
        # a crash autosave of this mesh stays until it has been offered back: opening
        # makes a new session, so no strokes_changed autosaves over it
        self._auto_build()
        return True

    def _replace(self, session: Session, mesh_path, session_path):
        old = self.session
        if old is not None:
            # the settings carry over to the next model (before listening: no events)
            session.set_params(old.params)
            session.set_deformation(old.deformation)
        # what can still fail (projecting the strokes) happens before the switch: a file
        # that fails to open leaves the window as it was, its title, strokes and mesh
        session.hit  # noqa: B018 - the projections, kept by the session
        if old is not None:
            old.events.disconnect(self._on_session_event)
        session.events.connect(self._on_session_event)
        self.session = session
        self.mesh_path = os.path.abspath(mesh_path) if mesh_path else None
        self.session_path = os.path.abspath(session_path) if session_path else None
        self._pending = False
        self._check = None
        warm = WarmUp(session, self)
        warm.finished.connect(lambda w=warm: self._warmups.remove(w) if w in self._warmups
                              else None)
        self._warmups.append(warm)
        warm.start()
        self.session_replaced.emit()
        self.state_changed.emit()

    def open_sketch(self, path: str, on_current_mesh: bool = False) -> bool:
        """Open a sketch session; its mesh too when it names one that exists.

        ``on_current_mesh`` puts the strokes on the open mesh whatever the
        session names (``skeletor-studio MESH --sketch SESSION``).
        """
        return bool(self._guard(f"open {os.path.basename(path)}", self._open_sketch, path,
                                on_current_mesh))

    def _open_sketch(self, path, on_current_mesh=False):
        from skeletor_core.io import read_sketch, resolve_mesh_path

        sketch = read_sketch(path)
        mesh_path = resolve_mesh_path(sketch, path)
        if on_current_mesh and self.session is not None:
            mesh_path = None
            sketch = SketchSession(sketch.strokes, mesh=None, mirror=sketch.mirror,
                                   orientation=sketch.orientation,
                                   joint_names=sketch.joint_names)
        if mesh_path and os.path.isfile(mesh_path):
            return self._open_mesh(mesh_path, strokes=sketch.strokes, session_path=path,
                                   mirror=sketch.mirror, sketch=sketch)
        if self.session is None:
            raise SkeletorError(
                f"{os.path.basename(path)} names the mesh {sketch.mesh!r}, which does not "
                "exist; open the mesh first, then the session")
        warn = (f"the mesh it names ({sketch.mesh}) was not found, so its strokes are "
                f"shown on {os.path.basename(self.mesh_path or 'the current mesh')}"
                if sketch.mesh else None)
        self._replace(Session(self.session.mesh, params=self.session.params,
                              strokes=sketch.strokes, mirror=sketch.mirror,
                              source=self.session.source, orientation=sketch.orientation,
                              joint_names=sketch.joint_names), self.mesh_path, path)
        self.message.emit(f"Opened {os.path.basename(path)}: {len(sketch.strokes)} strokes"
                          + (f" ({warn})" if warn else ""), "warning" if warn else "info")
        self.file_used.emit(os.path.abspath(path))
        self._auto_build()
        return True

    def save_sketch(self, path: str | None = None) -> bool:
        """Write the strokes as a sketch session (``skeletor-sketch/1``)."""
        path = path or self.session_path
        if not path:
            raise ValueError("path is needed for a session that was never saved")
        return bool(self._guard(f"save {os.path.basename(path)}", self._save_sketch, path))

    def _save_sketch(self, path):
        from skeletor_core.io import write_sketch

        self._require_session()
        write_sketch(path, self.session.sketch_session(path, self.mesh_path))
        self.session.mark_saved()
        self.session_path = os.path.abspath(path)
        self._remove_autosave()
        self.message.emit(f"Saved {self.session.n_strokes} strokes to "
                          f"{os.path.basename(path)}", "info")
        self.file_used.emit(self.session_path)
        self.state_changed.emit()
        return True

    def open_rigged(self, path: str) -> bool:
        """Open a rigged glTF to pose it again."""
        return bool(self._guard(f"open {os.path.basename(path)}", self._open_rigged, path))

    def _open_rigged(self, path):
        from skeletor_core.io.gltf_import import import_glb

        rigged = import_glb(path)
        mesh = rigged.mesh
        rig = ImportedRig(mesh=mesh, skeleton=rigged.skeleton, weights=rigged.weights,
                          segmentation=rigged.segmentation)
        # a file with an animation opens in the pose it ends in
        self._replace(Session(mesh, rig=rig, pose=getattr(rigged, "pose", None),
                              source=rigged.loaded), path, None)
        self.message.emit(f"Opened the rig in {os.path.basename(path)}: "
                          f"{rigged.skeleton.n_joints} joints; switch to Pose mode (P) to "
                          "pose it", "info")
        self.file_used.emit(os.path.abspath(path))
        return True

    def open_any(self, path: str) -> bool:
        """Open a dropped or recent file by its kind: session, rigged glTF or mesh."""
        low = path.lower()
        if low.endswith(SKETCH_SUFFIXES):
            return self.open_sketch(path)
        if low.endswith(GLTF_SUFFIXES) and self._has_skin(path):
            return self.open_rigged(path)
        return self.open_mesh(path)

    @staticmethod
    def _has_skin(path: str) -> bool:
        from skeletor_core.errors import GltfError
        from skeletor_core.io.gltf_file import read_gltf

        try:
            return bool(read_gltf(path).list("skins"))
        except GltfError:  # the mesh loader then says what is wrong
            return False

    def export_glb(self, path: str, animate: bool = False, keep_nodes: bool = False,
                   part_colours: bool = False) -> bool:
        """Export the rigged model as glTF (``.glb``, or ``.gltf`` with its ``.bin``).

        The model keeps its look (the file's vertices, UVs, materials and
        textures); the skeleton is the articulation joints (``keep_nodes``:
        every bone node too), turned to glTF's +Y up and +Z front from the
        session's :attr:`orientation`.  The pose is baked in as shown, or with
        ``animate`` written as an animation from rest.
        """
        return bool(self._guard(f"export {os.path.basename(path)}", self._export_glb, path,
                                animate, keep_nodes, part_colours))

    def _export_glb(self, path, animate, keep_nodes=False, part_colours=False):
        from skeletor_core.io.gltf_export import export_rig

        rig = self._require_rig()
        session = self.session
        pose = session.pose if session.is_posed else None
        if animate and pose is None:
            raise SkeletorError("the rig is in its rest pose: pose it first (Pose mode) to "
                                "export an animation")
        if not session.rig_is_current and not session.imported:
            raise SkeletorError("the rig is out of date: build it (Ctrl+B) before exporting")
        # without the animation, a pose is baked in as shown (with the Laplacian
        # correction when it is on); with it, the rest pose and a clip to the pose
        baked = None if (animate or pose is None) else session.posed_vertices()
        summary = export_rig(path, session.source if session.source is not None else
                             session.mesh, rig.skeleton, rig.weights,
                             orientation=session.orientation, segmentation=rig.segmentation,
                             pose=pose, animate=animate, posed_vertices=baked,
                             keep_nodes=keep_nodes, part_colours=part_colours)
        if animate:
            extra = " with an animation from rest to the pose"
        elif pose is not None:
            extra = " in the current pose"
        else:
            extra = ""
        look = (f", {summary.materials} materials, {summary.images} textures"
                if summary.materials or summary.images else "")
        self.message.emit(f"Exported the rig to {os.path.basename(path)}{extra}: "
                          f"{summary.joints} joints{look}", "info")
        return True

    # ------------------------------------------------------------------ the character
    @property
    def orientation(self):
        """The character's up and front (:class:`skeletor_core.types.Orientation`)."""
        from skeletor_core.types import Orientation

        return self.session.orientation if self.session is not None else Orientation()

    def set_orientation(self, up: str, front: str) -> bool:
        """Declare which ways the character's up and front point; the rig is rebuilt."""
        from skeletor_core.types import Orientation

        def apply():
            self._require_session().set_orientation(Orientation(up, front))
            self._auto_build()
            return True

        return bool(self._guard("set the orientation", apply))

    def rename_joint(self, joint: int, name: str) -> bool:
        """Give a joint of the rig a name of the user's (saved in the session file)."""
        return bool(self._guard("rename the joint", lambda: self._require_session()
                                .rename_joint(joint, name) or True, dialog=False))

    def build_now(self, timeout_ms: int = 120000) -> bool:
        """Build the rig for the current strokes and wait for it (before an export)."""
        if self.session is None or self.session.rig_is_current:
            return self.session is not None
        self.build()
        return self.wait_for_build(timeout_ms) and self.session.rig_is_current

    def _require_session(self):
        if self.session is None:
            raise SkeletorError("no mesh is open")
        return self.session

    def _require_rig(self):
        rig = self._require_session().rig
        if rig is None:
            raise SkeletorError("there is no rig yet: draw strokes, then press Build")
        return rig

    # ------------------------------------------------------------------ autosave
    def autosave_file(self) -> str | None:
        if not self.autosave_dir or not self.mesh_path:
            return None
        return autosave_path(self.autosave_dir, self.mesh_path)

    def _autosave(self):
        path = self.autosave_file()
        if path is None or self.session is None:
            return
        if not self.session.modified:
            self._remove_autosave()
            return
        try:
            from skeletor_core.io import write_sketch

            os.makedirs(self.autosave_dir, exist_ok=True)
            write_sketch(path, self.session.sketch_session(None, self.mesh_path))
        except OSError as exc:
            self.message.emit(f"Could not autosave the strokes: {exc}", "warning")

    def _remove_autosave(self):
        path = self.autosave_file()
        if path and os.path.exists(path):
            try:
                os.remove(path)
            except OSError:
                pass

    def pending_recovery(self) -> SketchSession | None:
        """Strokes autosaved for the open mesh and never saved, or None."""
        path = self.autosave_file()
        if not path or not os.path.isfile(path):
            return None
        from skeletor_core.io import read_sketch

        try:
            sketch = read_sketch(path)
        except SkeletorError:
            self._remove_autosave()
            return None
        if not sketch.strokes or _same_strokes(sketch.strokes, self.session.strokes):
            return None
        return sketch

    def recover(self, sketch: SketchSession) -> None:
        """Bring back autosaved strokes (one undo step), in the mirror mode they had."""
        self.session.set_mirror(sketch.mirror)
        self.session.replace_strokes(sketch.strokes, "Recover autosaved strokes")
        self.message.emit(f"Recovered {len(sketch.strokes)} unsaved strokes", "info")
        self._auto_build()

    def discard_recovery(self) -> None:
        self._remove_autosave()

    def forget_autosave(self, path: str | None) -> None:
        """Remove the autosave ``path`` the user chose to discard.

        The window takes :meth:`autosave_file` when the user answers Discard
        and calls this once the strokes are really dropped (the window closed,
        another file opened), so that a discarded drawing is not offered for
        recovery at the next start.  Only a file in :attr:`autosave_dir` is
        removed.
        """
        if not path or not self.autosave_dir:
            return
        folder = os.path.abspath(self.autosave_dir)
        full = os.path.abspath(path)
        if os.path.dirname(full) != folder or not os.path.isfile(full):
            return
        try:
            os.remove(full)
        except OSError:
            pass

    # ------------------------------------------------------------------ strokes
    def add_stroke(self, points, camera) -> list:
        """A stroke was drawn: project it, show its bones, update the rig."""
        result = self._guard("add the stroke", self._add_stroke, points, camera, dialog=False)
        return result if result is not None else []

    def _add_stroke(self, points, camera):
        session = self._require_session()
        t0 = time.perf_counter()
        stroke = Stroke(camera=camera, points=np.asarray(points, dtype=np.float64))
        self._strokes_announced = None
        bones = session.add_stroke(stroke)
        # projection and clustering: until the session announced the new analysis
        # (the views redraw after that)
        self.last_stroke_s = (self._strokes_announced or time.perf_counter()) - t0
        if not bones:
            self.message.emit(
                f"Stroke {session.n_strokes} missed the model: draw along a limb, over the "
                "model (Ctrl+Z removes it)", "warning")
        else:
            n_ref = len(session.reference_bones)
            mirrored = ""
            if session.mirror:
                if session.mirror_plane is None:
                    mirrored = " (the model has no mirror-symmetry plane: drawn as is)"
                elif any(m == session.n_strokes - 1 for m, _ in session.mirror_strokes()):
                    mirrored = " and its mirror image"
                else:
                    mirrored = " (on the mirror plane: not doubled)"
            self.message.emit(
                f"Stroke {session.n_strokes}: {len(bones)} sketched bone"
                f"{'s' if len(bones) != 1 else ''}{mirrored}, {n_ref} reference bone"
                f"{'s' if n_ref != 1 else ''}", "info")
            self._auto_build()         # a missed stroke changes no bone: no rebuild
        return bones

    def add_edit(self, kind: str, points, camera) -> bool:
        """A joint edit: a tap (``joint``), a handle dragged (``move``) or removed.

        It is recorded like a stroke (undo removes it, the session file keeps
        it) and applied at once to the rig of the bone strokes (no new
        segmentation); the status bar says what it did.
        """
        def edit():
            session = self._require_session()
            if session.rig is None:
                raise SkeletorError("there is no rig to edit yet: draw strokes along the "
                                    "limbs, then Build (Ctrl+B)")
            stroke = Stroke(camera=camera, points=np.asarray(points, dtype=np.float64),
                            kind=kind)
            session.add_stroke(stroke)
            if not self._edit_now():
                self._request_build(auto=True)
            return True

        return bool(self._guard("edit the joints", edit, dialog=False))

    def _edit_now(self) -> bool:
        """Make the current rig from a rig of the same bone strokes: only the joint edits
        and the skinning run, here and now.  False when there is no such rig."""
        session = self.session
        if session is None or session.rig_is_current:
            return session is not None
        base = session.edit_base()
        if base is None:
            return False
        from skeletor_core.pipeline import rig

        t0 = time.perf_counter()
        result = rig(session.mesh, session.sketch_session(None, self.mesh_path),
                     session.params, base=base)
        session.set_rig(result, session.rig_key())
        self.last_edit_s = time.perf_counter() - t0
        if result.edits:
            last = result.edits[-1]
            what = {"joint": "Tapped a joint", "move": "Moved joint",
                    "remove": "Removed joint"}[last.kind]
            if last.applied:
                text = f"{what} {last.joint}" if last.kind != "joint" else \
                    f"Tapped: joint {last.joint} added"
                level = "info"
                if last.note:
                    text += f" ({last.note})"
            else:
                text, level = f"{what.split(' ')[0]}: nothing changed ({last.note})", "warning"
            self.message.emit(f"{text}; Ctrl+Z undoes it", level)
        return True

    def delete_stroke(self, index: int) -> None:
        def delete():
            self._require_session().delete_stroke(index)
            self.message.emit(f"Deleted stroke {index + 1} (Ctrl+Z brings it back)", "info")
            self._auto_build()
            return True

        self._guard("delete the stroke", delete, dialog=False)

    def clear_strokes(self) -> None:
        session = self._require_session()
        if session.n_strokes:
            session.clear_strokes()
            self.message.emit("Cleared all strokes (Ctrl+Z brings them back)", "info")

    def undo(self) -> bool:
        session = self.session
        if session is None or not session.can_undo:
            return False
        label = session.undo_label
        session.undo()
        self.message.emit(f"Undid: {label}", "info")
        self._auto_build()
        return True

    def redo(self) -> bool:
        session = self.session
        if session is None or not session.can_redo:
            return False
        label = session.redo_label
        session.redo()
        self.message.emit(f"Redid: {label}", "info")
        self._auto_build()
        return True

    # ------------------------------------------------------------------ mirror
    @property
    def mirror(self) -> bool:
        """Mirror mode: strokes drawn on one side also apply mirrored (issue 16)."""
        return self.session.mirror if self.session is not None else False

    @property
    def mirror_plane(self):
        """The open mesh's mirror-symmetry plane, or None (no mesh, or none found)."""
        return self.session.mirror_plane if self.session is not None else None

    def mirror_strokes(self) -> list:
        """(drawn stroke index, Stroke) of each mirror image in mirror mode."""
        return self.session.mirror_strokes() if self.session is not None else []

    def set_mirror(self, on: bool) -> None:
        """Turn mirror mode on or off (the Mirror toggle); says so when there is no plane."""
        def change():
            session = self._require_session()
            session.set_mirror(bool(on))
            plane = session.mirror_plane
            if not on:
                self.message.emit("Mirror off: strokes apply as drawn", "info")
            elif plane is None:
                self.message.emit("Mirror on, but this model has no mirror-symmetry plane: "
                                  "strokes apply as drawn", "warning")
            else:
                self.message.emit("Mirror on: every stroke also applies mirrored across the "
                                  f"model's symmetry plane (confidence {plane.confidence:.2f})",
                                  "info")
            self._auto_build()
            return True

        self._guard("switch mirror mode", change, dialog=False)

    def _auto_build(self):
        """After an edit: rebuild the rig when it is out of date and updates are automatic
        (joint edits alone always apply at once: no segmentation runs for them)."""
        session = self.session
        if session.n_strokes and not session.rig_is_current and session.edit_base() is not None:
            self._guard("edit the joints", self._edit_now, dialog=False)
            return
        if self.auto_update and session.n_strokes and any(session.hit):
            self._request_build(auto=True)

    # ------------------------------------------------------------------ params
    @property
    def params(self) -> Params:
        return self.session.params if self.session is not None else Params()

    def set_param(self, group: str, name: str, value) -> bool:
        """Change one thesis parameter: strokes are re-projected, the rig rebuilt."""
        def change():
            new = with_value(self.params, group, name, value)
            self._set_params(new)
            return True

        return bool(self._guard(f"set {group}.{name}", change, dialog=False))

    def reset_params(self) -> None:
        self._set_params(Params())
        self.message.emit("Parameters reset to the thesis defaults", "info")

    def _set_params(self, params: Params):
        session = self._require_session()
        if params == session.params:
            return
        session.set_params(params)
        self._auto_build()

    # ------------------------------------------------------------------ build
    def build(self) -> None:
        """Build the rig now (the Build button)."""
        self._guard("build the rig", self._request_build, auto=False, dialog=False)

    def set_auto_update(self, on: bool) -> None:
        self.auto_update = bool(on)
        self.auto_update_chosen = True
        if on and self.session is not None and not self.session.rig_is_current \
                and any(self.session.hit):
            self._request_build(auto=True)

    def _request_build(self, auto: bool):
        session = self._require_session()
        if session.n_strokes == 0:
            if auto:
                return
            raise SkeletorError("there are no strokes yet: in Sketch mode (S), drag along "
                                "each limb and the spine")
        if not any(session.hit):
            if auto:
                return
            raise SkeletorError("no stroke hit the model, so there is no bone to build "
                                "from; draw over the model")
        if session.rig_is_current and not session.imported:
            if not auto:
                self.message.emit("The rig is up to date", "info")
            return
        if session.edit_base() is not None and self._edit_now():
            return  # only joint edits changed: applied at once
        if self._worker is not None:
            self._pending = True
            return
        self._start_worker()

    def _start_worker(self):
        session = self.session
        # the sketch stage ran stroke by stroke in the session: the build goes on from it
        worker = RigWorker(session.mesh, session.sketch_session(None, self.mesh_path),
                           session.params, session.rig_key(), session.analysis, self)
        worker.session = session
        worker.progressed.connect(self.progress)
        worker.succeeded.connect(self._built)
        worker.failed.connect(self._build_failed)
        worker.finished.connect(self._worker_done)
        self._worker = worker
        self.building.emit(True)
        self.progress.emit("sketch", 0.0)
        worker.start()

    def _built(self, result, key, seconds, deformer=None):
        worker = self.sender()
        if worker is None or getattr(worker, "session", None) is not self.session:
            return
        current = self.session.set_rig(result, key, deformer=deformer,
                                       deform_params=worker.params.deform)
        self.last_build_s = seconds
        if current:
            seg = result.segmentation
            self.message.emit(
                f"Rig built in {seconds:.2f} s: {seg.count} parts, "
                f"{result.skeleton.n_joints} joints", "info")
            if seconds > AUTO_UPDATE_LIMIT_S and self.auto_update and not self.auto_update_chosen:
                self.auto_update = False
                self.message.emit(
                    f"Rig built in {seconds:.1f} s; it is slow on this model, so it now "
                    "updates only when you press Build (Rig menu to change)", "info")
                self.state_changed.emit()

    def _build_failed(self, text, key):
        worker = self.sender()
        if worker is None or getattr(worker, "session", None) is not self.session:
            return
        if key == self.session.rig_key():
            self.message.emit(f"Could not build the rig: {text}", "error")

    def _worker_done(self):
        worker = self.sender()
        if worker is not self._worker:
            return
        self._worker = None
        worker.deleteLater()
        self.building.emit(False)
        if self._pending and self.session is not None:
            self._pending = False
            if not self.session.rig_is_current and any(self.session.hit):
                self._start_worker()

    def wait_for_build(self, timeout_ms: int = 60000) -> bool:
        """Block until no build runs (tests, scripts, closing)."""
        deadline = time.perf_counter() + timeout_ms / 1000.0
        while self._worker is not None or self._pending:
            if time.perf_counter() > deadline:
                return False
            worker = self._worker
            if worker is not None:
                worker.wait(50)
            QtCore.QCoreApplication.processEvents()
        return True

    def shutdown(self):
        """Stop taking work and wait for the running build (the window is closing)."""
        self._pending = False
        for worker in (self._worker, self._check_worker):
            if worker is not None:
                worker.wait(30000)
        for warm in list(self._warmups):
            warm.wait(30000)

    # ------------------------------------------------------------------ deformation check
    @property
    def check(self) -> DeformationCheck | None:
        """The last deformation check, while its rig is the one shown; else None."""
        c = self._check
        if c is None or self.session is None or c.rig is not self.session.rig:
            return None
        return c

    @property
    def is_checking(self) -> bool:
        return self._check_worker is not None

    def check_deformation(self) -> None:
        """Bend every articulation joint of the rig (in a worker thread) and keep the result
        (:attr:`check`): how badly each joint and the mesh near it deform."""
        self._guard("check the deformation", self._start_check, dialog=False)

    def _start_check(self):
        session = self._require_session()
        rig = session.rig
        if rig is None:
            raise SkeletorError("there is no rig yet: draw strokes and build it first")
        if self._check_worker is not None:
            self.message.emit("A deformation check is already running", "info")
            return
        mesh, weights, vertex_map = session.mesh, rig.weights, None
        proxy = getattr(rig, "proxy", None)
        if proxy is not None and proxy.weights is not None:
            # a big mesh: bend its proxy, which the method ran on, and colour the full
            # mesh by each full vertex's nearest proxy vertex
            from scipy.spatial import cKDTree

            mesh, weights = proxy.proxy.mesh, proxy.weights
            vertex_map = cKDTree(mesh.vertices).query(session.mesh.vertices)[1]
        worker = CheckWorker(mesh, rig.skeleton, weights, session.deformation, session.params,
                             self)
        worker.rig = rig
        worker.vertex_map = vertex_map
        worker.succeeded.connect(self._checked)
        worker.failed.connect(lambda text: self.message.emit(
            f"Could not check the deformation: {text}", "error"))
        worker.finished.connect(self._check_done)
        self._check_worker = worker
        n = sum(1 for j in range(rig.skeleton.n_joints) if rig.skeleton.is_articulation(j))
        self.message.emit(f"Checking the deformation: bending {n} joints "
                          f"({session.deformation})…", "info")
        self.checking.emit(True)
        worker.start()

    def _checked(self, checks, seconds):
        worker = self.sender()
        if self.session is None or worker.rig is not self.session.rig:
            return  # the rig changed meanwhile: the check is of another one
        self._check = DeformationCheck(worker.rig, worker.method, checks, seconds,
                                       worker.mesh.vertices, worker.vertex_map)
        flagged = self._check.flagged
        bent = sum(1 for c in checks if c.bends)
        if flagged:
            text = (f"Deformation check ({worker.method}, {seconds:.1f} s): {len(flagged)} of "
                    f"{bent} joints deform badly: {', '.join(flagged)} (red). A stroke or a "
                    "joint edit there helps")
        else:
            text = (f"Deformation check ({worker.method}, {seconds:.1f} s): all {bent} joints "
                    "bend well")
        self.message.emit(text, "warning" if flagged else "info")
        self.check_changed.emit()

    def _check_done(self):
        worker = self.sender()
        if worker is self._check_worker:
            self._check_worker = None
            worker.deleteLater()
            self.checking.emit(False)

    def clear_check(self) -> None:
        """Forget the deformation check (its colours go)."""
        if self._check is not None:
            self._check = None
            self.check_changed.emit()

    def wait_for_check(self, timeout_ms: int = 120000) -> bool:
        """Block until no deformation check runs (tests, scripts)."""
        deadline = time.perf_counter() + timeout_ms / 1000.0
        while self._check_worker is not None:
            if time.perf_counter() > deadline:
                return False
            self._check_worker.wait(50)
            QtCore.QCoreApplication.processEvents()
        return True

    # ------------------------------------------------------------------ pose
    def set_deformation(self, method: str) -> None:
        """Pose with ``method`` (:data:`skeletor_core.session.DEFORMATIONS`)."""
        self._guard("change the deformation", lambda: self._require_session().set_deformation(
            method), dialog=False)

    def begin_drag(self, joint: int) -> bool:
        def start():
            self._require_session().begin_drag(joint)
            return True

        return bool(self._guard("drag the bone", start, dialog=False))

    def drag_to(self, target) -> None:
        self._guard("drag the bone", lambda: self._require_session().drag_to(target),
                    dialog=False)

    def settle_drag(self) -> None:
        """The drag paused: show its pose with the contact step (Session.settle_drag)."""
        self._guard("drag the bone", lambda: self._require_session().settle_drag(),
                    dialog=False)

    def end_drag(self) -> None:
        if self.session is not None:
            self.session.end_drag()

    def reset_bone(self, joint: int) -> None:
        self._guard("reset the bone", lambda: self._require_session().reset_bone(joint),
                    dialog=False)

    def reset_pose(self) -> None:
        if self.session is not None and self.session.reset_pose():
            self.message.emit("Back to the rest pose", "info")


def _same_strokes(a, b) -> bool:
    if len(a) != len(b):
        return False
    for s, t in zip(a, b):
        if s.camera.to_dict() != t.camera.to_dict() or not np.array_equal(s.points, t.points):
            return False
    return True


__all__ = ["Controller", "RigWorker", "autosave_path"]
