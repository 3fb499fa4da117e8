"""Posing a high-poly mesh through its proxy (issue 14).

A rig built on a proxy (:mod:`skeletor_core.proxy`) poses the full mesh:
linear blend skinning moves every full-resolution vertex (Eq. 2.6.1), and the
Laplacian correction (2.6.2, 7.1) is solved on the proxy, whose region of
interest is small, and carried over: the correction of a full vertex is the
barycentric blend of the corrections of its proxy face's vertices.

During a drag only one rigid motion changes (7.1: the dynamic joints turn as
one body about the bone's root), so LBS need not blend every vertex's
transforms again each frame: with ``G`` the drag's motion since the bone was
selected, a vertex moves to ``X_s + (G - I) Q`` where ``X_s`` is its LBS
position when the drag started and ``Q = sum_dynamic w_k T_k(s) p`` its
weighted position on the dynamic joints, both made once per selection; a
vertex with no dynamic weight does not move at all.  A frame is then one
product over the moving vertices (figures: ``benchmarks/bench_highpoly.py``).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

try:  # y += A @ X for CSR A, without a temporary (see _add_product)
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - a scipy without it takes the public product
    _csr_matvecs = None

from ..checks import check_mesh, check_pose, check_skeleton, check_weights
from ..params import Params
from ..types import Mesh, Pose, Skeleton, SkinWeights
from .laplacian import LaplacianDeformer
from .lbs import apply_blended, blend_transforms, drag_columns, drag_motion, weight_matrix
from .pose import BoneSelection, joint_transforms

__all__ = ["ProxyDeformer", "deform_rig", "make_deformer"]

#: rows of a drag frame's product per BLAS call: 16384 x 7 x 3 stays below OpenBLAS's
#: threading threshold (one block of 65536 rows already went to two threads)
_BLOCK = 16384


class ProxyDeformer:
    """LBS over every full-resolution vertex, the Laplacian correction solved on the proxy.

    The interface of :class:`~skeletor_core.deform.LaplacianDeformer`
    (``select``, ``prepare``, ``lbs``, ``deform``), for a rig whose
    :attr:`~skeletor_core.pipeline.RigResult.proxy` is set.

    Parameters
    ----------
    mesh : Mesh
        The full mesh.
    skeleton : Skeleton
    weights : SkinWeights
        One row per full-resolution vertex.
    proxy_rig : skeletor_core.proxy.ProxyRig
        The proxy and its weights (one row per proxy vertex).
    params : Params, optional
        ``params.deform`` as for LaplacianDeformer, except that the proxy is
        always solved with the uniform Laplacian (see :func:`_proxy_params`).
    solver : str, optional
        Overrides ``params.deform.solver``.

    Attributes
    ----------
    inner : LaplacianDeformer
        The deformer of the proxy.
    corrected : (K,) int64
        The full vertices that received a correction in the last frame.
    """

    def __init__(self, mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, proxy_rig,
                 params: Params | None = None, solver: str | None = None):
        check_mesh(mesh)
        check_skeleton(skeleton)
        check_weights(weights, mesh.n_vertices, skeleton.n_joints)
        proxy = proxy_rig.proxy
        if proxy.n_vertices != mesh.n_vertices:
            raise ValueError(f"the proxy was made for a mesh of {proxy.n_vertices} vertices, "
                             f"got {mesh.n_vertices}")
        self.mesh = mesh
        self.skeleton = skeleton
        self.weights = weights
        self.proxy = proxy
        self.inner = LaplacianDeformer(proxy.mesh, skeleton, proxy_rig.weights,
                                       _proxy_params(params), solver)
        self._W = weight_matrix(weights, skeleton.n_joints)
        self._scale = mesh.scale if mesh.scale > 0 else 1.0
        self._last = None     # (transforms, LBS positions) of the last frame
        self._drag = None     # what a drag's frames reuse (see _start_drag)
        self._carry = None    # (proxy vertices it carries, full vertices it reaches, matrix)
        self._carry_factor = 0  # the proxy's factor they were made for
        self.corrected = np.zeros(0, dtype=np.int64)

    # -- the inner deformer's state --------------------------------------------
    @property
    def selection(self) -> BoneSelection | None:
        return self.inner.selection

    @property
    def n_factorizations(self) -> int:
        return self.inner.n_factorizations

    @property
    def backend(self):
        return self.inner.backend

    # -- factoring ---------------------------------------------------------------
    def select(self, joint: int, pose: Pose | None = None) -> BoneSelection:
        """Select the bone ending at ``joint``: factor on the proxy, set up the drag's LBS."""
        sel = self.inner.select(joint, pose)
        pose = check_pose(pose, self.skeleton.n_joints)
        self._start_drag(joint_transforms(self.skeleton, pose), sel.dynamic)
        return sel

    def prepare(self, pose: Pose) -> None:
        """Factor for the joints ``pose`` turns apart, with no bone selected."""
        self.inner.prepare(pose)
        self._drag = None

    def _start_drag(self, T: np.ndarray, dynamic: np.ndarray) -> None:
        """The drag's base: LBS at its start, and each vertex's part on the dynamic joints
        (:func:`~skeletor_core.deform.lbs.drag_columns`)."""
        base = self._full_lbs(T)
        rows, D = drag_columns(self.mesh.vertices, self._W, T, dynamic, base)
        if len(rows) > self.mesh.n_vertices // 2:
            # most of the mesh moves: whole arrays beat indexed ones
            full = np.zeros((self.mesh.n_vertices, 7))
            full[:, 4:] = base
            full[rows] = D
            D, rows = full, None
        # the columns once more in float32, for the frames shown while dragging (deform's
        # guard=False): half the memory a frame reads, rounding within 1e-7 of the size,
        # as the viewport's float32 points do; every other frame reads the float64 ones
        self._drag = {"T": T, "dynamic": np.asarray(dynamic),
                      "base": None if rows is None else base, "rows": rows, "D": D,
                      "D32": D.astype(np.float32)}

    # -- per frame ---------------------------------------------------------------
    def _full_lbs(self, T: np.ndarray, shown: bool = False) -> np.ndarray:
        """Plain LBS of every full vertex, a new array: the drag's shortcut when it applies
        (from its float32 columns for a frame ``shown`` only, see :meth:`deform`)."""
        last = self._last
        if last is not None and np.array_equal(last[0], T):
            return last[1].copy()
        x = self._drag_lbs(T, shown)
        if x is None:
            x = apply_blended(self.mesh.vertices, blend_transforms(self._W, T))
        return x

    def _drag_lbs(self, T: np.ndarray, shown: bool = False):
        """LBS under ``T`` from the drag's base, or None when ``T`` is no drag of it."""
        d = self._drag
        M = None if d is None else drag_motion(T, d["T"], d["dynamic"], self._scale)
        if M is None:
            return None
        D = d["D32"] if shown else d["D"]
        if d["rows"] is None:
            return _by_rows(D, M)
        x = d["base"].copy()
        x[d["rows"]] = _by_rows(D, M)
        return x

    def lbs(self, pose: Pose | None = None, transforms: np.ndarray | None = None) -> np.ndarray:
        """Plain LBS of the whole full mesh, (V, 3) float64, read-only.

        Kept as the start of the next drag (no copy per frame): read-only, so
        that a caller cannot change what that drag starts from.
        """
        if transforms is None:
            transforms = joint_transforms(self.skeleton, check_pose(pose, self.skeleton.n_joints))
        T = np.array(transforms, dtype=np.float64)
        x = self._full_lbs(T)
        x.flags.writeable = False
        self._last = (T, x)
        return x

    def deform(self, pose: Pose | None, **kwargs) -> np.ndarray:
        """The posed full mesh: LBS, plus the proxy's Laplacian correction carried over.

        Keyword arguments go to the proxy's :meth:`LaplacianDeformer.deform`.
        ``guard=False`` asks for a frame shown while dragging, which the guarded
        frame at the drag's end replaces (:meth:`Session.posed_vertices`): its
        LBS comes from the drag's float32 columns, half the memory to read,
        within about 1e-7 of the model's size of the float64 frame, as the
        viewport's float32 points round.  Every other frame is float64 throughout.

        Returns
        -------
        vertices : (V, 3) float64
            In the full mesh's vertex order.
        """
        return self._deform(pose, kwargs)

    def _deform(self, pose, kwargs, frame: bool = False) -> np.ndarray:
        pose = check_pose(pose, self.skeleton.n_joints)
        T = joint_transforms(self.skeleton, pose)
        x = self._full_lbs(T, shown=kwargs.get("guard") is False)
        correction, moved = self._correction(pose, T, kwargs, frame)
        if len(moved) == 0:
            self.corrected = np.zeros(0, dtype=np.int64)
            return x
        reach, carry = self._reach(moved)
        _add_product(x, carry, correction)
        self.corrected = reach
        return x

    def drag_frame(self, pose: Pose | None) -> np.ndarray:
        """A frame shown while dragging: :meth:`deform` with ``guard=False`` (the proxy's
        drag solve alone), whose correction passes the guard's cheap tests on the proxy
        as :meth:`LaplacianDeformer.drag_frame`'s does (:meth:`~LaplacianDeformer.drag_guard`)."""
        return self._deform(pose, {"guard": False}, frame=True)

    def _correction(self, pose: Pose, T: np.ndarray, kwargs, frame: bool = False):
        """The proxy's correction (P, 3) and its non-zero rows: from the inner drag's solve
        alone (:meth:`LaplacianDeformer.drag_correction`) when the frame is unguarded,
        through the inner guard's cheap tests when it is a drag's ``frame``."""
        guard = kwargs.get("guard")
        inner = self.inner
        if not (inner.guard if guard is None else guard):
            fast = inner.drag_correction(pose, T)
            if fast is not None:
                rows, values = fast
                if frame and inner.guard and len(rows):
                    values = inner.drag_guard(values, T, inner._drag_lbs(T))
                correction = np.zeros((self.proxy.mesh.n_vertices, 3))
                correction[rows] = values
                return correction, rows[np.any(values != 0, axis=1)]
        corrected, lbs = inner.deform_and_lbs(pose, **kwargs)
        correction = np.subtract(corrected, lbs, out=corrected)
        if frame and inner.guard and len(inner._cols):
            cols = inner._cols
            correction[cols] = inner.drag_guard(correction[cols], T, lbs)
        return correction, np.flatnonzero(np.any(correction != 0, axis=1))

    def _reach(self, moved: np.ndarray):
        """The full vertices tied to a proxy face with a vertex in ``moved``, and the matrix
        that carries the proxy's correction to them (:meth:`Proxy.carry_matrix`), kept per
        set: a drag's frames reuse them."""
        cached, factor = self._carry, self.inner.n_factorizations
        if cached is not None and np.isin(moved, cached[0]).all():
            return cached[1], cached[2]
        # only the proxy vertices that moved (the held anchors keep a zero correction), and
        # those of the earlier frames with this factor: a drag builds the matrix once
        support = moved if cached is None or self._carry_factor != factor else \
            np.union1d(cached[0], moved)
        flag = np.zeros(self.proxy.mesh.n_vertices, dtype=bool)
        flag[support] = True
        reach = np.flatnonzero(flag[self.proxy.vertex_corners].any(axis=1))
        # the rows of the reach in a matrix of every full vertex, empty elsewhere (a full
        # vertex outside the reach has no corner in the support, its row would sum zeros):
        # the product adds into the whole LBS array, no gather, scatter or per-frame copy
        sub = self.proxy.carry_matrix(reach)
        indptr = np.zeros(self.mesh.n_vertices + 1, dtype=sub.indptr.dtype)
        indptr[reach + 1] = np.diff(sub.indptr)
        np.cumsum(indptr, out=indptr)
        carry = sparse.csr_matrix((sub.data, sub.indices, indptr),
                                  shape=(self.mesh.n_vertices, sub.shape[1]))
        self._carry, self._carry_factor = (support, reach, carry), factor
        return reach, carry


def _proxy_params(params: Params | None) -> Params:
    """``params`` with the uniform Laplacian (Eq. 2.6.5): the simplifier leaves slivers on
    flat stretches, where cotangent weights grow without bound and the system stops being
    positive definite in floating point; uniform weights depend on the connectivity only."""
    from dataclasses import replace

    params = params or Params()
    return replace(params, deform=replace(params.deform, laplacian="uniform"))


def _by_rows(D: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``D @ M.T`` for a tall ``D`` (R, k) and a small ``M`` (3, k), in blocks of rows.

    Each block is below OpenBLAS's threading threshold, so the product runs in one
    thread: split over both cores, a tall product waits for the busier one, and on a
    machine where the other core is busy (the app renders while posing) that made it
    10-30 times slower (about 500 ms instead of 15 at 1.3M rows), in blocks it was not.
    """
    out = np.empty((len(D), M.shape[0]))
    Mt = M.T
    if D.dtype == np.float64:
        for i in range(0, len(D), _BLOCK):
            np.matmul(D[i:i + _BLOCK], Mt, out=out[i:i + _BLOCK])
        return out
    # float32 columns: each block's product in float32, widened while it is in cache
    # (a float64 product of float32 operands would convert them first, and cost more)
    Mt = Mt.astype(D.dtype)
    block = np.empty((min(_BLOCK, len(D)), M.shape[0]), dtype=D.dtype)
    for i in range(0, len(D), _BLOCK):
        part = block[:len(D) - i] if len(D) - i < _BLOCK else block
        np.matmul(D[i:i + _BLOCK], Mt, out=part)
        out[i:i + _BLOCK] = part
    return out


def _add_product(x: np.ndarray, matrix, values: np.ndarray) -> None:
    """``x += matrix @ values`` in place, for a CSR ``matrix`` and C-contiguous (N, 3)
    float64 ``x`` and ``values``: scipy's own kernel accumulates into ``x``, with no
    (N, 3) temporary to allocate, fill and add (about a tenth of a frame at 1M vertices);
    the public product where that kernel is missing."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    if (_csr_matvecs is not None and x.flags.c_contiguous and x.dtype == np.float64
            and matrix.data.dtype == np.float64):
        _csr_matvecs(matrix.shape[0], matrix.shape[1], values.shape[1], matrix.indptr,
                     matrix.indices, matrix.data, values.ravel(), x.ravel())
    else:
        x += matrix @ values



def make_deformer(mesh: Mesh, rig, params: Params | None = None):
    """The posing solver of ``rig``: a :class:`ProxyDeformer` for a rig built on a proxy,
    else a :class:`~skeletor_core.deform.LaplacianDeformer`."""
    proxy_rig = getattr(rig, "proxy", None)
    if proxy_rig is not None and proxy_rig.weights is not None:
        return ProxyDeformer(mesh, rig.skeleton, rig.weights, proxy_rig, params)
    return LaplacianDeformer(mesh, rig.skeleton, rig.weights, params)


def deform_rig(mesh: Mesh, rig, pose: Pose | None, method: str = "laplacian",
               params: Params | None = None) -> np.ndarray:
    """Pose ``rig``'s mesh once (:func:`~skeletor_core.deform.deform_mesh`), through the
    proxy when the rig has one.

    Returns
    -------
    vertices : (V, 3) float64
        In the full mesh's vertex order.
    """
    proxy_rig = getattr(rig, "proxy", None)
    if proxy_rig is None or proxy_rig.weights is None or method != "laplacian":
        from .laplacian import deform_mesh

        return deform_mesh(mesh, rig.skeleton, rig.weights, pose, method=method, params=params)
    return ProxyDeformer(mesh, rig.skeleton, rig.weights, proxy_rig, params).deform(pose)
