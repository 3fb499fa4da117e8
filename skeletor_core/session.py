"""The editing session behind the app: mesh, strokes, bones, rig and pose, with undo.

A :class:`Session` is the plain, headless state of one open model.  The app
turns mouse events into calls on it (``add_stroke`` on a stroke release,
``begin_drag``/``drag_to``/``end_drag`` while a bone is dragged) and redraws
when the session says what changed: every edit emits change events
(:attr:`Session.events`, see :data:`EVENTS`), as napari's models do.  It never
imports Qt, so the same object drives the tests and scripts: the model knows
nothing of the view.

What it keeps
-------------
* the mesh and the parameters (:class:`~skeletor_core.params.Params`);
* the strokes, in drawing order, each with the sketched bones its projection
  gave (thesis 4.2-4.3, computed once per stroke, when it is added);
* the model's own look (:attr:`Session.source`: the file's vertices, UVs and
  materials) for the export, the character's :attr:`Session.orientation` and
  the user's joint renames (:attr:`Session.joint_names`), all saved in the
  session file;
* whether the user draws one side only (:attr:`Session.mirror`, the session
  file's ``"mirror": true``): every stroke then also applies mirrored across
  the mesh's own symmetry plane (:mod:`skeletor_core.mirror`), and the mirror
  images come and go with the strokes they mirror (undo removes both);
* the reference bones of all strokes (4.4), recomputed after every change;
* the rigs built from the strokes (segmentation, skeleton, skin weights), one
  per set of strokes and parameters, so that undoing a stroke brings back the
  rig that went with the strokes before it without a rebuild;
* the pose of the current rig, changed by drags (``spec/pose-format.md``),
  the deformation that poses the mesh (:data:`DEFORMATIONS`), its solver and
  the posed vertices;
* an undo history over stroke edits and pose edits.

Building a rig takes a while, so the session does not build: the caller runs
:func:`skeletor_core.pipeline.rig` on :meth:`Session.sketch_session` and
:attr:`Session.analysis` (the app in a worker thread) and hands the result
back with :meth:`Session.set_rig`, together with the :meth:`Session.rig_key`
it was built for.
"""

from __future__ import annotations

import functools
import itertools
import os
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import SkeletorError
from .events import EmitterGroup
from .params import DeformParams, Params
from .types import Mesh, Orientation, Pose, SketchSession, Stroke

__all__ = ["DEFORMATIONS", "EVENTS", "HistoryEntry", "ImportedRig", "Session"]

#: What a :class:`Session` tells its listeners (``session.events.NAME``), in the
#: order it tells them after an edit; each is emitted once per edit that changed it.
#:
#: * ``params_changed``: :attr:`Session.params`;
#: * ``strokes_changed``: the strokes, or their analysis (:attr:`Session.analysis`:
#:   sketched and reference bones, which parameters change too);
#: * ``history_changed``: what undo and redo would do, or :attr:`Session.modified`;
#: * ``rig_changed``: :attr:`Session.rig` or whether it is current;
#: * ``deformation_changed``: :attr:`Session.deformation`;
#: * ``pose_changed``: :attr:`Session.pose` or the posed mesh
#:   (:meth:`Session.posed_vertices`: a new rig, deformation or posing parameters).
EVENTS = ("params_changed", "strokes_changed", "history_changed", "rig_changed",
          "deformation_changed", "pose_changed")

#: How a posed rig moves the mesh: plain linear blend skinning, LBS with the
#: Laplacian correction (thesis 2.6, 6.2.4; :mod:`skeletor_core.deform`), or dual
#: quaternion skinning (Kavan et al. 2007, :mod:`skeletor_core.deform.dqs`).
DEFORMATIONS = ("lbs", "laplacian", "dqs")

#: Parameter groups that change a stroke's sketched bones (the rest act later); the
#: proxy's change the mesh the strokes are projected on.
_PROJECTION_GROUPS = ("projection", "smoothing", "topology", "proxy")

#: The undo label of a joint edit, by stroke kind.
_EDIT_LABELS = {"joint": "Tap a joint", "move": "Move a joint", "remove": "Remove a joint"}

#: How many edits the undo history keeps.
HISTORY_LIMIT = 500
#: How many built rigs are kept for undo (each holds a segmentation and weights).
RIG_CACHE_SIZE = 12


def _edit(method):
    """Run a :class:`Session` method as one edit: its changes are emitted when it returns."""
    @functools.wraps(method)
    def run(self, *args, **kwargs):
        with self._changes():
            return method(self, *args, **kwargs)

    return run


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
    deformation : str
        How the pose moves the mesh, one of :data:`DEFORMATIONS`.
    mirror : bool
        Start in mirror mode (an opened session that says ``"mirror": true``).
    source : LoadedMesh, optional
        The file the mesh came from, with its look (what the export writes).
    orientation : Orientation, optional
        The character's up and front (glTF's by default).
    joint_names : dict or sequence of (str, str), optional
        The user's renames, automatic name to new name.

    Attributes
    ----------
    events : EmitterGroup
        One emitter per kind of change (:data:`EVENTS`):
        ``session.events.pose_changed.connect(callback)``.

    Notes
    -----
    Every method that edits strokes or the pose records an undo step.
    Changing parameters or the deformation does not (they are settings, not
    part of the drawing); new parameters re-project the strokes and make the
    rig out of date.
    """

    def __init__(self, mesh: Mesh, params: Params | None = None, strokes=(), rig=None,
                 pose: Pose | None = None, deformation: str = "laplacian",
                 mirror: bool = False, source=None, orientation: Orientation | None = None,
                 joint_names=()):
        if not isinstance(mesh, Mesh):
            raise TypeError(f"mesh must be a skeletor_core.types.Mesh, got {type(mesh).__name__}")
        if source is not None and getattr(source, "mesh", None) is not mesh:
            raise ValueError("source must be the LoadedMesh the mesh came from")
        self.mesh = mesh
        self.source = source
        self._orientation = orientation or Orientation()
        if not isinstance(self._orientation, Orientation):
            raise TypeError(f"orientation must be an Orientation, got "
                            f"{type(orientation).__name__}")
        self._names = dict(SketchSession(joint_names=joint_names).joint_names)
        self._saved_extras = (self._orientation, tuple(self._names.items()))
        self._params = params if params is not None else Params()
        if not isinstance(self._params, Params):
            raise TypeError(f"params must be a Params, got {type(self._params).__name__}")
        self._deformation = _check_deformation(deformation)
        self.events = EmitterGroup(self, EVENTS)
        self._depth = 0                        # nesting of edits (see _changes)
        self._ids = itertools.count()
        self._bones: dict[int, list] = {}      # stroke id -> its sketched bones (stroke index 0)
        self._mirror = bool(mirror)            # the user draws one side (issue 16)
        self._mirror_bones: dict = {}          # (stroke id, mirror plane) -> its image's bones
        self._plans: dict = {}                 # rig key -> MirrorPlan
        self._analyses: dict = {}              # rig key -> SketchAnalysis
        self._deformer = None                  # (rig, DeformParams, its deformer)
        self._posed = None                     # (pose key, posed vertices)
        self._joints = None                    # ((rig, pose), posed joint positions)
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
        self._saved_mirror = self._mirror
        self._drag = None
        if rig is not None:
            self._check_rig(rig)
            self._rig = rig
            self._apply_names(rig)

    # ------------------------------------------------------------------ events
    @contextmanager
    def _changes(self):
        """One edit: afterwards, emit each event whose part of the state it changed.

        Edits nest (an edit calling another emits once, at the end of the
        outer one).  The state is compared before and after, so an edit that
        changes nothing emits nothing, and no edit can forget an event.
        """
        self._depth += 1
        before = self._tokens() if self._depth == 1 else None
        try:
            yield
        finally:
            self._depth -= 1
            if before is not None:
                after = self._tokens()
                error = None
                for name in EVENTS:
                    if not _same(before[name], after[name]):
                        try:
                            self.events[name]()
                        except Exception as exc:  # noqa: BLE001 (raised again below)
                            error = error or exc
                if error is not None:
                    raise error

    def _tokens(self) -> dict:
        """What each event is about, as values compared by :func:`_same`."""
        rig, pose = self._rig, self._shown_pose()
        return {
            "params_changed": (self._params,),
            "strokes_changed": self.rig_key(),
            "history_changed": (self._state, self.redo_label, self.modified),
            "rig_changed": (rig, self.rig_is_current,
                            None if rig is None else rig.skeleton.names),
            "deformation_changed": (self._deformation,),
            # the end of a drag changes the posed mesh too (the guard checks it then)
            "pose_changed": (rig, pose, self._deformation, self._params.deform,
                             self._unguarded(), self._settled())
                        if pose is not None and not pose.is_identity else (rig, None),
        }

    # ------------------------------------------------------------------ state
    @property
    def work_mesh(self) -> Mesh:
        """The mesh the method runs on: :attr:`mesh`, or its proxy when it is big
        (:func:`skeletor_core.proxy.work_mesh`, simplified once, on first use).

        Strokes are projected on it, so the analysis is the one
        :func:`skeletor_core.pipeline.rig` builds the rig from.
        """
        from .proxy import work_mesh

        return work_mesh(self.mesh, self._params)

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
        """True when the strokes (or mirror mode, the orientation, the joint names) differ
        from the last opened or saved ones."""
        return (not _same_strokes(self._state.strokes, self._saved)
                or self._mirror != self._saved_mirror
                or (self._orientation, tuple(self._names.items())) != self._saved_extras)

    @_edit
    def mark_saved(self) -> None:
        """Record the current strokes as saved (after writing the session file)."""
        self._saved = self._state.strokes
        self._saved_mirror = self._mirror
        self._saved_extras = (self._orientation, tuple(self._names.items()))

    # --------------------------------------------------------------- the character
    @property
    def orientation(self) -> Orientation:
        """Which ways the character's up and front point in the mesh's coordinates."""
        return self._orientation

    @_edit
    def set_orientation(self, orientation: Orientation) -> None:
        """Declare the character's up and front (a setting of the session, saved in its
        file): left and right, the biped's hips and the export follow; the rig goes out of
        date."""
        if not isinstance(orientation, Orientation):
            raise TypeError(f"orientation must be an Orientation, got "
                            f"{type(orientation).__name__}")
        if orientation != self._orientation:
            self._orientation = orientation
            self._sync_rig()

    @property
    def joint_names(self) -> dict:
        """The user's renames: automatic name -> the name given."""
        return dict(self._names)

    @_edit
    def rename_joint(self, joint: int, name: str) -> None:
        """Give joint ``joint`` of the current rig a name of the user's (not an undo step).

        The rename is kept by the joint's automatic name, so it survives a
        rebuild of the same strokes; a name already taken is refused.  A name
        the user gave a joint that the current strokes no longer make moves to
        this one (kept on both, undo would bring back two joints of one name).

        Raises
        ------
        ValueError
            ``name`` is empty or another joint's name.
        """
        rig = self._require_rig()
        sk = rig.skeleton
        j = _check_index(joint, sk.n_joints, "joint")
        name = str(name).strip()
        if not name:
            raise ValueError("a joint name cannot be empty")
        if name != sk.names[j] and name in sk.names:
            raise ValueError(f"the name {name!r} is taken by another joint")
        auto = getattr(rig, "auto_names", None) or sk.names
        for lapsed in [k for k, v in self._names.items() if v == name and k != auto[j]]:
            del self._names[lapsed]
        if name == auto[j]:
            self._names.pop(auto[j], None)
        else:
            self._names[auto[j]] = name
        self._apply_names(rig)

    def _apply_names(self, rig) -> None:
        """Show the user's renames on ``rig`` (its automatic names are kept beside them)."""
        if rig is None:
            return
        from dataclasses import replace as copy_with

        from .skeleton.names import apply_renames

        sk = rig.skeleton
        auto = getattr(rig, "auto_names", None)
        if auto is None:
            auto = sk.names
            try:
                rig.auto_names = auto
            except AttributeError:
                return
        names = apply_renames(tuple(auto), self._names)
        if names != sk.names:
            rig.skeleton = copy_with(sk, names=names)

    # --------------------------------------------------------------- mirror
    @property
    def mirror(self) -> bool:
        """Whether every stroke also applies mirrored across the mesh's symmetry plane."""
        return self._mirror

    @_edit
    def set_mirror(self, on: bool) -> None:
        """Draw one side (``on``) or strokes as drawn: a setting of the whole session (the
        file's ``"mirror"``), not an undo step; it changes the bones and the rig."""
        if not isinstance(on, (bool, np.bool_)):
            raise TypeError(f"mirror must be True or False, got {type(on).__name__}")
        if bool(on) != self._mirror:
            self._mirror = bool(on)
            self._sync_rig()

    @property
    def mirror_plane(self):
        """The mesh's mirror plane (:class:`~skeletor_core.symmetry.SymmetryPlane`), or
        ``None`` when it has none; found once per mesh and parameters."""
        from .symmetry import find_symmetry_plane

        return find_symmetry_plane(self.work_mesh, self._params)

    @property
    def mirror_plan(self):
        """The :class:`~skeletor_core.mirror.MirrorPlan` of the strokes in mirror mode (the
        drawn strokes and their mirror images), or ``None`` when mirror mode is off."""
        if not self._mirror:
            return None
        key = self.rig_key()
        plan = self._plans.get(key)
        if plan is None:
            from .mirror import plan_mirror

            bones = [self.stroke_bones(i) for i in range(self.n_strokes)]
            plan = plan_mirror(self.work_mesh, self.strokes, self._params, bones=bones)
            if len(self._plans) > 64:
                self._plans.clear()
            self._plans[key] = plan
        return plan

    def mirror_strokes(self) -> list:
        """list of (int, Stroke): the mirror image of each doubled stroke, with the index
        of the stroke it mirrors (empty when mirror mode is off or there is no plane)."""
        plan = self.mirror_plan
        if plan is None:
            return []
        return [(m, s) for m, s in zip(plan.mirror_of, plan.strokes) if m >= 0]

    def _mirror_image_bones(self, plan, k: int) -> list:
        """The sketched bones of ``plan.strokes[k]`` (a mirror image), kept per stroke."""
        sid = self._state.strokes[plan.mirror_of[k]][0]
        key = (sid, plan.plane.normal.tobytes(), plan.plane.offset)
        bones = self._mirror_bones.get(key)
        if bones is None:
            from .sketch import project_stroke

            bones = list(project_stroke(self.work_mesh, plan.strokes[k], self._params,
                                        stroke_index=0))
            self._mirror_bones[key] = bones
        return self._indexed(bones, k)

    # --------------------------------------------------------------- strokes
    @staticmethod
    def _check_stroke(stroke, name: str = "stroke") -> Stroke:
        if not isinstance(stroke, Stroke):
            raise TypeError(f"{name} must be a skeletor_core.types.Stroke, got "
                            f"{type(stroke).__name__}")
        return stroke

    @_edit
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
            undo removes it like any other), and for a joint edit (a stroke of
            kind ``joint``, ``move`` or ``remove``), which changes the rig, not
            the bones: :meth:`edit_base` then gives what it applies to.
        """
        self._check_stroke(stroke)
        sid = next(self._ids)
        bones = self._project(sid, stroke)
        strokes = self._state.strokes + ((sid, stroke),)
        label = _EDIT_LABELS.get(stroke.kind) or f"Add stroke {len(strokes)}"
        self._push(strokes, label)
        self.analysis  # noqa: B018 (cluster now: strokes_changed comes with the bones ready)
        return self._indexed(bones, len(strokes) - 1)

    @_edit
    def delete_stroke(self, index: int) -> None:
        """Remove the stroke at ``index`` (0-based) and record an undo step."""
        strokes = self._state.strokes
        index = _check_index(index, len(strokes), "index")
        self._push(strokes[:index] + strokes[index + 1:], f"Delete stroke {index + 1}")

    @_edit
    def clear_strokes(self) -> None:
        """Remove every stroke (one undo step)."""
        if self._state.strokes:
            self._push((), "Clear strokes")

    @_edit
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

    @_edit
    def undo(self) -> bool:
        """Go back one edit; False when there is nothing to undo."""
        if not self.can_undo:
            return False
        self._drag = None
        self._index -= 1
        self._sync_rig()
        return True

    @_edit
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

            bones = list(project_stroke(self.work_mesh, stroke, self._params, stroke_index=0))
            self._bones[sid] = bones
        return bones

    @staticmethod
    def _indexed(bones, index: int) -> list:
        return [b if b.stroke == index else replace(b, stroke=index) for b in bones]

    def _forget_unused_bones(self) -> None:
        alive = {sid for entry in self._history for sid, _ in entry.strokes}
        for sid in [s for s in self._bones if s not in alive]:
            del self._bones[sid]
        for key in [k for k in self._mirror_bones if k[0] not in alive]:
            del self._mirror_bones[key]

    def stroke_bones(self, index: int) -> list:
        """list of SketchedBone: the sketched bones of the stroke at ``index``."""
        strokes = self._state.strokes
        index = _check_index(index, len(strokes), "index")
        sid, stroke = strokes[index]
        return self._indexed(self._project(sid, stroke), index)

    @property
    def hit(self) -> tuple:
        """tuple of bool: whether each stroke gave a sketched bone (hit the mesh)."""
        return tuple(bool(self._project(sid, s)) for sid, s in self._state.strokes)

    @property
    def analysis(self):
        """SketchAnalysis: the sketch stage's result for the strokes (thesis ch. 4).

        The same as :func:`skeletor_core.sketch.analyse_sketch` of
        :attr:`strokes`, made from the projections kept per stroke, so only
        the clustering runs again after an edit; hand it to
        :func:`skeletor_core.pipeline.rig` so the build does not redo it.  In
        mirror mode it is of the strokes and then their mirror images
        (:attr:`mirror_plan`): sketched bones of stroke ``n_strokes + k`` and
        above belong to a mirror image.
        """
        key = self.rig_key()
        analysis = self._analyses.get(key)
        if analysis is None:
            from .sketch import SketchAnalysis, cluster_bones

            sketched, hit = [], []
            for i in range(self.n_strokes):
                bones = self.stroke_bones(i)
                hit.append(bool(bones))
                sketched.extend(bones)
            plan = self.mirror_plan
            if plan is not None:
                for k in range(self.n_strokes, len(plan.strokes)):
                    bones = self._mirror_image_bones(plan, k)
                    hit.append(bool(bones))
                    sketched.extend(bones)
            reference = cluster_bones(self.work_mesh, sketched, self._params) if sketched else []
            analysis = SketchAnalysis(sketched_bones=tuple(sketched),
                                      reference_bones=tuple(reference), hit=tuple(hit))
            if len(self._analyses) > 64:
                self._analyses.clear()
            self._analyses[key] = analysis
        return analysis

    @property
    def sketched_bones(self) -> list:
        """list of SketchedBone: every stroke's bones, in stroke order (thesis 4.2-4.3)."""
        return list(self.analysis.sketched_bones)

    @property
    def reference_bones(self) -> list:
        """list of ReferenceBone: the sketched bones clustered and merged (thesis 4.4)."""
        return list(self.analysis.reference_bones)

    def cluster_of(self) -> dict:
        """dict ``(stroke, piece) -> reference bone index`` for every merged sketched bone."""
        out = {}
        for r, ref in enumerate(self.reference_bones):
            for member in ref.members:
                out[tuple(member)] = r
        return out

    # --------------------------------------------------------------- params
    @_edit
    def set_params(self, params: Params) -> None:
        """Use other parameters: strokes are re-projected and the rig goes out of date."""
        if not isinstance(params, Params):
            raise TypeError(f"params must be a Params, got {type(params).__name__}")
        if params == self._params:
            return
        old, self._params = self._params, params
        if any(getattr(old, g) != getattr(params, g) for g in _PROJECTION_GROUPS):
            self._bones.clear()
            self._mirror_bones.clear()
        self._sync_rig()

    # --------------------------------------------------------------- rig
    def rig_key(self) -> tuple:
        """A hashable key of what a rig is built from: the strokes and the parameters.

        Posing parameters (``params.deform``) are left out: they do not change the rig.
        """
        return (self.stroke_ids, replace(self._params, deform=DeformParams()), self._mirror,
                self._orientation)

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
        return SketchSession(strokes=self.strokes, mesh=rel, mirror=self._mirror,
                             orientation=self._orientation,
                             joint_names=tuple(self._names.items()))

    def edit_base(self):
        """A rig built from the current bone strokes, parameters and mirror mode, or None.

        The strokes may differ from it in their joint edits only (taps, moves,
        removals): :func:`skeletor_core.pipeline.rig` with ``base=`` this rig
        then makes the current rig at the cost of the edits and the skinning,
        with no new segmentation (:func:`skeletor_core.pipeline.same_bones`).
        """
        if not self._state.strokes:
            return None
        from .pipeline import same_bones

        sketch = self.sketch_session()
        for result in reversed(self._rigs.values()):
            if same_bones(result, sketch, self._params):
                return result
        return None

    def _check_rig(self, rig) -> None:
        for name in ("skeleton", "weights"):
            if getattr(rig, name, None) is None:
                raise ValueError(f"rig.{name} is missing: only a complete rig can be posed")
        if rig.weights.joints.shape[0] != self.mesh.n_vertices:
            raise ValueError(
                f"rig.weights has {rig.weights.joints.shape[0]} rows but the mesh has "
                f"{self.mesh.n_vertices} vertices")

    @_edit
    def set_rig(self, result, key, deformer=None, deform_params: DeformParams | None = None
                ) -> bool:
        """Hand back a rig built for ``key`` (from :meth:`rig_key`).

        Parameters
        ----------
        result : RigResult
        key : tuple
            The :meth:`rig_key` the build started from.
        deformer : LaplacianDeformer, optional
            The posing solver of ``result``, made along with it (the app makes
            it in its build thread, so that the first drag does not wait).
        deform_params : DeformParams
            The ``params.deform`` ``deformer`` was made with (needed with it):
            it is used only while the session's are the same.

        Returns
        -------
        bool
            True when the rig is for the current strokes and parameters, and is
            now the session's rig; a rig for an older key is kept for undo only.
        """
        if getattr(result, "skeleton", None) is None:
            raise ValueError("result must be a complete RigResult (run the pipeline to the end)")
        if deformer is not None and not isinstance(deform_params, DeformParams):
            raise TypeError("deform_params must be the DeformParams the deformer was made "
                            f"with, got {type(deform_params).__name__}")
        self._rigs[key] = result
        self._rigs.move_to_end(key)
        while len(self._rigs) > RIG_CACHE_SIZE:
            self._rigs.popitem(last=False)
        if key == self.rig_key():
            self._sync_rig()
            if deformer is not None and deform_params == self._params.deform:
                self._deformer = (result, deform_params, deformer)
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
            self._apply_names(rig)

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

    def _shown_pose(self) -> Pose | None:
        """The pose object shown (None: rest), compared by identity in :meth:`_tokens`."""
        if self._rig is None:
            return None
        if self._drag is not None:
            return self._drag["pose"]
        state = self._state
        return state.pose if state.pose is not None and state.pose_rig is self._rig else None

    @property
    def pose(self) -> Pose | None:
        """The pose of :attr:`rig` (identity rotations for the rest pose), or None."""
        if self._rig is None:
            return None
        pose = self._shown_pose()
        return pose if pose is not None else Pose.identity(self._rig.skeleton.n_joints)

    @property
    def is_posed(self) -> bool:
        pose = self.pose
        return pose is not None and not pose.is_identity

    @property
    def deformation(self) -> str:
        """How the pose moves the mesh, one of :data:`DEFORMATIONS`."""
        return self._deformation

    @_edit
    def set_deformation(self, method: str) -> None:
        """Pose the mesh with another deformation (a setting: no undo step)."""
        self._deformation = _check_deformation(method)

    def deformer(self):
        """The :class:`~skeletor_core.deform.LaplacianDeformer` of :attr:`rig`.

        Made on first use and kept while the rig and ``params.deform`` stay
        the same: it holds the factorisation of the bone being dragged.
        """
        rig = self._require_rig()
        cached = self._deformer
        if cached is None or cached[0] is not rig or cached[1] != self._params.deform:
            from .deform.proxy import make_deformer

            cached = (rig, self._params.deform, make_deformer(self.mesh, rig, self._params))
            self._deformer = cached
        return cached[2]

    def _unguarded(self) -> bool:
        """Whether the posed mesh is the correction as solved, not yet checked by its guard.

        The guard's pair count (``params.deform.guard``) costs two
        self-intersection counts of the region, too much for every frame of a
        drag at 20k vertices: a moving frame is the fast solve
        (``drag_frame``), the whole guard checks the pose when the drag pauses
        or ends, so what stays on screen has passed it.
        """
        return (self._drag is not None and self._deformation == "laplacian"
                and bool(self._params.deform.guard))

    def _settled(self) -> bool:
        """Whether the drag has paused at its pose (:meth:`settle_drag`)."""
        return self._drag is not None and bool(self._drag.get("settled"))

    def posed_vertices(self) -> np.ndarray | None:
        """(V, 3) float64, read-only: the mesh under the pose, or None in the rest pose.

        Deformed with :attr:`deformation` once per pose (kept until the pose,
        the rig, the deformation or ``params.deform`` changes, or a drag ends:
        while the mouse drags, the Laplacian correction is shown as the
        deformer's ``drag_frame``, without the contact step and the guard's
        pair count; once the drag pauses (:meth:`settle_drag`) as the guarded
        :meth:`deform` shows it, which the drag's end keeps: a still drag
        shows what its release will, and the release does not jump).
        """
        rig, pose = self._rig, self._shown_pose()
        if rig is None or pose is None or pose.is_identity:
            return None
        moving = self._unguarded() and not self._settled()
        # a paused drag's key is its release's: the end of the drag shows the same array
        key = (rig, pose, self._deformation, self._params.deform, moving)
        if self._posed is not None and _same(self._posed[0], key):
            return self._posed[1]
        if self._deformation == "laplacian":
            # a moving drag's frame: the fast solve (drag_frame); paused or released: the
            # guarded deform, with the contact step
            deformer = self.deformer()
            vertices = deformer.drag_frame(pose) if moving else deformer.deform(pose)
        else:
            # the joint transforms once, for the mesh and the joints shown
            from .deform import dual_quaternion_skinning, joint_transforms, posed_joints

            transforms = joint_transforms(rig.skeleton, pose)
            self._joints = ((rig, pose), posed_joints(rig.skeleton, transforms=transforms))
            if self._deformation == "dqs":
                vertices = dual_quaternion_skinning(self.mesh.vertices, rig.skeleton,
                                                    rig.weights, transforms=transforms)
            else:
                vertices = self.deformer().lbs(transforms=transforms)
        vertices.flags.writeable = False
        self._posed = (key, vertices)
        return vertices

    def posed_joints(self) -> np.ndarray | None:
        """(J, 3) float64: joint positions under the current pose, or None without a rig."""
        rig, pose = self._rig, self._shown_pose()
        if rig is None:
            return None
        if pose is None or pose.is_identity:
            return rig.skeleton.positions
        if self._joints is not None and _same(self._joints[0], (rig, pose)):
            return self._joints[1]
        from .deform import posed_joints

        joints = posed_joints(rig.skeleton, pose)
        joints.flags.writeable = False
        self._joints = ((rig, pose), joints)
        return joints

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

    @_edit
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
        if self._deformation == "laplacian":
            self.deformer().select(joint, start)  # factor once, solve per frame
        # "pose" is the pose shown, the one before the drag until the first move
        self._drag = {"joint": joint, "start": start, "pose": self._shown_pose(),
                      "target": None}

    @property
    def dragging(self) -> int | None:
        """The joint being dragged, or None."""
        return None if self._drag is None else self._drag["joint"]

    @_edit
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
        self._drag["settled"] = False
        return pose

    @_edit
    def settle_drag(self) -> bool:
        """The drag has paused: show its pose as the drag's end will.

        While the mouse moves, a drag with the Laplacian correction shows each
        frame as the deformer's ``drag_frame`` (fast enough for every frame:
        no contact step, no pair count); a pause shows the same pose as the
        guarded ``deform(pose)``, with the contact step that pushes the
        crossing skin of a bend apart, until the next move, and the drag's
        end keeps it.  False when there is nothing to change: no drag
        with the correction and its guard, no move yet, or already settled.
        """
        if not self._unguarded() or self._drag["target"] is None or self._settled():
            return False
        self._drag["settled"] = True
        return True

    @_edit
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

    @_edit
    def cancel_drag(self) -> None:
        """Abandon the drag in progress, back to the pose before it."""
        self._drag = None

    @_edit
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

    @_edit
    def reset_pose(self) -> bool:
        """Back to the rest pose (one undo step); False when already at rest."""
        if self._rig is None or not self.is_posed:
            return False
        self._push(self._state.strokes, "Reset pose", pose=None, pose_rig=None)
        return True


#: Values compared by equality in :func:`_same`; anything else by identity.
_VALUES = (str, int, float, bool, type(None), Params, DeformParams)


def _same(a: tuple, b: tuple) -> bool:
    """Whether two tuples hold the same things: the same objects, or equal plain values."""
    return len(a) == len(b) and all(
        x is y or (type(x) is type(y) and ((isinstance(x, _VALUES) and x == y)
                                           or (isinstance(x, tuple) and _same(x, y))))
        for x, y in zip(a, b))


def _check_deformation(method) -> str:
    if not isinstance(method, str) or method not in DEFORMATIONS:
        raise ValueError(f"deformation must be one of {DEFORMATIONS}, got {method!r}")
    return method


def _same_strokes(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(x[0] == y[0] for x, y in zip(a, b))


def _check_index(index, n: int, name: str) -> int:
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(index).__name__}")
    index = int(index)
    if not 0 <= index < n:
        raise IndexError(f"{name} must be in 0..{n - 1}, got {index}")
    return index
