"""The editing session behind the app: mesh, strokes, bones, rig and pose, with undo.

A :class:`Session` is the plain, headless state of one open model.  The app
turns mouse events into calls on it (``add_stroke`` on a stroke release,
``begin_drag``/``drag_to``/``end_drag`` while a bone is dragged) and redraws
from its properties; it never imports Qt, so the same object drives the tests
and scripts.  This is the napari split: the model knows nothing of the view.

What it keeps
-------------
* the mesh and the parameters (:class:`~skeletor_core.params.Params`);
* the strokes, in drawing order, each with the sketched bones its projection
  gave (thesis 4.2-4.3, computed once per stroke, when it is added);
* the reference bones of all strokes (4.4), recomputed after every change;
* the rigs built from the strokes (segmentation, skeleton, skin weights), one
  per set of strokes and parameters, so that undoing a stroke brings back the
  rig that went with the strokes before it without a rebuild;
* the pose of the current rig, changed by drags (``spec/pose-format.md``);
* an undo history over stroke edits and pose edits.

Building a rig takes a while, so the session does not build: the caller runs
:func:`skeletor_core.pipeline.rig` on :meth:`Session.sketch_session` (the app
in a worker thread) and hands the result back with :meth:`Session.set_rig`,
together with the :meth:`Session.rig_key` it was built for.
"""

from __future__ import annotations

import itertools
import os
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import SkeletorError
from .params import DeformParams, Params
from .types import Mesh, Pose, SketchSession, Stroke

__all__ = ["HistoryEntry", "ImportedRig", "Session"]

#: Parameter groups that change a stroke's sketched bones (the rest act later).
_PROJECTION_GROUPS = ("projection", "smoothing", "topology")

#: How many edits the undo history keeps.
HISTORY_LIMIT = 500
#: How many built rigs are kept for undo (each holds a segmentation and weights).
RIG_CACHE_SIZE = 12


@dataclass(frozen=True, eq=False)
class HistoryEntry:
    """One state of the undo history.

    Attributes
    ----------
    strokes : tuple of (int, Stroke)
        The strokes, each with the session-wide id it was given when added.
    pose : Pose or None
        The pose, or ``None`` for the rest pose.
    pose_rig : object
        The rig the pose belongs to (a pose only means something on its rig).
    label : str
        What the edit that led to this state did ("Add stroke 3"...).
    """

    strokes: tuple
    pose: Pose | None
    pose_rig: object
    label: str


@dataclass(eq=False)
class ImportedRig:
    """A rig read from a file (a rigged glTF) rather than built from strokes.

    It has the attributes of :class:`~skeletor_core.pipeline.RigResult` that
    posing and export use.
    """

    mesh: Mesh
    skeleton: object
    weights: object
    segmentation: object = None
    session: SketchSession = field(default_factory=SketchSession)
    analysis: object = None
    metrics: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)


class Session:
    """The state of one open model, with undo and redo.

    Parameters
    ----------
    mesh : Mesh
    params : Params, optional
        Thesis defaults when omitted.
    strokes : sequence of Stroke, optional
        Strokes the session starts with (an opened sketch session); they are
        the saved state, so the session starts unmodified.
    rig : RigResult or ImportedRig, optional
        A rig to start with (e.g. read from a rigged glTF).
    pose : Pose, optional
        The pose of ``rig`` to start in (a glTF's animation end pose).

    Notes
    -----
    Every method that edits strokes or the pose records an undo step.
    Changing parameters does not (they are settings, not part of the drawing);
    it re-projects the strokes and makes the rig out of date.
    """

    def __init__(self, mesh: Mesh, params: Params | None = None, strokes=(), rig=None,
                 pose: Pose | None = None):
        if not isinstance(mesh, Mesh):
            raise TypeError(f"mesh must be a skeletor_core.types.Mesh, got {type(mesh).__name__}")
        self.mesh = mesh
        self._params = params if params is not None else Params()
        if not isinstance(self._params, Params):
            raise TypeError(f"params must be a Params, got {type(self._params).__name__}")
        self._ids = itertools.count()
        self._bones: dict[int, list] = {}      # stroke id -> its sketched bones (stroke index 0)
        self._reference: dict = {}             # key -> list of ReferenceBone
        self._rigs: OrderedDict = OrderedDict()  # rig key -> RigResult
        self._rig = None                       # the rig shown and posed (may be out of date)
        self._imported = rig
        strokes = tuple(self._check_stroke(s, f"strokes[{i}]") for i, s in enumerate(strokes))
        if pose is not None:
            if rig is None:
                raise ValueError("pose needs the rig it belongs to (rig=...)")
            if not isinstance(pose, Pose) or pose.rotations.shape[0] != rig.skeleton.n_joints:
                raise ValueError(f"pose must be a Pose with {rig.skeleton.n_joints} rotations")
        entry = HistoryEntry(tuple((next(self._ids), s) for s in strokes), pose,
                             rig if pose is not None else None, "Open")
        self._history = [entry]
        self._index = 0
        self._saved = entry.strokes
        self._drag = None
        if rig is not None:
            self._check_rig(rig)
            self._rig = rig

    # ------------------------------------------------------------------ state
    @property
    def _state(self) -> HistoryEntry:
        return self._history[self._index]

    @property
    def params(self) -> Params:
        return self._params

    @property
    def strokes(self) -> tuple:
        """tuple of Stroke: the strokes in drawing order."""
        return tuple(s for _, s in self._state.strokes)

    @property
    def n_strokes(self) -> int:
        return len(self._state.strokes)

    @property
    def stroke_ids(self) -> tuple:
        """tuple of int: a session-wide id per stroke (stable across undo and delete)."""
        return tuple(i for i, _ in self._state.strokes)

    @property
    def modified(self) -> bool:
        """True when the strokes differ from the last opened or saved ones."""
        return not _same_strokes(self._state.strokes, self._saved)

    def mark_saved(self) -> None:
        """Record the current strokes as saved (after writing the session file)."""
        self._saved = self._state.strokes

    # --------------------------------------------------------------- strokes
    @staticmethod
    def _check_stroke(stroke, name: str = "stroke") -> Stroke:
        if not isinstance(stroke, Stroke):
            raise TypeError(f"{name} must be a skeletor_core.types.Stroke, got "
                            f"{type(stroke).__name__}")
        return stroke

    def add_stroke(self, stroke: Stroke) -> list:
        """Add a stroke: project it into the mesh and record an undo step.

        Parameters
        ----------
        stroke : Stroke

        Returns
        -------
        list of SketchedBone
            The sketched bones of the new stroke; empty when every ray missed
            the mesh (the stroke is kept: missing is a normal user action and
            undo removes it like any other).
        """
        self._check_stroke(stroke)
        sid = next(self._ids)
        bones = self._project(sid, stroke)
        strokes = self._state.strokes + ((sid, stroke),)
        self._push(strokes, f"Add stroke {len(strokes)}")
        return self._indexed(bones, len(strokes) - 1)

    def delete_stroke(self, index: int) -> None:
        """Remove the stroke at ``index`` (0-based) and record an undo step."""
        strokes = self._state.strokes
        index = _check_index(index, len(strokes), "index")
        self._push(strokes[:index] + strokes[index + 1:], f"Delete stroke {index + 1}")

    def clear_strokes(self) -> None:
        """Remove every stroke (one undo step)."""
        if self._state.strokes:
            self._push((), "Clear strokes")

    def replace_strokes(self, strokes, label: str = "Replace strokes") -> None:
        """Set all strokes at once (e.g. a recovered autosave), one undo step."""
        strokes = tuple(self._check_stroke(s, f"strokes[{i}]") for i, s in enumerate(strokes))
        self._push(tuple((next(self._ids), s) for s in strokes), label)

    def _push(self, strokes: tuple, label: str, pose=None, pose_rig=None) -> None:
        if self._drag is not None:
            self._drag = None
        entry = HistoryEntry(strokes, pose, pose_rig, label)
        del self._history[self._index + 1:]
        self._history.append(entry)
        if len(self._history) > HISTORY_LIMIT:
            drop = len(self._history) - HISTORY_LIMIT
            del self._history[:drop]
        self._index = len(self._history) - 1
        self._sync_rig()
        self._forget_unused_bones()

    # --------------------------------------------------------------- undo
    @property
    def can_undo(self) -> bool:
        return self._index > 0

    @property
    def can_redo(self) -> bool:
        return self._index < len(self._history) - 1

    @property
    def undo_label(self) -> str | None:
        """What :meth:`undo` would undo, or ``None``."""
        return self._state.label if self.can_undo else None

    @property
    def redo_label(self) -> str | None:
        """What :meth:`redo` would redo, or ``None``."""
        return self._history[self._index + 1].label if self.can_redo else None

    def undo(self) -> bool:
        """Go back one edit; False when there is nothing to undo."""
        if not self.can_undo:
            return False
        self._drag = None
        self._index -= 1
        self._sync_rig()
        return True

    def redo(self) -> bool:
        """Re-apply the last undone edit; False when there is nothing to redo."""
        if not self.can_redo:
            return False
        self._drag = None
        self._index += 1
        self._sync_rig()
        return True

    # --------------------------------------------------------------- bones
    def _project(self, sid: int, stroke: Stroke) -> list:
        bones = self._bones.get(sid)
        if bones is None:
            from .sketch import project_stroke

            bones = list(project_stroke(self.mesh, stroke, self._params, stroke_index=0))
            self._bones[sid] = bones
        return bones

    @staticmethod
    def _indexed(bones, index: int) -> list:
        return [b if b.stroke == index else replace(b, stroke=index) for b in bones]

    def _forget_unused_bones(self) -> None:
        alive = {sid for entry in self._history for sid, _ in entry.strokes}
        for sid in [s for s in self._bones if s not in alive]:
            del self._bones[sid]

    def stroke_bones(self, index: int) -> list:
        """list of SketchedBone: the sketched bones of the stroke at ``index``."""
        strokes = self._state.strokes
        index = _check_index(index, len(strokes), "index")
        sid, stroke = strokes[index]
        return self._indexed(self._project(sid, stroke), index)

    @property
    def hit(self) -> tuple:
        """tuple of bool: whether each stroke gave a sketched bone (hit the mesh)."""
        return tuple(bool(self.stroke_bones(i)) for i in range(self.n_strokes))

    @property
    def sketched_bones(self) -> list:
        """list of SketchedBone: every stroke's bones, in stroke order (thesis 4.2-4.3)."""
        out = []
        for i in range(self.n_strokes):
            out.extend(self.stroke_bones(i))
        return out

    @property
    def reference_bones(self) -> list:
        """list of ReferenceBone: the sketched bones clustered and merged (thesis 4.4)."""
        key = (self.stroke_ids, self._params)
        ref = self._reference.get(key)
        if ref is None:
            bones = self.sketched_bones
            if bones:
                from .sketch import cluster_bones

                ref = list(cluster_bones(self.mesh, bones, self._params))
            else:
                ref = []
            if len(self._reference) > 64:
                self._reference.clear()
            self._reference[key] = ref
        return ref

    def cluster_of(self) -> dict:
        """dict ``(stroke, piece) -> reference bone index`` for every merged sketched bone."""
        out = {}
        for r, ref in enumerate(self.reference_bones):
            for member in ref.members:
                out[tuple(member)] = r
        return out

    # --------------------------------------------------------------- params
    def set_params(self, params: Params) -> None:
        """Use other parameters: strokes are re-projected and the rig goes out of date."""
        if not isinstance(params, Params):
            raise TypeError(f"params must be a Params, got {type(params).__name__}")
        if params == self._params:
            return
        old, self._params = self._params, params
        if any(getattr(old, g) != getattr(params, g) for g in _PROJECTION_GROUPS):
            self._bones.clear()
        self._sync_rig()

    # --------------------------------------------------------------- rig
    def rig_key(self) -> tuple:
        """A hashable key of what a rig is built from: the strokes and the parameters.

        Posing parameters (``params.deform``) are left out: they do not change the rig.
        """
        return (self.stroke_ids, replace(self._params, deform=DeformParams()))

    def sketch_session(self, session_path=None, mesh_path=None) -> SketchSession:
        """The strokes as a :class:`SketchSession` (the shared file format).

        Parameters
        ----------
        session_path : str, optional
            Where the session file will be written: the mesh path is made
            relative to its folder, as the format asks.
        mesh_path : str, optional
            The mesh file; defaults to ``mesh.path``.
        """
        mesh_path = mesh_path or self.mesh.path
        rel = None
        if mesh_path:
            if session_path:
                folder = os.path.dirname(os.path.abspath(os.fspath(session_path)))
                try:
                    rel = os.path.relpath(os.path.abspath(mesh_path), folder)
                except ValueError:  # another drive on Windows
                    rel = os.path.abspath(mesh_path)
            else:
                rel = os.path.abspath(mesh_path)
        return SketchSession(strokes=self.strokes, mesh=rel)

    def _check_rig(self, rig) -> None:
        for name in ("skeleton", "weights"):
            if getattr(rig, name, None) is None:
                raise ValueError(f"rig.{name} is missing: only a complete rig can be posed")
        if rig.weights.joints.shape[0] != self.mesh.n_vertices:
            raise ValueError(
                f"rig.weights has {rig.weights.joints.shape[0]} rows but the mesh has "
                f"{self.mesh.n_vertices} vertices")

    def set_rig(self, result, key) -> bool:
        """Hand back a rig built for ``key`` (from :meth:`rig_key`).

        Returns
        -------
        bool
            True when the rig is for the current strokes and parameters, and is
            now the session's rig; a rig for an older key is kept for undo only.
        """
        if getattr(result, "skeleton", None) is None:
            raise ValueError("result must be a complete RigResult (run the pipeline to the end)")
        self._rigs[key] = result
        self._rigs.move_to_end(key)
        while len(self._rigs) > RIG_CACHE_SIZE:
            self._rigs.popitem(last=False)
        if key == self.rig_key():
            self._sync_rig()
            return True
        return False

    def _sync_rig(self) -> None:
        """Show the rig of the current strokes if one was built, else keep the last one."""
        key = self.rig_key()
        rig = self._rigs.get(key)
        if not self._state.strokes:
            self._rig = self._imported  # no strokes: no rig, unless one was opened
            return
        if rig is not None:
            self._rig = rig

    @property
    def rig(self):
        """The rig shown and posed: the one for the current strokes, or the last built.

        ``None`` before the first build.  See :attr:`rig_is_current`.
        """
        return self._rig

    @property
    def rig_is_current(self) -> bool:
        """True when :attr:`rig` was built from the current strokes and parameters."""
        if self._rig is None:
            return False
        if self._rig is self._imported:
            return not self._state.strokes
        return self._rigs.get(self.rig_key()) is self._rig

    @property
    def imported(self) -> bool:
        """True when the rig came from a file rather than from strokes."""
        return self._rig is not None and self._rig is self._imported

    # --------------------------------------------------------------- pose
    def _require_rig(self):
        if self._rig is None:
            raise SkeletorError("there is no rig to pose yet: draw strokes and build the rig")
        return self._rig

    @property
    def pose(self) -> Pose | None:
        """The pose of :attr:`rig` (identity rotations for the rest pose), or None."""
        if self._rig is None:
            return None
        state = self._state
        if self._drag is not None:
            return self._drag["pose"]
        if state.pose is not None and state.pose_rig is self._rig:
            return state.pose
        return Pose.identity(self._rig.skeleton.n_joints)

    @property
    def is_posed(self) -> bool:
        pose = self.pose
        return pose is not None and not pose.is_identity

    def posed_joints(self) -> np.ndarray:
        """(J, 3) float64: joint positions under the current pose."""
        from .deform import posed_joints

        rig = self._require_rig()
        return posed_joints(rig.skeleton, self.pose)

    def drag_joint_of(self, joint: int) -> int:
        """The joint a drag on the bone ending at ``joint`` moves: the bone's tip.

        A bone runs from an articulation joint through interior nodes to the
        next articulation joint (:meth:`Skeleton.bones`); grabbing it anywhere
        drags its tip, and its root joint stays fixed (thesis 7.1).
        """
        sk = self._require_rig().skeleton
        joint = _check_index(joint, sk.n_joints, "joint")
        while sk.kinds[joint] == "node" and len(sk.children[joint]) == 1:
            joint = int(sk.children[joint][0])
        return joint

    def begin_drag(self, joint: int) -> None:
        """Start dragging ``joint``: the bone ending at it turns about its root joint.

        Raises
        ------
        ValueError
            ``joint`` is a root (no bone ends at it) or not a joint index.
        """
        rig = self._require_rig()
        joint = _check_index(joint, rig.skeleton.n_joints, "joint")
        from .deform import select_bone

        select_bone(rig.skeleton, joint)  # validates: a root has no bone to turn
        start = self.pose
        self._drag = {"joint": joint, "start": start, "pose": start, "target": None}

    @property
    def dragging(self) -> int | None:
        """The joint being dragged, or None."""
        return None if self._drag is None else self._drag["joint"]

    def drag_to(self, target) -> Pose:
        """Move the dragged joint toward ``target`` (3,): the pose rotates its bone."""
        from .deform import drag

        if self._drag is None:
            raise SkeletorError("no drag in progress: call begin_drag first")
        target = np.asarray(target, dtype=np.float64)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"target must be 3 finite numbers, got shape {target.shape}")
        rig = self._rig
        pose = drag(rig.skeleton, self._drag["start"], self._drag["joint"], target)
        self._drag["pose"] = pose
        self._drag["target"] = target
        return pose

    def end_drag(self) -> bool:
        """Finish the drag; records an undo step when the pose changed."""
        if self._drag is None:
            return False
        d, self._drag = self._drag, None
        if d["target"] is None or np.array_equal(d["pose"].rotations, d["start"].rotations):
            return False
        name = self._rig.skeleton.names[d["joint"]]
        self._push(self._state.strokes, f"Pose {name}", pose=d["pose"], pose_rig=self._rig)
        return True

    def cancel_drag(self) -> None:
        """Abandon the drag in progress, back to the pose before it."""
        self._drag = None

    def reset_bone(self, joint: int) -> bool:
        """Put the bone ``joint`` lies on back to its rest orientation (one undo step).

        The bones below keep their own rotations relative to it
        (:func:`skeletor_core.deform.reset_bone`).  False when it was at rest.
        """
        from .deform import reset_bone

        rig = self._require_rig()
        joint = _check_index(joint, rig.skeleton.n_joints, "joint")
        pose = self.pose
        new = reset_bone(rig.skeleton, pose, joint)
        if np.array_equal(new.rotations, pose.rotations):
            return False
        self._push(self._state.strokes, f"Reset {rig.skeleton.names[joint]}", pose=new,
                   pose_rig=self._rig)
        return True

    def reset_pose(self) -> bool:
        """Back to the rest pose (one undo step); False when already at rest."""
        if self._rig is None or not self.is_posed:
            return False
        self._push(self._state.strokes, "Reset pose", pose=None, pose_rig=None)
        return True


def _same_strokes(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(x[0] == y[0] for x, y in zip(a, b))


def _check_index(index, n: int, name: str) -> int:
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(index).__name__}")
    index = int(index)
    if not 0 <= index < n:
        raise IndexError(f"{name} must be in 0..{n - 1}, got {index}")
    return index
