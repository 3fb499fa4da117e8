"""The mesh's own mirror-symmetry plane, for drawing one side (issue 16).

Most characters are left-right symmetric, so a user can draw one side and
have the rig mirror it (``spec/sketch-format.md``, "Drawing one side"), and
the joint names can say ``.L`` and ``.R``.  The plane is found from the mesh,
not assumed to be ``x = 0``: a scan or a file exported in another frame is
turned and moved.  Not from the thesis; the method is the usual one for
approximate symmetry (a coarse search over plane directions, then a robust
reflective ICP, as in Mitra, Guibas and Pauly 2006 and Combès et al. 2008):

1. area-uniform samples of the surface, with their normals;
2. every direction of a sphere grid, the principal axes and the mesh's own
   axes (:func:`~skeletor_core.geometry.surface.mesh_frame`; the search runs
   in that frame, so a turned model gets its plane turned) as the normal of a
   plane through the centroid, scored by how much of the reflected sample
   lands on the surface;
3. the best few refined by reflective ICP: reflect, pair each sample with the
   nearest surface sample facing the same way, and fit the plane to the pairs
   in closed form, pairs farther than a shrinking tolerance left out, so that
   a raised arm or an accessory on one side does not pull the plane;
4. the confidence is the fraction of the surface area whose mirror image lies
   on the surface (within ``symmetry.tolerance`` of the diagonal, facing the
   same way); below ``symmetry.min_confidence`` the mesh has no plane.

The answer is cached on the mesh per parameter set (the way
:meth:`~skeletor_core.types.Mesh.trimesh` caches its ray engine).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .geometry.polylines import unit
from .geometry.surface import mesh_frame
from .params import Params, SymmetryParams
from .types import Mesh, _frozen_array, _set, as_points

__all__ = ["SymmetryPlane", "find_symmetry_plane", "reflection_matrix"]

# reflected points the coarse search looks up per batch: their (3, 8192) float64
# coordinates stay in the cache
_FEW_POINTS = 8192


@dataclass(frozen=True, eq=False)
class SymmetryPlane:
    """A mirror plane of a mesh.

    Parameters
    ----------
    normal : (3,) float64
        Unit normal; its sign carries no meaning (which side is the
        character's left is the naming module's choice).
    point : (3,) float64
        A point on the plane: the surface's centroid projected onto it.
    confidence : float
        Fraction of the surface area, in [0, 1], whose mirror image lies on
        the surface within ``tolerance``.
    residual : float
        Median distance from a matched sample's mirror image to the surface,
        as a fraction of the mesh's bounding-box diagonal.
    tolerance : float
        The matching distance used, same unit as ``residual``.
    """

    normal: np.ndarray
    point: np.ndarray
    confidence: float
    residual: float = 0.0
    tolerance: float = 0.0

    def __post_init__(self):
        n = _frozen_array(self.normal, np.float64, "normal", (3,))
        length = float(np.linalg.norm(n))
        if not np.isfinite(length) or length == 0:
            raise ValueError(f"normal must be a finite non-zero vector, got {n.tolist()}")
        n = n / length
        n.setflags(write=False)
        p = _frozen_array(self.point, np.float64, "point", (3,))
        if not np.all(np.isfinite(p)):
            raise ValueError(f"point must be finite, got {p.tolist()}")
        conf = float(self.confidence)
        if not 0.0 <= conf <= 1.0:
            raise ValueError(f"confidence must lie in [0, 1], got {conf}")
        _set(self, "normal", n)
        _set(self, "point", p)
        _set(self, "confidence", conf)
        _set(self, "residual", float(self.residual))
        _set(self, "tolerance", float(self.tolerance))

    @property
    def offset(self) -> float:
        """``d`` of the plane ``normal . x = d``."""
        return float(self.normal @ self.point)

    def signed_distance(self, points) -> np.ndarray:
        """(N,) float64: distance of each point (N, 3) to the plane, positive on the normal's side."""
        p = as_points(points, "points")
        return p @ self.normal - self.offset

    def reflect(self, points) -> np.ndarray:
        """(N, 3) float64: the mirror image of each point (N, 3)."""
        p = as_points(points, "points")
        return p - 2.0 * np.outer(p @ self.normal - self.offset, self.normal)

    def reflect_vectors(self, vectors) -> np.ndarray:
        """(N, 3) float64: the mirror image of each direction (N, 3) (no translation)."""
        v = as_points(vectors, "vectors")
        return v - 2.0 * np.outer(v @ self.normal, self.normal)

    def matrix(self) -> np.ndarray:
        """(4, 4) float64: the reflection as a homogeneous transform."""
        return reflection_matrix(self.normal, self.offset)

    def to_dict(self) -> dict:
        """The plane as the rig report's ``symmetry`` object."""
        return {"normal": np.round(self.normal, 6).tolist(),
                "point": np.round(self.point, 6).tolist(),
                "confidence": round(self.confidence, 4),
                "residual": round(self.residual, 6)}


def reflection_matrix(normal, offset: float) -> np.ndarray:
    """(4, 4) float64: reflection across ``normal . x = offset`` (``normal`` unit)."""
    n = np.asarray(normal, np.float64)
    out = np.eye(4)
    out[:3, :3] -= 2.0 * np.outer(n, n)
    out[:3, 3] = 2.0 * offset * n
    return out


# --------------------------------------------------------------------------- search


def find_symmetry_plane(mesh: Mesh, params: Params | None = None) -> SymmetryPlane | None:
    """The mesh's mirror-symmetry plane, or ``None`` when it has none.

    Parameters
    ----------
    mesh : Mesh
    params : Params, optional
        ``params.symmetry`` is used; defaults when omitted.

    Returns
    -------
    SymmetryPlane or None
        ``None`` is a normal answer (a hand, an arm, a chiral shape): fewer
        than ``symmetry.min_confidence`` of the surface mirrors onto itself.
        Cached on ``mesh`` per parameter set.
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    sp = (params or Params()).symmetry
    cache = mesh.__dict__.setdefault("_symmetry_planes", {})
    if sp not in cache:
        cache[sp] = _search(mesh, sp)
    return cache[sp]


def _surface_samples(mesh: Mesh, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform points on the surface (fixed seed) and their face normals."""
    area = mesh.face_areas
    total = float(area.sum())
    if mesh.n_faces == 0 or not total > 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    rng = np.random.default_rng(0)
    faces = np.searchsorted(np.cumsum(area) / total, rng.random(n), side="right")
    faces = np.minimum(faces, mesh.n_faces - 1)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.vertices[mesh.faces[faces]]
    pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    if "face_normals" in mesh.__dict__:
        return pts, mesh.face_normals[faces]
    # the normals of the sampled faces only, computed as Mesh.face_normals does (the same
    # numbers): a fresh mesh does not pay for all of them
    return pts, unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))


def _sphere_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread over a hemisphere (a plane's normal and its negative agree)."""
    k = np.arange(n) + 0.5
    z = k / n  # upper hemisphere only
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _reflect(points, normal, offset):
    # the same numbers as ``points - 2 * np.outer(points @ normal - offset, normal)``
    return points - 2.0 * ((points @ normal - offset)[:, None] * normal)


class _Samples:
    """Surface samples to reflect, with their normals, kept in the order a k-d tree holds them.

    Reflected neighbours looked up one after the other are faster to find; the
    answers are put back in the samples' own order (``points``, ``normals``),
    which the plane fit sums in.
    """

    def __init__(self, points: np.ndarray, normals: np.ndarray, rank: np.ndarray):
        self.points, self.normals = points, normals
        order = np.argsort(rank, kind="stable")
        self.ordered = np.ascontiguousarray(points[order])
        self.ordered_normals = np.ascontiguousarray(normals[order])
        self.back = np.empty(len(order), np.intp)
        self.back[order] = np.arange(len(order))

    def __len__(self):
        return len(self.points)


def _matches(tree, target_normals, samples: _Samples, planes, reach, max_angle_cos):
    """Pair each reflected sample with the nearest target sample within ``reach``.

    ``planes`` is a sequence of ``(normal, offset)``: the samples are reflected
    across each and all the images are looked up in one query (the coarse
    search's starts are refined side by side; each plane's numbers are the
    same as alone).  Returns, per plane and sample (C, N), the distance of
    the reflected sample to its match's tangent plane (a point-to-surface
    distance that does not grow with the sample spacing) and the match's
    index; ``inf`` and ``-1`` where there is none, or where the reflected
    normal and the match's lines disagree (a point that lands on the
    surface crosswise).  The lines, not the directions: the faces of a
    single-sided sheet (a wing, a cloak) may be wound either way, and a
    two-sided one has both layers in one place.
    """
    q = np.concatenate([_reflect(samples.ordered, n, d) for n, d in planes])
    dist, idx = tree.query(q, distance_upper_bound=reach)
    ok = np.isfinite(dist)
    idx = np.where(ok, idx, 0)
    # every row computed, the rows without a match masked: the same numbers row by row
    rn = np.concatenate([_reflect(samples.ordered_normals, n, 0.0) for n, _ in planes])
    tn = target_normals.take(idx, axis=0)
    ok &= np.abs(np.einsum("ij,ij->i", rn, tn)) >= max_angle_cos
    gap = np.abs(np.einsum("ij,ij->i", q - tree.data.take(idx, axis=0), tn))
    back = (samples.back + len(samples) * np.arange(len(planes))[:, None]).ravel()
    shape = (len(planes), len(samples))
    plane = np.where(ok, gap, np.inf)[back].reshape(shape)
    return plane, np.where(ok, idx, -1)[back].reshape(shape)


def _fit_plane(p: np.ndarray, m: np.ndarray, previous: np.ndarray):
    """The reflection that best maps ``p`` onto ``m`` and ``m`` onto ``p`` (least squares).

    With both directions of every pair, the offset is the normal's product with
    the centroid of the midpoints, and the normal the eigenvector of the
    smallest eigenvalue of ``sum (s s^T - t t^T)`` over centred sums ``s = p + m``
    and differences ``t = p - m``: it runs along the differences and across
    the spread of the midpoints.
    """
    mid = 0.5 * (p + m)
    c = mid.mean(axis=0)
    s = 2.0 * (mid - c)
    t = p - m
    _, vecs = np.linalg.eigh(s.T @ s - t.T @ t)
    n = vecs[:, 0]
    if n @ previous < 0:
        n = -n
    return n, float(n @ c)


class _Occupancy:
    """Which cells of a grid over the samples lie within about ``reach`` of one.

    The coarse search asks this of thousands of reflected points at once: an
    array lookup instead of a nearest-neighbour query each.
    """

    def __init__(self, points: np.ndarray, reach: float):
        lo, hi = points.min(axis=0), points.max(axis=0)
        # at most ~200 cells along the longest side, whatever the reach: memory stays bounded
        self.cell = max(0.5 * reach, float((hi - lo).max()) / 200.0, 1e-300)
        self.lo = lo - 2 * self.cell
        cells = np.floor((points - self.lo) / self.cell).astype(np.int64)
        shape = cells.max(axis=0) + 3
        grid = np.zeros(shape, bool)
        grid[tuple(cells.T)] = True
        # one cell around each occupied one (a 3x3x3 box, one axis at a time): every point
        # within one cell of a sample is in
        for axis in range(3):
            near = grid.copy()
            lower = [slice(None)] * 3
            upper = [slice(None)] * 3
            lower[axis], upper[axis] = slice(None, -1), slice(1, None)
            near[tuple(upper)] |= grid[tuple(lower)]
            near[tuple(lower)] |= grid[tuple(upper)]
            grid = near
        # and an empty layer around the grid, where every point outside it is looked up
        padded = np.zeros(shape + 2, bool)
        padded[1:-1, 1:-1, 1:-1] = grid
        self.flat = padded.ravel()
        self.strides = np.array([(shape[1] + 2) * (shape[2] + 2), shape[2] + 2, 1], np.float64)
        self.top = shape.astype(np.float64)

    def contains(self, coords: np.ndarray) -> np.ndarray:
        """Whether each point lies in an occupied cell.

        ``coords`` (3, B, S) holds the points' x, y and z (each a contiguous array, so
        that every step below runs on whole rows); it is overwritten.
        """
        cells = coords
        cells -= self.lo[:, None, None]
        cells /= self.cell
        np.floor(cells, out=cells)
        # a cell outside the grid goes to its empty layer (-1 or shape, +1 below): the
        # answer of a bounds test, without one
        np.maximum(cells, -1.0, out=cells)
        np.minimum(cells, self.top[:, None, None], out=cells)
        cells += 1.0
        # whole numbers below 2**53: the flat index is exact in floating point
        cells *= self.strides[:, None, None]
        flat = cells[0] + cells[1] + cells[2]
        return self.flat[flat.astype(np.intp)]


def _search(mesh: Mesh, sp: SymmetryParams) -> SymmetryPlane | None:
    if mesh.n_faces == 0 or not mesh.scale > 0:
        return None
    pts, nrm = _surface_samples(mesh, sp.samples)
    good = np.linalg.norm(nrm, axis=1) > 0
    pts, nrm = pts[good], nrm[good]
    if len(pts) < 16:
        return None
    # the search runs in the mesh's own frame (its principal axes about the samples'
    # centroid): its grid of directions, its occupancy cells and its starts turn with the
    # model, so a turned or moved model gets the same plane, turned with it
    frame = mesh_frame(mesh)
    origin = pts.mean(axis=0)
    pts, nrm = (pts - origin) @ frame.T, nrm @ frame.T
    diag = mesh.scale
    tol = sp.tolerance * diag
    wide = sp.coarse_tolerance_factor * tol
    cos_max = float(np.cos(np.radians(sp.max_normal_angle_deg)))
    centroid = pts.mean(axis=0)
    # mean distance between neighbouring samples: a mirror image on the surface is this
    # far from its nearest sample along the surface
    spacing = float(np.sqrt(mesh.face_areas.sum() / len(pts)))
    reach = tol + spacing

    # 1. coarse: every candidate direction as the normal of a plane through the centroid,
    #    scored by the fraction of reflected samples that land near the surface
    _, axes = np.linalg.eigh(np.cov((pts - centroid).T))
    cands = np.vstack([_sphere_directions(sp.directions), axes.T, np.eye(3)])
    coarse = pts[::max(1, len(pts) // sp.coarse_samples)]  # every k-th: the same as below
    rel = coarse - centroid
    coarse_xyz = np.ascontiguousarray(coarse.T)[:, None, :]  # (3, 1, S)
    occupied = _Occupancy(pts, wide)
    scores = np.empty(len(cands))
    block = max(1, 500_000 // len(coarse))  # directions per batch: memory stays bounded
    # the reflections of a few directions at a time: arrays that stay in the cache
    few = max(1, _FEW_POINTS // len(coarse))
    for i in range(0, len(cands), block):
        c = cands[i:i + block]
        along = 2.0 * (c @ rel.T)
        for j in range(0, len(c), few):
            # the reflected samples' x, y, z (3, few, S): coarse - along * c, as one product
            reflected = along[None, j:j + few, :] * c.T[:, j:j + few, None]
            np.subtract(coarse_xyz, reflected, out=reflected)
            inside = occupied.contains(reflected)
            scores[i + j:i + j + few] = np.count_nonzero(inside, axis=1) / len(coarse)
    starts = []
    cos_distinct = np.cos(np.radians(sp.distinct_deg))
    for i in np.argsort(-scores, kind="stable"):
        if all(abs(cands[i] @ cands[j]) < cos_distinct for j in starts):
            starts.append(int(i))
        if len(starts) == sp.refine:
            break

    # 2. refine each start briefly on the coarse samples, then the best one on more
    tree = cKDTree(pts)
    rank = np.empty(len(pts), np.intp)
    rank[tree.indices] = np.arange(len(pts))

    def samples(k):
        """Every k-th sample."""
        step = max(1, len(pts) // k)
        return _Samples(pts[::step], nrm[::step], rank[::step])

    def limit_at(it):
        shrink = max(0.0, 1.0 - it / sp.shrink_steps)
        return tol * (1.0 + (sp.coarse_tolerance_factor - 1.0) * shrink)

    def refine(planes, subset, iterations):
        """Reflective ICP of several planes side by side, one k-d query a step for all.

        Each plane takes the steps it would take alone: it stops when fewer than 8
        samples match, or once the tolerance has shrunk and it no longer moves.
        """
        planes = list(planes)
        active = list(range(len(planes)))
        for it in range(iterations):
            if not active:
                break
            limit = limit_at(it)
            plane, idx = _matches(tree, nrm, subset, [planes[c] for c in active],
                                  limit + spacing, cos_max)
            still = []
            for row, c in enumerate(active):
                ok = plane[row] <= limit
                if ok.sum() < 8:
                    continue
                n, d0 = planes[c]
                n_new, d_new = _fit_plane(subset.points[ok], pts.take(idx[row, ok], axis=0), n)
                moved = float(np.arccos(np.clip(n_new @ n, -1.0, 1.0)))
                shift = abs(d_new - d0)
                planes[c] = (n_new, d_new)
                if not (it >= sp.shrink_steps and moved < 1e-4 and shift < 1e-5 * diag):
                    still.append(c)
            active = still
        return planes

    def matched(planes, subset):
        plane = _matches(tree, nrm, subset, planes, reach, cos_max)[0]
        return np.where(plane <= tol, plane, np.inf)

    # the starts briefly on the coarse samples (the tolerance's shrink and one step more)
    quick = samples(sp.coarse_samples)
    quick_pts = quick.points
    planes = refine([(cands[i].copy(), float(cands[i] @ centroid)) for i in starts], quick,
                    sp.shrink_steps + 1)
    hits = np.isfinite(matched(planes, quick))
    rough = []
    for (n, d0), hit in zip(planes, hits):
        spread = float(np.mean(hit * np.abs(quick_pts @ n - d0)))
        rough.append((float(hit.mean()), spread, n, d0))
    # of the confident planes, the one across which the most surface mirrors farthest: a
    # standing figure is also nearly symmetric front to back (more so with an arm raised
    # sideways), but its limbs lie in that plane and mirroring across it doubles nothing
    top = max(r[0] for r in rough)
    eligible = [r for r in rough if r[0] >= min(top, sp.min_confidence)]
    _, _, n, d0 = max(eligible, key=lambda r: r[1])
    (n, d0), = refine([(n, d0)], samples(sp.fit_samples), sp.iterations)

    # 3. the confidence: the share of the surface (of all samples) that mirrors onto it
    dist = matched([(n, d0)], _Samples(pts, nrm, rank))[0]
    hit = np.isfinite(dist)
    conf = float(hit.mean())
    resid = float(np.median(dist[hit])) / diag if hit.any() else 1.0
    if conf < sp.min_confidence:
        return None
    # a point on the plane near the mesh's middle: the centroid projected onto it; both
    # back in the file's coordinates
    point = (centroid - (centroid @ n - d0) * n) @ frame + origin
    n = n @ frame
    return SymmetryPlane(normal=n, point=point, confidence=conf, residual=resid,
                         tolerance=sp.tolerance)
