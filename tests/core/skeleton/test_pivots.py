"""One pivot per place (6.2.3): a joint that repeats another's place and motion is that one."""

from __future__ import annotations

import numpy as np
import pytest

from tests import shapes
from tests.conftest import shared_data
from skeletor_core.geometry.surface import depth
from skeletor_core.params import Params
from skeletor_core.skeleton.assembly import one_pivot_per_place
from skeletor_core.skeleton.names import animator_skeleton
from skeletor_core.types import Mesh, Skeleton, SkinWeights

RADII = Params().skeleton.pivot_merge_radii
TIPS = np.array([(1.4, 0.0, 0.0), (-0.5, 0.8, 0.0), (-0.5, -0.8, 0.0)])


@pytest.fixture(scope="module")
def star():
    """Three tubes of radius 0.15 from the origin to ``TIPS``."""
    return shapes.star(tuple(map(tuple, TIPS)), radius=0.15)


def _chain(entry_gap, siblings=False):
    """A rig of the star: from the first arm's tip (the root) in to a boundary joint
    ``entry_gap`` from the junction at the middle (its one child), then out along the
    other two arms; with ``siblings``, the junction holds the root's arm and two
    boundary joints close to it hold the others."""
    d1, d2, d3 = (TIPS / np.linalg.norm(TIPS, axis=1)[:, None])
    pos = [0.9 * TIPS[0], 0.5 * TIPS[0]]
    kinds = ["end", "node"]
    parents = [-1, 0]
    parts = [0, 0]
    if siblings:
        pos += [(0, 0, 0), 0.03 * d2, 0.5 * TIPS[1], 0.85 * TIPS[1],
                0.03 * d3, 0.5 * TIPS[2], 0.85 * TIPS[2]]
        kinds += ["junction", "boundary", "node", "end", "boundary", "node", "end"]
        parents += [1, 2, 3, 4, 2, 6, 7]
        parts += [0, 0, 1, 1, 0, 2, 2]
    else:
        pos += [entry_gap * d1, 0.5 * entry_gap * d1, (0, 0, 0), 0.5 * TIPS[1], 0.85 * TIPS[1],
                0.5 * TIPS[2], 0.85 * TIPS[2]]
        kinds += ["boundary", "node", "junction", "node", "end", "node", "end"]
        parents += [1, 2, 3, 4, 5, 4, 7]
        parts += [0, 3, 3, 1, 1, 2, 2]
    return Skeleton(np.array(pos, dtype=np.float64), np.array(parents), tuple(kinds),
                    np.array(parts), tuple(f"j{k}" for k in range(len(pos))))


def _weights(mesh, sk):
    """Each vertex fully on its nearest joint or node."""
    near = np.linalg.norm(mesh.vertices[:, None] - sk.positions[None], axis=2).argmin(axis=1)
    j4 = np.zeros((mesh.n_vertices, 4), dtype=np.int64)
    w4 = np.zeros((mesh.n_vertices, 4))
    j4[:, 0], w4[:, 0] = near, 1.0
    return SkinWeights(j4, w4, near)


def test_a_limb_entry_by_the_junction_it_leads_to_is_that_junction(star):
    # the entry joint lies 0.03 from the junction, a fifth of the tube's radius: both turn
    # the other two arms about the same point
    sk = _chain(0.03)
    assert RADII * float(depth(star, sk.positions[[2, 4]]).min()) > 0.03
    weights = _weights(star, sk)
    out, w, index_of = one_pivot_per_place(star, sk, weights, RADII)
    assert out.n_joints == sk.n_joints - 2  # the entry joint and the node between
    j = int(index_of[4])
    assert out.kinds[j] == "junction" and np.allclose(out.positions[j], 0.0)
    assert index_of[2] == index_of[3] == j
    # the junction takes the entry joint's bone, from the root's arm
    assert np.allclose(out.positions[out.parents[j]], sk.positions[1])
    assert out.parts[j] == sk.parts[2]
    assert np.all(out.parents < np.arange(out.n_joints))
    # the weight of the dropped joints goes to the junction, none is lost
    before = np.bincount(weights.nearest, minlength=sk.n_joints)
    after = np.bincount(w.joints[:, 0], weights=w.weights[:, 0], minlength=out.n_joints)
    assert after[j] == before[[2, 3, 4]].sum()
    assert np.isclose(after.sum(), star.n_vertices)
    # the other joints keep their places and kinds
    for k in (0, 1, 5, 6, 7, 8):
        assert np.allclose(out.positions[index_of[k]], sk.positions[k])
        assert out.kinds[index_of[k]] == sk.kinds[k]


def test_joints_apart_or_turning_limbs_of_their_own_stay(star):
    # an entry joint farther than the radius from its junction is a bone of its own
    far = _chain(0.3)
    assert RADII * float(depth(star, far.positions[[2, 4]]).min()) < 0.3
    assert one_pivot_per_place(star, far, None, RADII)[0] is far
    # two limbs leaving a junction each from a joint beside it turn each on its own
    sib = _chain(0.0, siblings=True)
    assert one_pivot_per_place(star, sib, None, RADII)[0] is sib
    # 0 keeps every joint
    near = _chain(0.03)
    assert one_pivot_per_place(star, near, None, 0.0)[0] is near


def _rooted(gap):
    """A rig of the star rooted at the first arm's boundary joint by the middle, a
    junction ``gap`` from it, the arms out from there: the first arm from the root, the
    other two from the junction."""
    d1 = TIPS[0] / np.linalg.norm(TIPS[0])
    pos = [0.03 * d1, 0.5 * TIPS[0], 0.85 * TIPS[0], 0.03 * d1 - gap * d1]
    kinds, parents, parts = ["boundary", "node", "end", "junction"], [-1, 0, 1, 0], [0, 1, 1, 0]
    for p, tip in enumerate(TIPS[1:]):
        k = len(pos)
        pos += [0.5 * tip, 0.85 * tip]
        kinds += ["node", "end"]
        parents += [3, k]
        parts += [p + 2, p + 2]
    return Skeleton(np.array(pos, dtype=np.float64), np.array(parents), tuple(kinds),
                    np.array(parts), tuple(f"j{k}" for k in range(len(pos))))


def test_a_split_by_the_root_is_the_root(star):
    # each branch of the root turns on its own about it (a drag, the armature's branch
    # joints): a junction 0.03 from it, the arms off it, is the root
    sk = _rooted(0.03)
    out, _, index_of = one_pivot_per_place(star, sk, None, RADII)
    assert out.n_joints == sk.n_joints - 1 and index_of[3] == 0
    assert out.kinds[0] == "junction" and np.allclose(out.positions[0], sk.positions[0])
    assert list(out.parents[index_of[[1, 4, 6]]]) == [0, 0, 0]
    # farther out it is a joint of its own; a limb's one first joint by the root stays
    far = _rooted(0.3)
    assert one_pivot_per_place(star, far, None, RADII)[0] is far
    limb = Skeleton(sk.positions[[3, 0, 1, 2]], np.array([-1, 0, 1, 2]),
                    ("junction", "boundary", "node", "end"), np.array([0, 1, 1, 1]))
    assert one_pivot_per_place(star, limb, None, RADII)[0] is limb


def test_one_pivot_per_place_does_not_depend_on_the_models_turn(star):
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    sk = _chain(0.03)
    turned = Mesh(2.0 * star.vertices @ q.T, star.faces)
    tsk = Skeleton(2.0 * sk.positions @ q.T, sk.parents, sk.kinds, sk.parts, sk.names)
    a, _, ia = one_pivot_per_place(star, sk, None, RADII)
    b, _, ib = one_pivot_per_place(turned, tsk, None, RADII)
    assert np.array_equal(ia, ib) and a.kinds == b.kinds
    assert np.allclose(b.positions, 2.0 * a.positions @ q.T)


def test_the_animators_rig_has_one_pivot_per_place(star):
    sk = _chain(0.03)
    out, weights, _, index_of = animator_skeleton(sk, _weights(star, sk), mesh=star)
    assert out.n_joints == sk.n_joints - 2 and index_of[2] == index_of[4]
    assert len(out.names) == out.n_joints and len(set(out.names)) == out.n_joints
    assert int(weights.joints.max()) < out.n_joints
    kept, _, _, _ = animator_skeleton(sk, _weights(star, sk))  # without the mesh: as it was
    assert kept.n_joints == sk.n_joints


def test_shared_rigs_have_one_pivot_per_place():
    # 1347 careful had a boundary joint 0.01 of its depth from the junction below it,
    # its one child (the rig before one_pivot_per_place)
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    mesh = load_mesh(shared_data("rignet", "1347_remesh.obj"))
    sk = rig(mesh, read_sketch(shared_data("rignet", "sketches", "1347.careful.sketch.json")),
             until="skeleton").skeleton
    kinds, children = sk.kinds, sk.children
    for y in range(sk.n_joints):
        if kinds[y] not in ("boundary", "junction") or len(children[y]) != 1:
            continue
        x = int(children[y][0])
        while kinds[x] == "node" and len(children[x]) == 1:
            x = int(children[x][0])
        if kinds[x] in ("boundary", "junction"):
            gap = np.linalg.norm(sk.positions[x] - sk.positions[y])
            assert gap >= RADII * float(depth(mesh, sk.positions[[x, y]]).min()), (y, x)
