"""Per-frame cost of posing: pose update + LBS + Laplacian solve (issue 5).

Goal: under 33 ms per frame at about 20k vertices (30 frames per second) and
the factorisation under 1 s there.  The meshes are tubes of about 5k, 20k and
80k vertices with a joint chain on their axis and weights blending over one
radius at the elbow; a frame drags the tip to a new angle (as the mouse
would), computes LBS and solves the factored system, for each solver backend
installed.  A last row does the same on the bundled mannequin (about 10k
vertices) with the rig the pipeline builds from its sketch session, at a knee.

Run: ``python benchmarks/bench_deform.py [--set rotation_iterations=1]
[--backends cholmod]`` (medians of repeated runs).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from pathlib import Path  # noqa: E402

ROOT_PATH = Path(ROOT)

from tests import shapes  # noqa: E402
from skeletor_core.deform import LaplacianDeformer, drag, linear_blend_skinning  # noqa: E402
from skeletor_core.deform.solvers import available_backends  # noqa: E402
from tests.core.deform.conftest import bend_target, tube_rig  # noqa: E402

SIZES = {"5k": (48, 0.02), "20k": (96, 0.01), "80k": (192, 0.005)}


def make_rig(sections, step):
    mesh = shapes.tube([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], 0.15, sections=sections,
                       ring_step=step)
    return tube_rig(mesh=mesh)


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="change a deform parameter, e.g. --set rotation_iterations=1")
    ap.add_argument("--backends", default="",
                    help="comma-separated solver backends (default: every one installed)")
    args = ap.parse_args(argv)
    from skeletor_core.cli import parse_settings

    # NAME=VALUE of the deform group, parsed as skeletor-rig --set parses it
    params = parse_settings([s if "." in s.split("=", 1)[0] else f"deform.{s}"
                             for s in args.set])
    backends = [b for b in available_backends()
                if not args.backends or b in args.backends.split(",")]
    return params, backends


def main(base, backends):
    print(f"solver backends installed: {', '.join(backends)}")
    print(f"{'mesh':>5} {'vertices':>8} {'ROI':>6} {'backend':>9} {'factor ms':>9} "
          f"{'frame ms':>8} {'LBS-only ms':>11}")
    for name, (sections, step) in SIZES.items():
        rig = make_rig(sections, step)
        sk = rig.skeleton
        angles = np.linspace(10, 140, 25)
        targets = [bend_target(rig, a) for a in angles]
        lbs_ms = 1e3 * median_time(lambda rig=rig, sk=sk, t=targets[5]: linear_blend_skinning(
            rig.mesh.vertices, sk, rig.weights, drag(sk, None, rig.tip, t)), 10)
        for backend in backends:
            p = dataclasses.replace(base, deform=dataclasses.replace(base.deform, solver=backend))
            d = LaplacianDeformer(rig.mesh, sk, rig.weights, p)
            factor = median_time(lambda d=d, tip=rig.tip: d.select(tip), 3)
            d.deform(drag(sk, None, rig.tip, targets[0]))  # warm up
            frames = []
            for t in targets:
                t0 = time.perf_counter()
                d.deform(drag(sk, None, rig.tip, t))
                frames.append(time.perf_counter() - t0)
            print(f"{name:>5} {rig.mesh.n_vertices:>8} {len(d.roi):>6} {backend:>9} "
                  f"{1e3 * factor:>9.1f} {1e3 * np.median(frames):>8.1f} {lbs_ms:>11.1f}")


def mannequin_row(base, backends):
    """The bundled mannequin with the rig the pipeline builds from its session: a knee."""
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    res = ROOT_PATH / "resources"
    mesh = load_mesh(res / "mannequin.obj")
    result = rig(mesh, read_sketch(res / "mannequin.sketch.json"))
    sk = result.skeleton
    # the left leg's end joint: the lowest end on the +x side
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end" and sk.positions[j, 0] > 0]
    tip = min(ends, key=lambda j: sk.positions[j, 1])
    from skeletor_core.deform.pose import drag_pivot
    from scipy.spatial.transform import Rotation

    knee = drag_pivot(sk, tip)
    d0 = sk.positions[tip] - sk.positions[knee]
    targets = [sk.positions[knee] + Rotation.from_rotvec([np.radians(a), 0, 0]).apply(d0)
               for a in np.linspace(10, 140, 25)]
    for backend in backends:
        p = dataclasses.replace(base, deform=dataclasses.replace(base.deform, solver=backend))
        d = LaplacianDeformer(mesh, sk, result.weights, p)
        factor = median_time(lambda d=d: d.select(tip), 3)
        d.deform(drag(sk, None, tip, targets[0]))
        frames = []
        for t in targets:
            t0 = time.perf_counter()
            d.deform(drag(sk, None, tip, t))
            frames.append(time.perf_counter() - t0)
        print(f"{'mann.':>5} {mesh.n_vertices:>8} {len(d.roi):>6} {backend:>9} "
              f"{1e3 * factor:>9.1f} {1e3 * np.median(frames):>8.1f} {'':>11}")


if __name__ == "__main__":
    params, backends = parse()
    main(params, backends)
    mannequin_row(params, backends)
