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

Baseline (``--baseline FILE``, another version of ``skeletor_core/symmetry.py``,
e.g. ``git show main:skeletor_core/symmetry.py > /tmp/old.py``): timed in the same
runs, one after the other, with the ratio of the CPU times; and for every mesh
whether it finds the same plane, or the angle between the normals and the
offset difference (percent of the diagonal).

    python benchmarks/bench_symmetry.py [--runs 9] [--no-models] [--no-psb] [--profile]
                                        [--baseline FILE]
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


def load_baseline(path: Path):
    """The module in ``path`` (a version of symmetry.py), importable beside the current one."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("skeletor_core._symmetry_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def same_plane(a, b, scale: float) -> str:
    """'same' when both are the same plane bit for bit, else how far apart they are."""
    if a is None or b is None:
        return "same" if a is b else f"DIFFERS: {a} against {b}"
    fields = ("normal", "point", "confidence", "residual")
    if all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields):
        return "same"
    dot = float(a.normal @ b.normal)
    angle = np.degrees(np.arccos(min(1.0, abs(dot))))
    shift = abs(a.offset - np.sign(dot) * b.offset) / scale * 100
    return (f"DIFFERS: {angle:.4f} deg, offset {shift:.4f} % of the diagonal, confidence "
            f"{a.confidence:.4f} against {b.confidence:.4f}")


def timing(runs: int, baseline=None) -> None:
    meshes = [("mannequin", load_mesh(ROOT / "resources" / "mannequin.obj"))]
    base = SHARED / "rignet" / "2982_remesh.obj"
    if base.exists():
        m = load_mesh(base)
        once = subdivide(m)
        meshes += [("2982 x4", once), ("2982 x16", subdivide(once))]
    versions = [("", find_symmetry_plane)]
    if baseline is not None:
        versions.append(("baseline", baseline.find_symmetry_plane))
    width = 21 if baseline is not None else 12
    print(f"{'mesh':{width}s} {'faces':>7s} {'wall ms':>8s} {'cpu ms':>7s} {'min ms':>7s}  load")
    for name, mesh in meshes:
        found = [find(Mesh(mesh.vertices, mesh.faces)) for _, find in versions]  # warm imports
        wall = {tag: [] for tag, _ in versions}
        cpu = {tag: [] for tag, _ in versions}
        for _ in range(runs):
            for tag, find in versions:
                fresh = Mesh(mesh.vertices, mesh.faces)
                t0, c0 = time.perf_counter(), time.process_time()
                find(fresh)
                wall[tag].append(time.perf_counter() - t0)
                cpu[tag].append(time.process_time() - c0)
        load = os.getloadavg()[0]
        for tag, _ in versions:
            label = f"{name} {tag}".strip()
            print(f"{label:{width}s} {mesh.n_faces:7d} {1e3 * statistics.median(wall[tag]):8.1f} "
                  f"{1e3 * statistics.median(cpu[tag]):7.1f} {1e3 * min(wall[tag]):7.1f}  "
                  f"{load:.1f}")
        if baseline is not None:
            ratio = statistics.median(cpu[""]) / statistics.median(cpu["baseline"])
            print(f"{'':{width}s} cpu / baseline's {ratio:.2f}; plane: "
                  f"{same_plane(*found, mesh.scale)}")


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


def planes(psb: bool, baseline=None) -> None:
    p = Params()
    loose = dataclasses.replace(p, symmetry=dataclasses.replace(p.symmetry, min_confidence=0.0))
    print(f"\n{'model':12s} {'faces':>6s}  {'plane normal':24s} {'conf':>5s} {'resid %':>7s}"
          f"  {'skeleton mirror % (mean / max)'}")
    found = 0
    differs = []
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
        if baseline is not None:
            # a mesh of its own: the planes are cached on the mesh
            fresh = Mesh(mesh.vertices, mesh.faces)
            ours, theirs = plane, baseline.find_symmetry_plane(fresh)
            if ours is None and theirs is None:  # neither accepts one: their best ones
                ours, theirs = best, baseline.find_symmetry_plane(fresh, loose)
            change = same_plane(ours, theirs, mesh.scale)
            if change != "same":
                differs.append(name)
            print(f"{'':12s} baseline: {change}")
    print(f"\nplane found on {found} models; min_confidence = {p.symmetry.min_confidence}")
    if baseline is not None:
        print(f"baseline: {len(differs)} models find another plane {differs}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--no-models", action="store_true", help="timing only")
    ap.add_argument("--no-psb", action="store_true", help="leave out the 35 PSB meshes")
    ap.add_argument("--profile", action="store_true",
                    help="also where the time goes (k-d queries, cProfile's top functions)")
    ap.add_argument("--baseline", type=Path, metavar="FILE",
                    help="another symmetry.py to time and compare planes against")
    args = ap.parse_args(argv)
    baseline = load_baseline(args.baseline) if args.baseline else None
    timing(args.runs, baseline)
    if args.profile:
        profile(args.runs)
    if not args.no_models:
        planes(not args.no_psb, baseline)


if __name__ == "__main__":
    main()
