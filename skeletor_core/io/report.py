"""The rig report: ``skeletor-report/1`` (``spec/report-format.md``)."""

from __future__ import annotations

import json

import numpy as np

from .atomic import atomic_write

FORMAT = "skeletor-report/1"


def _round(values, digits: int = 6):
    return np.round(np.asarray(values, dtype=np.float64), digits).tolist()


def length_digits(scale: float) -> int:
    """Decimals that keep a length to a millionth of a model of size ``scale``.

    Six for a model a metre across or larger, more for a smaller one: a model
    in metres of something a micron across rigs like any other, and its
    report must not round its joints onto one another.
    """
    if not (np.isfinite(scale) and scale > 0):
        return 6
    return int(min(max(6, 6 - np.floor(np.log10(scale))), 340))


def build_report(result, mesh_path: str | None = None, extra_timings: dict | None = None,
                 notes=()) -> dict:
    """The report of a :class:`~skeletor_core.pipeline.RigResult` as a JSON-ready dict.

    Stages that did not run are left out (the format requires ``mesh``,
    ``strokes`` and ``reference_bones`` first; later stages add theirs).
    """
    mesh = result.mesh
    digits = length_digits(mesh.scale)
    report = {
        "format": FORMAT,
        "mesh": {"path": mesh_path if mesh_path is not None else (mesh.path or ""),
                 "vertices": int(mesh.n_vertices), "faces": int(mesh.n_faces)},
    }
    if notes:
        report["mesh"]["notes"] = list(notes)
    analysis = result.analysis
    if analysis is not None:
        drawn = len(result.session.strokes)
        report["strokes"] = {"count": drawn,
                             "hit": int(sum(bool(h) for h in analysis.hit[:drawn]))}
        if getattr(result, "mirror", None) is not None:
            # drawn on one side: the plane, the mirror images (strokes count..), what was
            # not doubled, and a note where there is no plane
            report["mirror"] = result.mirror.to_dict()
        report["sketched_bones"] = [
            {"points": _round(b.points, digits), "stroke": b.stroke, "piece": b.piece}
            for b in analysis.sketched_bones
        ]
        report["reference_bones"] = [
            {"points": _round(b.points, digits), "strokes": list(b.strokes),
             "seed_faces": int(len(b.seed_faces))}
            for b in analysis.reference_bones
        ]
    seg = result.segmentation
    if seg is not None:
        report["segments"] = {
            "count": int(seg.count),
            "face_labels": seg.face_labels.tolist(),
            "boundaries": [
                {"kind": b.kind, "parts": list(b.parts), "centre": _round(b.centre, digits),
                 "perimeter": round(float(b.perimeter), digits), "vertices": int(len(b.loop))}
                for b in seg.boundaries
            ],
        }
    sk = result.skeleton
    if sk is not None:
        report["joints"] = [
            {"position": _round(sk.positions[j], digits),
             "parent": None if sk.parents[j] < 0 else int(sk.parents[j]),
             "kind": sk.kinds[j], "name": sk.names[j], "part": int(sk.parts[j])}
            for j in range(sk.n_joints)
        ]
        report["edits"] = [e.to_dict() for e in result.edits]
    if result.metrics:
        # a metric that covers nothing (E_ori of a skeleton without bone nodes) is null:
        # JSON has no NaN
        report["metrics"] = {k: (round(float(v), 6) if np.isfinite(v) else None)
                             for k, v in result.metrics.items()}
    timings = dict(result.timings_s)
    if extra_timings:
        timings.update(extra_timings)
    if timings:
        timings["total"] = sum(v for k, v in timings.items() if k != "total")
        report["timings_s"] = {k: round(float(v), 4) for k, v in timings.items()}
    return report


#: Stands for ``segments.face_labels`` while the rest is indented (see :func:`report_text`).
_LABELS = "@face_labels@"


def report_text(report: dict) -> str:
    """The report as JSON text, indented, with the face labels on one line.

    Indented output goes through Python's pure-Python encoder, which takes
    seconds over the million labels of a scan; the labels are written by the
    C encoder instead, on one line.
    """
    labels = report.get("segments", {}).get("face_labels")
    if labels is None:
        return json.dumps(report, indent=1)
    shown = dict(report, segments=dict(report["segments"], face_labels=_LABELS))
    text = json.dumps(shown, indent=1)
    marker = json.dumps(_LABELS)
    if text.count(marker) != 1:  # a name in the report is the marker itself
        return json.dumps(report, indent=1)
    return text.replace(marker, json.dumps(labels), 1)


def write_report(path, report: dict) -> None:
    """Write a report as JSON (atomically: a failed write leaves no file)."""
    text = report_text(report)
    with atomic_write(path) as fh:
        fh.write(text)
        fh.write("\n")
