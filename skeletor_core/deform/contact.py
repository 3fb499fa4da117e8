"""Contact at the inside of a bend: the crossing skin pushed apart, smoothly (not from the thesis).

At a large bend the flesh of the two sides of a joint is pressed into each
other: LBS and the Laplacian correction both let the skin beyond the joint
sink into the skin before it, and triangles of the two cross.  Implicit
skinning (Vaillant et al. 2013) stops each vertex where it meets the other
side's surface and relaxes the skin around it; this step does the same from
the crossing triangles themselves, with the solve's own factor:

* every pair of crossing triangles whose normals face each other (two
  surfaces meeting, not a fold of one) gives each solved vertex of one that
  lies behind the other, over it and less than ``depth`` deep, a constraint:
  move out along the other's normal to ``offset`` in front of its plane (half
  of that when the other triangle can move too: both sides give way and meet
  halfway, as two fields of equal value do);
* the smoothest correction that meets all of them, in the solve's own energy
  ``u^T A u`` (``A = L^T L + w^2 S^T S``, so the anchors stay put), is
  ``u = A^-1 N lambda`` with ``(N^T A^-1 N) lambda = m``: one solve with a
  right-hand side per pushed vertex, no new factor.  The skin between the
  pushed vertices moves with them, which a push of the vertices alone does
  not do (the triangles between them still crossed the other side);
* a few such rounds, each on the pairs left; a round that does not leave
  fewer crossing pairs (nor does half of it) is undone, so the step never
  adds pairs among the faces it looks at.

Vertices that follow no turned joint are never moved.  The cost is one
intersection count of the region's faces and one solve of ``k`` right-hand
sides per round, so it runs where the correction is shown for good (on the
release of a drag, in the check and the export), not in the drag's frames.
"""

from __future__ import annotations

import numpy as np

from .intersections import PosedPairs

__all__ = ["ContactResponse"]


class ContactResponse:
    """The contact step of one factor's region.

    Parameters
    ----------
    faces : (F, 3) int64
    cols : (U,) int64
        The solved vertices (the only ones the step moves).
    n_vertices : int
    among : (F,) bool
        The faces whose pairs are looked at (those with a solved vertex).
    offset : float
        How far in front of the other triangle's plane a pushed vertex is put.
    depth : float
        A vertex deeper than this behind the other triangle is not pushed (the pair
        is no contact of two surfaces but a fold, or the other side of the limb).
    over : float
        A vertex is pushed only where it lies over the other triangle: within this
        many of that triangle's radii of its centre, along its plane.
    rounds : int
        Rounds of find-pairs-and-push.
    max_pushed : int
        The largest number of vertices pushed in one round (the most deeply behind
        first): each costs one right-hand side of the solve.
    """

    def __init__(self, faces, cols, n_vertices: int, among, offset: float, depth: float,
                 over: float, rounds: int, max_pushed: int = 400):
        self.faces = np.asarray(faces, dtype=np.int64)
        self.cols = np.asarray(cols, dtype=np.int64)
        self.slot = np.full(n_vertices, -1, dtype=np.int64)
        self.slot[self.cols] = np.arange(len(self.cols))
        self.among = np.asarray(among, dtype=bool)
        self.offset, self.depth, self.over = float(offset), float(depth), float(over)
        self.rounds, self.max_pushed = int(rounds), int(max_pushed)
        self.n_pushed = 0

    def constraints(self, x, pairs, mobile):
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
                need = (self.offset - d[push]) * np.where(half[push], 0.5, 1.0)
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

    def apply(self, x, factor, still, rest_keys=None, counter=None) -> bool:
        """Push the crossing skin of ``x`` ((V, 3), in place) apart.

        Parameters
        ----------
        factor : Factor
            The solve's factor (of ``A`` on the solved vertices).
        still : (U,) bool
            Solved vertices that must not move (they follow no turned joint).
        rest_keys : (P,) int64, optional
            Keys ``i * F + j`` of the rest mesh's own crossing pairs, left alone.
        counter : PosedPairs, optional
            The pair counter of this pose (the guard's, which then finds every pose
            the step counted already counted); at least the pairs with a face in
            ``among``.  A new one when omitted.

        Returns
        -------
        bool
            Whether any vertex was pushed.
        """
        self.n_pushed = 0
        if not len(self.cols):
            return False
        mobile = ~np.asarray(still, dtype=bool)
        n_faces = len(self.faces)

        # counted in full once, then only where a round moved a face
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
        for _ in range(self.rounds):
            if not len(pairs):
                break
            found = self.constraints(x, pairs, mobile)
            if found is None:
                break
            slots, normals, moves = found
            rhs = np.zeros((len(self.cols), len(slots)))
            rhs[slots, np.arange(len(slots))] = 1.0
            G = factor.solve(rhs)                                   # (U, k): A^-1 e_i
            K = G[slots] * (normals @ normals.T)
            K[np.diag_indices_from(K)] += 1e-9 * float(np.trace(K)) / len(K)
            try:
                lam = np.linalg.solve(K, moves)
            except np.linalg.LinAlgError:
                break
            u = G @ (lam[:, None] * normals)
            # the push fades away from the contact; what is left of it below a hundredth
            # of the offset is dropped, so that the recount is local
            u[~mobile | (np.linalg.norm(u, axis=1) < 0.01 * self.offset)] = 0.0
            # a round is kept only when it leaves fewer crossing pairs (else half of it)
            base = x[self.cols].copy()
            for share in (1.0, 0.5):
                x[self.cols] = base + share * u
                fewer = crossing(x)
                if len(fewer) < len(pairs):
                    break
            else:
                x[self.cols] = base
                break
            pairs = fewer
            self.n_pushed += len(slots)
        return self.n_pushed > 0
