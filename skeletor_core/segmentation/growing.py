"""Multiple-region growing over triangles (5.4.2.3) and the boundary-angle term f2 (5.4.5).

The loop is the thesis' steps 2-5: a priority queue holds the candidate
triangles on the fronts of all regions at once, each with the metric value of
joining the region of the selected neighbour it was reached from; the globally
cheapest candidate is taken, joins that neighbour's region, and pushes its
unselected neighbours.  Everything static (the curvature and distance terms)
comes precomputed per neighbour pair and per face and region
(:mod:`.metric`), so the loop only adds numbers and evaluates ``f2``, the one
term that depends on the regions grown so far.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ..types import Mesh

__all__ = ["corner_angles", "vertex_angle_sums", "boundary_angle_cost", "grow_regions"]


def corner_angles(mesh: Mesh) -> np.ndarray:
    """(F, 3) float64: the interior angle of each face at each of its vertices (radians)."""
    tri = mesh.vertices[mesh.faces]
    out = np.zeros((mesh.n_faces, 3))
    for k in range(3):
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        out[:, k] = np.arctan2(cross, np.einsum("ij,ij->i", a, b))
    return out


def vertex_angle_sums(mesh: Mesh, angles: np.ndarray | None = None) -> np.ndarray:
    """(V,) float64: the total angle of the faces around each vertex (2 pi on a flat interior)."""
    if angles is None:
        angles = corner_angles(mesh)
    return np.bincount(mesh.faces.ravel(), weights=angles.ravel(), minlength=mesh.n_vertices)


def boundary_angle_cost(covered_fraction) -> np.ndarray:
    """``f2 = aug(cos theta)`` of Eq. 5.4.5 from the fraction of a vertex's angle a region covers.

    Reading of the thesis.  Figure 5-11 measures, at the vertex ``V`` the
    candidate changes, the angle of the region's boundary; "a large angle
    indicates that the boundary is not sharp" and the smallest cosine gets the
    highest priority.  Taken literally with the interior angle ``A`` in
    ``[0, 2 pi]``, ``cos A`` would rate a spike (``A`` small) and a filled
    notch (``A`` near ``2 pi``) alike, and would make closing a notch the
    *least* wanted step, which roughens boundaries instead of smoothing them.
    We therefore measure ``theta = A / 2``, half the region's interior angle
    at ``V`` after the candidate joins, with ``A`` taken as the fraction
    ``phi`` of ``V``'s total angle the region then covers (``A = 2 pi phi``,
    so that curved vertices work as flat ones).  Then:

    * a candidate that starts a spike (Figure 5-11.a, ``V`` new to the region,
      ``phi`` about 1/6) has ``cos theta`` near +0.87: expensive;
    * one that continues a straight boundary (``phi`` = 1/2) has cos 0;
    * one that fills a notch (Figure 5-11.b, c, ``phi`` towards 1) has cos
      towards -1: cheapest.

    So each front advances as a smooth wave, filling its notches before it
    grows new tips, and where two fronts compete for a triangle the one it
    smooths wins: smoother part boundaries, which is what the term is for.

    Parameters
    ----------
    covered_fraction : array_like
        ``phi`` in [0, 1] (clipped).

    Returns
    -------
    ndarray
        ``exp(cos(pi * phi))``, in ``[1/e, e]``.
    """
    phi = np.clip(np.asarray(covered_fraction, dtype=np.float64), 0.0, 1.0)
    return np.exp(np.cos(np.pi * phi))


def _angles(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """The corner angles and one over each vertex's angle sum (0 where it has none), cached
    on the mesh: a session grows regions over the same mesh after every stroke."""
    cached = mesh.__dict__.get("_growing_angles")
    if cached is None:
        ang = corner_angles(mesh)
        total = vertex_angle_sums(mesh, ang)
        inv_tot = np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)
        ang.setflags(write=False)
        inv_tot.setflags(write=False)
        cached = mesh.__dict__["_growing_angles"] = (ang, inv_tot)
    return cached


def grow_regions(mesh: Mesh, labels, indptr: np.ndarray, indices: np.ndarray,
                 pair_cost: np.ndarray, face_cost: np.ndarray, f2_weight: float = 0.0,
                 sources=None) -> np.ndarray:
    """Grow labelled regions over the unlabelled faces, cheapest candidate first.

    Parameters
    ----------
    mesh : Mesh
    labels : (F,) int64
        Region of each seed face, ``-1`` for faces still to be taken.
    indptr, indices : CSR face adjacency (:func:`.metric.face_adjacency`).
    pair_cost : (A,) float64
        Static cost of taking face ``q = indices[e]`` from its selected
        neighbour ``p`` (the entry's row), per CSR entry ``e``: the
        curvature-change (and, for Eq. 5.4.2, normal and length) terms, weighted.
    face_cost : (F, R) float64
        Static cost of face ``q`` joining region ``r``: the weighted bone
        distance and orientation terms.
    f2_weight : float
        Weight of the boundary-angle term (:func:`boundary_angle_cost`); 0
        leaves it out (Eq. 5.4.2).
    sources : (S,) int64, optional
        The labelled faces whose unlabelled neighbours start the queue; by
        default every labelled face (pass the faces next to the unlabelled
        ones to save time when most faces are labelled already).

    Returns
    -------
    (F,) int64
        Labels; faces that no region can reach (components without a seed)
        stay ``-1``.

    Notes
    -----
    The metric of a candidate is evaluated when it is pushed, that is, each
    time one of its edge neighbours joins a region; so a triangle whose
    neighbourhood changes is re-evaluated with its new boundary angle and the
    best (lowest) entry wins.  (Re-evaluating also when a triangle that only
    shares a vertex joins changed the PSB benchmark's error by less than
    0.001 and cost twice the time, so it is not done.)  The terms are not accumulated along a path
    (footnote 11: the regions' sources are their moving fronts), so the growth
    is a flooding: a region crosses an expensive band (a concave fold, faces
    far from its bone or facing away from it) only when nothing cheaper is left
    anywhere, and where two regions meet each triangle goes to the one that
    offers it the lower metric.
    """
    lab = np.asarray(labels, dtype=np.int64)
    nf = mesh.n_faces
    if lab.shape != (nf,):
        raise ValueError(f"labels must have shape ({nf},), got {lab.shape}")
    R = face_cost.shape[1] if face_cost.ndim == 2 else 0
    if face_cost.shape != (nf, R):
        raise ValueError(f"face_cost must have shape ({nf}, R), got {face_cost.shape}")
    if pair_cost.shape != indices.shape:
        raise ValueError(f"pair_cost must have shape {indices.shape}, got {pair_cost.shape}")

    use_f2 = f2_weight != 0.0
    # Scalar reads inside the loop go through plain lists (the labels, mutated
    # most) and memoryviews of the numpy arrays (which read and write Python
    # floats and ints as fast, without converting whole arrays up front: the
    # (F, R) costs would be most of the time of a short regrowth).  A heap
    # entry is (metric, q * R + r): the same order as (metric, q, r) since
    # 0 <= r < R, in one tuple of two.
    L = lab.tolist()
    L.append(-2)  # sentinel: index -1 (no neighbour) reads -2, never a region
    ptr = memoryview(np.ascontiguousarray(indptr, dtype=np.int64))
    nbr = memoryview(np.ascontiguousarray(indices, dtype=np.int64))
    pc = memoryview(np.ascontiguousarray(pair_cost, dtype=np.float64))
    fc = memoryview(np.ascontiguousarray(face_cost, dtype=np.float64).reshape(-1))
    heap = []
    push = heapq.heappush
    pop = heapq.heappop
    start = np.flatnonzero(lab >= 0) if sources is None else np.asarray(sources, np.int64)
    start = [p for p in start.tolist() if L[p] >= 0]

    if not use_f2:
        for p in start:
            r = L[p]
            for e in range(ptr[p], ptr[p + 1]):
                q = nbr[e]
                if L[q] < 0:
                    qr = q * R + r
                    push(heap, (pc[e] + fc[qr], qr))
        while heap:
            p, r = divmod(pop(heap)[1], R)
            if L[p] >= 0:
                continue
            L[p] = r
            for e in range(ptr[p], ptr[p + 1]):
                q = nbr[e]
                if L[q] < 0:
                    qr = q * R + r
                    push(heap, (pc[e] + fc[qr], qr))
        L.pop()
        return np.array(L, dtype=np.int64)

    ang, inv_tot = _angles(mesh)
    inv_tot = memoryview(inv_tot)
    fv = memoryview(np.ascontiguousarray(mesh.faces, dtype=np.int64).reshape(-1))
    fa = memoryview(ang.reshape(-1))
    fn = memoryview(np.ascontiguousarray(mesh.face_neighbors, dtype=np.int64).reshape(-1))
    # angle of region r's faces at vertex v, at index v * R + r (written in the loop)
    seeded = lab >= 0
    key = mesh.faces[seeded] * R + lab[seeded][:, None]
    covered = memoryview(np.bincount(key.ravel(), weights=ang[seeded].ravel(),
                                     minlength=mesh.n_vertices * R))
    w2 = float(f2_weight)
    cos, exp, pi = math.cos, math.exp, math.pi
    e_min = w2 * math.exp(-1.0)

    def f2(q: int, r: int) -> float:
        """w4 * f2 of candidate q joining region r (see boundary_angle_cost)."""
        b = 3 * q
        s0 = L[fn[b]] == r
        s1 = L[fn[b + 1]] == r
        s2 = L[fn[b + 2]] == r
        k = s0 + s1 + s2
        if k == 1:
            # Figure 5-11.a/b: the vertex opposite the shared edge (edge j is v_j v_j+1)
            local = 2 if s0 else (0 if s1 else 1)
        elif k == 2:
            # Figure 5-11.c: the common vertex of the two shared edges
            local = 2 if not s0 else (0 if not s1 else 1)
        elif k == 3:
            return e_min
        else:
            # reached across a non-manifold edge only: its least covered vertex
            local = min(range(3), key=lambda i: covered[fv[b + i] * R + r])
        v = fv[b + local]
        phi = (covered[v * R + r] + fa[b + local]) * inv_tot[v]
        if phi > 1.0:
            phi = 1.0
        return w2 * exp(cos(pi * phi))

    for p in start:
        r = L[p]
        for e in range(ptr[p], ptr[p + 1]):
            q = nbr[e]
            if L[q] < 0:
                qr = q * R + r
                push(heap, (pc[e] + fc[qr] + f2(q, r), qr))
    # the last push of a step and the next step's pop are one heappushpop (the
    # cheapest of the heap and that entry, as the push then the pop would give)
    pushpop = heapq.heappushpop
    item = pop(heap) if heap else None
    while item is not None:
        p, r = divmod(item[1], R)
        if L[p] >= 0:
            item = pop(heap) if heap else None
            continue
        L[p] = r
        b = 3 * p
        covered[fv[b] * R + r] += fa[b]
        covered[fv[b + 1] * R + r] += fa[b + 1]
        covered[fv[b + 2] * R + r] += fa[b + 2]
        last = None
        for e in range(ptr[p], ptr[p + 1]):
            q = nbr[e]
            if L[q] < 0:
                if last is not None:
                    push(heap, last)
                # f2 inlined: this is the hot loop
                b = 3 * q
                s0 = L[fn[b]] == r
                s1 = L[fn[b + 1]] == r
                s2 = L[fn[b + 2]] == r
                k = s0 + s1 + s2
                qr = q * R + r
                if k == 1:
                    b += 2 if s0 else (0 if s1 else 1)
                elif k == 2:
                    b += 2 if not s0 else (0 if not s1 else 1)
                else:
                    last = (pc[e] + fc[qr] + f2(q, r), qr)
                    continue
                v = fv[b]
                phi = (covered[v * R + r] + fa[b]) * inv_tot[v]
                if phi > 1.0:
                    phi = 1.0
                last = (pc[e] + fc[qr] + w2 * exp(cos(pi * phi)), qr)
        if last is not None:
            item = pushpop(heap, last)
        else:
            item = pop(heap) if heap else None
    L.pop()
    return np.array(L, dtype=np.int64)
