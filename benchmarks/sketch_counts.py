"""Reference bones per real model and sketch style, and how many messy duplicates merge.

For every RigNet model (``ID_remesh.obj``) and the rigged hand, elephant and
wolf, analyses the careful, quick and messy sessions and prints strokes ->
sketched bones -> reference bones, and for the messy session how many of its
duplicate strokes (a chain redrawn from another view) share a reference bone
with the stroke they duplicate.

Run from the project root:  python benchmarks/sketch_counts.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from skeletor_core.io import load_mesh, read_sketch  # noqa: E402
from skeletor_core.sketch import analyse_sketch  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"
MODELS = ([("rignet", i) for i in ("11814", "1347", "15930", "17364", "2982", "8184", "8330",
                                   "9000")]
          + [("rigged", n) for n in ("hand", "elephant", "wolf")])


def duplicate_pairs(quick, messy):
    """``(duplicate, original)``: a messy stroke that is not the next quick one redraws the last."""
    pairs, k = [], 0
    for j, s in enumerate(messy.strokes):
        if k < len(quick.strokes):
            q = quick.strokes[k]
            if (np.allclose(q.camera.position, s.camera.position)
                    and np.linalg.norm(q.points[0] - s.points[0]) < 40):
                k += 1
                continue
        pairs.append((j, j - 1))
    return pairs


def main() -> int:
    if not SHARED.exists():
        print(f"shared data not found at {SHARED}")
        return 1
    print("strokes -> sketched bones -> reference bones")
    print(f"{'model':>9} {'careful':>14} {'quick':>14} {'messy':>14} {'dups merged':>12}")
    merged_all = total_all = 0
    for folder, name in MODELS:
        mesh = load_mesh(SHARED / folder / (f"{name}_remesh.obj" if folder == "rignet"
                                            else f"{name}.obj"))
        cells, sessions = [], {}
        for style in ("careful", "quick", "messy"):
            session = read_sketch(SHARED / folder / "sketches" / f"{name}.{style}.sketch.json")
            an = analyse_sketch(mesh, session.strokes)
            sessions[style] = (session, an)
            cells.append(f"{len(session.strokes)}->{len(an.sketched_bones)}->"
                         f"{len(an.reference_bones)}")
        (quick, _), (messy, an) = sessions["quick"], sessions["messy"]
        pairs = duplicate_pairs(quick, messy)
        merged = sum(any(d in r.strokes and o in r.strokes for r in an.reference_bones)
                     for d, o in pairs)
        merged_all += merged
        total_all += len(pairs)
        print(f"{name:>9} {cells[0]:>14} {cells[1]:>14} {cells[2]:>14} "
              f"{f'{merged}/{len(pairs)}':>12}")
    print(f"messy duplicates merged with their original: {merged_all}/{total_all}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
