"""Benchmark: the sketch stage on sessions of many strokes (issue 14: it was quadratic).

Jittered copies (a few pixels of offset and noise) of the bundled mannequin's
ten strokes, N of them, analysed whole as ``skeletor-rig`` does
(``analyse_sketch``: projection, grouping, merging).  Prints per N the wall
and CPU time, the CPU time per stroke against the smallest N's (the same run,
so the shared machine's load cancels out), the pair tests made
(``same_group`` calls) and the peak memory.

Run from the project root:
    python benchmarks/sketch_scaling.py [--counts 100 500 2000 10000]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.sketch import analyse_sketch, clustering, prepare_mesh  # noqa: E402
from skeletor_core.types import Stroke  # noqa: E402


def jittered(strokes, n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        s = strokes[i % len(strokes)]
        pts = s.points + rng.normal(0, 4, 2) + rng.normal(0, 1, s.points.shape)
        out.append(Stroke(s.camera, pts))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[100, 500, 2000])
    args = ap.parse_args(argv)
    mesh = load_mesh(ROOT / "resources" / "mannequin.obj")
    session = read_sketch(ROOT / "resources" / "mannequin.sketch.json")
    prepare_mesh(mesh)
    calls = []
    real = clustering.same_group

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    clustering.same_group = counting
    base = None
    print(f"{'strokes':>8} {'wall s':>8} {'CPU s':>8} {'CPU ms/stroke':>14} {'x first':>8} "
          f"{'pair tests':>11} {'ref bones':>10} {'peak MB':>8}")
    for n in args.counts:
        strokes = jittered(session.strokes, n)
        clustering.clear_pair_memo(mesh)
        calls.clear()
        wall, cpu = time.perf_counter(), time.process_time()
        a = analyse_sketch(mesh, strokes)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        per = cpu / n
        base = base or per
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"{n:8d} {wall:8.1f} {cpu:8.1f} {per * 1000:14.1f} {per / base:8.2f} "
              f"{len(calls):11d} {len(a.reference_bones):10d} {peak:8.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
