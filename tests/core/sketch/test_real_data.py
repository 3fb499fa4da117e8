"""Real models with their simulated sketch sessions (careful, quick, messy).

The headless rigger must succeed up to the sketch stage on every RigNet model
and on the rigged hand, elephant and wolf, and the duplicate strokes of the
messy sessions (a chain redrawn from a view 25-60 degrees away) must merge
with the stroke they duplicate.
"""

import json

import numpy as np
import pytest

from skeletor_core.cli import main
from skeletor_core.io import load_mesh, read_sketch
from skeletor_core.sketch import analyse_sketch
from tests.conftest import RIGGED_NAMES, RIGNET_IDS, SKETCH_STYLES, shared_data

pytestmark = pytest.mark.shared_data

MODELS = [("rignet", i) for i in RIGNET_IDS] + [("rigged", n) for n in RIGGED_NAMES]


def paths(folder, name, style):
    mesh = shared_data(folder, f"{name}_remesh.obj" if folder == "rignet" else f"{name}.obj")
    return mesh, shared_data(folder, "sketches", f"{name}.{style}.sketch.json")


@pytest.mark.parametrize("folder, name", MODELS)
def test_rigger_succeeds_on_every_session(tmp_path, folder, name):
    for style in SKETCH_STYLES:
        mesh, sketch = paths(folder, name, style)
        report = tmp_path / f"{style}.json"
        assert main([str(mesh), "--sketch", str(sketch), "--report", str(report),
                     "--until", "sketch"]) == 0
        r = json.loads(report.read_text())
        n = len(read_sketch(sketch).strokes)
        assert r["strokes"]["count"] == n and r["strokes"]["hit"] >= 0.75 * n
        assert 1 <= len(r["reference_bones"]) <= len(r["sketched_bones"])
        covered = sorted({s for b in r["reference_bones"] for s in b["strokes"]})
        hit_strokes = sorted({b["stroke"] for b in r["sketched_bones"]})
        assert covered == hit_strokes
        assert all(b["seed_faces"] > 0 for b in r["reference_bones"])


def duplicate_pairs(quick, messy):
    """``(duplicate, original)`` stroke indices of a messy session.

    Messy sessions are the quick session's strokes, each perhaps followed by
    its duplicate from another view: a stroke that is not the next quick
    stroke (same camera, same start) duplicates the one before it.
    """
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


# Duplicates known to stay apart, and why (not counted below).  11814:1 is a fin drawn at a
# slant: its merged root rays once lay between both fins, where it merged with every fin
# stroke and the body; on its fin (projection.merged_tip) it lies 0.026 from its original,
# 0.51 of the fin blade's thickness, and same_limb asks at most 0.5 (the blade is several
# times wider than it is thick).
KNOWN_APART = {"11814:1"}


def test_messy_duplicates_merge_with_their_originals():
    merged, total, missed, apart = 0, 0, [], []
    for folder, name in MODELS:
        mesh_path, quick_path = paths(folder, name, "quick")
        _, messy_path = paths(folder, name, "messy")
        quick, messy = read_sketch(quick_path), read_sketch(messy_path)
        an = analyse_sketch(load_mesh(mesh_path), messy.strokes)
        for dup, orig in duplicate_pairs(quick, messy):
            together = any(dup in r.strokes and orig in r.strokes for r in an.reference_bones)
            if f"{name}:{dup}" in KNOWN_APART:
                apart.append(together)
                continue
            total += 1
            if together:
                merged += 1
            else:
                missed.append(f"{name}:{dup}")
    assert total >= 20  # the sessions hold ~40% duplicates
    assert merged >= 0.9 * total, f"unmerged duplicates: {missed}"
    assert len(apart) == len(KNOWN_APART)  # each known case is still a duplicate pair
