"""Generated shapes with known answers, for tests, benchmarks and the bundled model.

Two generators:

* :func:`tube` sweeps a circle of (possibly varying) radius along a polyline
  with rotation-minimising frames and closes the ends: cylinders, bent tubes,
  grooved tubes.  Exact, watertight, numpy only.
* :func:`implicit_surface` contours a signed-distance function with marching
  cubes (scikit-image) and returns a watertight mesh: unions of capsules such
  as a T, a hand with fingers or a mannequin, with smooth junctions the way
  real characters have them.

Both return :class:`~skeletor_core.types.Mesh`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from skeletor_core.types import Camera, Mesh, SketchSession, Stroke

# --------------------------------------------------------------------------- swept tubes


def _resample_polyline(path: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / step)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, path[:, k]) for k in range(3)], axis=1), t


def tube(
    path: Sequence,
    radius: float | Callable[[np.ndarray], np.ndarray],
    sections: int = 32,
    ring_step: float | None = None,
    caps: str = "round",
) -> Mesh:
    """A closed tube swept along a polyline.

    Parameters
    ----------
    path : (P, 3) float
        The tube's axis.  Bends should be rounded (their radius larger than
        the tube's) or the surface folds over itself.
    radius : float or callable
        Constant radius, or a function of arc length ``s`` (an array) that
        returns the radius there (a groove, a taper).
    sections : int
        Vertices around each ring.
    ring_step : float, optional
        Spacing of rings along the axis; default: the ring's edge length.
    caps : {"round", "flat"}
        Hemispherical or flat ends.

    Returns
    -------
    Mesh
        Watertight, outward-facing.
    """
    path = np.asarray(path, dtype=np.float64)
    rfun = radius if callable(radius) else (lambda s, r=float(radius): np.full_like(s, r))
    r0 = float(np.max(rfun(np.array([0.0]))))
    step = ring_step or (2 * np.pi * r0 / sections)
    axis, s = _resample_polyline(path, step)
    rad = np.asarray(rfun(s), dtype=np.float64)
    tangents = np.gradient(axis, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    # rotation-minimising frames by double reflection (Wang et al. 2008)
    t0 = tangents[0]
    helper = np.array([1.0, 0.0, 0.0]) if abs(t0[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n0 = np.cross(t0, helper)
    n0 /= np.linalg.norm(n0)
    normals = [n0]
    for i in range(len(axis) - 1):
        v1 = axis[i + 1] - axis[i]
        c1 = v1 @ v1
        rl = normals[-1] - (2 / c1) * (v1 @ normals[-1]) * v1
        tl = tangents[i] - (2 / c1) * (v1 @ tangents[i]) * v1
        v2 = tangents[i + 1] - tl
        c2 = v2 @ v2
        nn = rl - (2 / c2) * (v2 @ rl) * v2 if c2 > 1e-20 else rl
        normals.append(nn / np.linalg.norm(nn))
    normals = np.array(normals)
    binormals = np.cross(tangents, normals)
    ang = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ca, sa = np.cos(ang), np.sin(ang)

    rings = []  # list of (centre, tangent, normal, binormal, radius)
    n_cap = max(2, sections // 4) if caps == "round" else 0
    for k in range(n_cap, 0, -1):  # start cap
        phi = 0.5 * np.pi * k / (n_cap + 0)
        rings.append((axis[0] - tangents[0] * rad[0] * np.sin(phi), normals[0], binormals[0],
                      rad[0] * np.cos(phi)))
    for i in range(len(axis)):
        rings.append((axis[i], normals[i], binormals[i], rad[i]))
    for k in range(1, n_cap + 1):  # end cap
        phi = 0.5 * np.pi * k / (n_cap + 0)
        rings.append((axis[-1] + tangents[-1] * rad[-1] * np.sin(phi), normals[-1], binormals[-1],
                      rad[-1] * np.cos(phi)))
    # the outermost cap rings collapse to points: replace them by pole vertices
    keep = [r for r in rings if r[3] > 1e-9 * r0]
    verts = []
    for c, nrm, bin_, r in keep:
        verts.append(c + r * (ca[:, None] * nrm + sa[:, None] * bin_))
    verts = np.concatenate(verts)
    nr = len(keep)
    start_pole = axis[0] - tangents[0] * rad[0] if caps == "round" else axis[0]
    end_pole = axis[-1] + tangents[-1] * rad[-1] if caps == "round" else axis[-1]
    verts = np.concatenate([verts, start_pole[None], end_pole[None]])
    sp, ep = nr * sections, nr * sections + 1
    faces = []
    j = np.arange(sections)
    jn = (j + 1) % sections
    for i in range(nr - 1):
        a = i * sections + j
        b = i * sections + jn
        c = (i + 1) * sections + j
        d = (i + 1) * sections + jn
        faces.append(np.stack([a, c, b], axis=1))
        faces.append(np.stack([b, c, d], axis=1))
    faces.append(np.stack([np.full(sections, sp), j, jn], axis=1))
    last = (nr - 1) * sections
    faces.append(np.stack([np.full(sections, ep), last + jn, last + j], axis=1))
    faces = np.concatenate(faces)
    mesh = Mesh(verts, faces)
    return _outward(mesh)


def _outward(mesh: Mesh) -> Mesh:
    """Flip all faces when the signed volume is negative."""
    tri = mesh.vertices[mesh.faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    if vol < 0:
        return Mesh(mesh.vertices, mesh.faces[:, ::-1], mesh.path)
    return mesh


def cylinder(length: float = 2.0, radius: float = 0.2, axis=(0.0, 1.0, 0.0),
             centre=(0.0, 0.0, 0.0), sections: int = 32, caps: str = "round") -> Mesh:
    """A straight tube centred at ``centre`` along ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    c = np.asarray(centre, float)
    return tube([c - a * length / 2, c + a * length / 2], radius, sections, caps=caps)


def bent_path(length_a: float, length_b: float, angle_deg: float, bend_radius: float,
              n_arc: int = 24) -> np.ndarray:
    """A polyline: a straight run up ``+y``, a circular bend, a straight run.

    ``angle_deg`` is the turn (90 gives an L); the bend is in the x-y plane
    and the corner of the two straight lines' extensions is at the origin.
    """
    th = np.radians(angle_deg)
    off = bend_radius * np.tan(th / 2)  # the arc's ends lie this far from the corner
    d1 = np.array([0.0, 1.0, 0.0])
    d2 = np.array([np.sin(th), np.cos(th), 0.0])
    p_start = -d1 * length_a
    a_end = -d1 * off
    p_end = d2 * length_b
    centre = a_end + np.array([bend_radius, 0.0, 0.0])
    v = a_end - centre
    arc = []
    for t in np.linspace(0, 1, n_arc):
        phi = -t * th
        rot = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
        arc.append(centre + rot @ v)
    arc = np.array(arc)
    return np.concatenate([p_start[None], arc, p_end[None]])


def bent_tube(length_a: float = 1.0, length_b: float = 1.0, angle_deg: float = 90.0,
              radius: float = 0.15, bend_radius: float | None = None,
              sections: int = 32) -> Mesh:
    """A tube with one bend; see :func:`bent_path` (the bend's corner is at the origin)."""
    bend_radius = bend_radius if bend_radius is not None else 1.5 * radius
    return tube(bent_path(length_a, length_b, angle_deg, bend_radius), radius, sections)


def grooved_tube(length: float = 2.0, radius: float = 0.2, groove_at: float = 0.7,
                 depth: float = 0.5, width: float = 0.08, sections: int = 32) -> Mesh:
    """A straight tube along ``+y`` from ``y = -length/2`` with a concave groove.

    The groove is centred ``groove_at`` of the way along (at
    ``y = -length/2 + groove_at*length``), narrows the radius by the fraction
    ``depth`` and has the Gaussian half-width ``width`` (absolute units).
    """
    y0 = -length / 2

    def rfun(s):
        return radius * (1 - depth * np.exp(-0.5 * ((s - groove_at * length) / width) ** 2))

    step = min(2 * np.pi * radius / sections, width / 3)
    return tube([[0, y0, 0], [0, y0 + length, 0]], rfun, sections, ring_step=step)


def flat_tube(length: float = 2.0, width: float = 0.2, thickness: float = 0.05,
              twist_deg: float = 90.0, scale: Callable[[np.ndarray], np.ndarray] | None = None,
              rings: int = 161, sections: int = 48) -> Mesh:
    """A straight flat limb along ``+y`` from ``y = -length/2``, twisting about its axis.

    Its sections are ellipses with the semi-axes ``width`` (along ``x`` at the
    start) and ``thickness`` (along ``z``), turned about ``y`` by ``twist_deg``
    from end to end (a wing or a forearm turning its flat side) and scaled by
    ``scale(t)`` (``t`` from 0 to 1 along it; default 1).  Flat caps close it.
    """
    t = np.linspace(0.0, 1.0, rings)
    k = np.ones(rings) if scale is None else np.asarray(scale(t), dtype=np.float64)
    phi = np.arange(sections) * (2.0 * np.pi / sections)
    u = width * k[:, None] * np.cos(phi)[None]
    w = thickness * k[:, None] * np.sin(phi)[None]
    turn = np.radians(twist_deg) * t[:, None]
    y = np.repeat((-0.5 * length + length * t)[:, None], sections, axis=1)
    ring = np.stack([np.cos(turn) * u - np.sin(turn) * w, y,
                     np.sin(turn) * u + np.cos(turn) * w], axis=2).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(sections), indexing="ij")
    a = (i * sections + j).ravel()
    b = (i * sections + (j + 1) % sections).ravel()
    side = np.concatenate([np.stack([a, a + sections, b], 1),
                           np.stack([b, a + sections, b + sections], 1)])
    n, last = len(ring), (rings - 1) * sections
    j = np.arange(sections)
    caps = np.concatenate([np.stack([np.full(sections, n), j, (j + 1) % sections], 1),
                           np.stack([np.full(sections, n + 1), last + (j + 1) % sections,
                                     last + j], 1)])
    verts = np.vstack([ring, [[0.0, -0.5 * length, 0.0], [0.0, 0.5 * length, 0.0]]])
    return Mesh(verts, np.concatenate([side, caps]))


# --------------------------------------------------------------------------- implicit shapes


def capsule_sdf(points: np.ndarray, a, b, r: float) -> np.ndarray:
    """Signed distance of ``points`` (N, 3) to the capsule with axis ``a b`` and radius ``r``."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ab = b - a
    t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) - r


def smooth_union(d: np.ndarray, blend: float) -> np.ndarray:
    """Smooth minimum over the first axis of ``d`` (K, N) (exponential blend)."""
    if blend <= 0:
        return d.min(axis=0)
    m = d.min(axis=0)
    return m - blend * np.log(np.exp(-(d - m) / blend).sum(axis=0))


def capsules_sdf(capsules: Sequence, blend: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """The SDF of a (smooth) union of capsules ``[(a, b, r), ...]``."""

    def sdf(points):
        return smooth_union(np.stack([capsule_sdf(points, a, b, r) for a, b, r in capsules]), blend)

    return sdf


def implicit_surface(sdf: Callable[[np.ndarray], np.ndarray], bounds, resolution: float,
                     smooth_iterations: int = 10) -> Mesh:
    """Contour ``sdf = 0`` by marching cubes into a watertight mesh.

    Parameters
    ----------
    sdf : callable
        Maps (N, 3) points to (N,) signed distances, negative inside.
    bounds : (2, 3) float
        Box to sample; it must contain the whole surface with a margin.
    resolution : float
        Grid spacing.
    smooth_iterations : int
        Taubin smoothing passes (keeps volume) to even out the marching-cubes
        triangles; 0 to skip.
    """
    from skimage.measure import marching_cubes

    bounds = np.asarray(bounds, dtype=np.float64)
    axes = [np.arange(bounds[0, k], bounds[1, k] + resolution, resolution) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sdf(grid).reshape(len(axes[0]), len(axes[1]), len(axes[2]))
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(resolution,) * 3)
    verts = verts + bounds[0]
    faces = faces[:, ::-1]  # skimage winds inward for negative-inside fields
    import trimesh

    tm = trimesh.Trimesh(verts, faces, process=True)
    tm.update_faces(tm.nondegenerate_faces())
    tm.remove_unreferenced_vertices()
    if smooth_iterations:
        trimesh.smoothing.filter_taubin(tm, iterations=smooth_iterations)
    # keep the largest piece only (marching cubes may leave specks at thin places)
    parts = tm.split(only_watertight=False)
    if len(parts) > 1:
        tm = max(parts, key=lambda p: len(p.faces))
    return _outward(Mesh(np.asarray(tm.vertices), np.asarray(tm.faces)))


def t_shape(arm: float = 1.0, radius: float = 0.15, blend: float = 0.03,
            resolution: float | None = None) -> Mesh:
    """Three tubes meeting at the origin: arms along ``-x``, ``+x`` and ``-y``."""
    caps = [((0, 0, 0), (-arm, 0, 0), radius), ((0, 0, 0), (arm, 0, 0), radius),
            ((0, 0, 0), (0, -arm, 0), radius)]
    m = arm + radius + 0.1
    res = resolution or radius / 6
    return implicit_surface(capsules_sdf(caps, blend), [[-m, -m, -radius - 0.1],
                                                        [m, radius + 0.1, radius + 0.1]], res)


def bar_with_flap(length: float = 1.0, radius: float = 0.1, ridge_to: float = 0.45,
                  flap_to: float = 0.65, flap_rise: float = 0.5, flap_radius: float = 0.025,
                  resolution: float = 0.01) -> Mesh:
    """A bar along ``+x`` whose top grows a flap that splits off it, like a dress's front.

    A ridge of radius ``flap_radius`` runs along the top (``+z``) of a capsule
    of radius ``radius`` from ``x = 0`` to ``ridge_to``, merged with it; from
    there it rises away from the bar (``flap_rise`` in ``z`` per unit of
    ``x``) and ends at ``x = flap_to``, free of the bar past about
    ``ridge_to + flap_radius / flap_rise``.  Seen from ``+z``, the bar's axis
    lies under the flap there: the first two surface layers are the flap's,
    and the bar goes on behind it past the flap's end.
    """
    top = (0.0, 0.0, radius)
    bend = (ridge_to, 0.0, radius)
    tip = (flap_to, 0.0, radius + flap_rise * (flap_to - ridge_to))
    sdf = capsules_sdf([((0.0, 0.0, 0.0), (length, 0.0, 0.0), radius),
                        (top, bend, flap_radius), (bend, tip, flap_radius)])
    m = 1.5 * radius
    return implicit_surface(sdf, [[-m, -m, -m], [length + m, m, tip[2] + m]], resolution,
                            smooth_iterations=0)


def head_over_neck(head_radius: float = 0.25, neck_radius: float = 0.06,
                   neck_back: float = 0.2, resolution: float = 0.01) -> Mesh:
    """A round head whose chin overhangs a thin neck set back under it, seen along ``z``.

    The head is a ball of ``head_radius`` around ``(0, 0.5, 0)``; the neck, a
    capsule of ``neck_radius`` from ``y = 0`` up into the head, lies
    ``neck_back`` behind it (``z = -neck_back``).  Between the head's bottom
    (``y = 0.5 - head_radius``) and the height where the head's section
    reaches back to the neck's front, a ray along ``-z`` at ``x = 0`` meets the
    chin's thin edge, a gap and then the neck: the first two layers are the
    chin's, and the head-and-neck the rest of a stroke up the head runs
    through goes on behind them.
    """
    sdf = capsules_sdf([((0.0, 0.49, 0.0), (0.0, 0.51, 0.0), head_radius),
                        ((0.0, 0.0, -neck_back), (0.0, 0.45, -neck_back), neck_radius)])
    m = 0.05
    return implicit_surface(sdf, [[-head_radius - m, -neck_radius - m, -neck_back - neck_radius - m],
                                  [head_radius + m, 0.5 + head_radius + m, head_radius + m]],
                            resolution, smooth_iterations=0)


def torso_with_arm(torso_radius: float = 0.3, arm_radius: float = 0.1, shoulder: float = 0.95,
                   arm_to: float = 1.2, resolution: float = 0.03) -> Mesh:
    """A torso (a capsule up ``y`` from 0 to 1) with an arm leaving its side along ``+x``.

    The arm is a capsule of ``arm_radius`` at height ``shoulder``, near the
    torso's top, out to ``x = arm_to``, blended into the torso.  Strokes up the
    chest to the shoulder and out along the arm meet at an angle at the
    torso's side: the section across their bisector is the torso's, whose
    centre lies up in its top, not on the arm.
    """
    sdf = capsules_sdf([((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), torso_radius),
                        ((0.0, shoulder, 0.0), (arm_to, shoulder, 0.0), arm_radius)], blend=0.03)
    m = torso_radius + 0.15
    return implicit_surface(sdf, [[-m, -m, -m], [arm_to + arm_radius + 0.15, 1.0 + m, m]],
                            resolution)


def torso_with_thin_arm(arm_z: float = 0.0, arm_radius: float = 0.06, shoulder: float = 0.95,
                        arm_to: float = 1.2, resolution: float = 0.02) -> Mesh:
    """A torso with walls at ``x = +-0.25`` and a thin arm leaving its side along ``+x``.

    The torso spans ``0 <= y <= 1``; its front and back (``z = +-(0.3 - 3.6
    x**2)``) curve in toward its sides, where it is 0.15 deep.  The arm is a
    capsule of ``arm_radius`` at height ``shoulder`` and depth ``arm_z``: 0
    leaves the side at the middle of the torso's depth (a shoulder); 0.015
    lies flush with its front (Figure 4-4's limb in front of a merged body).
    Seen from the front the layer distance jumps at the side, from the
    torso's depth to the arm's.
    """
    def sdf(p):
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        torso = np.max(np.stack([np.abs(x) - 0.25, np.abs(y - 0.5) - 0.5,
                                 np.abs(z) - (0.3 - 3.6 * x ** 2)]), axis=0)
        return np.minimum(torso, capsule_sdf(p, (0.0, shoulder, arm_z),
                                             (arm_to, shoulder, arm_z), arm_radius))

    return implicit_surface(sdf, [[-0.35, -0.1, -0.4], [arm_to + arm_radius + 0.1, 1.1, 0.4]],
                            resolution, smooth_iterations=0)


def palm_on_forearm(n_fingers: int = 3, pitch: float = 0.15, resolution: float = 0.015,
                    forearm_from: float = -1.0) -> Mesh:
    """A forearm up ``y`` to a flat palm (a slab in ``z = 0``) with straight fingers on top.

    The forearm is a capsule of radius 0.08 from ``y = forearm_from`` (-1) to the
    wrist at ``y = -0.45`` (a stump, as scanned hands are cut, when it is short); the palm a rounded box over ``|x| <= 0.22 + 0.04``,
    ``y`` from -0.44 to 0.24, 0.12 thick; the fingers capsules of radius 0.05
    from ``(x, 0.15)`` up to ``(x, 0.7)``, ``pitch`` apart.  Its metacarpals
    fan out from the wrist to the knuckles.
    """
    xs = (np.arange(n_fingers) - (n_fingers - 1) / 2) * pitch
    caps = [((0.0, forearm_from, 0.0), (0.0, -0.45, 0.0), 0.08)]
    caps += [((x, 0.15, 0.0), (x, 0.7, 0.0), 0.05) for x in xs]
    centre, half, round_ = np.array([0.0, -0.1, 0.0]), np.array([0.22, 0.3, 0.02]), 0.04

    def sdf(points):
        q = np.abs(points - centre) - half
        box = (np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
               - round_)
        return smooth_union(np.stack([box] + [capsule_sdf(points, a, b, r)
                                              for a, b, r in caps]), 0.01)

    return implicit_surface(sdf, [[-0.4, min(forearm_from, -0.45) - 0.2, -0.2], [0.4, 0.85, 0.2]],
                            resolution)


def forked_bar(length: float = 1.0, radius: float = 0.1, fork_at: float = 0.55,
               prong_radius: float = 0.035, prong_offset: float = 0.06,
               resolution: float = 0.015) -> Mesh:
    """A bar along ``+x`` that forks into two thin prongs at ``z = +-prong_offset``, like jaws.

    The bar (a capsule of ``radius`` from ``x = 0`` to ``fork_at + 0.05``) and
    the prongs (``fork_at`` to ``length``) are mirror images across ``z = 0``;
    a fin on top (``+y``, near ``x = 0.2``) leaves ``z = 0`` the only mirror
    plane.  Seen along ``z``, the rays past the bar's end meet one prong's two
    layers, a gap, and the other prong's: a thin minority of the stroke's
    layer distances, on a part lying across the plane.
    """
    z = prong_offset
    caps = [((0.0, 0.0, 0.0), (fork_at + 0.05, 0.0, 0.0), radius),
            ((fork_at, 0.0, z), (length, 0.0, z), prong_radius),
            ((fork_at, 0.0, -z), (length, 0.0, -z), prong_radius),
            ((0.1, 0.05, 0.0), (0.3, 0.18, 0.0), 0.03)]
    m = 1.5 * radius
    return implicit_surface(capsules_sdf(caps, 0.0), [[-m, -m, -m], [length + m, 0.25, m]],
                            resolution, smooth_iterations=0)


def wedge_with_fin(fin_depth: float = 0.1, fin_to: float = 0.4, fin_radius: float = 0.03,
                   resolution: float = 0.015) -> Mesh:
    """A body seen along its length (``+z``) with a fin inside it that comes out at one side.

    The body is a slab, ``x`` in [-0.3, 0.3], ``|y| <= 0.15``, from its back face
    ``z = 0.2`` to a slanted front face: its length along ``z`` falls from 0.7
    at ``x = -0.3`` to 0.15 at ``x = 0.3`` (a fish tapering toward its head,
    seen from its tail).  A thin fin along ``x`` at ``z = fin_depth`` runs
    from ``x = 0`` out of the body to ``x = fin_to``: seen along ``z``, only
    its tip past ``x = 0.3`` is free of the body.
    """

    def sdf(p):
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        front = 0.05 - (0.3 - x) * (0.55 / 0.6)
        body = np.max(np.stack([np.abs(y) - 0.15, x - 0.3, -0.3 - x, z - 0.2, front - z]), axis=0)
        fin = capsule_sdf(p, (0.0, 0.0, fin_depth), (fin_to, 0.0, fin_depth), fin_radius)
        return np.minimum(body, fin)

    return implicit_surface(sdf, [[-0.4, -0.25, -0.6], [fin_to + 0.1, 0.25, 0.3]], resolution,
                            smooth_iterations=0)


def body_before_sheet(depth: float = 0.3, slope: float = 2.0, sheet_half: float = 0.015,
                      sheet_width: float = 0.3, round_limb: bool = False,
                      resolution: float = 0.01) -> Mesh:
    """A body along ``y`` with a part along ``+x`` behind it, on its back (9000's wings).

    The body is a ridge ``depth`` deep: its back is the plane ``z = 0``, its
    front falls from ``z = depth`` at ``x = 0`` toward the back with ``slope``
    (depth per unit of ``x``), so a stroke along ``x`` slides off it onto the
    part without a jump.  The part lies behind the back, from ``x = 0`` to
    ``0.7``: a sheet ``2 sheet_half`` thick and ``sheet_width`` tall (a wing),
    or with ``round_limb`` a capsule of radius ``sheet_half`` (a limb whose
    root hides behind the body).
    """
    z = -sheet_half

    def sdf(p):
        x, y = p[:, 0], p[:, 1]
        body = np.max(np.stack([np.abs(y) - 0.25, -p[:, 2], p[:, 2] - depth + slope * np.abs(x)]),
                      axis=0)
        if round_limb:
            part = capsule_sdf(p, (0.0, 0.0, z), (0.7, 0.0, z), sheet_half)
        else:
            part = np.max(np.stack([np.abs(y) - 0.5 * sheet_width, -x, x - 0.7,
                                    np.abs(p[:, 2] - z) - sheet_half]), axis=0)
        return np.minimum(body, part)

    return implicit_surface(sdf, [[-0.25, -0.35, -0.1], [0.8, 0.35, depth + 0.1]], resolution,
                            smooth_iterations=0)


def limbs_merged_at_root(tip=(0.9, -0.7, 0.0), far_back: float = 0.35, radius: float = 0.08,
                         far_radius: float = 0.2, root_radius: float = 0.25,
                         resolution: float = 0.015) -> Mesh:
    """Two limbs leaving a ball at the origin, one behind the other (11814's fins at a slant).

    The near limb is a capsule of ``radius`` from the origin to ``tip``; the
    far one, of ``far_radius``, runs to ``tip`` moved ``far_back`` along
    ``-z``.  Seen along ``-z`` they cover each other: near the ball the two
    are merged (one span from the near limb's front to the far one's back),
    and only past ``(radius + far_radius) / far_back`` of their length do
    they part, the near limb in front of the far one behind a gap.
    """
    tip = np.asarray(tip, dtype=np.float64)
    far = tip + (0.0, 0.0, -far_back)

    def sdf(p):
        return np.minimum(np.linalg.norm(p, axis=1) - root_radius,
                          np.minimum(capsule_sdf(p, (0, 0, 0), tip, radius),
                                     capsule_sdf(p, (0, 0, 0), far, far_radius)))

    lo = np.minimum(np.minimum(tip, far) - far_radius, -root_radius) - 0.1
    hi = np.maximum(np.maximum(tip, far) + far_radius, root_radius) + 0.1
    return implicit_surface(sdf, [lo, hi], resolution, smooth_iterations=0)


def ridge_with_seam(seam_to: float = 0.009, seam: float = 0.006) -> Mesh:
    """:func:`body_before_sheet` made of exact planes, with a sliver of skin on the ridge.

    Three convex pieces: a prism (its back on ``z = 0`` from ``x = -0.15`` to
    ``0.15``, its ridge at ``z = 0.3``), a sheet behind it (``z`` from -0.03
    to 0, ``x`` from 0 to 0.7) and a plate ``seam`` thick lying on the
    prism's ``+x`` face from the ridge to ``x = seam_to`` (9000's chest seam:
    a ray there meets the plate's two layers, then the prism's, the prism's
    back and the sheet's front coinciding).
    """
    import trimesh

    def hull(points):
        h = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
        return np.asarray(h.vertices), np.asarray(h.faces)

    ys = (-0.25, 0.25)
    prism = [(x, y, z) for y in ys for x, z in ((-0.15, 0.0), (0.15, 0.0), (0.0, 0.3))]
    sheet = [(x, y, z) for x in (0.0, 0.7) for y in (-0.15, 0.15) for z in (-0.03, 0.0)]
    plate = [(x, y, 0.3 - 2.0 * x + dz) for x in (0.0, seam_to) for y in (-0.05, 0.05)
             for dz in (0.0, seam)]
    vs, fs, n = [], [], 0
    for pts in (prism, sheet, plate):
        v, f = hull(pts)
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return _outward(Mesh(np.vstack(vs), np.vstack(fs)))


def hand_with_fingers(n_fingers: int = 2, finger_length: float = 0.8, finger_radius: float = 0.08,
                      gap: float = 0.05, palm_radius: float = 0.25, blend: float = 0.02,
                      resolution: float | None = None) -> tuple[Mesh, list]:
    """A palm capsule with parallel fingers along ``+y``; returns the mesh and the finger axes.

    ``gap`` is the free space between neighbouring fingers (the fake-adjacent
    case of Figure 4-9c when small).
    """
    pitch = 2 * finger_radius + gap
    xs = (np.arange(n_fingers) - (n_fingers - 1) / 2) * pitch
    half = max(xs.max() + finger_radius, palm_radius)
    palm = ((-half + palm_radius * 0.5, 0, 0), (half - palm_radius * 0.5, 0, 0), palm_radius)
    fingers = [((x, palm_radius * 0.5, 0), (x, palm_radius * 0.5 + finger_length, 0),
                finger_radius) for x in xs]
    caps = [palm] + fingers
    res = resolution or finger_radius / 4
    lo = [-half - palm_radius - 0.1, -palm_radius - 0.1, -palm_radius - 0.1]
    hi = [half + palm_radius + 0.1, palm_radius + finger_length + finger_radius + 0.1,
          palm_radius + 0.1]
    mesh = implicit_surface(capsules_sdf(caps, blend), [lo, hi], res)
    return mesh, [(np.array(a), np.array(b)) for a, b, _ in fingers]



def star(tips=((1.4, 0.0, 0.0), (-0.5, 0.8, 0.0), (-0.5, -0.8, 0.0)), radius: float = 0.15,
         blend: float = 0.03, resolution: float | None = None) -> Mesh:
    """Tubes from the origin to each of ``tips`` (in the ``z = 0`` plane), meeting there."""
    tips = np.asarray(tips, dtype=np.float64)
    caps = [((0.0, 0.0, 0.0), tuple(t), radius) for t in tips]
    pad = radius + 0.1
    lo = np.minimum(tips.min(axis=0), 0.0) - pad
    hi = np.maximum(tips.max(axis=0), 0.0) + pad
    return implicit_surface(capsules_sdf(caps, blend), [lo, hi], resolution or radius / 6)

# --------------------------------------------------------------------------- strokes


def camera_looking_at(target, direction=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0),
                      distance: float = 10.0, parallel_scale: float = 1.5,
                      window_size=(800, 600), parallel: bool = True,
                      view_angle: float = 30.0) -> Camera:
    """A camera looking along ``direction`` at ``target`` from ``distance`` away."""
    target = np.asarray(target, float)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    return Camera(position=target - d * distance, focal_point=target, view_up=up,
                  parallel_projection=parallel, parallel_scale=parallel_scale,
                  view_angle=view_angle, window_size=window_size)


def stroke_along(camera: Camera, points3d, n: int = 40, jitter: float = 0.0,
                 seed: int = 0) -> Stroke:
    """The stroke a user would draw over the 3D polyline ``points3d`` under ``camera``.

    The polyline is resampled to ``n`` points, projected to the screen and
    optionally jittered by ``jitter`` pixels (Gaussian).
    """
    pts = np.asarray(points3d, float)
    res, _ = _resample_polyline(pts, max(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
                                         / max(n - 1, 1), 1e-12))
    pix, _ = camera.project(res)
    if jitter:
        pix = pix + np.random.default_rng(seed).normal(0, jitter, pix.shape)
    return Stroke(camera, pix)


# --------------------------------------------------------------------------- symmetry


def figure(arm_raise_deg: float = 0.0, accessory: bool = False,
           resolution: float = 0.03) -> Mesh:
    """A standing figure of capsules, mirror-symmetric across ``x = 0`` and nothing else.

    Y up, facing +z (feet and a nose forward, so that it is not symmetric front
    to back), 1.8 tall, arms down at 45 degrees.  ``arm_raise_deg`` lifts its
    left (+x) arm sideways by that angle (in the front-back plane of its
    limbs); ``accessory`` hangs a bag on its right hip.  Both break the
    symmetry a little, as a real model's pose or props do.
    """
    caps = [((0.0, 0.95, 0.0), (0.0, 1.35, 0.0), 0.15),     # torso
            ((0.0, 1.58, 0.0), (0.0, 1.66, 0.0), 0.11),     # head
            ((0.0, 1.60, 0.09), (0.0, 1.60, 0.14), 0.025)]  # nose
    for side in (-1.0, 1.0):
        angle = np.radians(45.0 + (arm_raise_deg if side > 0 else 0.0))
        sh = np.array([0.2 * side, 1.36, 0.0])
        hand = sh + 0.62 * np.array([np.sin(angle) * side, -np.cos(angle), 0.0])
        hip, ankle = np.array([0.09 * side, 0.9, 0.0]), np.array([0.11 * side, 0.08, 0.0])
        caps += [(sh, hand, 0.05), (hip, ankle, 0.07),
                 (ankle, ankle + np.array([0.0, -0.02, 0.16]), 0.045)]
    if accessory:
        caps.append(((-0.2, 0.95, 0.06), (-0.2, 0.78, 0.06), 0.07))
    return implicit_surface(capsules_sdf(caps, blend=0.02),
                            [[-1.0, -0.1, -0.3], [1.0, 1.9, 0.35]], resolution)


def body_over_legs_piece(resolution: float = 0.03) -> Mesh:
    """A torso and, as a separate piece, both legs (a game asset's trousers).

    Y up, mirror-symmetric across ``x = 0``.  The torso is a capsule along
    ``y`` from 1.0 to 1.5 (radius 0.16); the legs are one piece of their own,
    two capsules from the hips (``x = +-0.1, y = 0.95``) to the ankles
    (``x = +-0.12, y = 0.12``) joined by a crotch bridge, slightly behind the
    torso's axis (``z = -0.02``).  The two pieces overlap and share no vertex
    (9000's leg sheets behind its body).
    """
    torso = implicit_surface(capsules_sdf([((0.0, 1.0, 0.0), (0.0, 1.5, 0.0), 0.16)]),
                             [[-0.4, 0.6, -0.4], [0.4, 1.9, 0.4]], resolution)
    caps = [((0.1 * s, 0.95, -0.02), (0.12 * s, 0.12, -0.02), 0.07) for s in (-1.0, 1.0)]
    caps.append(((-0.1, 0.95, -0.02), (0.1, 0.95, -0.02), 0.07))
    legs = implicit_surface(capsules_sdf(caps, blend=0.02),
                            [[-0.4, -0.1, -0.3], [0.4, 1.2, 0.3]], resolution)
    return _pieces([torso, legs])


def cylinder_with_inner_sheet(sheet_z: float = 0.15, sheet_to: float = -0.55) -> Mesh:
    """:func:`cylinder` (along ``y``, radius 0.2, ``y`` from -1 to 1) with an open sheet
    inside, just behind its front skin: a square in the plane ``z = sheet_z`` over ``x``
    from -0.1 to 0.1 and ``y`` from -0.9 to ``sheet_to`` (a collar inside a body, 17364's
    chest).  Seen along ``z``, a ray over it meets three layers: the skin, the sheet and
    the back skin."""
    xs, ys = np.linspace(-0.1, 0.1, 5), np.linspace(-0.9, sheet_to, 8)
    x, y = np.meshgrid(xs, ys)
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, sheet_z)])
    n = len(xs)
    faces = [(a, a + 1, a + n) for a in range((len(ys) - 1) * n) if (a + 1) % n] + [
        (a + 1, a + n + 1, a + n) for a in range((len(ys) - 1) * n) if (a + 1) % n]
    return _pieces([cylinder(), Mesh(vertices, np.array(faces, dtype=np.int64))])


def head_with_eyes(eye_x: float = 0.7, eye_r: float = 0.035, eye_z: float = 0.05,
                   resolution: float = 0.015) -> Mesh:
    """A head: a capsule along ``x`` (radius 0.12, ``x`` from 0 to 0.8, a fin on top
    near ``x = 0.2`` so that ``z = 0`` is its only mirror plane), with two eye spheres
    inside it, pieces of their own, at ``x = eye_x``, ``z = +-eye_z``.  Seen along
    ``z``, a ray over an eye meets the skin, the eye's two sides, the far eye's and the
    far skin: its first two layers are the skin and the near eye."""
    import trimesh

    caps = [((0.0, 0.0, 0.0), (0.8, 0.0, 0.0), 0.12), ((0.1, 0.1, 0.0), (0.3, 0.22, 0.0), 0.03)]
    head = implicit_surface(capsules_sdf(caps, 0.0), [[-0.2, -0.2, -0.2], [1.0, 0.3, 0.2]],
                            resolution, smooth_iterations=0)
    eyes = []
    for z in (eye_z, -eye_z):
        s = trimesh.creation.icosphere(3, eye_r)
        eyes.append(Mesh(np.asarray(s.vertices) + [eye_x, 0.02, z], np.asarray(s.faces)))
    return _pieces([head] + eyes)


ARM_ELBOW_X = 0.75


def torso_with_arms(pieces: str = "one", ring_x: float | None = None,
                    resolution: float = 0.025) -> Mesh:
    """A torso with two straight arms, as one piece or as a game asset's pieces.

    Y up, mirror-symmetric across ``x = 0``.  The torso is a capsule along
    ``y`` from 0 to 1 (radius 0.3); each arm two capsules of radius 0.09 at
    ``y = 0.85`` (upper arm ``|x|`` 0.2-0.7, forearm 0.8-1.3), a shallow elbow
    waist at ``|x| = ARM_ELBOW_X``.  ``pieces``: ``"one"``, one surface;
    ``"arms"``, each arm a piece of its own sunk into the torso (a sleeve
    modelled apart); ``"segments"``, the upper arms and the forearms pieces of
    their own (a robot's or a segmented game arm), overlapping at the elbow.  ``ring_x``: a thin ring (a cuff, a bracelet, an elbow
    pad) sunk into each arm at ``|x| = ring_x``, a piece of its own.
    """
    torso = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.3)

    def arm(s):
        return [((0.2 * s, 0.85, 0.0), (0.7 * s, 0.85, 0.0), 0.09),
                ((0.8 * s, 0.85, 0.0), (1.3 * s, 0.85, 0.0), 0.09)]

    if pieces == "one":
        parts = [implicit_surface(capsules_sdf([torso] + arm(1.0) + arm(-1.0)),
                                  [[-1.6, -0.5, -0.5], [1.6, 1.5, 0.5]], resolution)]
    elif pieces in ("arms", "segments"):
        parts = [implicit_surface(capsules_sdf([torso]), [[-0.5, -0.5, -0.5], [0.5, 1.5, 0.5]],
                                  resolution)]
        box = [[-1.6, 0.5, -0.4], [1.6, 1.2, 0.4]]
        for s in (-1.0, 1.0):
            if pieces == "arms":
                parts.append(implicit_surface(capsules_sdf(arm(s)), box, resolution))
            else:
                parts += [implicit_surface(capsules_sdf([c]), box, resolution) for c in arm(s)]
    else:
        raise ValueError(f"pieces must be 'one', 'arms' or 'segments', got {pieces!r}")
    if ring_x is not None:
        import trimesh

        for s in (-1.0, 1.0):
            t = trimesh.creation.torus(major_radius=0.085, minor_radius=0.015,
                                       major_sections=48, minor_sections=12)
            t.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
            t.apply_translation([ring_x * s, 0.85, 0.0])
            parts.append(Mesh(np.asarray(t.vertices, float), np.asarray(t.faces)))
    return parts[0] if len(parts) == 1 else _pieces(parts)


def torso_with_arms_session() -> tuple:
    """``(camera, session)``: the torso stroked up to the shoulders, each arm in one
    stroke from there to past the hand."""
    cam = camera_looking_at((0.0, 0.5, 0.0), parallel_scale=1.6)
    lines = [[(0.0, -0.2, 0.0), (0.0, 0.85, 0.0)]]
    lines += [[(0.0, 0.85, 0.0), (1.38 * s, 0.85, 0.0)] for s in (-1.0, 1.0)]
    return cam, SketchSession(tuple(stroke_along(cam, ln, n=40) for ln in lines))


def _pieces(meshes) -> Mesh:
    """One mesh of several pieces (connected components), no vertex shared."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
    return Mesh(np.vstack([m.vertices for m in meshes]),
                np.vstack([m.faces + o for m, o in zip(meshes, offsets)]))


def chiral_chain(resolution: float = 0.03) -> Mesh:
    """Four capsules of different lengths along x, y, z and back across: no plane maps it
    onto itself (its mirror image is the other-handed chain), and none holds more than two
    of its pieces."""
    pts = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.8, 0.0), (1.0, 0.8, 0.7), (0.6, 1.2, 0.7)]
    radii = (0.12, 0.1, 0.09, 0.08)
    caps = [(pts[k], pts[k + 1], radii[k]) for k in range(4)]
    return implicit_surface(capsules_sdf(caps, blend=0.02),
                            [[-0.25, -0.25, -0.25], [1.25, 1.45, 0.95]], resolution)
# --------------------------------------------------------------------------- textured models


def png_bytes(rgb: np.ndarray) -> bytes:
    """A PNG file of an (H, W, 3) uint8 image, written with zlib (no imaging library)."""
    import struct
    import zlib

    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def test_texture(size: int = 64) -> np.ndarray:
    """(size, size, 3) uint8: a checker over a colour gradient, to see UVs by eye."""
    y, x = np.mgrid[0:size, 0:size]
    check = ((x // 8 + y // 8) % 2).astype(float)
    img = np.stack([x / size, y / size, 0.5 + 0.3 * check], axis=2) * 255
    return img.astype(np.uint8)


def cylindrical_uvs(mesh: Mesh, axis: int = 1):
    """UVs around ``axis`` with a seam at the back: ``(positions, uvs, faces, welded)``.

    ``u`` is the angle around the axis (through the mesh centre), ``v`` the
    height.  A face that crosses the seam gets its own copies of the vertices
    on the far side (``u + 1``), so the UV layout has real seams: positions
    there repeat, each copy with its own UV.  ``welded[i]`` is the mesh vertex
    of output vertex ``i``.
    """
    v = mesh.vertices
    c = v.mean(axis=0)
    a, b = [k for k in range(3) if k != axis]
    u = (np.arctan2(v[:, a] - c[a], v[:, b] - c[b]) / (2 * np.pi)) + 0.5
    lo, hi = v[:, axis].min(), v[:, axis].max()
    t = (v[:, axis] - lo) / (hi - lo)
    fu = u[mesh.faces]
    crossing = fu.max(axis=1) - fu.min(axis=1) > 0.5
    positions = [v]
    uvs = [np.stack([u, 1.0 - t], axis=1)]
    welded = [np.arange(mesh.n_vertices)]
    faces = mesh.faces.copy()
    extra = {}
    n = mesh.n_vertices
    for f in np.flatnonzero(crossing):
        for k in range(3):
            vi = int(mesh.faces[f, k])
            if u[vi] < 0.5:
                if vi not in extra:
                    extra[vi] = n + len(extra)
                faces[f, k] = extra[vi]
    if extra:
        ids = np.array(list(extra.keys()))
        positions.append(v[ids])
        uvs.append(np.stack([u[ids] + 1.0, 1.0 - t[ids]], axis=1))
        welded.append(ids)
    return np.concatenate(positions), np.concatenate(uvs), faces, np.concatenate(welded)


def write_textured_obj(mesh: Mesh, folder, name: str = "textured", split_axis: int = 1):
    """An OBJ + MTL + PNG of ``mesh`` with cylindrical UVs and two materials.

    Faces whose centroid lies above the middle along ``split_axis`` get the
    textured material ``skin`` (``map_Kd`` the PNG), the others a plain
    ``cloth`` (``Kd`` only).  Returns the OBJ path.
    """
    from pathlib import Path

    folder = Path(folder)
    positions, uvs, faces, _ = cylindrical_uvs(mesh)
    png = png_bytes(test_texture())
    (folder / f"{name}.png").write_bytes(png)
    (folder / f"{name}.mtl").write_text(
        f"newmtl skin\nKd 1 1 1\nmap_Kd {name}.png\n\nnewmtl cloth\nKd 0.2 0.3 0.8\nd 1\n")
    mid = 0.5 * (mesh.vertices[:, split_axis].min() + mesh.vertices[:, split_axis].max())
    upper = mesh.face_centroids[:, split_axis] > mid
    lines = [f"mtllib {name}.mtl", f"o {name}"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in positions]
    lines += [f"vt {s:.9g} {1.0 - tv:.9g}" for s, tv in uvs]  # OBJ's v runs up
    for material, mask in (("skin", upper), ("cloth", ~upper)):
        lines.append(f"usemtl {material}")
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces[mask]]
    path = folder / f"{name}.obj"
    path.write_text("\n".join(lines) + "\n")
    return path


def write_two_material_gltf(mesh: Mesh, path, split_axis: int = 1):
    """A glTF of ``mesh`` as two primitives (upper and lower half), each with a material.

    The upper one is textured (TEXCOORD_0, an embedded PNG), the lower one a
    plain red; both carry normals.  Returns the path.
    """
    from skeletor_core.io.gltf_file import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, BufferBuilder, \
        write_gltf

    positions, uvs, faces, welded = cylindrical_uvs(mesh)
    normals = np.asarray(mesh.vertex_normals)[welded]
    mid = 0.5 * (mesh.vertices[:, split_axis].min() + mesh.vertices[:, split_axis].max())
    upper = mesh.face_centroids[:, split_axis] > mid
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "body", "mesh": 0}], "meshes": [{"name": "body", "primitives": []}],
           "materials": [
               {"name": "skin", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                         "metallicFactor": 0.0}},
               {"name": "cloth", "pbrMetallicRoughness": {
                   "baseColorFactor": [0.8, 0.1, 0.1, 1.0], "metallicFactor": 0.0}}],
           "textures": [{"source": 0, "sampler": 0}],
           "samplers": [{"wrapS": 10497, "wrapT": 10497}]}
    blob = BufferBuilder(doc)
    for material, mask in ((0, upper), (1, ~upper)):
        used = np.unique(faces[mask])
        remap = np.full(len(positions), -1)
        remap[used] = np.arange(len(used))
        attrs = {"POSITION": blob.accessor(positions[used].astype(np.float32), "VEC3",
                                           ARRAY_BUFFER, bounds=True),
                 "NORMAL": blob.accessor(normals[used].astype(np.float32), "VEC3", ARRAY_BUFFER)}
        if material == 0:
            attrs["TEXCOORD_0"] = blob.accessor(uvs[used].astype(np.float32), "VEC2",
                                                ARRAY_BUFFER)
        doc["meshes"][0]["primitives"].append({
            "attributes": attrs, "material": material,
            "indices": blob.accessor(remap[faces[mask]].ravel().astype(np.uint32), "SCALAR",
                                     ELEMENT_ARRAY_BUFFER)})
    doc["images"] = [{"bufferView": blob.view(png_bytes(test_texture())),
                      "mimeType": "image/png"}]
    write_gltf(path, doc, bytes(blob.data))
    return path
