"""Evidence for the rigged glTF export (issue 11): the model whole, an animator's skeleton.

Two tables, and the names of a biped and a quadruped:

1. **looks**: the textured Fox (shared data), a textured OBJ+MTL+PNG with two
   materials and a two-material glTF (both generated from the mannequin, as the
   tests make them), each rigged from a few strokes: vertex, material and image
   counts of the source and of the export, whether the image bytes are the
   source's, whether every primitive has TEXCOORD_0, and the validator;
2. **skeletons**: every shared model with a careful session (the mannequin,
   RigNet, the libigl rigs): the joints of the default (articulation-only)
   export against ``keep_nodes``, whether the skeleton is a biped, the
   deepest chain, export time (median of runs), file size, validator.

    python benchmarks/gltf_export.py [--runs 3] [--keep DIR]

Blender and three.js read the same files in ``benchmarks/gltf_consumers.py``.
Needs the validator (``npm ci`` in tools/gltf-validator) and ../shared/data.
"""

from __future__ import annotations

import argparse
import base64
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import skeletor_core  # noqa: E402
from skeletor_core.io import load_mesh, load_mesh_detailed  # noqa: E402
from skeletor_core.io.gltf_file import read_gltf  # noqa: E402
from skeletor_core.skeleton.armature import build_armature  # noqa: E402
from skeletor_core.types import SketchSession  # noqa: E402
from tests import shapes  # noqa: E402
from tests.conftest import RIGNET_IDS, SHARED_DATA  # noqa: E402
from tests.gltf_validator import validate  # noqa: E402


def strokes_along(mesh, polylines, view=(0.0, 0.0, -1.0)) -> SketchSession:
    centre = mesh.bounds.mean(axis=0)
    cam = shapes.camera_looking_at(centre, direction=view, parallel_scale=0.7 * mesh.scale,
                                   distance=3 * mesh.scale)
    return SketchSession(tuple(shapes.stroke_along(cam, p) for p in polylines))


def looks(out: Path) -> list:
    """(name, source path, sketch) of the textured models."""
    cases = []
    fox = SHARED_DATA / "textured" / "Fox.gltf"
    if fox.exists():
        lo, hi = load_mesh(fox).bounds
        y = lo[1] + 0.6 * (hi[1] - lo[1])
        spine = [[0.0, y, lo[2] + 0.25 * (hi[2] - lo[2])], [0.0, y, lo[2] + 0.75 * (hi[2] - lo[2])]]
        cases.append(("Fox.gltf", fox, strokes_along(load_mesh(fox), [spine], (-1.0, 0.0, 0.0))))
    else:
        print(f"(no {fox}: the Fox is skipped)")
    mannequin = load_mesh(ROOT / "resources" / "mannequin.obj")
    sketch = skeletor_core.io.read_sketch(ROOT / "resources" / "mannequin.sketch.json")
    obj = shapes.write_textured_obj(mannequin, out, "mannequin-textured")
    cases.append(("mannequin OBJ+MTL+PNG", obj, sketch))
    two = shapes.write_two_material_gltf(mannequin, out / "mannequin-two.glb")
    cases.append(("mannequin 2-material glTF", two, sketch))
    return cases


def source_images(path: Path, loaded) -> list:
    """The image bytes as the source file holds them (read independently of the loader)."""
    if path.suffix.lower() in (".gltf", ".glb"):
        doc = read_gltf(path)
        out = []
        for im in doc.list("images"):
            uri = im.get("uri", "")
            if uri.startswith("data:"):
                out.append(base64.b64decode(uri.split(",", 1)[1]))
            elif uri:
                out.append((path.parent / uri).read_bytes())
            else:
                out.append(doc.view_bytes(im["bufferView"]))
        return out
    return [(path.parent / f"{path.stem}.png").read_bytes()] if loaded.scene.images else []


def exported_images(path: Path) -> tuple:
    doc = read_gltf(path)
    images = [doc.view_bytes(im["bufferView"]) for im in doc.list("images")]
    prims = doc.list("meshes")[0]["primitives"]
    n_vertices = sum(doc.item("accessors", p["attributes"]["POSITION"])["count"] for p in prims)
    uv = all("TEXCOORD_0" in p["attributes"] for p in prims)
    return images, len(doc.list("materials")), n_vertices, uv


def skeleton_cases() -> list:
    cases = [("mannequin", ROOT / "resources" / "mannequin.obj",
              ROOT / "resources" / "mannequin.sketch.json")]
    for model in RIGNET_IDS:
        cases.append((model, SHARED_DATA / "rignet" / f"{model}_remesh.obj",
                      SHARED_DATA / "rignet" / "sketches" / f"{model}.careful.sketch.json"))
    for name in ("hand", "elephant", "wolf"):
        cases.append((name, SHARED_DATA / "rigged" / f"{name}.obj",
                      SHARED_DATA / "rigged" / "sketches" / f"{name}.careful.sketch.json"))
    return [c for c in cases if c[1].exists() and c[2].exists()]


def depth(parents) -> int:
    d = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        d[j] = d[p] + 1 if p >= 0 else 0
    return int(d.max()) + 1 if len(d) else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--keep", help="write the exports here instead of a temporary folder")
    args = ap.parse_args(argv)
    out = Path(args.keep or tempfile.mkdtemp(prefix="gltf_bench_"))
    out.mkdir(parents=True, exist_ok=True)
    bad = 0

    print("1. The model as it came (source -> export)\n")
    rows = []
    for name, path, sketch in looks(out):
        loaded = load_mesh_detailed(path)
        result = skeletor_core.rig(loaded, sketch)
        dest = out / f"{Path(path).stem}-rigged.glb"
        result.export(dest)
        images, n_mat, n_v, uv = exported_images(dest)
        src_images = source_images(Path(path), loaded)
        rows.append((name, loaded, dest, images, n_mat, n_v, uv, src_images))
    summaries = {s["file"]: s for s in validate(*[r[2] for r in rows])}
    head = (f"{'model':<27} {'vertices':>15} {'materials':>9} {'images':>7} {'same bytes':>10} "
            f"{'UV':>3} {'err':>3} {'warn':>4}")
    print(head)
    print("-" * len(head))
    for name, loaded, dest, images, n_mat, n_v, uv, src_images in rows:
        s = summaries[str(dest)]
        bad += s.get("errors", 1) + s.get("warnings", 0)
        print(f"{name:<27} {loaded.scene.n_vertices:>7}->{n_v:<7} "
              f"{len(loaded.scene.materials):>4}->{n_mat:<4} {len(src_images):>3}->{len(images):<3} "
              f"{images == src_images!s:>10} {'yes' if uv else 'no':>3} "
              f"{s.get('errors', '?'):>3} {s.get('warnings', '?'):>4}")

    print("\n2. The skeleton (careful sessions)\n")
    rows = []
    named = {}
    for name, mesh_path, sketch_path in skeleton_cases():
        result = skeletor_core.rig(mesh_path, sketch_path)
        sk = result.skeleton
        art = build_armature(sk, result.orientation)
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            result.export(out / f"{name}.glb")
            times.append(time.perf_counter() - t0)
        result.export(out / f"{name}.nodes.glb", keep_nodes=True)
        rows.append(dict(name=name, internal=sk.n_joints, default=art.n_joints,
                         nodes=len(read_gltf(out / f"{name}.nodes.glb").list("skins")[0]
                                   ["joints"]),
                         depth_default=depth(art.parents), depth_nodes=depth(sk.parents),
                         biped=result.biped is not None,
                         pairs=sum(n.endswith(".L") or n.startswith("left") for n in art.names),
                         ms=1e3 * statistics.median(times),
                         kib=(out / f"{name}.glb").stat().st_size / 1024,
                         path=out / f"{name}.glb", nodes_path=out / f"{name}.nodes.glb"))
        named[name] = art.names
    summaries = {s["file"]: s for s in validate(*[p for r in rows for p in (r["path"],
                                                                             r["nodes_path"])])}
    head = (f"{'model':<10} {'joints':>6} {'nodes kept':>10} {'depth':>9} {'biped':>5} "
            f"{'left':>4} {'export ms':>9} {'KiB':>7} {'err':>3} {'warn':>4}")
    print(head)
    print("-" * len(head))
    for r in rows:
        s, sn = summaries[str(r["path"])], summaries[str(r["nodes_path"])]
        issues = s.get("errors", 1) + s.get("warnings", 0) + sn.get("errors", 1) + \
            sn.get("warnings", 0)
        bad += issues
        print(f"{r['name']:<10} {r['default']:>6} {r['nodes']:>10} "
              f"{r['depth_default']:>4}/{r['depth_nodes']:<4} {r['biped']!s:>5} "
              f"{r['pairs']:>4} {r['ms']:>9.1f} {r['kib']:>7.1f} "
              f"{s.get('errors', '?'):>3} {s.get('warnings', '?'):>4}")
    for name in ("mannequin", "wolf"):
        if name in named:
            print(f"\nnames of the {name} rig: {', '.join(named[name])}")
    print(f"\n{bad} validator errors+warnings in total; files in {out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
