"""sorted_unique and row_nanmedian: numpy's answers, by one sort."""

import numpy as np
import pytest

from skeletor_core.geometry.arrays import row_nanmedian, sorted_unique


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


def test_row_nanmedian_known_answer():
    nan = np.nan
    a = np.array([[3.0, 1.0, 2.0, nan], [4.0, nan, 1.0, nan], [5.0, 5.0, 5.0, 5.0]])
    assert row_nanmedian(a).tolist() == [2.0, 2.5, 5.0]


def test_row_nanmedian_refuses_a_row_of_nan():
    with pytest.raises(ValueError, match="NaN only"):
        row_nanmedian(np.array([[1.0, 2.0], [np.nan, np.nan]]))


@pytest.mark.parametrize("seed", range(5))
def test_row_nanmedian_same_as_numpy(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 12))
    a = rng.random((500, k)) * 10.0 ** rng.integers(-3, 4)
    a[rng.random(a.shape) < 0.3] = np.nan
    a[:, 0] = rng.random(500)  # every row keeps a value
    a[::7] = np.round(a[::7], 1)  # ties
    assert np.array_equal(row_nanmedian(a), np.nanmedian(a, axis=1))
