"""An animator's skeleton: one tree, rooted at the hips, with names a tool maps (issue 11)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skeletor_core.errors import RigError
from skeletor_core.skeleton.names import HUMANOID_BONES, animator_skeleton, find_biped
from skeletor_core.skeleton.rooting import (join_roots, promote_branch_starts,
                                            promote_part_entries, reroot)
from skeletor_core.types import Orientation, Skeleton, SkinWeights
from tests.conftest import RESOURCES, shared_data

REQUIRED = ("hips", "spine", "head", "leftUpperArm", "leftLowerArm", "leftHand", "rightUpperArm",
            "rightLowerArm", "rightHand", "leftUpperLeg", "leftLowerLeg", "leftFoot",
            "rightUpperLeg", "rightLowerLeg", "rightFoot")
#: The humanoid names a structural skeleton never has (it may have a "head" or a "spine").
LIMBS = tuple(n for n in HUMANOID_BONES if n.startswith(("left", "right")))


class _Builder:
    """A skeleton drawn as chains: each ``chain`` adds joints with nodes between them."""

    def __init__(self):
        self.pos, self.par, self.kinds, self.parts = [], [], [], []

    def joint(self, p, parent, kind, part, nodes=2):
        if parent >= 0 and nodes:
            a = np.asarray(self.pos[parent])
            for t in np.linspace(0, 1, nodes + 2)[1:-1]:
                self.pos.append(a + t * (np.asarray(p) - a))
                self.par.append(parent)
                self.kinds.append("node")
                self.parts.append(part)
                parent = len(self.pos) - 1
        self.pos.append(np.asarray(p, float))
        self.par.append(parent)
        self.kinds.append(kind)
        self.parts.append(part)
        return len(self.pos) - 1

    def build(self):
        return Skeleton(np.array(self.pos), self.par, tuple(self.kinds), self.parts)


def biped_skeleton(turn=None, crotch_tip=False) -> Skeleton:
    """A clean biped (Y up, facing +Z), rooted at the chest as the level sets root it.

    ``crotch_tip`` hangs a tip from the hips between the feet, a little lower than them
    (a loincloth, or a body stroked down to its crotch).
    """
    b = _Builder()
    chest = b.joint((0, 1.40, 0), -1, "junction", 0)
    b.joint((0, 1.75, 0), b.joint((0, 1.50, 0), chest, "boundary", 1), "end", 1)  # neck, head
    hips = b.joint((0, 0.95, 0), chest, "junction", 0, nodes=4)
    for s, (arm, fore, hand, leg, shin) in ((1, (2, 3, 4, 5, 6)), (-1, (7, 8, 9, 10, 11))):
        sh = b.joint((0.2 * s, 1.38, 0), chest, "boundary", 0)
        el = b.joint((0.42 * s, 1.15, 0), sh, "boundary", arm)
        wr = b.joint((0.62 * s, 0.95, 0.02), el, "boundary", fore)
        b.joint((0.72 * s, 0.85, 0.03), wr, "end", hand)
        hip = b.joint((0.1 * s, 0.9, 0), hips, "boundary", 0)
        knee = b.joint((0.11 * s, 0.5, 0.01), hip, "boundary", leg)
        ankle = b.joint((0.12 * s, 0.1, 0), knee, "boundary", shin)
        b.joint((0.12 * s, 0.02, 0.15), ankle, "end", shin)
    if crotch_tip:
        b.joint((0.0, 0.0, 0.05), hips, "end", 12)
    sk = b.build()
    turn = np.eye(3) if turn is None else np.asarray(turn)
    return Skeleton(sk.positions @ turn.T, sk.parents, sk.kinds, sk.parts)


def quadruped_skeleton(hip_stub: bool = False) -> Skeleton:
    """Four legs, a neck and head forward (+Z), a tail behind; Y up.  With ``hip_stub``,
    the right hind leg has one joint more, a stub just below its hub (the wolf's rig)."""
    b = _Builder()
    back = b.joint((0, 1.0, -0.5), -1, "junction", 0)
    front = b.joint((0, 1.0, 0.5), back, "junction", 0, nodes=4)
    b.joint((0, 1.4, 1.1), b.joint((0, 1.2, 0.8), front, "boundary", 1), "end", 1)
    b.joint((0, 0.8, -1.4), b.joint((0, 1.0, -0.8), back, "boundary", 2), "end", 2)
    for s in (1, -1):
        for hub, part in ((front, 3 + (s > 0)), (back, 5 + (s > 0))):
            z = np.asarray(b.pos[hub])[2]
            top = hub
            if hip_stub and s < 0 and hub == back:
                top = b.joint((0.1 * s, 0.95, z), top, "boundary", 0)
            top = b.joint((0.25 * s, 0.9, z), top, "boundary", 0)
            knee = b.joint((0.25 * s, 0.5, z), top, "boundary", part)
            b.joint((0.25 * s, 0.0, z + 0.05), knee, "end", part)
    return b.build()


def _segment_weights(sk: Skeleton, n: int = 400, seed: int = 1):
    """Points along the segments, each weighted to its segment and a little to the one before."""
    rng = np.random.default_rng(seed)
    child = np.flatnonzero(sk.parents >= 0)
    j = rng.choice(child, n)
    t = rng.random(n)
    pts = sk.positions[sk.parents[j]] * (1 - t[:, None]) + sk.positions[j] * t[:, None]
    J = np.zeros((n, 4), np.int64)
    W = np.zeros((n, 4))
    J[:, 0], W[:, 0] = j, 0.7
    # the segment before, where there is one (a root has no segment of its own)
    before = sk.parents[j]
    has = (before >= 0) & (sk.parents[np.maximum(before, 0)] >= 0)
    J[:, 1], W[:, 1] = np.where(has, before, j), 0.3
    return pts, SkinWeights(J, W, j)


def _segments_of(sk: Skeleton, weights: SkinWeights):
    """Per vertex, the set of weighted segments as pairs of end positions (geometry only)."""
    out = []
    for row_j, row_w in zip(weights.joints, weights.weights):
        segs = set()
        for j, w in zip(row_j, row_w):
            if w <= 0:
                continue
            p = sk.parents[j]
            a = tuple(np.round(sk.positions[j], 9))
            b = tuple(np.round(sk.positions[p], 9)) if p >= 0 else a
            segs.add((frozenset((a, b)), round(float(w), 9)))
        out.append(segs)
    return out


# --------------------------------------------------------------------------- tree bookkeeping


def test_reroot_keeps_every_vertex_on_the_same_pieces_of_bone():
    sk = biped_skeleton()
    _, weights = _segment_weights(sk)
    hips = int(np.flatnonzero(np.all(np.isclose(sk.positions, (0, 0.95, 0)), axis=1))[0])
    new, new_w, order = reroot(sk, weights, hips)
    assert new.parents[0] == -1 and np.allclose(new.positions[0], (0, 0.95, 0))
    assert np.all(new.parents < np.arange(new.n_joints))
    np.testing.assert_array_equal(new.positions, sk.positions[order])
    assert _segments_of(new, new_w) == _segments_of(sk, weights)


def test_join_roots_hangs_every_tree_from_the_nearest_joint_of_the_main_one():
    sk = biped_skeleton()
    extra = Skeleton(np.vstack([sk.positions, [[0.5, 1.8, 0], [0.6, 1.9, 0]]]),
                     np.concatenate([sk.parents, [-1, sk.n_joints]]),
                     sk.kinds + ("end", "end"), np.concatenate([sk.parts, [12, 12]]))
    _, weights = _segment_weights(extra)
    joined, new_w, index_of = join_roots(extra, weights)
    assert len(joined.roots) == 1
    hat = int(index_of[sk.n_joints])  # the prop's joint nearest the body
    assert np.allclose(joined.positions[joined.parents[hat]], (0, 1.75, 0))  # the head's tip
    moved = [s for s, t in zip(_segments_of(joined, new_w), _segments_of(extra, weights))
             if s != t]
    assert len(moved) < len(weights.joints) // 10  # only the prop's own segment changed key


def test_trees_that_touch_become_one_joint_not_a_bone_of_no_length():
    sk = biped_skeleton()
    head_tip = int(np.flatnonzero(np.all(np.isclose(sk.positions, (0, 1.75, 0)), axis=1))[0])
    extra = Skeleton(np.vstack([sk.positions, [[0, 1.75, 0], [0.1, 1.9, 0]]]),
                     np.concatenate([sk.parents, [-1, sk.n_joints]]),
                     sk.kinds + ("end", "end"), np.concatenate([sk.parts, [12, 12]]))
    _, weights = _segment_weights(extra)
    joined, new_w, index_of = join_roots(extra, weights)
    assert joined.n_joints == extra.n_joints - 1 and len(joined.roots) == 1
    seg = np.linalg.norm(joined.positions[1:] - joined.positions[joined.parents[1:]], axis=1)
    assert seg.min() > 0
    hat = int(index_of[sk.n_joints + 1])
    assert joined.parents[hat] == index_of[head_tip]  # the prop hangs from the head's tip
    assert index_of[sk.n_joints] == index_of[head_tip]  # the touching joint is the tip
    assert np.allclose(new_w.weights.sum(axis=1), 1.0) and new_w.joints.max() < joined.n_joints


def test_every_part_entry_and_every_branch_start_is_an_articulation():
    b = _Builder()
    root = b.joint((0, 0, 0), -1, "junction", 0)
    b.joint((1, 0, 0), root, "end", 1, nodes=3)  # part 1 starts at the junction
    mid = b.joint((0, 1, 0), root, "end", 0, nodes=1)
    sk = b.build()
    sk = Skeleton(sk.positions, sk.parents, sk.kinds,
                  np.where(np.arange(sk.n_joints) == mid, 2, sk.parts))  # part 2 starts at a node
    promoted = promote_part_entries(sk)
    first_in_part1 = int(np.flatnonzero((sk.parents == root) & (sk.parts == 1))[0])
    assert promoted.kinds[first_in_part1] == "boundary"
    assert promoted.kinds[sk.parents[mid]] == "boundary"
    assert promote_branch_starts(sk, 0.2) is sk  # limbs only: nothing to add
    spine = biped_skeleton()  # the chest and the hips, a spine between them
    hips = int(np.flatnonzero(np.all(np.isclose(spine.positions, (0, 0.95, 0)), axis=1))[0])
    turned, _, _ = reroot(spine, None, hips)
    out = promote_branch_starts(turned, 0.2)
    added = [j for j in range(out.n_joints) if out.kinds[j] != turned.kinds[j]]
    assert len(added) == 1 and out.kinds[added[0]] == "joint"
    y = out.positions[added[0]][1]
    assert 0.95 < y < 0.95 + 0.35 * (1.40 - 0.95)  # near the start of the spine


# --------------------------------------------------------------------------- names


def _names(sk, orientation=None, plane=None):
    _, weights = _segment_weights(sk)
    out, _, biped, _ = animator_skeleton(sk, weights, orientation, plane)
    return out, biped


def test_a_biped_gets_the_humanoid_names_and_is_rooted_at_its_hips():
    sk, biped = _names(biped_skeleton())
    assert biped is not None
    assert set(REQUIRED) <= set(sk.names)
    assert sk.names[0] == "hips" and np.allclose(sk.positions[0], (0, 0.95, 0))
    assert len(set(sk.names)) == sk.n_joints
    at = dict(zip(sk.names, sk.positions))
    np.testing.assert_allclose(at["leftLowerArm"], (0.42, 1.15, 0))
    np.testing.assert_allclose(at["leftHand"], (0.62, 0.95, 0.02))
    np.testing.assert_allclose(at["rightLowerLeg"], (-0.11, 0.5, 0.01))
    np.testing.assert_allclose(at["rightFoot"], (-0.12, 0.1, 0))
    assert all(n in HUMANOID_BONES or n.endswith(("_end", ".L", ".R")) or ".node" in n
               for n, k in zip(sk.names, sk.kinds) if k != "node")
    nodes = [n for n, k in zip(sk.names, sk.kinds) if k == "node"]
    assert nodes and all(".node" in n for n in nodes)


def test_a_tip_between_the_feet_and_lower_is_no_foot():
    sk, biped = _names(biped_skeleton(crotch_tip=True))
    assert biped is not None
    at = dict(zip(sk.names, sk.positions))
    np.testing.assert_allclose(at["leftFoot"], (0.12, 0.1, 0))
    np.testing.assert_allclose(at["rightFoot"], (-0.12, 0.1, 0))


def test_left_is_the_characters_left_for_the_declared_front():
    sk, _ = _names(biped_skeleton())
    at = dict(zip(sk.names, sk.positions))
    assert at["leftHand"][0] > 0 and at["rightHand"][0] < 0  # facing +Z: left is +X
    turned = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # Y up -> Z up, front -> -Y
    zup, _ = _names(biped_skeleton(turned), Orientation("+Z", "-Y"))
    assert zup.names == sk.names
    back, _ = _names(biped_skeleton(), Orientation("+Y", "-Z"))  # facing away: left is -X
    at = dict(zip(back.names, back.positions))
    assert at["leftHand"][0] < 0


def test_a_quadruped_gets_structural_names_paired_left_and_right():
    sk, biped = _names(quadruped_skeleton())
    assert biped is None
    names = [n for n, k in zip(sk.names, sk.kinds) if k != "node"]
    assert not set(names) & set(LIMBS)
    lefts = [n for n in names if n.endswith(".L")]
    assert len(lefts) >= 6 and all(n[:-2] + ".R" in names for n in lefts)
    assert any(n.startswith("front_leg") for n in names) and any(
        n.startswith("hind_leg") for n in names)
    assert any(n.startswith("tail") for n in names) and any(n.startswith("head") for n in names)
    at = dict(zip(sk.names, sk.positions))
    assert all(at[n][0] > 0 for n in lefts)


def test_a_chain_with_a_joint_more_is_named_after_its_partner_joint_by_joint():
    # the right hind leg has a hip stub its left partner lacks: numbered by index, the
    # right chain's names were one joint off (hind_leg.L mirrored onto hind_leg.001.R), so a
    # flipped paste or a retarget by name paired a thigh with a hip; the stub is .extra
    sk, _ = _names(quadruped_skeleton(hip_stub=True))
    at = dict(zip(sk.names, sk.positions))
    lefts = [n for n, k in zip(sk.names, sk.kinds) if n.endswith(".L") and k != "node"]
    assert any(n.startswith("hind_leg") for n in lefts)
    for n in lefts:
        mirrored = at[n] * [-1, 1, 1]
        assert np.linalg.norm(at[n[:-2] + ".R"] - mirrored) < 1e-9, n
    stubs = [n for n, k in zip(sk.names, sk.kinds) if ".extra" in n and k != "node"]
    assert len(stubs) == 1 and stubs[0].endswith(".R")
    np.testing.assert_allclose(at[stubs[0]], (-0.1, 0.95, -0.5))


def test_limbs_that_share_joints_are_not_a_biped():
    """A tangled skeleton (both arms through one chain) gets no humanoid names."""
    b = _Builder()
    chest = b.joint((0, 1.4, 0), -1, "junction", 0)
    b.joint((0, 1.75, 0), chest, "end", 1)
    hips = b.joint((0, 0.95, 0), chest, "junction", 0)
    for s in (1, -1):
        b.joint((0.12 * s, 0.05, 0), b.joint((0.1 * s, 0.5, 0), hips, "boundary", 2), "end", 3)
    arm = b.joint((0.3, 1.3, 0), chest, "junction", 4)
    b.joint((0.7, 1.0, 0), arm, "end", 5)
    b.joint((-0.7, 1.0, 0), arm, "end", 6)
    assert find_biped(b.build()) is None


def test_names_are_unique_and_stable_and_renames_apply():
    first, _ = _names(biped_skeleton())
    again, _ = _names(biped_skeleton())
    assert first.names == again.names
    sk = biped_skeleton()
    _, weights = _segment_weights(sk)
    renamed, _, _, _ = animator_skeleton(sk, weights, renames={"leftHand": "L_Hand"})
    assert "L_Hand" in renamed.names and "leftHand" not in renamed.names
    # the user's name wins over an automatic one, which takes .auto; two joints the user
    # gave one name are refused
    mine, _, _, _ = animator_skeleton(sk, weights, renames={"leftHand": "rightHand"})
    assert mine.names[again.names.index("leftHand")] == "rightHand"
    assert mine.names[again.names.index("rightHand")] == "rightHand.auto"
    with pytest.raises(ValueError, match="unique"):
        animator_skeleton(sk, weights, renames={"leftHand": "x", "rightHand": "x"})


# --------------------------------------------------------------------------- the pipeline


@pytest.fixture(scope="module")
def mannequin_rig(mannequin, mannequin_session):
    from skeletor_core.pipeline import rig

    return rig(mannequin, mannequin_session)


def _local_radius(mesh, point) -> float:
    from scipy.spatial import cKDTree

    tree = mesh.__dict__.setdefault("_test_tree", cKDTree(mesh.vertices))
    return float(tree.query(point)[0])


def _check_mirrored(mesh, skeleton, plane):
    names = dict(zip(skeleton.names, skeleton.positions))
    lefts = [n for n, k in zip(skeleton.names, skeleton.kinds) if n.startswith("left")
             and k != "node"]
    assert lefts
    for n in lefts:
        partner = "right" + n[4:]
        assert partner in names, n
        mirrored = plane.reflect(names[n][None])[0]
        radius = max(_local_radius(mesh, names[n]), _local_radius(mesh, names[partner]))
        assert np.linalg.norm(mirrored - names[partner]) < radius, n
        assert names[n][0] > names[partner][0], n  # the character's left is +X


def test_the_mannequin_is_a_named_biped_mirrored_across_its_plane(mannequin, mannequin_rig):
    from skeletor_core.symmetry import find_symmetry_plane

    sk = mannequin_rig.skeleton
    assert set(REQUIRED) <= set(sk.names)
    assert len(sk.roots) == 1 and sk.names[0] == "hips"
    _check_mirrored(mannequin, sk, find_symmetry_plane(mannequin))


def test_a_pose_by_names_applies_unchanged_after_a_rebuild(mannequin, mannequin_session,
                                                           mannequin_rig, tmp_path):
    from skeletor_core.deform.pose import posed_joints, pose_from_drags
    from skeletor_core.io import read_pose, write_pose
    from skeletor_core.pipeline import rig

    path = tmp_path / "p.pose.json"
    write_pose(path, [("leftLowerArm", (0.6, 1.5, 0.3)), ("rightLowerLeg", (-0.1, 0.6, 0.5))])
    assert json.loads(path.read_text())["drags"][0]["joint"] == "leftLowerArm"
    drags = read_pose(path)
    again = rig(mannequin, mannequin_session)
    assert again.skeleton.names == mannequin_rig.skeleton.names
    a = posed_joints(mannequin_rig.skeleton, pose_from_drags(mannequin_rig.skeleton, drags))
    b = posed_joints(again.skeleton, pose_from_drags(again.skeleton, drags))
    np.testing.assert_allclose(a, b, atol=1e-12)
    with pytest.raises(ValueError, match="no joint named 'leftElbow'"):
        pose_from_drags(again.skeleton, [("leftElbow", (0, 0, 0))])
    # the export's own joints (a hub's branch joint, the root's tip) say what to drag
    with pytest.raises(ValueError, match="branch joint of the export: drag 'leftUpperArm'"):
        pose_from_drags(again.skeleton, [("chest-leftUpperArm", (0, 0, 0))])
    with pytest.raises(ValueError, match="root's tip in the export"):
        pose_from_drags(again.skeleton, [("hips_end", (0, 0, 0))])


def test_renames_in_the_session_survive_a_rebuild(mannequin, mannequin_session, tmp_path):
    import dataclasses

    from skeletor_core.io import read_sketch, write_sketch
    from skeletor_core.pipeline import rig

    session = dataclasses.replace(mannequin_session, joint_names=(("leftHand", "hand.L"),),
                                  orientation=Orientation("+Y", "+Z"))
    write_sketch(tmp_path / "s.sketch.json", session)
    back = read_sketch(tmp_path / "s.sketch.json")
    assert back.joint_names == (("leftHand", "hand.L"),)
    assert back.orientation == Orientation()
    assert "hand.L" in rig(mannequin, back, until="skeleton").skeleton.names
    clash = dataclasses.replace(back, joint_names=(("leftHand", "x"), ("rightHand", "x")))
    with pytest.raises(RigError, match="unique"):
        rig(mannequin, clash, until="skeleton")


@pytest.mark.shared_data
def test_a_shared_biped_gets_the_humanoid_names():
    from skeletor_core.pipeline import rig

    result = rig(shared_data("rignet", "9000_remesh.obj"),
                 shared_data("rignet", "sketches", "9000.careful.sketch.json"))
    # the knees and elbows need joints there (issue 12); the rest is always named
    always = {"hips", "spine", "head", "leftUpperArm", "rightUpperArm", "leftHand", "rightHand",
              "leftUpperLeg", "rightUpperLeg", "leftFoot", "rightFoot"}
    assert always <= set(result.skeleton.names)


@pytest.mark.shared_data
@pytest.mark.parametrize("model", ["wolf", "2982"])
def test_shared_quadrupeds_are_not_bipeds_and_pair_their_legs(model):
    from skeletor_core.pipeline import rig

    if model == "wolf":
        mesh = shared_data("rigged", "wolf.obj")
        sketch = shared_data("rigged", "sketches", "wolf.careful.sketch.json")
    else:
        mesh = shared_data("rignet", f"{model}_remesh.obj")
        sketch = shared_data("rignet", "sketches", f"{model}.careful.sketch.json")
    result = rig(mesh, sketch, until="skeleton")
    names = set(result.skeleton.names)
    assert not names & set(LIMBS)
    assert {"front_leg.L", "front_leg.R", "hind_leg.L", "hind_leg.R"} <= names
    assert str(RESOURCES)  # the bundled data stays where the tests expect it
