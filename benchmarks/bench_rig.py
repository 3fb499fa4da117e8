"""Speed of the whole rigger, stroke to rig (issue 4): about 5k, 20k and 80k faces.

A shared RigNet model (``2982_remesh.obj``, about 5.6k faces, with its careful
sketch session) is subdivided (every triangle into four, the shape unchanged)
to about 22k and 90k faces.  For each size it prints the median over runs of
the in-process pipeline (sketch analysis, segmentation, skeleton, skinning:
``skeletor_core.pipeline.rig``) with each stage's share, and once the wall time
of the ``skeletor-rig MESH --sketch S --report R.json`` command (which adds the
interpreter start, imports, mesh loading and writing the report).

Goal: stroke to rig under 1 s at 20k faces.

    python benchmarks/bench_rig.py [--runs 5] [--model 2982] [--style careful]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh, read_sketch, save_mesh  # noqa: E402
from skeletor_core.types import Mesh  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))


def subdivide(mesh: Mesh) -> Mesh:
    import trimesh

    v, f = trimesh.remesh.subdivide(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return Mesh(v, f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--model", default="2982")
    ap.add_argument("--style", default="careful")
    args = ap.parse_args(argv)
    from skeletor_core.pipeline import rig

    mesh_path = SHARED / "rignet" / f"{args.model}_remesh.obj"
    sketch_path = SHARED / "rignet" / "sketches" / f"{args.model}.{args.style}.sketch.json"
    if not mesh_path.exists():
        sys.exit(f"shared data not found: {mesh_path}")
    session = read_sketch(sketch_path)
    mesh = load_mesh(mesh_path)
    sizes = [mesh, subdivide(mesh)]
    sizes.append(subdivide(sizes[-1]))
    print(f"{args.model} ({args.style}, {len(session.strokes)} strokes), median of {args.runs}")
    print(f"{'faces':>7} | {'rig s':>6} | {'sketch':>6} {'segm':>6} {'skel':>6} {'skin':>6} | "
          f"{'CLI s':>6} | joints")
    for m in sizes:
        rig(m, session)  # warm caches (ray engine, imports)
        totals, stages = [], []
        for _ in range(args.runs):
            m2 = Mesh(m.vertices, m.faces)  # fresh caches: count the ray engine's build too
            t = time.perf_counter()
            res = rig(m2, session)
            totals.append(time.perf_counter() - t)
            stages.append(res.timings_s)
        med = statistics.median(totals)
        st = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
        with tempfile.TemporaryDirectory() as tmp:
            mp = Path(tmp) / "mesh.obj"
            save_mesh(mp, m)
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli", str(mp), "--sketch",
                            str(sketch_path), "--report", str(Path(tmp) / "r.json")],
                           cwd=ROOT, check=True, capture_output=True)
            cli = time.perf_counter() - t
        print(f"{m.n_faces:>7} | {med:6.3f} | {st.get('sketch', 0):6.3f} "
              f"{st.get('segmentation', 0):6.3f} {st.get('skeleton', 0):6.3f} "
              f"{st.get('skinning', 0):6.3f} | {cli:6.2f} | {res.skeleton.n_joints}")


if __name__ == "__main__":
    main()
