"""``skeletor-rig``: the headless rigger.

::

    skeletor-rig MESH --sketch SKETCH.json --report REPORT.json [--preview R.png]
                 [--pose POSE.json --posed OUT.obj] [--deform laplacian|lbs|dqs]
                 [--check-deform CHECK.json]
                 [--out OUT.glb|OUT.gltf [--animate] [--keep-nodes] [--part-colours]]
                 [--up AXIS --front AXIS]
                 [--set GROUP.NAME=VALUE ...]

``--set`` changes one parameter of :mod:`skeletor_core.params` (for example
``--set topology.split_angle_deg=120`` or ``--set deform.rotation_iterations=1``);
``--set list`` prints them all with their defaults and thesis sections.

Exit status 0 on success, 2 with a one-line message on bad input, 1 with a
one-line message on an unexpected internal error (``--debug`` or
``SKELETOR_DEBUG=1`` prints its traceback and every warning), 130 when
interrupted (Ctrl-C), 143 when terminated (``kill``, SIGTERM).  Output paths are checked before any work starts, and
the outputs are written all together at the end, each atomically: a run
that fails leaves no new file behind.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import os
import signal
import sys
import threading
import time
import warnings
from typing import TYPE_CHECKING

from .errors import PoseFormatError, SkeletorError, SketchFormatError

if TYPE_CHECKING:
    from .params import Params

#: Environment variable that, set to 1, makes an internal error show its traceback.
DEBUG_ENV = "SKELETOR_DEBUG"


class _Terminated(BaseException):
    """SIGTERM (``kill``, ``timeout``, a job scheduler) raised where the command is, so that
    the outputs being written are removed on the way out as for Ctrl-C."""


def _terminate(signum, frame):
    raise _Terminated


@contextlib.contextmanager
def _terminable():
    """SIGTERM raises :class:`_Terminated` inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


class _Parser(argparse.ArgumentParser):
    """argparse with one line for a bad command line, as for any other bad input."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} ({self.prog} --help lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="skeletor-rig",
        description="Rig a mesh from a sketch session (Zheng 2011) without opening the app.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    p.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, GLB, glTF)")
    p.add_argument("--sketch", required=True, help="sketch session (skeletor-sketch/1)")
    p.add_argument("--report", help="write the rig report (skeletor-report/1) here")
    p.add_argument("--until", default="skinning",
                   choices=("sketch", "segmentation", "skeleton", "skinning"),
                   help="stop after this stage (default: the whole rig)")
    p.add_argument("--preview", help="write a picture of the rig (PNG), seen from the first "
                                     "stroke's camera")
    p.add_argument("--pose", help="pose file (skeletor-pose/1) to apply to the rig")
    p.add_argument("--posed", help="write the posed mesh here (OBJ, PLY, STL, OFF)")
    p.add_argument("--deform", default="laplacian", choices=("laplacian", "lbs", "dqs"),
                   help="deformation for --posed and --check-deform: LBS with the Laplacian "
                        "correction (default), plain LBS, or dual quaternion skinning")
    p.add_argument("--check-deform", metavar="CHECK.json",
                   help="bend every articulation joint (deform.check_angle_deg both ways "
                        "about two axes) and write how badly each deforms here")
    p.add_argument("--out", help="export the rigged model as glTF: OUT.glb (binary) or "
                                 "OUT.gltf (with OUT.bin beside it)")
    p.add_argument("--animate", action="store_true",
                   help="with --out and --pose: export the pose as an animation from rest "
                        "(without it the pose is baked in, deformed as --deform says)")
    p.add_argument("--keep-nodes", action="store_true",
                   help="with --out: keep every bone node as a joint (default: the "
                        "articulation joints only, node weights folded into their bone)")
    p.add_argument("--articulation-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--part-colours", action="store_true",
                   help="with --out: colour vertices by part (COLOR_0) instead of their colours")
    p.add_argument("--up", metavar="AXIS",
                   help="the character's up in the mesh file: +X -X +Y -Y +Z -Z (default: the "
                        "session's, else +Y)")
    p.add_argument("--front", metavar="AXIS",
                   help="the way the character faces in the mesh file (default: the session's, "
                        "else +Z); left is up x front")
    p.add_argument("--set", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   dest="settings",
                   help="change a parameter (repeatable); '--set list' prints them all")
    p.add_argument("--debug", action="store_true",
                   help=f"show the traceback of an internal error and every warning (also "
                        f"{DEBUG_ENV}=1)")
    return p


def _join_axis_values(argv: list) -> list:
    """``--front -Y`` as ``--front=-Y``: argparse would take ``-Y`` for an option."""
    import re

    out, i = [], 0
    while i < len(argv):
        if argv[i] in ("--up", "--front") and i + 1 < len(argv) and \
                re.fullmatch(r"[+-][xyzXYZ]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def _orientation(args, session):
    """The orientation from ``--up`` / ``--front``, else the session's, else glTF's."""
    from .types import Orientation

    base = session.orientation or Orientation()
    for option, value in (("--up", args.up), ("--front", args.front)):
        if value is not None and not value.strip():
            raise SkeletorError(f"{option}: the axis is empty; give one of +X -X +Y -Y +Z -Z")
    try:
        return Orientation(up=args.up or base.up, front=args.front or base.front)
    except ValueError as exc:
        raise SkeletorError(f"--up/--front: {exc}") from None


def _version() -> str:
    from . import __version__

    return __version__


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def parse_settings(settings) -> Params:
    """:class:`~skeletor_core.params.Params` with each ``GROUP.NAME=VALUE`` applied."""
    from dataclasses import fields

    from .params import Params, with_value

    params = Params()
    for item in settings:
        key, sep, text = item.partition("=")
        group, dot, name = key.strip().partition(".")
        if not sep or not dot or not group or not name:
            raise SkeletorError(f"--set {item!r}: write GROUP.NAME=VALUE, e.g. "
                                "topology.split_angle_deg=120 ('--set list' shows them)")
        sub = getattr(params, group, None)
        spec = {f.name: f for f in fields(sub)} if sub is not None and group in {
            f.name for f in fields(params)} else {}
        if name not in spec:
            raise SkeletorError(f"--set {item!r}: unknown parameter {group}.{name} "
                                "('--set list' shows them)")
        default, text = spec[name].default, text.strip()
        try:
            if isinstance(default, bool):
                if text.lower() not in _TRUE + _FALSE:
                    raise ValueError(f"{group}.{name} is true or false, got {text!r}")
                value = text.lower() in _TRUE
            else:
                value = text  # numbers and tuples are parsed and checked by with_value
            params = with_value(params, group, name, value)
        except ValueError as exc:
            raise SkeletorError(f"--set {item!r}: {exc}") from None
    return params


def _print_params() -> None:
    from .params import describe, interval

    for row in describe():
        where = f"§{row['section']}" if row.get("section") else ""
        valid = (interval(row) if "range" in row
                 else " | ".join(row["choices"]) if "choices" in row else "true | false")
        print(f"{row['group']}.{row['name']} = {row['default']!r}  {valid}  {where}")


def main(argv=None, render_preview=None) -> int:
    """Run ``skeletor-rig``; the exit status.

    ``render_preview(path, result)`` draws ``--preview``: rendering is a GUI
    concern, so the installed command (:mod:`skeletor_studio.rig_cli`) passes
    the app's renderer in and the core never imports it.  When the reader of
    the standard output goes away (``--set list | head``), the command stops
    quietly with status 141, as a program killed by SIGPIPE does.
    """
    try:
        return _main(argv, render_preview)
    except BrokenPipeError:
        try:  # nothing more reaches the reader; the final flush must not complain either
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 141


def _main(argv, render_preview) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--set=list" in argv or any(a == "--set" and b == "list" for a, b in itertools.pairwise(argv)):
        _print_params()
        return 0
    argv = _join_axis_values(argv)
    args = build_parser().parse_args(argv)
    debug = args.debug or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    try:
        with _terminable(), warnings.catch_warnings():
            if not debug:
                # numerical warnings of the libraries are no message for a user: the
                # errors that matter are raised as SkeletorError with a plain sentence
                warnings.simplefilter("ignore")
            run(args, render_preview=render_preview)
    except SkeletorError as exc:
        print(f"skeletor-rig: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("skeletor-rig: interrupted; no output was written", file=sys.stderr)
        return 130
    except _Terminated:
        print("skeletor-rig: terminated; no output was written", file=sys.stderr)
        return 143
    except MemoryError:
        if debug:
            raise
        print("skeletor-rig: out of memory (the input is too large for this machine)",
              file=sys.stderr)
        return 1
    except Exception as exc:  # the last line of defence before a traceback
        if debug:
            raise
        print(f"skeletor-rig: internal error ({type(exc).__name__}: {_one_line(exc)}); "
              f"please report it (--debug shows the traceback)", file=sys.stderr)
        return 1
    return 0


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


#: Output options: (attribute, option, extensions it accepts or None for any).
_OUTPUTS = (
    ("report", "--report", None),
    ("posed", "--posed", None),  # filled in from io.mesh.SAVE_EXTENSIONS
    ("out", "--out", (".glb", ".gltf")),
    ("preview", "--preview", (".png",)),
    ("check_deform", "--check-deform", (".json",)),
)


def check_paths(args) -> None:
    """Check every input and output path before any work starts.

    Inputs must be readable regular files; outputs must have an extension
    their writer knows, lie in an existing folder that takes a new file, be
    no folder or device, and differ from each other and from the inputs.
    The mesh's and the session's contents are checked by their readers.
    """
    from .io.atomic import check_writable
    from .io.mesh import SAVE_EXTENSIONS

    inputs = {"the mesh": args.mesh, "--sketch": args.sketch, "--pose": args.pose}
    for what, p in inputs.items():
        if p is not None and not p.strip():
            raise SkeletorError(f"{what}: the file name is empty")
    seen = {os.path.realpath(p): what for what, p in inputs.items() if p}
    for attr, option, exts in _OUTPUTS:
        path = getattr(args, attr, None)
        if path is None:
            continue
        if not path.strip():
            raise SkeletorError(f"{option}: the file name is empty")
        exts = SAVE_EXTENSIONS if attr == "posed" else exts
        ext = os.path.splitext(path)[1].lower()
        if exts is not None and ext not in exts:
            raise SkeletorError(f"{option} {path}: the file name must end in "
                                f"{' or '.join(exts)}")
        written = [(path, option)]
        if attr == "out" and ext == ".gltf":
            # the buffer the glTF writer puts beside it
            written.append((os.path.splitext(path)[0] + ".bin", f"{option}'s buffer"))
        for target, what in written:
            real = os.path.realpath(target)
            if real in seen:
                raise SkeletorError(f"{what} {target}: the same file as {seen[real]}; give "
                                    "another name")
            seen[real] = what
            check_writable(target, what)


def run(args, render_preview=None) -> dict:
    from .io import load_mesh_detailed, read_sketch
    from .io.atomic import staged
    from .io.report import build_report, write_report
    from .pipeline import rig

    params = parse_settings(getattr(args, "settings", []) or [])

    if (args.posed or args.animate) and not args.pose:
        raise SkeletorError("--posed and --animate need --pose POSE.json")
    if args.posed and args.until != "skinning":
        raise SkeletorError("--posed needs the whole rig (drop --until)")
    if getattr(args, "check_deform", None) and args.until != "skinning":
        raise SkeletorError("--check-deform needs the whole rig (drop --until)")
    if args.out and args.until != "skinning":
        raise SkeletorError("--out needs the whole rig (drop --until)")
    if args.preview and render_preview is None:
        raise SkeletorError("--preview needs the renderer of the skeletor-rig command "
                            "(this entry point has none)")
    if (args.posed or getattr(args, "check_deform", None)) and args.deform == "laplacian" \
            and params.deform.solver != "auto":
        from .deform.solvers import available_backends

        if params.deform.solver not in available_backends():
            raise SkeletorError(f"--set deform.solver={params.deform.solver}: that solver is "
                                f"not installed here (installed: "
                                f"{', '.join(available_backends())}); use auto")
    check_paths(args)
    # the small files first: a bad session or pose fails before the mesh loads
    session = read_sketch(args.sketch)
    drags = None
    if args.pose:
        from .io import read_pose

        drags = read_pose(args.pose)
    orientation = _orientation(args, session)
    t0 = time.perf_counter()
    loaded = load_mesh_detailed(args.mesh)
    t_load = time.perf_counter() - t0
    try:
        result = rig(loaded, session, params=params, until=args.until, orientation=orientation)
    except SketchFormatError as exc:  # a field of the session that does not fit this rig
        raise SketchFormatError(f"{os.path.basename(args.sketch)}: {exc}") from None
    extra = {"load": t_load}

    pose = None
    if drags is not None:
        from .deform import pose_from_drags

        try:
            pose = pose_from_drags(result.skeleton, drags)
        except ValueError as exc:
            raise PoseFormatError(f"{os.path.basename(args.pose)}: {exc}") from None
    posed = None
    if args.posed or (args.out and pose is not None and not args.animate):
        # --posed and a baked --out show the same deformation
        t = time.perf_counter()
        posed = result.deform(pose, method=args.deform, params=params)
        extra["pose"] = time.perf_counter() - t
    # every output is written beside its target and renamed at the end of the block,
    # all of them or none
    with staged():
        if args.posed:
            from .io import save_mesh

            save_mesh(args.posed, loaded.mesh, posed)
        exported = None
        if args.out:
            from .io.gltf_export import export_rig

            t = time.perf_counter()
            exported = export_rig(args.out, loaded, result.skeleton, result.weights,
                                  orientation=result.orientation,
                                  segmentation=result.segmentation, pose=pose,
                                  animate=args.animate,
                                  posed_vertices=None if args.animate else posed,
                                  keep_nodes=args.keep_nodes, part_colours=args.part_colours)
            extra["export"] = time.perf_counter() - t
        if getattr(args, "check_deform", None):
            from .deform.check import timed_check

            t = time.perf_counter()
            check = timed_check(loaded.mesh, result.skeleton, result.weights, args.deform,
                                params, mesh_path=os.path.relpath(args.mesh))
            write_report(args.check_deform, check)
            extra["check_deform"] = time.perf_counter() - t
        if args.preview:
            from .io.atomic import atomic_path

            with atomic_path(args.preview) as tmp:
                render_preview(tmp, result)
        report = build_report(result,
                              mesh_path=os.path.relpath(args.mesh) if args.mesh else None,
                              extra_timings=extra, notes=loaded.notes)
        if exported is not None:
            report["export"] = exported.to_dict()
        if args.report:
            write_report(args.report, report)
    return report


if __name__ == "__main__":
    sys.exit(main())
