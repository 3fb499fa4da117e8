"""Mirrored end joints (:mod:`skeletor_core.skeleton.paired_ends`)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.params import Params, with_value
from skeletor_core.pipeline import rig
from skeletor_core.types import SketchSession
from tests import shapes

ARM_R = 0.05


def _arm(side: float, reach: float, raise_deg: float = 0.0) -> np.ndarray:
    """The shoulder of ``figure``'s arm on ``side`` and the point ``reach`` along it.

    ``raise_deg`` lifts the left arm (+x) as ``figure(arm_raise_deg=...)`` does.
    """
    sh = np.array([0.2 * side, 1.36, 0.0])
    a = np.radians(45.0 + (raise_deg if side > 0 else 0.0))
    return np.stack([sh, sh + reach * np.array([np.sin(a) * side, -np.cos(a), 0.0])])


def _arm_ends(params=None):
    # a figure mirror-symmetric across x = 0, its arms stroked quickly: the left one
    # (+x) stops 2.5 arm radii short of the hand's tip, the right one runs to it
    cam = shapes.camera_looking_at([0, 1.1, 0])
    strokes = [shapes.stroke_along(cam, [[0, 0.95, 0], [0, 1.62, 0]], n=40, seed=1)]
    strokes += [shapes.stroke_along(cam, _arm(side, reach), n=40, seed=2 + i)
                for i, (side, reach) in enumerate(((1.0, 0.62 + ARM_R - 2.5 * ARM_R),
                                                   (-1.0, 0.62 + ARM_R)))]
    sk = rig(shapes.figure(), SketchSession(tuple(strokes)), params,
             until="skeleton").skeleton
    ends = [sk.positions[j] for j in range(sk.n_joints) if sk.kinds[j] == "end"
            and sk.positions[j, 1] < 1.2 and abs(sk.positions[j, 0]) > 0.3]
    assert len(ends) == 2
    return sorted(ends, key=lambda p: p[0])


def test_the_ends_of_a_symmetric_characters_two_arms_mirror_each_other():
    right, left = _arm_ends()
    mirrored = left * [-1.0, 1.0, 1.0]
    assert np.linalg.norm(right - mirrored) < 0.1 * ARM_R
    # between where each stroke ended: the mean of the two
    off = with_value(Params(), "skeleton", "end_mirror_reach_radii", 0.0)
    right0, left0 = _arm_ends(off)
    assert np.linalg.norm(right0 - left0 * [-1.0, 1.0, 1.0]) > 1.0 * ARM_R
    mean = 0.5 * (right0 + left0 * [-1.0, 1.0, 1.0])
    assert np.linalg.norm(right - mean) < 0.1 * ARM_R


@pytest.mark.parametrize("raise_deg", [3.0, 6.0])
def test_a_posed_characters_arm_ends_stay_on_their_own_arms(raise_deg):
    # the left arm raised a little: the hands are no longer each other's mirror image
    # (0.6 and 1.3 arm radii apart after reflection, within the pairing reach); both
    # arms stroked to their tips, each end may move along its arm but not off it
    cam = shapes.camera_looking_at([0, 1.1, 0])
    strokes = [shapes.stroke_along(cam, [[0, 0.95, 0], [0, 1.62, 0]], n=40, seed=1)]
    strokes += [shapes.stroke_along(cam, _arm(side, 0.62 + ARM_R, raise_deg), n=40,
                                    seed=2 + i) for i, side in enumerate((1.0, -1.0))]
    sk = rig(shapes.figure(arm_raise_deg=raise_deg), SketchSession(tuple(strokes)),
             until="skeleton").skeleton
    ends = [sk.positions[j] for j in range(sk.n_joints) if sk.kinds[j] == "end"
            and abs(sk.positions[j, 0]) > 0.3]
    assert len(ends) == 2
    for side in (1.0, -1.0):
        sh, hand = _arm(side, 0.62, raise_deg)
        end = min(ends, key=lambda p: np.linalg.norm(p - hand))
        axis = (hand - sh) / np.linalg.norm(hand - sh)
        rel = end - sh
        assert np.linalg.norm(rel - (rel @ axis) * axis) < 0.1 * ARM_R
        assert np.linalg.norm(end - hand) < 1.0 * ARM_R
