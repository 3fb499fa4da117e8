"""Points against a closed surface: inside tests, depth, first hits, moving inside.

The skeleton stage keeps its joints and bone nodes inside the mesh (6.2.3)
and measures lengths in *local radii*, a point's depth below the surface
(its distance to the nearest vertex); the skinning and the joint edits use
the same measures.  A mesh of several pieces (a game asset's limbs, clothes
and accessories modelled apart and sunk into each other) is the union of
their solids: inside any piece is inside, and the surface of a piece within
a closed other piece is no skin (:func:`skin_hits`, :func:`skin_vertices`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..params import SURFACE
from .rays import ray_engine

__all__ = [
    "centre_in_sections",
    "closed_pieces",
    "centred_in_section",
    "depth",
    "first_hit",
    "mesh_frame",
    "move_inside",
    "PieceCrossings",
    "piece_crossings",
    "points_inside",
    "section_radii",
    "skin_hits",
    "skin_vertices",
    "surface_distance",
    "surface_hits",
    "vertex_components",
    "vertex_tree",
]

# Seven generic ray directions for the parity vote, spread evenly over the sphere
# (a Fibonacci lattice, tilted off its poles), taken in the mesh's own frame
# (:func:`mesh_frame`) so that they turn with the model.  None lies along a frame
# axis, so rays rarely graze the edges of a mesh built along its own axes; seven
# votes, not three, settle the points where a ray or two leaves through a hole.
_Z = 1.0 - 2.0 * (np.arange(7) + 0.5) / 7
_TURN = np.pi * (1.0 + 5 ** 0.5) * (np.arange(7) + 0.5)
_DIRECTIONS = np.stack([np.sqrt(1.0 - _Z ** 2) * np.cos(_TURN),
                        np.sqrt(1.0 - _Z ** 2) * np.sin(_TURN), _Z], axis=1)
_DIRECTIONS = _DIRECTIONS + np.array([0.0123, -0.0217, 0.0311])
_DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)
del _Z, _TURN

# hits of one piece along one ray closer than this (a fraction of the mesh's size) are
# one crossing: a ray through an edge or a vertex, reported once per face there.  A
# numerical constant, not a parameter: it tells apart distances that differ only by
# rounding, not shapes (params.SurfaceParams.touch_gap says when two pieces touch)
_SAME_CROSSING = 1e-9

# the most pieces whose faces one ray engine of skin_vertices holds (_PieceGroups): a
# ray crosses at most these besides the one it tests, and each engine's own cost (its
# build, a call) is shared by as many.  A constant of the work, not of the shapes: the
# answers do not depend on it
_GROUP = 32

# about the most vertices near closed boxes that skin_vertices lists at once after its
# first pass (:func:`_in_closed_boxes`, boxes largest first): a vertex found inside a
# box stops testing the boxes of the next chunks.  A constant of the work (it bounds the
# memory), not of the shapes: the answers do not depend on it, nor on _SPLIT
_PAIRS = 1 << 20
# a chunk whose vertices lie in more boxes than this each, on average, is tested in two
# rounds: each vertex's likeliest box first, its others only if that one does not hold it
_SPLIT = 4

# fractions of the way to a target tried, in order, when sliding a point inside
_SLIDE = (0.1, 0.25, 0.5, 0.75, 1.0)


def vertex_tree(mesh):
    """The k-d tree of the mesh's vertices, built once per mesh and cached on it."""
    tree = mesh.__dict__.get("_vertex_tree")
    if tree is None:
        from scipy.spatial import cKDTree

        tree = cKDTree(mesh.vertices)
        mesh.__dict__["_vertex_tree"] = tree
    return tree


def mesh_frame(mesh) -> np.ndarray:
    """(3, 3) float64: the mesh's own right-handed frame, one unit axis a row.

    The principal axes of its surface (area-weighted face centroids), the
    longest first.  Each axis points to the side where the surface's third
    moment along it is positive (the head's side of a body, not its feet'); the
    axis of the weakest third moment (a mirror-symmetric model's side to side,
    where that moment is zero up to rounding) takes the sign that makes the frame
    right-handed.  Turning, moving or scaling the mesh turns its frame with it,
    so ray directions taken in this frame give the same answers on a turned
    model.  Computed once per mesh and cached on it.
    """
    frame = mesh.__dict__.get("_mesh_frame")
    if frame is not None:
        return frame
    frame = np.eye(3)
    if mesh.n_faces:
        w = np.asarray(mesh.face_areas, dtype=np.float64)
        c = np.asarray(mesh.face_centroids, dtype=np.float64)
        if w.sum() <= 0:
            w = np.ones(len(c))
        w = w / w.sum()
        x = c - w @ c
        cov = (x * w[:, None]).T @ x
        _, vec = np.linalg.eigh(cov)
        axes = vec[:, ::-1].T.copy()  # longest axis first
        third = ((x @ axes.T) ** 3 * w[:, None]).sum(axis=0)
        axes[third < 0] *= -1.0
        if np.linalg.det(axes) < 0:
            axes[int(np.argmin(np.abs(third)))] *= -1.0
        frame = axes
    frame.setflags(write=False)
    mesh.__dict__["_mesh_frame"] = frame
    return frame


def depth(mesh, points):
    """Distance of each point to the nearest skin vertex: its local radius inside a limb.

    The skin vertices are those of the solid the mesh's pieces make
    (:func:`skin_vertices`): the surface of a piece sunk into another (an arm
    into a torso) is no skin, and a point beside it is no less deep.
    ``(N,)`` float64 for ``(N, 3)`` points, a float for one ``(3,)`` point.
    """
    tree = mesh.__dict__.get("_skin_tree")
    if tree is None:
        skin = skin_vertices(mesh)
        if skin.all():
            tree = vertex_tree(mesh)
        else:
            from scipy.spatial import cKDTree

            tree = cKDTree(mesh.vertices[skin])
        mesh.__dict__["_skin_tree"] = tree
    return tree.query(np.asarray(points, dtype=np.float64))[0]


def skin_vertices(mesh) -> np.ndarray:
    """(V,) bool: the vertices on the skin of the solid that the mesh's pieces make.

    A vertex inside a closed piece other than its own (by the parity vote of
    :func:`points_inside`, counting that piece's crossings alone) lies under
    the skin: a limb piece's end sunk into a torso, an eyeball in a head.
    Only the closed pieces whose bounding box holds a vertex are tested, each
    against its own surface and a few pieces apart from it, not the whole mesh
    (:class:`_PieceGroups`).  Each vertex tests first the likeliest of them
    (:func:`_likeliest_pieces`), and the others only if that one does not hold
    it, so the work grows with the vertices, and the boxes holding the vertices
    on the skin, not with every surface a ray crosses on its way out of a heap
    of pieces.  Cached on the mesh.
    """
    got = mesh.__dict__.get("_skin_vertices")
    if got is not None:
        return got
    skin = np.ones(mesh.n_vertices, dtype=bool)
    closed = closed_pieces(mesh) if mesh.n_components > 1 else np.zeros(1, dtype=bool)
    if closed.any():
        vc = vertex_components(mesh)
        lo, hi = _piece_boxes(mesh)
        point, piece = _likeliest_pieces(mesh, closed, vc, lo, hi)
        groups = None
        if len(point):
            groups = _PieceGroups(mesh, vc[point], piece, lo, hi)
            skin[point[_inside(mesh, groups, point, piece)]] = False
        # every other piece whose box holds a vertex not inside its likeliest
        first = np.full(mesh.n_vertices, -1, dtype=np.int64)
        first[point] = piece
        _in_closed_boxes(mesh, closed, vc, lo, hi, skin, first, groups)
    mesh.__dict__["_skin_vertices"] = skin
    return skin


def _piece_boxes(mesh) -> tuple:
    """``(lo, hi)``: (C, 3) float64, every piece's bounding box, from one pass over
    the faces sorted by piece."""
    comp = mesh.face_components
    order = np.argsort(comp, kind="stable")
    corners = mesh.vertices[mesh.faces[order]]
    starts = np.r_[0, np.flatnonzero(np.diff(comp[order])) + 1]
    lo = np.full((mesh.n_components, 3), np.inf)
    hi = np.full((mesh.n_components, 3), -np.inf)
    which = comp[order][starts]
    lo[which] = np.minimum.reduceat(corners.min(axis=1), starts)
    hi[which] = np.maximum.reduceat(corners.max(axis=1), starts)
    return lo, hi


def _likeliest_pieces(mesh, closed, vc, lo, hi, near: int = 4) -> tuple:
    """``(point, piece)`` int64 index arrays: for each vertex, of the ``near`` closed
    pieces whose boxes' centres lie nearest to it, the one whose box's inscribed
    ellipsoid holds it most deeply (not its own piece, and its box holding the
    vertex); vertices with none are left out.  One k-d query per vertex, however
    many boxes hold it."""
    from scipy.spatial import cKDTree

    which = np.flatnonzero(closed)
    centre, half = 0.5 * (lo + hi)[which], np.maximum(0.5 * (hi - lo)[which], 1e-300)
    k = min(near, len(which))
    points, pieces = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    tree = cKDTree(centre)
    # no box farther than its half diagonal from its centre holds a vertex
    reach = float(np.linalg.norm(half, axis=1).max()) * (1 + 1e-9)
    # a missing neighbour (none that near) reads the sentinel box, which holds nothing
    lo_, hi_ = np.vstack([lo[which], [np.inf] * 3]), np.vstack([hi[which], [-np.inf] * 3])
    which_, centre_ = np.r_[which, -1], np.vstack([centre, [0.0] * 3])
    half_ = np.vstack([half, [1.0] * 3])
    step = 65536
    for start in range(0, mesh.n_vertices, step):
        x = mesh.vertices[start:start + step]
        nb = tree.query(x, k, distance_upper_bound=reach)[1].reshape(len(x), k)
        y = x[:, None, :]
        holds = np.all((y >= lo_[nb]) & (y <= hi_[nb]), axis=2)
        holds &= which_[nb] != vc[start:start + step, None]
        # below 1 inside the box's inscribed ellipsoid, 0 at its centre
        depth = (((y - centre_[nb]) / half_[nb]) ** 2).sum(axis=2)
        depth[~holds] = np.inf
        j = np.argmin(depth, axis=1)
        got = np.flatnonzero(np.isfinite(depth[np.arange(len(x)), j]))
        points.append(start + got)
        pieces.append(which[nb[got, j[got]]])
    return np.concatenate(points), np.concatenate(pieces)


def _in_closed_boxes(mesh, closed, vc, lo, hi, skin, first, groups) -> None:
    """Marks off ``skin`` ((V,) bool, in place) each of its vertices inside a closed
    piece, not its own nor ``first`` ((V,) int64, the piece it tested already), whose
    bounding box holds it.  A piece of ``groups`` (the first pass's, or None) is
    tested in its group's engine, the others in groups of their own.

    The boxes go largest first, in chunks that list about ``_PAIRS`` vertices near
    them (a count of the k-d tree's balls first, no list); in each, a vertex tests first
    the box whose inscribed ellipsoid holds it most deeply, the others only if that
    one does not hold it, and a vertex found inside tests no more boxes: one inside
    answer is all a vertex needs.  So a vertex of shell k of n nested shells tests
    the outermost and stops, not the n - k around it.  The vertices near each box
    come from a ball query of a k-d tree of the vertices still on the skin, built
    again when half of them have gone under it; so the work grows with the vertices
    and the boxes holding the skin's vertices, not with pieces times vertices."""
    from scipy.spatial import cKDTree

    which = np.flatnonzero(closed)
    which = which[np.argsort(-np.linalg.norm(hi - lo, axis=1)[which], kind="stable")]
    centre, half = 0.5 * (lo + hi), np.maximum(0.5 * (hi - lo), 1e-300)
    known = np.full(mesh.n_components, -1) if groups is None else groups.group
    axes, low, high = _piece_frames(mesh, vc)
    # balls covering each box in its piece's frame: a run of them along a long one
    ext = (high - low)[which]
    side = np.sort(ext, axis=1)
    runs = np.clip(np.ceil(side[:, 2] / np.maximum(side[:, 1], 1e-300)), 1, 64).astype(np.int64)
    owner = np.repeat(np.arange(len(which)), runs)
    first_ball = np.r_[0, np.cumsum(runs)]
    long = np.argmax(ext, axis=1)[owner]
    local = 0.5 * (low + high)[which][owner]
    step = ext[owner, long] / runs[owner]
    nth = np.arange(len(owner)) - first_ball[owner]
    local[np.arange(len(owner)), long] = low[which][owner, long] + (nth + 0.5) * step
    ball = np.einsum("bji,bj->bi", axes[which][owner], local)
    cut = ext[owner].copy()
    cut[np.arange(len(owner)), long] = step
    reach = 0.5 * np.linalg.norm(cut, axis=1) * (1 + 1e-9)
    ids, tree, start = np.zeros(0, dtype=np.int64), None, 0
    while start < len(which):
        alive = np.flatnonzero(skin) if tree is None else ids[skin[ids]]
        if len(alive) == 0:
            return
        if tree is None or 2 * len(alive) < len(ids):
            ids, tree = alive, (vertex_tree(mesh) if len(alive) == mesh.n_vertices
                                else cKDTree(mesh.vertices[alive]))
            b = slice(first_ball[start], None)
            count = np.add.reduceat(tree.query_ball_point(ball[b], reach[b],
                                                          return_length=True),
                                    first_ball[start:-1] - first_ball[start])
            count, at = np.r_[0, np.cumsum(count)], start
        # as many boxes as list at most about _PAIRS vertices, one at least
        end = max(int(np.searchsorted(count, count[start - at] + _PAIRS, side="right")) - 1,
                  start - at + 1) + at
        boxes = which[start:end]
        b = slice(first_ball[start], first_ball[end])
        near = tree.query_ball_point(ball[b], reach[b])
        cuts = first_ball[start:end + 1] - first_ball[start]
        start = end
        point, piece = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        for c, i, j in zip(boxes, cuts[:-1], cuts[1:]):
            got = (np.asarray(near[i], dtype=np.int64) if j == i + 1 else
                   np.unique(np.concatenate([np.asarray(g, dtype=np.int64)
                                             for g in near[i:j]])))
            if len(got) == 0:
                continue
            got = ids[got]
            x = mesh.vertices[got]
            keep = (skin[got] & (vc[got] != c) & (first[got] != c)
                    & np.all((x >= lo[c]) & (x <= hi[c]), axis=1))
            got, y = got[keep], x[keep] @ axes[c].T
            got = got[np.all((y >= low[c]) & (y <= high[c]), axis=1)]
            point.append(got)
            piece.append(np.full(len(got), c, dtype=np.int64))
        point, piece = np.concatenate(point), np.concatenate(piece)
        if len(point) == 0:
            continue
        # below 1 inside the box's inscribed ellipsoid, 0 at its centre
        deep = (((mesh.vertices[point] - centre[piece]) / half[piece]) ** 2).sum(axis=1)
        order = np.lexsort((piece, deep, point))
        point, piece = point[order], piece[order]
        lead = np.r_[True, point[1:] != point[:-1]]
        if len(point) <= _SPLIT * lead.sum():  # few boxes a vertex: all in one round
            lead[:] = True
        for round_ in (lead, ~lead):
            round_ = round_ & skin[point]
            if round_.any():
                old = round_ & (known[piece] >= 0)
                for take, by in ((old, None), (round_ & ~old, _PieceGroups)):
                    if take.any():
                        p, q = point[take], piece[take]
                        by = groups if by is None else by(mesh, vc[p], q, lo, hi)
                        skin[p[_inside(mesh, by, p, q)]] = False


def _piece_frames(mesh, vc) -> tuple:
    """``(axes, low, high)``: (C, 3, 3) float64, each piece's principal axes (of its
    vertices), and (C, 3) float64, the range of its vertices along them, widened by
    1e-9 of its size: its box in its own frame.  A point inside a closed piece lies
    in its convex hull, so within this box too; a long thin piece lying across the
    axes (a tube on a diagonal) has a thin box of its own where its axis-aligned
    box spans it all."""
    nc = mesh.n_components
    order = np.argsort(vc, kind="stable")
    x = mesh.vertices[order]
    starts = np.r_[0, np.flatnonzero(np.diff(vc[order])) + 1]
    which = vc[order][starts]
    count = np.diff(np.r_[starts, len(x)])
    mean = np.zeros((nc, 3))
    mean[which] = np.add.reduceat(x, starts) / count[:, None]
    d = x - mean[vc[order]]
    cov = np.zeros((nc, 3, 3))
    cov[which] = np.add.reduceat(d[:, :, None] * d[:, None, :], starts)
    axes = np.linalg.eigh(cov)[1].transpose(0, 2, 1)
    y = np.einsum("vij,vj->vi", axes[vc[order]], x)
    low = np.full((nc, 3), np.inf)
    high = np.full((nc, 3), -np.inf)
    low[which] = np.minimum.reduceat(y, starts)
    high[which] = np.maximum.reduceat(y, starts)
    pad = 1e-9 * np.linalg.norm(high - low, axis=1, keepdims=True)
    return axes, low - pad, high + pad


def _inside(mesh, groups, point, piece) -> np.ndarray:
    """(P,) bool: whether each pair's vertex lies inside its piece, by the majority
    parity vote of :func:`points_inside` over that piece's crossings alone, one
    group's pieces at a time (:class:`_PieceGroups`): the seven rays of a vertex
    serve all its pairs with pieces of the group."""
    out = np.zeros(len(point), dtype=bool)
    k = len(_DIRECTIONS)
    nc = mesh.n_components
    dirs = _DIRECTIONS @ mesh_frame(mesh)
    pairs = np.argsort(groups.group[piece], kind="stable")
    group = groups.group[piece[pairs]]
    starts = np.r_[0, np.flatnonzero(np.diff(group)) + 1, len(pairs)]
    for a, b in itertools.pairwise(starts):
        todo = pairs[a:b]
        verts, at = np.unique(point[todo], return_inverse=True)
        engine, face_piece = groups.engine(int(group[a]))
        origins = np.repeat(mesh.vertices[verts], k, axis=0)
        tri, ray = engine.intersects_id(origins, np.tile(dirs, (len(verts), 1)),
                                        multiple_hits=True)[:2]
        cross = piece_crossings(ray, face_piece[np.asarray(tri, dtype=np.int64)])
        # votes per (vertex, piece)
        key, votes = np.unique(cross.ray[cross.odd] // k * nc + cross.piece[cross.odd],
                               return_counts=True)
        held = key[2 * votes > k]
        want = at * nc + piece[todo]
        i = np.minimum(np.searchsorted(held, want), max(len(held) - 1, 0))
        out[todo] = (held[i] == want) if len(held) else False
    return out


class _PieceGroups:
    """The closed pieces that ``(own, piece)`` pairs test (a vertex's own piece, the
    piece it tests) in groups, each with one ray engine of its pieces' faces.

    Only the pieces tested are grouped: a piece no vertex tests is in no engine,
    so the shells around a vertex's tested shell are not crossed by its rays
    unless they are tested too.  Two pieces share a group only if neither's box
    holds a vertex of the other that tests it (a greedy colouring of the graph of
    the pairs), and a group holds at most ``_GROUP`` pieces, near each other (runs of one colour
    along a Morton curve of the boxes' centres).  So a ray from a vertex crosses,
    besides the piece it tests, at most that many pieces apart from it, however
    many the mesh has: a heap of n pieces that each overlap k others costs rays
    in proportion to its vertices, not to the n pieces a ray crosses on its way
    out of it."""

    def __init__(self, mesh, own, piece, lo, hi):
        nc = mesh.n_components
        tested = np.unique(piece)
        a, b = np.r_[own, piece], np.r_[piece, own]
        keep = a != b
        a, b = a[keep], b[keep]
        edge = np.unique(a * nc + b)
        a, b = edge // nc, edge % nc
        starts = np.searchsorted(a, np.arange(nc + 1))
        colour = np.full(nc, -1, dtype=np.int64)
        for c in tested.tolist():
            used = colour[b[starts[c]:starts[c + 1]]]
            free = np.ones(len(used) + 2, dtype=bool)
            free[used[(used >= 0) & (used < len(free))]] = False
            colour[c] = int(np.argmax(free))
        # runs of at most _GROUP pieces of one colour along a Morton curve
        centre = 0.5 * (lo + hi)[tested]
        span = np.maximum(centre.max(axis=0) - centre.min(axis=0), 1e-300)
        cell = np.minimum((centre - centre.min(axis=0)) / span * 1024, 1023).astype(np.int64)
        code = np.zeros(len(tested), dtype=np.int64)
        for bit in range(10):
            for axis in range(3):
                code |= ((cell[:, axis] >> bit) & 1) << (3 * bit + axis)
        order = np.lexsort((code, colour[tested]))
        run = np.ones(len(order), dtype=bool)
        run[1:] = colour[tested][order][1:] != colour[tested][order][:-1]
        at = np.arange(len(order))
        rank = at - np.maximum.accumulate(np.where(run, at, 0))
        group = np.full(nc, -1, dtype=np.int64)
        group[tested[order]] = np.cumsum(run | (rank % _GROUP == 0)) - 1
        #: (C,) int64: each piece's group, -1 for a piece that is not closed
        self.group = group
        self.mesh = mesh
        face_group = group[mesh.face_components]
        self._faces = np.argsort(face_group, kind="stable")
        self._starts = np.searchsorted(face_group[self._faces], np.arange(group.max() + 2))
        self._engines = {}

    def engine(self, group: int):
        """``(engine, piece)``: the group's ray engine (of a mesh of its pieces' faces
        alone) and the piece of each of its faces, built on first use."""
        got = self._engines.get(group)
        if got is None:
            from ..types import Mesh

            mine = self._faces[self._starts[group]:self._starts[group + 1]]
            used, local = np.unique(self.mesh.faces[mine], return_inverse=True)
            got = (ray_engine(Mesh(self.mesh.vertices[used], local.reshape(-1, 3))),
                   self.mesh.face_components[mine])
            self._engines[group] = got
        return got


def surface_distance(mesh, points, reach) -> np.ndarray:
    """(N,) float64: each point's exact distance to the mesh's surface, or inf beyond
    ``reach`` ((N,) float64, per point).

    A face within ``reach`` of a point has every corner within ``reach`` plus its
    longest edge of it, so only the faces at the vertices that near are measured.
    """
    from trimesh.triangles import closest_point as on_triangles

    out = np.full(len(points), np.inf)
    if mesh.n_faces == 0:
        return out
    tri = mesh.vertices[mesh.faces]
    longest = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max())
    tree = vertex_tree(mesh)
    for i, (p, r) in enumerate(zip(points, reach)):
        near = np.zeros(mesh.n_vertices, dtype=bool)
        near[tree.query_ball_point(p, float(r) + longest)] = True
        faces = np.flatnonzero(near[mesh.faces].any(axis=1))
        if len(faces):
            q = on_triangles(tri[faces], np.repeat(p[None], len(faces), axis=0))
            d = float(np.linalg.norm(q - p, axis=1).min())
            out[i] = d if d <= r else np.inf
    return out


def vertex_components(mesh) -> np.ndarray:
    """(V,) int64: the connected component of each vertex (-1 for a vertex on no face)."""
    vc = np.full(mesh.n_vertices, -1, dtype=np.int64)
    vc[mesh.faces.ravel()] = np.repeat(mesh.face_components, 3)
    return vc


def points_inside(mesh, points) -> np.ndarray:
    """Which points lie inside the mesh: majority vote of ray-crossing parity.

    Each point casts seven rays in generic directions of the mesh's own frame
    (:func:`mesh_frame`: the answer does not change when the model turns or
    scales) and counts the surface crossings (every layer, with the mesh's ray
    engine, Embree when available); an odd count means inside, and on a mesh
    of several pieces an odd count of any one piece (their solids' union: an
    arm sunk into a torso).  Four votes of
    seven decide, which keeps the answer right on meshes with holes (RigNet
    models, scans) where a ray or two may leak through a gap.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64

    Returns
    -------
    (N,) bool
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if n == 0 or mesh.n_faces == 0:
        return np.zeros(n, dtype=bool)
    origins = np.repeat(pts, len(_DIRECTIONS), axis=0)
    dirs = np.tile(_DIRECTIONS @ mesh_frame(mesh), (n, 1))
    tri, ray = ray_engine(mesh).intersects_id(origins, dirs, multiple_hits=True)[:2]
    # inside any piece is inside the solid they make (two overlapping pieces'
    # crossings add up to an even count there)
    cross = piece_crossings(ray, mesh.face_components[np.asarray(tri, dtype=np.int64)])
    odd = np.zeros(len(origins), dtype=bool)
    odd[cross.ray[cross.odd]] = True
    votes = odd.reshape(n, len(_DIRECTIONS)).sum(axis=1)
    return 2 * votes > len(_DIRECTIONS)


def move_inside(mesh, points, toward=None, inside=None) -> np.ndarray:
    """Move the points that lie outside the mesh to nearby inside positions.

    A point with a ``toward`` target (for instance the bone node next to a
    tip joint, or the position before smoothing) slides along the segment to
    it, to the first of a few fractions that lies inside.  Otherwise (or if
    that fails) it is placed in the middle of the first two surface layers
    behind its nearest vertex, along the inward normal: the way 4.2.1 puts a
    sketched point inside.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
    toward : (N, 3) float64, optional
        Inside targets to slide toward (rows of NaN: none).
    inside : (N,) bool, optional
        Known inside flags of ``points`` (computed when omitted).

    Returns
    -------
    (N, 3) float64
        Points that were inside are returned unchanged.
    """
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    if inside is None:
        inside = points_inside(mesh, pts)
    todo = np.flatnonzero(~inside)
    if len(todo) == 0:
        return pts
    if toward is not None:
        tw = np.asarray(toward, dtype=np.float64).reshape(-1, 3)
        cand = todo[np.all(np.isfinite(tw[todo]), axis=1)]
        for frac in _SLIDE:
            if len(cand) == 0:
                break
            trial = pts[cand] + frac * (tw[cand] - pts[cand])
            ok = points_inside(mesh, trial)
            pts[cand[ok]] = trial[ok]
            inside[cand[ok]] = True
            cand = cand[~ok]
        todo = np.flatnonzero(~inside)
    if len(todo) == 0:
        return pts
    _, vid = vertex_tree(mesh).query(pts[todo])
    nrm = mesh.vertex_normals[vid]
    eps = 1e-6 * mesh.scale
    origins = mesh.vertices[vid] - eps * nrm
    locs, ray, _ = ray_engine(mesh).intersects_location(origins, -nrm, multiple_hits=False)
    hit = np.full((len(todo), 3), np.nan)
    if len(ray):
        hit[np.asarray(ray)] = locs
    good = np.all(np.isfinite(hit), axis=1)
    mid = 0.5 * (mesh.vertices[vid] + hit)
    pts[todo[good]] = mid[good]
    return pts


def first_hit(mesh, origin, direction):
    """The first surface point along a ray, in float64, or None when it misses.

    The ray engine (Embree works in float32) picks the triangle; the hit is
    then recomputed exactly on that triangle's plane, so that it moves and
    scales with the mesh to float64 precision.
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    tri, _ = ray_engine(mesh).intersects_id(o[None], d[None], multiple_hits=False)[:2]
    if len(tri) == 0:
        return None
    a, b, c = mesh.vertices[mesh.faces[int(tri[0])]]
    n = np.cross(b - a, c - a)
    den = n @ d
    if den == 0:
        return None
    t = (n @ (a - o)) / den
    return o + t * d


def surface_hits(mesh, origins, directions, engine=None):
    """Every surface hit of every ray, sorted by ray then by distance along it.

    Parameters
    ----------
    mesh : Mesh
    origins, directions : (N, 3) float64
        Rays; directions need not be unit length.
    engine : trimesh ray intersector, optional
        Defaults to :func:`~skeletor_core.geometry.rays.ray_engine` (in normalised
        coordinates, so that any unit works; Embree when ``embreex`` is
        installed, built once per mesh and cached).

    Returns
    -------
    ray : (H,) int64
        The ray of each hit.
    distance : (H,) float64
        Distance from the ray's origin along its unit direction.
    face : (H,) int64
        The face hit.
    """
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins and directions must have the same shape (N, 3), got "
                         f"{origins.shape} and {directions.shape}")
    empty = (np.zeros(0, np.int64), np.zeros(0, np.float64), np.zeros(0, np.int64))
    if len(origins) == 0 or mesh.n_faces == 0:
        return empty
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    if engine is None:
        engine = ray_engine(mesh)
    face, ray, loc = engine.intersects_id(origins, directions, multiple_hits=True,
                                          return_locations=True)
    if len(ray) == 0:
        return empty
    ray = np.asarray(ray, dtype=np.int64)
    face = np.asarray(face, dtype=np.int64)
    dist = np.einsum("ij,ij->i", np.asarray(loc) - origins[ray], directions[ray])
    order = np.lexsort((dist, ray))
    return ray[order], dist[order], face[order]


def _section_basis(directions, frame):
    """``(ok, e1, e2)``: which directions are non-zero, and two unit vectors spanning
    the plane normal to each (``(N, 3)`` each).

    ``e1`` is normal to the direction and to a helper axis taken from ``frame``
    (:func:`mesh_frame`, rows): the mesh's longest axis, or its second where the
    direction lies within about 25 degrees of the longest.  So the ray fan of a
    section turns with the model, and a turned, moved or scaled model gets the
    same sections (a flat section's centre, where it is not symmetric, changes
    with the fan's phase; its radius and its flatness hardly,
    :func:`section_radii`, :func:`section_flatness`).
    An axis's sign turns the fan by half a turn, which leaves an even fan (the
    only kind the callers accept) the same set of rays.  Where the mesh's two
    longest axes are nearly equal (a near-isotropic mesh) rounding sets them,
    and so the fan's phase: then a turned copy may read its flat sections
    differently, as with world-fixed axes, but no worse.
    """
    t = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    tn = np.linalg.norm(t, axis=1, keepdims=True)
    ok = tn[:, 0] > 0
    t = np.divide(t, tn, out=np.zeros_like(t), where=tn > 0)
    frame = np.asarray(frame, dtype=np.float64)
    helper = np.where(np.abs(t @ frame[0])[:, None] < 0.9, frame[0][None], frame[1][None])
    e1 = np.cross(t, helper)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    return ok, e1, np.cross(t, e1)


def _check_fan(name: str, rays) -> None:
    """Raise unless ``rays`` is an even integer of at least 4: an even fan is the same
    set of rays whichever sign its frame's axes take, and pairs opposite rays."""
    if (isinstance(rays, bool) or not isinstance(rays, (int, np.integer)) or rays < 4
            or rays % 2):
        raise ValueError(f"{name}: rays must be an even integer of at least 4, got {rays!r}")


def section_radii(mesh, points, directions, rays: int = 8) -> np.ndarray:
    """The radius of the mesh's cross-section through each point, normal to a direction.

    A bone's local thickness across it (which :func:`depth`, the nearest vertex,
    measures only as finely as the mesh is tessellated), from ``rays`` rays spread
    evenly in the plane normal to the direction, in opposite pairs: the root mean
    inverse square of the pairs' half chords, ``mean(h ** -2) ** -0.5`` (``h`` half
    of first hit to first hit, or the one ray's hit where its opposite misses).  On
    an elliptical section with semi-axes ``a`` and ``b`` that is
    ``sqrt(2) a b / sqrt(a**2 + b**2)`` wherever the rays fall (``h ** -2`` holds only
    the angle's harmonics 0 and 2, and two or more evenly spread chords average the
    second out), a circle's radius on a round one.  So a flat limb (a wing, a palm)
    reads one radius however its flat side faces the fan, which the mesh's frame
    sets (:func:`_section_basis`): the median of the rays moved by a fifth to a
    third on a 4:1 section with the fan's phase.  A ray that leaks into a
    neighbouring limb or out of a hole makes a long chord, which weighs little.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
        Inside the mesh.
    directions : (N, 3) float64
        The bone's direction at each point.
    rays : int
        Even, at least 4.

    Returns
    -------
    (N,) float64
        NaN where fewer than half the rays hit (or the direction is zero).

    Raises
    ------
    ValueError
        If ``rays`` is not an even integer of at least 4.
    """
    _check_fan("section_radii", rays)
    ok, dist = _section_hits(mesh, points, directions, rays)
    enough = ok & (np.isfinite(dist).sum(axis=1) * 2 >= rays)
    out = np.full(len(dist), np.nan)
    if enough.any():
        there, back = dist[enough, :rays // 2], dist[enough, rays // 2:]
        # half the chord where both rays of a pair hit, else the one that does
        half = np.where(np.isfinite(there) & np.isfinite(back), 0.5 * (there + back),
                        np.fmin(there, back))
        hit = np.isfinite(half)
        with np.errstate(divide="ignore"):
            inverse = np.where(hit, 1.0 / np.where(hit, half, 1.0) ** 2, 0.0)
            out[enough] = (inverse.sum(axis=1) / hit.sum(axis=1)) ** -0.5
    return out


def section_flatness(mesh, points, directions, rays: int = 48,
                     min_hits: float = 1.0) -> np.ndarray:
    """How flat the mesh's cross-section through each point is, normal to a direction.

    The width over the thickness of the section's polygon (the first hits of
    ``rays`` rays spread evenly in the section's plane): the square root of the
    ratio of its area's principal second moments about its own centroid.  About 1
    for a round limb, ``a / b`` for an ellipse with semi-axes ``a`` and ``b``, ``W / T``
    for a ``W`` by ``T`` slab (a palm, 2 and more; a wing, 5 and more).  It reads the
    whole outline, not the chords through the point, so it changes little with
    where the rays fall (the fan's phase, which the mesh's frame sets:
    :func:`_section_basis`) or with where the point lies in the section: the
    longest chord over the shortest of 8 chords read a 4:1 ellipse anywhere from
    3.1 to 4.0 as the fan turned.  With 48 rays a 4:1 ellipse reads 3.9 and a 4:1
    slab 4.0 at any phase.  Where some rays miss (they leave through a hole in the
    mesh: scans, game assets) and at least ``min_hits`` of them hit, the polygon is
    that of the hits, a straight edge across each gap.  The other parameters are
    :func:`section_radii`'s, ``rays`` even and at least 4.

    Parameters
    ----------
    min_hits : float
        The least fraction of the rays that must hit, in ``(0, 1]``
        (``params.skeleton.flatness_min_hits`` where a rule reads it); 1: every ray.

    Returns
    -------
    (N,) float64
        NaN where fewer than ``min_hits`` of the rays hit (or the direction is zero,
        or the point lies on the surface).

    Raises
    ------
    ValueError
        If ``rays`` is not an even integer of at least 4, or ``min_hits`` not in
        ``(0, 1]``.
    """
    _check_fan("section_flatness", rays)
    if not 0.0 < min_hits <= 1.0:
        raise ValueError(f"section_flatness: min_hits must be in (0, 1], got {min_hits!r}")
    ok, dist = _section_hits(mesh, points, directions, rays)
    out = np.full(len(dist), np.nan)
    hit = np.isfinite(dist)
    # at least three vertices make a polygon
    enough = ok & (hit.sum(axis=1) >= max(3.0, min_hits * rays - 1e-9))
    if not enough.any():
        return out
    hit, dist = hit[enough], np.where(hit[enough], dist[enough], 0.0)
    ang = np.arange(rays) * (2.0 * np.pi / rays)
    x, y = dist * np.cos(ang), dist * np.sin(ang)
    # each hit's edge runs to the next ray that hits (across a gap of misses)
    nxt = _next_hit(hit)
    x1, y1 = np.take_along_axis(x, nxt, axis=1), np.take_along_axis(y, nxt, axis=1)
    cross = np.where(hit, x * y1 - x1 * y, 0.0)  # twice each fan triangle's area
    area = np.maximum(0.5 * cross.sum(axis=1), 1e-300)  # 0: a point on the surface
    cx = ((x + x1) * cross).sum(axis=1) / (6.0 * area)
    cy = ((y + y1) * cross).sum(axis=1) / (6.0 * area)
    sxx = ((x * x + x * x1 + x1 * x1) * cross).sum(axis=1) / 12.0 - area * cx * cx
    syy = ((y * y + y * y1 + y1 * y1) * cross).sum(axis=1) / 12.0 - area * cy * cy
    sxy = ((x * y1 + 2.0 * x * y + 2.0 * x1 * y1 + x1 * y) * cross).sum(axis=1) / 24.0 \
        - area * cx * cy
    mean, dev = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[enough] = np.sqrt((mean + dev) / np.maximum(mean - dev, 1e-300 * mean))
    return out


def _next_hit(hit) -> np.ndarray:
    """(N, K) int64: for each column of the (N, K) bool ``hit``, the next column after it
    (cyclically) that is True in its row (rows with no True give their own column)."""
    k = hit.shape[1]
    col = np.arange(2 * k)
    cand = np.where(np.tile(hit, 2), col, 2 * k)
    # the first hitting column at or after each one, over two turns
    first = np.minimum.accumulate(cand[:, ::-1], axis=1)[:, ::-1]
    nxt = first[:, 1:k + 1]
    return np.where(nxt < 2 * k, nxt % k, np.arange(k))


def _section_hits(mesh, points, directions, rays: int) -> tuple:
    """``(ok, dist)``: which directions are non-zero, and the (N, rays) distances from
    each point to the first hit of ``rays`` rays spread evenly in the plane normal to
    its direction (NaN for a miss), ray ``k + rays / 2`` opposite ray ``k``.

    On a mesh of several pieces a hit is on the section's own skin: not on a
    piece's surface inside a closed other piece (:func:`skin_hits`: an arm's end
    sunk into a torso, a cuff's inner side), and on the piece most of the point's
    rays hit first.  A ray whose first hit is on another piece that it passes
    through before reaching that one (an eye in an open head, a tooth) reads the
    own piece's hit behind it (up to ``params.SURFACE.shell_crossings`` crossings); where it
    leaves through the other piece instead (a seam between two pieces of one
    limb), its first hit stands."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if n == 0 or mesh.n_faces == 0:
        return np.zeros(n, dtype=bool), np.full((n, rays), np.nan)
    ok, e1, e2 = _section_basis(directions, mesh_frame(mesh))
    ang = np.arange(rays) * (2.0 * np.pi / rays)
    dirs = np.cos(ang)[None, :, None] * e1[:, None] + np.sin(ang)[None, :, None] * e2[:, None]
    dirs = dirs.reshape(-1, 3)
    origins = np.repeat(pts, rays, axis=0)
    dist = np.full(len(origins), np.nan)
    if mesh.n_components == 1:
        locs, ray, _ = ray_engine(mesh).intersects_location(origins, dirs, multiple_hits=False)
        if len(ray):
            dist[ray] = np.linalg.norm(locs - origins[ray], axis=1)
        return ok, dist.reshape(n, rays)
    ray, far, face = surface_hits(mesh, origins, dirs)
    keep = skin_hits(mesh, ray, far, face)
    ray, far, piece = ray[keep], far[keep], mesh.face_components[face[keep]]
    if len(ray) == 0:
        return ok, dist.reshape(n, rays)
    start = np.r_[True, ray[1:] != ray[:-1]]
    rank = np.arange(len(ray)) - np.maximum.accumulate(np.where(start, np.arange(len(ray)), 0))
    dist[ray[start]] = far[start]
    first = np.full(len(origins), -1, dtype=np.int64)
    first[ray[start]] = piece[start]
    first = first.reshape(n, rays)
    # the piece most of each point's rays hit first: the section's own
    hit = first >= 0
    mixed = np.flatnonzero(np.where(hit, first, np.iinfo(np.int64).max).min(axis=1)
                           < first.max(axis=1))
    if len(mixed):
        own = np.full(n, -1, dtype=np.int64)
        own[mixed] = [int(np.argmax(np.bincount(first[i][hit[i]]))) for i in mixed]
        own_ray = np.repeat(own, rays)
        astray = (own_ray >= 0) & (first.ravel() != own_ray) & (first.ravel() >= 0)
        later = (astray[ray] & (rank >= 1) & (rank <= SURFACE.shell_crossings)
                 & (piece == own_ray[ray]))
        # the first of those per ray (hits are sorted by ray, then distance)
        r, at = np.unique(ray[later], return_index=True)
        dist[r] = far[np.flatnonzero(later)[at]]
    return ok, dist.reshape(n, rays)


def closed_pieces(mesh) -> np.ndarray:
    """(C,) bool: which connected components of the mesh are closed (no hole edge)."""
    got = mesh.__dict__.get("_closed_pieces")
    if got is None:
        comp = mesh.face_components
        got = np.ones(mesh.n_components, dtype=bool)
        open_faces = np.flatnonzero((mesh.face_neighbors < 0).any(axis=1))
        got[np.unique(comp[open_faces])] = False
        mesh.__dict__["_closed_pieces"] = got
    return got


@dataclass(frozen=True, eq=False)
class PieceCrossings:
    """The crossings of rays with each mesh piece they hit (:func:`piece_crossings`).

    Attributes
    ----------
    ray, piece : (G,) int64
        Each (ray, piece) pair with a hit, sorted by ray then piece.
    count : (G,) int64
        Its number of crossings.
    distance : (X,) float64
        The crossings' distances along their rays, pair by pair (``count`` of each,
        in the order of the pairs), nearest first; empty when no distances were given.
    """

    ray: np.ndarray
    piece: np.ndarray
    count: np.ndarray
    distance: np.ndarray

    @property
    def odd(self) -> np.ndarray:
        """(G,) bool: the pairs crossed an odd number of times: the ray's origin lies
        inside that piece, when it is closed."""
        return self.count % 2 == 1


def piece_crossings(ray, piece, distance=None, tolerance: float = 0.0) -> PieceCrossings:
    """How many times each ray crosses each piece of the mesh, and where.

    The parity of one piece's crossings says whether a ray's origin lies inside
    that piece's solid (a closed piece is crossed an even number of times from
    outside); it is counted per piece because a mesh of pieces is the union of
    their solids (two overlapping pieces add up to an even count).  With
    distances, hits of one piece along one ray closer than ``tolerance`` to the
    previous one are one crossing (a ray through an edge or a vertex reports
    every face there); without, every hit is a crossing.  Used by
    :func:`points_inside`, :func:`skin_hits` and the projection's open-sheet test.

    Parameters
    ----------
    ray : (H,) int
        The ray of each hit.
    piece : (H,) int
        The piece (connected component, ``Mesh.face_components``) of each hit's face.
    distance : (H,) float, optional
        Each hit's distance along its ray.
    tolerance : float
        With ``distance``: the largest gap, in the distances' unit, within one crossing.

    Returns
    -------
    PieceCrossings
    """
    ray = np.asarray(ray, dtype=np.int64).ravel()
    piece = np.asarray(piece, dtype=np.int64).ravel()
    pieces = int(piece.max()) + 1 if len(piece) else 1
    key = ray * pieces + piece
    if distance is None:
        if len(key) and key.max() < 4 * len(key):
            # keys dense enough to count in one pass (the common case: few pieces)
            count = np.bincount(key)
            pairs = np.flatnonzero(count)
            count = count[pairs]
        else:
            pairs, count = np.unique(key, return_counts=True)
        return PieceCrossings(pairs // pieces, pairs % pieces, count.astype(np.int64),
                              np.zeros(0))
    distance = np.asarray(distance, dtype=np.float64).ravel()
    order = np.lexsort((distance, key))
    k, d = key[order], distance[order]
    first = np.ones(len(k), dtype=bool)
    first[1:] = k[1:] != k[:-1]
    new = first.copy()
    new[1:] |= d[1:] - d[:-1] > tolerance
    count = np.bincount(np.cumsum(first)[new] - 1, minlength=int(first.sum()))
    pairs = k[first]
    return PieceCrossings(pairs // pieces, pairs % pieces, count.astype(np.int64), d[new])


def skin_hits(mesh, ray, distance, face, from_outside: bool = False) -> np.ndarray:
    """Which ray hits lie on the skin of the solid that all the mesh's pieces make.

    A model built of pieces (a game asset's arm sunk into its torso, a cuff or
    a bracelet round a wrist, eyes in a head) is the union of their solids:
    the surface of one piece inside another is no skin.  A hit lies inside a
    closed piece other than its own when that piece's crossings farther
    along the same ray are odd in number (:func:`piece_crossings`: hits of
    one piece within ``1e-9`` of the mesh's size along the ray, a ray through
    an edge, count once), and none of them lies within
    ``params.SURFACE.touch_gap`` of the mesh's size of the hit (two pieces
    that touch there, a plate lying on a face: both are skin).  Open pieces
    (a sheet, a body with holes) hide nothing.

    Parameters
    ----------
    mesh : Mesh
    ray, distance, face : (H,) arrays
        Hits sorted by ray then distance (:func:`surface_hits`).
    from_outside : bool
        The rays start outside the mesh (a camera's): a hit lies inside another
        piece only where that piece's crossings before it are odd in number too.

    Returns
    -------
    (H,) bool
    """
    keep = np.ones(len(ray), dtype=bool)
    closed = closed_pieces(mesh) if mesh.n_components > 1 else np.zeros(1, dtype=bool)
    if len(ray) == 0 or closed.sum() == 0:
        return keep
    comp = mesh.face_components[face]
    nc = mesh.n_components
    cross = piece_crossings(ray, comp, distance, _SAME_CROSSING * mesh.scale)
    # per closed piece seen by a ray, its crossings' distances (one per crossing)
    seen = closed[cross.piece]
    if not seen.any():
        return keep
    groups = cross.ray[seen] * nc + cross.piece[seen]
    cross_d = cross.distance[np.repeat(seen, cross.count)]
    stop = np.cumsum(cross.count[seen])
    start = stop - cross.count[seen]
    # every hit against every closed piece its ray crosses
    ray = np.asarray(ray, dtype=np.int64)
    g_ray = groups // nc
    first = np.searchsorted(g_ray, ray, side="left")
    count = np.searchsorted(g_ray, ray, side="right") - first
    h = np.repeat(np.arange(len(ray)), count)
    g = np.repeat(first, count) + (np.arange(len(h)) - np.repeat(np.cumsum(count) - count, count))
    other = groups[g] % nc != comp[h]
    h, g = h[other], g[other]
    # its crossings farther along the ray than the hit: odd means the hit is inside it
    scale = 2.0 * max(float(np.max(cross_d)), float(np.max(distance)), 1e-300)
    sort_key = 2.0 * np.repeat(np.arange(len(groups)), stop - start) + cross_d / scale
    dh = np.asarray(distance)[h]
    at = np.searchsorted(sort_key, 2.0 * g + dh / scale, side="right")
    beyond = stop[g] - at
    # a crossing of the other piece where the hit is (pieces that touch, a plate
    # lying on a face) leaves the hit on the skin
    gap = np.full(len(h), np.inf)
    for k in (at - 1, at):
        ok = (k >= start[g]) & (k < stop[g])
        gap[ok] = np.minimum(gap[ok], np.abs(cross_d[k[ok]] - dh[ok]))
    hidden = (beyond % 2 == 1) & (gap > SURFACE.touch_gap * mesh.scale)
    if from_outside:
        # and entered it before: an odd count on both sides (a face the ray engine
        # reports once where two pieces' faces coincide leaves one side even)
        hidden &= (at - start[g]) % 2 == 1
    keep[h[hidden]] = False
    return keep


def centre_in_sections(mesh, points, directions, rays: int = 8, iterations: int = 2,
                       max_shift=None) -> np.ndarray:
    """Move points to the centre of the mesh's cross-section normal to a direction.

    Each point casts ``rays`` rays in the plane normal to its direction, in
    opposite pairs; the middle of each pair's chord (first hit to first hit)
    is where the section is centred along that pair's line.  Summed over the
    pairs, twice the mean offset of the chord middles is the way to the
    centre of a circular section (the mean of the projections of a vector on
    evenly spread lines is half of it), and a few iterations centre a convex
    one.  A chord longer than twice the shortest (a ray that leaks into
    another limb or out of a hole) does not vote, and no step goes farther
    than half the longest chord that votes.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
        Inside the mesh; a point whose rays do not all hit is left where it is.
    directions : (N, 3) float64
        The bone's direction at each point (the normal of its section).
    rays : int
        Even, >= 4.
    iterations : int
    max_shift : (N,) float64, optional
        Largest total move of each point (default: unbounded).

    Returns
    -------
    (N, 3) float64

    Raises
    ------
    ValueError
        If ``rays`` is not an even integer of at least 4.
    """
    _check_fan("centre_in_sections", rays)
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if n == 0 or mesh.n_faces == 0:
        return pts
    ok, e1, e2 = _section_basis(directions, mesh_frame(mesh))
    half = rays // 2
    ang = np.arange(half) * np.pi / half
    u = np.cos(ang)[None, :, None] * e1[:, None] + np.sin(ang)[None, :, None] * e2[:, None]
    start = pts.copy()
    engine = ray_engine(mesh)
    for _ in range(iterations):
        dirs = np.concatenate([u, -u], axis=1).reshape(-1, 3)  # (n * 2 half, 3)
        origins = np.repeat(pts, 2 * half, axis=0)
        locs, ray, _ = engine.intersects_location(origins, dirs, multiple_hits=False)
        dist = np.full(len(origins), np.nan)
        if len(ray):
            dist[ray] = np.einsum("ij,ij->i", locs - origins[ray], dirs[ray])
        dist = dist.reshape(n, 2, half)
        a, b = dist[:, 0], dist[:, 1]  # along +u and -u
        chord = a + b
        good = np.all(np.isfinite(chord), axis=1) & ok
        if not good.any():
            break
        shortest = np.nanmin(np.where(np.isfinite(chord), chord, np.inf), axis=1)
        vote = np.isfinite(chord) & (chord <= 2.0 * shortest[:, None])
        offset = np.where(vote, 0.5 * (a - b), 0.0)
        count = np.maximum(vote.sum(axis=1), 1)
        step = 2.0 * np.einsum("nk,nkd->nd", offset, u) / count[:, None]
        # never farther than half the longest voting chord: the section's size
        reach = 0.5 * np.nanmax(np.where(vote, chord, np.nan), axis=1)
        ln = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, reach / np.maximum(ln, 1e-300))[:, None]
        pts[good] += step[good]
    if max_shift is not None:
        shift = pts - start
        ln = np.linalg.norm(shift, axis=1)
        lim = np.asarray(max_shift, dtype=np.float64).reshape(-1)
        scale = np.where(ln > lim, lim / np.maximum(ln, 1e-300), 1.0)
        pts = start + shift * scale[:, None]
    return pts


def centred_in_section(mesh, points, directions, max_shift: float,
                       depth_gain: float = np.inf) -> tuple:
    """The centre of the mesh's section through each point, where it is the point's limb's.

    :func:`centre_in_sections`, guarded: a centre farther from its point than
    ``max_shift`` times the point's depth (its local radius) is the centre of
    a thicker part the section runs into (a torso beside a limb's joint, a
    head beside its neck), not of the limb the point is in, unless it lies at
    least ``depth_gain`` times as deep as the point (the point lay near the
    surface of that limb: strokes that cut a bend's inside corner).

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) float64
        Inside the mesh.
    directions : (N, 3) float64
        The normal of each section (a bone's direction).
    max_shift, depth_gain : float

    Returns
    -------
    centre : (N, 3) float64
        The point itself where ``found`` is False.
    found : (N,) bool
        Whether the section has a centre (every ray of it hits) within the guard.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centre = centre_in_sections(mesh, pts, directions)
    shift = np.linalg.norm(centre - pts, axis=1)
    r = depth(mesh, pts)
    found = (shift > 0) & ((shift <= max_shift * r) | (depth(mesh, centre) >= depth_gain * r))
    centre[~found] = pts[~found]
    return centre, found
