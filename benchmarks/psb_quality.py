"""Segmentation quality on the Princeton Mesh Segmentation Benchmark copy in shared data.

For each model ``ID`` of ``psb/`` with a sketch session ``psb/sketches/ID.sketch.json``
(one stroke per part of annotator 0's segmentation), run sketch analysis and
segmentation and compare the labels with every person's segmentation
``psb/seg/ID/ID_K.seg`` by the Rand Index error (1 - Rand index over face
pairs, as in Chen, Golovinskiy and Funkhouser 2009), computed from the
contingency table.  Errors are averaged over the people of a model, then over
the models of a category, and over all models.

Rows: Eq. 5.4.6, Eq. 5.4.2, and the baseline that labels each face by its
nearest reference bone; plus the anchors measured on the same data (people
against each other, everything in one part, and annotator 0's own
segmentation, the floor of the ``vs all`` column for a method that follows
the strokes exactly).  Columns ``vs all`` (mean over
every person) and ``vs src`` (against annotator 0, whose parts the strokes
were drawn on).

Run from the project root::

    python benchmarks/psb_quality.py            # all models
    python benchmarks/psb_quality.py --ids 1 2  # some models
    python benchmarks/psb_quality.py --per-model

Needs the sketch stage (``skeletor_core.sketch.analyse_sketch``) and the
shared data (``../shared/data`` or ``SKELETOR_SHARED_DATA``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.params import Params  # noqa: E402
from skeletor_core.segmentation import segment  # noqa: E402
from skeletor_core.segmentation.metric import bone_distances  # noqa: E402

SHARED = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))
PSB = SHARED / "psb"

CATEGORIES = {
    "human": range(1, 11),
    "hand": range(181, 191),
    "fourleg": range(381, 391),
    "armadillo": (281,),
    "octopus": (121,),
    "teddy": (161,),
    "ant": (81,),
    "bird": (241,),
}


def category_of(model_id: int) -> str:
    for name, ids in CATEGORIES.items():
        if model_id in ids:
            return name
    return "other"


def rand_index_error(a, b) -> float:
    """1 - Rand index of two labellings of the same faces, from their contingency table.

    Parameters
    ----------
    a, b : (F,) int
        Labels per face (any integers).

    Returns
    -------
    float
        The fraction of face pairs on which the two disagree (same part in
        one, different parts in the other).
    """
    a = np.asarray(a)
    b = np.asarray(b)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"a and b must be 1-D of the same length, got {a.shape} and {b.shape}")
    n = len(a)
    if n < 2:
        return 0.0
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    nij = np.unique(ai.astype(np.int64) * (bi.max() + 1) + bi, return_counts=True)[1]
    na = np.bincount(ai).astype(np.float64)
    nb = np.bincount(bi).astype(np.float64)
    nij = nij.astype(np.float64)

    def pairs(x):
        return float((x * (x - 1) / 2).sum())

    total = n * (n - 1) / 2
    # disagreements = pairs together in a only + pairs together in b only
    disagree = pairs(na) + pairs(nb) - 2 * pairs(nij)
    return disagree / total


def read_seg(path: Path) -> np.ndarray:
    return np.loadtxt(path, dtype=np.int64).ravel()


def human_segmentations(model_id: int) -> list:
    folder = PSB / "seg" / str(model_id)
    files = sorted(folder.glob(f"{model_id}_*.seg"),
                   key=lambda p: int(p.stem.split("_")[1]))
    return [read_seg(p) for p in files]


def nearest_bone_labels(mesh, bones) -> np.ndarray:
    """The baseline: each face labelled by the reference bone nearest its centroid."""
    d, _ = bone_distances(mesh.face_centroids, [b.points for b in bones])
    return np.argmin(d, axis=1)


def per_stroke_bones(analysis, n_strokes: int) -> list:
    """One reference bone per stroke that hit: its pieces' points joined, their seeds united."""
    from skeletor_core.types import ReferenceBone

    out = []
    for s in range(n_strokes):
        pieces = sorted((b for b in analysis.sketched_bones if b.stroke == s), key=lambda b: b.piece)
        if not pieces:
            continue
        out.append(ReferenceBone(
            np.concatenate([b.points for b in pieces]),
            np.unique(np.concatenate([b.seed_faces for b in pieces])),
            strokes=(s,), members=tuple((b.stroke, b.piece) for b in pieces)))
    return out


def evaluate(labels, humans) -> tuple[float, float]:
    errs = [rand_index_error(labels, h) for h in humans]
    return float(np.mean(errs)), float(errs[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ids", type=int, nargs="*", help="model ids (default: every sketched one)")
    ap.add_argument("--per-model", action="store_true", help="print a line per model")
    ap.add_argument("--per-stroke", action="store_true",
                    help="diagnostic: skip the clustering of 4.4 and make one reference bone per "
                         "stroke (its pieces joined), to measure segmentation on its own")
    args = ap.parse_args(argv)
    if not (PSB / "sketches").is_dir():
        print(f"shared data not found at {PSB}", file=sys.stderr)
        return 1
    from skeletor_core.sketch import analyse_sketch

    ids = args.ids or sorted(int(p.name.split(".")[0]) for p in (PSB / "sketches").glob("*.sketch.json"))
    params = Params()
    methods = {
        "Eq. 5.4.6": replace(params, segmentation=replace(params.segmentation, metric="5.4.6")),
        "Eq. 5.4.2": replace(params, segmentation=replace(params.segmentation, metric="5.4.2")),
    }
    rows = {}  # method -> list of (id, err_all, err_src)
    timing = {m: [] for m in methods}
    counts = []  # (strokes, reference bones, strokes sharing a bone with another)
    for mid in ids:
        mesh = load_mesh(PSB / f"{mid}.off")
        humans = human_segmentations(mid)
        if any(len(h) != mesh.n_faces for h in humans):
            print(f"{mid}: face count differs from the segmentations, skipped", file=sys.stderr)
            continue
        session = read_sketch(PSB / "sketches" / f"{mid}.sketch.json")
        analysis = analyse_sketch(mesh, session.strokes, params)
        bones = (per_stroke_bones(analysis, len(session.strokes)) if args.per_stroke
                 else analysis.reference_bones)
        merged = sum(len(b.strokes) - 1 for b in analysis.reference_bones)
        counts.append((len(session.strokes), len(analysis.reference_bones), merged))
        line = {}
        for name, p in methods.items():
            t0 = time.perf_counter()
            seg = segment(mesh, bones, p)
            timing[name].append(time.perf_counter() - t0)
            line[name] = evaluate(seg.face_labels, humans)
        line["nearest bone"] = evaluate(nearest_bone_labels(mesh, bones), humans)
        # anchors
        people = []
        for k, h in enumerate(humans):
            others = [g for j, g in enumerate(humans) if j != k]
            if others:
                people.append(np.mean([rand_index_error(h, g) for g in others]))
        src_people = [rand_index_error(humans[0], g) for g in humans[1:]]
        line["people"] = (float(np.mean(people)) if people else float("nan"),
                          float(np.mean(src_people)) if src_people else float("nan"))
        line["one part"] = evaluate(np.zeros(mesh.n_faces, np.int64), humans)
        # the best a method that follows the strokes can do against everyone
        line["annotator 0"] = evaluate(humans[0], humans)
        for name, v in line.items():
            rows.setdefault(name, []).append((mid, *v))
        if args.per_model:
            cells = "  ".join(f"{n}={v[0]:.3f}/{v[1]:.3f}" for n, v in line.items())
            print(f"{mid:4d} {category_of(mid):9s} F={mesh.n_faces:6d} strokes={counts[-1][0]:2d} "
                  f"parts={len(bones):2d}  {cells}", flush=True)

    names = list(rows)
    cats = [c for c in CATEGORIES if any(category_of(r[0]) == c for r in rows[names[0]])]
    print()
    print("Rand Index error (lower is better), 'all' = mean over every person, "
          "'src' = vs annotator 0 (the strokes' source)")
    header = f"{'method':14s}" + "".join(f"{c:>16s}" for c in cats) + f"{'overall':>16s}"
    print(header)
    print(f"{'':14s}" + "".join(f"{'all':>8s}{'src':>8s}" for _ in cats + ['overall']))
    for name in names:
        arr = rows[name]
        cells = ""
        for c in cats:
            sel = np.array([(r[1], r[2]) for r in arr if category_of(r[0]) == c])
            cells += f"{np.nanmean(sel[:, 0]):8.3f}{np.nanmean(sel[:, 1]):8.3f}"
        allv = np.array([(r[1], r[2]) for r in arr])
        cells += f"{np.nanmean(allv[:, 0]):8.3f}{np.nanmean(allv[:, 1]):8.3f}"
        print(f"{name:14s}{cells}")
    n_strokes, n_refs, n_merged = (sum(c[k] for c in counts) for k in range(3))
    print()
    print(f"reference bones: {n_refs} for {n_strokes} strokes (one per part of annotator 0); "
          f"{n_merged} strokes merged into another stroke's bone"
          + (" (--per-stroke: one bone per stroke used)" if args.per_stroke else ""))
    for name, t in timing.items():
        print(f"{name}: segmentation median {np.median(t) * 1000:.0f} ms over {len(t)} models")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
