"""Deformation quality on real characters: LBS against LBS + Laplacian correction (issue 5).

For every limb joint (elbow or knee: see :func:`limb_joints`) of each model,
the lower limb is bent by 90 and 135 degrees about that joint (about the
left-right axis, in the sense where it does not run into the body), and for
plain LBS and for LBS with the Laplacian correction the script reports:

* ``pairs``: self-intersecting triangle pairs (sharing no vertex) — minus
  those already in the rest mesh, which are the model's own (clothes, eyes);
  the totals also count the pairs within one connected component apart;
* ``dV%``: change of the occupied volume (overlaps counted once) of the
  closed components, in percent of their rest volume ("-" when none is closed);
* ``edge%``: the largest relative edge-length change among the edges within
  ``NEAR`` local radii of the joint (the local radius is the median distance
  of the vertices that blend across the joint to the joint);
* ``move``: how far the Laplacian result moves any vertex from its LBS
  position, in local radii (a correction of the bend needs about one; many
  means a piece of the limb swung away).

Goal: the Laplacian version has at most a fifth of LBS's intersecting pairs.

Rigs:

* ``artist``: the RigNet models' own skeletons and skin weights
  (``rignet/ID_ori.obj`` + ``ID_ori_rig.txt``).
* ``pipeline``: the rig this project builds (sketch, segmentation, skeleton
  and skinning stages) from the bundled mannequin's session and the careful
  sketch session of each rigged/ and RigNet model (``ID_remesh.obj``).

Run: ``python benchmarks/deform_quality.py [--rigs artist,pipeline] [--models 11814,hand]``
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.deform import (  # noqa: E402
    LaplacianDeformer,
    drag,
    edge_length_change,
    self_intersecting_pairs,
)
from skeletor_core.deform.intersections import occupied_volume  # noqa: E402
from skeletor_core.deform.pose import select_bone  # noqa: E402
from skeletor_core.types import Skeleton, SkinWeights  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
RIGNET_IDS = ("11814", "1347", "15930", "17364", "2982", "8184", "8330", "9000")
RIGGED = ("hand", "elephant", "wolf")
ANGLES = (90.0, 135.0)
NEAR = 2.5


# --------------------------------------------------------------------------- rigs


def read_rignet_rig(path, mesh_source_vertex, n_vertices):
    """An artist rig as a Skeleton and SkinWeights in this project's convention.

    RigNet weights a vertex to the joint whose bone *starts* there (the vertex
    moves with that joint's frame, turned by that joint's rotation); here a
    weight on joint ``j`` follows the segment *ending* at ``j``.  So a weight
    on a joint with children goes to its first child, on a leaf to the leaf,
    on the root to the root.
    """
    names, pos, hier, skin, root = [], [], [], {}, None
    for line in Path(path).read_text().splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "joints":
            names.append(tok[1])
            pos.append([float(x) for x in tok[2:5]])
        elif tok[0] == "root":
            root = tok[1]
        elif tok[0] == "hier":
            hier.append((tok[1], tok[2]))
        elif tok[0] == "skin":
            skin[int(tok[1])] = [(tok[k], float(tok[k + 1])) for k in range(2, len(tok) - 1, 2)]
    index = {n: i for i, n in enumerate(names)}
    parent = {index[c]: index[p] for p, c in hier}
    # order parents first
    order, seen = [], set()
    children = {i: [] for i in range(len(names))}
    for c, p in parent.items():
        children[p].append(c)
    stack = [index[root]]
    while stack:
        j = stack.pop()
        order.append(j)
        seen.add(j)
        stack.extend(sorted(children[j], reverse=True))
    new = {old: k for k, old in enumerate(order)}
    positions = np.array([pos[j] for j in order])
    parents = np.array([new[parent[j]] if j in parent else -1 for j in order])
    kinds = []
    for j in order:
        nc = len(children[j])
        kinds.append("end" if nc == 0 else "junction" if nc >= 2 else "boundary")
    sk = Skeleton(positions, parents, tuple(kinds), np.zeros(len(order), dtype=np.int64),
                  tuple(names[j] for j in order))
    target = {}
    for j in order:
        if j == index[root] or not children[j]:
            target[j] = new[j]
        else:
            target[j] = new[sorted(children[j])[0]]
    joints = np.zeros((n_vertices, 4), dtype=np.int64)
    weights = np.zeros((n_vertices, 4))
    for v in range(n_vertices):
        entries = {}
        for name, w in skin.get(int(mesh_source_vertex[v]), []):
            k = target[index[name]]
            entries[k] = entries.get(k, 0.0) + w
        top = sorted(entries.items(), key=lambda kv: -kv[1])[:4]
        if not top:
            top = [(0, 1.0)]
        total = sum(w for _, w in top)
        for s, (k, w) in enumerate(top):
            joints[v, s] = k
            weights[v, s] = w / total
    return sk, SkinWeights(joints, weights, joints[:, 0])


def artist_rigs(models):
    from skeletor_core.io import load_mesh_detailed

    for mid in RIGNET_IDS:
        if models and mid not in models:
            continue
        obj, rig = SHARED / "rignet" / f"{mid}_ori.obj", SHARED / "rignet" / f"{mid}_ori_rig.txt"
        if not obj.exists() or not rig.exists():
            print(f"skip {mid}: shared data missing")
            continue
        loaded = load_mesh_detailed(obj)
        sk, w = read_rignet_rig(rig, loaded.source_vertex, loaded.mesh.n_vertices)
        yield f"rignet {mid}", "artist", loaded.mesh, sk, w


def pipeline_rigs(models):
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    cases = [("mannequin", ROOT / "resources" / "mannequin.obj",
              ROOT / "resources" / "mannequin.sketch.json")]
    cases += [(n, SHARED / "rigged" / f"{n}.obj", SHARED / "rigged" / "sketches" /
               f"{n}.careful.sketch.json") for n in RIGGED]
    cases += [(m, SHARED / "rignet" / f"{m}_remesh.obj", SHARED / "rignet" / "sketches" /
               f"{m}.careful.sketch.json") for m in RIGNET_IDS]
    for name, obj, sketch in cases:
        if models and name not in models:
            continue
        if not obj.exists() or not sketch.exists():
            print(f"skip {name}: shared data missing")
            continue
        mesh = load_mesh(obj)
        try:
            result = rig(mesh, read_sketch(sketch))
        except (ImportError, NotImplementedError, AttributeError) as exc:
            print(f"skip pipeline rigs: the rig stages are not available ({exc})")
            return
        except Exception as exc:  # a stage failing on one model should not stop the table
            print(f"skip {name}: rig failed ({type(exc).__name__}: {exc})")
            continue
        yield name, "pipeline", mesh, result.skeleton, result.weights


# --------------------------------------------------------------------------- limb joints


def limb_joints(sk: Skeleton):
    """(joint, child) pairs to bend: elbows and knees.

    For each free end, the articulations (non-node joints) above it up to the
    first branching one (shoulder girdle, pelvis) form the limb
    ``[branch, a_1 .. a_k, end]``; its elbow or knee is ``a_i`` with
    ``i = ceil((k + 1) / 2)`` (the middle one, or the lower of the two for
    ``shoulder, elbow``), bent by dragging the next articulation below it.
    Limbs on the mid-plane (x = median joint x), where necks and tails are,
    are left out, and so are joints at the same spot as one already taken.
    """
    from skeletor_core.deform.pose import drag_pivot

    mid = float(np.median(sk.positions[:, 0]))
    width = float(np.ptp(sk.positions, axis=0).max())
    out, seen = [], set()
    for e in range(sk.n_joints):
        if len(sk.children[e]) or sk.parents[e] < 0:
            continue
        chain = [e]  # end, a_k, ..., a_1
        while sk.parents[chain[-1]] >= 0:
            p = drag_pivot(sk, chain[-1])
            if p == chain[-1] or len(sk.children[p]) != 1 or sk.parents[p] < 0:
                break
            chain.append(p)
        k = len(chain) - 1
        if k < 1:
            continue
        up = chain[::-1]  # a_1 .. a_k, end
        i = int(np.ceil((k + 1) / 2))
        joint, child = up[i - 1], up[i]
        key = tuple(np.round(sk.positions[joint], 6))
        if abs(sk.positions[joint, 0] - mid) <= 0.05 * width or key in seen:
            continue
        if np.linalg.norm(sk.positions[child] - sk.positions[joint]) == 0:
            continue
        seen.add(key)
        out.append((joint, child))
    return out


def bend_targets(sk, joint, child, angle):
    """The two targets that bend the lower limb by ``angle`` the way elbows and knees bend.

    The axis is the character's left-right axis (x) unless the limb lies along
    it (arms in a T-pose), then the vertical (y); both senses are returned.
    """
    from scipy.spatial.transform import Rotation

    d = sk.positions[child] - sk.positions[joint]
    unit = d / np.linalg.norm(d)
    axis = np.array([1.0, 0.0, 0.0]) if abs(unit[0]) < 0.7 else np.array([0.0, 1.0, 0.0])
    axis = axis - (axis @ unit) * unit
    axis /= np.linalg.norm(axis)
    return [sk.positions[joint] + Rotation.from_rotvec(s * np.radians(angle) * axis).apply(d)
            for s in (1.0, -1.0)]


# --------------------------------------------------------------------------- measures


def closed_components(mesh):
    fcomp = mesh.face_components
    closed = np.ones(mesh.n_components, dtype=bool)
    closed[fcomp[(mesh.face_neighbors < 0).any(axis=1)]] = False
    return np.flatnonzero(closed[fcomp])


def measure(mesh, x, rest_pairs, closed_faces, v0, near_edges, near_faces=None):
    pairs = self_intersecting_pairs(x, mesh.faces)
    key = set(map(tuple, pairs.tolist())) - rest_pairs
    if near_faces is not None:
        key = {k for k in key if near_faces[k[0]] or near_faces[k[1]]}
    dv = "-"
    if len(closed_faces):
        dv = 100.0 * (occupied_volume(x, mesh.faces[closed_faces]) / v0 - 1.0)
    edge = 100.0 * float(edge_length_change(mesh.vertices, x, near_edges).max(initial=0.0))
    fc = mesh.face_components
    same = sum(1 for a, b in key if fc[a] == fc[b])
    return len(key), dv, edge, same


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", default="artist,pipeline")
    ap.add_argument("--models", default="", help="comma-separated names (default: all)")
    ap.add_argument("--max-joints", type=int, default=4, help="limb joints per model")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="change a deform parameter, e.g. --set roi_extent=1.5")
    ap.add_argument("--quiet", action="store_true", help="print the totals only")
    ap.add_argument("--near-only", action="store_true",
                    help="count only pairs with a triangle near the bent joint")
    args = ap.parse_args(argv)
    from skeletor_core.cli import parse_settings

    # NAME=VALUE of the deform group, parsed as skeletor-rig --set parses it
    params = parse_settings([s if "." in s.split("=", 1)[0] else f"deform.{s}"
                             for s in args.set])
    models = set(filter(None, args.models.split(",")))
    sources = []
    if "artist" in args.rigs:
        sources.append(artist_rigs(models))
    if "pipeline" in args.rigs:
        sources.append(pipeline_rigs(models))
    rows = []
    header = (f"{'model':<15} {'rig':<8} {'joint':<14} {'deg':>4} | {'LBS pairs':>9} "
              f"{'dV%':>6} {'edge%':>6} | {'Lap pairs':>9} {'dV%':>6} {'edge%':>6} {'move':>5} | "
              f"{'ratio':>5}")
    print(header)
    print("-" * len(header))
    for source in sources:
        for name, kind, mesh, sk, w in source:
            rest_pairs = set(map(tuple, self_intersecting_pairs(mesh.vertices,
                                                                 mesh.faces).tolist()))
            closed_faces = closed_components(mesh)
            v0 = occupied_volume(mesh.vertices, mesh.faces[closed_faces]) \
                if len(closed_faces) else None
            deformer = LaplacianDeformer(mesh, sk, w, params)
            for joint, child in limb_joints(sk)[:args.max_joints]:
                sel = select_bone(sk, child)
                labels = np.zeros(sk.n_joints, dtype=np.int64)
                labels[sel.dynamic] = 1
                blend = deformer.mixed(labels)
                if not blend.any():
                    continue
                radius = float(np.median(np.linalg.norm(
                    mesh.vertices[blend] - sk.positions[joint], axis=1)))
                near = np.linalg.norm(mesh.vertices - sk.positions[joint], axis=1) \
                    <= NEAR * radius
                e = mesh.edges
                near_edges = e[near[e[:, 0]] & near[e[:, 1]]]
                deformer.select(child)
                far_faces = ~near[mesh.faces].any(axis=1)
                for angle in ANGLES:
                    # of the two senses, the one where the lower limb does not run into
                    # the rest of the body (fewer LBS pairs away from the joint)
                    best = None
                    for target in bend_targets(sk, joint, child, angle):
                        trial = drag(sk, None, child, target)
                        pr = self_intersecting_pairs(deformer.lbs(trial), mesh.faces)
                        hits = int((far_faces[pr[:, 0]] & far_faces[pr[:, 1]]).sum())
                        if best is None or hits < best[0]:
                            best = (hits, trial)
                    pose = best[1]
                    lap = deformer.deform(pose)
                    lbs = deformer.lbs(pose)
                    nf = near[mesh.faces].any(axis=1) if args.near_only else None
                    a = measure(mesh, lbs, rest_pairs, closed_faces, v0, near_edges, nf)
                    b = measure(mesh, lap, rest_pairs, closed_faces, v0, near_edges, nf)
                    ratio = b[0] / a[0] if a[0] else float("nan")
                    move = float(np.linalg.norm(lap - lbs, axis=1).max()) / radius
                    fmt = (lambda v: f"{v:6.1f}" if isinstance(v, float) else f"{v:>6}")
                    if not args.quiet:
                        print(f"{name:<15} {kind:<8} {sk.names[joint][:14]:<14} {angle:>4.0f} | "
                              f"{a[0]:>9} {fmt(a[1])} {a[2]:6.1f} | {b[0]:>9} {fmt(b[1])} "
                              f"{b[2]:6.1f} {move:5.1f} | {ratio:5.2f}")
                    rows.append((kind, a[0], b[0], a[3], b[3], move, a[1], b[1]))
    for kind in sorted({r[0] for r in rows}):
        tot_a = sum(r[1] for r in rows if r[0] == kind)
        tot_b = sum(r[2] for r in rows if r[0] == kind)
        n_ok = sum(1 for r in rows if r[0] == kind and r[2] <= 0.2 * r[1])
        n = sum(1 for r in rows if r[0] == kind)
        print(f"{kind}: total pairs LBS {tot_a}, Laplacian {tot_b} "
              f"(ratio {tot_b / max(tot_a, 1):.2f}); goal (<= 1/5 of LBS) met in {n_ok}/{n} bends")
        dv = np.array([(r[6], r[7]) for r in rows if r[0] == kind and r[7] != "-"])
        if len(dv):
            print(f"{kind}: dV% LBS {dv[:, 0].min():.1f}..{dv[:, 0].max():.1f} (median |dV| "
                  f"{np.median(np.abs(dv[:, 0])):.2f}), Laplacian {dv[:, 1].min():.1f}.."
                  f"{dv[:, 1].max():.1f} (median |dV| {np.median(np.abs(dv[:, 1])):.2f})")
        mv = np.array([r[5] for r in rows if r[0] == kind])
        print(f"{kind}: Laplacian's largest move from LBS: median {np.median(mv):.1f}, "
              f"max {mv.max():.1f} local radii; over 3 radii in {int((mv > 3).sum())}/{n} bends")
        in_a = sum(r[3] for r in rows if r[0] == kind)
        in_b = sum(r[4] for r in rows if r[0] == kind)
        print(f"{kind}: pairs within one connected component: LBS {in_a}, Laplacian {in_b} "
              f"(ratio {in_b / max(in_a, 1):.2f}); the rest are between separate parts "
              f"(eyes, clothes, limbs modelled apart)")


if __name__ == "__main__":
    main()
