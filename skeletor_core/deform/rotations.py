"""Rotations of the differential coordinates (thesis 7.1): blending, turning, fitting.

Plain Laplacian coordinates keep their rest direction and shear the surface
under a large rotation, so each vertex's coordinate is turned by its blended
LBS rotation (the normalised weighted sum of its joints' quaternions) before
the solve.  The blending weights are the skin weights, or (``"smooth"``) the
skin weights filled in over the region from its border by the system's own
least squares, so the rotation turns gradually across the whole region
instead of inside the narrow band where the skin weights blend.
:func:`fit_rotations` finds the rotation nearest a matrix, for the
local-global refinement (:mod:`skeletor_core.deform.arap`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..geometry.polylines import cross_rows

#: squarings of the shifted Horn matrix in the rotation fit: 2**5 = 32 power steps
#: from the previous rotation (within 1e-10 of the SVD's in the median on random
#: stretched rotations started 0.3 rad away, 1e-5 at the 95th percentile)
POLAR_SQUARINGS = 5

__all__ = [
    "blended_rotations",
    "DragRotations",
    "smooth_rotation_weights",
    "rotate_vectors",
    "fit_rotations",
]


def blended_rotations(joints, weights, rotations) -> np.ndarray:
    """Each vertex's blended LBS rotation as a unit quaternion.

    The normalised weighted sum of its joints' rotation quaternions, each
    turned into the hemisphere of the vertex's heaviest joint.

    Parameters
    ----------
    joints : (N, K) int64
    weights : (N, K) float64
    rotations : (J, 3, 3) float64
        The rotation part ``A_j`` of each joint transform.

    Returns
    -------
    quaternions : (N, 4) float64
        ``(x, y, z, w)``, unit length.
    """
    q = _quaternions(np.asarray(rotations, dtype=np.float64))
    joints = np.asarray(joints)
    w = np.asarray(weights, dtype=np.float64)
    if len(w) and joints.strides[0] == 0:
        # the same K joints on every row (the smooth weights' broadcast view): the hemisphere
        # test is a K x K table of dot products, and the blend K passes over (4, N), summed
        # in the order of the general case below, instead of gathering (N, K, 4) quaternions
        qk = q[joints[0]]
        heaviest = np.argmax(w, axis=1)
        sign = np.where(np.einsum("kc,lc->kl", qk, qk)[heaviest] < 0, -1.0, 1.0)
        ws = (w * sign).T.copy()
        out = qk[0][:, None] * ws[0]
        for k in range(1, len(qk)):
            out += qk[k][:, None] * ws[k]
        return _normalised(out.T, qk[heaviest])
    qj = q[joints]  # (N, K, 4)
    ref = qj[np.arange(len(w)), np.argmax(w, axis=1)]  # (N, 4)
    sign = np.where(np.einsum("nkc,nc->nk", qj, ref) < 0, -1.0, 1.0)
    return _normalised(np.einsum("nk,nkc->nc", w * sign, qj), ref)


class DragRotations:
    """:func:`blended_rotations` through the frames of a drag.

    During a drag the dynamic joints turn by one rotation ``A`` (7.1), so with
    the K joints every row shares (the smooth weights) the blend is
    ``F + q_A (x) D``: ``F`` sums the fixed joints' quaternions and ``D`` the
    dynamic ones' at the drag's start, each with its weight and hemisphere
    sign; both are made again only when a sign changes (a joint turns past
    180 degrees from another).  A frame is then one quaternion product per
    row instead of a blend over K joints.  Rows with their own joints take
    :func:`blended_rotations` each frame.  The quaternions equal
    :func:`blended_rotations`' to rounding, up to sign (the same rotation).

    Parameters
    ----------
    joints : (N, K) int64
    weights : (N, K) float64
    start : (J, 3, 3) float64
        The joints' rotations when the drag starts.
    dynamic : (D,) int64
        The joints the drag turns.
    """

    def __init__(self, joints, weights, start, dynamic):
        self.joints = np.asarray(joints)
        self.weights = np.asarray(weights, dtype=np.float64)
        self.start = np.asarray(start, dtype=np.float64)
        self.shared = len(self.weights) > 0 and self.joints.strides[0] == 0
        if not self.shared:
            return
        k = self.joints[0]
        self._dyn = np.isin(k, dynamic)
        self._q0 = _quaternions(self.start)[k]
        self._heaviest = np.argmax(self.weights, axis=1)
        self._signs = None

    def __call__(self, rotations: np.ndarray, turn: np.ndarray) -> np.ndarray:
        """(N, 4) unit quaternions under ``rotations`` (J, 3, 3), where the dynamic joints
        have turned by ``turn`` (3, 3) since the start."""
        if not self.shared:
            return blended_rotations(self.joints, self.weights, rotations)
        qa = _quaternions(np.asarray(turn, dtype=np.float64)[None])[0]
        qk = self._q0.copy()
        qk[self._dyn] = _product(qa, self._q0[self._dyn].T).T
        flip = np.einsum("kc,lc->kl", qk, qk) < 0
        if self._signs is None or not np.array_equal(flip, self._signs):
            ws = self.weights * np.where(flip[self._heaviest], -1.0, 1.0)
            # (4, N): each component a contiguous row, for the per-frame arithmetic
            self._fixed = np.ascontiguousarray((ws[:, ~self._dyn] @ self._q0[~self._dyn]).T)
            self._moving = np.ascontiguousarray((ws[:, self._dyn] @ self._q0[self._dyn]).T)
            self._signs = flip
        out = self._fixed + _product(qa, self._moving)
        norm = np.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
        bad = norm <= 1e-12
        out /= np.where(bad, 1.0, norm)
        out = np.ascontiguousarray(out.T)
        if bad.any():
            out[bad] = qk[self._heaviest[bad]]
        return out


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(J, 4) ``(x, y, z, w)`` of rotation matrices, the exact identity for the identity."""
    q = Rotation.from_matrix(rotations).as_quat()
    q[np.all(rotations == np.eye(3), axis=(1, 2))] = (0.0, 0.0, 0.0, 1.0)
    return q


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a (x) b`` of one quaternion ``a`` (4,) with ``b`` (4, N) or
    (4,) ``(x, y, z, w)``: the rotation ``b``, then ``a``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.stack([aw * bx + bw * ax + (ay * bz - az * by),
                     aw * by + bw * ay + (az * bx - ax * bz),
                     aw * bz + bw * az + (ax * by - ay * bx),
                     aw * bw - (ax * bx + ay * by + az * bz)])


def _normalised(out: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Rows of ``out`` at unit length; ``ref``'s where a row has (almost) none."""
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    bad = norm[:, 0] <= 1e-12
    out = np.divide(out, norm, out=np.zeros_like(out), where=norm > 1e-12)
    out[bad] = ref[bad]
    return out


def rotate_vectors(quaternions, vectors) -> np.ndarray:
    """Turn each vector by its unit quaternion ``(x, y, z, w)``.

    Parameters
    ----------
    quaternions : (N, 4) float64
    vectors : (N, 3) float64

    Returns
    -------
    (N, 3) float64
    """
    q = np.asarray(quaternions, dtype=np.float64)
    v = np.asarray(vectors, dtype=np.float64)
    u = q[:, :3]
    t = 2.0 * cross_rows(u, v)
    return v + q[:, 3:4] * t + cross_rows(u, t)


def smooth_rotation_weights(W, idx, solved, L_S, L_SS_T, factor):
    """The skin weights extended over the region by the system's least squares.

    The weights of the solved vertices are the solution of the same least
    squares as the positions with a zero target (a biharmonic-like fill from
    the anchors inward), reusing the factor; clipped at zero and normalised,
    a vertex with nothing left keeps its own weights, and so do the vertices
    that are not solved.

    Parameters
    ----------
    W : (V, J) scipy.sparse.csr_matrix
        Skin weights.
    idx : (S,) int64
        The support.
    solved : (S,) bool
        Which of them are unknowns of the system (its columns).
    L_S : (S + E, V) sparse matrix
        The system's rows (Laplacian rows of the support and virtual edges).
    L_SS_T : (U, S + E) sparse matrix
        The transpose of ``L_S``'s columns ``idx[solved]``.
    factor : Factor
        Of ``L_SS^T L_SS + w^2 C``.

    Returns
    -------
    joints : (S, K) int64
        The joints that hold weight anywhere in the support (a broadcast view).
    weights : (S, K) float64
        Rows sum to 1.
    """
    cols = np.unique(W[idx].indices)
    Wc = W[:, cols]
    W_S = np.asarray(Wc[idx].todense())
    fill = W_S[solved] + factor.solve(-(L_SS_T @ np.asarray((L_S @ Wc).todense())))
    fill = np.clip(fill, 0.0, None)
    total = fill.sum(axis=1, keepdims=True)
    out = W_S.copy()
    out[solved] = np.where(total > 0, fill / np.where(total > 0, total, 1.0), W_S[solved])
    return np.broadcast_to(cols, out.shape), out


def _horn_matrix() -> np.ndarray:
    """(9, 16): Horn's symmetric 4x4 matrix (``(x, y, z, w)`` order) of a 3x3
    matrix ``A`` as ``A.ravel() @ this``, with ``S = A^T`` (rest times current)."""
    # entries of N as signed sums of S_ab; A_ab = S_ba
    terms = {(3, 3): ((0, 0, 1), (1, 1, 1), (2, 2, 1)),
             (3, 0): ((1, 2, 1), (2, 1, -1)), (3, 1): ((2, 0, 1), (0, 2, -1)),
             (3, 2): ((0, 1, 1), (1, 0, -1)),
             (0, 0): ((0, 0, 1), (1, 1, -1), (2, 2, -1)), (0, 1): ((0, 1, 1), (1, 0, 1)),
             (0, 2): ((2, 0, 1), (0, 2, 1)), (1, 1): ((0, 0, -1), (1, 1, 1), (2, 2, -1)),
             (1, 2): ((1, 2, 1), (2, 1, 1)), (2, 2): ((0, 0, -1), (1, 1, -1), (2, 2, 1))}
    P = np.zeros((9, 16))
    for (r, c), entries in terms.items():
        for a, b, sign in entries:
            P[3 * b + a, 4 * r + c] += sign
            if r != c:
                P[3 * b + a, 4 * c + r] += sign
    return P


_HORN = _horn_matrix()


def fit_rotations(A, initial, squarings: int = POLAR_SQUARINGS) -> np.ndarray:
    """The rotation nearest each 3x3 matrix: ``argmax_R tr(R^T A_i)``, ``det R = +1``.

    The rotational part of the polar decomposition with reflections excluded
    (what the SVD ``A = U S V^T`` gives as ``U diag(1, 1, det(U V^T)) V^T``),
    as a quaternion: Horn's (1987) closed form makes it the eigenvector of
    the largest eigenvalue of a symmetric 4x4 matrix ``N(A)``, always a
    proper rotation.  That eigenvector is found by power iteration on the
    shifted matrix ``M = N / c + I`` (``c = sqrt(3) |A|_F`` bounds the
    eigenvalues, so ``M`` is positive semi-definite), started from
    ``initial`` (the blended LBS rotation or the previous fit, so near the
    answer): ``M`` is squared ``squarings`` times and applied once, i.e.
    ``2**squarings`` power steps for a few batched 4x4 products, an order of
    magnitude cheaper than a batched SVD.
    A symmetric ``A`` (a one-ring that has not turned) with the identity as
    start gives the identity (``M`` has exact zeros between the real and the
    vector part).

    Parameters
    ----------
    A : (N, 3, 3) float64
        ``A_i = sum_j w_ij e'_ij e_ij^T``: current edges times rest edges.
    initial : (N, 4) float64
        Unit quaternions ``(x, y, z, w)`` to start from.
    squarings : int

    Returns
    -------
    quaternions : (N, 4) float64
        ``(x, y, z, w)``, unit length (``initial`` where ``A`` is zero).
    """
    A = np.asarray(A, dtype=np.float64)
    q = np.asarray(initial, dtype=np.float64)
    if A.ndim != 3 or A.shape[1:] != (3, 3):
        raise ValueError(f"A must have shape (N, 3, 3), got {A.shape}")
    if q.shape != (len(A), 4):
        raise ValueError(f"initial must have shape ({len(A)}, 4), got {q.shape}")
    M = (A.reshape(len(A), 9) @ _HORN).reshape(len(A), 4, 4)
    c = np.sqrt(3.0 * np.einsum("nij,nij->n", A, A))
    zero = c <= 0
    M /= np.where(zero, 1.0, c)[:, None, None]
    M[:, [0, 1, 2, 3], [0, 1, 2, 3]] += 1.0
    # the eigenvalues of M lie in [0, 2] and the largest is at least 1: its
    # powers neither overflow nor lose the leading direction
    for _ in range(int(squarings)):
        M = np.matmul(M, M)
    out = np.einsum("nij,nj->ni", M, q)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    bad = zero | (norm[:, 0] <= 1e-300)
    out = np.divide(out, norm, out=np.zeros_like(out), where=~bad[:, None])
    out[bad] = q[bad]
    return out

