"""Bone heat: the skin weights diffused across the bones' seams (Baran & Popovic 2007).

The weights of :func:`~skeletor_core.skinning.weights.skin` (thesis 6.2.4)
map each vertex to the nearest node of its own part.  Where one part holds
several bones (the torso holds the spine, the clavicles and the pelvis
bones) the cells of two bones' nodes meet along a seam far from the
junction, and across it a vertex's weight jumps from one bone to the other:
bending either bone tears the skin there (LBS stretches edges by 20 times on
the mannequin's shoulders).  This step keeps the thesis' decision of which
bone each vertex belongs to and lets the weights diffuse across the seams,
as the "bone heat" of Pinocchio (Baran & Popovic 2007) does:

    (-Delta + H) w_b = H p_b,

solved per bone ``b`` with the cotangent Laplacian, where ``p_b`` is 1 on the
vertices whose largest thesis weight is on bone ``b`` (Baran: the nearest
visible bone) and ``H = c / d^2``, ``d`` the vertex's distance to the nearest
bone, so the weights blend over about one local radius.

Bones here are the chains between articulation joints (each root is a bone
of its own): a chain's nodes turn together when an articulation is bent.
Each vertex keeps its largest ``max_influences`` bones by a continuous cut
(all bone weights minus the next largest, or minus ``heat_drop``, clipped),
so that no weight jumps where the order of two small ones swaps; a bone's
weight is then split among its joints as the thesis split it at that
vertex (its snake-like node blend), or given to the bone's segment nearest
the vertex where the thesis gave that bone nothing.  Not from the thesis:
this project's own step, ``params.skinning.smoothing``.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..deform.solvers import factorize
from ..geometry.laplacian import cotangent_laplacian, vertex_areas
from ..params import Params
from ..types import Mesh, Skeleton, SkinWeights

__all__ = ["bone_heat", "bone_of_joints"]

#: the most points sampled along the skeleton for distances to it (bounds the memory)
_MAX_SAMPLES = 20000
#: their spacing, in fractions of the mesh's size
_SPACING = 1e-3


def bone_of_joints(skeleton: Skeleton) -> tuple:
    """The bone (chain between articulation joints) each joint's segment belongs to.

    Returns
    -------
    bone : (J,) int64
        Chain of the segment ``parent(j) -> j`` in :meth:`Skeleton.bones`
        order; a root is a bone of its own, numbered after the chains.
    count : int
        The number of bones.
    """
    bone = np.zeros(skeleton.n_joints, dtype=np.int64)
    chains = skeleton.bones()
    for c, ch in enumerate(chains):
        bone[ch[1:]] = c
    roots = np.flatnonzero(skeleton.parents < 0)
    bone[roots] = len(chains) + np.arange(len(roots))
    return bone, len(chains) + len(roots)


class _BonePoints:
    """Points along the skeleton's segments, for distances to the bones (a k-d tree).

    Each segment is sampled at most ``spacing`` apart (the spacing grows so that
    there are at most ``_MAX_SAMPLES`` points), so a distance is exact to half
    the spacing.
    """

    def __init__(self, skeleton: Skeleton, spacing: float):
        pos = skeleton.positions
        par = skeleton.parents
        total = sum(float(np.linalg.norm(pos[j] - pos[par[j]]))
                    for j in range(skeleton.n_joints) if par[j] >= 0)
        spacing = max(spacing, total / _MAX_SAMPLES, 1e-12)
        points, owner = [], []
        for j in range(skeleton.n_joints):
            a = pos[par[j]] if par[j] >= 0 else pos[j]
            n = max(int(np.ceil(np.linalg.norm(pos[j] - a) / spacing)), 1)
            t = np.linspace(0.0, 1.0, n + 1)[:, None]
            points.append(a + t * (pos[j] - a))
            owner.append(np.full(n + 1, j, dtype=np.int64))
        self.points = np.vstack(points)
        self.owner = np.concatenate(owner)
        self._tree = cKDTree(self.points)

    def nearest(self, queries, joints=None):
        """Distance of each query to the nearest segment (of ``joints`` only, if given),
        and that segment's joint."""
        if joints is None:
            d, k = self._tree.query(queries)
            return d, self.owner[k]
        keep = np.flatnonzero(np.isin(self.owner, joints))
        d, k = cKDTree(self.points[keep]).query(queries)
        return d, self.owner[keep[k]]


def continuous_top(values: np.ndarray, k: int, floor: float) -> np.ndarray:
    """Keep each row's ``k`` largest entries without a jump where two of them swap.

    Every entry loses the row's ``(k+1)``-th largest (at least ``floor``) and
    is clipped at 0; rows are renormalised to sum 1.  A row with nothing left
    keeps its largest entry alone.

    Parameters
    ----------
    values : (N, M) float64, non-negative
    k : int
    floor : float

    Returns
    -------
    (N, M) float64
    """
    x = np.asarray(values, dtype=np.float64)
    kth = -np.partition(-x, k, axis=1)[:, k] if x.shape[1] > k else np.zeros(len(x))
    y = np.maximum(x - np.maximum(kth, floor)[:, None], 0.0)
    total = y.sum(axis=1)
    empty = total <= 0
    if empty.any():
        y[empty] = 0.0
        y[empty, np.argmax(x[empty], axis=1)] = 1.0
        total[empty] = 1.0
    return y / total[:, None]


def bone_heat(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
              params: Params | None = None) -> SkinWeights:
    """The weights diffused across the seams between bones (see the module's docstring).

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
        The thesis' weights of this mesh and skeleton.
    params : Params, optional
        ``params.skinning``: ``heat_strength`` (Baran's ``c``), ``heat_drop``
        and ``max_influences``; ``params.deform.solver`` picks the factorisation.

    Returns
    -------
    SkinWeights
        Same layout as ``weights`` (sorted, unused slots joint 0 with weight
        0); ``nearest`` is kept.
    """
    params = params or Params()
    sp = params.skinning
    max_inf = int(sp.max_influences)
    v = mesh.vertices
    nv = mesh.n_vertices
    bone, n_bones = bone_of_joints(skeleton)
    # the attachment: each vertex's bone with the largest thesis weight (Baran: the
    # nearest visible bone; here the segmentation has decided it)
    per_bone = np.zeros((nv, n_bones))
    np.add.at(per_bone, (np.repeat(np.arange(nv), weights.joints.shape[1]),
                         bone[weights.joints].ravel()), weights.weights.ravel())
    home = np.argmax(per_bone, axis=1)
    used = np.unique(home)
    col = np.full(n_bones, -1, dtype=np.int64)
    col[used] = np.arange(len(used))
    bones = _BonePoints(skeleton, _SPACING * mesh.scale)
    d = np.maximum(bones.nearest(v)[0], 0.5 * _SPACING * mesh.scale)
    area = vertex_areas(v, mesh.faces)
    heat = area * float(sp.heat_strength) / d ** 2
    # a vertex in no face (or only degenerate ones) keeps its attachment
    lone = heat <= 0
    heat[lone] = 1.0
    system = cotangent_laplacian(v, mesh.faces) + sparse.diags(heat)
    rhs = np.zeros((nv, len(used)))
    rhs[np.arange(nv), col[home]] = heat
    x = factorize(system.tocsc(), params.deform.solver).solve(rhs)
    x = continuous_top(np.maximum(x, 0.0), max_inf, float(sp.heat_drop))
    return _split_into_joints(mesh, bones, weights, bone, used, x, max_inf)


def _split_into_joints(mesh, bones, weights, bone, used, x, max_inf) -> SkinWeights:
    """Each bone's weight among its joints: the thesis' split, else the nearest segment.

    Where that gives a vertex more than ``max_inf`` joints, the smaller bones
    keep only their main joint (a bone's weight is never lost, so the
    articulations bend as the bone weights say).
    """
    nv = mesh.n_vertices
    k = min(max_inf, x.shape[1])
    order = np.argsort(-x, axis=1, kind="stable")[:, :k]
    bw = np.take_along_axis(x, order, axis=1)            # (V, k) bone weights, sorted
    bid = used[order]                                     # (V, k) bone ids
    tj, tw = weights.joints, weights.weights
    tb = np.where(tw > 0, bone[tj], -1)
    # (V, k, S) the thesis' joints of each kept bone and their share of it
    mine = tb[:, None, :] == bid[:, :, None]
    share = np.where(mine, tw[:, None, :], 0.0)
    total = share.sum(axis=2, keepdims=True)
    share = np.divide(share, total, out=np.zeros_like(share), where=total > 0)
    cand_j = np.broadcast_to(tj[:, None, :], share.shape).copy()
    # a bone the thesis gave this vertex nothing of: its segment nearest the vertex
    lack = (total[..., 0] <= 0) & (bw > 0)
    if lack.any():
        rows, slots = np.nonzero(lack)
        for c in np.unique(bid[rows, slots]):
            pick = bid[rows, slots] == c
            r, s = rows[pick], slots[pick]
            cand_j[r, s, 0] = bones.nearest(mesh.vertices[r], np.flatnonzero(bone == c))[1]
            share[r, s, :] = 0.0
            share[r, s, 0] = 1.0
    # at most max_inf joints: every kept bone its largest joint, the extra slots to
    # the larger bones' further joints in order
    srt = np.argsort(-share, axis=2, kind="stable")
    share = np.take_along_axis(share, srt, axis=2)
    cand_j = np.take_along_axis(cand_j, srt, axis=2)
    present = (share > 0) & (bw[:, :, None] > 0)
    mains = present[:, :, 0].sum(axis=1)
    extra = present.copy()
    extra[:, :, 0] = False
    flat = extra.reshape(nv, -1)
    room = (max_inf - mains)[:, None]
    keep_extra = flat & (np.cumsum(flat, axis=1) <= room)
    keep = keep_extra.reshape(extra.shape)
    keep[:, :, 0] = present[:, :, 0]
    share = np.where(keep, share, 0.0)
    total = share.sum(axis=2, keepdims=True)
    share = np.divide(share, total, out=np.zeros_like(share), where=total > 0)
    w = (bw[:, :, None] * share).reshape(nv, -1)
    j = cand_j.reshape(nv, -1)
    srt = np.argsort(-w, axis=1, kind="stable")[:, :max_inf]
    w = np.take_along_axis(w, srt, axis=1)
    j = np.take_along_axis(j, srt, axis=1)
    width = weights.joints.shape[1]
    if w.shape[1] < width:
        pad = width - w.shape[1]
        w = np.hstack([w, np.zeros((nv, pad))])
        j = np.hstack([j, np.zeros((nv, pad), dtype=np.int64)])
    w = w / w.sum(axis=1, keepdims=True)
    j = np.where(w > 0, j, 0)
    return SkinWeights(j.astype(np.int64), w, weights.nearest.copy())
