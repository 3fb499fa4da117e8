"""Volume restoration after the Laplacian correction (thesis 2.6.3; an option).

The thesis notes (2.6.3) that Laplacian deformation does not keep volume:
rebuilding a bend from its differential coordinates with the rigid limbs
fixed rounds the corner and shortens the limb's axis.  After the solve the
region of each closed component moves away from the skeleton, most at the
blending vertices, least where the bend squeezed the surface and not at all
at the anchors, by the amount that gives the component its rest volume back
(two Newton steps, a few vector operations per frame; no vertex moves more
than ``VOLUME_CAP`` of its distance to the skeleton).  Open components are
left as solved.  ``params.deform.preserve_volume`` turns it on.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from ..geometry.polylines import cross_rows
from ..types import Mesh, Skeleton, SkinWeights
from .rotations import rotate_vectors

#: ring-averaging passes over the squeeze ratio of the volume restoration
SQUEEZE_SMOOTHING = 10
#: the volume offset is scaled by (smoothed area ratio, at most 1) to this power,
#: so that the squeezed inside of a bend, where there is no room, grows least
SQUEEZE_POWER = 4
#: no vertex moves farther than this fraction of its distance to the skeleton
VOLUME_CAP = 0.5

__all__ = ["VolumeRestoration", "volume_restoration"]


def volume_restoration(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, labels,
                       adjacency, graph, idx, mixed, constrained):
    """What the per-frame volume restoration needs, or None when nothing is closed.

    The closed components the ROI touches keep their rest volume: after the
    solve the ROI vertices move straight away from the skeleton (the rest
    direction, turned by the vertex's blended rotation) by ``h * phi``, with
    ``phi`` 1 on the blending vertices, 0 on the anchors and smooth in
    between (lowered per frame where the bend squeezes the surface), and
    ``h`` per component chosen so the signed volume is the rest one (two
    Newton steps).

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    labels : (J,) int64
        The joints' transform classes (canonical) of the factor.
    adjacency, graph : (V, V) sparse matrices
        Vertex adjacency and edge-length graph.
    idx : (S,) int64
        The support.
    mixed, constrained : (V,) bool
        The region's seeds and anchors.

    Returns
    -------
    VolumeRestoration or None
    """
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
    sub = graph[idx][:, idx]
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
    heaviest = weights.joints[fo[:, 0], np.argmax(weights.weights[fo[:, 0]], axis=1)]
    rep = labels[heaviest]
    key = local[fcomp[faces_out]] * skeleton.n_joints + rep
    groups, inverse = np.unique(key, return_inverse=True)
    tri = mesh.vertices[fo]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    setup = {
        "faces_s": faces_s, "faces_s_comp": local[fcomp[faces_s]],
        "incidence": incidence, "phi": phi, "vcomp": np.maximum(vol_comp, 0),
        "n": len(comps),
        "group_comp": groups // skeleton.n_joints,
        "group_joint": groups % skeleton.n_joints,
        "group_det": np.bincount(inverse, _det3(a, b, c), minlength=len(groups)),
        "group_n": np.stack([np.bincount(inverse, w, minlength=len(groups)) for w in
                             (cross_rows(a, b) + cross_rows(b, c) + cross_rows(c, a)).T], axis=1),
    }
    rest_T = np.zeros((skeleton.n_joints, 3, 4))
    rest_T[:, :, :3] = np.eye(3)
    tri = mesh.vertices[mesh.faces[faces_s]]
    setup["target"] = _rigid_volumes(rest_T, setup) + np.bincount(
        setup["faces_s_comp"], _det3(tri[:, 0], tri[:, 1], tri[:, 2]), minlength=len(comps))
    acc = incidence @ cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    g = np.linalg.norm(acc, axis=1)
    setup["g_rest"] = g
    ring = adjacency[idx][:, idx] + sparse.identity(len(idx), format="csr")
    setup["smooth"] = sparse.diags(1.0 / np.asarray(ring.sum(axis=1)).ravel()) @ ring
    # the offset goes straight away from the skeleton, not along the normals
    # of the surface's small detail (offsets along ridge flanks fold them)
    setup["normals"], setup["depth"] = _away_from_skeleton(mesh.vertices[idx],
                                                           skeleton, acc)
    return VolumeRestoration(mesh, idx, setup)


def _rigid_volumes(T, setup):
    """Six times the volume of the rigidly moving faces, per component."""
    R = T[setup["group_joint"], :, :3]
    t = T[setup["group_joint"], :, 3]
    moved = setup["group_det"] + np.einsum("gi,gij,gj->g", t, R, setup["group_n"])
    return np.bincount(setup["group_comp"], moved, minlength=setup["n"])


class VolumeRestoration:
    """The per-frame volume restoration of one factor (made by :func:`volume_restoration`)."""

    def __init__(self, mesh: Mesh, idx, setup: dict):
        self.mesh = mesh
        self._idx = idx
        self._setup = setup

    def restore(self, x, q, T) -> None:
        """Move the ROI away from the skeleton until each closed component has its
        rest volume again (two Newton steps on the offset ``h``).

        Volumes are kept as six times the signed volume throughout.
        """
        setup = self._setup
        n = setup["n"]
        fs = self.mesh.faces[setup["faces_s"]]
        fcomp = setup["faces_s_comp"]
        rigid = _rigid_volumes(T, setup)
        tri = x[fs]
        vol = rigid + np.bincount(fcomp, _det3(tri[:, 0], tri[:, 1], tri[:, 2]), minlength=n)
        if not np.any(setup["target"] - vol):
            return
        direction = rotate_vectors(q, setup["normals"])
        acc = setup["incidence"] @ cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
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
                acc = setup["incidence"] @ cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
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


def _det3(a, b, c):
    """Row-wise ``a . (b x c)`` of (N, 3) arrays: six times a tetrahedron's signed volume."""
    return (a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1])
            + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2])
            + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]))


def _away_from_skeleton(points, skeleton: Skeleton, fallback):
    """Unit directions from the nearest point of the skeleton's segments to each point.

    Parameters
    ----------
    points : (N, 3) float64
    skeleton : Skeleton
    fallback : (N, 3) float64
        Used (normalised) where a point lies on the skeleton.

    Returns
    -------
    directions : (N, 3) float64
    distances : (N,) float64
        Each point's distance to the skeleton.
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
