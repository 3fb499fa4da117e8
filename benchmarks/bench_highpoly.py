"""High-poly models (issue 14): rig on a proxy, deliver at full resolution.

Four parts, each with its goal at about 1.3M faces:

* ``cli``: ``skeletor-rig MESH --sketch S --report R.json --out OUT.glb`` on
  geodesic icospheres of 1.31M faces (frequency 256, the 8-times subdivided
  icosahedron) and 2.62M faces (frequency 362), written as OBJ and as binary
  PLY: wall time, CPU time (user + system of the process) and peak memory
  (max RSS), today's method on the whole mesh (``--set
  proxy.max_faces=10000000``) against the proxy.  Goal: <= 20 s, <= 1.5 GB.
* ``app``: the session the app drives: stroke release to sketched bone
  (:meth:`Session.add_stroke`, projection and clustering, median over the
  strokes) and the build (:func:`rig` from the session's analysis, and the
  posing solver, as the app's worker thread does), on a shared model
  subdivided to about 1.4M faces; beside them, what projecting the strokes
  on the full mesh instead would cost (its ray engine and caches, and the
  projection alone).  Goals: <= 0.3 s and <= 5 s.
* ``pose``: a drag of a bone, frame by frame (deformation only, no
  rendering): LBS and LBS with the Laplacian correction of the proxy,
  median and worst frame, at about 0.7M and 1.3M vertices, as the app's
  drag runs them (the correction unchecked; the guard checks the pose once
  at the drag's end, timed beside).  Goal: <= 33 ms.
* ``quality``: the skeleton on every shared RigNet and rigged model against
  the artist's (``rig_quality.py``'s CD-J2J and CD-B2B), at the original
  resolution and subdivided to about 1M faces (every triangle into four, the
  shape unchanged), strokes projected on the proxy (what the rigger does)
  and, for comparison, on the full mesh; beside them the model subdivided
  only to about the proxy's size and rigged whole (resolution alone, no
  proxy).  Goal: within 5 % of the original.

The machine is shared: CPU seconds are what a quiet machine's wall time
would be for this (single-threaded) work, and are printed beside the wall
seconds.

    python benchmarks/bench_highpoly.py [--parts cli app pose quality]
                                        [--no-before] [--formats ply obj]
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from skeletor_core.types import Camera, Mesh, SketchSession, Stroke  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
MB = 1024 * 1024


# --------------------------------------------------------------------------- inputs


def geodesic_sphere(frequency: int) -> Mesh:
    """The unit geodesic icosphere of class I ``frequency``: ``20 frequency^2`` faces."""
    import trimesh

    ico = trimesh.creation.icosahedron()
    V, F = np.asarray(ico.vertices), np.asarray(ico.faces)
    n = int(frequency)
    ii, jj = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = ii + jj <= n
    i, j = ii[keep], jj[keep]
    k = n - i - j
    idx = -np.ones((n + 1, n + 1), np.int64)
    idx[i, j] = np.arange(len(i))
    up, dn = i + j < n, i + j < n - 1
    tri = np.concatenate([
        np.stack([idx[i[up], j[up]], idx[i[up] + 1, j[up]], idx[i[up], j[up] + 1]], 1),
        np.stack([idx[i[dn] + 1, j[dn]], idx[i[dn] + 1, j[dn] + 1], idx[i[dn], j[dn] + 1]], 1)])
    pts = np.concatenate([(k[:, None] * V[a] + i[:, None] * V[b] + j[:, None] * V[c]) / n
                          for a, b, c in F])
    faces = np.concatenate([tri + f * len(i) for f in range(len(F))])
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    _, first, inv = np.unique(np.round(pts * 1e9).astype(np.int64), axis=0, return_index=True,
                              return_inverse=True)
    pts, faces = pts[first], inv.ravel()[faces]
    t = pts[faces]
    flip = (np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * t.mean(axis=1)).sum(axis=1) < 0
    faces[flip] = faces[flip][:, ::-1]
    return Mesh(pts, faces)


def sphere_session() -> SketchSession:
    """A cross of four strokes over the front of the unit sphere."""
    cam = Camera(position=[0, 0, 5.0], focal_point=[0, 0, 0], view_up=[0, 1, 0],
                 parallel_projection=True, parallel_scale=1.2, window_size=(800, 600))

    def line(a, b, n=40):
        t = np.linspace(0, 1, n)[:, None]
        return np.asarray(a) * (1 - t) + np.asarray(b) * t

    return SketchSession(strokes=(Stroke(cam, line((400, 110), (400, 300))),
                                  Stroke(cam, line((400, 300), (400, 490))),
                                  Stroke(cam, line((210, 300), (395, 300))),
                                  Stroke(cam, line((405, 300), (590, 300)))))


def subdivided(mesh: Mesh, faces: int) -> Mesh:
    """``mesh`` with every triangle split into four until it has at least ~``faces``."""
    import trimesh

    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    while len(f) * 4 <= faces * 1.5:
        v, f = trimesh.remesh.subdivide(v, f)
    return Mesh(v, f)


def cpu() -> float:
    return time.process_time()


# --------------------------------------------------------------------------- cli


_RUN = ("import resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        "rc = subprocess.run(sys.argv[1:]).returncode\n"
        "wall = time.perf_counter() - t\n"
        "u = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "print(rc, wall, u.ru_utime + u.ru_stime, u.ru_maxrss)\n")


def run_cli(mesh_path, sketch_path, folder, extra=()):
    """(exit code, wall s, CPU s, peak MB, report) of one skeletor-rig run."""
    report = Path(folder) / "report.json"
    out = Path(folder) / "rigged.glb"
    for p in (report, out):
        if p.exists():
            p.unlink()
    cmd = [sys.executable, "-c", _RUN, sys.executable, "-m", "skeletor_studio.rig_cli",
           str(mesh_path), "--sketch", str(sketch_path), "--report", str(report),
           "--out", str(out), *extra]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    line = subprocess.run(cmd, capture_output=True, text=True, env=env,
                          check=False).stdout.split()
    rc, wall, cpu_s, rss = int(line[0]), float(line[1]), float(line[2]), int(line[3])
    data = json.loads(report.read_text()) if rc == 0 and report.exists() else {}
    return rc, wall, cpu_s, rss / 1024, data


def part_cli(args):
    from skeletor_core.io import write_sketch

    print("\n## skeletor-rig on geodesic icospheres (load + rig + export + report)\n")
    print("| faces | file | method | exit | wall s | CPU s | peak MB | joints | stages (wall s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        sketch = Path(tmp) / "sphere.sketch.json"
        write_sketch(sketch, sphere_session())
        for freq in (256, 362):
            mesh = geodesic_sphere(freq)
            for fmt in args.formats:
                path = Path(tmp) / f"sphere{freq}.{fmt}"
                if fmt == "obj":
                    from skeletor_core.io import save_mesh

                    save_mesh(path, mesh)
                else:
                    import trimesh

                    path.write_bytes(trimesh.Trimesh(np.asarray(mesh.vertices),
                                                     np.asarray(mesh.faces),
                                                     process=False).export(file_type="ply"))
                methods = [("proxy", ())]
                if args.before and fmt == args.formats[0]:
                    methods.insert(0, ("whole mesh (today)",
                                       ("--set", "proxy.max_faces=10000000")))
                for name, extra in methods:
                    rc, wall, cpu_s, mb, rep = run_cli(path, sketch, tmp, extra)
                    st = rep.get("timings_s", {})
                    stages = ", ".join(f"{k} {v:.1f}" for k, v in st.items() if k != "total")
                    print(f"| {mesh.n_faces:,} | {fmt} | {name} | {rc} | {wall:.1f} | {cpu_s:.1f}"
                          f" | {mb:.0f} | {len(rep.get('joints', []))} | {stages} |", flush=True)
                path.unlink()


# --------------------------------------------------------------------------- app


def part_app(args):
    from skeletor_core.deform.proxy import make_deformer
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig
    from skeletor_core.proxy import proxy_of
    from skeletor_core.session import Session
    from skeletor_core.sketch import prepare_mesh, project_stroke

    print("\n## The app's session on a shared model subdivided to ~1.4M faces\n")
    print("| model | faces | open: proxy s (CPU) | warm-up s (CPU) | stroke -> bone s median"
          " (max) | build s (CPU) | parts | joints | full mesh instead: warm-up s (CPU), "
          "projection s median |")
    print("|---|---|---|---|---|---|---|---|---|")
    for mid in args.app_models:
        mesh_path = SHARED / "rignet" / f"{mid}_remesh.obj"
        if not mesh_path.exists():
            print(f"| {mid} | shared data missing |")
            continue
        sketch = read_sketch(SHARED / "rignet" / "sketches" / f"{mid}.careful.sketch.json")
        mesh = subdivided(load_mesh(mesh_path), 1_000_000)
        c0, t0 = cpu(), time.perf_counter()
        proxy_of(mesh)                                  # the warm-up thread's first part
        proxy_wall, proxy_cpu = time.perf_counter() - t0, cpu() - c0
        session = Session(mesh)
        c0, t0 = cpu(), time.perf_counter()
        prepare_mesh(session.work_mesh)
        warm_wall, warm_cpu = time.perf_counter() - t0, cpu() - c0
        per_stroke = []
        for stroke in sketch.strokes:
            t0 = time.perf_counter()
            session.add_stroke(stroke)
            per_stroke.append(time.perf_counter() - t0)
        c0, t0 = cpu(), time.perf_counter()
        result = rig(mesh, session.sketch_session(), session.params, analysis=session.analysis)
        make_deformer(mesh, result, session.params)
        build_wall, build_cpu = time.perf_counter() - t0, cpu() - c0
        # the other choice: strokes projected on the full mesh (its own ray engine)
        c0, t0 = cpu(), time.perf_counter()
        prepare_mesh(mesh)
        full_wall, full_cpu = time.perf_counter() - t0, cpu() - c0
        per_full = []
        for i, stroke in enumerate(sketch.strokes):
            t0 = time.perf_counter()
            project_stroke(mesh, stroke, session.params, i)
            per_full.append(time.perf_counter() - t0)
        print(f"| {mid} | {mesh.n_faces:,} | {proxy_wall:.2f} ({proxy_cpu:.2f}) | "
              f"{warm_wall:.2f} ({warm_cpu:.2f}) | {statistics.median(per_stroke):.3f} "
              f"({max(per_stroke):.3f}) | {build_wall:.2f} ({build_cpu:.2f}) | "
              f"{result.segmentation.count} | {result.skeleton.n_joints} | "
              f"{full_wall:.2f} ({full_cpu:.2f}), {statistics.median(per_full):.3f} |",
              flush=True)


# --------------------------------------------------------------------------- pose


def _drag_frames(deformer, skeleton, joint, frames: int, method: str):
    """Per-frame seconds of a drag of ``joint`` through ``frames`` targets."""
    from skeletor_core.deform import drag, joint_transforms

    deformer.select(joint)
    base = skeleton.positions[joint]
    pivot = skeleton.positions[skeleton.bone_root(joint)]
    radius = np.linalg.norm(base - pivot)
    out = []
    for k in range(frames):
        a = 0.8 * np.sin(2 * np.pi * k / frames)
        target = pivot + (base - pivot) * np.cos(a) + np.array([0, radius, 0]) * np.sin(a)
        pose = drag(skeleton, None, joint, target)
        t0 = time.perf_counter()
        if method == "lbs":
            deformer.lbs(transforms=joint_transforms(skeleton, pose))
        else:
            # a frame of the app's drag: the correction unchecked (the session's guard
            # checks the pose once, when the drag ends)
            deformer.deform(pose, guard=False)
        out.append(time.perf_counter() - t0)
    return out, pose


def part_pose(args):
    from skeletor_core.deform import joint_transforms
    from skeletor_core.deform.lbs import apply_blended, blend_transforms, weight_matrix
    from skeletor_core.deform.proxy import make_deformer
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    print("\n## Pose drag, deformation only, per frame (ms)\n")
    print("| mesh | vertices | joint | LBS median (max) | LBS + correction median (max) | "
          "whole-mesh LBS today | corrected vertices | release: guarded frame (shown) |")
    print("|---|---|---|---|---|---|---|---|")
    cases = []
    mesh_path = SHARED / "rignet" / "2982_remesh.obj"
    if mesh_path.exists():
        cases.append(("2982 x256", subdivided(load_mesh(mesh_path), 1_000_000),
                      read_sketch(SHARED / "rignet" / "sketches" / "2982.careful.sketch.json")))
    cases.append(("icosphere 2.62M", geodesic_sphere(362), sphere_session()))
    for name, mesh, sketch in cases:
        result = rig(mesh, sketch)
        sk = result.skeleton
        d = make_deformer(mesh, result)
        # the deepest tip of the largest subtree below a joint: a drag moves much of the mesh
        tips = [j for j in range(sk.n_joints) if len(sk.children[j]) == 0]
        joint = max(tips, key=lambda j: len(sk.subtree(sk.bone_root(j))))
        lbs, _ = _drag_frames(d, sk, joint, args.frames, "lbs")
        lap, last = _drag_frames(d, sk, joint, args.frames, "laplacian")
        corrected = len(d.corrected)
        t0 = time.perf_counter()
        d.deform(last)                        # the drag's end: the guard checks the pose
        release = time.perf_counter() - t0
        W = weight_matrix(result.weights, sk.n_joints)
        T = joint_transforms(sk, None)
        T[:, :3, 3] += 1e-3  # any pose: today's LBS blends every vertex every frame
        before = []
        for _ in range(5):
            t0 = time.perf_counter()
            apply_blended(mesh.vertices, blend_transforms(W, T))
            before.append(time.perf_counter() - t0)
        print(f"| {name} | {mesh.n_vertices:,} | {sk.names[joint]} | "
              f"{1000 * statistics.median(lbs):.1f} ({1000 * max(lbs):.1f}) | "
              f"{1000 * statistics.median(lap):.1f} ({1000 * max(lap):.1f}) | "
              f"{1000 * statistics.median(before):.0f} | {corrected:,} | "
              f"{1000 * release:.0f} ({d.inner.last_result}) |", flush=True)


# --------------------------------------------------------------------------- quality


def _skeleton(mesh, session, analysis=None, params=None):
    from skeletor_core.pipeline import rig

    result = rig(mesh, session, params, until="skeleton", analysis=analysis)
    sk = result.skeleton
    art = np.array([j for j in range(sk.n_joints) if sk.kinds[j] != "node"], dtype=np.int64)
    child = np.flatnonzero(sk.parents >= 0)
    return sk.positions[art], np.stack([sk.parents[child], child], axis=1), sk.positions


def _full_mesh_analysis(mesh, session):
    """The strokes projected and clustered on the full mesh, seed faces mapped to the proxy."""
    from dataclasses import replace

    from skeletor_core.proxy import nearest_surface_points, proxy_of
    from skeletor_core.sketch import SketchAnalysis, analyse_sketch

    a = analyse_sketch(mesh, session.strokes)
    small = proxy_of(mesh).mesh

    def seeds(faces):
        return np.unique(nearest_surface_points(small, mesh.face_centroids[faces])[0])

    return SketchAnalysis(
        sketched_bones=tuple(replace(b, seed_faces=seeds(b.seed_faces)) for b in a.sketched_bones),
        reference_bones=tuple(replace(b, seed_faces=seeds(b.seed_faces))
                              for b in a.reference_bones), hit=a.hit)


def part_quality(args):
    import rig_quality as rq

    from skeletor_core.io import load_mesh, read_sketch

    print(f"\n## Skeleton quality at ~1M faces against the original ({args.style} sessions)\n")
    from skeletor_core.params import Params, with_value

    # the method itself at about the proxy's size, no proxy: tells a change that the
    # resolution makes from one that the proxy makes
    whole = with_value(Params(), "proxy", "max_faces", 10_000_000)
    print("| model | faces | J2J orig | J2J 1M | B2B orig | B2B 1M | J2J 1M full-mesh strokes | "
          "B2B 1M full-mesh strokes | rig s 1M (CPU) | faces mid | J2J mid | B2B mid |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for name, mesh_path, gj, gb, pattern in rq.models():
        if args.models and name not in args.models:
            continue
        sketch_path = Path(str(pattern).format(args.style))
        if not sketch_path.exists():
            continue
        session = read_sketch(sketch_path)
        mesh = load_mesh(mesh_path)
        side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
        radius = rq.local_radius(mesh, gj, gb)
        orig = rq.compare(*_skeleton(mesh, session), gj, gb, radius, side)
        big = subdivided(mesh, 1_000_000)
        c0 = cpu()
        high = rq.compare(*_skeleton(big, session), gj, gb, radius, side)
        rig_cpu = cpu() - c0
        full = rq.compare(*_skeleton(big, session, _full_mesh_analysis(big, session)), gj, gb,
                          radius, side)
        mid_mesh = subdivided(mesh, Params().proxy.max_faces)
        mid = rq.compare(*_skeleton(mid_mesh, session, params=whole), gj, gb, radius, side)
        rows.append((orig, high, full, mid))
        print(f"| {name} | {big.n_faces:,} | {orig['j2j']:.2f} | {high['j2j']:.2f} | "
              f"{orig['b2b']:.2f} | {high['b2b']:.2f} | {full['j2j']:.2f} | {full['b2b']:.2f} | "
              f"{rig_cpu:.1f} | {mid_mesh.n_faces:,} | {mid['j2j']:.2f} | {mid['b2b']:.2f} |",
              flush=True)
    if rows:
        for key in ("j2j", "b2b"):
            o = np.mean([r[0][key] for r in rows])
            h = np.mean([r[1][key] for r in rows])
            f = np.mean([r[2][key] for r in rows])
            m = np.mean([r[3][key] for r in rows])
            worst = max(r[1][key] / r[0][key] for r in rows)
            worst_mid = max(r[1][key] / r[3][key] for r in rows)
            print(f"\nmean {key.upper()}: original {o:.3f}, 1M via proxy {h:.3f} "
                  f"({100 * (h / o - 1):+.1f} %), 1M full-mesh strokes {f:.3f} "
                  f"({100 * (f / o - 1):+.1f} %), whole mesh at the proxy's size {m:.3f} "
                  f"({100 * (m / o - 1):+.1f} %); worst model ratio {worst:.2f} "
                  f"(1M via proxy against the proxy's size: {worst_mid:.2f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["cli", "app", "pose", "quality"])
    ap.add_argument("--formats", nargs="+", default=["ply", "obj"])
    ap.add_argument("--no-before", dest="before", action="store_false",
                    help="skip today's whole-mesh runs (minutes each)")
    ap.add_argument("--app-models", nargs="+", default=["2982"])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--style", default="careful")
    ap.add_argument("--models", nargs="+")
    args = ap.parse_args(argv)
    for part in args.parts:
        globals()[f"part_{part}"](args)


if __name__ == "__main__":
    main()
