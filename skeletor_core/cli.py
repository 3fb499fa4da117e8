"""``skeletor-rig``: the headless rigger.

::

    skeletor-rig MESH --sketch SKETCH.json --report REPORT.json [--preview R.png]
                 [--pose POSE.json --posed OUT.obj [--deform lbs|laplacian]]
                 [--out OUT.glb [--animate] [--articulation-only] [--part-colours]]
                 [--set GROUP.NAME=VALUE ...]

``--set`` changes one parameter of :mod:`skeletor_core.params` (for example
``--set topology.split_angle_deg=120`` or ``--set deform.rotation_iterations=1``);
``--set list`` prints them all with their defaults and thesis sections.

Exit status 0 on success, 2 with a one-line message on bad input, 1 on an
unexpected internal error (with the traceback, to report it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from .errors import SkeletorError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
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
    p.add_argument("--deform", default="laplacian", choices=("lbs", "laplacian"),
                   help="deformation for --posed: plain LBS or LBS with the Laplacian "
                        "correction (default)")
    p.add_argument("--out", help="export the rig as binary glTF (.glb)")
    p.add_argument("--animate", action="store_true",
                   help="with --out and --pose: export the pose as an animation from rest")
    p.add_argument("--articulation-only", action="store_true",
                   help="with --out: export articulation joints only (node weights merged)")
    p.add_argument("--part-colours", action="store_true",
                   help="with --out: colour vertices by part (COLOR_0)")
    p.add_argument("--set", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   dest="settings",
                   help="change a parameter (repeatable); '--set list' prints them all")
    return p


def _version() -> str:
    from . import __version__

    return __version__


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def parse_settings(settings) -> "Params":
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
            elif isinstance(default, tuple):
                value = tuple(float(x) for x in text.split(","))
            else:
                value = text
            params = with_value(params, group, name, value)
        except ValueError as exc:
            raise SkeletorError(f"--set {item!r}: {exc}") from None
    return params


def _print_params() -> None:
    from .params import describe

    for row in describe():
        where = f"§{row['section']}" if row.get("section") else ""
        print(f"{row['group']}.{row['name']} = {row['default']!r}  {where}")


def main(argv=None, render_preview=None) -> int:
    """Run ``skeletor-rig``; the exit status.

    ``render_preview(path, result)`` draws ``--preview``: rendering is a GUI
    concern, so the installed command (:mod:`skeletor_studio.rig_cli`) passes
    the app's renderer in and the core never imports it.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--set=list" in argv or any(a == "--set" and b == "list" for a, b in zip(argv, argv[1:])):
        _print_params()
        return 0
    args = build_parser().parse_args(argv)
    try:
        run(args, render_preview=render_preview)
    except SkeletorError as exc:
        print(f"skeletor-rig: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        # bad paths and parameter values are input errors too
        print(f"skeletor-rig: {exc}", file=sys.stderr)
        return 2
    return 0


def run(args, render_preview=None) -> dict:
    from .io import load_mesh_detailed, read_sketch
    from .io.report import build_report, write_report
    from .pipeline import rig

    params = parse_settings(getattr(args, "settings", []) or [])

    if (args.posed or args.animate) and not args.pose:
        raise SkeletorError("--posed and --animate need --pose POSE.json")
    if args.posed and args.until != "skinning":
        raise SkeletorError("--posed needs the whole rig (drop --until)")
    if args.out and args.until != "skinning":
        raise SkeletorError("--out needs the whole rig (drop --until)")
    t0 = time.perf_counter()
    loaded = load_mesh_detailed(args.mesh)
    t_load = time.perf_counter() - t0
    session = read_sketch(args.sketch)
    result = rig(loaded.mesh, session, params=params, until=args.until)
    extra = {"load": t_load}

    drags = None
    pose = None
    if args.pose:
        from .deform import pose_from_drags
        from .io import read_pose

        drags = read_pose(args.pose)
        pose = pose_from_drags(result.skeleton, drags)
    if args.posed:
        from .deform import deform_mesh
        from .io import save_mesh

        t = time.perf_counter()
        posed = deform_mesh(loaded.mesh, result.skeleton, result.weights, pose,
                            method=args.deform, params=params)
        save_mesh(args.posed, loaded.mesh, posed)
        extra["pose"] = time.perf_counter() - t
    if args.out:
        from .io.gltf import export_glb

        t = time.perf_counter()
        export_glb(args.out, loaded.mesh, result.skeleton, result.weights,
                   segmentation=result.segmentation, pose=pose, animate=args.animate,
                   articulation_only=args.articulation_only, part_colours=args.part_colours)
        extra["export"] = time.perf_counter() - t

    report = build_report(result, mesh_path=os.path.relpath(args.mesh) if args.mesh else None,
                          extra_timings=extra, notes=loaded.notes)
    if args.report:
        write_report(args.report, report)
    if args.preview:
        if render_preview is None:
            raise SkeletorError("--preview needs the renderer of the skeletor-rig command "
                                "(this entry point has none)")
        render_preview(args.preview, result)
    return report


if __name__ == "__main__":
    sys.exit(main())
