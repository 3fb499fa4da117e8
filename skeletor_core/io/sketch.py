"""Sketch sessions: read and write ``skeletor-sketch/1`` (``spec/sketch-format.md``)."""

from __future__ import annotations

import json
import os

import numpy as np

from ..errors import SketchFormatError
from ..types import STROKE_KINDS, Camera, Orientation, SketchSession, Stroke
from .atomic import atomic_write
from .files import finite_number, read_json, short_repr

FORMAT = "skeletor-sketch/1"


def read_sketch(path) -> SketchSession:
    """Read a sketch-session file.

    Raises
    ------
    SketchFormatError
        The file is unreadable, not JSON, or breaks the format; the message
        names the file, the field and the stroke index.
    """
    path = os.fspath(path)
    name = os.path.basename(path) or path
    data = read_json(path, SketchFormatError, "sketch session")
    return session_from_dict(data, source=name)


def session_from_dict(data, source: str = "sketch") -> SketchSession:
    """Build a :class:`SketchSession` from the parsed JSON of a session file."""
    if not isinstance(data, dict):
        raise SketchFormatError(f"{source}: the top level must be a JSON object")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise SketchFormatError(
            f"{source}: field 'format' must be {FORMAT!r}, got {short_repr(fmt)}")
    mesh = data.get("mesh")
    if mesh is not None and not isinstance(mesh, str):
        raise SketchFormatError(f"{source}: field 'mesh' must be a string path")
    strokes = data.get("strokes")
    if not isinstance(strokes, list):
        raise SketchFormatError(f"{source}: field 'strokes' must be a list")
    mirror = data.get("mirror", False)
    if not isinstance(mirror, bool):
        raise SketchFormatError(f"{source}: field 'mirror' must be true or false, got {mirror!r}")
    out = []
    for i, s in enumerate(strokes):
        where = f"{source}: stroke {i}"
        if not isinstance(s, dict):
            raise SketchFormatError(f"{where}: must be an object with 'camera' and 'points'")
        camera = _camera(s.get("camera"), where)
        points = s.get("points")
        if not isinstance(points, list) or not points:
            raise SketchFormatError(f"{where}: field 'points' must be a non-empty list of [x, y]")
        for k, p in enumerate(points):
            if not (isinstance(p, list) and len(p) == 2 and all(_is_number(x) for x in p)):
                raise SketchFormatError(
                    f"{where}: points[{k}] must be two finite numbers [x, y], "
                    f"got {short_repr(p)}"
                )
        kind = s.get("kind", "bone")
        if not isinstance(kind, str) or kind not in STROKE_KINDS:
            raise SketchFormatError(
                f"{where}: field 'kind' must be one of {', '.join(map(repr, STROKE_KINDS))}, "
                f"got {short_repr(kind)}")
        count = STROKE_KINDS[kind]
        if count is not None and len(points) != count:
            raise SketchFormatError(f"{where}: a {kind!r} stroke must have exactly {count} "
                                    f"point{'s' if count > 1 else ''}, got {len(points)}")
        out.append(Stroke(camera=camera, points=np.array(points, dtype=np.float64), kind=kind))
    return SketchSession(strokes=tuple(out), mesh=mesh, mirror=mirror,
                         orientation=_orientation(data.get("orientation"), source),
                         joint_names=_joint_names(data.get("joint_names"), source))


def _orientation(value, source: str):
    """The extra field ``orientation`` ({"up": "+Z", "front": "-Y"}), or None."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise SketchFormatError(f"{source}: field 'orientation' must be an object with 'up' and "
                                "'front'")
    try:
        return Orientation(up=value.get("up", "+Y"), front=value.get("front", "+Z"))
    except ValueError as exc:
        raise SketchFormatError(f"{source}: field 'orientation': {exc}") from None


def _joint_names(value, source: str) -> tuple:
    """The extra field ``joint_names`` ({automatic name: the user's name}), or ()."""
    if value is None:
        return ()
    if not isinstance(value, dict) or not all(
            isinstance(k, str) and isinstance(v, str) and v.strip() for k, v in value.items()):
        raise SketchFormatError(f"{source}: field 'joint_names' must map joint names to "
                                "non-empty new names")
    return tuple(value.items())


def _is_number(x) -> bool:
    return finite_number(x)


def _vector(cam: dict, key: str, where: str, n: int) -> list:
    v = cam.get(key)
    if not (isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v)):
        raise SketchFormatError(
            f"{where}: field 'camera.{key}' must be {n} finite numbers, got {short_repr(v)}")
    return v


def _camera(cam, where: str) -> Camera:
    if not isinstance(cam, dict):
        raise SketchFormatError(f"{where}: field 'camera' must be an object")
    position = _vector(cam, "position", where, 3)
    focal = _vector(cam, "focal_point", where, 3)
    up = _vector(cam, "view_up", where, 3)
    size = _vector(cam, "window_size", where, 2)
    if min(size) <= 0:
        raise SketchFormatError(f"{where}: field 'camera.window_size' must be positive, got {size}")
    parallel = cam.get("parallel_projection", True)
    if not isinstance(parallel, bool):
        raise SketchFormatError(f"{where}: field 'camera.parallel_projection' must be true or false")
    kwargs = dict(position=position, focal_point=focal, view_up=up,
                  parallel_projection=parallel, window_size=tuple(size))
    if parallel:
        scale = cam.get("parallel_scale")
        if not (_is_number(scale) and scale > 0):
            raise SketchFormatError(
                f"{where}: field 'camera.parallel_scale' must be a positive number, "
                f"got {short_repr(scale)}"
            )
        kwargs["parallel_scale"] = scale
        if _is_number(cam.get("view_angle")):
            kwargs["view_angle"] = cam["view_angle"]
    else:
        angle = cam.get("view_angle")
        if not (_is_number(angle) and 0 < angle < 180):
            raise SketchFormatError(
                f"{where}: field 'camera.view_angle' must be a number in (0, 180), "
                f"got {short_repr(angle)}"
            )
        kwargs["view_angle"] = angle
        if _is_number(cam.get("parallel_scale")) and cam["parallel_scale"] > 0:
            kwargs["parallel_scale"] = cam["parallel_scale"]
    try:
        return Camera(**kwargs)
    except ValueError as exc:
        raise SketchFormatError(f"{where}: {exc}") from None


def session_to_dict(session: SketchSession) -> dict:
    """The session as the JSON object of a session file."""
    data = {"format": FORMAT}
    if session.mesh:
        data["mesh"] = session.mesh
    if session.mirror:
        data["mirror"] = True
    data["strokes"] = [
        ({"kind": s.kind} if s.is_edit else {})
        | {"camera": s.camera.to_dict(), "points": np.asarray(s.points).tolist()}
        for s in session.strokes
    ]
    if session.orientation is not None:
        data["orientation"] = session.orientation.to_dict()
    if session.joint_names:
        data["joint_names"] = dict(session.joint_names)
    return data


def write_sketch(path, session: SketchSession) -> None:
    """Write a session file atomically (a crash never leaves half a file)."""
    text = json.dumps(session_to_dict(session), indent=1)
    with atomic_write(path) as fh:
        fh.write(text)
        fh.write("\n")


def resolve_mesh_path(session: SketchSession, session_path) -> str | None:
    """The session's ``mesh`` path made absolute against the session file's folder."""
    if not session.mesh:
        return None
    if os.path.isabs(session.mesh):
        return session.mesh
    return os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(session_path)), session.mesh))
