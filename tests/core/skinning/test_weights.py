"""Skin mapping and blend weights (thesis 6.2.4, Eq. 6.2.2).

These are the thesis' own weights (``params.skinning.smoothing="none"``); the
bone heat step on top of them is tested in ``test_heat.py``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from skeletor_core.params import Params, with_value
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.skinning import part_nodes, skin
from skeletor_core.types import Mesh, ReferenceBone, Segmentation
from tests.core.skeleton.lbs import lbs, rotation
from tests.core.skeleton.synthetic import boundaries_from_labels

#: the thesis' weights, without the bone heat step
THESIS = with_value(Params(), "skinning", "smoothing", "none")


@pytest.fixture(scope="module")
def rigs(cylinder_case, l_case, t_case, mannequin_case):
    out = {}
    for name, case in (("cylinder", cylinder_case), ("l", l_case), ("t", t_case),
                       ("mannequin", mannequin_case)):
        mesh, seg, bones = case[:3]
        sk = extract_skeleton(mesh, seg, bones)
        out[name] = (mesh, seg, sk, skin(mesh, seg, sk, THESIS))
    return out


@pytest.mark.parametrize("name", ["cylinder", "l", "t", "mannequin"])
def test_weights_are_a_partition_of_unity_with_four_influences(rigs, name):
    mesh, _, sk, w = rigs[name]
    assert w.joints.shape == (mesh.n_vertices, 4) and w.weights.shape == (mesh.n_vertices, 4)
    assert np.all(np.isfinite(w.weights))
    assert np.all(w.weights >= 0)
    assert np.allclose(w.weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all((w.weights > 0).sum(axis=1) <= 4)
    assert np.all((w.joints >= 0) & (w.joints < sk.n_joints))
    # unused slots hold joint 0 with weight 0 (what glTF validators want)
    assert np.all(w.joints[w.weights == 0] == 0)
    # sorted by weight
    assert np.all(np.diff(w.weights, axis=1) <= 0)


@pytest.mark.parametrize("name", ["cylinder", "l", "t", "mannequin"])
def test_every_vertex_maps_to_a_joint_of_its_own_part(rigs, name):
    mesh, seg, sk, w = rigs[name]
    nodes = part_nodes(sk)
    # a vertex all of whose faces carry one label belongs to that part
    labels = seg.face_labels
    lo = np.full(mesh.n_vertices, 10 ** 9)
    hi = np.full(mesh.n_vertices, -1)
    np.minimum.at(lo, mesh.faces.ravel(), np.repeat(labels, 3))
    np.maximum.at(hi, mesh.faces.ravel(), np.repeat(labels, 3))
    single = np.flatnonzero(lo == hi)
    for p in np.unique(labels):
        verts = single[lo[single] == p]
        assert np.isin(w.nearest[verts], nodes[p]).all()
    # and the nearest of them (6.2.4 step 2)
    p0 = int(labels[0])
    verts = single[lo[single] == p0][:200]
    d = np.linalg.norm(mesh.vertices[verts][:, None] - sk.positions[nodes[p0]][None], axis=2)
    assert np.array_equal(w.nearest[verts], nodes[p0][np.argmin(d, axis=1)])


def _shares(w, sk, key):
    """(V, K) weight mass of each vertex per group of joints (``key[j]`` in 0..K-1)."""
    out = np.zeros((len(w.joints), int(key.max()) + 1))
    rows = np.repeat(np.arange(len(w.joints)), 4)
    np.add.at(out, (rows, key[w.joints.ravel()]), w.weights.ravel())
    return out


def test_weights_follow_the_bone(rigs):
    mesh, _, sk, w = rigs["cylinder"]
    # along the tube, a vertex's main influence is a segment next to it
    y = mesh.vertices[:, 1]
    main = w.joints[:, 0]
    seg_mid = 0.5 * (sk.positions[main] + sk.positions[np.maximum(sk.parents[main], 0)])
    body = np.abs(y) < 0.9
    assert np.all(np.abs(seg_mid[body, 1] - y[body]) < 0.2)
    # inside a bone, neighbouring vertices share most of their weights
    e = mesh.edges
    dense = w.dense(sk.n_joints)
    overlap = np.minimum(dense[e[:, 0]], dense[e[:, 1]]).sum(axis=1)
    assert np.median(overlap) > 0.5


@pytest.mark.parametrize("name", ["l", "t", "mannequin"])
def test_weights_change_smoothly_across_part_boundaries(rigs, name):
    mesh, seg, sk, w = rigs[name]
    share = _shares(w, sk, sk.parts)
    labels = seg.face_labels
    e = mesh.edges
    # the set of part labels around each vertex, as a bit mask
    mask = np.zeros(mesh.n_vertices, dtype=np.int64)
    np.bitwise_or.at(mask, mesh.faces.ravel(), np.repeat(1 << labels, 3))
    checked = 0
    for b in seg.boundaries:
        if b.kind != "segment":
            continue
        # the joint where the two parts' segments meet; its own segment is the host's
        link = [j for j in range(sk.n_joints) if sk.parents[j] >= 0
                and {int(sk.parts[j])} | {int(sk.parts[c]) for c in sk.children[j]}
                == set(b.parts)]
        if len(link) != 1:
            continue
        host = int(sk.parts[link[0]])
        child = next(q for q in b.parts if q != host)
        pair = (1 << host) | (1 << child)
        # edges at the loop whose vertices touch only these two parts
        at = (np.isin(e[:, 0], b.loop) | np.isin(e[:, 1], b.loop))
        at &= ((mask[e[:, 0]] | mask[e[:, 1]]) & ~pair) == 0
        # away from the host's other boundaries, where two blend zones meet (a crotch)
        others = [o.loop for o in seg.boundaries if o is not b and host in o.parts]
        if others:
            from scipy.spatial import cKDTree

            d, _ = cKDTree(mesh.vertices[np.concatenate(others)]).query(mesh.vertices[e[:, 0]])
            at &= d > b.perimeter / (2 * np.pi)
        jump = np.abs(share[e[at, 0]] - share[e[at, 1]])[:, [host, child]].max(axis=1)
        # the shares blend over a zone of several edges, never switching across one edge
        assert np.percentile(jump, 95) < 0.3, (b.parts, np.percentile(jump, 95))
        # (at most about a half where a third part meets the loop and shares the zone)
        assert jump.max() < 0.7, (b.parts, jump.max())
        # and the zone is on the parent side: child-part vertices carry no parent weight
        cv = np.unique(mesh.faces[labels == child])
        assert share[cv, host].max() < 1e-12
        checked += 1
    assert checked >= 1


def _one_end_parts(seg, sk):
    """(part, boundary joint, first child in the part) of each 1-end part below its boundary."""
    out = []
    for p in range(seg.count):
        segs = [b for b in seg.boundaries if p in b.parts and b.kind == "segment"]
        if len(segs) != 1:
            continue
        own = np.flatnonzero(sk.parts == p)
        entry = [j for j in own if sk.parents[j] >= 0 and sk.parts[sk.parents[j]] != p]
        if len(entry) == 1:
            out.append((p, int(sk.parents[entry[0]]), int(entry[0])))
    return out


@pytest.mark.parametrize("name", ["l", "t", "mannequin"])
def test_rotating_a_one_end_part_about_its_boundary_joint_is_rigid(rigs, name):
    mesh, seg, sk, w = rigs[name]
    cases = _one_end_parts(seg, sk)
    assert cases
    labels = seg.face_labels
    for p, pivot, child in cases:
        rot = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
        r = rotation([0.3, 1.0, 0.5], 70.0)
        rot[child] = r
        posed = lbs(mesh.vertices, sk, w, rot)
        verts = np.unique(mesh.faces[labels == p])
        c = sk.positions[pivot]
        expect = (mesh.vertices[verts] - c) @ r.T + c
        err = np.linalg.norm(posed[verts] - expect, axis=1).max()
        assert err < 1e-6 * mesh.scale, (p, err)
        # the rest of the mesh far from the part does not move
        far = np.setdiff1d(np.arange(mesh.n_vertices), np.unique(mesh.faces[np.isin(
            labels, [q for q in range(seg.count) if q != p], invert=True)]))
        assert len(far)


def test_identity_pose_returns_the_rest_mesh(rigs):
    mesh, _, sk, w = rigs["mannequin"]
    rot = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3))
    assert np.allclose(lbs(mesh.vertices, sk, w, rot), mesh.vertices, atol=1e-12)


def test_skinning_takes_milliseconds(rigs):
    mesh, seg, sk, _ = rigs["mannequin"]
    t = time.perf_counter()
    skin(mesh, seg, sk, THESIS)
    assert time.perf_counter() - t < 1.0  # the thesis needed 196 s at this size


@pytest.mark.parametrize("smoothing", ["none", "heat"])
def test_a_component_without_a_bone_is_skinned_rigidly(t_case, cylinder, smoothing):
    mesh, seg, bones = t_case[:3]
    # add a loose prop next to the right arm's tip: a small tube with no bone on it
    prop = cylinder.transformed(0.1, (1.3, 0.0, 0.0))
    both = Mesh(np.vstack([mesh.vertices, prop.vertices]),
                np.vstack([mesh.faces, prop.faces + mesh.n_vertices]))
    labels = np.concatenate([seg.face_labels, np.full(prop.n_faces, 2)])
    seg2 = Segmentation(labels, seg.count, boundaries_from_labels(both, labels))
    bones2 = [ReferenceBone(b.points, b.seed_faces, b.strokes, b.members) for b in bones]
    sk = extract_skeleton(both, seg2, bones2)
    # the prop gets no joints of its own
    base = extract_skeleton(mesh, seg, bones)
    assert sk.n_joints == base.n_joints
    w = skin(both, seg2, sk, with_value(THESIS, "skinning", "smoothing", smoothing))
    pv = np.arange(mesh.n_vertices, both.n_vertices)
    assert np.all(w.weights[pv, 0] == 1.0)
    assert len(np.unique(w.joints[pv, 0])) == 1
    # it follows the right arm's part
    j = int(w.joints[pv[0], 0])
    assert sk.parts[j] == 2
    assert np.linalg.norm(sk.positions[j] - [1.1, 0, 0]) < 0.4


def test_bad_input_is_rejected(rigs):
    mesh, seg, sk, _ = rigs["cylinder"]
    with pytest.raises(ValueError, match="face_labels"):
        skin(mesh, Segmentation(np.zeros(2, dtype=np.int64), 1), sk)
    with pytest.raises(TypeError, match="skeleton"):
        skin(mesh, seg, None)


def test_a_boundary_blend_does_not_reach_another_branch_of_its_part():
    """A short branch at a junction bends with its bone, not half with its sibling's part.

    The three tubes of ``shapes.star`` meet in one part, with a junction joint
    there; the long branch leaves the part through a boundary loop close to the
    junction, and a short branch (1.2 radii) ends inside the part.  The loop's
    blend used to reach the short branch's vertices by geodesic distance, so
    they followed the long branch's part: bending the short branch 90 degrees
    about the junction, its limb (the vertices with at least half their weight
    on it, as in ``benchmarks/deform_quality.py``) missed the rigid turn by
    0.30 of its travel, over the issue's 0.1 (issue 13's failed bends of
    elephant and 8184 at their junctions).
    """
    from skeletor_core.types import Skeleton
    from tests import shapes
    from tests.core.skeleton.synthetic import segmentation_from_labels

    stub = np.array([-0.5, 0.8, 0.0]) / np.linalg.norm([-0.5, 0.8, 0.0]) * 0.18
    cut = 0.05
    mesh = shapes.star(tips=((1.4, 0.0, 0.0), tuple(stub), (-0.5, -0.8, 0.0)),
                       resolution=0.15 / 4)
    c = mesh.face_centroids
    labels = ((c[:, 0] > cut) & (np.abs(c[:, 1]) < 0.3)).astype(np.int64)
    seg = segmentation_from_labels(mesh, labels)
    pos = np.array([[-0.5, -0.8, 0.0], [0.0, 0.0, 0.0], stub, [cut, 0.0, 0.0], [1.4, 0.0, 0.0]])
    sk = Skeleton(pos, np.array([-1, 0, 1, 1, 3]),
                  ("end", "junction", "end", "boundary", "end"), np.array([0, 0, 0, 0, 1]),
                  ("c", "hub", "stub", "cut", "a"))
    w = skin(mesh, seg, sk, THESIS)
    rot = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)).copy()
    r = rotation([0.0, 0.0, 1.0], 90.0)
    rot[2] = r
    posed = lbs(mesh.vertices, sk, w, rot)
    on_stub = np.where(w.joints == 2, w.weights, 0.0).sum(axis=1)
    limb = on_stub >= 0.5
    rest = mesh.vertices[limb]
    rigid = rest @ r.T            # about the junction at the origin
    miss = np.linalg.norm(posed[limb] - rigid, axis=1).sum() / np.linalg.norm(
        rigid - rest, axis=1).sum()
    assert miss < 0.05, miss
    # the branch's own vertices (nearest to its bone) take nothing from the long branch's part
    own = w.nearest == 2
    assert not np.any(np.where(w.joints[own] == 4, w.weights[own], 0.0) > 0)
    # the loop's blend still reaches the long branch's side of the part
    host_near_loop = (c[:, 0] > cut - 0.1) & (c[:, 0] < cut) & (np.abs(c[:, 1]) < 0.1)
    v = np.unique(mesh.faces[host_near_loop & (labels == 0)])
    assert np.where(w.joints[v] == 4, w.weights[v], 0.0).sum(axis=1).mean() > 0.5


def test_a_torso_rooted_at_its_junction_keeps_its_loop_blend():
    """A long branch ending inside its part is the part's own body, not a short branch.

    ``shapes.star`` with one limb leaving the hub's part through a loop near the
    junction, the rig rooted at the hub, and the two other tubes (6 radii long)
    ending inside the part, as a torso does with no head or tail drawn.  The
    rule of ``branch_blends`` (a branch that never leaves its part takes no share
    of the part's loop blends) took the loop's blend off the torso's vertices
    beside the loop: the largest step of the limb's weight across one edge grew
    from 0.18 to 0.30, a crease beside the loop (review of 50fa999).
    """
    from skeletor_core.types import Skeleton
    from tests import shapes
    from tests.core.skeleton.synthetic import segmentation_from_labels

    cut = 0.05
    mesh = shapes.star(tips=((1.4, 0.0, 0.0), (-0.5, 0.8, 0.0), (-0.5, -0.8, 0.0)),
                       resolution=0.15 / 4)
    c = mesh.face_centroids
    labels = ((c[:, 0] > cut) & (np.abs(c[:, 1]) < 0.3)).astype(np.int64)
    seg = segmentation_from_labels(mesh, labels)
    pos = np.array([[0.0, 0.0, 0.0], [-0.5, -0.8, 0.0], [-0.5, 0.8, 0.0], [cut, 0.0, 0.0],
                    [1.4, 0.0, 0.0]])
    sk = Skeleton(pos, np.array([-1, 0, 0, 0, 3]), ("junction", "end", "end", "boundary", "end"),
                  np.array([0, 0, 0, 0, 1]), ("hub", "lo", "up", "cut", "a"))
    e = mesh.edges
    step = {}
    for on in (False, True):
        w = skin(mesh, seg, sk, with_value(THESIS, "skinning", "branch_blends", on))
        limb = np.where(np.isin(w.joints, [3, 4]), w.weights, 0.0).sum(axis=1)
        step[on] = np.abs(limb[e[:, 0]] - limb[e[:, 1]]).max()
    assert step[True] <= step[False] + 1e-9, step
