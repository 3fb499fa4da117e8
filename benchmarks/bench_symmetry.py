"""The mesh's mirror plane (issue 16): its speed at 20k and 90k faces, and what it finds on
every shared model.

Speed: ``find_symmetry_plane`` on a fresh mesh each run (no cache; the face
areas and normals it needs are computed inside the timing) for the bundled
mannequin (20k faces) and the shared RigNet model 2982 subdivided to about 22k
and 90k faces; the median over runs of the wall and CPU time, beside the
machine's load (the machine is shared).  Goal: <= 50 ms at 20k faces.

Planes: every shared model (RigNet, rigged, classic, textured, PSB) and the
mannequin: the plane found (or none), its confidence and residual, the best
plane's confidence where none is accepted, and, where the model has an artist
skeleton, how well that skeleton mirrors onto itself across the plane: each
artist joint reflected, its distance to the nearest artist joint, the mean and
the largest in percent of the bounding-box diagonal (a left-right symmetric
skeleton gives under 2 %).

Profile (``--profile``): where the time of one plane goes on the mannequin, the
k-d tree queries (their share of the CPU time and how many points) and cProfile's
top functions by own time, over the runs.

    python benchmarks/bench_symmetry.py [--runs 9] [--no-models] [--no-psb] [--profile]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.rig_quality import load_rignet_rig, load_tgf  # noqa: E402
from skeletor_core.io import load_mesh  # noqa: E402
from skeletor_core.params import Params  # noqa: E402
from skeletor_core.symmetry import find_symmetry_plane  # noqa: E402
from skeletor_core.types import Mesh  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
RIGNET_IDS = ("11814", "1347", "15930", "17364", "2982", "8184", "8330", "9000")


def subdivide(mesh: Mesh) -> Mesh:
    import trimesh

    v, f = trimesh.remesh.subdivide(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return Mesh(v, f)


def timing(runs: int) -> None:
    meshes = [("mannequin", load_mesh(ROOT / "resources" / "mannequin.obj"))]
    base = SHARED / "rignet" / "2982_remesh.obj"
    if base.exists():
        m = load_mesh(base)
        once = subdivide(m)
        meshes += [("2982 x4", once), ("2982 x16", subdivide(once))]
    print(f"{'mesh':12s} {'faces':>7s} {'wall ms':>8s} {'cpu ms':>7s} {'min ms':>7s}  load")
    for name, mesh in meshes:
        find_symmetry_plane(Mesh(mesh.vertices, mesh.faces))  # warm imports
        wall, cpu = [], []
        for _ in range(runs):
            fresh = Mesh(mesh.vertices, mesh.faces)
            t0, c0 = time.perf_counter(), time.process_time()
            find_symmetry_plane(fresh)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        load = os.getloadavg()[0]
        print(f"{name:12s} {mesh.n_faces:7d} {1e3 * statistics.median(wall):8.1f} "
              f"{1e3 * statistics.median(cpu):7.1f} {1e3 * min(wall):7.1f}  {load:.1f}")


def profile(runs: int) -> None:
    import cProfile
    import pstats

    from skeletor_core import symmetry

    mesh = load_mesh(ROOT / "resources" / "mannequin.obj")
    queries = []  # (points, cpu seconds) of every k-d query

    class Timed(cKDTree):
        def query(self, x, *args, **kwargs):
            c0 = time.process_time()
            out = super().query(x, *args, **kwargs)
            queries.append((len(x), time.process_time() - c0))
            return out

    plain, symmetry.cKDTree = symmetry.cKDTree, Timed
    try:
        find_symmetry_plane(Mesh(mesh.vertices, mesh.faces))
        cpu, kd, points = [], [], []
        prof = cProfile.Profile()
        for _ in range(runs):
            queries.clear()
            fresh = Mesh(mesh.vertices, mesh.faces)
            c0 = time.process_time()
            prof.enable()
            find_symmetry_plane(fresh)
            prof.disable()
            cpu.append(time.process_time() - c0)
            kd.append(sum(t for _, t in queries))
            points.append(sum(n for n, _ in queries))
    finally:
        symmetry.cKDTree = plain
    print(f"\nprofile, mannequin {mesh.n_faces} faces, median of {runs} (cProfile on): CPU "
          f"{1e3 * statistics.median(cpu):.1f} ms, of which k-d queries "
          f"{1e3 * statistics.median(kd):.1f} ms ({len(queries)} queries, "
          f"{statistics.median(points):.0f} points)")
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)


def artist_skeleton(name: str):
    rig = SHARED / "rignet" / f"{name}_ori_rig.txt"
    if rig.exists():
        return load_rignet_rig(rig)[0]
    tgf = SHARED / "rigged" / f"{name}.tgf"
    if tgf.exists():
        return load_tgf(tgf)[0]
    return None


def shared_models(psb: bool):
    out = [(mid, SHARED / "rignet" / f"{mid}_remesh.obj") for mid in RIGNET_IDS]
    out += [(n, SHARED / "rigged" / f"{n}.obj") for n in ("hand", "elephant", "wolf")]
    out += [(p.stem, p) for p in sorted((SHARED / "classic").glob("*.*"))]
    out += [("Fox", SHARED / "textured" / "Fox.gltf")]
    out += [("mannequin", ROOT / "resources" / "mannequin.obj")]
    if psb:
        offs = sorted((SHARED / "psb").glob("*.off"), key=lambda p: int(p.stem))
        out += [(f"psb {p.stem}", p) for p in offs]
    return [(n, p) for n, p in out if p.exists()]


def planes(psb: bool) -> None:
    p = Params()
    loose = dataclasses.replace(p, symmetry=dataclasses.replace(p.symmetry, min_confidence=0.0))
    print(f"\n{'model':12s} {'faces':>6s}  {'plane normal':24s} {'conf':>5s} {'resid %':>7s}"
          f"  {'skeleton mirror % (mean / max)'}")
    found = 0
    for name, path in shared_models(psb):
        mesh = load_mesh(path)
        plane = find_symmetry_plane(mesh)
        best = plane or find_symmetry_plane(mesh, loose)
        joints = artist_skeleton(name)
        sk = ""
        if joints is not None and len(joints) > 1:
            d = cKDTree(joints).query(best.reflect(joints))[0] / mesh.scale * 100
            sk = f"{d.mean():5.2f} / {d.max():5.2f}"
        if plane is not None:
            found += 1
            normal = "[" + ", ".join(f"{x:+.3f}" for x in plane.normal) + "]"
            print(f"{name:12s} {mesh.n_faces:6d}  {normal:24s} {plane.confidence:5.3f} "
                  f"{100 * plane.residual:7.3f}  {sk}")
        else:
            print(f"{name:12s} {mesh.n_faces:6d}  {'none (best ' + f'{best.confidence:.3f})':24s}"
                  f" {'':5s} {'':7s}  {sk}")
    print(f"\nplane found on {found} models; min_confidence = {p.symmetry.min_confidence}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--no-models", action="store_true", help="timing only")
    ap.add_argument("--no-psb", action="store_true", help="leave out the 35 PSB meshes")
    ap.add_argument("--profile", action="store_true",
                    help="also where the time goes (k-d queries, cProfile's top functions)")
    args = ap.parse_args(argv)
    timing(args.runs)
    if args.profile:
        profile(args.runs)
    if not args.no_models:
        planes(not args.no_psb)


if __name__ == "__main__":
    main()
