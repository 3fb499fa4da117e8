"""Speed of a whole build at about 20k faces (issue 12), against a baseline in the same run.

For each shared RigNet model and sketch style asked for, the model's
``remesh`` mesh is subdivided once (every triangle into four, the shape
unchanged: about 20k faces) and built from its session
(``skeletor_core.pipeline.rig``, every stage), each time on the same ``Mesh``
as a session does after every stroke (``--fresh``: a new one each time, so the
mesh's own caches are built again).  Each build runs in a worker
process; with ``--baseline REV`` a second worker runs the same builds with the
code of git revision ``REV`` (``git archive``, into a temporary folder), the
two taking turns build by build, so both see the same load of the machine
(``--baseline FOLDER``: the code of another checkout, for a value that is no git
revision).
Printed per model and style, and over all builds: the median wall and CPU
seconds (``time.process_time``) of each version and each stage's median wall
seconds; and the ratios of the medians, new over baseline, per model and style and over
all.  Run with ``OPENBLAS_NUM_THREADS=1`` where timing is the point (the machine is
shared).

Goal: the build under 0.5 s at 20k faces.

``--pieces N ...`` adds to each model N small closed icospheres (80 faces, radius
2-4 % of the model's diagonal) at random in its box, overlapping each other and
the model (a heap of pieces, as a file may claim): each N a row (0: none), with
``--fresh`` to count the pieces' first use (which of them lie under the skin is
cached on the mesh).  Their build should grow with N in proportion, no faster.

    python benchmarks/bench_build.py [--runs 5] [--models 2982 1347 8184]
        [--styles careful taps] [--pieces 0 1000 3000] [--baseline main]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
STAGES = ("sketch", "segmentation", "skeleton", "edits", "skinning")


def with_pieces(mesh, n: int):
    """The mesh and ``n`` overlapping closed icospheres at random in its box (seed 0)."""
    import numpy as np
    import trimesh

    from skeletor_core.types import Mesh

    if n == 0:
        return mesh
    rng = np.random.default_rng(0)
    lo, hi = mesh.bounds
    ico = trimesh.creation.icosphere(1, 1.0)
    size = np.linalg.norm(hi - lo) * 0.03 * (0.7 + 0.6 * rng.random(n))
    centre = lo + rng.random((n, 3)) * (hi - lo)
    v = np.asarray(ico.vertices)[None] * size[:, None, None] + centre[:, None]
    f = np.asarray(ico.faces)[None] + mesh.n_vertices + len(ico.vertices) * np.arange(n)[:, None, None]
    return Mesh(np.vstack([mesh.vertices, v.reshape(-1, 3)]), np.vstack([mesh.faces, f.reshape(-1, 3)]))


def worker(fresh: bool) -> None:
    """Build on request: a line ``MODEL STYLE PIECES`` in, one JSON line of timings out."""
    import numpy as np
    import trimesh

    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig
    from skeletor_core.types import Mesh

    cache = {}
    for line in sys.stdin:
        model, style, pieces = line.split()
        if (model, style, pieces) not in cache:
            m = load_mesh(SHARED / "rignet" / f"{model}_remesh.obj")
            v, f = trimesh.remesh.subdivide(np.asarray(m.vertices), np.asarray(m.faces))
            session = read_sketch(SHARED / "rignet" / "sketches" / f"{model}.{style}.sketch.json")
            cache[model, style, pieces] = (with_pieces(Mesh(v, f), int(pieces)), session)
            rig(cache[model, style, pieces][0], session)  # warm the imports and the caches
        mesh, session = cache[model, style, pieces]
        if fresh:  # no cache of the mesh's own: count the ray engine's build too
            mesh = Mesh(mesh.vertices, mesh.faces)
        t, c = time.perf_counter(), time.process_time()
        res = rig(mesh, session)
        out = {"wall": time.perf_counter() - t, "cpu": time.process_time() - c,
               "faces": mesh.n_faces, **res.timings_s}
        print(json.dumps(out), flush=True)


class Worker:
    def __init__(self, tree: Path, fresh: bool):
        env = dict(os.environ, PYTHONPATH=f"{tree}{os.pathsep}{tree / 'app'}")
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker"] + ["--fresh"] * fresh
        self.proc = subprocess.Popen(cmd,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env, cwd=tree)

    def build(self, model: str, style: str, pieces: int = 0) -> dict:
        self.proc.stdin.write(f"{model} {style} {pieces}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            sys.exit(f"a worker stopped on {model} {style}")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _row(label: str, rows: list) -> str:
    med = {k: statistics.median(r.get(k, 0.0) for r in rows) for k in ("wall", "cpu", *STAGES)}
    stages = " ".join(f"{med[s]:6.3f}" for s in STAGES)
    return f"{label:<30s} | {med['wall']:6.3f} {med['cpu']:6.3f} | {stages}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--models", nargs="+", default=["2982", "1347", "8184"])
    ap.add_argument("--styles", nargs="+", default=["careful", "taps"])
    ap.add_argument("--pieces", nargs="+", type=int, default=[0],
                    help="rows with this many overlapping closed pieces added (0: none)")
    ap.add_argument("--baseline", metavar="REV",
                    help="a git revision to time beside, or a folder holding another checkout")
    ap.add_argument("--fresh", action="store_true",
                    help="a new Mesh per build (no cached adjacency, ray engine, symmetry "
                         "plane); by default every build reuses one, as a session does")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.fresh)
    if args.runs < 1:
        sys.exit("--runs must be at least 1")
    jobs = [(m, s, n) for m in args.models for s in args.styles for n in args.pieces]
    for m, s, _ in jobs:
        for p in (SHARED / "rignet" / f"{m}_remesh.obj",
                  SHARED / "rignet" / "sketches" / f"{m}.{s}.sketch.json"):
            if not p.exists():
                sys.exit(f"shared data not found: {p}")
    with tempfile.TemporaryDirectory() as tmp:
        versions = {"new": Worker(ROOT, args.fresh)}
        # a git revision first: "main" must not pick a folder of that name in the cwd
        is_rev = args.baseline and subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet",
             f"{args.baseline}^{{commit}}"], capture_output=True).returncode == 0
        if args.baseline and not is_rev and Path(args.baseline).is_dir():
            versions["baseline"] = Worker(Path(args.baseline).resolve(), args.fresh)
        elif args.baseline:
            tree = Path(tmp) / "baseline"
            tree.mkdir()
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline],
                                     capture_output=True)
            if archive.returncode:
                sys.exit(f"--baseline: git archive {args.baseline} failed: "
                         f"{archive.stderr.decode().strip()}")
            subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
            versions["baseline"] = Worker(tree, args.fresh)
        rows = {(v, j): [] for v in versions for j in jobs}
        for _ in range(args.runs):
            for j in jobs:
                for v, w in versions.items():  # turn by turn: the same load for both
                    rows[v, j].append(w.build(*j))
        for w in versions.values():
            w.close()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"median of {args.runs} builds per model and style"
          f"{', a new Mesh each' if args.fresh else ', one Mesh per model'}; load {load:.1f}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    print(f"{'model style (faces)':<30s} | {'wall s':>6s} {'cpu s':>6s} | "
          + " ".join(f"{s[:6]:>6s}" for s in STAGES))
    for j in jobs:
        for v in versions:
            faces = rows[v, j][0]["faces"]
            print(_row(f"{j[0]} {j[1]}{f' +{j[2]}' if j[2] else ''} ({faces}) "
                       f"{v if args.baseline else ''}", rows[v, j]))
        if args.baseline:
            med = {k: [statistics.median(r[k] for r in rows[v, j]) for v in versions]
                   for k in ("wall", "cpu")}
            print(f"{'':<30s} | new / baseline wall {med['wall'][0] / med['wall'][1]:.2f}, "
                  f"cpu {med['cpu'][0] / med['cpu'][1]:.2f}")
    for v in versions:
        print(_row(f"all {v}", [r for j in jobs for r in rows[v, j]]))
    if args.baseline:
        def med(v, k):
            return statistics.median(r[k] for j in jobs for r in rows[v, j])
        print(f"new / baseline: wall {med('new', 'wall') / med('baseline', 'wall'):.2f}, "
              f"cpu {med('new', 'cpu') / med('baseline', 'cpu'):.2f}")


if __name__ == "__main__":
    main()
