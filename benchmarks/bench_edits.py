"""Speed of a joint edit against a build (issue 12): taps on the taps sessions.

For each size of a shared RigNet model (its ``remesh`` mesh, subdivided every
triangle into four for about 20k and 90k faces), with the model's ``taps``
session: the median over runs of a whole build (``skeletor_core.pipeline.rig``)
and of one more tap applied to that built rig (``rig(..., base=built)``: the
edits, the skinning and the naming, no new segmentation), its share to show
(the edits alone, the skeleton the window draws) and the ratio edit / build; and the CPU
seconds (``time.process_time``) of the build and of the edit, which a loaded
machine inflates less than the wall seconds.

Goals: stroke to rig under 0.5 s at 20k faces; a joint edit under 0.1 s to
show, far less than a build.

    python benchmarks/bench_edits.py [--runs 5] [--model 2982]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.types import Mesh, SketchSession  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))


def subdivide(mesh: Mesh) -> Mesh:
    import trimesh

    v, f = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    return Mesh(v, f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--model", default="2982")
    args = ap.parse_args(argv)
    from skeletor_core.pipeline import rig

    mesh_path = SHARED / "rignet" / f"{args.model}_remesh.obj"
    sketch_path = SHARED / "rignet" / "sketches" / f"{args.model}.taps.sketch.json"
    if not mesh_path.exists() or not sketch_path.exists():
        sys.exit(f"shared data not found: {mesh_path} and {sketch_path}")
    session = read_sketch(sketch_path)
    edits = [s for s in session.strokes if s.is_edit]
    if not edits:
        sys.exit(f"{sketch_path.name} has no joint edit")
    # the last tap comes after a build of everything before it
    before = SketchSession(session.strokes[:-1], mesh=session.mesh)
    mesh = load_mesh(mesh_path)
    sizes = [mesh, subdivide(mesh)]
    sizes.append(subdivide(sizes[-1]))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{args.model} taps session ({len(session.strokes) - len(edits)} strokes, "
          f"{len(edits)} taps), median of {args.runs}; load {load:.1f}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    print(f"{'faces':>7} | {'build s':>7} | {'edit s':>6} {'show s':>6} {'skin s':>6} | "
          f"{'edit/build':>10} | {'cpu build':>9} {'cpu edit':>8}")
    for m in sizes:
        built = rig(m, before)  # warms the caches too
        builds, edit_s, show_s, skin_s, cpu_b, cpu_e = [], [], [], [], [], []
        for _ in range(args.runs):
            t, c = time.perf_counter(), time.process_time()
            built = rig(m, before)
            builds.append(time.perf_counter() - t)
            cpu_b.append(time.process_time() - c)
            t, c = time.perf_counter(), time.process_time()
            edited = rig(m, session, base=built)
            edit_s.append(time.perf_counter() - t)
            cpu_e.append(time.process_time() - c)
            show_s.append(edited.timings_s["edits"])
            skin_s.append(edited.timings_s["skinning"])
        b, e = statistics.median(builds), statistics.median(edit_s)
        print(f"{m.n_faces:>7} | {b:7.3f} | {e:6.3f} {statistics.median(show_s):6.3f} "
              f"{statistics.median(skin_s):6.3f} | {e / b:10.3f} | "
              f"{statistics.median(cpu_b):9.3f} {statistics.median(cpu_e):8.3f}")


if __name__ == "__main__":
    main()
