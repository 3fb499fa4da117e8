"""The data types every pipeline stage passes on.

Small frozen dataclasses over numpy arrays.  Arrays are stored read-only so a
stage cannot change another stage's result by accident; derive a new object
instead (``dataclasses.replace``).  Algorithms are free functions in the stage
packages (``skeletor_core.sketch``, ``segmentation``, ``skeleton``,
``skinning``, ``deform``, ``io``); the only methods here are cheap accessors
and cached derived quantities of a mesh.

Coordinates are always those of the mesh file as loaded: nothing is recentred
or rescaled.  Where a stage needs a length to make a threshold scale-free it
uses :attr:`Mesh.scale`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from collections.abc import Sequence

import numpy as np

from .geometry.polylines import unit

__all__ = [
    "Mesh",
    "Camera",
    "Stroke",
    "SketchSession",
    "SketchedBone",
    "ReferenceBone",
    "Boundary",
    "Segmentation",
    "Skeleton",
    "SkinWeights",
    "Pose",
    "JOINT_KINDS",
    "STROKE_KINDS",
]

#: The kinds a skeleton joint can have (``skeletor-report/1``); ``joint`` is an articulation
#: inside a bone (a tap, a Douglas-Peucker split, the start of a junction's branch).
JOINT_KINDS = ("junction", "boundary", "end", "node", "joint")

#: The kinds of stroke (``skeletor-sketch/1``) and how many points each has
#: (``None``: any number, at least one): a bone stroke, or an edit of the joints.
STROKE_KINDS = {"bone": None, "joint": 1, "move": 2, "remove": 1}


def _frozen_array(value, dtype, name: str, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a read-only C-contiguous array, checking its shape.

    ``shape`` uses ``None`` for a free dimension and an int for a fixed one.
    """
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be convertible to a {np.dtype(dtype).name} array: {exc}") from None
    if shape is not None and (arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape))):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        # an empty list gives shape (0,): accept it as (0, k) for 2-D shapes
        if arr.size == 0 and len(shape) >= 1:
            arr = arr.reshape(tuple(0 if s is None else s for s in shape))
        else:
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- mesh


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh, possibly of several connected components.

    Parameters
    ----------
    vertices : (V, 3) float64
        Vertex positions, in the file's coordinates.
    faces : (F, 3) int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    path : str, optional
        The file the mesh was loaded from, for messages and reports.

    Notes
    -----
    Derived quantities (normals, adjacency, components, the ray engine) are
    computed on first use and cached on the instance.
    """

    vertices: np.ndarray
    faces: np.ndarray
    path: str | None = None

    def __post_init__(self):
        v = _frozen_array(self.vertices, np.float64, "vertices", (None, 3))
        f = _frozen_array(self.faces, np.int64, "faces", (None, 3))
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices must be finite (found NaN or infinity)")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(
                f"faces index vertices 0..{len(v) - 1}, found {int(f.min())}..{int(f.max())}"
            )
        _set(self, "vertices", v)
        _set(self, "faces", f)

    # -- sizes ---------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: axis-aligned bounding box, min row then max row."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @cached_property
    def scale(self) -> float:
        """float: the bounding-box diagonal, the length that makes terms scale-free."""
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    # -- per-face / per-vertex geometry ---------------------------------------
    @cached_property
    def face_centroids(self) -> np.ndarray:
        """(F, 3) float64."""
        return _readonly(self.vertices[self.faces].mean(axis=1))

    @cached_property
    def _face_cross(self) -> np.ndarray:
        tri = self.vertices[self.faces]
        return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(F,) float64."""
        return _readonly(0.5 * np.linalg.norm(self._face_cross, axis=1))

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) float64: unit normals (zero for degenerate faces)."""
        return _readonly(unit(self._face_cross))

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float64: area-weighted unit vertex normals."""
        # one bincount per axis over the corners in np.add.at's order (corner 0 of every
        # face, then 1, then 2): the same sums, ten times faster on a scan
        corners = self.faces.T.ravel()
        cross = self._face_cross
        acc = np.stack([np.bincount(corners, weights=np.tile(cross[:, a], 3),
                                    minlength=self.n_vertices) for a in range(3)], axis=1)
        return _readonly(unit(acc))

    # -- connectivity ---------------------------------------------------------
    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) int64: unique undirected edges, smaller index first."""
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        return _readonly(np.unique(e, axis=0))

    @cached_property
    def face_neighbors(self) -> np.ndarray:
        """(F, 3) int64: the face across edge k (vertices k, k+1) of each face, or -1.

        On a non-manifold edge (more than two faces) one of the others is
        chosen; on a boundary edge the entry is -1.
        """
        f = self.faces
        nf = len(f)
        n = self.n_vertices
        tail, head = _half_edges(f)  # half-edge 3 i + k runs tail -> head
        key = np.minimum(tail, head) * n + np.maximum(tail, head)
        # half-edges grouped by their undirected edge (one sort: a million-face scan is
        # matched in a fraction of a second); the two of a manifold edge face each other,
        # whichever way they run (faces wound inconsistently share a direction)
        order = np.argsort(key, kind="stable")
        ukey = key[order]
        start = np.flatnonzero(np.r_[True, ukey[1:] != ukey[:-1]])
        size = np.diff(np.r_[start, len(ukey)])
        nb = np.full(3 * nf, -1, dtype=np.int64)
        loop = (tail == head)[order[start]]
        pair = start[(size == 2) & ~loop]
        a, b = order[pair], order[pair + 1]
        nb[a] = b // 3
        nb[b] = a // 3
        # more than two faces on an edge (or an edge from a vertex to itself): the first
        # face that runs it the other way, else the first other one
        for g in np.flatnonzero((size > 2) | loop):
            members = order[start[g]:start[g] + size[g]]
            for m in members:
                rev = members[(tail[members] == head[m]) & (head[members] == tail[m])]
                other = rev if len(rev) else members[members != m]
                if len(other):
                    nb[m] = other[0] // 3
        return _readonly(nb.reshape(nf, 3))

    @cached_property
    def face_components(self) -> np.ndarray:
        """(F,) int64: connected component of each face (edge-connected), 0..C-1."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        nb = self.face_neighbors
        rows = np.repeat(np.arange(self.n_faces), 3)
        cols = nb.ravel()
        ok = cols >= 0
        graph = coo_matrix(
            (np.ones(ok.sum(), dtype=np.int8), (rows[ok], cols[ok])),
            shape=(self.n_faces, self.n_faces),
        )
        _, labels = connected_components(graph, directed=False)
        return _readonly(labels.astype(np.int64))

    @property
    def n_components(self) -> int:
        return int(self.face_components.max()) + 1 if self.n_faces else 0

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """(B, 2) int64: directed edges that border one face only (holes)."""
        tail, head = _half_edges(self.faces)
        open_ = self.face_neighbors.ravel() < 0
        return _readonly(np.stack([tail[open_], head[open_]], axis=1))

    @property
    def is_watertight(self) -> bool:
        return len(self.boundary_edges) == 0

    def trimesh(self):
        """A ``trimesh.Trimesh`` over the same arrays (cached; do not modify it).

        It carries trimesh's ray engine, Embree when ``embreex`` is installed.
        """
        tm = self.__dict__.get("_trimesh")
        if tm is None:
            import trimesh

            tm = trimesh.Trimesh(
                vertices=np.array(self.vertices), faces=np.array(self.faces), process=False
            )
            self.__dict__["_trimesh"] = tm
        return tm

    def transformed(self, scale: float = 1.0, translation=(0.0, 0.0, 0.0)) -> Mesh:
        """The mesh with every vertex mapped to ``scale * v + translation``."""
        return Mesh(self.vertices * scale + np.asarray(translation, float), self.faces, self.path)


def _half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3F,) tails and heads of the half-edges, 3 i + k running from corner k of face i to
    corner k + 1 (two flat gathers: stacking (3F, 2) pairs is slower on a scan)."""
    return faces.ravel(), faces[:, [1, 2, 0]].ravel()


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- sketch


@dataclass(frozen=True)
class Camera:
    """A view, with VTK's camera semantics (see ``spec/sketch-format.md``).

    Parameters
    ----------
    position, focal_point, view_up : (3,) float64
    parallel_projection : bool
        Orthographic when true (the method's default), perspective otherwise.
    parallel_scale : float
        Half the viewport height in world units (orthographic).
    view_angle : float
        Full vertical field of view in degrees (perspective).
    window_size : (2,) int
        ``[W, H]`` in pixels.
    """

    position: np.ndarray
    focal_point: np.ndarray
    view_up: np.ndarray
    parallel_projection: bool = True
    parallel_scale: float = 1.0
    view_angle: float = 30.0
    window_size: tuple = (800, 600)

    def __post_init__(self):
        for name in ("position", "focal_point", "view_up"):
            arr = _frozen_array(getattr(self, name), np.float64, f"camera.{name}", (3,))
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"camera.{name} must be finite, got {arr.tolist()}")
            _set(self, name, arr)
        ws = tuple(int(round(float(x))) for x in np.asarray(self.window_size).ravel())
        if len(ws) != 2 or min(ws) <= 0:
            raise ValueError(f"camera.window_size must be two positive numbers, got {ws}")
        _set(self, "window_size", ws)
        _set(self, "parallel_projection", bool(self.parallel_projection))
        _set(self, "parallel_scale", float(self.parallel_scale))
        _set(self, "view_angle", float(self.view_angle))
        if self.parallel_projection and not self.parallel_scale > 0:
            raise ValueError(f"camera.parallel_scale must be > 0, got {self.parallel_scale}")
        if not self.parallel_projection and not 0 < self.view_angle < 180:
            raise ValueError(f"camera.view_angle must be in (0, 180), got {self.view_angle}")
        d = self.focal_point - self.position
        if np.linalg.norm(d) == 0:
            raise ValueError("camera.position and camera.focal_point must differ")
        if np.linalg.norm(np.cross(d, self.view_up)) == 0:
            raise ValueError("camera.view_up must not be parallel to the view direction")

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(d, r, u)``: unit view direction, screen-right and screen-up."""
        d = self.focal_point - self.position
        d = d / np.linalg.norm(d)
        r = np.cross(d, self.view_up)
        r = r / np.linalg.norm(r)
        u = np.cross(r, d)
        return d, r, u

    def rays(self, points) -> tuple[np.ndarray, np.ndarray]:
        """The ray of each screen point.

        Parameters
        ----------
        points : (N, 2) float64
            Pixel coordinates, origin top-left, y down.

        Returns
        -------
        origins : (N, 3) float64
        directions : (N, 3) float64
            Unit vectors.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        w, h = self.window_size
        nx = 2.0 * p[:, 0] / w - 1.0
        ny = 1.0 - 2.0 * p[:, 1] / h
        d, r, u = self.basis()
        if self.parallel_projection:
            s = self.parallel_scale
            origins = (
                self.position
                + (nx * s * w / h)[:, None] * r
                + (ny * s)[:, None] * u
            )
            directions = np.broadcast_to(d, origins.shape).copy()
        else:
            t = np.tan(np.radians(self.view_angle) / 2.0)
            directions = d + (nx * t * w / h)[:, None] * r + (ny * t)[:, None] * u
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            origins = np.broadcast_to(self.position, directions.shape).copy()
        return origins, directions

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Screen position of 3D points: the inverse of :meth:`rays`.

        Parameters
        ----------
        points : (N, 3) float64

        Returns
        -------
        pixels : (N, 2) float64
            Pixel coordinates, origin top-left, y down.
        depth : (N,) float64
            Distance along the view direction from the camera position.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        w, h = self.window_size
        d, r, u = self.basis()
        rel = p - self.position
        depth = rel @ d
        if self.parallel_projection:
            s = self.parallel_scale
            nx = (rel @ r) / (s * w / h)
            ny = (rel @ u) / s
        else:
            t = np.tan(np.radians(self.view_angle) / 2.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                nx = (rel @ r) / depth / (t * w / h)
                ny = (rel @ u) / depth / t
        x = (nx + 1.0) * w / 2.0
        y = (1.0 - ny) * h / 2.0
        return np.stack([x, y], axis=1), depth

    def transformed(self, scale: float = 1.0, translation=(0.0, 0.0, 0.0)) -> Camera:
        """The camera that sees ``scale * v + translation`` as this one sees ``v``."""
        t = np.asarray(translation, float)
        return Camera(
            position=self.position * scale + t,
            focal_point=self.focal_point * scale + t,
            view_up=self.view_up,
            parallel_projection=self.parallel_projection,
            parallel_scale=self.parallel_scale * scale,
            view_angle=self.view_angle,
            window_size=self.window_size,
        )

    def to_dict(self) -> dict:
        """The camera as the sketch format's ``camera`` object."""
        return {
            "position": self.position.tolist(),
            "focal_point": self.focal_point.tolist(),
            "view_up": self.view_up.tolist(),
            "parallel_projection": self.parallel_projection,
            "parallel_scale": self.parallel_scale,
            "view_angle": self.view_angle,
            "window_size": list(self.window_size),
        }


@dataclass(frozen=True)
class Stroke:
    """One 2D stroke as the user drew it, with the camera it was drawn under.

    Parameters
    ----------
    camera : Camera
    points : (N, 2) float64
        Pixel coordinates, origin top-left, y down; N >= 1.
    kind : str
        One of :data:`STROKE_KINDS`: ``"bone"`` (drawn along a bone), or a
        joint edit applied to the built skeleton: ``"joint"`` (a tap, one
        point), ``"move"`` (press and release, two points), ``"remove"``
        (one point).
    """

    camera: Camera
    points: np.ndarray
    kind: str = "bone"

    def __post_init__(self):
        pts = _frozen_array(self.points, np.float64, "stroke.points", (None, 2))
        if len(pts) == 0:
            raise ValueError("stroke.points must hold at least one point")
        if not np.all(np.isfinite(pts)):
            raise ValueError("stroke.points must be finite (found NaN or infinity)")
        if self.kind not in STROKE_KINDS:
            raise ValueError(f"stroke.kind must be one of {tuple(STROKE_KINDS)}, "
                             f"got {self.kind!r}")
        count = STROKE_KINDS[self.kind]
        if count is not None and len(pts) != count:
            raise ValueError(f"a {self.kind!r} stroke has exactly {count} point"
                             f"{'s' if count > 1 else ''}, got {len(pts)}")
        _set(self, "points", pts)

    @property
    def is_edit(self) -> bool:
        """Whether the stroke edits the joints (any kind but ``"bone"``)."""
        return self.kind != "bone"

    def transformed(self, scale: float = 1.0, translation=(0.0, 0.0, 0.0)) -> Stroke:
        """The same screen points under the transformed camera."""
        return Stroke(self.camera.transformed(scale, translation), self.points, self.kind)


@dataclass(frozen=True)
class SketchSession:
    """Everything a user drew on one mesh (``skeletor-sketch/1``).

    Parameters
    ----------
    strokes : tuple of Stroke
    mesh : str, optional
        Path of the mesh, relative to the session file, as written in it.
    mirror : bool
        The user drew one side of a symmetric model: every stroke also
        applies mirrored across the mesh's own symmetry plane
        (``skeletor_core.mirror``).
    orientation : Orientation, optional
        Which ways the character's up and front point (the file's extra field
        ``orientation``); glTF's when absent.
    joint_names : tuple of (str, str)
        The user's renames of joints, ``(automatic name, new name)`` (the extra
        field ``joint_names``), applied whenever the rig is rebuilt.
    """

    strokes: tuple = ()
    mesh: str | None = None
    mirror: bool = False
    orientation: Orientation | None = None
    joint_names: tuple = ()

    def __post_init__(self):
        _set(self, "strokes", tuple(self.strokes))
        _set(self, "mirror", bool(self.mirror))
        if self.orientation is not None and not isinstance(self.orientation, Orientation):
            raise TypeError("orientation must be an Orientation")
        pairs = tuple((str(a), str(b)) for a, b in (
            self.joint_names.items() if isinstance(self.joint_names, dict) else self.joint_names))
        _set(self, "joint_names", pairs)

    @property
    def edits(self) -> tuple:
        """``(index, stroke)`` of every joint edit (stroke kind other than ``"bone"``),
        in session order: they apply after the skeleton is built from the bone strokes."""
        return tuple((i, s) for i, s in enumerate(self.strokes) if s.is_edit)


@dataclass(frozen=True, eq=False)
class SketchedBone:
    """A stroke projected into the mesh (4.2), smoothed (4.2.3) and split (4.3).

    Parameters
    ----------
    points : (N, 3) float64
        Ordered polyline inside the mesh, N >= 2.
    layer_distance : (N,) float64
        Distance between the first two surface layers behind each point (the
        ``d`` of 4.2.1), after the correction of 4.2.2.
    seed_faces : (K,) int64
        Sorted unique faces hit by this piece's rays in the first two layers.
    stroke : int
        Index of the stroke in the session.
    piece : int
        Index of this piece among the pieces of its stroke (gaps and
        Douglas-Peucker splits make several).
    """

    points: np.ndarray
    layer_distance: np.ndarray
    seed_faces: np.ndarray
    stroke: int
    piece: int = 0

    def __post_init__(self):
        pts = _frozen_array(self.points, np.float64, "points", (None, 3))
        _set(self, "points", pts)
        _set(self, "layer_distance", _frozen_array(self.layer_distance, np.float64,
                                                   "layer_distance", (len(pts),)))
        _set(self, "seed_faces", _frozen_array(self.seed_faces, np.int64, "seed_faces", (None,)))
        _set(self, "stroke", int(self.stroke))
        _set(self, "piece", int(self.piece))

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass(frozen=True, eq=False)
class ReferenceBone:
    """A cluster of sketched bones merged into one (4.4); one mesh part each.

    Parameters
    ----------
    points : (N, 3) float64
        Ordered polyline, N >= 2.
    seed_faces : (K,) int64
        Union of the members' seed triangles.
    strokes : tuple of int
        Sorted indices of the strokes whose pieces were merged into it.
    members : tuple of (int, int)
        ``(stroke, piece)`` of each merged sketched bone.
    """

    points: np.ndarray
    seed_faces: np.ndarray
    strokes: tuple = ()
    members: tuple = ()

    def __post_init__(self):
        _set(self, "points", _frozen_array(self.points, np.float64, "points", (None, 3)))
        _set(self, "seed_faces", _frozen_array(self.seed_faces, np.int64, "seed_faces", (None,)))
        _set(self, "strokes", tuple(int(s) for s in self.strokes))
        _set(self, "members", tuple((int(a), int(b)) for a, b in self.members))

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


# --------------------------------------------------------------------------- segmentation


@dataclass(frozen=True, eq=False)
class Boundary:
    """A closed boundary loop of one mesh part (6.2.2).

    Parameters
    ----------
    kind : {"segment", "open"}
        ``segment``: shared with another part; ``open``: a hole of the mesh.
    parts : (int, int)
        The two parts it separates (smaller first); ``(p, -1)`` for an open end.
    loop : (L,) int64
        Vertex indices in order around the loop (not repeated at the end).
        Where three parts meet, a boundary between two of them is an open
        chain between the meeting vertices, closed by the straight chord from
        its last vertex back to its first (see ``segmentation.boundaries``).
    centre : (3,) float64
        Centre of the cut the closed loop spans: its area centroid (a fan of
        triangles from the mean of its vertices), chord included.
    perimeter : float
        Length of the closed loop, chord included.
    closed : bool
        True when the loop closes along a mesh edge of the boundary (a whole
        loop), False for an open chain closed by its chord.
    """

    kind: str
    parts: tuple
    loop: np.ndarray
    centre: np.ndarray
    perimeter: float
    closed: bool = True

    def __post_init__(self):
        if self.kind not in ("segment", "open"):
            raise ValueError(f"kind must be 'segment' or 'open', got {self.kind!r}")
        _set(self, "parts", tuple(int(p) for p in self.parts))
        _set(self, "loop", _frozen_array(self.loop, np.int64, "loop", (None,)))
        _set(self, "centre", _frozen_array(self.centre, np.float64, "centre", (3,)))
        _set(self, "perimeter", float(self.perimeter))
        _set(self, "closed", bool(self.closed))


@dataclass(frozen=True, eq=False)
class Segmentation:
    """One label per face, one part per reference bone (ch. 5).

    Parameters
    ----------
    face_labels : (F,) int64
        Part of each face, ``0..count-1``; part ``i`` grew from reference bone ``i``.
    count : int
        Number of parts.
    boundaries : tuple of Boundary
        Every segment and open-end boundary loop.
    """

    face_labels: np.ndarray
    count: int
    boundaries: tuple = ()

    def __post_init__(self):
        labels = _frozen_array(self.face_labels, np.int64, "face_labels", (None,))
        _set(self, "face_labels", labels)
        _set(self, "count", int(self.count))
        _set(self, "boundaries", tuple(self.boundaries))
        if labels.size and (labels.min() < 0 or labels.max() >= self.count):
            raise ValueError(
                f"face_labels must lie in 0..{self.count - 1}, "
                f"found {int(labels.min())}..{int(labels.max())}"
            )

    def part_boundaries(self, part: int) -> list:
        """The boundaries of one part."""
        return [b for b in self.boundaries if part in b.parts]


# --------------------------------------------------------------------------- skeleton


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A forest of joints and bone nodes (ch. 6), as the rig report lists it.

    Parameters
    ----------
    positions : (J, 3) float64
        Rest position of every joint and node.
    parents : (J,) int64
        Parent index of each joint, ``-1`` for a root.  Parents come before
        their children (``parents[j] < j``).
    kinds : tuple of str
        One of :data:`JOINT_KINDS` per joint: ``junction`` joins three or more
        bones, ``boundary`` sits at the centre of a boundary between two parts,
        ``end`` at a free end, ``node`` is an interior node of a bone, ``joint``
        an articulation inside a bone (a tap or a bend of it).
    parts : (J,) int64
        The mesh part of the segment ``parent -> j`` (for a root: its own part).
    names : tuple of str
        A readable name per joint (``"part3_2"``, ``"arm_l_1"``...).
    """

    positions: np.ndarray
    parents: np.ndarray
    kinds: tuple
    parts: np.ndarray
    names: tuple = ()

    def __post_init__(self):
        pos = _frozen_array(self.positions, np.float64, "positions", (None, 3))
        n = len(pos)
        par = _frozen_array(self.parents, np.int64, "parents", (n,))
        if n and (np.any(par >= np.arange(n)) or np.any(par < -1)):
            raise ValueError("parents must satisfy -1 <= parents[j] < j (parents first)")
        kinds = tuple(str(k) for k in self.kinds)
        if len(kinds) != n or any(k not in JOINT_KINDS for k in kinds):
            raise ValueError(f"kinds must hold one of {JOINT_KINDS} per joint")
        parts = _frozen_array(self.parts, np.int64, "parts", (n,))
        names = tuple(str(s) for s in self.names) if self.names else tuple(
            f"joint_{j}" for j in range(n)
        )
        if len(names) != n:
            raise ValueError(f"names must hold one name per joint ({n}), got {len(names)}")
        for name, value in (("positions", pos), ("parents", par), ("kinds", kinds),
                            ("parts", parts), ("names", names)):
            _set(self, name, value)

    @property
    def n_joints(self) -> int:
        return len(self.positions)

    @cached_property
    def children(self) -> tuple:
        """Tuple of int arrays: the children of each joint."""
        out = [[] for _ in range(self.n_joints)]
        for j, p in enumerate(self.parents):
            if p >= 0:
                out[p].append(j)
        return tuple(np.array(c, dtype=np.int64) for c in out)

    @property
    def roots(self) -> np.ndarray:
        return np.flatnonzero(self.parents < 0)

    def is_articulation(self, j: int) -> bool:
        """True for a joint that is not an interior bone node."""
        return self.kinds[j] != "node"

    def bone_root(self, j: int) -> int:
        """The nearest ancestor of ``j`` that is not a node (the pivot of a drag)."""
        p = int(self.parents[j])
        while p >= 0 and self.kinds[p] == "node":
            p = int(self.parents[p])
        return p

    def bones(self) -> list:
        """Chains of joint indices between articulation joints.

        Each chain starts at an articulation joint (or a root), runs through
        nodes and ends at the next articulation joint (or a leaf).
        """
        chains = []
        for j in range(self.n_joints):
            if not (self.is_articulation(j) or self.parents[j] < 0):
                continue
            for c in self.children[j]:
                chain = [j, int(c)]
                while self.kinds[chain[-1]] == "node" and len(self.children[chain[-1]]) == 1:
                    chain.append(int(self.children[chain[-1]][0]))
                chains.append(np.array(chain, dtype=np.int64))
        return chains

    def subtree(self, j: int) -> np.ndarray:
        """``j`` and all its descendants, sorted."""
        mask = np.zeros(self.n_joints, bool)
        mask[j] = True
        for k in range(j + 1, self.n_joints):
            if self.parents[k] >= 0 and mask[self.parents[k]]:
                mask[k] = True
        return np.flatnonzero(mask)


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Skin weights: at most four influences per vertex (6.2.4, Eq. 6.2.2).

    A weight on joint ``j`` means the vertex follows the transform of the
    segment ``parent(j) -> j`` (see :class:`Pose`), which is also glTF's
    convention: a vertex weighted to node ``j`` moves with node ``j``.

    Parameters
    ----------
    joints : (V, 4) int64
        Influencing joints; unused slots hold joint 0 with weight 0.
    weights : (V, 4) float64
        Non-negative, each row summing to 1.
    nearest : (V,) int64
        The joint or node each vertex was mapped to (6.2.4 step 2).
    """

    joints: np.ndarray
    weights: np.ndarray
    nearest: np.ndarray

    def __post_init__(self):
        j = _frozen_array(self.joints, np.int64, "joints", (None, 4))
        w = _frozen_array(self.weights, np.float64, "weights", (len(j), 4))
        nn = _frozen_array(self.nearest, np.int64, "nearest", (len(j),))
        _set(self, "joints", j)
        _set(self, "weights", w)
        _set(self, "nearest", nn)

    def dense(self, n_joints: int) -> np.ndarray:
        """(V, J) float64 weight matrix."""
        out = np.zeros((len(self.joints), n_joints))
        rows = np.repeat(np.arange(len(self.joints)), 4)
        np.add.at(out, (rows, self.joints.ravel()), self.weights.ravel())
        return out


@dataclass(frozen=True, eq=False)
class Pose:
    """A rotation per joint and node, composed down the hierarchy.

    ``rotations[j]`` turns the segment ``parent(j) -> j`` and everything below
    ``j`` about the parent's (posed) position, expressed in the parent's rest
    frame; for a root it turns the whole tree about the root itself.  The
    transform of joint ``j`` is therefore
    ``T_j = T_parent(j) o Rot(rotations[j] about rest position of parent(j))``
    and a vertex weighted to ``j`` moves by ``T_j``.

    Parameters
    ----------
    rotations : (J, 3, 3) float64
        Proper rotation matrices; the identity everywhere is the rest pose.
    """

    rotations: np.ndarray

    def __post_init__(self):
        _set(self, "rotations", _frozen_array(self.rotations, np.float64, "rotations",
                                              (None, 3, 3)))

    @classmethod
    def identity(cls, n_joints: int) -> Pose:
        return cls(np.broadcast_to(np.eye(3), (n_joints, 3, 3)))

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.rotations, np.eye(3), atol=0, rtol=0))


def as_points(value: Sequence, name: str, dim: int = 3) -> np.ndarray:
    """Validate a user-given point list as an ``(N, dim)`` float64 array."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or infinity)")
    return arr


# --------------------------------------------------------------------------- orientation

#: Axis names accepted for an orientation, and their unit vectors.
AXES = {f"{s}{a}": np.array([float(a == "X"), float(a == "Y"), float(a == "Z")]) * (
    1.0 if s == "+" else -1.0) for s in "+-" for a in "XYZ"}


@dataclass(frozen=True)
class Orientation:
    """Which ways the character's up and front point, in the mesh file's coordinates.

    glTF's convention is up ``+Y`` and the front facing ``+Z`` (the default);
    a Z-up source drawn facing -Y (Blender's habit) is ``up="+Z",
    front="-Y"``.  The character's left is ``up x front`` (``+X`` for glTF).

    Parameters
    ----------
    up, front : str
        One of ``+X -X +Y -Y +Z -Z``, perpendicular to each other.
    """

    up: str = "+Y"
    front: str = "+Z"

    def __post_init__(self):
        for name in ("up", "front"):
            value = str(getattr(self, name)).strip().upper()
            if value in ("X", "Y", "Z"):
                value = "+" + value
            if value not in AXES:
                raise ValueError(f"{name} must be one of {', '.join(AXES)}, got "
                                 f"{getattr(self, name)!r}")
            _set(self, name, value)
        if self.up[1] == self.front[1]:
            raise ValueError(f"up and front must be different axes, got up={self.up} "
                             f"front={self.front}")

    @property
    def up_vector(self) -> np.ndarray:
        return AXES[self.up].copy()

    @property
    def front_vector(self) -> np.ndarray:
        return AXES[self.front].copy()

    @property
    def left_vector(self) -> np.ndarray:
        """The character's left: ``up x front``."""
        return np.cross(self.up_vector, self.front_vector)

    def to_gltf(self) -> np.ndarray:
        """(3, 3) rotation taking file coordinates to glTF's (left +X, up +Y, front +Z)."""
        return np.stack([self.left_vector, self.up_vector, self.front_vector])

    def to_dict(self) -> dict:
        return {"up": self.up, "front": self.front}
