"""The sketch stage's time and memory follow the input's size, whatever the strokes
claim (issue 14, part 2): huge coordinates, huge strokes, many strokes."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from skeletor_core.geometry.polylines import resample
from skeletor_core.params import Params
from skeletor_core.sketch import clustering, prepare_mesh, project_stroke, projection
from skeletor_core.sketch.clustering import group_bones, merge_group, same_group
from skeletor_core.sketch.projection import screen_samples, suitable_distance
from skeletor_core.types import Stroke
from tests import shapes


def peak_mb(fn, *args, **kwargs):
    tracemalloc.start()
    try:
        out = fn(*args, **kwargs)
        return out, tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()


@pytest.fixture(scope="module")
def tube():
    mesh = shapes.cylinder(length=2.0, radius=0.2)
    prepare_mesh(mesh)  # the ray engine is built before memory is traced
    return mesh


@pytest.fixture(scope="module")
def cam():
    return shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2)


# --------------------------------------------------------------------------- the vote


def test_suitable_distance_counts_exactly_as_the_direct_vote():
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(1, 200))
        ds = [rng.random(n), rng.integers(0, 6, n) * 0.1, np.round(rng.random(n), 2)][trial % 3]
        tol = float(rng.choice([0.2, 0.5, 1e-9]))
        ref = (np.abs(ds[None, :] - ds[:, None]) < tol * ds[:, None]).sum(axis=1)
        ref = np.where(ds <= ds.mean() * (1 + 1e-12), ref, -1)
        assert suitable_distance(ds, tol) == ds[int(np.argmax(ref))]


def test_suitable_distance_of_a_60000_point_run_in_little_memory():
    ds = np.random.default_rng(0).random(60_000)
    _, mb = peak_mb(suitable_distance, ds, 0.2)
    assert mb < 50  # the direct vote asked for 27 GiB


# --------------------------------------------------------------------------- strokes


def test_normal_strokes_are_resampled_as_before():
    pts = np.array([[100.0, 100.0], [200.0, 150.0], [250.0, 300.0]])
    screen, count = screen_samples(pts, 3.0, 20000, (np.zeros(2), np.full(2, 800.0)))
    assert np.array_equal(screen, resample(pts, 3.0)) and count == len(screen)


@pytest.mark.parametrize("points", [
    [[0.0, 0.0], [1e7, 1e7]],                       # two points, 14 million pixels apart
    (np.linspace([300.0, 100.0], [500.0, 500.0], 10) * 1e12).tolist(),  # scaled by 1e12
    [[-1e308, 300.0], [1e308, 300.0]],              # lengths that overflow
])
def test_a_huge_stroke_casts_a_bounded_number_of_rays(tube, cam, points, monkeypatch):
    cast = []
    real = projection.surface_hits

    def counting(mesh, origins, directions, engine=None):
        cast.append(len(origins))
        return real(mesh, origins, directions, engine)

    monkeypatch.setattr(projection, "surface_hits", counting)
    bones, mb = peak_mb(project_stroke, tube, Stroke(cam, points))
    assert sum(cast) <= Params().projection.max_stroke_rays
    assert mb < 100  # the 1e12 stroke asked for 376 TiB
    # a stroke that only grazes the mesh for a moment of its length makes no bone
    assert bones == []


def test_a_long_stroke_that_crosses_the_mesh_is_sampled_where_it_does(tube, cam):
    """The part of a far-flung stroke over the mesh is still sampled every 3 pixels."""
    box = projection.mesh_screen_box(tube, cam)
    screen, count = screen_samples([[400.0, -1e7], [400.0, 1e7]], 3.0, 20000, box)
    inside = (screen[:, 1] > box[0][1]) & (screen[:, 1] < box[1][1])
    assert inside.sum() > (box[1][1] - box[0][1]) / 3 - 2
    assert len(screen) < 1000 and count > 6e6


def test_a_60000_point_stroke_makes_the_bone_of_its_path(tube, cam):
    path = [(0, -0.85, 0), (0, 0.85, 0)]
    plain = project_stroke(tube, shapes.stroke_along(cam, path, n=40))
    dense, mb = peak_mb(project_stroke, tube, shapes.stroke_along(cam, path, n=60_000))
    assert len(plain) == len(dense) == 1
    a, b = plain[0].points, dense[0].points
    assert np.linalg.norm(a[[0, -1]] - b[[0, -1]], axis=1).max() < 0.02
    assert mb < 500


# --------------------------------------------------------------------------- many strokes


def _brute_force_groups(mesh, polys, params, thick):
    n = len(polys)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if same_group(mesh, polys[i], polys[j], params, None, thick[i], thick[j]):
                parent[find(j)] = find(i)
    groups = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


@pytest.fixture(scope="module")
def hand():
    return shapes.hand_with_fingers(n_fingers=3, gap=0.06)


def _copies(hand, n, seed=0):
    """``n`` jittered strokes over the fingers and the palm of the hand (sketched bones)."""
    mesh, fingers = hand
    cam = shapes.camera_looking_at((0, 0.4, 0), parallel_scale=1.0)
    paths = [[a, b] for a, b in fingers] + [[(-0.3, 0, 0), (0.3, 0, 0)]]
    strokes = [shapes.stroke_along(cam, paths[i % len(paths)], jitter=1.5, seed=seed + i)
               for i in range(n)]
    bones = []
    for i, s in enumerate(strokes):
        bones.extend(project_stroke(mesh, s, stroke_index=i))
    return mesh, bones


def test_grouping_is_the_single_linkage_of_all_pairs(hand):
    mesh, bones = _copies(hand, 12)
    params = Params().clustering
    polys = [b.points for b in bones]
    thick = [b.layer_distance for b in bones]
    clustering.clear_pair_memo(mesh)
    assert group_bones(mesh, polys, params, thick) == _brute_force_groups(mesh, polys, params,
                                                                          thick)


def test_the_pair_tests_grow_linearly_with_the_strokes(hand, monkeypatch):
    calls = []
    real = clustering.same_group

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(clustering, "same_group", counting)
    counts = {}
    for n in (24, 96):
        mesh, bones = _copies(hand, n, seed=n)
        clustering.clear_pair_memo(mesh)
        calls.clear()
        group_bones(mesh, [b.points for b in bones], Params().clustering,
                    [b.layer_distance for b in bones])
        counts[n] = len(calls)
    # four times the strokes: at most about four times the tests (it was sixteen)
    assert counts[96] <= 5 * counts[24] + 50, counts


def test_merging_a_large_group_rescores_a_bounded_number(monkeypatch):
    rng = np.random.default_rng(3)
    base = np.stack([np.zeros(30), np.linspace(0, 1, 30), np.zeros(30)], axis=1)
    polys = [base + rng.normal(0, 0.005, base.shape) for _ in range(120)]
    exact = merge_group(polys[:20])
    assert np.array_equal(merge_group(polys[:20], candidates=32), exact)
    scored = []
    real = clustering.overlap_lengths

    def counting(p, q):
        scored.append(1)
        return real(p, q)

    monkeypatch.setattr(clustering, "overlap_lengths", counting)
    merge_group(polys, candidates=8)
    assert len(scored) <= 120 + 8 * 120


# --------------------------------------------------------------------------- long bones downstream


def _long_bone(n, seed=0, offset=0.0):
    """A bone of ``n`` points swaying across a limb, as a shading stroke's would."""
    t = np.linspace(0.0, 1.0, n)
    rng = np.random.default_rng(seed)
    return np.stack([0.1 * np.sin(t * 50) + offset, 2 * t - 1, rng.normal(0, 1e-3, n)], axis=1)


def test_two_long_bones_merge_in_bounded_memory():
    """merge_two's closest points of one overlap to the other asked for (N, N, 3) arrays:
    4 GB for two bones of 6,000 points (the two strokes' rays; up to 20,000 each)."""
    p, q = _long_bone(3000), _long_bone(3000, seed=1, offset=0.002)
    merged, mb = peak_mb(clustering.merge_two, p, q)
    assert mb < 100, mb  # it was about 1 GB
    from skeletor_core.geometry.polylines import polyline_distances

    assert polyline_distances(p, merged).max() < 0.01  # along the two, as before


def test_trimming_a_long_bone_with_many_seeds_in_bounded_memory():
    """Segmentation placed every seed face on its bone with a (seeds, points, 3) array: a
    19,000-point stroke swaying over a 50k-face mesh took 5.9 GB and 40 s there."""
    from skeletor_core.segmentation.segment import trim_bone_ends
    from skeletor_core.types import ReferenceBone

    mesh = shapes.cylinder(length=2.0, radius=0.2)
    bone = ReferenceBone(_long_bone(3000), np.arange(mesh.n_faces))
    (trimmed,), mb = peak_mb(trim_bone_ends, mesh, [bone], 0.1)
    assert mb < 100, mb  # it was about 1 GB
    # the seeds kept are those placed within the bone's middle 80 %
    y = mesh.face_centroids[np.asarray(trimmed.seed_faces), 1]
    assert 0 < len(trimmed.seed_faces) < len(bone.seed_faces)
    assert y.min() > -0.85 and y.max() < 0.85
