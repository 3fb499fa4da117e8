"""Laplacian correction of linear blend skinning (thesis 2.6.2, Eq. 2.6.5-2.6.7, and 7.1).

LBS is fast and rigid away from the joints but folds the skin where the
weights blend transforms that have turned apart (Figure 7-4).  The thesis
keeps the LBS result as positional constraints and lets a region of interest
(ROI) around the affected joints be rebuilt from its differential coordinates
by least squares (Eq. 2.6.7)::

    | L        |       | delta    |
    | w I_m  0 |  x  = | w C_1:m  |

Here:

* **ROI**: the vertices where LBS blends transforms that differ (no single
  rigidly moving set of joints holds more than ``1 - blend_tolerance`` of
  their weight, or they sit on a seam between hard weights), grown
  geodesically by
  ``params.deform.roi_extent`` local limb radii (the median distance of those
  vertices to their nearest joint), then by ``params.deform.roi_rings`` edge
  rings.  They are free.  The geodesic growth is what makes the correction
  work at large bends: the rigid LBS pieces left outside the ROI must not
  overlap, and at a bend of angle a they overlap out to about
  ``r tan(a / 2)`` from the joint (2.4 radii at 135 degrees).  The growth
  stops at half the shortest bone blended there, and where the ROI still
  swallows the whole end of a limb (low-poly meshes) the half of that piece
  farthest from the blend is held at LBS, so every moving piece is held.
* **Anchors**: the one-ring of vertices around the ROI.  They carry the
  positional constraints ``w (x - C)`` with ``C`` their LBS positions; every
  other vertex keeps its LBS position exactly (there the rotated differential
  coordinates are met exactly by LBS, which is rigid there).
* **Laplacian**: uniform (Eq. 2.6.3/2.6.5, ``I - D^-1 A``) or cotangent,
  built on the rest mesh.
* **Rotated coordinates**: plain Laplacian coordinates keep their rest
  direction and shear the surface under a large rotation; each vertex's
  coordinate is turned by its blended LBS rotation (the normalised weighted
  sum of its joints' rotation quaternions) before solving.  With
  ``rotation_weights="smooth"`` (default) the blending weights are the skin
  weights filled in over the ROI from its border by the same least squares
  (a biharmonic-like fill that reuses the factor), so the rotation turns
  gradually across the whole ROI instead of inside the narrow band where the
  skin weights blend; ``"skin"`` uses each vertex's own skin weights.
* **Separate parts**: where a solved vertex lies within two median edge
  lengths of another connected component (eyes, clothes, a limb modelled
  apart), a virtual edge to the nearest vertex there joins the system with
  its rotated rest vector as target, so touching parts bend together instead
  of cutting through each other.
* **Factor once, solve per frame**: the normal matrix ``L^T L + w^2 S^T S``
  depends on the ROI only, so it is factored when a bone is selected and each
  frame solves three right-hand sides (x, y, z).  The unknown is the
  correction to LBS, so the rest pose (and any rigid motion) returns LBS
  itself, bit for bit at rest.
* **Rotation refinement** (``params.deform.rotation_iterations``, not from
  the thesis): local-global iterations in the manner of as-rigid-as-possible
  modelling (Sorkine & Alexa 2007) on the same factor.  The local step fits
  each support vertex's rotation to its one-ring edges in the current
  solution against rest (weighted least squares; the nearest rotation found
  from Horn's quaternion matrix by power iteration, started from the blended
  rotation, which needs no SVD and has no reflections); the global step
  solves again for the ARAP targets ``sum_j w_ij (R_i + R_j) / 2 (v_i - v_j)``
  (the rotated coordinate plus the part where neighbouring rotations differ,
  that part left out at vertices with strongly negative cotangent weights:
  there the ARAP energy is far from convex and the iteration runs away on
  remeshed characters).  It keeps the bend's edges and volume closer to rest;
  each iteration costs one more solve and a rotation fit (about 9 ms at 20k
  vertices), and on low-poly characters whose ROI holds a whole limb end
  more iterations let that piece swing away from LBS, so one is the most
  useful.
* **Volume** (``params.deform.preserve_volume``, off by default): the thesis notes (2.6.3)
  that Laplacian deformation does not keep volume; rebuilding a bend from
  its differential coordinates with the rigid limbs fixed rounds the corner
  and shortens the limb's axis (13 % of a tube's volume at 90 degrees).
  After the solve the ROI of each closed component moves away from the
  skeleton, most at the blending vertices, least where the bend squeezed
  the surface and not at all at the anchors, by the amount that gives the
  component its rest volume back (two Newton steps, a few vector operations
  per frame; no vertex moves more than half its distance to the skeleton).
  Open components are left as solved.  It keeps a tube's volume, but on the
  RigNet characters the swelling runs into neighbouring parts (fingers, the
  body) and adds self-intersections, so it is an option.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial.transform import Rotation

from ..checks import check_mesh, check_pose, check_skeleton, check_weights
from ..params import Params
from ..types import Mesh, Pose, Skeleton, SkinWeights
from .lbs import apply_blended, blend_transforms, weight_matrix
from .pose import BoneSelection, joint_transforms, select_bone, transform_classes
from .solvers import factorize

#: ring-averaging passes over the squeeze ratio of the volume restoration
SQUEEZE_SMOOTHING = 10
#: the volume offset is scaled by (smoothed area ratio, at most 1) to this power,
#: so that the squeezed inside of a bend, where there is no room, grows least
SQUEEZE_POWER = 4
#: no vertex moves farther than this fraction of its distance to the skeleton
VOLUME_CAP = 0.5
#: weight of the virtual edges that keep touching components together (against 1
#: for the Laplacian rows): 3 gave the fewest self-intersections on the RigNet models
GLUE = 3.0
#: squarings of the shifted Horn matrix in the rotation fit: 2**5 = 32 power steps
#: from the previous rotation (within 1e-10 of the SVD's in the median on random
#: stretched rotations started 0.3 rad away, 1e-5 at the 95th percentile)
POLAR_SQUARINGS = 5
#: the rotation refinement leaves the neighbour-rotation part of the ARAP target
#: out at vertices whose negative cotangent weights add up to more than this
#: fraction of their positive ones: there the ARAP energy is far from convex and
#: the iteration runs away (remeshed RigNet characters have rows up to 0.5; a
#: jittered tube, whose mildly obtuse triangles need the full target at 135
#: degrees, stays under 0.1)
NEGATIVE_WEIGHT = 0.2

__all__ = [
    "vertex_adjacency",
    "uniform_laplacian",
    "cotangent_laplacian",
    "laplacian_matrix",
    "grow_rings",
    "mixed_vertices",
    "blended_rotations",
    "rotate_vectors",
    "fit_rotations",
    "LaplacianDeformer",
    "deform_mesh",
]


# --------------------------------------------------------------------------- operators


def vertex_adjacency(n_vertices: int, faces) -> sparse.csr_matrix:
    """Vertex-vertex adjacency of a triangle mesh (Eq. 2.6.5's ``A``).

    Parameters
    ----------
    n_vertices : int
    faces : (F, 3) int64

    Returns
    -------
    A : (V, V) scipy.sparse.csr_matrix of float64
        1 where an edge joins two vertices, symmetric, zero diagonal.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    i = f[:, [0, 1, 2, 1, 2, 0]].ravel()
    j = f[:, [1, 2, 0, 0, 1, 2]].ravel()
    a = sparse.csr_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))
    a.data[:] = 1.0  # duplicates summed: back to 1
    a.setdiag(0.0)
    a.eliminate_zeros()
    return a


def uniform_laplacian(n_vertices: int, faces) -> sparse.csr_matrix:
    """The uniform Laplacian ``I - D^-1 A`` (Eq. 2.6.3 and 2.6.5).

    ``(L x)_i = x_i - mean of its neighbours``: the thesis' delta coordinate.
    Isolated vertices get a zero row.

    Returns
    -------
    L : (V, V) scipy.sparse.csr_matrix
    """
    a = vertex_adjacency(n_vertices, faces)
    deg = np.asarray(a.sum(axis=1)).ravel()
    inv = np.divide(1.0, deg, out=np.zeros_like(deg), where=deg > 0)
    eye = sparse.diags((deg > 0).astype(np.float64))
    return (eye - sparse.diags(inv) @ a).tocsr()


def cotangent_laplacian(vertices, faces) -> sparse.csr_matrix:
    """The cotangent Laplacian: ``L_ij = -(cot a_ij + cot b_ij) / 2``, rows summing to 0.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64

    Returns
    -------
    L : (V, V) scipy.sparse.csr_matrix
        Symmetric; ``(L x)_i`` approximates ``area_i * H_i n_i`` (twice the
        area-weighted mean curvature normal).  Degenerate triangles add no
        weight.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]  # edge i-j opposite o
        e1 = v[i] - v[o]
        e2 = v[j] - v[o]
        cross = np.linalg.norm(np.cross(e1, e2), axis=1)
        dot = np.einsum("ij,ij->i", e1, e2)
        cot = np.divide(dot, cross, out=np.zeros_like(dot), where=cross > 1e-300)
        w = 0.5 * cot
        rows += [i, j]
        cols += [j, i]
        vals += [-w, -w]
    rows = np.concatenate(rows)
    cols = np.concatenate(cols)
    vals = np.concatenate(vals)
    off = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n))
    diag = -np.asarray(off.sum(axis=1)).ravel()
    return (off + sparse.diags(diag)).tocsr()


def laplacian_matrix(mesh: Mesh, kind: str = "cotangent") -> sparse.csr_matrix:
    """The rest mesh's Laplacian of the given kind (``"uniform"`` or ``"cotangent"``)."""
    if kind == "uniform":
        return uniform_laplacian(mesh.n_vertices, mesh.faces)
    if kind == "cotangent":
        return cotangent_laplacian(mesh.vertices, mesh.faces)
    raise ValueError(f"laplacian must be 'uniform' or 'cotangent', got {kind!r}")


# --------------------------------------------------------------------------- region of interest


def grow_rings(adjacency: sparse.spmatrix, mask, rings: int) -> np.ndarray:
    """``mask`` grown by ``rings`` edge rings.

    Parameters
    ----------
    adjacency : (V, V) sparse matrix
    mask : (V,) bool
    rings : int

    Returns
    -------
    (V,) bool
    """
    out = np.asarray(mask, dtype=bool).copy()
    for _ in range(int(rings)):
        grown = out | (adjacency @ out.astype(np.float64) > 0)
        if np.array_equal(grown, out):
            break
        out = grown
    return out


def mixed_vertices(W: sparse.spmatrix, adjacency: sparse.spmatrix, labels,
                   tolerance: float = 0.0) -> np.ndarray:
    """Vertices where LBS blends transforms that differ: the seeds of the ROI.

    A vertex is mixed when no single transform class holds more than
    ``1 - tolerance`` of its weight, or when an edge joins it to a vertex
    whose heaviest class is another one (a seam between hard weights).

    Parameters
    ----------
    W : (V, J) sparse matrix
        Skin weights (:func:`~skeletor_core.deform.lbs.weight_matrix`).
    adjacency : (V, V) sparse matrix
    labels : (J,) int
        Transform class of each joint (equal labels: equal transforms), with
        values in ``0..J-1`` (:func:`~skeletor_core.deform.pose.transform_classes`).
    tolerance : float
        Weight outside the heaviest class that still counts as rigid.

    Returns
    -------
    (V,) bool
    """
    W = sparse.csr_matrix(W)
    if W.nnz == 0:
        return np.zeros(W.shape[0], dtype=bool)
    dominant, heaviest = _dominant_class(W, labels)
    mixed = heaviest < 1.0 - tolerance - 1e-12
    a = sparse.triu(adjacency, k=1).tocoo()
    seam = dominant[a.row] != dominant[a.col]
    mixed[a.row[seam]] = True
    mixed[a.col[seam]] = True
    return mixed


def _dominant_class(W: sparse.csr_matrix, labels):
    """Per vertex: the transform class holding most of its weight, and that weight."""
    labels = np.asarray(labels, dtype=np.int64)
    C = sparse.csr_matrix((W.data.copy(), labels[W.indices], W.indptr.copy()), shape=W.shape)
    C.sum_duplicates()
    heaviest = np.asarray(C.max(axis=1).todense()).ravel()
    dominant = _row_argmax(C)
    return dominant, heaviest


def _row_argmax(C: sparse.csr_matrix) -> np.ndarray:
    """``C.argmax(axis=1)`` of a canonical CSR matrix, vectorised (SciPy loops over rows).

    The column of each row's largest entry, the first in storage order among
    equal ones, 0 for an empty row; rows whose stored maximum is not positive
    and that have implicit zeros (never skin weights) are left to SciPy, so
    the result is SciPy's exactly.

    Parameters
    ----------
    C : (R, N) scipy.sparse.csr_matrix
        With no duplicate entries (``sum_duplicates`` done).

    Returns
    -------
    (R,) int64
    """
    n_rows, n_cols = C.shape
    counts = np.diff(C.indptr)
    out = np.zeros(n_rows, dtype=np.int64)
    filled = np.flatnonzero(counts > 0)
    if len(filled) == 0:
        return out
    row_max = np.full(n_rows, -np.inf)
    row_max[filled] = np.maximum.reduceat(C.data, C.indptr[filled])
    row_of = np.repeat(np.arange(n_rows), counts)
    at_max = np.flatnonzero(C.data == row_max[row_of])
    rows, first = np.unique(row_of[at_max], return_index=True)
    out[rows] = C.indices[at_max[first]]
    odd = np.flatnonzero((counts > 0) & ~(row_max > 0) & (counts < n_cols))
    if len(odd):
        out[odd] = np.asarray(C[odd].argmax(axis=1)).ravel()
    return out


def _canonical(keys: np.ndarray) -> np.ndarray:
    """For (J, k) keys: the smallest index with the same key, per row."""
    keys = np.asarray(keys).reshape(len(keys), -1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first[np.asarray(inverse).ravel()].astype(np.int64)


def _refine(a, b) -> np.ndarray:
    """The common refinement of two joint partitions (canonical labels)."""
    return _canonical(np.stack([np.asarray(a), np.asarray(b)], axis=1))


def _is_coarser_or_equal(new, old) -> bool:
    """True when every class of ``old`` (canonical labels) lies inside one class of ``new``."""
    new = np.asarray(new)
    return bool(np.all(new[np.asarray(old)] == new))


# --------------------------------------------------------------------------- rotations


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
    q = Rotation.from_matrix(np.asarray(rotations, dtype=np.float64)).as_quat()
    # exact identity for exact identity rotations
    ident = np.all(np.asarray(rotations) == np.eye(3), axis=(1, 2))
    q[ident] = (0.0, 0.0, 0.0, 1.0)
    qj = q[np.asarray(joints)]  # (N, K, 4)
    w = np.asarray(weights, dtype=np.float64)
    ref = qj[np.arange(len(w)), np.argmax(w, axis=1)]  # (N, 4)
    sign = np.where(np.einsum("nkc,nc->nk", qj, ref) < 0, -1.0, 1.0)
    out = np.einsum("nk,nkc->nc", w * sign, qj)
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
    t = 2.0 * np.cross(u, v)
    return v + q[:, 3:4] * t + np.cross(u, t)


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
    ``2**squarings`` power steps for a few batched 4x4 products.  NumPy's
    batched SVD takes about 2-3 ms per thousand matrices, ten times more.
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


def _cross3(a, b):
    """Row-wise cross product of (N, 3) arrays (faster than ``np.cross`` for small rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _det3(a, b, c):
    """Row-wise ``a . (b x c)`` of (N, 3) arrays: six times a tetrahedron's signed volume."""
    return (a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1])
            + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2])
            + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]))


def _away_from_skeleton(points, skeleton: Skeleton, fallback) -> np.ndarray:
    """Unit directions from the nearest point of the skeleton's segments to each point.

    Parameters
    ----------
    points : (N, 3) float64
    skeleton : Skeleton
    fallback : (N, 3) float64
        Used (normalised) where a point lies on the skeleton.

    Returns
    -------
    (N, 3) float64
    """
    pos = skeleton.positions
    child = np.flatnonzero(skeleton.parents >= 0)
    if len(child):
        a = pos[skeleton.parents[child]]
        b = pos[child]
    else:
        a = b = pos[:1]
    best = np.full(len(points), np.inf)
    out = np.zeros_like(points)
    chunk = max(1, 2_000_000 // max(len(a), 1))
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        t = np.einsum("pij,ij->pi", p[:, None, :] - a[None], ab)
        t = np.clip(np.divide(t, ab2, out=np.zeros_like(t), where=ab2 > 0), 0.0, 1.0)
        near = a[None] + t[:, :, None] * ab[None]
        d = np.linalg.norm(p[:, None, :] - near, axis=2)
        k = np.argmin(d, axis=1)
        r = np.arange(len(p))
        out[s:s + chunk] = p - near[r, k]
        best[s:s + chunk] = d[r, k]
    length = np.linalg.norm(out, axis=1, keepdims=True)
    fb = np.asarray(fallback, dtype=np.float64)
    fbl = np.linalg.norm(fb, axis=1, keepdims=True)
    fb = np.divide(fb, fbl, out=np.zeros_like(fb), where=fbl > 0)
    direction = np.where(length > 1e-12 * max(1.0, float(best.max(initial=0.0))),
                         out / np.where(length > 0, length, 1.0), fb)
    return direction, best


# --------------------------------------------------------------------------- the deformer


class LaplacianDeformer:
    """LBS with the Laplacian correction: factor once per selected bone, solve per frame.

    Parameters
    ----------
    mesh : Mesh
        The rest mesh.
    skeleton : Skeleton
    weights : SkinWeights
        One row per mesh vertex.
    params : Params, optional
        ``params.deform`` gives the Laplacian kind, the constraint weight
        ``w``, the ROI rings, whether coordinates are rotated and the solver.
    solver : str, optional
        Overrides ``params.deform.solver``.

    Attributes
    ----------
    n_factorizations : int
        How many times a system was factored (a drag of the selected bone
        through any number of angles factors once, at :meth:`select`).
    selection : BoneSelection or None
        The selected bone.
    roi : (R,) int64
        The free vertices of the current factor.
    anchors : (A,) int64
        The constrained vertices of the current factor.
    backend : str or None
        The solver backend of the current factor.

    Examples
    --------
    >>> deformer = LaplacianDeformer(mesh, skeleton, weights)      # doctest: +SKIP
    >>> deformer.select(tip)                                       # doctest: +SKIP
    >>> for target in mouse_targets:                               # doctest: +SKIP
    ...     pose = drag(skeleton, pose0, tip, target)
    ...     vertices = deformer.deform(pose)                       # solve only
    """

    def __init__(self, mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                 params: Params | None = None, solver: str | None = None):
        check_mesh(mesh)
        check_skeleton(skeleton)
        check_weights(weights, mesh.n_vertices, skeleton.n_joints)
        params = params or Params()
        p = params.deform
        if p.laplacian not in ("uniform", "cotangent"):
            raise ValueError(f"params.deform.laplacian must be 'uniform' or 'cotangent', "
                             f"got {p.laplacian!r}")
        if not p.constraint_weight > 0:
            raise ValueError(f"params.deform.constraint_weight must be > 0, "
                             f"got {p.constraint_weight}")
        if p.roi_rings < 0:
            raise ValueError(f"params.deform.roi_rings must be >= 0, got {p.roi_rings}")
        self.mesh = mesh
        self.skeleton = skeleton
        self.weights = weights
        self.kind = p.laplacian
        self.omega = float(p.constraint_weight)
        self.rings = int(p.roi_rings)
        self.rotate = bool(p.rotate_coordinates)
        self.rotation_weights = p.rotation_weights
        if self.rotation_weights not in ("smooth", "skin"):
            raise ValueError(f"params.deform.rotation_weights must be 'smooth' or 'skin', "
                             f"got {self.rotation_weights!r}")
        if p.roi_extent < 0:
            raise ValueError(f"params.deform.roi_extent must be >= 0, got {p.roi_extent}")
        self.extent = float(p.roi_extent)
        self.keep_volume = bool(p.preserve_volume)
        if p.rotation_iterations < 0:
            raise ValueError(f"params.deform.rotation_iterations must be >= 0, "
                             f"got {p.rotation_iterations}")
        self.rotation_iterations = int(p.rotation_iterations)
        self.solver = solver or p.solver
        self._scale = mesh.scale if mesh.scale > 0 else 1.0
        self._W = weight_matrix(weights, skeleton.n_joints)
        self._adj = vertex_adjacency(mesh.n_vertices, mesh.faces)
        self._L = laplacian_matrix(mesh, self.kind)
        self.blend_tolerance = float(p.blend_tolerance)
        e = mesh.edges
        length = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
        length = np.maximum(length, 1e-12 * self._scale)
        self._edge_graph = sparse.csr_matrix(
            (np.concatenate([length, length]), (np.concatenate([e[:, 0], e[:, 1]]),
                                                 np.concatenate([e[:, 1], e[:, 0]]))),
            shape=(mesh.n_vertices, mesh.n_vertices))
        self.n_factorizations = 0
        self.selection: BoneSelection | None = None
        self.backend = None
        self._labels = None
        self._tree = None
        self._set_empty()

    # -- factoring -------------------------------------------------------------
    def _set_empty(self):
        self.roi = np.zeros(0, dtype=np.int64)
        self.anchors = np.zeros(0, dtype=np.int64)
        self._idx = np.zeros(0, dtype=np.int64)
        self._factor = None
        self._volume = None
        self._rigidity = None

    def _classes(self, transforms) -> np.ndarray:
        return transform_classes(transforms, self._scale)

    def _factorize(self, labels) -> None:
        labels = _canonical(np.asarray(labels)[:, None])
        self._labels = labels
        mixed = self.mixed(labels)
        if not mixed.any():
            self._set_empty()
            return
        roi = grow_rings(self._adj, self._grow_geodesic(mixed), self.rings)
        support = grow_rings(self._adj, roi, 1)
        constrained = support & ~roi
        idx = np.flatnonzero(support)
        # a connected piece of the support with no anchor (the ROI swallowed a
        # whole component) would float: constrain its vertices that do not
        # blend, or all of them when every one does
        sub = self._adj[idx][:, idx]
        n_comp, comp = connected_components(sub, directed=False)
        has_anchor = np.zeros(n_comp, dtype=bool)
        has_anchor[comp[constrained[idx]]] = True
        for c in np.flatnonzero(~has_anchor):
            members = idx[comp == c]
            calm = members[~mixed[members]]
            constrained[calm if len(calm) else members] = True
        # every rigid piece the ROI reaches must be held somewhere, or the solve
        # would ignore its motion: where the ROI swallowed the whole end of a limb
        # (a hand, a low-poly forearm), hold the half of it farthest from the blend
        self._hold_swallowed_pieces(labels, mixed, roi, constrained, idx, comp)
        L_S = self._L[idx]
        self._rot_index = np.arange(len(idx))
        glue = self._glue_rows(idx)
        if glue is not None:
            rows, owner = glue
            L_S = sparse.vstack([L_S, rows]).tocsr()
            self._rot_index = np.concatenate([self._rot_index, owner])
        L_SS = L_S[:, idx]
        cmask = constrained[idx].astype(np.float64)
        M = (L_SS.T @ L_SS + sparse.diags(self.omega ** 2 * cmask)).tocsc()
        self._factor = factorize(M, self.solver)
        self.n_factorizations += 1
        self.backend = self._factor.backend
        self._idx = idx
        self.roi = np.flatnonzero(roi & ~constrained)
        self.anchors = np.flatnonzero(constrained)
        self._L_S = L_S.tocsr()
        self._L_SS_T = L_SS.T.tocsr()
        self._delta = self._L_S @ self.mesh.vertices  # rest differential coordinates
        self._wj = self.weights.joints[idx]
        self._ww = self.weights.weights[idx]
        if self.rotation_weights == "smooth":
            # the skin weights extended over the ROI by the same least squares with
            # a zero target (a biharmonic-like fill), reusing the factor
            W_full = self._W
            cols = np.unique(W_full[idx].indices)
            Wc = W_full[:, cols]
            W_S = np.asarray(Wc[idx].todense())
            fill = W_S + self._factor.solve(-(self._L_SS_T @ np.asarray(
                (self._L_S @ Wc).todense())))
            fill = np.clip(fill, 0.0, None)
            total = fill.sum(axis=1, keepdims=True)
            fill = np.where(total > 0, fill / np.where(total > 0, total, 1.0), W_S)
            self._wj = np.broadcast_to(cols, fill.shape)
            self._ww = fill
        self._volume = self._volume_setup(idx, mixed, constrained) if self.keep_volume else None
        self._rigidity = self._rigidity_setup(idx) if self.rotation_iterations else None

    def _rigidity_setup(self, idx):
        """What the local-global refinement of the rotations needs per frame.

        Every support vertex ``i`` and neighbour ``j`` (inside the support or
        not) give a rest edge ``e_ij = v_i - v_j``.  The local step fits
        ``R_i`` to them with the weights ``max(-L_ij, 0)`` (cotangent weights
        of obtuse triangles dropped; uniform weights where none is left).
        The global step's target for row ``i`` is the ARAP one,
        ``sum_j -L_ij (R_i + R_j) / 2 e_ij``, written as the rotated
        coordinate plus the correction ``sum_j -L_ij (R_j - R_i) / 2 e_ij`` so
        that equal rotations give it exactly; the correction is left out at
        vertices whose negative weights outweigh ``NEGATIVE_WEIGHT`` times
        their positive ones, where the ARAP energy is far from convex and the
        iteration runs away on poorly shaped (remeshed) characters.
        """
        rows = self._L[idx].tocoo()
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
        pos = np.full(self.mesh.n_vertices, -1, dtype=np.int64)
        pos[idx] = np.arange(len(idx))
        jp = pos[j]
        # a neighbour outside the support moves rigidly with its LBS transform;
        # its rotation is taken as the vertex's own (no correction from that edge)
        jp = np.where(jp >= 0, jp, i)
        rest = self.mesh.vertices[idx[i]] - self.mesh.vertices[j]
        # sum_j c_ij R_j e_ij as one product: entry (i, 3 j + b) = c_ij e_ij[b] times
        # the stacked rotations' rows (3 j + b, a) = R_j[a, b]
        n = len(idx)
        ik, jk, ck, ek = i[keep], jp[keep], cw[keep], rest[keep]
        cols = (3 * jk[:, None] + np.arange(3)).ravel()
        turned = sparse.csr_matrix(((ck[:, None] * ek).ravel(), (np.repeat(ik, 3), cols)),
                                   shape=(n, 3 * n))
        identity = np.tile(np.eye(3), (n, 1))
        # the local step's covariances sum_j w_ij (x_i - x_j)(v_i - v_j)^T, expanded as
        # d_i x_i v_i^T - x_i (W v)_i^T - (W x)_i v_i^T + (W (x v^T))_i over the
        # vertices the one-rings reach, coordinates taken about the support's centroid
        reach, col = np.unique(np.concatenate([idx, j]), return_inverse=True)
        W = sparse.csr_matrix((w, (i, col[len(idx):])), shape=(n, len(reach)))
        own_col = col[:len(idx)]
        centre = self.mesh.vertices[idx].mean(axis=0)
        v = self.mesh.vertices[reach] - centre
        cov = {"reach": reach, "W": W, "own": own_col, "degree": np.asarray(W.sum(axis=1)),
               "v": v, "Wv": W @ v, "vi": v[own_col]}
        return {"cov": cov, "turned": turned,
                # sum_j c_ij e_ij, by the same product (so that it is exact at rest)
                "own": turned @ identity}

    def _local_rotations(self, x, q):
        """The local step: each support vertex's rotation that best turns its rest
        one-ring edges into those of ``x`` (weighted least squares), from ``q``.

        Returns (len(idx), 4) quaternions."""
        c = self._rigidity["cov"]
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

    def _arap_targets(self, q):
        """The global step's targets for the rotations ``q`` ((len(idx), 4)):
        ``R_i delta_i + sum_j c_ij R_j e_ij - R_i sum_j c_ij e_ij`` (see
        :meth:`_rigidity_setup`)."""
        r = self._rigidity
        n = len(self._idx)
        R = Rotation.from_quat(q).as_matrix()
        R[np.all(q == (0.0, 0.0, 0.0, 1.0), axis=1)] = np.eye(3)
        delta = rotate_vectors(q[self._rot_index], self._delta)
        delta[:n] += r["turned"] @ np.swapaxes(R, 1, 2).reshape(3 * n, 3)
        delta[:n] -= rotate_vectors(q, r["own"])
        return delta

    def _glue_rows(self, idx):
        """Rows that keep separate parts touching each other together (eyes, clothes).

        Game characters are often several connected components that touch or
        pass into each other.  Solved one by one, each would bend its own way
        and cut through its neighbour, so every solved vertex ``v`` within two
        median edge lengths of another component gets a "virtual edge" to the
        nearest vertex ``u`` there, with the target ``R_v (v - u)`` like any
        other differential coordinate (``R_v`` its blended rotation).

        Returns
        -------
        (sparse (E, V) rows, (E,) positions in ``idx`` whose rotation turns them) or None
        """
        mesh = self.mesh
        if mesh.n_components < 2:
            return None
        vcomp = np.full(mesh.n_vertices, -1, dtype=np.int64)
        vcomp[mesh.faces.ravel()] = np.repeat(mesh.face_components, 3)
        if len(np.unique(vcomp[vcomp >= 0])) < 2:
            return None
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(mesh.vertices)
            e = mesh.edges
            self._glue_distance = 2.0 * float(np.median(np.linalg.norm(
                mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)))
        k = min(16, mesh.n_vertices)
        dist, nn = self._tree.query(mesh.vertices[idx], k=k,
                                    distance_upper_bound=self._glue_distance)
        dist = dist.reshape(len(idx), k)
        nn = nn.reshape(len(idx), k)
        ok = np.isfinite(dist) & (nn < mesh.n_vertices)
        other = ok & (vcomp[np.minimum(nn, mesh.n_vertices - 1)] != vcomp[idx][:, None])
        has = other.any(axis=1)
        if not has.any():
            return None
        first = np.argmax(other, axis=1)[has]
        v = idx[has]
        u = nn[has][np.arange(has.sum()), first]
        n = len(v)
        rows = sparse.csr_matrix(
            (GLUE * np.concatenate([np.ones(n), -np.ones(n)]),
             (np.concatenate([np.arange(n), np.arange(n)]), np.concatenate([v, u]))),
            shape=(n, mesh.n_vertices))
        return rows, np.flatnonzero(has)

    # -- volume ----------------------------------------------------------------
    def _volume_setup(self, idx, mixed, constrained):
        """What the per-frame volume restoration needs, or None when nothing is closed.

        The closed components the ROI touches keep their rest volume: after the
        solve the ROI vertices move straight away from the skeleton (the rest
        direction, turned by the vertex's blended rotation) by ``h * phi``, with
        ``phi`` 1 on the blending vertices, 0 on the anchors and smooth in
        between (lowered per frame where the bend squeezes the surface), and
        ``h`` per component chosen so the signed volume is the rest one (two
        Newton steps).
        """
        mesh = self.mesh
        fcomp = mesh.face_components
        n_comp = mesh.n_components
        closed = np.ones(n_comp, dtype=bool)
        open_faces = np.flatnonzero((mesh.face_neighbors < 0).any(axis=1))
        closed[fcomp[open_faces]] = False
        vcomp = np.full(mesh.n_vertices, -1, dtype=np.int64)
        vcomp[mesh.faces.ravel()] = np.repeat(fcomp, 3)
        comps = np.unique(vcomp[idx])
        comps = comps[(comps >= 0) & closed[comps]] if len(comps) else comps
        if len(comps) == 0:
            return None
        local = np.full(n_comp, -1, dtype=np.int64)
        local[comps] = np.arange(len(comps))
        faces_aff = np.flatnonzero(local[fcomp] >= 0)
        in_s = np.zeros(mesh.n_vertices, dtype=bool)
        in_s[idx] = True
        faces_s = faces_aff[in_s[mesh.faces[faces_aff]].any(axis=1)]
        pos = np.full(mesh.n_vertices, -1, dtype=np.int64)
        pos[idx] = np.arange(len(idx))
        fv = pos[mesh.faces[faces_s]]  # (Fs, 3) positions in idx, -1 outside
        rows = fv.ravel()
        cols = np.repeat(np.arange(len(faces_s)), 3)
        ok = rows >= 0
        incidence = sparse.csr_matrix((np.ones(ok.sum()), (rows[ok], cols[ok])),
                                      shape=(len(idx), len(faces_s)))
        # profile: 1 on blending vertices, 0 on anchors, smooth by geodesic distance
        sub = self._edge_graph[idx][:, idx]
        free_s = ~constrained[idx]
        anchors_s = np.flatnonzero(constrained[idx])
        mixed_s = np.flatnonzero(mixed[idx] & free_s)
        phi = np.zeros(len(idx))
        if len(anchors_s) and len(mixed_s):
            da = dijkstra(sub, indices=anchors_s, min_only=True)
            dm = dijkstra(sub, indices=mixed_s, min_only=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.where(np.isfinite(da) & np.isfinite(dm), da / (da + dm), 0.0)
            t = np.clip(np.nan_to_num(t), 0.0, 1.0)
            phi = t * t * (3.0 - 2.0 * t)
        phi[~free_s] = 0.0
        vol_comp = local[vcomp[idx]]
        phi[vol_comp < 0] = 0.0
        if not phi.any():
            return None
        # faces off the support move rigidly with one transform class each: their
        # volume under (R, t) is det(a,b,c) + t . R (a x b + b x c + c x a), summed
        # per (component, class) once here
        faces_out = faces_aff[~in_s[mesh.faces[faces_aff]].any(axis=1)]
        fo = mesh.faces[faces_out]
        heaviest = self.weights.joints[fo[:, 0], np.argmax(self.weights.weights[fo[:, 0]], axis=1)]
        rep = self._labels[heaviest]
        key = local[fcomp[faces_out]] * self.skeleton.n_joints + rep
        groups, inverse = np.unique(key, return_inverse=True)
        tri = mesh.vertices[fo]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        setup = {
            "faces_s": faces_s, "faces_s_comp": local[fcomp[faces_s]],
            "incidence": incidence, "phi": phi, "vcomp": np.maximum(vol_comp, 0),
            "n": len(comps),
            "group_comp": groups // self.skeleton.n_joints,
            "group_joint": groups % self.skeleton.n_joints,
            "group_det": np.bincount(inverse, _det3(a, b, c), minlength=len(groups)),
            "group_n": np.stack([np.bincount(inverse, w, minlength=len(groups)) for w in
                                 (_cross3(a, b) + _cross3(b, c) + _cross3(c, a)).T], axis=1),
        }
        rest_T = np.zeros((self.skeleton.n_joints, 3, 4))
        rest_T[:, :, :3] = np.eye(3)
        tri = mesh.vertices[mesh.faces[faces_s]]
        setup["target"] = self._rigid_volumes(rest_T, setup) + np.bincount(
            setup["faces_s_comp"], _det3(tri[:, 0], tri[:, 1], tri[:, 2]), minlength=len(comps))
        acc = incidence @ _cross3(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        g = np.linalg.norm(acc, axis=1)
        setup["g_rest"] = g
        ring = self._adj[idx][:, idx] + sparse.identity(len(idx), format="csr")
        setup["smooth"] = sparse.diags(1.0 / np.asarray(ring.sum(axis=1)).ravel()) @ ring
        # the offset goes straight away from the skeleton, not along the normals
        # of the surface's small detail (offsets along ridge flanks fold them)
        setup["normals"], setup["depth"] = _away_from_skeleton(mesh.vertices[idx],
                                                               self.skeleton, acc)
        return setup

    @staticmethod
    def _rigid_volumes(T, setup):
        """Six times the volume of the rigidly moving faces, per component."""
        R = T[setup["group_joint"], :, :3]
        t = T[setup["group_joint"], :, 3]
        moved = setup["group_det"] + np.einsum("gi,gij,gj->g", t, R, setup["group_n"])
        return np.bincount(setup["group_comp"], moved, minlength=setup["n"])

    def _restore_volume(self, x, q, T):
        """Move the ROI away from the skeleton until each closed component has its
        rest volume again (two Newton steps on the offset ``h``).

        Volumes are kept as six times the signed volume throughout.
        """
        setup = self._volume
        n = setup["n"]
        fs = self.mesh.faces[setup["faces_s"]]
        fcomp = setup["faces_s_comp"]
        rigid = self._rigid_volumes(T, setup)
        tri = x[fs]
        vol = rigid + np.bincount(fcomp, _det3(tri[:, 0], tri[:, 1], tri[:, 2]), minlength=n)
        if not np.any(setup["target"] - vol):
            return
        direction = rotate_vectors(q, setup["normals"])
        acc = setup["incidence"] @ _cross3(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        # where the surface got squeezed (the inside of a bend) there is no room to grow
        ratio = np.divide(np.linalg.norm(acc, axis=1), setup["g_rest"],
                          out=np.zeros(len(acc)), where=setup["g_rest"] > 0)
        ratio = np.clip(ratio, 0.0, 1.0)
        for _ in range(SQUEEZE_SMOOTHING):
            ratio = setup["smooth"] @ ratio
        phi = setup["phi"] * ratio ** SQUEEZE_POWER
        total = np.zeros(len(phi))
        for step in range(2):
            if step:
                acc = setup["incidence"] @ _cross3(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            # d(6 V)/dh = sum phi (acc . direction): acc / 6 is dV/dx at each vertex
            rate = np.bincount(setup["vcomp"], phi * np.einsum("ij,ij->i", acc, direction),
                               minlength=n)
            deficit = setup["target"] - vol
            h = np.divide(deficit, rate, out=np.zeros_like(deficit), where=rate > 0)
            step_len = h[setup["vcomp"]] * phi
            cap = VOLUME_CAP * setup["depth"] - total
            step_len = np.clip(step_len, -np.maximum(cap, 0), np.maximum(cap, 0))
            total += np.abs(step_len)
            x[self._idx] += step_len[:, None] * direction
            tri = x[fs]
            vol = rigid + np.bincount(fcomp, _det3(tri[:, 0], tri[:, 1], tri[:, 2]),
                                      minlength=n)

    def mixed(self, labels) -> np.ndarray:
        """(V,) bool: the vertices that blend joints of different classes ``labels``."""
        return mixed_vertices(self._W, self._adj, labels, self.blend_tolerance)

    def _hold_swallowed_pieces(self, labels, mixed, roi, constrained, idx, comp) -> None:
        W = self._W
        dominant, heaviest = _dominant_class(W, labels)
        pure = np.where(heaviest >= 1.0 - self.blend_tolerance - 1e-12, dominant, -1)
        vcomp = np.full(W.shape[0], -1, dtype=np.int64)
        vcomp[idx] = comp
        free = roi & ~constrained & ~mixed & (pure >= 0)
        held = constrained & (pure >= 0)
        key_held = set(zip(vcomp[held].tolist(), pure[held].tolist()))
        for c, k in set(zip(vcomp[free].tolist(), pure[free].tolist())):
            if (c, k) in key_held:
                continue
            piece = np.flatnonzero(free & (vcomp == c) & (pure == k))
            sources = np.flatnonzero(mixed & (vcomp == c))
            if len(sources) == 0:
                constrained[piece] = True
                continue
            d = dijkstra(self._edge_graph, indices=sources, min_only=True)[piece]
            finite = np.isfinite(d)
            far = d >= 0.5 * d[finite].max() if finite.any() else np.ones(len(piece), bool)
            constrained[piece[far | ~finite]] = True

    def _grow_geodesic(self, mixed: np.ndarray) -> np.ndarray:
        """``mixed`` and every vertex within ``extent`` local radii of it (geodesically).

        The local radius of a connected piece of ``mixed`` is the median
        distance of its vertices to their nearest joint: about the limb's
        radius at the joint.
        """
        if self.extent <= 0 or not mixed.any():
            return mixed
        from scipy.spatial import cKDTree

        seeds = np.flatnonzero(mixed)
        dist, _ = cKDTree(self.skeleton.positions).query(self.mesh.vertices[seeds])
        sub = self._adj[seeds][:, seeds]
        n_comp, comp = connected_components(sub, directed=False)
        out = mixed.copy()
        bone = self._bone_lengths()
        W = self._W
        for c in range(n_comp):
            members = seeds[comp == c]
            radius = float(np.median(dist[comp == c]))
            if radius <= 0:
                continue
            # never past half of the shortest bone blended here, or the ROI of a
            # thick, short limb would swallow it whole and leave it unconstrained
            sub_w = W[members]
            joints = np.unique(sub_w.indices[sub_w.data >= 0.1])
            lengths = bone[joints]
            lengths = lengths[lengths > 0]
            limit = self.extent * radius
            if len(lengths):
                limit = min(limit, 0.5 * float(lengths.min()))
            d = dijkstra(self._edge_graph, indices=members, min_only=True, limit=limit)
            out |= np.isfinite(d)
        return out

    def _bone_lengths(self) -> np.ndarray:
        """(J,) float64: the length of the bone (articulation to articulation) each
        segment ``parent(j) -> j`` belongs to; 0 for roots."""
        sk = self.skeleton
        out = np.zeros(sk.n_joints)
        for chain in sk.bones():
            length = float(np.linalg.norm(np.diff(sk.positions[chain], axis=0), axis=1).sum())
            out[chain[1:]] = length
        return out

    def select(self, joint: int, pose: Pose | None = None) -> BoneSelection:
        """Select the bone ending at ``joint`` and factor its region of interest.

        The ROI covers the vertices that blend the bone's dynamic joints with
        the fixed ones, and also those that already blend joints ``pose`` has
        turned apart, so that earlier drags keep their correction while this
        bone is dragged.

        Parameters
        ----------
        joint : int
            The tip joint to drag (see :func:`~skeletor_core.deform.pose.select_bone`).
        pose : Pose, optional
            The current pose (rest when omitted).

        Returns
        -------
        BoneSelection
        """
        sel = select_bone(self.skeleton, joint)
        pose = check_pose(pose, self.skeleton.n_joints)
        labels = self._classes(joint_transforms(self.skeleton, pose))
        dynamic = np.zeros(self.skeleton.n_joints, dtype=np.int64)
        dynamic[sel.dynamic] = 1
        self._factorize(_refine(labels, dynamic))
        self.selection = sel
        return sel

    def prepare(self, pose: Pose) -> None:
        """Factor for the joints ``pose`` turns apart, with no bone selected."""
        pose = check_pose(pose, self.skeleton.n_joints)
        self.selection = None
        self._factorize(self._classes(joint_transforms(self.skeleton, pose)))

    # -- per frame ---------------------------------------------------------------
    def lbs(self, pose: Pose | None = None, transforms: np.ndarray | None = None) -> np.ndarray:
        """Plain LBS of the whole mesh, (V, 3) float64."""
        if transforms is None:
            transforms = joint_transforms(self.skeleton, check_pose(pose, self.skeleton.n_joints))
        return apply_blended(self.mesh.vertices, blend_transforms(self._W, transforms))

    def deform(self, pose: Pose | None) -> np.ndarray:
        """The posed mesh: LBS, then the Laplacian correction of the ROI.

        Only solves with the current factor; factors again (and counts it)
        only when ``pose`` turns apart joints the current factor does not
        cover, e.g. a first call without :meth:`select`.

        Parameters
        ----------
        pose : Pose or None
            ``None``: the rest pose.

        Returns
        -------
        vertices : (V, 3) float64
            In the mesh's vertex order.
        """
        pose = check_pose(pose, self.skeleton.n_joints)
        T = joint_transforms(self.skeleton, pose)
        labels = self._classes(T)
        if self._labels is None:
            self._factorize(labels)
        elif not _is_coarser_or_equal(labels, self._labels):
            self._factorize(_refine(labels, self._labels))
        x = self.lbs(transforms=T)
        if len(self._idx) == 0:
            return x
        delta = self._delta
        q = None
        if self.rotate or self._volume is not None:
            q = blended_rotations(self._wj, self._ww, T[:, :, :3])
        if self.rotate:
            delta = rotate_vectors(q[self._rot_index], delta)
        base = self._L_S @ x
        lbs = x[self._idx]
        x[self._idx] = lbs + self._factor.solve(self._L_SS_T @ (delta - base))
        if self._rigidity is not None:
            # local-global (ARAP) refinement: fit each support vertex's rotation to its
            # one-ring in the solution, rebuild the targets with it, solve again with
            # the same factor
            qk = q if self.rotate else np.tile([0.0, 0.0, 0.0, 1.0], (len(self._idx), 1))
            for _ in range(self.rotation_iterations):
                qk = self._local_rotations(x, qk)
                delta = self._arap_targets(qk)
                x[self._idx] = lbs + self._factor.solve(self._L_SS_T @ (delta - base))
        if self._volume is not None:
            self._restore_volume(x, q, T)
        return x


def deform_mesh(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, pose: Pose | None,
                method: str = "laplacian", params: Params | None = None) -> np.ndarray:
    """Pose a mesh once: plain LBS or LBS with the Laplacian correction.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    pose : Pose or None
        ``None``: the rest pose.
    method : {"laplacian", "lbs"}
    params : Params, optional

    Returns
    -------
    vertices : (V, 3) float64
        In the mesh's vertex order (the rig report's).
    """
    if method == "lbs":
        from .lbs import linear_blend_skinning

        return linear_blend_skinning(mesh.vertices, skeleton, weights, pose)
    if method == "laplacian":
        return LaplacianDeformer(mesh, skeleton, weights, params).deform(pose)
    raise ValueError(f"method must be 'laplacian' or 'lbs', got {method!r}")
