"""Skeleton quality against artist rigs (issue 4): CD-J2J, CD-J2B, CD-B2B, joint precision/recall.

On every shared RigNet model (``rignet/ID_remesh.obj`` with ``ID_ori_rig.txt``)
and rigged model (``rigged/NAME.obj`` with ``NAME.tgf``), for the careful,
quick, messy and taps sketch sessions, three skeletons are compared with the
artist's, all in percent of the mesh's longest bounding-box side:

* ``skeletor``: the whole method (sketch analysis, segmentation, skeleton);
  its joints are those whose kind is not ``node``, its bones every
  parent-child segment;
* ``strokes``: the floor of the strokes alone: each stroke point's ray
  midpoint between the first two surface layers, in order, as a bone, and
  the stroke's two ends as joints;
* ``contraction``: skeletor's mesh contraction (Au et al. 2008, the method the
  thesis compares with in 6.5; the ``skeletor`` package of navis-org,
  ``pip install skeletor``, optional): every vertex of its skeleton is a joint,
  since it has no notion of articulation.  Independent of the session.

Metrics:

* CD-J2J: symmetric mean nearest-joint distance;
* CD-J2B: symmetric mean distance from each skeleton's joints to the other's bones;
* CD-B2B: symmetric mean nearest distance between points sampled every 0.5%
  of the longest side along both skeletons' bones;
* precision / recall: predicted and artist joints matched one to one
  (Hungarian, on distance); a pair counts when closer than the artist
  joint's local radius (the mean length of 8 rays from the joint,
  perpendicular to its bone, to the surface);
* tree: over every two such matched pairs joined in the artist's tree, the
  length of the path between the two joints along the skeleton's bones
  against that between their artist joints along the artist's, the mean
  absolute difference; a pair the skeleton does not join at all (a forest:
  a head cut off the body) counts the artist's whole path.  Positions alone
  cannot see a wrong tree: a head hanging from a hand makes the head-hand
  path short.

Goals (issue 12, means over models): in every style CD-J2J, CD-J2B and
CD-B2B at most the strokes floor's and precision >= 0.65; careful CD-J2J
<= 1.5 and recall >= 0.9; taps CD-J2J <= 1.6 and recall >= 0.9; quick and
messy CD-J2J <= 3.0 and recall >= 0.7.  No catastrophes: no model and style
whose CD-J2J exceeds its floor's by more than half (flagged in the table).

Run from the project root::

    python benchmarks/rig_quality.py [--styles careful quick messy taps] [--models 11814 hand]
                                     [--no-contraction] [--json out.json] [--render DIR]

With ``--styles careful half`` it also compares drawing one side (the
``half`` sessions, ``"mirror": true``) with the careful session (issue 16):
J2J, J2B, B2B as ratios, recall as a difference, the mirror error (each
articulation joint reflected across the mesh's plane, its distance to the
nearest one, percent of the longest side) and the strokes drawn.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
RIGNET_IDS = ("11814", "1347", "15930", "17364", "2982", "8184", "8330", "9000")
RIGGED = ("hand", "elephant", "wolf")
STYLES = ("careful", "quick", "messy", "taps")
# issue 12's goals per style: J2J at most, recall at least (every style: J2J, J2B and B2B at
# most the strokes floor's, precision >= 0.65)
GOALS = {"careful": (1.5, 0.90), "taps": (1.6, 0.90), "quick": (3.0, 0.70),
         "messy": (3.0, 0.70)}
MIN_PRECISION = 0.65
# a joint nearer than this fraction of the longest side to the surface is on the skin, and
# the faces that near it are the skin it lies on (local_radius)
SELF_HIT = 1e-4


# --------------------------------------------------------------------------- ground truth


def load_rignet_rig(path):
    """Artist joints (J, 3) and bones (B, 2) of a RigNet rig, ``*_dup_*`` joints merged."""
    pos, edges = {}, []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "joints":
            pos[parts[1]] = np.array([float(x) for x in parts[2:5]])
        elif parts[0] == "hier":
            edges.append((parts[1], parts[2]))

    def base(name):
        return name.split("_dup_")[0] if "_dup_" in name else name

    names = sorted({base(n) for n in pos})
    index = {n: i for i, n in enumerate(names)}
    joints = np.array([pos[n] for n in names])
    bones = sorted({(index[base(a)], index[base(b)]) for a, b in edges if base(a) != base(b)})
    return joints, np.array(bones, dtype=np.int64).reshape(-1, 2)


def load_tgf(path):
    """Joints (J, 3) and bones (B, 2) of a ``.tgf`` rig (1-based, ``#`` between)."""
    joints, bones, section = [], [], 0
    for line in Path(path).read_text().splitlines():
        s = line.split()
        if not s:
            continue
        if s[0] == "#":
            section = 1
            continue
        if section == 0:
            joints.append([float(x) for x in s[1:4]])
        else:
            bones.append((int(s[0]) - 1, int(s[1]) - 1))
    return np.array(joints), np.array(bones, dtype=np.int64).reshape(-1, 2)


def models():
    """(name, mesh path, joints, bones, sketch path pattern) of every available model."""
    out = []
    for mid in RIGNET_IDS:
        mesh = SHARED / "rignet" / f"{mid}_remesh.obj"
        rig = SHARED / "rignet" / f"{mid}_ori_rig.txt"
        if mesh.exists() and rig.exists():
            j, b = load_rignet_rig(rig)
            sketches = SHARED / "rignet" / "sketches" / f"{mid}.{{}}.sketch.json"
            out.append((mid, mesh, j, b, sketches))
    for name in RIGGED:
        mesh = SHARED / "rigged" / f"{name}.obj"
        rig = SHARED / "rigged" / f"{name}.tgf"
        if mesh.exists() and rig.exists():
            j, b = load_tgf(rig)
            sketches = SHARED / "rigged" / "sketches" / f"{name}.{{}}.sketch.json"
            out.append((name, mesh, j, b, sketches))
    return out


# --------------------------------------------------------------------------- metrics


def sample_bones(joints, bones, step):
    """Points every ``step`` along every bone (both ends included)."""
    pts = [joints]
    for a, b in bones:
        length = np.linalg.norm(joints[b] - joints[a])
        n = int(np.ceil(length / step))
        if n > 1:
            t = np.linspace(0, 1, n + 1)[1:-1, None]
            pts.append(joints[a] + t * (joints[b] - joints[a]))
    return np.vstack(pts)


def point_to_bones(points, joints, bones):
    """(N,) distance of each point to the nearest bone segment (or joint if no bones)."""
    if len(bones) == 0:
        return cKDTree(joints).query(points)[0]
    a = joints[bones[:, 0]]
    ab = joints[bones[:, 1]] - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(points))
    for s in range(0, len(points), 512):
        p = points[s:s + 512]
        t = np.clip(np.einsum("nbd,bd->nb", p[:, None] - a[None], ab) / ab2, 0, 1)
        c = a[None] + t[..., None] * ab[None]
        out[s:s + 512] = np.linalg.norm(c - p[:, None], axis=2).min(axis=1)
    return out


def local_radius(mesh, joints, bones, n_rays=8):
    """Mean distance from each joint to the surface along rays perpendicular to its bone.

    A joint within ``SELF_HIT`` of the longest side from the surface is on the
    skin (an artist joint such as 9000's knees): the faces that near it are the
    skin it sits on, and their hits are dropped (a point-to-triangle distance,
    not the ray's length, so an oblique ray grazing that skin does not count).
    Its radius is then half the chord across the limb through it, the first
    remaining hit along ``+v`` plus that along ``-v`` (0 where the ray leaves
    the mesh), over the ray pairs with a hit: the limb's radius, not zero.
    A joint inside keeps the mean of its rays' first hits (for it the same
    half chord where both rays of a pair hit).
    """
    parent = {int(b): int(a) for a, b in bones}
    child = {}
    for a, b in bones:
        child.setdefault(int(a), int(b))
    dirs = []
    for j in range(len(joints)):
        other = parent.get(j, child.get(j))
        d = joints[j] - joints[other] if other is not None else np.array([0.0, 1.0, 0.0])
        n = np.linalg.norm(d)
        dirs.append(d / n if n > 0 else np.array([0.0, 1.0, 0.0]))
    dirs = np.array(dirs)
    helper = np.where(np.abs(dirs[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(dirs, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(dirs, e1)
    n_rays += n_rays % 2  # opposite rays pair up into chords
    ang = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    rays = (np.cos(ang)[None, :, None] * e1[:, None] + np.sin(ang)[None, :, None] * e2[:, None])
    origins = np.repeat(joints, n_rays, axis=0)
    tm = mesh.trimesh()
    locs, ray, tri = tm.ray.intersects_location(origins, rays.reshape(-1, 3), multiple_hits=True)
    hit = np.linalg.norm(locs - origins[ray], axis=1)
    side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    near = SELF_HIT * side
    skin = np.abs(trimesh.proximity.closest_point(tm, joints)[1]) < near
    owner = ray // n_rays
    keep = np.ones(len(hit), dtype=bool)
    on = skin[owner]
    if on.any():
        faces = tm.triangles[tri[on]]
        closest = trimesh.triangles.closest_point(faces, joints[owner[on]])
        keep[on] = np.linalg.norm(closest - joints[owner[on]], axis=1) > near
    dist = np.full(len(origins), np.inf)
    np.minimum.at(dist, ray[keep], hit[keep])
    dist = np.where(np.isfinite(dist), dist, np.nan).reshape(len(joints), n_rays)
    radius = np.nanmean(dist, axis=1)
    if skin.any():
        half = n_rays // 2
        pair = np.stack([dist[skin, :half], dist[skin, half:]], axis=2)
        chord = np.where(np.isnan(pair).all(axis=2), np.nan, np.nansum(pair, axis=2))
        with np.errstate(invalid="ignore"):
            radius[skin] = 0.5 * np.nanmean(chord, axis=1)
    fallback = cKDTree(mesh.vertices).query(joints)[0]
    return np.where(np.isfinite(radius), radius, fallback)


def compare(pred_joints, pred_bones, pred_all, gt_joints, gt_bones, radius, side):
    """CD-J2J, CD-J2B, CD-B2B (percent of ``side``), precision, recall."""
    if len(pred_joints) == 0:
        return dict(j2j=np.nan, j2b=np.nan, b2b=np.nan, precision=0.0, recall=0.0,
                    tree=np.nan, n_pred=0, n_gt=len(gt_joints))
    d_pg = cKDTree(gt_joints).query(pred_joints)[0]
    d_gp = cKDTree(pred_joints).query(gt_joints)[0]
    j2j = 0.5 * (d_pg.mean() + d_gp.mean())
    j2b = 0.5 * (point_to_bones(pred_joints, gt_joints, gt_bones).mean()
                 + point_to_bones(gt_joints, pred_all, pred_bones).mean())
    step = 0.005 * side
    sp = sample_bones(pred_all, pred_bones, step)
    sg = sample_bones(gt_joints, gt_bones, step)
    b2b = 0.5 * (cKDTree(sg).query(sp)[0].mean() + cKDTree(sp).query(sg)[0].mean())
    cost = np.linalg.norm(pred_joints[:, None] - gt_joints[None], axis=2)
    r, c = linear_sum_assignment(cost)
    hit = cost[r, c] < radius[c]
    hits = int(hit.sum())
    tree = tree_error(pred_joints[r[hit]], pred_bones, pred_all, c[hit], gt_joints, gt_bones)
    return dict(j2j=100 * j2j / side, j2b=100 * j2b / side, b2b=100 * b2b / side,
                precision=hits / len(pred_joints), recall=hits / len(gt_joints),
                tree=100 * tree / side, n_pred=len(pred_joints), n_gt=len(gt_joints))


def tree_paths(points, bones, index):
    """(k, k) length of the path along ``bones`` (over ``points``) between the points
    ``index`` (inf where they are not joined)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = len(points)
    if len(bones) == 0:
        out = np.full((len(index), len(index)), np.inf)
        np.fill_diagonal(out, 0.0)
        return out
    w = np.linalg.norm(points[bones[:, 0]] - points[bones[:, 1]], axis=1) + 1e-300
    g = coo_matrix((w, (bones[:, 0], bones[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(g, directed=False, indices=np.asarray(index))[:, np.asarray(index)]


def tree_error(pred_matched, pred_bones, pred_all, gt_index, gt_joints, gt_bones):
    """Mean |path between two matched joints in the prediction - in the artist's rig|
    over every two matched pairs joined in the artist's tree; a pair the prediction does
    not join counts the artist's path (nan with fewer than two)."""
    if len(gt_index) < 2:
        return np.nan
    # the matched joints are points of the prediction's bone graph
    pred_index = cKDTree(pred_all).query(pred_matched)[1]
    dp = tree_paths(pred_all, np.asarray(pred_bones, dtype=np.int64).reshape(-1, 2), pred_index)
    dg = tree_paths(gt_joints, gt_bones, gt_index)
    iu = np.triu_indices(len(gt_index), 1)
    a, b = dp[iu], dg[iu]
    ok = np.isfinite(b)
    err = np.where(np.isfinite(a[ok]), np.abs(a[ok] - b[ok]), b[ok])
    return float(err.mean()) if ok.any() else np.nan


# --------------------------------------------------------------------------- the three methods


def skeletor_method(mesh, session):
    from skeletor_core.pipeline import rig

    result = rig(mesh, session, until="skeleton")
    sk = result.skeleton
    art = np.array([j for j in range(sk.n_joints) if sk.kinds[j] != "node"], dtype=np.int64)
    child = np.flatnonzero(sk.parents >= 0)
    bones = np.stack([sk.parents[child], child], axis=1)
    return sk.positions[art], bones, sk.positions, result, mirror_stats(mesh, result)


def mirror_stats(mesh, result):
    """Mirror error of a rig (issue 16): each articulation joint reflected across the
    mesh's plane, its distance to the nearest articulation joint, mean and max in percent
    of the longest side; and the plane's confidence.  Empty without a plane."""
    from skeletor_core.mirror import mirror_error
    from skeletor_core.symmetry import find_symmetry_plane

    plane = find_symmetry_plane(mesh)
    if plane is None or result.skeleton is None:
        return {}
    side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    err = 100 * mirror_error(plane, result.skeleton) / side
    return dict(mirror=float(err.mean()) if len(err) else np.nan,
                mirror_max=float(err.max()) if len(err) else np.nan,
                plane_confidence=plane.confidence)


def strokes_method(mesh, session):
    """Each stroke's ray midpoints (first two layers) as a bone; its ends as joints."""
    joints, bones, allpts = [], [], []
    tm = mesh.trimesh()
    for st in session.strokes:
        o, d = st.camera.rays(st.points)
        locs, ray, _ = tm.ray.intersects_location(o, d, multiple_hits=True)
        pts = []
        for i in range(len(o)):
            sel = ray == i
            if not sel.any():
                continue
            hits = locs[sel]
            order = np.argsort((hits - o[i]) @ d[i])
            hits = hits[order]
            pts.append(0.5 * (hits[0] + hits[1]) if len(hits) > 1 else hits[0])
        if len(pts) < 2:
            continue
        pts = np.array(pts)
        base = sum(len(p) for p in allpts)
        allpts.append(pts)
        bones += [(base + k, base + k + 1) for k in range(len(pts) - 1)]
        joints += [pts[0], pts[-1]]
    if not allpts:
        return np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros((0, 3))
    return np.array(joints), np.array(bones, dtype=np.int64), np.vstack(allpts)


def contraction_method(mesh):
    """skeletor's mesh contraction (Au et al. 2008) and its wavefront skeletonisation."""
    import skeletor as sk
    import trimesh

    tm = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
    fixed = sk.pre.fix_mesh(tm, remove_disconnected=5, inplace=False)
    # the package's documented defaults: contraction to epsilon 0.1, then one wave
    cont = sk.pre.contract(fixed, epsilon=0.1, iter_lim=100, progress=False)
    skel = sk.skeletonize.by_wavefront(cont, waves=1, step_size=1, progress=False)
    pts = np.asarray(skel.vertices)
    edges = np.asarray(skel.edges, dtype=np.int64).reshape(-1, 2)
    return pts, edges, pts


# --------------------------------------------------------------------------- driver


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--styles", nargs="+", default=list(STYLES))
    ap.add_argument("--models", nargs="+")
    ap.add_argument("--no-contraction", action="store_true")
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--render", metavar="DIR",
                    help="write a PNG per model and style here: the artist's skeleton, the "
                         "tool's and the strokes floor's over the mesh, in three views")
    args = ap.parse_args(argv)

    have_contraction = not args.no_contraction
    if have_contraction:
        try:
            import skeletor  # noqa: F401
        except ImportError:
            print("skeletor (navis-org) is not installed: pip install skeletor; "
                  "the contraction column is left out")
            have_contraction = False

    rows = []
    for name, mesh_path, gt_j, gt_b, sketch_pattern in models():
        if args.models and name not in args.models:
            continue
        mesh = load_mesh(mesh_path)
        side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
        radius = local_radius(mesh, gt_j, gt_b)
        if have_contraction:
            t = time.perf_counter()
            try:
                pj, pb, pa = contraction_method(mesh)
                m = compare(pj, pb, pa, gt_j, gt_b, radius, side)
            except Exception as exc:  # noqa: BLE001 (the package fails on some meshes)
                print(f"{name}: contraction failed: {exc}")
                m = dict(j2j=np.nan, j2b=np.nan, b2b=np.nan, precision=np.nan, recall=np.nan)
            m.update(model=name, style="-", method="contraction", seconds=time.perf_counter() - t)
            rows.append(m)
        for style in args.styles:
            spath = Path(str(sketch_pattern).format(style))
            if not spath.exists():
                continue
            session = read_sketch(spath)
            floor = strokes_method(mesh, session)
            m = compare(*floor, gt_j, gt_b, radius, side)
            m.update(model=name, style=style, method="strokes")
            rows.append(m)
            t = time.perf_counter()
            result = None
            try:
                pj, pb, pa, result, extra = skeletor_method(mesh, session)
                m = compare(pj, pb, pa, gt_j, gt_b, radius, side)
                m.update(extra)
            except Exception as exc:  # noqa: BLE001 (a failure is a row of the table)
                print(f"{name} {style}: skeletor failed: {type(exc).__name__}: {exc}")
                m = dict(j2j=np.nan, j2b=np.nan, b2b=np.nan, precision=0.0, recall=0.0)
            m.update(model=name, style=style, method="skeletor", seconds=time.perf_counter() - t,
                     strokes_drawn=len(session.strokes), mirror_session=session.mirror)
            if style == "half" and "mirror" not in m:
                m["mirror_noop"] = mirror_changes_nothing(mesh, session)
            rows.append(m)
            if args.render and result is not None:
                render(Path(args.render) / f"{name}.{style}.png", mesh, gt_j, gt_b, result,
                       floor, session, f"{name} {style}: tool J2J {m['j2j']:.2f} "
                       f"R {m['recall']:.2f} | floor J2J {rows[-2]['j2j']:.2f}")
        print(f"  done {name}", file=sys.stderr)

    report(rows, args.styles)
    if "half" in args.styles and "careful" in args.styles:
        mirror_report(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)


def report(rows, styles):
    """The per-model table (tool and floor side by side) and the means with the goals."""
    keys = ("j2j", "j2b", "b2b", "precision", "recall")
    by = {(r["model"], r["style"], r["method"]): r for r in rows}
    head = (f"{'model':>9} {'style':>8} | {'tool J2J':>8} {'tree':>5} {'J2B':>5} {'B2B':>5} "
            f"{'P':>4} {'R':>4} | {'floor J2J':>9} {'J2B':>5} {'B2B':>5} {'P':>4} {'R':>4} | "
            f"{'pred':>4} {'gt':>3}")
    print(head)
    print("-" * len(head))
    for (model, style, method), r in by.items():
        if method != "skeletor":
            continue
        f = by[(model, style, "strokes")]
        flag = "  CATASTROPHE" if r["j2j"] > 1.5 * f["j2j"] else ""
        print(f"{model:>9} {style:>8} | {r['j2j']:8.2f} {r.get('tree', np.nan):5.2f} "
              f"{r['j2b']:5.2f} {r['b2b']:5.2f} "
              f"{r['precision']:4.2f} {r['recall']:4.2f} | {f['j2j']:9.2f} {f['j2b']:5.2f} "
              f"{f['b2b']:5.2f} {f['precision']:4.2f} {f['recall']:4.2f} | "
              f"{r.get('n_pred', 0):>4} {r.get('n_gt', 0):>3}{flag}")
    print()
    print("means over models (goals of issue 12: J2J, J2B, B2B at most the floor's, P >= "
          f"{MIN_PRECISION}, and per style J2J / R below)")
    print(f"{'style':>8} {'method':>12} | {'J2J':>6} {'J2B':>6} {'B2B':>6} {'prec':>5} "
          f"{'rec':>5} {'tree':>5} | goals")
    for style in list(styles) + ["-"]:
        means = {}
        for method in ("skeletor", "strokes", "contraction"):
            sel = [r for r in rows if r["style"] == style and r["method"] == method]
            if not sel:
                continue
            mean = {k: float(np.nanmean([r[k] for r in sel])) for k in keys}
            tree = [r.get("tree", np.nan) for r in sel]
            mean["tree"] = float(np.nanmean(tree)) if np.isfinite(tree).any() else np.nan
            means[method] = mean
            g = ""
            if method == "skeletor" and "strokes" in {m for _, s_, m in by if s_ == style}:
                floor = {k: float(np.nanmean([r[k] for r in rows if r["style"] == style
                                               and r["method"] == "strokes"])) for k in keys}
                j2j_goal, rec_goal = GOALS.get(style, (np.inf, 0.0))
                worst = max(r["j2j"] / max(by[(r["model"], style, "strokes")]["j2j"], 1e-9)
                            for r in sel)
                checks = [
                    ("J2J<=floor", mean["j2j"] <= floor["j2j"]),
                    ("J2B<=floor", mean["j2b"] <= floor["j2b"]),
                    ("B2B<=floor", mean["b2b"] <= floor["b2b"]),
                    (f"P>={MIN_PRECISION}", mean["precision"] >= MIN_PRECISION),
                    (f"J2J<={j2j_goal}", mean["j2j"] <= j2j_goal),
                    (f"R>={rec_goal}", mean["recall"] >= rec_goal),
                    (f"worst J2J/floor {worst:.2f}<=1.5", worst <= 1.5),
                ]
                g = " ".join(f"{label}:{'met' if ok else 'NOT'}" for label, ok in checks)
            print(f"{style:>8} {method:>12} | {mean['j2j']:6.2f} {mean['j2b']:6.2f} "
                  f"{mean['b2b']:6.2f} {mean['precision']:5.2f} {mean['recall']:5.2f} "
                  f"{mean['tree']:5.2f} | {g}"
                  f"  (n={len(sel)})")


def mirror_changes_nothing(mesh, session) -> bool:
    """On a mesh without a plane, mirror mode leaves the rig exactly as drawn."""
    import dataclasses

    from skeletor_core.pipeline import rig

    a = rig(mesh, dataclasses.replace(session, mirror=False), until="skeleton").skeleton
    b = rig(mesh, dataclasses.replace(session, mirror=True), until="skeleton").skeleton
    return bool(np.array_equal(a.positions, b.positions) and np.array_equal(a.parents, b.parents))


def mirror_report(rows):
    """Drawing one side (issue 16): the half session against the careful one, per model."""
    by = {(r["model"], r["style"]): r for r in rows if r["method"] == "skeletor"}
    print()
    print("mirror mode: half (one side drawn, \"mirror\": true) against careful")
    head = (f"{'model':>9} {'mirror':>6} | {'J2J':>11} {'J2B':>11} {'B2B':>11} | "
            f"{'recall':>11} | {'mirror err':>11} {'careful':>7} | {'strokes':>9}")
    print(head)
    print("-" * len(head))
    sym, flat = [], []
    for model in dict.fromkeys(r["model"] for r in rows):
        h, c = by.get((model, "half")), by.get((model, "careful"))
        if h is None or c is None:
            continue
        ratio = {k: h[k] / c[k] if c[k] else np.nan for k in ("j2j", "j2b", "b2b")}
        strokes = h["strokes_drawn"] / c["strokes_drawn"]
        (sym if h.get("mirror_session") else flat).append((h, c, ratio, strokes))
        err = f"{h.get('mirror', np.nan):5.2f}/{h.get('mirror_max', np.nan):5.2f}"
        print(f"{model:>9} {bool(h.get('mirror_session'))!s:>6} | "
              + " ".join(f"{h[k]:5.2f} {ratio[k]:5.2f}" for k in ("j2j", "j2b", "b2b"))
              + f" | {h['recall']:5.2f} {h['recall'] - c['recall']:+5.2f} | {err:>11} "
              f"{c.get('mirror', np.nan):7.2f} | {h['strokes_drawn']:3d} {strokes:5.2f}")
    print("  (each metric: the half session's value, then half/careful; recall: value, half - "
          "careful; mirror err: mean/max % of the longest side, careful's mean beside)")
    if sym:
        def mean(vals):
            return float(np.nanmean(vals))

        print(f"symmetric models (n={len(sym)}), goals: ratios <= 1.10, recall >= -0.05, "
              "mirror err < 0.5, strokes ~0.6")
        for k in ("j2j", "j2b", "b2b"):
            vals = [r[2][k] for r in sym]
            print(f"  {k.upper()} half/careful: mean {mean(vals):.3f}  worst {np.nanmax(vals):.3f}"
                  f"  (of the means: {mean([r[0][k] for r in sym]) / mean([r[1][k] for r in sym]):.3f})")
        dr = [r[0]["recall"] - r[1]["recall"] for r in sym]
        print(f"  recall half - careful: mean {mean(dr):+.3f}  worst {np.nanmin(dr):+.3f}")
        me = [r[0].get("mirror", np.nan) for r in sym]
        mx = [r[0].get("mirror_max", np.nan) for r in sym]
        print(f"  mirror error: mean {mean(me):.3f}  worst model mean {np.nanmax(me):.3f}  "
              f"largest joint {np.nanmax(mx):.3f}  (careful rigs: "
              f"{mean([r[1].get('mirror', np.nan) for r in sym]):.3f})")
        st = [r[3] for r in sym]
        print(f"  strokes half/careful: mean {mean(st):.3f}  "
              f"(total {sum(r[0]['strokes_drawn'] for r in sym)} / "
              f"{sum(r[1]['strokes_drawn'] for r in sym)})")
    for h, _, _, _ in flat:
        print(f"not symmetric: {h['model']}: no plane; the same session with \"mirror\": true "
              f"gives {'the same' if h.get('mirror_noop') else 'ANOTHER'} rig")


def render(path, mesh, gt_j, gt_b, result, floor, session, title):
    """Front, side and top views: mesh (grey), artist (green), tool (red), floor (blue).

    Tool joints are coloured by kind (junction black, boundary orange, end red,
    joint magenta); the tool's reference bones are thin dashed grey lines, and
    the taps of the session (their rays' nearest skeleton points) blue crosses.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sk = result.skeleton
    fj, fb, fa = floor
    colours = {"junction": "k", "boundary": "orange", "end": "red", "joint": "magenta"}
    views = (("front (x, y)", 0, 1), ("side (z, y)", 2, 1), ("top (x, z)", 0, 2))
    fig, axes = plt.subplots(1, 3, figsize=(18, 7))
    rng = np.random.default_rng(0)
    verts = mesh.vertices[rng.choice(mesh.n_vertices, min(mesh.n_vertices, 6000),
                                     replace=False)]
    for ax, (label, a, b) in zip(axes, views):
        ax.scatter(verts[:, a], verts[:, b], s=0.3, c="0.8")
        for rb in result.analysis.reference_bones:
            ax.plot(rb.points[:, a], rb.points[:, b], "--", c="0.5", lw=0.6)
        for i, k in gt_b:
            ax.plot(gt_j[[i, k], a], gt_j[[i, k], b], c="g", lw=2.5, alpha=0.6)
        ax.scatter(gt_j[:, a], gt_j[:, b], c="g", s=40, alpha=0.6)
        for i, k in fb:
            ax.plot(fa[[i, k], a], fa[[i, k], b], c="b", lw=0.8, alpha=0.6)
        ax.scatter(fj[:, a], fj[:, b], c="b", s=12, marker="s", alpha=0.6)
        for j in range(sk.n_joints):
            p = sk.parents[j]
            if p >= 0:
                ax.plot(sk.positions[[p, j], a], sk.positions[[p, j], b], c="r", lw=1.2)
        for j in range(sk.n_joints):
            if sk.kinds[j] != "node":
                ax.scatter(sk.positions[j, a], sk.positions[j, b], c=colours[sk.kinds[j]],
                           s=30, zorder=5, edgecolors="w", linewidths=0.5)
                ax.annotate(str(j), sk.positions[j, [a, b]], fontsize=6)
        ax.set_aspect("equal")
        ax.set_title(label)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    main()
