"""Speed of segmentation alone, at about 5k, 20k and 80k faces with 15 parts.

The model is the bundled mannequin's generator (``tools/make_mannequin.py``)
contoured coarsely (about 5k faces) and subdivided (each triangle into four)
to 20k and 80k faces, plus the bundled 20k-face mannequin itself.  Fifteen
reference bones (pelvis, chest, head, upper arms, forearms, hands, thighs,
shins, feet) with the seed triangles a front-view stroke over each would hit.

For each size: the median over several runs of ``segment`` on a fresh mesh
(nothing cached: adjacency, normals and centroids computed inside) and on a
warm one (the mesh's cached quantities already computed, as in the pipeline),
in wall-clock seconds and in this process's CPU seconds (the machine may be
shared), split into the static precomputation, the region growing and the
boundaries (wall-clock); and the growth of the CPU cost against F log F.

Run from the project root::

    python benchmarks/bench_segmentation.py [--runs 7]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh  # noqa: E402
from skeletor_core.params import Params  # noqa: E402
from skeletor_core.segmentation import find_boundaries, segment  # noqa: E402
from skeletor_core.segmentation.growing import grow_regions  # noqa: E402
from skeletor_core.segmentation.segment import metric_costs, prepare, resolve_seeds  # noqa: E402
from skeletor_core.types import Mesh, ReferenceBone  # noqa: E402


def _mannequin_module():
    spec = importlib.util.spec_from_file_location("make_mannequin",
                                                  ROOT / "tools" / "make_mannequin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bone_polylines(mm) -> list:
    polys = [[(0.0, 0.88, 0.0), (0.0, 1.12, 0.0)], [(0.0, 1.16, 0.0), (0.0, 1.40, 0.0)],
             [(0.0, 1.46, 0.0), (0.0, 1.74, 0.0)]]
    for side in (1.0, -1.0):
        sh, elbow, wrist, tip = mm._arm(side)
        polys += [[sh, elbow], [elbow, wrist], [wrist, tip]]
        hip, knee, ankle, toe = mm._leg(side)
        polys += [[hip, knee], [knee, ankle], [ankle, toe]]
    return [np.asarray(p, float) for p in polys]


def stroke_bone(mesh: Mesh, a, b, band: float) -> ReferenceBone:
    """The bone a..b with the seeds a front-view stroke over it would hit (near side)."""
    view = np.array([0.0, 0.0, -1.0])
    ab = b - a
    c = mesh.face_centroids
    t = ((c - a) @ ab) / (ab @ ab)
    lat = c - (a + np.clip(t, 0, 1)[:, None] * ab)
    lat -= np.outer(lat @ view, view)
    ok = (t >= 0) & (t <= 1) & (np.linalg.norm(lat, axis=1) < band) & (mesh.face_normals @ view < 0)
    if not ok.any():  # a bone seen end-on (the feet): the faces nearest its line
        ok = np.linalg.norm(lat, axis=1) < np.partition(np.linalg.norm(lat, axis=1), 20)[20]
        ok &= (t >= -0.2) & (t <= 1.2)
    return ReferenceBone(a + np.linspace(0, 1, 30)[:, None] * ab, np.flatnonzero(ok))


def subdivide(mesh: Mesh) -> Mesh:
    import trimesh

    v, f = trimesh.remesh.subdivide(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return Mesh(v, f)


def fresh(mesh: Mesh) -> Mesh:
    return Mesh(mesh.vertices, mesh.faces)


def time_it(fn, runs: int, clock=time.perf_counter) -> float:
    """Median over ``runs`` calls, by ``clock``."""
    out = []
    for _ in range(runs):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return float(np.median(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args(argv)
    mm = _mannequin_module()
    base = mm.make_mesh(resolution=0.032)
    meshes = [("mannequin/5k", base)]
    meshes.append(("mannequin/20k (subdivided)", subdivide(base)))
    meshes.append(("mannequin/80k (subdivided)", subdivide(meshes[-1][1])))
    meshes.append(("mannequin.obj (bundled)", load_mesh(ROOT / "resources" / "mannequin.obj")))
    polys = bone_polylines(mm)
    params = Params()
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(wall-clock figures grow with other processes; cpu s is this process alone)")
    print(f"{'mesh':28s}{'faces':>8s}{'parts':>6s}{'cold s':>9s}{'warm s':>9s}{'cpu s':>9s}"
          f"{'static':>9s}{'growing':>9s}{'bounds':>9s}{'us/face':>9s}{'/FlogF':>9s}")
    rows = []
    for name, mesh in meshes:
        bones = [stroke_bone(mesh, p[0], p[-1], 0.01 * mesh.scale) for p in polys]
        seg = segment(mesh, bones, params)
        assert seg.face_labels.min() >= 0
        cold = time_it(lambda: segment(fresh(mesh), bones, params), args.runs)
        warm = time_it(lambda: segment(mesh, bones, params), args.runs)
        cpu = time_it(lambda: segment(mesh, bones, params), args.runs, time.process_time)
        inputs = prepare(mesh, bones, params)
        t_static = time_it(lambda: (prepare(mesh, bones, params),
                                    metric_costs(mesh, inputs, params)), args.runs)
        seeds = resolve_seeds(mesh, bones, inputs.distance)
        pair, face, w = metric_costs(mesh, inputs, params)
        t_grow = time_it(lambda: grow_regions(mesh, seeds, inputs.indptr, inputs.indices,
                                              pair, face, w), args.runs)
        t_bound = time_it(lambda: find_boundaries(mesh, seg.face_labels), args.runs)
        F = mesh.n_faces
        rows.append((F, cpu))
        print(f"{name:28s}{F:8d}{len(bones):6d}{cold:9.3f}{warm:9.3f}{cpu:9.3f}{t_static:9.3f}"
              f"{t_grow:9.3f}{t_bound:9.3f}{cpu / F * 1e6:9.2f}{cpu / (F * np.log(F)) * 1e6:9.3f}",
              flush=True)
    (f0, t0), (f1, t1), (f2, t2) = rows[:3]
    print()
    print("growth (cpu s):")
    print(f"  5k->20k: time x{t1 / t0:.2f} for faces x{f1 / f0:.2f} "
          f"(F log F predicts x{f1 * np.log(f1) / (f0 * np.log(f0)):.2f})")
    print(f"  20k->80k: time x{t2 / t1:.2f} for faces x{f2 / f1:.2f} "
          f"(F log F predicts x{f2 * np.log(f2) / (f1 * np.log(f1)):.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
