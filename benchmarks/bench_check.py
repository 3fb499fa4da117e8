"""Time of the deformation check (``--check-deform``) on the mannequin at about 20k vertices.

Issue 13's goal: under 10 s at 20k vertices.  The bundled mannequin is
contoured finer (as ``bench_app.py`` does for its pose drag), rigged from its
careful session, and :func:`skeletor_core.deform.check.check_deformation` is
timed for each deformer; each figure is the median of ``--runs`` runs (the
rig is built once, outside the timing).

Run: ``python benchmarks/bench_check.py [--vertices 20000] [--runs 3]
[--methods lbs,dqs,laplacian] [--set contact=true] [--records OUT.json]``; each row
gives the CPU time (``time.process_time``) beside the wall time, as the machine is
shared.  ``--records`` writes every joint's and bend's figures (floats exactly, as
hex) of each method's last run, to compare two checkouts' answers with ``cmp``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=20000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--methods", default="lbs,dqs,laplacian")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="change a deform parameter, e.g. --set contact=true")
    ap.add_argument("--records", type=Path, default=None,
                    help="write each method's per-joint and per-bend figures here (JSON)")
    args = ap.parse_args(argv)
    from skeletor_core.cli import parse_settings

    params = parse_settings([s if "." in s.split("=", 1)[0] else f"deform.{s}"
                             for s in args.set])
    from bench_app import make_pose_files

    from skeletor_core.deform.check import check_deformation
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    work = Path(tempfile.mkdtemp(prefix="bench-check-"))
    session = make_pose_files(args.vertices, work)
    mesh = load_mesh(work / "mannequin-fine.obj")
    result = rig(mesh, read_sketch(session))
    sk = result.skeleton
    n_art = sum(1 for j in range(sk.n_joints) if sk.kinds[j] != "node")
    print(f"mannequin: {mesh.n_vertices} vertices, {mesh.n_faces} faces, {n_art} "
          f"articulation joints")
    records = {}
    for method in args.methods.split(","):
        times, cpu, flagged = [], [], None
        for _ in range(args.runs):
            t, c = time.perf_counter(), time.process_time()
            checks = check_deformation(mesh, sk, result.weights, method, params)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
            flagged = [sk.names[c.joint] for c in checks if c.flagged]
        print(f"{method:>9}: median {np.median(times):6.2f} s over {args.runs} runs "
              f"(min {min(times):.2f}, max {max(times):.2f}), CPU median "
              f"{np.median(cpu):.2f} s (min {min(cpu):.2f}); "
              f"bends {sum(len(c.bends) for c in checks)}; flagged {len(flagged)}: "
              f"{', '.join(flagged)}", flush=True)
        records[method] = [_record(c) for c in checks]
    if args.records is not None:
        args.records.write_text(json.dumps(records, indent=1))
    return 0


def _record(check) -> dict:
    """One joint's figures, floats exactly (hex), and its bends'."""
    return {"joint": check.joint, "new_pairs": check.new_pairs,
            "volume_change": float(check.volume_change).hex(),
            "edge_stretch": float(check.edge_stretch).hex(),
            "badness": float(check.badness).hex(), "near": check.near.tolist(),
            "bends": [[b.tip, list(b.axis), b.angle_deg, b.new_pairs,
                       float(b.volume_change).hex(), float(b.edge_stretch).hex()]
                      for b in check.bends]}


if __name__ == "__main__":
    sys.exit(main())
