"""The self-intersection counter and the volume and edge-length measures."""

import numpy as np
import pytest
import trimesh

from tests import shapes
from skeletor_core.deform import (
    count_self_intersections,
    edge_length_change,
    enclosed_volume,
    self_intersecting_pairs,
)
from skeletor_core.deform.intersections import (
    PosedPairs,
    RestPairs,
    candidate_pairs,
    occupied_volume,
    triangles_intersect,
)


def tri(*pts):
    return np.array(pts, dtype=np.float64)[None]


def test_two_crossing_triangles():
    a = tri([0, 0, 0], [2, 0, 0], [0, 2, 0])
    b = tri([0.5, 0.5, -1], [0.5, 0.5, 1], [1.5, 1.5, 0])  # pierces a
    assert triangles_intersect(a, b).tolist() == [True]
    assert triangles_intersect(b, a).tolist() == [True]
    c = b + np.array([0, 0, 5.0])  # same, lifted clear of a's plane
    assert triangles_intersect(a, c).tolist() == [False]
    d = tri([3, 3, -1], [3, 3, 1], [4, 4, 0])  # crosses a's plane beside it
    assert triangles_intersect(a, d).tolist() == [False]


def test_coplanar_and_touching_cases():
    a = tri([0, 0, 0], [2, 0, 0], [0, 2, 0])
    overlap = tri([0.5, 0.5, 0], [3, 0.5, 0], [0.5, 3, 0])
    inside = tri([0.2, 0.2, 0], [0.6, 0.2, 0], [0.2, 0.6, 0])
    apart = tri([5, 5, 0], [6, 5, 0], [5, 6, 0])
    got = triangles_intersect(np.concatenate([a, a, a]), np.concatenate([overlap, inside, apart]))
    assert got.tolist() == [True, True, False]


def test_vectorised_over_random_pairs_agrees_with_a_segment_test(rng):
    """Each hit must have an edge of one triangle crossing the other (checked one by one)."""
    t1 = rng.normal(size=(400, 3, 3))
    t2 = rng.normal(size=(400, 3, 3))
    hit = triangles_intersect(t1, t2)

    def seg_hits(p, q, t):
        n = np.cross(t[1] - t[0], t[2] - t[0])
        dp, dq = n @ (p - t[0]), n @ (q - t[0])
        if dp * dq > 0 or dp == dq:
            return False
        x = p + (q - p) * dp / (dp - dq)
        c = [np.dot(np.cross(t[(k + 1) % 3] - t[k], x - t[k]), n) for k in range(3)]
        return all(v >= 0 for v in c) or all(v <= 0 for v in c)

    ref = [any(seg_hits(a[i], a[(i + 1) % 3], b) for i in range(3)) or
           any(seg_hits(b[i], b[(i + 1) % 3], a) for i in range(3)) for a, b in zip(t1, t2)]
    assert hit.tolist() == ref
    assert 20 < hit.sum() < 380


def test_pairs_that_share_a_vertex_are_skipped():
    # two triangles sharing vertex 0 that also cross each other elsewhere
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [1, 1, -1], [0.3, 0.3, 1.0]], float)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    assert triangles_intersect(v[f[:1]], v[f[1:]]).tolist() == [True]
    assert len(candidate_pairs(v, f)) == 0
    assert count_self_intersections(v, f) == 0
    # the same crossing without the shared vertex counts
    v2 = np.concatenate([v, [[0.0, 0.0, 0.0]]])
    f2 = np.array([[0, 1, 2], [5, 3, 4]])
    assert count_self_intersections(v2, f2) == 1
    assert self_intersecting_pairs(v2, f2).tolist() == [[0, 1]]


def test_clean_meshes_have_none_and_overlapping_ones_do():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    assert count_self_intersections(sphere.vertices, sphere.faces) == 0
    tube = shapes.cylinder()
    assert count_self_intersections(tube.vertices, tube.faces) == 0
    # two spheres overlapping: their surfaces cross along a circle
    b = sphere.vertices + [1.0, 0, 0]
    v = np.concatenate([sphere.vertices, b])
    f = np.concatenate([sphere.faces, sphere.faces + len(sphere.vertices)])
    n = count_self_intersections(v, f)
    assert n > 20


def test_volumes():
    sphere = trimesh.creation.icosphere(subdivisions=4)
    exact = sphere.volume
    assert np.isclose(enclosed_volume(sphere.vertices, sphere.faces), exact, rtol=1e-12)
    assert np.isclose(occupied_volume(sphere.vertices, sphere.faces), exact, rtol=5e-3)
    # two overlapping unit spheres: the signed volume counts the lens twice,
    # the occupied volume once
    v = np.concatenate([sphere.vertices, sphere.vertices + [1.0, 0, 0]])
    f = np.concatenate([sphere.faces, sphere.faces + len(sphere.vertices)])
    lens = 5 * np.pi / 12  # two unit spheres whose centres are 1 apart
    assert np.isclose(enclosed_volume(v, f), 2 * exact, rtol=1e-12)
    assert np.isclose(occupied_volume(v, f), 2 * exact - lens, rtol=1e-2)
    with pytest.raises(ValueError, match="resolution"):
        occupied_volume(v, f, resolution=1)


def test_edge_length_change():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    e = np.array([[0, 1], [0, 2], [1, 2]])
    p = v * [2.0, 1.0, 1.0]
    ch = edge_length_change(v, p, e)
    assert np.allclose(ch, [1.0, 0.0, np.sqrt(5) / np.sqrt(2) - 1])
    assert np.allclose(edge_length_change(v, p, e, mask=[True, True, False]), [1.0])
    with pytest.raises(ValueError, match="mask"):
        edge_length_change(v, p, e, mask=[True])


def test_broad_phase_finds_every_overlapping_box_pair(rng):
    """The grid broad phase gives exactly the pairs of overlapping boxes (touching ones
    included), also with a few huge triangles and with ``among``."""
    n = 600
    v = rng.uniform(0, 10, size=(3 * n, 3))
    v[1::3] = v[::3] + rng.normal(scale=0.4, size=(n, 3))
    v[2::3] = v[::3] + rng.normal(scale=0.4, size=(n, 3))
    v[:30] = rng.uniform(0, 10, size=(30, 3))        # ten triangles across the whole cloud
    v[150:153, 0] = [5.0, 4.0, 4.0]                    # box 50 ends at x = 5 and box 51,
    v[153:156] = v[150:153] + [1.0, 0.0, 0.0]          # the same moved by 1, starts there
    f = np.arange(3 * n).reshape(n, 3)
    tri_ = v[f]
    lo, hi = tri_.min(axis=1), tri_.max(axis=1)
    over = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    ref = np.argwhere(np.triu(over, k=1))
    got = candidate_pairs(v, f)
    np.testing.assert_array_equal(got, ref)
    assert [50, 51] in got.tolist()
    among = rng.random(n) < 0.1
    sub = candidate_pairs(v, f, among=among)
    np.testing.assert_array_equal(sub, ref[among[ref[:, 0]] | among[ref[:, 1]]])
    # on a lattice: many boxes share their low x, and one's low x is another's high x
    # (the broad phase sweeps along x in each cell)
    q = np.round(v * 2.0) / 2.0
    tri_ = q[f]
    lo, hi = tri_.min(axis=1), tri_.max(axis=1)
    over = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    ref = np.argwhere(np.triu(over, k=1))
    np.testing.assert_array_equal(candidate_pairs(q, f), ref)
    np.testing.assert_array_equal(candidate_pairs(q, f, among=among),
                                  ref[among[ref[:, 0]] | among[ref[:, 1]]])


def _bent_tube(angle=90.0):
    from scipy.spatial.transform import Rotation

    from skeletor_core.deform import LaplacianDeformer, drag

    from .conftest import tube_rig

    r = tube_rig()
    d = LaplacianDeformer(r.mesh, r.skeleton, r.weights)
    d.select(r.tip)
    pos = r.skeleton.positions
    turn = Rotation.from_rotvec(np.radians(angle) * np.array([1.0, 0, 0]))
    pose = drag(r.skeleton, None, r.tip, pos[r.elbow] + turn.apply(pos[r.tip] - pos[r.elbow]))
    return r, d, d.lbs(pose), d.deform(pose, guard=False)


def _moved_faces(a, b, f):
    return (a != b).any(axis=1)[f].any(axis=1)


def test_posed_pairs_retest_only_the_moved_faces_and_agree_with_a_full_count(rng):
    """LBS of a tube bent 90 deg intersects itself at the elbow and the correction does
    not; counted after each other, either way round, each pose gets its full count's pairs,
    and the second one re-tests only the pairs with a face it moved."""
    r, _, lbs, x = _bent_tube()
    f = r.mesh.faces
    moved = _moved_faces(x, lbs, f)
    assert 0 < moved.sum() < len(f) // 2
    full = {k: self_intersecting_pairs(v, f) for k, v in (("lbs", lbs), ("x", x))}
    assert len(full["lbs"]) > 20 and len(full["x"]) < len(full["lbs"])
    for first, second in (("lbs", "x"), ("x", "lbs")):
        count = PosedPairs(f)
        v1, v2 = (lbs, x) if first == "lbs" else (x, lbs)
        np.testing.assert_array_equal(count(v1), full[first])
        assert count.n_tested == len(candidate_pairs(v1, f))
        np.testing.assert_array_equal(count(v2), full[second])
        assert count.n_tested == len(candidate_pairs(v1, f)) + len(
            candidate_pairs(v2, f, among=moved))
        assert count(v2) is count(v2)                     # the same pose: not counted again
        assert count(v2.copy()) is count(v2)              # nor the same positions again
    among = rng.random(len(f)) < 0.2
    count = PosedPairs(f, among)
    for v in (lbs, x):
        np.testing.assert_array_equal(count(v), self_intersecting_pairs(v, f, among=among))


def test_posed_pairs_count_each_pose_from_the_nearest_counted_one(rng):
    """The contact step's rounds push a few vertices of the correction at a time: each
    round is counted from the round before it (the first from the correction; not from
    LBS, counted first, which differs from it in the whole region), re-testing only the
    pairs with a face that round moved, and every count is the full count's, also when a
    moved face leaves the region the counts looked at before."""
    r, d, lbs, x = _bent_tube(135.0)
    f = r.mesh.faces
    cols = d.roi
    among = d.guard_faces
    push = [x.copy()]
    for _ in range(3):
        y = push[-1].copy()
        few = rng.choice(cols, size=6, replace=False)
        y[few] += 0.02 * rng.standard_normal((6, 3))
        push.append(y)
    far = push[-1].copy()
    far[cols[:3]] += 5.0                                  # out of the first count's reach
    poses = [lbs, x, *push[1:], far, push[2].copy()]
    count = PosedPairs(f, among)
    counted = []
    for k, v in enumerate(poses):
        before = count.n_tested
        np.testing.assert_array_equal(count(v), self_intersecting_pairs(v, f, among=among))
        if 2 <= k <= 4:
            # a round: counted from the round before (the correction for the first), not
            # from LBS, the pairs of the pushed faces only
            moved = _moved_faces(counted[-1], v, f)
            assert moved.sum() == min(_moved_faces(u, v, f).sum() for u in counted)
            want = candidate_pairs(v, f, among=moved)
            want = want[among[want[:, 0]] | among[want[:, 1]]]
            assert count.n_tested - before == len(want)
            assert moved.sum() < 0.2 * _moved_faces(lbs, v, f).sum()
        if k == len(poses) - 1:
            assert count.n_tested == before               # counted already
        counted.append(v)


def _pierced_tube_bends(angle):
    """A tube whose wall three small triangles pierce at rest (one below the elbow, one
    across the blend, one beyond, carried by the bend), bent by ``angle`` about the elbow:
    (rig, deformer, the bend's joint transforms, LBS, the correction)."""
    from scipy.spatial.transform import Rotation

    from skeletor_core.deform import LaplacianDeformer, drag, joint_transforms
    from skeletor_core.types import Mesh

    from .conftest import tube_rig

    tube = shapes.cylinder(2.0, 0.15, sections=32)
    pins = [np.array([[0.1, y - 0.02, 0.011], [0.2, y + 0.003, 0.017], [0.1, y + 0.021, 0.02]])
            for y in (-0.7, 0.0, 0.7)]                     # in no plane of the tube's
    n = tube.n_vertices
    mesh = Mesh(np.vstack([tube.vertices, *pins]),
                np.vstack([tube.faces, n + np.arange(9).reshape(3, 3)]))
    r = tube_rig(mesh=mesh)
    d = LaplacianDeformer(r.mesh, r.skeleton, r.weights)
    d.select(r.tip)
    pos = r.skeleton.positions
    turn = Rotation.from_rotvec(np.radians(angle) * np.array([1.0, 0, 0]))
    pose = drag(r.skeleton, None, r.tip, pos[r.elbow] + turn.apply(pos[r.tip] - pos[r.elbow]))
    return r, d, joint_transforms(r.skeleton, pose), d.lbs(pose), d.deform(pose, guard=False)


def test_posed_pairs_from_the_rest_agree_with_a_full_count(rng):
    """Counted from the rest mesh, a bend's LBS (the tube beyond the elbow carried by the
    bend's rigid motion, the blend between) and its correction get their full count's
    pairs: the pairs at rest of faces at rest are kept, those of carried faces are tested
    where they were near at rest, the rest are looked up.  Also with a motion no vertex
    follows, with none, and with vertices nudged off their motion by more than rounding."""
    for angle in (90.0, 135.0):
        r, d, T, lbs, x = _pierced_tube_bends(angle)
        f = r.mesh.faces
        rest = RestPairs(r.mesh.vertices, f)
        np.testing.assert_array_equal(rest.pairs, self_intersecting_pairs(r.mesh.vertices, f))
        assert len(rest.pairs) >= 6                        # each pin crosses the wall
        nudged = lbs.copy()
        nudged[rng.choice(len(lbs), 20, replace=False)] += 1e-4
        wrong = T.copy()
        wrong[:, :, 3] += 0.3
        for v in (lbs, x, nudged):
            for among in (None, rng.random(len(f)) < 0.2, d.guard_faces):
                want = self_intersecting_pairs(v, f, among=among)
                tested = []
                for motions in (T, None, wrong[:1], np.concatenate([T, wrong[:1]])):
                    count = PosedPairs(f, among, rest=rest, motions=motions)
                    np.testing.assert_array_equal(count(v), want)
                    tested.append(count.n_tested)
                    # a later pose is counted from this one as before
                    other = x if v is not x else lbs
                    np.testing.assert_array_equal(
                        count(other), self_intersecting_pairs(other, f, among=among))
                # the faces at rest are not tested again; a motion nothing follows
                # changes nothing
                assert max(tested) <= len(candidate_pairs(v, f, among=among))
                assert tested[0] == tested[3]
                if among is None:
                    assert max(tested) < len(candidate_pairs(v, f))
                if v is lbs and among is None:
                    # the pins below the elbow and beyond it (carried) cross the wall as
                    # at rest, and the bend adds its own pairs at the elbow
                    for pin in (len(f) - 3, len(f) - 1):
                        np.testing.assert_array_equal(want[(want == pin).any(axis=1)],
                                                      rest.pairs[(rest.pairs == pin).any(axis=1)])
                    assert len(want) > 20 + len(rest.pairs)
    with pytest.raises(ValueError, match="vertices"):
        PosedPairs(f, rest=rest)(lbs[:-1])


def test_posed_pairs_validate_the_shape():
    r, _, lbs, _ = _bent_tube()
    count = PosedPairs(r.mesh.faces)
    count(lbs)
    with pytest.raises(ValueError, match="vertices"):
        count(lbs[:-1])
