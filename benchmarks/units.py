"""Benchmark: the bundled mannequin rigged in other units (issue 14: microns gave no hit).

The mesh and the session's cameras are scaled by each factor (and moved by
(3, -2, 1) times it), rigged whole, and compared with the rig at scale 1:
parts, the share of faces with the same label, joints (moved back, as a
fraction of the bounding-box diagonal) and skin weights.

Run from the project root:  python benchmarks/units.py [--scales 1e-9 1e-6 1e-3 1e3 1e6]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from skeletor_core.errors import SkeletorError  # noqa: E402
from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.pipeline import rig  # noqa: E402
from skeletor_core.types import SketchSession, Stroke  # noqa: E402

OFFSET = np.array([3.0, -2.0, 1.0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", type=float, nargs="+",
                    default=[1e-30, 1e-9, 1e-6, 1e-3, 1e3, 1e6, 1e30])
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    mesh = load_mesh(ROOT / "resources" / "mannequin.obj")
    session = read_sketch(ROOT / "resources" / "mannequin.sketch.json")
    ref = rig(mesh, session)
    print(f"{'scale':>8} {'parts':>6} {'same labels':>12} {'joints':>8} "
          f"{'joint offset':>13} {'weight diff':>12} {'s':>6}")
    for k in args.scales:
        mk = mesh.transformed(k, OFFSET * k)
        sk = SketchSession(tuple(Stroke(s.camera.transformed(k, OFFSET * k), s.points)
                                 for s in session.strokes))
        t = time.perf_counter()
        try:
            r = rig(mk, sk)
        except SkeletorError as exc:
            print(f"{k:8g}  {exc}")
            continue
        same = float(np.mean(r.segmentation.face_labels == ref.segmentation.face_labels))
        if r.skeleton.n_joints == ref.skeleton.n_joints:
            off = np.abs((r.skeleton.positions - OFFSET * k) / k
                         - ref.skeleton.positions).max() / mesh.scale
            dw = np.abs(r.weights.weights - ref.weights.weights).max()
        else:
            off = dw = float("nan")
        print(f"{k:8g} {r.segmentation.count:6d} {same:12.4f} {r.skeleton.n_joints:8d} "
              f"{off:13.2e} {dw:12.2e} {time.perf_counter() - t:6.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
