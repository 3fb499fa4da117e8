"""The whole method as one call: strokes to a skinned, named skeleton.

Each stage is a free function of its own subpackage; this module only runs
them in order and times them.  The app's worker thread and the command-line
rigger both go through :func:`rig`, so the app and ``skeletor-rig`` build the
same rig from the same session.  As a library::

    import skeletor_core
    result = skeletor_core.rig("model.glb", "strokes.sketch.json")
    result.export("rigged.glb")                   # the model, its look, the rig
    result.export("posed.glb", pose=[("leftLowerArm", (0.5, 1.2, 0.3))])
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import RigError, SessionRigError
from .params import Params, check_params
from .types import Mesh, Orientation, Pose, Segmentation, SketchSession, Skeleton, SkinWeights

#: The stages in order; ``rig(..., until=...)`` stops after the named one.
STAGES = ("sketch", "segmentation", "skeleton", "skinning")


@dataclass
class RigResult:
    """Everything the pipeline decided.

    Attributes
    ----------
    mesh : Mesh
    session : SketchSession
    analysis : skeletor_core.sketch.SketchAnalysis or None
        Sketched bones, reference bones and which strokes hit the mesh.
    segmentation : Segmentation or None
    skeleton : Skeleton or None
        After the session's joint edits, when it has any.
    built : Skeleton or None
        The skeleton of the bone strokes, before the joint edits and the
        animator's naming (what a joint edit starts from: ``rig(base=...)``).
    params : Params or None
        The parameters it was built with.
    edits : tuple of skeletor_core.skeleton.EditOutcome
        What each joint edit of the session did, in session order.
    weights : SkinWeights or None
    metrics : dict
        ``smoothness_error`` (E_smo, mean over bones) and
        ``skin_mapping_error`` (E_ori, mean over joints) once computed.
    timings_s : dict
        Wall-clock seconds of each stage.
    mirror : skeletor_core.mirror.MirrorMode or None
        For a session drawn on one side (``"mirror": true``): the plane, the
        mirrored strokes, each part's and joint's mirror image.
    proxy : skeletor_core.proxy.ProxyRig or None
        For a mesh of more than ``params.proxy.max_faces`` faces: the
        simplified copy the method ran on, with its parts and weights
        (:mod:`skeletor_core.proxy`).  ``mesh``, ``segmentation`` and
        ``weights`` are always those of the full mesh; ``analysis``,
        ``metrics`` and the edits' work are the proxy's.
    """

    mesh: Mesh
    session: SketchSession
    analysis: object = None
    segmentation: Segmentation | None = None
    skeleton: Skeleton | None = None
    built: Skeleton | None = None
    params: Params | None = None
    edits: tuple = ()
    weights: SkinWeights | None = None
    metrics: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    mirror: object = None
    source: object = None
    orientation: Orientation = field(default_factory=Orientation)
    biped: object = None
    auto_names: tuple | None = None
    proxy: object = None

    def pose(self, drags) -> Pose:
        """The pose of drags ``[(joint index or name, target), ...]`` (``spec/pose-format.md``)."""
        from .deform import pose_from_drags

        return pose_from_drags(self._require("skeleton"), drags)

    def deform(self, pose, method: str = "laplacian", params: Params | None = None):
        """(V, 3): the mesh posed by ``pose`` (a Pose or drags) with ``method``."""
        from .deform.proxy import deform_rig

        pose = pose if isinstance(pose, Pose) else self.pose(pose)
        self._require("skeleton"), self._require("weights")
        return deform_rig(self.mesh, self, pose, method=method, params=params)

    def export(self, path, pose=None, animate: bool = False, deform: str = "laplacian",
               keep_nodes: bool = False, part_colours: bool = False, params: Params | None = None):
        """Write the rigged model as ``.glb`` or ``.gltf``; see :func:`io.gltf_export.export_rig`.

        ``pose`` (a Pose or drags) is baked in as ``deform`` gives it, or with
        ``animate`` written as an animation from rest.
        """
        from .io.gltf_export import export_rig

        pose = None if pose is None else (pose if isinstance(pose, Pose) else self.pose(pose))
        posed = None if pose is None or animate else self.deform(pose, deform, params)
        return export_rig(path, self.source if self.source is not None else self.mesh,
                          self._require("skeleton"), self._require("weights"),
                          orientation=self.orientation, segmentation=self.segmentation,
                          pose=pose, animate=animate, posed_vertices=posed,
                          keep_nodes=keep_nodes, part_colours=part_colours)

    def report(self) -> dict:
        """The rig report (``skeletor-report/1``) as a dict."""
        from .io.report import build_report

        return build_report(self, notes=getattr(self.source, "notes", ()))

    def _require(self, name: str):
        value = getattr(self, name)
        if value is None:
            raise RigError(f"the rig has no {name}: run the pipeline through that stage")
        return value



def _no_bone_message(strokes) -> str:
    """Why a session gives no reference bone, in the user's words."""
    if not strokes:
        return "the sketch has no strokes: draw at least one stroke along a limb"
    if all(len(s.points) < 2 for s in strokes):
        return ("every stroke of the sketch is a single point (a click, not a stroke): draw "
                "strokes along the limbs")
    return ("no stroke hit the mesh, so there is no bone to build a rig from (were the "
            "strokes drawn on another model, or at another scale?)")


def _no_skeleton_message(mesh, reference_bones) -> str:
    """Why the parts gave no joint, and what the user can do, in words."""
    longest = max(float(np.linalg.norm(np.diff(b.points, axis=0), axis=1).sum())
                  for b in reference_bones)
    return (f"no bone could be built from the {len(reference_bones)} drawn bone(s): the "
            f"longest is {longest / mesh.scale:.0%} of the model's size, too short for the "
            "part it seeds; draw a stroke along each limb, from one end of it to the other")


def rig(mesh, session, params: Params | None = None, until: str = "skinning",
        progress=None, analysis=None, orientation: Orientation | None = None,
        plane=None, base: RigResult | None = None) -> RigResult:
    """Run the pipeline on a mesh and a sketch session.

    Parameters
    ----------
    mesh : Mesh, LoadedMesh or path
        A path is loaded (:func:`skeletor_core.io.load_mesh_detailed`); a
        LoadedMesh keeps the file's look for :meth:`RigResult.export`.
    session : SketchSession or path
    params : Params, optional
        Thesis defaults when omitted.
    until : str
        Last stage to run, one of :data:`STAGES`.
    progress : callable, optional
        Called as ``progress(stage_name, fraction_done)`` before each stage.
    analysis : skeletor_core.sketch.SketchAnalysis, optional
        The sketch stage's result for ``session.strokes`` under ``params``,
        when the caller has it already (the app's
        :attr:`~skeletor_core.session.Session.analysis`, computed stroke by
        stroke as they were drawn): the stage is then not run again.  In mirror
        mode it may also be of the drawn strokes and then their mirror images
        (:attr:`skeletor_core.mirror.MirrorPlan.strokes`).  It must be of the
        mesh the method runs on, :func:`skeletor_core.proxy.work_mesh` (the
        proxy of a big mesh).
    orientation : Orientation, optional
        The character's up and front, for joint names and the export; the
        session's, else glTF's (+Y up, front +Z).
    plane : SymmetryPlane, optional
        The mesh's left-right symmetry plane, which pairs ``.L`` / ``.R`` names;
        found from the mesh when omitted (:func:`skeletor_core.symmetry.find_symmetry_plane`).
    base : RigResult, optional
        A rig built from the same bone strokes, parameters and mirror mode
        (the joint edits may differ, :func:`same_bones`): its sketch analysis,
        segmentation and skeleton of the bone strokes (:attr:`RigResult.built`)
        are reused, so only the edits, the skinning and the naming run: a
        joint edit costs far less than a build.

    Raises
    ------
    RigError
        A stage cannot go on, e.g. no stroke hit the mesh.
    SessionRigError
        The session's ``joint_names`` would give two joints of this rig one name
        (a :class:`RigError` and a :class:`~skeletor_core.errors.SketchFormatError`).
    """
    if until not in STAGES:
        raise ValueError(f"until must be one of {STAGES}, got {until!r}")
    import os

    source = None
    if isinstance(mesh, (str, os.PathLike)):
        from .io import load_mesh_detailed

        mesh = load_mesh_detailed(mesh)
    if not isinstance(mesh, Mesh) and isinstance(getattr(mesh, "mesh", None), Mesh):
        source, mesh = mesh, mesh.mesh
    if isinstance(session, (str, os.PathLike)):
        from .io import read_sketch

        session = read_sketch(session)
    from .sketch import SketchAnalysis, analyse_sketch

    if analysis is not None:
        if not isinstance(analysis, SketchAnalysis):
            raise TypeError(f"analysis must be a SketchAnalysis, got {type(analysis).__name__}")
        if len(analysis.hit) != len(session.strokes) and not (
                session.mirror and len(analysis.hit) > len(session.strokes)):
            raise ValueError(f"analysis is of {len(analysis.hit)} strokes but the session "
                             f"has {len(session.strokes)}")
    params = params or Params()
    check_params(params)  # every range once, before any stage runs
    orientation = orientation or session.orientation or Orientation()
    result = RigResult(mesh=mesh, session=session, source=source, orientation=orientation,
                       params=params)
    last = STAGES.index(until)
    full = mesh
    if progress is not None and mesh.n_faces > params.proxy.max_faces:
        progress("proxy", 0.0)
    t0 = time.perf_counter()
    from .proxy import proxy_of

    proxy = proxy_of(full, params)
    if proxy is not None:
        # a big mesh: the method runs on its simplified copy (skeletor_core.proxy)
        result.timings_s["proxy"] = time.perf_counter() - t0
        mesh = proxy.mesh

    def step(i: int, name: str, fn):
        if progress is not None:
            progress(name, i / (last + 1))
        t0 = time.perf_counter()
        out = fn()
        result.timings_s[name] = time.perf_counter() - t0
        return out

    if base is not None:
        if not same_bones(base, session, params):
            raise ValueError("base must be a rig of the same bone strokes, parameters and "
                             "mirror mode")
        if last < 2:
            raise ValueError("a rig from a base runs at least to the skeleton stage")
        # the stages of the bone strokes are the base's: the edits start from its skeleton
        result.analysis, result.segmentation = base.analysis, base.segmentation
        if base.proxy is not None:
            result.segmentation = base.proxy.segmentation  # the stages run on the proxy
        result.built = base.built
        if base.mirror is not None:
            # a base's own mirror state stays with the base: the new edits get their mirror
            # images and the joints are paired anew
            result.mirror, result.analysis = base.mirror.for_session(session.strokes,
                                                                     base.analysis)
        result.skeleton = result.built
    else:
        strokes = session.strokes
        if session.mirror:
            from .mirror import MirrorMode

            # the drawn strokes and their mirror images (skeletor_core.mirror); each stage's
            # result below goes through it to be made symmetric.  A given analysis lends its
            # sketched bones of the drawn strokes; it is used whole when it is of the drawn
            # and mirrored strokes (the app's), else the sketch stage runs on them all
            mode = result.mirror = step(0, "mirror", lambda: MirrorMode(
                mesh, strokes, params, analysis=analysis))
            strokes = mode.strokes
            if analysis is not None and len(analysis.hit) != len(strokes):
                analysis = None
        result.analysis = step(0, "sketch", lambda: analysis if analysis is not None
                               else analyse_sketch(mesh, strokes, params))
        if result.mirror is not None:
            result.mirror.set_reference_bones(result.analysis.reference_bones)
        if last >= 1:
            if not result.analysis.reference_bones:
                raise RigError(_no_bone_message(session.strokes))
            from .segmentation import segment

            result.segmentation = step(1, "segmentation", lambda: _mirrored(
                result, "segmentation", segment(mesh, result.analysis.reference_bones, params)))
        if last >= 2:
            from .skeleton import extract_skeleton

            result.skeleton = result.built = step(2, "skeleton", lambda: _mirrored(
                result, "skeleton", extract_skeleton(mesh, result.segmentation,
                                                     result.analysis.reference_bones, params,
                                                     strokes=strokes)))
            if result.built.n_joints == 0:
                raise RigError(_no_skeleton_message(mesh, result.analysis.reference_bones))
    if last >= 2 and session.edits:
        from .skeleton import apply_edits

        # the joint edits, in session order, on the skeleton of the bone strokes (in mirror
        # mode each with its mirror image, the rig kept symmetric)
        edit = apply_edits if result.mirror is None else result.mirror.edits
        result.skeleton, result.edits = step(2, "edits", lambda: edit(
            mesh, result.built, session.edits, params))
    if last == 2:
        result.skeleton, _, result.biped = _animator(result, mesh, None, plane, params)
    if last >= 3:
        from .skeleton.metrics import skin_mapping_error, smoothness_error
        from .skinning import skin

        result.weights = step(3, "skinning", lambda: _mirrored(result, "weights", skin(
            mesh, result.segmentation, result.skeleton, params)))
        result.skeleton, result.weights, result.biped = _animator(result, mesh, result.weights,
                                                                  plane, params)
        # nothing far behind a joint turns with it (the animator's joints, their reach)
        from .skinning.confine import confine_to_joints

        result.weights = _mirrored(result, "weights", confine_to_joints(
            mesh, result.skeleton, result.weights, params))
        result.metrics["smoothness_error"] = float(smoothness_error(result.skeleton)[1])
        result.metrics["skin_mapping_error"] = float(
            skin_mapping_error(mesh, result.skeleton, result.weights)[1])
    if proxy is not None:
        _deliver(result, proxy, full, params)
    if progress is not None:
        progress("done", 1.0)
    return result


def _deliver(result: RigResult, proxy, full: Mesh, params: Params) -> None:
    """The rig of the proxy carried to the full mesh: parts per face, weights per vertex."""
    from .proxy import ProxyRig, carry_segmentation, carry_weights

    t0 = time.perf_counter()
    result.proxy = ProxyRig(proxy, result.segmentation, result.weights)
    if result.segmentation is not None:
        result.segmentation = carry_segmentation(proxy, result.segmentation, full)
    if result.weights is not None:
        result.weights = carry_weights(proxy, result.weights, params.skinning.max_influences)
    result.mesh = full
    result.timings_s["carry"] = time.perf_counter() - t0


def same_bones(result: RigResult, session: SketchSession, params: Params | None = None) -> bool:
    """Whether ``result`` was built from ``session``'s bone strokes (the same objects, in
    order), its mirror mode and ``params``: then ``rig(..., base=result)`` redoes only
    the joint edits, the skinning and the naming."""
    if result is None or result.built is None or result.segmentation is None:
        return False
    params = params or Params()
    built_from = result.session
    if bool(built_from.mirror) != bool(session.mirror) or result.params != params:
        return False
    mine = [s for s in built_from.strokes if not s.is_edit]
    theirs = [s for s in session.strokes if not s.is_edit]
    return len(mine) == len(theirs) and all(a is b for a, b in zip(mine, theirs))


def _mirrored(result: RigResult, stage: str, value):
    """A stage's result, made symmetric in mirror mode (``MirrorMode.<stage>``)."""
    return value if result.mirror is None else getattr(result.mirror, stage)(value)


def _rename_clash(names: tuple, renames: dict) -> str:
    """Which joints the renames would give one name, in words ("" if none)."""
    final = {}
    for n in names:
        final.setdefault(str(renames.get(n, n)).strip(), []).append(n)
    said = []
    for new, olds in final.items():
        if len(olds) > 1:
            both = "both" if len(olds) == 2 else "all"
            said.append(f"joints {', '.join(map(repr, olds[:-1]))} and {olds[-1]!r} would "
                        f"{both} be named {new!r}")
    return "; ".join(said[:3]) + ("; a joint's name must be unique" if said else "")


def _animator(result: RigResult, mesh: Mesh, weights, plane, params: Params):
    """One tree rooted at a biped's hips, a joint at every part entry, names (and renames)."""
    from .skeleton.names import animator_skeleton

    renames = dict(result.session.joint_names)
    if plane is None:
        from .symmetry import find_symmetry_plane

        plane = find_symmetry_plane(mesh, params)
    skeleton, weights, biped, index_of = animator_skeleton(
        result.skeleton, weights, result.orientation, plane, params=params,
        segmentation=result.segmentation, mesh=mesh)
    result.auto_names = skeleton.names
    if renames:
        from .skeleton.names import apply_renames

        try:
            skeleton = replace(skeleton, names=apply_renames(skeleton.names, renames))
        except ValueError as exc:  # a rename that repeats a name: the session's field
            raise SessionRigError(f"field 'joint_names': "
                                  f"{_rename_clash(skeleton.names, renames) or exc}") from None
    if result.mirror is not None:
        result.mirror.reindex_joints(index_of)
        skeleton = result.mirror.match_kinds(skeleton)
    if result.edits:
        result.edits = tuple(e if e.joint is None else dataclasses.replace(
            e, joint=int(index_of[e.joint])) for e in result.edits)
    return skeleton, weights, biped
