"""Small array helpers the stages share.

:func:`sorted_unique` is ``np.unique`` of a 1-D array by one sort: numpy 2.3
and later find the distinct values of an integer array with a hash table
first, several times slower on the edge and node keys of a part's graphs
(about half of them repeated) than a sort and a mask; the answer is the same.
:func:`row_nanmedian` is ``np.nanmedian(a, axis=1)`` by one sort of the rows:
numpy takes the median of short rows through masked arrays, many times
slower; the answer is the same.
"""

from __future__ import annotations

import numpy as np

__all__ = ["row_nanmedian", "sorted_unique"]


def sorted_unique(values, return_inverse: bool = False):
    """The distinct values of a 1-D array in increasing order, as ``np.unique`` gives them.

    Parameters
    ----------
    values : (N,) array_like
        Integers (or any values ``np.sort`` orders totally; not NaN).
    return_inverse : bool
        Also return the index of each value in the result.

    Returns
    -------
    unique : (U,) ndarray
        Same dtype as ``values``.
    inverse : (N,) int64
        Only with ``return_inverse``: ``unique[inverse] == values``.
    """
    v = np.asarray(values).ravel()
    s = np.sort(v)
    if len(s):
        s = s[np.concatenate([[True], s[1:] != s[:-1]])]
    if not return_inverse:
        return s
    return s, np.searchsorted(s, v).astype(np.int64, copy=False)


def row_nanmedian(values) -> np.ndarray:
    """The median of each row ignoring NaN, as ``np.nanmedian(values, axis=1)`` gives it.

    The mean of the two middle values of a row's sorted non-NaN values (the
    middle one for an odd count), summed and halved as numpy does.

    Parameters
    ----------
    values : (N, K) array_like of float
        Every row holds at least one value that is not NaN.

    Returns
    -------
    (N,) float64
    """
    a = np.asarray(values, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"values must have shape (N, K), got {a.shape}")
    s = np.sort(a, axis=1)  # NaN last
    count = a.shape[1] - np.isnan(a).sum(axis=1)
    if np.any(count == 0):
        raise ValueError("values has a row of NaN only")
    hi = count // 2
    lo = np.where(count % 2 == 1, hi, hi - 1)
    rows = np.arange(len(a))
    return (s[rows, lo] + s[rows, hi]) / 2.0
