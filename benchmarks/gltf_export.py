"""Evidence for the rigged glTF export (issue 6) on the shared RigNet models.

For each model: rig it from its careful sketch session, export four variants
(all joints; all joints + animation + part colours; articulation only;
articulation only + animation + part colours), run the Khronos validator on
all of them in one go, and print errors, warnings, file sizes, export and
import times (medians of several runs) and round-trip errors.

    python benchmarks/gltf_export.py [--runs 3] [--keep DIR] [--blender] [ID ...]

With ``--blender`` (Blender on the PATH, a manual check) the first model's
animated all-joints export is also imported headless in Blender
(``tools/blender_check.py``): the bone and vertex-group counts are printed and
Blender's evaluated mesh at the last frame is compared with linear blend
skinning of the pose.

Needs the rig stages (sketch, segmentation, skeleton, skinning) and the
validator (``npm ci`` in tools/gltf-validator).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.io.gltf import articulation_rig, export_glb, import_glb  # noqa: E402
from skeletor_core.pipeline import rig  # noqa: E402
from skeletor_core.types import Pose  # noqa: E402
from tests.conftest import RIGNET_IDS, SHARED_DATA  # noqa: E402
from tests.gltf_validator import validate  # noqa: E402

VARIANTS = {
    "all": dict(),
    "all+anim+colours": dict(animate=True, part_colours=True),
    "articulation": dict(articulation_only=True),
    "articulation+anim+colours": dict(articulation_only=True, animate=True, part_colours=True),
}


def bone_pose(skeleton, degrees: float = 30.0) -> Pose:
    """Turn every bone rigidly about its root by ``degrees`` (a pose drags can make)."""
    from scipy.spatial.transform import Rotation

    _, _, kept, _ = articulation_rig(skeleton)
    keep = np.zeros(skeleton.n_joints, bool)
    keep[kept] = True
    rot = np.tile(np.eye(3), (skeleton.n_joints, 1, 1))
    for j in range(skeleton.n_joints):
        p = skeleton.parents[j]
        if p < 0 or not keep[p]:
            continue
        d = skeleton.positions[j] - skeleton.positions[p]
        axis = np.cross(d, [0.0, 0.0, 1.0])
        if np.linalg.norm(axis) < 1e-9:
            axis = np.array([1.0, 0.0, 0.0])
        rot[j] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(degrees)).as_matrix()
    return Pose(rot)


def blender_check(path, mesh, skel, weights, pose) -> None:
    """Import ``path`` in Blender, print its counts and its deformation error against LBS."""
    import json
    import subprocess

    from skeletor_core.deform.lbs import linear_blend_skinning

    npy = path.with_suffix(".blender.npy")
    # Blender embeds the system Python; keep this interpreter's folder off its PATH or it
    # picks up this Python's standard library (and no numpy)
    here = os.path.dirname(sys.executable)
    env = dict(os.environ, PATH=os.pathsep.join(
        p for p in os.environ.get("PATH", "").split(os.pathsep) if p and p != here))
    proc = subprocess.run(["blender", "-b", "--factory-startup", "--python",
                           str(ROOT / "tools" / "blender_check.py"), "--", str(path), str(npy)],
                          capture_output=True, text=True, timeout=600, env=env)
    line = [x for x in proc.stdout.splitlines() if x.startswith("BLENDER_CHECK ")]
    if not line:
        print("blender check failed:", proc.stdout[-2000:], proc.stderr[-2000:])
        return
    info = json.loads(line[0].split(" ", 1)[1])
    print(f"\nBlender {info['blender']} on {path.name}: {info['armatures']} armature, bones "
          f"{info['bones']}, vertex groups {info['vertex_groups']}, vertices {info['vertices']}, "
          f"actions {info['actions']}, colour attributes {info['colour_attributes']}")
    b = np.load(npy)
    if b.shape != mesh.vertices.shape:
        print(f"Blender's mesh has {len(b)} vertices, ours {mesh.n_vertices}")
        return
    y_up = np.c_[b[:, 0], b[:, 2], -b[:, 1]]  # Blender is Z up
    want = linear_blend_skinning(mesh.vertices, skel, weights, pose)
    err = np.abs(y_up - want).max()
    print(f"Blender's posed mesh at frame {info.get('evaluated_frame')} vs LBS of the pose: "
          f"max |diff| {err:.2e} (mesh size {mesh.scale:.3f}), same vertex order")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ids", nargs="*", default=list(RIGNET_IDS))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--keep", help="write the exports here instead of a temporary folder")
    ap.add_argument("--blender", action="store_true",
                    help="also import one export in Blender and compare its deformation")
    args = ap.parse_args(argv)
    out_dir = Path(args.keep or tempfile.mkdtemp(prefix="gltf_bench_"))
    out_dir.mkdir(parents=True, exist_ok=True)

    rows = []
    blender_case = None
    for model in args.ids:
        mesh = load_mesh(SHARED_DATA / "rignet" / f"{model}_remesh.obj")
        session = read_sketch(SHARED_DATA / "rignet" / "sketches" / f"{model}.careful.sketch.json")
        result = rig(mesh, session)
        skel, weights, seg = result.skeleton, result.weights, result.segmentation
        pose = bone_pose(skel)
        n_art = articulation_rig(skel)[0].n_joints
        if blender_case is None:
            blender_case = (out_dir / f"{model}.all+anim+colours.glb", mesh, skel, weights, pose)
        for name, kw in VARIANTS.items():
            path = out_dir / f"{model}.{name}.glb"
            times = []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                export_glb(path, mesh, skel, weights, segmentation=seg,
                           pose=pose if kw.get("animate") else None, **kw)
                times.append(time.perf_counter() - t0)
            t_import = []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                back = import_glb(path)
                t_import.append(time.perf_counter() - t0)
            pos_err = float(np.abs(back.mesh.vertices - mesh.vertices).max())
            if kw.get("articulation_only"):
                w_ref = articulation_rig(skel, weights)[1].dense(n_art)
                w_err = float(np.abs(back.weights.dense(n_art) - w_ref).max())
            else:
                w_err = float(np.abs(back.weights.dense(skel.n_joints)
                                     - weights.dense(skel.n_joints)).max())
            rows.append(dict(model=model, variant=name, path=path, V=mesh.n_vertices,
                             J=skel.n_joints if not kw.get("articulation_only") else n_art,
                             bytes=os.path.getsize(path), export_ms=1e3 * statistics.median(times),
                             import_ms=1e3 * statistics.median(t_import), pos_err=pos_err,
                             w_err=w_err))
    summaries = {s["file"]: s for s in validate(*[r["path"] for r in rows])}

    head = (f"{'model':>6} {'variant':<26} {'V':>5} {'J':>4} {'KiB':>7} {'err':>4} {'warn':>4} "
            f"{'info':>4} {'hint':>4} {'export ms':>9} {'import ms':>9} {'pos err':>8} {'w err':>8}")
    print(head)
    print("-" * len(head))
    bad = 0
    for r in rows:
        s = summaries[str(r["path"])]
        if "failure" in s:
            print(f"{r['model']:>6} {r['variant']:<26} validator failure: {s['failure']}")
            bad += 1
            continue
        bad += s["errors"] + s["warnings"]
        print(f"{r['model']:>6} {r['variant']:<26} {r['V']:>5} {r['J']:>4} "
              f"{r['bytes'] / 1024:>7.1f} {s['errors']:>4} {s['warnings']:>4} {s['infos']:>4} "
              f"{s['hints']:>4} {r['export_ms']:>9.1f} {r['import_ms']:>9.1f} "
              f"{r['pos_err']:>8.1e} {r['w_err']:>8.1e}")
        for m in s["messages"]:
            print(f"{'':>8}{m['severity']} {m['code']} {m['pointer']}: {m['message']}")
    print(f"\n{len(rows)} files, {bad} errors+warnings in total; files in {out_dir}")
    if args.blender and blender_case is not None:
        blender_check(*blender_case)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
