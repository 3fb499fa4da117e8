"""Sparse symmetric positive definite solvers: factor once, solve many times.

The Laplacian system of a region of interest depends on the region, not on
the pose, so it is factored when a bone is selected and only solved while the
bone is dragged (thesis 7.1 uses CHOLMOD for this).  Backends:

* ``"superlu"``: SciPy's SuperLU (always available; the default).
* ``"cholmod"``: CHOLMOD through scikit-sparse (``scikit-sparse < 0.5`` with
  SuiteSparse 5 here), when installed.
* ``"cholespy"``: the cholespy package, when installed.

``"auto"`` takes CHOLMOD, then cholespy, then SuperLU.  All give the same
solution to rounding.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as spla

__all__ = ["BACKENDS", "available_backends", "factorize", "Factor"]

BACKENDS = ("superlu", "cholmod", "cholespy")


def _has_cholmod() -> bool:
    try:
        from sksparse.cholmod import cholesky  # noqa: F401
    except (ImportError, OSError):  # not installed, or a broken SuiteSparse library
        return False
    return True


def _has_cholespy() -> bool:
    try:
        import cholespy  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def available_backends() -> tuple:
    """The backends that can be used on this machine, ``"superlu"`` first."""
    out = ["superlu"]
    if _has_cholmod():
        out.append("cholmod")
    if _has_cholespy():
        out.append("cholespy")
    return tuple(out)


class Factor:
    """A factored sparse SPD matrix.

    Attributes
    ----------
    backend : str
        The backend used.
    n : int
        The matrix size.
    """

    def __init__(self, backend: str, n: int, solve_fn):
        self.backend = backend
        self.n = n
        self._solve = solve_fn

    def solve(self, rhs) -> np.ndarray:
        """Solve ``M x = rhs``.

        Parameters
        ----------
        rhs : (n,) or (n, k) float64

        Returns
        -------
        x : same shape as ``rhs``
        """
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        if b.shape[0] != self.n or b.ndim not in (1, 2):
            raise ValueError(f"rhs must have shape ({self.n},) or ({self.n}, k), got {b.shape}")
        if self.n == 0:
            return np.zeros_like(b)
        return self._solve(b)


def factorize(matrix, backend: str = "auto") -> Factor:
    """Factor a sparse symmetric positive definite matrix.

    Parameters
    ----------
    matrix : (n, n) scipy.sparse matrix
        Symmetric positive definite.
    backend : {"auto", "superlu", "cholmod", "cholespy"}

    Returns
    -------
    Factor

    Raises
    ------
    ValueError
        Unknown backend, or a backend that is not installed.
    """
    if backend not in ("auto",) + BACKENDS:
        raise ValueError(f"backend must be one of {('auto',) + BACKENDS}, got {backend!r}")
    m = sparse.csc_matrix(matrix, dtype=np.float64)
    if m.shape[0] != m.shape[1]:
        raise ValueError(f"matrix must be square, got shape {m.shape}")
    n = m.shape[0]
    if backend == "auto":
        have = available_backends()
        backend = "cholmod" if "cholmod" in have else "cholespy" if "cholespy" in have \
            else "superlu"
    elif backend != "superlu" and backend not in available_backends():
        raise ValueError(f"solver backend {backend!r} is not installed")
    if n == 0:
        return Factor(backend, 0, None)
    if backend == "superlu":
        lu = spla.splu(m, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        return Factor("superlu", n, lu.solve)
    if backend == "cholmod":
        from sksparse.cholmod import cholesky

        f = cholesky(m)
        return Factor("cholmod", n, lambda b: np.asarray(f(b)))
    from cholespy import CholeskySolverD, MatrixType

    m.sort_indices()
    solver = CholeskySolverD(n, m.indptr.astype(np.int32), m.indices.astype(np.int32),
                             m.data.astype(np.float64), MatrixType.CSC)

    def solve(b):
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    return Factor("cholespy", n, solve)
