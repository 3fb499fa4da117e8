"""Bone heat on top of the thesis' weights (issue 13, cause 3: weights that jump between bones)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.deform import drag, edge_length_change, linear_blend_skinning
from skeletor_core.params import Params, with_value
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.skinning import skin
from skeletor_core.skinning.heat import bone_of_joints, continuous_top
from skeletor_core.types import Skeleton
from tests import shapes
from tests.core.skeleton.synthetic import segmentation_from_labels

THESIS = with_value(Params(), "skinning", "smoothing", "none")
#: bone heat on (an option, off by default)
HEAT = with_value(Params(), "skinning", "smoothing", "heat")


@pytest.fixture(scope="module")
def torso():
    """A wide tube holding two bones of one part that meet at a junction near its top.

    The spine runs up the middle to a chest junction; a clavicle leaves it sideways
    and ends inside the tube (as the mannequin's shoulder bones do inside its
    torso part).  Under the thesis' weights the tube's upper side follows the
    clavicle's nodes and the rest the spine's, with a seam between them.
    """
    mesh = shapes.cylinder(length=2.0, radius=0.4, sections=48)
    spine = [[0.0, y, 0.0] for y in np.linspace(-0.9, 0.7, 9)]
    pos = spine + [[0, 0.8, 0], [0, 0.95, 0], [0.1, 0.8, 0], [0.2, 0.8, 0], [0.3, 0.8, 0]]
    n = len(spine)
    chest = n
    parents = [-1] + list(range(n - 1)) + [n - 1, chest, chest, chest + 2, chest + 3]
    kinds = ("end",) + ("node",) * (n - 1) + ("junction", "end", "node", "node", "end")
    sk = Skeleton(np.array(pos, float), np.array(parents), kinds,
                  np.zeros(len(pos), dtype=np.int64), tuple(f"j{i}" for i in range(len(pos))))
    seg = segmentation_from_labels(mesh, np.zeros(mesh.n_faces, dtype=np.int64))
    return mesh, seg, sk, chest, len(pos) - 1


def _raise_clavicle(sk, chest, tip, angle_deg):
    c = sk.positions[chest]
    d = sk.positions[tip] - c
    a = np.radians(angle_deg)
    return drag(sk, None, tip, c + np.linalg.norm(d) * np.array([np.cos(a), np.sin(a), 0.0]))


@pytest.mark.parametrize("angle", [30.0, 60.0, 90.0])
def test_a_bone_that_shares_its_part_bends_without_tearing_the_skin(torso, angle):
    """Cause 3: across the seam between the clavicle's and the spine's nodes the thesis'
    weights jump from one bone to the other; LBS tears the skin there (edges 5-15 times
    their length).  With bone heat (the default) no edge changes its length by as much
    as its own length."""
    mesh, seg, sk, chest, tip = torso
    pose = _raise_clavicle(sk, chest, tip, angle)
    heat = linear_blend_skinning(mesh.vertices, sk, skin(mesh, seg, sk, HEAT), pose)
    thesis = linear_blend_skinning(mesh.vertices, sk, skin(mesh, seg, sk, THESIS), pose)
    torn = np.abs(edge_length_change(mesh.vertices, thesis, mesh.edges)).max()
    kept = np.abs(edge_length_change(mesh.vertices, heat, mesh.edges)).max()
    assert torn > 3.0
    assert kept < 0.01 * angle + 0.2, kept


def test_vertices_far_from_a_bone_carry_none_of_its_weight(torso):
    """So posing that bone leaves them exactly still.  Heat decays over about a
    local radius (Baran's c = 1) and ``heat_drop`` cuts what is left: nothing
    three tube radii below the clavicle follows it (at heat_drop 0.01 the whole
    tube did, by up to 0.2 %)."""
    mesh, seg, sk, chest, tip = torso
    w = skin(mesh, seg, sk, HEAT)
    clavicle = [tip, tip - 1, tip - 2]
    low = mesh.vertices[:, 1] < 0.8 - 3 * 0.4
    assert not np.isin(w.joints[low][w.weights[low] > 0], clavicle).any()
    x = linear_blend_skinning(mesh.vertices, sk, w, _raise_clavicle(sk, chest, tip, 60.0))
    assert np.array_equal(x[low], mesh.vertices[low])


@pytest.fixture(scope="module")
def heat_rigs(torso, t_case, mannequin_case):
    out = {"torso": torso[:3]}
    for name, case in (("t", t_case), ("mannequin", mannequin_case)):
        mesh, seg, bones = case[:3]
        out[name] = (mesh, seg, extract_skeleton(mesh, seg, bones))
    return {k: (m, s, sk, skin(m, s, sk, HEAT)) for k, (m, s, sk) in out.items()}


@pytest.mark.parametrize("name", ["torso", "t", "mannequin"])
def test_heat_weights_are_a_partition_of_unity_with_four_influences(heat_rigs, name):
    mesh, _, sk, w = heat_rigs[name]
    assert w.joints.shape == (mesh.n_vertices, 4) and w.weights.shape == (mesh.n_vertices, 4)
    assert np.all(np.isfinite(w.weights)) and np.all(w.weights >= 0)
    assert np.allclose(w.weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all((w.joints >= 0) & (w.joints < sk.n_joints))
    assert np.all(w.joints[w.weights == 0] == 0)
    assert np.all(np.diff(w.weights, axis=1) <= 0)
    # no joint twice in a row
    for a in range(4):
        for b in range(a + 1, 4):
            assert not np.any((w.joints[:, a] == w.joints[:, b]) & (w.weights[:, b] > 0))


@pytest.mark.parametrize("name", ["t", "mannequin"])
def test_heat_keeps_each_vertex_on_the_bone_the_thesis_gave_it(heat_rigs, name):
    """Diffusion only blends across seams: most vertices keep their bone, and a
    vertex's main bone is one the thesis blends it with, or next to one of
    those in the skeleton (sharing a joint): never a bone from elsewhere."""
    mesh, seg, sk, w = heat_rigs[name]
    t = skin(mesh, seg, sk, THESIS)
    bone, n = bone_of_joints(sk)
    def main_bone(sw):
        per_bone = np.zeros((mesh.n_vertices, n))
        np.add.at(per_bone, (np.arange(mesh.n_vertices)[:, None], bone[sw.joints]), sw.weights)
        return np.argmax(per_bone, axis=1)

    main = main_bone(w)
    assert (main == main_bone(t)).mean() > 0.8
    chains = sk.bones()
    roots = np.flatnonzero(sk.parents < 0)
    ends = [set(map(int, ch[[0, -1]])) for ch in chains] + [{int(r)} for r in roots]
    near = np.array([[bool(ends[a] & ends[b]) for b in range(n)] for a in range(n)])
    given = np.where(t.weights > 0, bone[t.joints], -1)
    ok = np.zeros(mesh.n_vertices, dtype=bool)
    for k in range(given.shape[1]):
        g = given[:, k]
        ok |= (g >= 0) & near[main, np.maximum(g, 0)]
    assert ok.all(), np.flatnonzero(~ok)[:10]


def test_max_influences_caps_the_heat_weights(torso):
    mesh, seg, sk, _, _ = torso
    w = skin(mesh, seg, sk, with_value(HEAT, "skinning", "max_influences", 2))
    assert np.all(w.weights[:, 2:] == 0)
    assert np.allclose(w.weights.sum(axis=1), 1.0)


def test_continuous_top_keeps_k_without_a_jump():
    x = np.array([[0.5, 0.3, 0.1, 0.06, 0.04]])
    y = continuous_top(x, 4, 0.0)
    assert np.allclose(y, [[0.46, 0.26, 0.06, 0.02, 0.0]] / np.float64(0.8))
    # the 4th and 5th swap places: the result changes as little as the input
    a = continuous_top(np.array([[0.5, 0.3, 0.1, 0.0501, 0.0499]]), 4, 0.0)
    b = continuous_top(np.array([[0.5, 0.3, 0.1, 0.0499, 0.0501]]), 4, 0.0)
    assert np.abs(a - b).max() < 1e-3
    # the floor cuts small weights; a row with nothing left keeps its largest
    assert np.allclose(continuous_top(np.array([[0.9, 0.1]]), 4, 0.2), [[1.0, 0.0]])
    assert np.allclose(continuous_top(np.array([[0.05, 0.04]]), 4, 0.2), [[1.0, 0.0]])


def test_bone_of_joints_numbers_the_chains_and_the_roots(torso):
    sk = torso[2]
    bone, n = bone_of_joints(sk)
    assert n == len(sk.bones()) + 1
    for c, ch in enumerate(sk.bones()):
        assert np.all(bone[ch[1:]] == c)
    assert bone[0] == n - 1
