"""The whole method as one call: strokes to a skinned skeleton.

Each stage is a free function of its own subpackage; this module only runs
them in order and times them.  The app's worker thread and the command-line
rigger both go through :func:`rig`, so the app and ``skeletor-rig`` build the
same rig from the same session.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from .errors import RigError
from .params import Params, check_params
from .types import Mesh, Segmentation, SketchSession, Skeleton, SkinWeights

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
    weights : SkinWeights or None
    metrics : dict
        ``smoothness_error`` (E_smo, mean over bones) and
        ``skin_mapping_error`` (E_ori, mean over joints) once computed.
    timings_s : dict
        Wall-clock seconds of each stage.
    mirror : skeletor_core.mirror.MirrorMode or None
        For a session drawn on one side (``"mirror": true``): the plane, the
        mirrored strokes, each part's and joint's mirror image.
    """

    mesh: Mesh
    session: SketchSession
    analysis: object = None
    segmentation: Segmentation | None = None
    skeleton: Skeleton | None = None
    weights: SkinWeights | None = None
    metrics: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    mirror: object = None


def _no_bone_message(strokes) -> str:
    """Why a session gives no reference bone, in the user's words."""
    if not strokes:
        return "the sketch has no strokes: draw at least one stroke along a limb"
    if all(len(s.points) < 2 for s in strokes):
        return ("every stroke of the sketch is a single point (a click, not a stroke): draw "
                "strokes along the limbs")
    return ("no stroke hit the mesh, so there is no bone to build a rig from (were the "
            "strokes drawn on another model, or at another scale?)")


def rig(mesh: Mesh, session: SketchSession, params: Params | None = None,
        until: str = "skinning", progress=None, analysis=None) -> RigResult:
    """Run the pipeline on a mesh and a sketch session.

    Parameters
    ----------
    mesh : Mesh
    session : SketchSession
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
        (:attr:`skeletor_core.mirror.MirrorPlan.strokes`).

    Raises
    ------
    RigError
        A stage cannot go on, e.g. no stroke hit the mesh.
    """
    if until not in STAGES:
        raise ValueError(f"until must be one of {STAGES}, got {until!r}")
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
    result = RigResult(mesh=mesh, session=session)
    last = STAGES.index(until)

    def step(i: int, name: str, fn):
        if progress is not None:
            progress(name, i / (last + 1))
        t0 = time.perf_counter()
        out = fn()
        result.timings_s[name] = time.perf_counter() - t0
        return out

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

        result.skeleton = step(2, "skeleton", lambda: _mirrored(
            result, "skeleton", extract_skeleton(mesh, result.segmentation,
                                                 result.analysis.reference_bones, params,
                                                 strokes=strokes)))
    if last >= 3:
        from .skeleton.metrics import skin_mapping_error, smoothness_error
        from .skinning import skin

        result.weights = step(3, "skinning", lambda: _mirrored(result, "weights", skin(
            mesh, result.segmentation, result.skeleton, params)))
        result.metrics["smoothness_error"] = float(smoothness_error(result.skeleton)[1])
        result.metrics["skin_mapping_error"] = float(
            skin_mapping_error(mesh, result.skeleton, result.weights)[1])
    if progress is not None:
        progress("done", 1.0)
    return result


def _mirrored(result: RigResult, stage: str, value):
    """A stage's result, made symmetric in mirror mode (``MirrorMode.<stage>``)."""
    return value if result.mirror is None else getattr(result.mirror, stage)(value)
