"""Segment and open-end boundaries of the parts of a segmented mesh (6.2.2).

The thesis finds, for each part, the triangles that touch another part or an
open end, and groups them into boundaries ("a simple table look up and a
grouping operation").  Here the boundaries are the ordered vertex loops
between faces of different labels (or between a face and a hole), so that the
skeleton stage gets a loop to start its level sets from, a centre to put the
joint at, and a perimeter to drop small open ends by.

Representation
--------------
Each part's boundary edges form closed cycles (traced around the part, with
the part on the left where the mesh is consistently wound).  A cycle along
which the other side is one part ``q`` everywhere (or a hole everywhere) is a
*closed* boundary between the two.  Where three or more parts meet at a
vertex, the cycle of part ``p`` changes neighbour there: it is then cut at
those vertices into *open chains*, one per maximal run with the same
neighbour.  Every :class:`~skeletor_core.types.Boundary` is one closed loop or
one such chain:

* ``parts`` is ``(p, q)`` with ``p < q`` for a segment boundary, ``(p, -1)``
  for an open end (a hole, or the part of a hole that borders part ``p``);
* ``loop`` lists the vertices in order.  For a closed loop (``closed``) the
  last vertex connects back to the first along a mesh edge; for an open chain
  (``closed`` false) the loop is closed by the straight *chord* from its last
  vertex (a vertex where three parts meet, or the rim of a hole) back to its
  first;
* ``centre`` is the centre of the cut that closed polygon spans (its area
  centroid, :func:`loop_centre`), ``perimeter`` its length, chord included.

So there is exactly one centre for each stretch of boundary between a pair of
neighbouring parts, as the skeleton needs for the joint the two parts share:
on a T of three tubes, the chain between two arms runs over the junction from
one triple point to the other, and the centre of the cut it bounds with its
chord lies inside the junction, within a tube radius of the axes' meeting
point.  Two parts
meeting along several separate stretches (a torus cut in two, a hand whose
fingers touch the palm twice) give several boundaries with the same
``parts``.  Each edge between two parts belongs to exactly one boundary (the
chains are traced from the side of the smaller part index).

Non-manifold corners (a vertex where a part touches itself or another part
only at a point, as two squares of a chessboard do) are handled by pairing
the boundary edges at a vertex per *wedge*: the fan of the part's faces
around the vertex that connect through edges; a cycle therefore never jumps
across such a corner.
"""

from __future__ import annotations

import numpy as np

from ..types import Boundary, Mesh

__all__ = ["find_boundaries", "loop_centre"]


def loop_centre(vertices: np.ndarray, loop) -> tuple[np.ndarray, float]:
    """Centre and length of the closed polygon through ``loop``.

    The centre is the area centroid of the surface the polygon spans, taken as
    the fan of triangles from the mean of its vertices to each of its edges:
    the centre of the cross-section a joint sits in.  Unlike the mean of the
    vertices or the length-weighted centroid of the edges, it is not pulled
    towards stretches where the loop zigzags along the triangles, and for an
    open chain closed by its chord it lies inside the cut, not on the surface.
    A polygon spanning no area (two vertices, or all in a line) falls back to
    the length-weighted centroid of its edges.

    Parameters
    ----------
    vertices : (V, 3) float64
    loop : (L,) int64
        Vertex indices; the polygon closes from the last back to the first.

    Returns
    -------
    centre : (3,) float64
    perimeter : float
    """
    pts = vertices[np.asarray(loop, dtype=np.int64)]
    nxt = np.roll(pts, -1, axis=0)
    lengths = np.linalg.norm(nxt - pts, axis=1)
    total = float(lengths.sum())
    if total <= 0:
        return pts.mean(axis=0), 0.0
    hub = pts.mean(axis=0)
    areas = 0.5 * np.linalg.norm(np.cross(pts - hub, nxt - hub), axis=1)
    area = float(areas.sum())
    if area > 1e-12 * total * total:
        return (areas[:, None] * (hub + pts + nxt)).sum(axis=0) / (3.0 * area), total
    mids = 0.5 * (pts + nxt)
    return (lengths[:, None] * mids).sum(axis=0) / total, total


def find_boundaries(mesh: Mesh, face_labels) -> tuple:
    """Every segment and open-end boundary of a segmentation (6.2.2).

    Parameters
    ----------
    mesh : Mesh
    face_labels : (F,) int
        Part of each face, ``>= 0``.

    Returns
    -------
    tuple of Boundary
        Segment boundaries first (sorted by ``parts``), then open ends; see the
        module docstring for how closed loops and open chains are represented.

    Raises
    ------
    ValueError
        ``face_labels`` has the wrong shape or negative labels.
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    lab = np.asarray(face_labels)
    if lab.shape != (mesh.n_faces,):
        raise ValueError(f"face_labels must have shape ({mesh.n_faces},), got {lab.shape}")
    if (lab.size and not np.issubdtype(lab.dtype, np.integer)
            and not np.all(np.mod(lab, 1) == 0)):
        raise ValueError("face_labels must be integers")
    lab = lab.astype(np.int64)
    if lab.size and lab.min() < 0:
        raise ValueError(f"face_labels must be >= 0, found {int(lab.min())}")
    if mesh.n_faces == 0:
        return ()

    faces = mesh.faces
    nb = mesh.face_neighbors
    other = np.where(nb >= 0, lab[np.maximum(nb, 0)], -1)
    is_b = other != lab[:, None]  # half-edge (f, k): faces[f, k] -> faces[f, k + 1]
    bf, bk = np.nonzero(is_b)
    if len(bf) == 0:
        return ()
    u = faces[bf, bk]
    v = faces[bf, (bk + 1) % 3]
    part = lab[bf]
    oth = other[bf, bk]
    nb_edges = len(bf)

    # ends of boundary edges, grouped by (part, vertex): pair the two edges at each end
    end_edge = np.concatenate([np.arange(nb_edges), np.arange(nb_edges)])
    end_vert = np.concatenate([u, v])
    end_part = np.concatenate([part, part])
    key = end_part * mesh.n_vertices + end_vert
    order = np.argsort(key, kind="stable")
    skey = key[order]
    starts = np.flatnonzero(np.r_[True, skey[1:] != skey[:-1]])
    counts = np.diff(np.r_[starts, len(skey)])
    partner = {}  # (edge, vertex) -> the next edge through that vertex
    two = starts[counts == 2]
    e1 = end_edge[order[two]].tolist()
    e2 = end_edge[order[two + 1]].tolist()
    vv = end_vert[order[two]].tolist()
    for a, b, x in zip(e1, e2, vv):
        partner[(a, x)] = b
        partner[(b, x)] = a
    many = starts[counts > 2]
    if len(many):
        _pair_at_corners(mesh, lab, is_b, bf, bk, many, order, end_edge,
                         end_vert, end_part, partner)

    u_l, v_l, part_l, oth_l = u.tolist(), v.tolist(), part.tolist(), oth.tolist()
    visited = np.zeros(nb_edges, bool)
    out = []
    for e0 in range(nb_edges):
        if visited[e0]:
            continue
        # trace the cycle of part part_l[e0] through e0, in e0's direction
        edges = [e0]
        verts = [u_l[e0]]
        visited[e0] = True
        cur, at = e0, v_l[e0]
        closed = True
        while True:
            nxt = partner.get((cur, at))
            if nxt is None:
                closed = False
                break
            if nxt == e0:
                break
            if visited[nxt]:  # a malformed corner: stop rather than loop
                closed = False
                break
            visited[nxt] = True
            edges.append(nxt)
            verts.append(at)
            at = v_l[nxt] if u_l[nxt] == at else u_l[nxt]
            cur = nxt
        if not closed:
            # an unpaired end (a non-manifold edge): walk back from e0 the other way too
            last = at
            cur, at = e0, u_l[e0]
            back_e, back_v = [], []
            while True:
                nxt = partner.get((cur, at))
                if nxt is None or visited[nxt]:
                    break
                visited[nxt] = True
                at = v_l[nxt] if u_l[nxt] == at else u_l[nxt]
                back_e.append(nxt)
                back_v.append(at)
                cur = nxt
            edges = back_e[::-1] + edges
            verts = back_v[::-1] + verts + [last]
        p = part_l[e0]
        labels_run = [oth_l[e] for e in edges]
        if closed:
            out.extend(_split_cycle(mesh, p, verts, labels_run))
        else:
            out.extend(_split_chain(mesh, p, verts, labels_run))

    seg = sorted((b for b in out if b.kind == "segment"), key=lambda b: (b.parts, int(b.loop.min())))
    opn = sorted((b for b in out if b.kind == "open"), key=lambda b: (b.parts, int(b.loop.min())))
    return tuple(seg + opn)


def _make(mesh: Mesh, p: int, q: int, loop, closed: bool) -> Boundary:
    centre, perimeter = loop_centre(mesh.vertices, loop)
    if q < 0:
        return Boundary("open", (p, -1), np.asarray(loop, np.int64), centre, perimeter, closed)
    return Boundary("segment", (min(p, q), max(p, q)), np.asarray(loop, np.int64), centre,
                    perimeter, closed)


def _keep(p: int, q: int) -> bool:
    """Emit a run from part ``p``'s side: holes always, shared edges from the smaller part."""
    return q < 0 or p < q


def _split_cycle(mesh: Mesh, p: int, verts: list, others: list) -> list:
    """Boundaries of one closed cycle of part ``p`` (vertex i -> i+1 has neighbour others[i])."""
    m = len(others)
    if all(o == others[0] for o in others):
        return [_make(mesh, p, others[0], verts, True)] if _keep(p, others[0]) else []
    # rotate so that a change of neighbour happens before edge 0
    s = next(i for i in range(m) if others[i] != others[i - 1])
    verts = verts[s:] + verts[:s]
    others = others[s:] + others[:s]
    return _split_chain(mesh, p, verts + [verts[0]], others)


def _split_chain(mesh: Mesh, p: int, verts: list, others: list) -> list:
    """Boundaries of an open walk (``len(verts) == len(others) + 1``)."""
    out = []
    m = len(others)
    i = 0
    while i < m:
        j = i
        while j + 1 < m and others[j + 1] == others[i]:
            j += 1
        if _keep(p, others[i]):
            out.append(_make(mesh, p, others[i], verts[i:j + 2], False))
        i = j + 1
    return out


def _pair_at_corners(mesh, lab, is_b, bf, bk, many, order, end_edge,
                     end_vert, end_part, partner) -> None:
    """Pair boundary edges at vertices where a part's boundary passes more than once.

    The part's faces around the vertex split into wedges (fans connected
    through edges at the vertex with both faces in the part); each wedge is
    bounded by two boundary edges, which continue each other.
    """
    faces = mesh.faces
    nb = mesh.face_neighbors
    # boundary half-edge id by (face, local edge)
    he_id = -np.ones(faces.shape, np.int64)
    he_id[bf, bk] = np.arange(len(bf))
    # faces around each vertex
    vf_order = np.argsort(faces.ravel(), kind="stable")
    vf_sorted = faces.ravel()[vf_order]
    for s in many.tolist():
        x = int(end_vert[order[s]])
        p = int(end_part[order[s]])
        lo, hi = np.searchsorted(vf_sorted, [x, x + 1])
        around = vf_order[lo:hi] // 3
        around = [int(f) for f in around if lab[f] == p]
        parent = {f: f for f in around}

        def find(f, parent=parent):
            while parent[f] != f:
                parent[f] = parent[parent[f]]
                f = parent[f]
            return f

        ends = {}  # wedge root -> boundary edge ids at x
        for f in around:
            i = int(np.flatnonzero(faces[f] == x)[0])
            for k in (i, (i + 2) % 3):  # the two edges of f at x
                g = int(nb[f, k])
                if g >= 0 and g in parent and not is_b[f, k]:
                    ra, rb = find(f), find(g)
                    if ra != rb:
                        parent[ra] = rb
        for f in around:
            i = int(np.flatnonzero(faces[f] == x)[0])
            for k in (i, (i + 2) % 3):
                if is_b[f, k]:
                    ends.setdefault(find(f), []).append(int(he_id[f, k]))
        for ids in ends.values():
            for a, b in zip(ids[0::2], ids[1::2]):
                partner[(a, x)] = b
                partner[(b, x)] = a
