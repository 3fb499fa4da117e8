"""The volume kept inside the Laplacian solve (thesis 2.6.3; an option).

The thesis notes (2.6.3) that Laplacian deformation does not keep volume:
rebuilding a bend from its differential coordinates with the rigid limbs
fixed rounds the corner and thins the region.  Here each closed component's
volume is a constraint of the least-squares problem itself: the solution is
the one of smallest Laplacian energy whose volume is the rest one, found
with the solve's own factor ``A`` (one Lagrange multiplier per component, the
volume linearised, two Newton steps).  Its change ``A^-1 g lambda`` is the
smooth swelling the energy prefers, zero at the anchors; ``g``, the volume's
gradient, is weighted by how much of its rest area the surface kept there
(``params.deform.squeeze_power``), so the squeezed inside of a bend, where there is no
room, swells least.  Open components are left as solved.
``params.deform.preserve_volume`` turns it on.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..geometry.polylines import cross_rows
from ..types import Mesh, Skeleton, SkinWeights

__all__ = ["VolumeRestoration", "volume_restoration"]


def volume_restoration(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, labels,
                       adjacency, idx, solved, step_cap: float = 5.0, steps: int = 2,
                       squeeze_smoothing: int = 10, squeeze_power: float = 4.0):
    """What the per-frame volume constraint needs, or None when nothing solved is closed.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    labels : (J,) int64
        The joints' transform classes (canonical) of the factor.
    adjacency : (V, V) sparse matrix
        Vertex adjacency.
    idx : (S,) int64
        The support.
    solved : (S,) bool
        The support's solved vertices (the factor's unknowns, in order).
    step_cap : float
        ``params.deform.volume_step_cap``: a Newton step moves no solved vertex
        farther than this many times the solved vertices' median rest distance
        to the nearest skeleton point (a joint or a bone's node).
    steps, squeeze_smoothing, squeeze_power
        ``params.deform.volume_steps``, ``squeeze_smoothing`` and ``squeeze_power``:
        the Newton steps, and the smoothing passes over the squeeze ratio and its
        power that weight the volume's gradient.

    Returns
    -------
    VolumeRestoration or None
    """
    fcomp = mesh.face_components
    n_comp = mesh.n_components
    closed = closed_pieces(mesh)
    vcomp = np.full(mesh.n_vertices, -1, dtype=np.int64)
    vcomp[mesh.faces.ravel()] = np.repeat(fcomp, 3)
    comps = np.unique(vcomp[idx[solved]])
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
    comp_of = local[vcomp[idx[solved]]]
    setup = {
        "faces_s": faces_s, "faces_s_comp": local[fcomp[faces_s]],
        "incidence": incidence, "solved": solved, "comp_of": comp_of,
        "n": len(comps), "steps": int(steps), "squeeze_smoothing": int(squeeze_smoothing),
        "squeeze_power": float(squeeze_power),
        "group_comp": groups // skeleton.n_joints,
        "group_joint": groups % skeleton.n_joints,
        "group_det": np.bincount(inverse, det3(a, b, c), minlength=len(groups)),
        "group_n": np.stack([np.bincount(inverse, w, minlength=len(groups)) for w in
                             (cross_rows(a, b) + cross_rows(b, c) + cross_rows(c, a)).T], axis=1),
    }
    rest_T = np.zeros((skeleton.n_joints, 3, 4))
    rest_T[:, :, :3] = np.eye(3)
    tri = mesh.vertices[mesh.faces[faces_s]]
    setup["target"] = _rigid_volumes(rest_T, setup) + np.bincount(
        setup["faces_s_comp"], det3(tri[:, 0], tri[:, 1], tri[:, 2]), minlength=len(comps))
    acc = incidence @ cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    setup["g_rest"] = np.linalg.norm(acc, axis=1)
    ring = adjacency[idx][:, idx] + sparse.identity(len(idx), format="csr")
    setup["smooth"] = sparse.diags(1.0 / np.asarray(ring.sum(axis=1)).ravel()) @ ring
    # the bound of a step: a multiple of the region's median distance to the joints
    reach = cKDTree(skeleton.positions).query(mesh.vertices[idx[solved]])[0]
    setup["bound"] = step_cap * max(float(np.median(reach)), 1e-12 * mesh.scale)
    return VolumeRestoration(mesh, idx, setup)


def _rigid_volumes(T, setup):
    """Six times the volume of the rigidly moving faces, per component."""
    R = T[setup["group_joint"], :, :3]
    t = T[setup["group_joint"], :, 3]
    moved = setup["group_det"] + np.einsum("gi,gij,gj->g", t, R, setup["group_n"])
    return np.bincount(setup["group_comp"], moved, minlength=setup["n"])


class VolumeRestoration:
    """The per-frame volume constraint of one region (made by :func:`volume_restoration`)."""

    def __init__(self, mesh: Mesh, idx, setup: dict):
        self.mesh = mesh
        self._idx = idx
        self._setup = setup
        #: how many Newton steps of the last :meth:`restore` were shortened by the bound
        self.n_capped = 0

    @property
    def vertices(self) -> np.ndarray:
        """(N,) int64: the vertices :meth:`restore` reads (those of the support's faces of
        the closed components), sorted."""
        if "vertices" not in self._setup:
            self._setup["vertices"] = np.unique(self.mesh.faces[self._setup["faces_s"]])
        return self._setup["vertices"]

    def restore(self, x, cols, factor, T) -> None:
        """Give each closed component its rest volume back inside the solve.

        ``x`` (V, 3) holds the solution; its rows ``cols`` (the factor's
        unknowns) move by ``A^-1 g_k lambda_k`` per component ``k``, ``A`` the
        normal matrix ``factor`` solves, ``g_k`` the weighted volume gradient,
        ``lambda_k`` from the linearised deficit (``params.deform.volume_steps`` Newton steps).
        Volumes are kept as six times the signed volume throughout.
        """
        setup = self._setup
        n = setup["n"]
        fs = self.mesh.faces[setup["faces_s"]]
        fcomp = setup["faces_s_comp"]
        solved, comp_of = setup["solved"], setup["comp_of"]
        rigid = _rigid_volumes(T, setup)
        self.n_capped = 0
        for _ in range(setup["steps"]):
            tri = x[fs]
            vol = rigid + np.bincount(fcomp, det3(tri[:, 0], tri[:, 1], tri[:, 2]),
                                      minlength=n)
            deficit = setup["target"] - vol
            if not np.any(deficit):
                return
            # d(6 V)/dx at each support vertex
            acc = setup["incidence"] @ cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            # where the surface got squeezed (the inside of a bend) there is no room to grow
            ratio = np.divide(np.linalg.norm(acc, axis=1), setup["g_rest"],
                              out=np.zeros(len(acc)), where=setup["g_rest"] > 0)
            ratio = np.clip(ratio, 0.0, 1.0)
            for _ in range(setup["squeeze_smoothing"]):
                ratio = setup["smooth"] @ ratio
            g = acc[solved]
            gw = g * (ratio[solved] ** setup["squeeze_power"])[:, None]
            for k in range(n):
                mine = (comp_of == k)[:, None]
                gk = np.where(mine, gw, 0.0)
                if not gk.any():
                    continue
                y = factor.solve(gk)
                rate = float(np.einsum("ij,ij->", np.where(mine, g, 0.0), y))
                if rate > 0:
                    step = (deficit[k] / rate) * y
                    # a safeguard (a tiny rate against the deficit would throw vertices):
                    # the step is shortened so that no vertex moves past its bound
                    move = float(np.linalg.norm(step, axis=1).max())
                    if move > setup["bound"]:
                        step *= setup["bound"] / move
                        self.n_capped += 1
                    x[cols] += step


def det3(a, b, c):
    """Row-wise ``a . (b x c)`` of (N, 3) arrays: six times a tetrahedron's signed volume."""
    return (a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1])
            + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2])
            + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]))


def closed_pieces(mesh: Mesh) -> np.ndarray:
    """(C,) bool: which connected pieces of the mesh are closed (no boundary edge), the
    only ones that enclose a volume."""
    closed = np.ones(mesh.n_components, dtype=bool)
    closed[mesh.face_components[(mesh.face_neighbors < 0).any(axis=1)]] = False
    return closed


def closed_faces(mesh: Mesh) -> np.ndarray:
    """(F',) int64: the faces of the mesh's closed pieces (:func:`closed_pieces`)."""
    return np.flatnonzero(closed_pieces(mesh)[mesh.face_components])


def piece_volumes(x, faces, piece=None, n_pieces: int = 1) -> np.ndarray:
    """(n_pieces,) float64: the signed volume each piece (``piece`` (F,) int64 of the
    (F, 3) ``faces``; None: one piece) encloses at the vertex positions ``x``."""
    t = x[faces]
    six = det3(t[:, 0], t[:, 1], t[:, 2])
    if piece is None:
        return np.array([six.sum() / 6.0])
    return np.bincount(piece, weights=six, minlength=n_pieces) / 6.0
