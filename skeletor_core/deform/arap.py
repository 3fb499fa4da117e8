"""Local-global refinement of the coordinates' rotations (not from the thesis).

In the manner of as-rigid-as-possible modelling (Sorkine & Alexa 2007), on
the factor of the Laplacian correction: the local step fits each support
vertex's rotation to its one-ring edges in the current solution against rest
(:func:`~skeletor_core.deform.rotations.fit_rotations`, started from the
blended rotation); the global step solves again for the ARAP targets
``sum_j w_ij (R_i + R_j) / 2 (v_i - v_j)``.  The neighbour-rotation part of
that target is left out at vertices with strongly negative cotangent weights,
where the ARAP energy is far from convex and the iteration runs away.
``params.deform.rotation_iterations`` sets how many rounds run per frame.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial.transform import Rotation

from .rotations import fit_rotations, rotate_vectors

#: the rotation refinement leaves the neighbour-rotation part of the ARAP target
#: out at vertices whose negative cotangent weights add up to more than this
#: fraction of their positive ones: there the ARAP energy is far from convex and
#: the iteration runs away (remeshed RigNet characters have rows up to 0.5; a
#: jittered tube, whose mildly obtuse triangles need the full target at 135
#: degrees, stays under 0.1)
NEGATIVE_WEIGHT = 0.2

__all__ = ["RotationRefinement"]


class RotationRefinement:
    """What the local-global refinement needs per frame, set up once per factor.

    Every support vertex ``i`` and neighbour ``j`` (inside the support or
    not) give a rest edge ``e_ij = v_i - v_j``.  The local step fits ``R_i``
    to them with the weights ``max(-L_ij, 0)`` (cotangent weights of obtuse
    triangles dropped; uniform weights where none is left).  The global
    step's target for row ``i`` is the ARAP one,
    ``sum_j -L_ij (R_i + R_j) / 2 e_ij``, written as the rotated coordinate
    plus the correction ``sum_j -L_ij (R_j - R_i) / 2 e_ij`` so that equal
    rotations give it exactly; the correction is left out at vertices whose
    negative weights outweigh ``NEGATIVE_WEIGHT`` times their positive ones.

    Parameters
    ----------
    L : (V, V) sparse matrix
        The rest mesh's Laplacian.
    vertices : (V, 3) float64
        Rest positions.
    idx : (S,) int64
        The support of the factor.
    """

    def __init__(self, L, vertices, idx):
        self.n = len(idx)
        rows = L[idx].tocoo()
        off = rows.col != idx[rows.row]
        i, j = rows.row[off], rows.col[off]
        lw = -rows.data[off]
        w = np.maximum(lw, 0.0)
        flat = np.bincount(i, w, minlength=len(idx))[i] <= 0
        w[flat] = 1.0
        negative = np.bincount(i, np.maximum(-lw, 0.0), minlength=len(idx))
        positive = np.bincount(i, np.maximum(lw, 0.0), minlength=len(idx))
        concave = negative > NEGATIVE_WEIGHT * positive
        cw = np.where(concave[i], 0.0, 0.5 * lw)
        keep = cw != 0
        pos = np.full(len(vertices), -1, dtype=np.int64)
        pos[idx] = np.arange(len(idx))
        jp = pos[j]
        # a neighbour outside the support moves rigidly with its LBS transform;
        # its rotation is taken as the vertex's own (no correction from that edge)
        jp = np.where(jp >= 0, jp, i)
        rest = vertices[idx[i]] - vertices[j]
        # sum_j c_ij R_j e_ij as one product: entry (i, 3 j + b) = c_ij e_ij[b] times
        # the stacked rotations' rows (3 j + b, a) = R_j[a, b]
        n = len(idx)
        ik, jk, ck, ek = i[keep], jp[keep], cw[keep], rest[keep]
        cols = (3 * jk[:, None] + np.arange(3)).ravel()
        self._turned = sparse.csr_matrix(((ck[:, None] * ek).ravel(), (np.repeat(ik, 3), cols)),
                                         shape=(n, 3 * n))
        identity = np.tile(np.eye(3), (n, 1))
        # sum_j c_ij e_ij, by the same product (so that it is exact at rest)
        self._own = self._turned @ identity
        # the local step's covariances sum_j w_ij (x_i - x_j)(v_i - v_j)^T, expanded as
        # d_i x_i v_i^T - x_i (W v)_i^T - (W x)_i v_i^T + (W (x v^T))_i over the
        # vertices the one-rings reach, coordinates taken about the support's centroid
        reach, col = np.unique(np.concatenate([idx, j]), return_inverse=True)
        W = sparse.csr_matrix((w, (i, col[len(idx):])), shape=(n, len(reach)))
        own_col = col[:len(idx)]
        centre = vertices[idx].mean(axis=0)
        v = vertices[reach] - centre
        self._cov = {"reach": reach, "W": W, "own": own_col,
                     "degree": np.asarray(W.sum(axis=1)), "v": v, "Wv": W @ v,
                     "vi": v[own_col]}

    def local_rotations(self, x, q) -> np.ndarray:
        """The local step: each support vertex's rotation that best turns its rest
        one-ring edges into those of ``x`` (weighted least squares), from ``q``.

        Parameters
        ----------
        x : (V, 3) float64
            The current solution.
        q : (S, 4) float64
            Quaternions to start from.

        Returns
        -------
        (S, 4) float64
        """
        c = self._cov
        xr = x[c["reach"]]
        xr -= xr[c["own"]].mean(axis=0)
        v = c["v"]
        xv = (xr[:, :, None] * v[:, None, :]).reshape(len(xr), 9)
        mixed = (xr[c["own"]][:, :, None] * c["Wv"][:, None, :]
                 + (c["W"] @ xr)[:, :, None] * c["vi"][:, None, :])
        # (an unmoved one-ring gives an exactly symmetric A: the mixed terms are then
        # a matrix plus its transpose)
        A = (c["degree"] * xv[c["own"]] + c["W"] @ xv).reshape(-1, 3, 3) - mixed
        return fit_rotations(A, q)

    def targets(self, q, rot_index, delta) -> np.ndarray:
        """The global step's targets for the rotations ``q``:
        ``R_i delta_i + sum_j c_ij R_j e_ij - R_i sum_j c_ij e_ij``.

        Parameters
        ----------
        q : (S, 4) float64
        rot_index : (S + E,) int64
            The support vertex whose rotation turns each row of ``delta``.
        delta : (S + E, 3) float64
            The rest differential coordinates (Laplacian rows, then virtual edges).

        Returns
        -------
        (S + E, 3) float64
        """
        n = self.n
        R = Rotation.from_quat(q).as_matrix()
        R[np.all(q == (0.0, 0.0, 0.0, 1.0), axis=1)] = np.eye(3)
        out = rotate_vectors(q[rot_index], delta)
        out[:n] += self._turned @ np.swapaxes(R, 1, 2).reshape(3 * n, 3)
        out[:n] -= rotate_vectors(q, self._own)
        return out
