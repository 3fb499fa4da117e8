"""Evaluation metrics of thesis 6.4.2: E_smo (Eq. 6.4.1) and E_ori (Eq. 6.4.2-6.4.4)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.skeleton.metrics import (bone_directions, joint_axes, skin_mapping_error,
                                            smoothness_error)
from skeletor_core.types import Skeleton, SkinWeights


def _chain(points, kinds=None):
    n = len(points)
    kinds = kinds or ("end",) + ("node",) * (n - 2) + ("end",)
    return Skeleton(np.asarray(points, float), np.arange(n) - 1, kinds, np.zeros(n, np.int64))


def test_smoothness_of_a_straight_bone_is_zero():
    sk = _chain([[0, y, 0] for y in np.linspace(0, 1, 6)])
    per, mean = smoothness_error(sk)
    assert per.shape == (1,)
    assert mean == pytest.approx(0.0, abs=1e-12)


def test_smoothness_grows_with_the_bend_and_splits_by_bone():
    def zigzag(amp):
        return [[amp * (i % 2), i * 0.1, 0] for i in range(7)]

    small = smoothness_error(_chain(zigzag(0.01)))[1]
    large = smoothness_error(_chain(zigzag(0.05)))[1]
    assert 0 < small < large
    # Eq. 6.4.1 with Aug = exp: |e^-1 - e^cos(theta)| per interior point
    p = np.array(zigzag(0.05))
    u, w = p[0] - p[1], p[2] - p[1]
    cos = u @ w / np.linalg.norm(u) / np.linalg.norm(w)
    assert large == pytest.approx(abs(np.exp(-1) - np.exp(cos)), rel=1e-9)
    # an articulation in the middle makes two bones, the angle at it is not counted
    kinds = ("end", "node", "node", "boundary", "node", "node", "end")
    per, _ = smoothness_error(_chain(zigzag(0.05), kinds))
    assert per.shape == (2,)


def test_skin_mapping_error_is_small_for_a_tube_around_its_axis(cylinder):
    ys = np.linspace(-0.9, 0.9, 10)
    sk = _chain([[0, y, 0] for y in ys])
    near = np.argmin(np.abs(cylinder.vertices[:, 1][:, None] - ys[None]), axis=1)
    w = SkinWeights(np.stack([near, 0 * near, 0 * near, 0 * near], axis=1),
                    np.tile([1.0, 0, 0, 0], (len(near), 1)), near)
    per, mean = skin_mapping_error(cylinder, sk, w)
    covered = np.isfinite(per)
    # interior joints only: not the two tips
    assert covered.sum() == len(ys) - 2 and not covered[0] and not covered[-1]
    assert mean < 0.05
    # the axis found from the surface is the tube's axis
    axes = joint_axes(cylinder, sk, near)
    assert np.all(np.abs(axes[1:-1, 1]) > 0.99)


def test_skin_mapping_error_grows_when_the_mapping_is_wrong(cylinder, rng):
    ys = np.linspace(-0.9, 0.9, 10)
    sk = _chain([[0, y, 0] for y in ys])
    good = np.argmin(np.abs(cylinder.vertices[:, 1][:, None] - ys[None]), axis=1)
    bad = rng.integers(0, len(ys), len(good))  # vertices scattered over the bone (Fig. 6-7)

    def error(near):
        w = SkinWeights(np.stack([near] + [0 * near] * 3, axis=1),
                        np.tile([1.0, 0, 0, 0], (len(near), 1)), near)
        return skin_mapping_error(cylinder, sk, w)[1]

    assert error(bad) > 5 * error(good)
    assert error(bad) > 0.3


def test_bone_directions_average_the_two_segments():
    sk = _chain([[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    d, interior = bone_directions(sk)
    assert interior.tolist() == [False, True, False]
    assert np.allclose(d[1], np.array([1, 1, 0]) / np.sqrt(2))


def test_metrics_reject_bad_input(cylinder):
    sk = _chain([[0, 0, 0], [0, 1, 0]])
    with pytest.raises(TypeError, match="skeleton"):
        smoothness_error("not a skeleton")
    w = SkinWeights(np.zeros((3, 4), np.int64), np.tile([1.0, 0, 0, 0], (3, 1)),
                    np.zeros(3, np.int64))
    with pytest.raises(ValueError, match="nearest"):
        skin_mapping_error(cylinder, sk, w)
