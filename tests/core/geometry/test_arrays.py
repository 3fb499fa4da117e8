"""sorted_unique: numpy's answer, by one sort."""

import numpy as np
import pytest

from skeletor_core.geometry.arrays import sorted_unique


def test_known_answer():
    u, inv = sorted_unique(np.array([5, 2, 5, 9, 2, 2, 0]), return_inverse=True)
    assert u.tolist() == [0, 2, 5, 9]
    assert inv.tolist() == [2, 1, 2, 3, 1, 1, 0]
    assert inv.dtype == np.int64


def test_empty_and_single():
    assert sorted_unique(np.zeros(0, np.int64)).shape == (0,)
    u, inv = sorted_unique(np.zeros(0, np.int64), return_inverse=True)
    assert u.shape == (0,) and inv.shape == (0,)
    assert sorted_unique(np.array([7])).tolist() == [7]


@pytest.mark.parametrize("seed", range(5))
def test_same_as_numpy(seed):
    rng = np.random.default_rng(seed)
    a = rng.integers(-50, 50, size=rng.integers(1, 2000))
    want, want_inv = np.unique(a, return_inverse=True)
    got, inv = sorted_unique(a, return_inverse=True)
    assert got.dtype == a.dtype
    assert np.array_equal(got, want)
    assert np.array_equal(inv, want_inv.ravel())
    assert np.array_equal(got[inv], a)

