"""Deformation quality on real characters: LBS, dual quaternions, Laplacian (issue 13).

Every articulation joint of each model (``--joints all``, the default; or
only the elbows and knees of :func:`limb_joints`) is bent by 90 and 135
degrees (about the left-right axis, in the sense where the limb does not run
into the body), and for each deformer (``lbs``, ``dqs``, ``laplacian``) the
script reports per bend:

* ``pairs``: new self-intersecting triangle pairs (sharing no vertex): those
  not already in the rest mesh, which are the model's own (clothes, eyes);
* ``dV%``: change of the occupied volume (overlaps counted once) of the
  closed components, in percent of their rest volume ("-" when none is closed);
* ``edge%``: the largest relative edge-length change among the edges within
  ``NEAR`` local radii of the joint (the local radius is the median distance
  of the vertices that blend across the joint to the joint);
* ``miss``: how far the bent limb (the vertices with at least half their
  weight on the dragged bone's joints) misses the rigid rotation of the
  bone, as its mean distance from the rigidly turned rest position over the
  mean distance that turn moves it (0: it follows the drag; a bend fails
  above ``FOLLOW``; a bend with no limb, no vertex mostly on those joints,
  is ``inf``: nothing follows the drag, a failed bend, and so is one of a bone
  that no vertex is weighted to at all, which moves nothing);
* ``far``: the largest displacement, in percent of the model's size, of a
  vertex with no weight on the moved joints (LBS: exactly 0).

The moving frame of a drag (``drag_frame``, what the app shows while the mouse
moves) is measured too, in a summary line of its own ("while dragging").

Goals (issue 13): no failed bend; ``far`` exactly 0; the correction's pairs
at most 1/5 of LBS's over all bends, and in no bend more than LBS's; its
mean |dV| at most LBS's.

On the artist rigs a failed bend where LBS fails too is reported apart, with
its bone: under LBS a vertex follows the drag by exactly its weight on the
moved joints, so that miss is the artist's weights' (a blend wider than the
bone), not this project's; the rest are the deformers' own.

Rigs:

* ``artist``: the RigNet models' own skeletons and skin weights
  (``rignet/ID_ori.obj`` + ``ID_ori_rig.txt``).
* ``pipeline``: the rig this project builds (sketch, segmentation, skeleton
  and skinning stages) from the bundled mannequin's session and the careful
  sketch session of each rigged/ and RigNet model (``ID_remesh.obj``).

Run: ``python benchmarks/deform_quality.py [--rigs artist,pipeline] [--models 11814,hand]
[--joints all|limbs] [--set NAME=VALUE]``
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
    dual_quaternion_skinning,
    edge_length_change,
    joint_transforms,
    self_intersecting_pairs,
)
from skeletor_core.deform.intersections import occupied_volume  # noqa: E402
from skeletor_core.deform.lbs import weight_matrix  # noqa: E402
from skeletor_core.deform.pose import select_bone  # noqa: E402
from skeletor_core.deform.volume import closed_faces  # noqa: E402
from skeletor_core.types import Skeleton, SkinWeights  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
RIGNET_IDS = ("11814", "1347", "15930", "17364", "2982", "8184", "8330", "9000")
RIGGED = ("hand", "elephant", "wolf")
ANGLES = (90.0, 135.0)
NEAR = 2.5
FOLLOW = 0.1
METHODS = ("lbs", "dqs", "laplacian")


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


def pipeline_rigs(models, params=None):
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
            result = rig(mesh, read_sketch(sketch), params)
        except (ImportError, NotImplementedError, AttributeError) as exc:
            print(f"skip pipeline rigs: the rig stages are not available ({exc})")
            return
        except Exception as exc:  # noqa: BLE001 (one model failing must not stop the table)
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


def articulation_bones(sk: Skeleton):
    """(pivot, tip) of every bone between articulation joints that has a length."""
    out = []
    for chain in sk.bones():
        a, b = int(chain[0]), int(chain[-1])
        if np.linalg.norm(sk.positions[b] - sk.positions[a]) > 0:
            out.append((a, b))
    return out


# --------------------------------------------------------------------------- measures


class Bend:
    """What one bend is measured against: the rest pairs, volume, the moved limb."""

    def __init__(self, mesh, sk, W, rest_pairs, closed_faces, v0, pivot, tip, deformer):
        self.mesh, self.sk = mesh, sk
        self.rest_pairs, self.closed_faces, self.v0 = rest_pairs, closed_faces, v0
        sel = select_bone(sk, tip)
        labels = np.zeros(sk.n_joints, dtype=np.int64)
        labels[sel.dynamic] = 1
        blend = deformer.mixed(labels)
        self.ok = bool(blend.any())
        dyn = np.zeros(sk.n_joints)
        dyn[sel.dynamic] = 1.0
        # no vertex has any weight on the dragged bone's joints: the bend moves nothing
        self.moves_nothing = not bool((W @ dyn).any())
        if not self.ok:
            return
        self.radius = float(np.median(np.linalg.norm(
            mesh.vertices[blend] - sk.positions[pivot], axis=1)))
        near = np.linalg.norm(mesh.vertices - sk.positions[pivot], axis=1) <= NEAR * self.radius
        e = mesh.edges
        self.near_edges = e[near[e[:, 0]] & near[e[:, 1]]]
        self.far_faces = ~near[mesh.faces].any(axis=1)
        on_dynamic = np.asarray(W @ dyn).ravel()
        self.limb = on_dynamic >= 0.5     # the vertices that mostly follow the drag
        self.first = sel.first
        self.W = W

    def measure(self, x, lbs, T, reach):
        mesh = self.mesh
        moved = np.any(x != mesh.vertices, axis=1)
        among = moved[mesh.faces].any(axis=1)
        pairs = self_intersecting_pairs(x, mesh.faces, among=among)
        new = set(map(tuple, pairs.tolist())) - self.rest_pairs
        # pairs of two faces the correction cannot move (no solved vertex: LBS there)
        out = sum(1 for a, b in new if not (reach[a] or reach[b]))
        dv = "-"
        if len(self.closed_faces):
            dv = 100.0 * (occupied_volume(x, mesh.faces[self.closed_faces]) / self.v0 - 1.0)
        edge = 100.0 * float(edge_length_change(mesh.vertices, x, self.near_edges)
                             .max(initial=0.0))
        rest = mesh.vertices[self.limb]
        rigid = rest @ T[self.first, :, :3].T + T[self.first, :, 3]
        # no vertex mostly on the dragged bone's joints: nothing follows the drag (failed)
        disp = np.linalg.norm(rigid - rest, axis=1).mean() if len(rest) else 0.0
        miss = float(np.linalg.norm(x[self.limb] - rigid, axis=1).mean() / disp) \
            if disp > 0 else 0.0 if len(rest) else float("inf")
        turned = np.any(joint_transforms(self.sk, None) != T, axis=(1, 2)).astype(np.float64)
        free = np.asarray(self.W @ turned).ravel() == 0
        far = 100.0 * float(np.linalg.norm(x[free] - mesh.vertices[free], axis=1)
                            .max(initial=0.0)) / mesh.scale
        fc = mesh.face_components
        same = sum(1 for a, b in new if fc[a] == fc[b])
        return {"pairs": len(new), "dv": dv, "edge": edge, "miss": miss, "far": far,
                "same": same, "out": out,
                "move": float(np.linalg.norm(x - lbs, axis=1).max()) / self.radius}

    def pose(self, deformer, pivot, tip, angle):
        """Of the two senses, the one where the lower limb does not run into the rest
        of the body (fewer LBS pairs away from the joint)."""
        best = None
        for target in bend_targets(self.sk, pivot, tip, angle):
            trial = drag(self.sk, None, tip, target)
            pr = self_intersecting_pairs(deformer.lbs(trial), self.mesh.faces,
                                         among=self.far_faces)
            hits = int((self.far_faces[pr[:, 0]] & self.far_faces[pr[:, 1]]).sum())
            if best is None or hits < best[0]:
                best = (hits, trial)
        return best[1]


def nothing_moved(kind, model, joint, angle) -> dict:
    """The row of a bend whose bone no vertex is weighted to: nothing moves, so nothing
    follows the drag (miss inf, failed); no pair, no volume change."""
    still = {"pairs": 0, "dv": "-", "edge": 0.0, "miss": float("inf"), "far": 0.0,
             "same": 0, "out": 0, "move": 0.0}
    row = {"kind": kind, "model": model, "joint": joint, "angle": angle, "shown": "lbs",
           "frame_shown": "lbs", "frame": dict(still), "nothing": True}
    for m in METHODS:
        row[m] = dict(still)
    return row


def weights_failures(rows) -> dict:
    """Per deformer, the failed bends whose LBS misses too: under LBS a vertex follows
    the drag by exactly its weight on the moved joints, so such a miss is the weights'
    (on the artist rigs, the artist's, not this project's)."""
    return {m: sum(1 for r in rows if r[m]["miss"] > FOLLOW and r["lbs"]["miss"] > FOLLOW)
            for m in METHODS}


def fmt(v):
    return f"{v:6.1f}" if isinstance(v, float) else f"{v:>6}"


def summary(rows, kind):
    rows = [r for r in rows if r["kind"] == kind]
    rigid = [r for r in rows if r.get("rigid")]
    rows = [r for r in rows if not r.get("rigid")]
    n = len(rows)
    if rigid:
        print(f"{kind}: {len(rigid)} bones left out (not bent): their vertices follow them "
              f"wholly, with no blend (a rigid piece, or a seam where LBS creases), so LBS "
              f"turns them rigidly: " + ", ".join(f"{r['model']} {r['joint']}" for r in rigid))
    if not n:
        return
    tot = {m: sum(r[m]["pairs"] for r in rows) for m in METHODS}
    print(f"{kind}: {n} bends; new pairs LBS {tot['lbs']}, DQS {tot['dqs']} "
          f"(ratio {tot['dqs'] / max(tot['lbs'], 1):.2f}), Laplacian {tot['laplacian']} "
          f"(ratio {tot['laplacian'] / max(tot['lbs'], 1):.2f})")
    for m in METHODS:
        worse = sum(1 for r in rows if r[m]["pairs"] > r["lbs"]["pairs"])
        fifth = sum(1 for r in rows if r[m]["pairs"] <= 0.2 * r["lbs"]["pairs"])
        failed = [r for r in rows if r[m]["miss"] > FOLLOW]
        far = max(r[m]["far"] for r in rows)
        print(f"{kind}: {m}: more pairs than LBS in {worse}/{n} bends, at most 1/5 of LBS's in "
              f"{fifth}/{n}; failed bends (miss > {FOLLOW}) {len(failed)}/{n} (largest miss "
              f"{max(r[m]['miss'] for r in rows):.2f}); far vertices move up to {far:.3g} %")
    if kind == "artist":
        weights = weights_failures(rows)
        print(f"{kind}: failed bends in the artist's own weights (LBS misses too: under LBS a "
              f"vertex follows the drag by its weight on the moved joints, so its miss is the "
              f"weights'): LBS/DQS/Lap {'/'.join(str(weights[m]) for m in METHODS)}; the "
              f"deformers' own (LBS follows): " + "/".join(
                  str(sum(r[m]["miss"] > FOLLOW for r in rows) - weights[m]) for m in METHODS))
        bends = [f"{r['model']} {r['joint']} {r['angle']:.0f}" for r in rows
                 if r["lbs"]["miss"] > FOLLOW]
        if bends:
            print(f"{kind}: the bends the artist's weights fail: {', '.join(bends)}")
    empty = sum(1 for r in rows if r["lbs"]["miss"] == float("inf"))
    if empty:
        nothing = sum(1 for r in rows if r.get("nothing"))
        print(f"{kind}: {empty}/{n} bends move no vertex mostly (no limb): failed, miss inf; "
              f"of them {nothing} move no vertex at all (no weight on the bone's joints)")
    worse = sum(1 for r in rows if r["frame"]["pairs"] > r["lbs"]["pairs"])
    failed = sum(1 for r in rows if r["frame"]["miss"] > FOLLOW)
    shown = [r["frame_shown"] for r in rows]
    print(f"{kind}: while dragging (the moving frame, drag_frame): more pairs than LBS in "
          f"{worse}/{n} bends; failed bends (miss > {FOLLOW}) {failed}/{n} (largest miss "
          f"{max(r['frame']['miss'] for r in rows):.2f}); new pairs "
          f"{sum(r['frame']['pairs'] for r in rows)} (ratio "
          f"{sum(r['frame']['pairs'] for r in rows) / max(tot['lbs'], 1):.2f}); its guard "
          f"cut the correction in {shown.count('blend')} and showed LBS in "
          f"{shown.count('lbs')}")
    dv = [r for r in rows if r["lbs"]["dv"] != "-"]
    if dv:
        mean = {m: np.mean([abs(r[m]["dv"]) for r in dv]) for m in METHODS}
        print(f"{kind}: mean |dV| % LBS {mean['lbs']:.2f}, DQS {mean['dqs']:.2f}, "
              f"Laplacian {mean['laplacian']:.2f} (over {len(dv)} bends with closed parts)")
    shown = [r["shown"] for r in rows]
    print(f"{kind}: the guard showed LBS in {shown.count('lbs')}/{n} bends, held the limb in "
          f"{shown.count('held')}, blended in {shown.count('blend')} and dropped the volume "
          f"constraint in {shown.count('plain')}")
    mv = np.array([r["laplacian"]["move"] for r in rows if not r.get("nothing")])
    print(f"{kind}: Laplacian's largest move from LBS: median {np.median(mv):.1f}, "
          f"max {mv.max():.1f} local radii")
    out = sum(r["lbs"]["out"] for r in rows)
    print(f"{kind}: LBS pairs out of the correction's reach (neither face has a vertex it "
          f"solves, so LBS's and the correction's alike): {out} ({out / max(tot['lbs'], 1):.2f} "
          "of LBS's: the lowest ratio the correction can reach)")
    same = {m: sum(r[m]["same"] for r in rows) for m in METHODS}
    print(f"{kind}: pairs within one connected component: LBS {same['lbs']}, DQS "
          f"{same['dqs']}, Laplacian {same['laplacian']}")


def per_model(rows, kind):
    """Each model's figures, to judge a change by its worst model too."""
    rows = [r for r in rows if r["kind"] == kind and not r.get("rigid")]
    print(f"{kind}: per model: bends | new pairs LBS, DQS/LBS, Lap/LBS, worst Lap-LBS in one "
          "bend | failed LBS/DQS/Lap (artist: of them in the artist's weights) | mean |dV| % "
          "LBS/DQS/Lap | max edge % LBS | LBS's pairs "
          "out of the correction's reach / LBS's")
    for model in dict.fromkeys(r["model"] for r in rows):
        mr = [r for r in rows if r["model"] == model]
        tot = {m: sum(r[m]["pairs"] for r in mr) for m in METHODS}
        worst = max(r["laplacian"]["pairs"] - r["lbs"]["pairs"] for r in mr)
        failed = "/".join(str(sum(r[m]["miss"] > FOLLOW for r in mr)) for m in METHODS)
        if kind == "artist" and any(r["lbs"]["miss"] > FOLLOW for r in mr):
            weights = weights_failures(mr)
            failed += f" (weights {'/'.join(str(weights[m]) for m in METHODS)})"
        dv = [r for r in mr if r["lbs"]["dv"] != "-"]
        dvs = "/".join(f"{np.mean([abs(r[m]['dv']) for r in dv]):.2f}" for m in METHODS) \
            if dv else "-"
        edge = max(r["lbs"]["edge"] for r in mr)
        out = sum(r["lbs"]["out"] for r in mr) / max(tot["lbs"], 1)
        print(f"{kind}: {model[:16]:<16} {len(mr):>4} | {tot['lbs']:>6} "
              f"{tot['dqs'] / max(tot['lbs'], 1):5.2f} {tot['laplacian'] / max(tot['lbs'], 1):5.2f}"
              f" {worst:>5} | {failed} | {dvs} | {edge:.0f} | {out:.2f}")


def rig_bends(name, kind, mesh, sk, w, params=None, joints="all", max_joints=0,
              quiet=True) -> list:
    """The rows of every bend of one rig (each bone at each of ``ANGLES``), printed
    unless ``quiet``."""
    rows = []
    rest_pairs = set(map(tuple, self_intersecting_pairs(mesh.vertices, mesh.faces).tolist()))
    closed = closed_faces(mesh)
    v0 = occupied_volume(mesh.vertices, mesh.faces[closed]) if len(closed) else None
    deformer = LaplacianDeformer(mesh, sk, w, params)
    W = weight_matrix(w, sk.n_joints)
    bones = limb_joints(sk) if joints == "limbs" else articulation_bones(sk)
    if max_joints:
        bones = bones[:max_joints]
    for pivot, tip in bones:
        bend = Bend(mesh, sk, W, rest_pairs, closed, v0, pivot, tip, deformer)
        if not bend.ok:
            # a bone no vertex is weighted to: its bends move nothing (failed); one whose
            # vertices follow it wholly, with no blend, turns them rigidly
            if bend.moves_nothing:
                for angle in ANGLES:
                    rows.append(nothing_moved(kind, name, sk.names[pivot], angle))
                    if not quiet:
                        print(f"{name[:12]:<12} {kind:<8} {sk.names[pivot][:14]:<14} "
                              f"{angle:>4.0f} | moves no vertex (no weight on its joints): "
                              "failed, miss inf", flush=True)
            else:
                # left out, but counted: the summary says how many
                rows.append({"kind": kind, "model": name, "joint": sk.names[pivot],
                             "rigid": True})
                if not quiet:
                    print(f"{name[:12]:<12} {kind:<8} {sk.names[pivot][:14]:<14}      | "
                          "left out: its vertices follow it wholly, no blend", flush=True)
            continue
        deformer.select(tip)
        for angle in ANGLES:
            pose = bend.pose(deformer, pivot, tip, angle)
            T = joint_transforms(sk, pose)
            lbs = deformer.lbs(transforms=T)
            out = {"lbs": lbs, "laplacian": deformer.deform(pose),
                   "dqs": dual_quaternion_skinning(mesh.vertices, sk, w, transforms=T)}
            row = {"kind": kind, "model": name, "shown": deformer.last_result,
                   "joint": sk.names[pivot], "angle": angle}
            for m in METHODS:
                row[m] = bend.measure(out[m], lbs, T, deformer.guard_faces)
            # what the user sees while the mouse moves: the drag's moving frame
            row["frame"] = bend.measure(deformer.drag_frame(pose), lbs, T, deformer.guard_faces)
            row["frame_shown"] = deformer.last_result
            rows.append(row)
            if not quiet:
                a, d, b = row["lbs"], row["dqs"], row["laplacian"]
                print(f"{name[:12]:<12} {kind:<8} {sk.names[pivot][:14]:<14} "
                      f"{angle:>4.0f} | {a['pairs']:>5} {fmt(a['dv'])} {a['edge']:6.1f}"
                      f" {a['miss']:5.2f} | {d['pairs']:>5} {fmt(d['dv'])} {d['edge']:6.1f} "
                      f"{d['miss']:5.2f} | {b['pairs']:>5} {fmt(b['dv'])} "
                      f"{b['edge']:6.1f} {b['miss']:5.2f} {b['move']:5.1f} "
                      f"{b['far']:6.3f} {row['shown']}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", default="artist,pipeline")
    ap.add_argument("--models", default="", help="comma-separated names (default: all)")
    ap.add_argument("--joints", default="all", choices=("all", "limbs"),
                    help="bend every articulation joint, or the elbows and knees only")
    ap.add_argument("--max-joints", type=int, default=0, help="bends per model (0: all)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="change a deform parameter, e.g. --set roi_extent=1.5")
    ap.add_argument("--quiet", action="store_true", help="print the totals only")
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
        sources.append(pipeline_rigs(models, params))
    rows = []
    header = (f"{'model':<12} {'rig':<8} {'joint':<14} {'deg':>4} | {'LBS':>5} {'dV%':>6} "
              f"{'edge%':>6} {'miss':>5} | {'DQS':>5} {'dV%':>6} {'edge%':>6} {'miss':>5} | "
              f"{'Lap':>5} "
              f"{'dV%':>6} {'edge%':>6} {'miss':>5} {'move':>5} {'far%':>6}")
    print(header)
    print("-" * len(header))
    for source in sources:
        for name, kind, mesh, sk, w in source:
            rows += rig_bends(name, kind, mesh, sk, w, params, args.joints, args.max_joints,
                              args.quiet)
    for kind in sorted({r["kind"] for r in rows}):
        summary(rows, kind)
    for kind in sorted({r["kind"] for r in rows}):
        per_model(rows, kind)


if __name__ == "__main__":
    main()
