"""Pose files: read and write ``skeletor-pose/1`` (``spec/pose-format.md``)."""

from __future__ import annotations

import json
import os

import numpy as np

from ..errors import PoseFormatError
from ..params import INPUT
from .atomic import atomic_write
from .files import finite_number, read_json, short_repr

FORMAT = "skeletor-pose/1"


def read_pose(path) -> list[tuple[int | str, np.ndarray]]:
    """Read a pose file as a list of ``(joint, target)`` drags, in order.

    ``joint`` is an index into the report's joints or a joint's name.

    Raises
    ------
    PoseFormatError
        The file is unreadable or breaks the format; the message names the
        file, the field and the drag index.
    """
    path = os.fspath(path)
    name = os.path.basename(path) or path
    data = read_json(path, PoseFormatError, "pose file")
    return drags_from_dict(data, source=name)


def drags_from_dict(data, source: str = "pose") -> list[tuple[int, np.ndarray]]:
    if not isinstance(data, dict):
        raise PoseFormatError(f"{source}: the top level must be a JSON object")
    if data.get("format") != FORMAT:
        raise PoseFormatError(
            f"{source}: field 'format' must be {FORMAT!r}, "
            f"got {short_repr(data.get('format'))}")
    drags = data.get("drags")
    if not isinstance(drags, list):
        raise PoseFormatError(f"{source}: field 'drags' must be a list")
    out = []
    for i, d in enumerate(drags):
        if not isinstance(d, dict):
            raise PoseFormatError(f"{source}: drag {i}: must be an object with 'joint' and 'target'")
        j = d.get("joint")
        if isinstance(j, str):
            if not j.strip():
                raise PoseFormatError(f"{source}: drag {i}: field 'joint' is an empty name")
        elif not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < 2 ** 63:
            raise PoseFormatError(f"{source}: drag {i}: field 'joint' must be a joint index "
                                  ">= 0 or a joint name")
        t = d.get("target")
        if not (isinstance(t, list) and len(t) == 3 and all(finite_number(x) for x in t)):
            raise PoseFormatError(f"{source}: drag {i}: field 'target' must be 3 finite numbers")
        if max(abs(x) for x in t) > INPUT.max_coordinate:
            raise PoseFormatError(f"{source}: drag {i}: field 'target' reaches "
                                  f"{max(abs(x) for x in t):.3g}, beyond the "
                                  f"{INPUT.max_coordinate:g} the rigger computes with (a "
                                  "mesh's own bound)")
        out.append((j, np.array(t, dtype=np.float64)))
    return out


def write_pose(path, drags) -> None:
    """Write drags ``[(joint, target), ...]`` as a pose file, atomically (``joint``: index or
    name)."""
    data = {"format": FORMAT,
            "drags": [{"joint": j if isinstance(j, str) else int(j),
                       "target": [float(x) for x in t]} for j, t in drags]}
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=1)
        fh.write("\n")
