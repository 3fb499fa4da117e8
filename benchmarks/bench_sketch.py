"""Benchmark: sketch analysis (projection + clustering) per stroke, as the app runs it.

The app projects each new stroke once (``project_stroke``) and re-clusters all
sketched bones after every stroke (``cluster_bones``).  This script replays a
20-stroke session on one shared model (RigNet 2982, 5.6k faces) subdivided to
about 22k and 90k faces, and prints, per mesh size, the median over several
runs of the per-stroke time (projection + clustering), its worst stroke, and
the CPU time of that worst stroke (the machine may be shared), the one-off cost of preparing the mesh (ray-engine build, face adjacency:
``prepare_mesh``, otherwise paid by the first stroke),
the median projection and clustering time per stroke, and the time to
cluster the whole session's bones from scratch (what the headless rigger
does once).
It also times the ray queries of the whole session with trimesh's default
(pure numpy) engine against Embree once.

Run from the project root:  python benchmarks/bench_sketch.py [--runs 5]
Goal (issue 2): under 50 ms per stroke at 80k faces.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from skeletor_core.geometry.polylines import resample  # noqa: E402
from skeletor_core.geometry.surface import surface_hits  # noqa: E402
from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.params import Params  # noqa: E402
from skeletor_core.sketch import cluster_bones, prepare_mesh, project_stroke  # noqa: E402
from skeletor_core.sketch.clustering import clear_pair_memo  # noqa: E402
from skeletor_core.types import Mesh  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"


def subdivided(mesh: Mesh, times: int) -> Mesh:
    import trimesh

    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    for _ in range(times):
        v, f = trimesh.remesh.subdivide(v, f)
    return Mesh(v, f)


def session_strokes():
    """The careful session of 2982 (19 strokes, one per bone) and one duplicate.

    The duplicate is the messy session's redraw of a hind-leg chain from a
    view 25-60 degrees away, the costliest kind of stroke for the clustering
    (it overlaps several bones, each tested for locality at three stations).
    """
    careful = read_sketch(SHARED / "rignet" / "sketches" / "2982.careful.sketch.json").strokes
    messy = read_sketch(SHARED / "rignet" / "sketches" / "2982.messy.sketch.json").strokes
    return tuple(careful) + tuple(messy[2:3])  # 19 careful strokes and one duplicate: 20


def replay(mesh: Mesh, strokes, params: Params):
    """Seconds per stroke (projection + clustering of all bones so far), wall and CPU.

    Starts with no remembered pair verdicts, as a fresh session in the app.
    """
    clear_pair_memo(mesh)
    bones, per_stroke, cpu = [], [], []
    for i, s in enumerate(strokes):
        t0, c0 = time.perf_counter(), time.process_time()
        bones.extend(project_stroke(mesh, s, params, stroke_index=i))
        refs = cluster_bones(mesh, bones, params)
        per_stroke.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return per_stroke, cpu, len(bones), len(refs)


def parts(mesh: Mesh, strokes, params: Params):
    """Per-stroke projection and clustering times, and one clustering from scratch."""
    clear_pair_memo(mesh)
    bones, tp, tc = [], [], []
    for i, s in enumerate(strokes):
        t = time.perf_counter()
        bones.extend(project_stroke(mesh, s, params, stroke_index=i))
        tp.append(time.perf_counter() - t)
        t = time.perf_counter()
        cluster_bones(mesh, bones, params)
        tc.append(time.perf_counter() - t)
    clear_pair_memo(mesh)
    t = time.perf_counter()
    cluster_bones(mesh, bones, params)
    return tp, tc, time.perf_counter() - t


def ms(seconds: float) -> float:
    return seconds * 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    path = SHARED / "rignet" / "2982_remesh.obj"
    if not path.exists():
        print(f"shared data not found at {path}")
        return 1
    base = load_mesh(path)
    strokes = session_strokes()
    params = Params()
    print(f"session: {len(strokes)} strokes on {path.name} and its subdivisions; "
          f"median of {args.runs} runs")
    print(f"{'faces':>7} {'prepare':>10} {'median/stroke':>14} {'worst stroke':>13} "
          f"{'(CPU)':>8} {'project':>8} {'cluster':>8} {'full cluster':>12} {'bones':>6} "
          f"{'refs':>5}")
    for times in (0, 1, 2):
        mesh = subdivided(base, times)
        t0 = time.perf_counter()
        prepare_mesh(mesh)  # Embree scene, adjacency, cross-section arrays
        cold = time.perf_counter() - t0
        medians, worsts, worst_cpu, proj, clus, full = [], [], [], [], [], []
        for _ in range(args.runs):
            per, cpu, nb, nr = replay(mesh, strokes, params)
            medians.append(statistics.median(per))
            worsts.append(max(per))
            worst_cpu.append(max(cpu))
            tp, tc, tf = parts(mesh, strokes, params)
            proj.append(statistics.median(tp))
            clus.append(statistics.median(tc))
            full.append(tf)
        med = statistics.median
        print(f"{mesh.n_faces:>7} {ms(cold):>7.0f} ms {ms(med(medians)):>11.1f} ms "
              f"{ms(med(worsts)):>10.1f} ms {ms(med(worst_cpu)):>5.1f} ms "
              f"{ms(med(proj)):>5.1f} ms {ms(med(clus)):>5.1f} ms "
              f"{ms(med(full)):>9.0f} ms {nb:>6} {nr:>5}")

    # ray engines: every ray of the session, all hits, Embree vs trimesh's default
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    mesh = subdivided(base, 2)
    rays = [s.camera.rays(resample(s.points, params.projection.max_screen_step))
            for s in strokes]
    engines = {"embree": mesh.trimesh().ray,
               "default": RayMeshIntersector(trimesh.Trimesh(mesh.vertices, mesh.faces,
                                                             process=False))}
    times_ = {}
    for name, engine in engines.items():
        surface_hits(mesh, *rays[0], engine=engine)  # build
        t = time.perf_counter()
        for o, d in rays:
            surface_hits(mesh, o, d, engine=engine)
        times_[name] = time.perf_counter() - t
    n_rays = sum(len(o) for o, _ in rays)
    print(f"ray queries, {n_rays} rays, all hits, {mesh.n_faces} faces: embree "
          f"{times_['embree'] * 1e3:.1f} ms, default {times_['default'] * 1e3:.1f} ms "
          f"({times_['default'] / times_['embree']:.0f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
