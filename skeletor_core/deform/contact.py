"""Contact at the inside of a bend: the crossing skin parted (not from the thesis).

At a large bend the flesh of the two sides of a joint is pressed into each
other: LBS and the Laplacian correction both let the skin beyond the joint
sink into the skin before it.  Implicit skinning (Vaillant et al. 2013) stops
each vertex where it meets the other side's surface and relaxes the skin
around it.  This step has two moves, tried in this order each round:

* the push: every pair of crossing triangles whose normals face each other
  gives each solved vertex of one that lies behind the other, over it and
  less than ``depth`` deep, a constraint: move out along the other's normal
  to ``push_offset`` in front of its plane (half of that when the other can
  move too); the smoothest correction of the solve's own energy that meets
  them all, ``u = A^-1 N lambda`` with ``(N^T A^-1 N) lambda = m`` (one solve
  with a right-hand side per pushed vertex, no new factor);
* the lay, where the push leaves no fewer pairs: only the triangles along
  the rim of a sunk patch cross the other side, the patch inside the rim is
  hidden in the other side's volume, and pushing the rim moves the rim.  The
  patch is every vertex that lies behind the nearest triangle of another
  side's skin (whose vertices were at least ``near`` times as far from it at
  rest as they are posed), facing it and less than ``depth`` deep, grown from
  the crossing triangles' vertices; each is laid on that skin, ``offset`` in
  front of it (half as far when the other side can move too: both give way
  and meet between), the skin of ``rings`` rings around it following (the
  smallest ``|L u|^2`` with the vertices beyond held: a small solve of its
  own), the patches of earlier rounds held where they were put.

A round that does not leave fewer crossing pairs (nor does half of it) is
undone and ends the step, so the step never adds pairs among the faces it
looks at.  Vertices that follow no turned joint are never moved: the still
side of a bend is the skin the moving side is laid on.  The lay may move the
limb beyond the region of interest (``movable``), whose faces the guard's
counter then counts.  The step runs where the correction is shown for good
(on the release of a drag, in the check and the export), not in the drag's
frames.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

from .intersections import PosedPairs

__all__ = ["ContactResponse", "closest_points_on_triangles"]


def closest_points_on_triangles(p, tri) -> np.ndarray:
    """(N, 3): the point of each triangle ``tri`` (N, 3, 3) closest to ``p`` (N, 3).

    Ericson, *Real-Time Collision Detection* (2005), 5.1.5, vectorised: the
    Voronoi region of ``p`` (a vertex, an edge or the inside) gives the point.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac = b - a, c - a
    d1 = np.einsum("ij,ij->i", ab, p - a)
    d2 = np.einsum("ij,ij->i", ac, p - a)
    d3 = np.einsum("ij,ij->i", ab, p - b)
    d4 = np.einsum("ij,ij->i", ac, p - b)
    d5 = np.einsum("ij,ij->i", ab, p - c)
    d6 = np.einsum("ij,ij->i", ac, p - c)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        s = np.where(denom != 0, vb / denom, 0.0)   # weight of b
        t = np.where(denom != 0, vc / denom, 0.0)   # weight of c
        # the edges, then the corners (Ericson's tests in reverse order: later wins)
        on = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        u = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        s, t = np.where(on, 1 - u, s), np.where(on, u, t)
        on = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        u = d2 / (d2 - d6)
        s, t = np.where(on, 0.0, s), np.where(on, u, t)
        on = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        u = d1 / (d1 - d3)
        s, t = np.where(on, u, s), np.where(on, 0.0, t)
        on = (d6 >= 0) & (d5 <= d6)
        s, t = np.where(on, 0.0, s), np.where(on, 1.0, t)
        on = (d3 >= 0) & (d4 <= d3)
        s, t = np.where(on, 1.0, s), np.where(on, 0.0, t)
        on = (d1 <= 0) & (d2 <= 0)
        s, t = np.where(on, 0.0, s), np.where(on, 0.0, t)
    s, t = np.nan_to_num(s), np.nan_to_num(t)
    return a + s[:, None] * ab + t[:, None] * ac


class ContactResponse:
    """The contact step of one factor's region.

    Parameters
    ----------
    rest : (V, 3) float64
        The rest mesh's vertices.
    faces : (F, 3) int64
    laplacian : (V, V) sparse matrix
        The mesh's Laplacian (the relaxation's energy).
    adjacency : (V, V) sparse matrix
    movable : (V,) bool
        The vertices the step may move, when they follow a turned joint (the
        solved ones and the limb beyond them within reach).
    among : (F,) bool
        The faces whose pairs are looked at (those with a movable vertex).
    offset : float
        How far in front of the other side's surface a laid vertex is put.
    depth : float
        A vertex deeper than this behind the other side is not moved (the
        pair is no contact of two surfaces but the other side of the limb).
    near : float
        The other side's triangles have no vertex within this distance of the
        vertex at rest (its own neighbourhood is no other side).
    rings : int
        Edge rings around the patch that follow it.
    rounds : int
        Rounds of find-the-patch-and-lay-it.
    """

    def __init__(self, rest, faces, laplacian, adjacency, movable, among, offset: float,
                 depth: float, near: float, rings: int, rounds: int, cols=None,
                 push_offset: float = 0.0, over: float = 1.5, max_pushed: int = 400):
        self.rest = np.asarray(rest, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.L = sparse.csr_matrix(laplacian)
        self.L_T = self.L.T.tocsr()
        self.adjacency = sparse.csr_matrix(adjacency)
        self.movable = np.asarray(movable, dtype=bool)
        self.among = np.asarray(among, dtype=bool)
        self.offset, self.depth, self.near = float(offset), float(depth), float(near)
        self.rings, self.rounds = int(rings), int(rounds)
        self.n_pushed = 0
        self.cols = np.zeros(0, dtype=np.int64) if cols is None else np.asarray(cols, np.int64)
        self.slot = np.full(len(self.rest), -1, dtype=np.int64)
        self.slot[self.cols] = np.arange(len(self.cols))
        self.push_offset, self.over, self.max_pushed = float(push_offset), float(over), \
            int(max_pushed)
        self.log = []

    def _inside(self, x, cand, normals, box_faces, tree, tri, fn, reach):
        """For the vertices ``cand``: which lie behind the other side (``inside``) and
        the unit normal and signed distance (< 0) of the triangle they lie behind, and
        whether that triangle can move."""
        f = self.faces
        lists = tree.query_ball_point(x[cand], reach)
        n = np.fromiter((len(a) for a in lists), dtype=np.int64, count=len(lists))
        vi = np.repeat(np.arange(len(cand)), n)
        fi = box_faces[np.fromiter((j for a in lists for j in a), dtype=np.int64,
                                   count=int(n.sum()))]
        v = cand[vi]
        p = closest_points_on_triangles(x[v], tri[fi])
        dist = np.linalg.norm(x[v] - p, axis=1)
        # the other side: its vertices were much farther from this one at rest than
        # they are now (its own skin, even across the limb, moved with it)
        d_rest = np.linalg.norm(self.rest[f[fi]] - self.rest[v][:, None], axis=2).min(axis=1)
        keep = d_rest > self.near * dist
        vi, fi, v, p, dist = vi[keep], fi[keep], v[keep], p[keep], dist[keep]
        # the nearest such triangle of each vertex, which must face it
        order = np.lexsort((dist, vi))
        first = order[np.r_[True, vi[order][1:] != vi[order][:-1]]] if len(order) else order
        vi, fi, v, p, dist = vi[first], fi[first], v[first], p[first], dist[first]
        facing = np.einsum("ij,ij->i", normals[v], fn[fi]) < 0
        vi, fi, v, p, dist = vi[facing], fi[facing], v[facing], p[facing], dist[facing]
        signed = np.einsum("ij,ij->i", x[v] - p, fn[fi])
        behind = (signed < 0) & (dist <= self.depth)
        inside = np.zeros(len(cand), dtype=bool)
        inside[vi[behind]] = True
        normal = np.zeros((len(cand), 3))
        normal[vi[behind]] = fn[fi[behind]]
        depth = np.zeros(len(cand))
        depth[vi[behind]] = signed[behind]
        face = np.full(len(cand), -1, dtype=np.int64)
        face[vi[behind]] = fi[behind]
        return inside, normal, depth, face

    def patch(self, x, pairs, mobile):
        """(vertices, moves (K, 3)): the overlapping patch of ``x`` grown from the crossing
        faces ``pairs``, and where each of its vertices moves to lie on the other side."""
        f = self.faces
        crossing = np.unique(pairs)
        tri = x[f]
        centre = tri.mean(axis=1)
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(fn, axis=1, keepdims=True)
        fn = np.divide(fn, norm, out=np.zeros_like(fn), where=norm > 0)
        # the other side's candidates: the faces near the crossing ones
        lo = tri[crossing].min(axis=(0, 1)) - 2 * self.depth
        hi = tri[crossing].max(axis=(0, 1)) + 2 * self.depth
        box_faces = np.flatnonzero(np.all((centre >= lo) & (centre <= hi), axis=1))
        size = float(np.linalg.norm(tri[box_faces] - centre[box_faces, None], axis=2).max())
        tree = cKDTree(centre[box_faces])
        # the vertex normals of the faces in the box
        normals = np.zeros_like(x)
        fb = f[box_faces]
        for k in range(3):
            np.add.at(normals, fb[:, k], fn[box_faces] * norm[box_faces])
        nn = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.divide(normals, nn, out=np.zeros_like(normals), where=nn > 0)
        # grown from the crossing faces' vertices over the vertices found inside
        tested = np.zeros(len(x), dtype=bool)
        inside = np.zeros(len(x), dtype=bool)
        moves = np.zeros((len(x), 3))
        front = np.unique(f[crossing])
        front = front[mobile[front]]
        adj = self.adjacency
        while len(front):
            tested[front] = True
            ins, normal, depth, face = self._inside(x, front, normals, box_faces, tree, tri,
                                                    fn, self.depth + size)
            got = front[ins]
            if not len(got):
                break
            half = mobile[f[face[ins]]].any(axis=1)
            need = (self.offset - depth[ins]) * np.where(half, 0.5, 1.0)
            inside[got] = True
            moves[got] = need[:, None] * normal[ins]
            hit = np.zeros(len(x))
            hit[got] = 1.0
            nxt = (adj @ hit) > 0
            front = np.flatnonzero(nxt & ~tested & mobile)
        got = np.flatnonzero(inside)
        return got, moves[got]

    def _push_constraints(self, x, pairs, mobile):
        """(slots, normals, moves): for each pushed solved vertex, its unit direction
        and how far along it the correction must move it."""
        f = self.faces
        order = np.unique(pairs)
        tri = x[f[order]]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
        where = np.searchsorted(order, pairs)
        slots_all, normals_all, moves_all = [], [], []
        movable = np.zeros(len(self.slot), dtype=bool)
        movable[self.cols] = mobile
        face_mobile = movable[f].any(axis=1)
        facing = np.einsum("ij,ij->i", n[where[:, 0]], n[where[:, 1]]) < 0
        for a, b in ((0, 1), (1, 0)):
            fa, fb = pairs[:, a], pairs[:, b]
            nb, pb = n[where[:, b]], x[f[fb, 0]]
            centre = x[f[fb]].mean(axis=1)
            size = np.linalg.norm(x[f[fb]] - centre[:, None], axis=2).max(axis=1)
            half = face_mobile[fb]
            for k in range(3):
                v = f[fa, k]
                d = np.einsum("ij,ij->i", x[v] - pb, nb)
                # only a vertex over the other triangle, not anywhere behind its plane
                lateral = np.linalg.norm(x[v] - centre - d[:, None] * nb, axis=1)
                push = movable[v] & facing & (d < 0) & (-d <= self.depth) & \
                    (lateral <= self.over * size)
                if not push.any():
                    continue
                need = (self.push_offset - d[push]) * np.where(half[push], 0.5, 1.0)
                slots_all.append(self.slot[v[push]])
                normals_all.append(nb[push])
                moves_all.append(need)
        if not slots_all:
            return None
        slots = np.concatenate(slots_all)
        normals = np.concatenate(normals_all)
        moves = np.concatenate(moves_all)
        # one constraint per vertex: its largest move
        order = np.lexsort((-moves, slots))
        slots, normals, moves = slots[order], normals[order], moves[order]
        first = np.r_[True, slots[1:] != slots[:-1]]
        slots, normals, moves = slots[first], normals[first], moves[first]
        if len(slots) > self.max_pushed:
            keep = np.argsort(-moves)[:self.max_pushed]
            slots, normals, moves = slots[keep], normals[keep], moves[keep]
        return slots, normals, moves

    def push(self, x, pairs, mobile, factor):
        """(V, 3) or None: the smoothest correction of the solve's energy (``factor``) that
        moves each solved vertex behind a crossing triangle out along its normal."""
        if factor is None or not len(self.cols):
            return None
        found = self._push_constraints(x, pairs, mobile[self.cols])
        if found is None:
            return None
        slots, normals, moves = found
        rhs = np.zeros((len(self.cols), len(slots)))
        rhs[slots, np.arange(len(slots))] = 1.0
        G = factor.solve(rhs)
        K = G[slots] * (normals @ normals.T)
        K[np.diag_indices_from(K)] += 1e-9 * float(np.trace(K)) / len(K)
        try:
            lam = np.linalg.solve(K, moves)
        except np.linalg.LinAlgError:
            return None
        uc = G @ (lam[:, None] * normals)
        uc[~mobile[self.cols] | (np.linalg.norm(uc, axis=1) < 0.01 * self.push_offset)] = 0.0
        u = np.zeros_like(x)
        u[self.cols] = uc
        return u

    def relax(self, pinned, moves, held, mobile):
        """(V, 3): ``moves`` at ``pinned``, zero at ``held`` and beyond ``rings`` rings of
        ``pinned``, and in between the smallest ``|L u|^2`` (the skin follows smoothly)."""
        n = len(self.rest)
        u = np.zeros((n, 3))
        u[pinned] = moves
        mask = np.zeros(n, dtype=bool)
        mask[pinned] = True
        grown = mask.copy()
        for _ in range(self.rings):
            grown |= (self.adjacency @ grown.astype(np.float64)) > 0
        free = np.flatnonzero(grown & ~mask & ~held & mobile)
        if not len(free):
            return u
        # the rows of L that see a free vertex
        cols = self.L_T[free]
        rows = np.unique(cols.indices)
        Lr = self.L[rows]
        LF = Lr[:, free]
        rhs = -(Lr @ u)
        M = (LF.T @ LF).tocsc()
        M = M + sparse.diags(np.full(len(free), 1e-12 * max(float(M.diagonal().max()), 1e-300)))
        u[free] = splu(M.tocsc()).solve(np.asarray(LF.T @ rhs))
        return u

    def apply(self, x, mobile, rest_keys=None, counter=None, factor=None) -> bool:
        """Lay the overlapping skin of ``x`` ((V, 3), in place) on the other side.

        Parameters
        ----------
        mobile : (V,) bool
            The vertices that may move in this pose (movable and following a turned
            joint).
        rest_keys : (P,) int64, optional
            Keys ``i * F + j`` of the rest mesh's own crossing pairs, left alone.
        counter : PosedPairs, optional
            The pair counter of this pose (the guard's, which then finds every pose
            the step counted already counted); at least the pairs with a face in
            ``among``.  A new one when omitted.
        factor : Factor, optional
            The solve's factor on ``cols``, for the push.

        Returns
        -------
        bool
            Whether any vertex was moved.
        """
        self.n_pushed = 0
        mobile = np.asarray(mobile, dtype=bool) & self.movable
        if not mobile.any():
            return False
        n_faces = len(self.faces)
        if counter is None:
            counter = PosedPairs(self.faces, self.among)
        among = self.among

        def crossing(v):
            p = counter(v.copy())
            p = p[among[p[:, 0]] | among[p[:, 1]]]
            if rest_keys is not None and len(p):
                p = p[~np.isin(p[:, 0] * n_faces + p[:, 1], rest_keys)]
            return p

        pairs = crossing(x)
        held = np.zeros(len(x), dtype=bool)
        self.log = []
        for _ in range(self.rounds):
            if not len(pairs):
                break
            done = False
            for move in ("push", "lay"):
                if move == "lay":
                    pinned, moves = self.patch(x, pairs, mobile)
                    if not len(pinned):
                        continue
                    u = self.relax(pinned, moves, held, mobile)
                else:
                    pinned = None
                    u = self.push(x, pairs, mobile & ~held, factor)
                    if u is None:
                        continue
                base = x.copy()
                for share in (1.0, 0.5):
                    x[:] = base + share * u
                    fewer = crossing(x)
                    if len(fewer) < len(pairs):
                        done = True
                        break
                self.log.append((move, len(pairs), len(fewer), done))
                if done:
                    pairs = fewer
                    if pinned is not None:
                        held[pinned] = True
                        self.n_pushed += len(pinned)
                    else:
                        self.n_pushed += 1
                    break
                x[:] = base
            if not done:
                break
        return self.n_pushed > 0
