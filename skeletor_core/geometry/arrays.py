"""Small array helpers the stages share.

:func:`sorted_unique` is ``np.unique`` of a 1-D array by one sort: numpy 2.3
and later find the distinct values of an integer array with a hash table
first, several times slower on the edge and node keys of a part's graphs
(about half of them repeated) than a sort and a mask; the answer is the same.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sorted_unique"]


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

