"""The benchmark's tree score (``benchmarks/rig_quality.py``, ``tree``): positions alone
cannot see a head hanging from a hand."""

from __future__ import annotations

import numpy as np

from benchmarks.rig_quality import compare, tree_error

# an artist's rig: a pelvis, a chest, a head above it and two hands out from the chest
JOINTS = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.6, 0.0],
                   [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
BONES = np.array([[0, 1], [1, 2], [1, 3], [1, 4]])


def test_the_tree_score_sees_a_head_hanging_from_a_hand():
    idx = np.arange(len(JOINTS))
    assert tree_error(JOINTS, BONES, JOINTS, idx, JOINTS, BONES) == 0.0
    # every joint where the artist's is, the head's bone from the right hand
    wrong = np.array([[0, 1], [3, 2], [1, 3], [1, 4]])
    err = tree_error(JOINTS, wrong, JOINTS, idx, JOINTS, BONES)
    # the head-hand path is 1.17 instead of 2.0, the head-chest path 2.17 instead of 0.6, ...
    assert err > 0.5
    radius = np.full(len(JOINTS), 0.1)
    right = compare(JOINTS, BONES, JOINTS, JOINTS, BONES, radius, 2.0)
    moved = compare(JOINTS, wrong, JOINTS, JOINTS, BONES, radius, 2.0)
    # the positions' scores cannot tell them apart (the wrong bone passes near no joint
    # that the right one does not), the tree's can
    assert moved["precision"] == right["precision"] == 1.0
    assert moved["j2j"] == right["j2j"] == 0.0
    assert right["tree"] == 0.0 and moved["tree"] > 25.0


def test_a_forest_pays_for_the_pairs_it_cuts_apart():
    # two separate chains (a floor's strokes) where the artist has one: the pairs the
    # prediction does not join count the artist's path, so cutting the tree is no gain
    pred = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]])
    bones = np.array([[0, 1], [2, 3]])
    gt_bones = np.array([[0, 1], [1, 2], [2, 3]])
    joined = tree_error(pred, gt_bones, pred, np.arange(4), pred, gt_bones)
    cut = tree_error(pred, bones, pred, np.arange(4), pred, gt_bones)
    assert joined == 0.0
    # joined pairs (0, 1) and (2, 3): 0; cut pairs: the artist's paths 1+sqrt5, 1+sqrt5+1,
    # sqrt5, sqrt5+1 over the six pairs
    r5 = np.sqrt(5.0)
    assert np.isclose(cut, (4 * r5 + 4) / 6)


def test_pairs_the_artist_does_not_join_are_left_out():
    # an artist's rig of two roots: only the pairs on one of its trees count
    pred = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]])
    gt_bones = np.array([[0, 1], [2, 3]])
    assert tree_error(pred, np.array([[0, 1], [1, 2], [2, 3]]), pred, np.arange(4), pred,
                      gt_bones) == 0.0
