"""The deformation check: bend every articulation joint and measure the damage (issue 13).

Before a rig is exported, each articulation joint is bent through a small
range of motion, ``check_angle_deg`` both ways about two axes perpendicular
to each bone that starts there, with the chosen deformer.  Per joint the
check records the worst of those bends: the new self-intersecting triangle
pairs near the joint, the change of the enclosed volume, and the largest
edge stretch near the joint.  A joint whose figures pass the thresholds of
:class:`~skeletor_core.params.DeformParams` is flagged: there a stroke, a
joint edit or the weights need a look.  Not from the thesis.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..checks import check_mesh, check_skeleton, check_weights
from ..params import Params
from ..types import Mesh, Skeleton, SkinWeights
from .dqs import dual_quaternion_skinning
from .intersections import PosedPairs, RestPairs
from .lbs import apply_blended, blend_transforms, weight_matrix
from .pose import drag, joint_transforms
from .volume import det3, closed_faces

__all__ = ["BendCheck", "JointCheck", "bend_axes", "check_deformation", "check_report",
           "vertex_badness"]

#: the joint's neighbourhood, in local radii (the median distance to the joint of
#: the vertices that blend across it): where its pairs and stretch are counted
NEAR_RADII = 2.5


@dataclass(frozen=True)
class BendCheck:
    """One bend of a bone about its root joint."""

    tip: int
    axis: tuple
    angle_deg: float
    new_pairs: int
    volume_change: float
    edge_stretch: float


@dataclass(frozen=True, eq=False)
class JointCheck:
    """The worst of the bends at one articulation joint.

    Attributes
    ----------
    joint : int
    bends : tuple of BendCheck
        Empty for an end joint (nothing below it to bend).
    new_pairs : int
        Most new self-intersecting pairs near the joint in one bend.
    volume_change : float
        Largest relative change of the enclosed volume of the closed parts,
        as a fraction of the volume near the joint (``pi r^2`` times the
        neighbourhood's length).
    edge_stretch : float
        Largest relative change of an edge's length near the joint.
    badness : float
        The largest of the three over its threshold: above 1 is flagged.
    near : (N,) int64
        The vertices of the joint's neighbourhood (for colouring).
    """

    joint: int
    bends: tuple
    new_pairs: int
    volume_change: float
    edge_stretch: float
    badness: float
    near: np.ndarray

    @property
    def flagged(self) -> bool:
        return self.badness > 1.0


def bend_axes(skeleton: Skeleton, root: int, tip: int) -> np.ndarray:
    """(2, 3): two unit axes perpendicular to the bone ``root -> tip``.

    The first is the character's left-right axis (x) made perpendicular to
    the bone, or the vertical (y) for a bone that runs along x; the second is
    perpendicular to both.
    """
    d = skeleton.positions[tip] - skeleton.positions[root]
    u = d / np.linalg.norm(d)
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.7 else np.array([0.0, 1.0, 0.0])
    a = a - (a @ u) * u
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(u, a)])


def _bones_at(skeleton: Skeleton):
    """{root joint: [tips]} of the bones between articulation joints that have a length."""
    out = {}
    for chain in skeleton.bones():
        a, b = int(chain[0]), int(chain[-1])
        if np.linalg.norm(skeleton.positions[b] - skeleton.positions[a]) > 0:
            out.setdefault(a, []).append(b)
    return out


def check_deformation(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                      method: str = "laplacian", params: Params | None = None,
                      deformer=None) -> list:
    """Bend every articulation joint and measure each (see the module's docstring).

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    method : {"laplacian", "lbs", "dqs"}
    params : Params, optional
        ``params.deform`` gives the angle, the thresholds and the deformer's
        settings.
    deformer : LaplacianDeformer, optional
        One already made for this rig (the app's), to reuse its setup.

    Returns
    -------
    list of JointCheck
        One per articulation joint, in joint order.
    """
    from .laplacian import METHODS, LaplacianDeformer

    check_mesh(mesh)
    check_skeleton(skeleton)
    check_weights(weights, mesh.n_vertices, skeleton.n_joints)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    params = params or Params()
    p = params.deform
    if not 0 < p.check_angle_deg <= 180:
        raise ValueError(f"params.deform.check_angle_deg must be in (0, 180], "
                         f"got {p.check_angle_deg}")
    W = weight_matrix(weights, skeleton.n_joints)
    if method == "laplacian" and deformer is None:
        deformer = LaplacianDeformer(mesh, skeleton, weights, params)
    faces = mesh.faces
    # the rest mesh counted once: each bend's pairs are counted from it
    rest = RestPairs(mesh.vertices, faces)
    rest_pairs = set(map(tuple, rest.pairs.tolist()))
    closed = closed_faces(mesh)
    volume = _Volume(mesh.vertices, faces[closed])
    e = mesh.edges
    rest_len = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    bones = _bones_at(skeleton)
    out = []
    for j in range(skeleton.n_joints):
        if not skeleton.is_articulation(j):
            continue
        tips = bones.get(j, [])
        pos = skeleton.positions[j]
        bends = []
        # the joint's neighbourhood: its local radius from the vertices that follow
        # both sides (the first bone's), else the distance to the nearest vertex
        dist = np.linalg.norm(mesh.vertices - pos, axis=1)
        radius = float(dist.min()) if len(dist) else 0.0
        below = np.zeros(skeleton.n_joints)
        for t in tips:
            below[skeleton.subtree(_first_after(skeleton, j, t))] = 1.0
        share = np.asarray(W @ below).ravel()
        blend = (share > p.blend_tolerance) & (share < 1.0 - p.blend_tolerance)
        if blend.any():
            radius = float(np.median(dist[blend]))
        radius = max(radius, 1e-9 * mesh.scale)
        near = dist <= NEAR_RADII * radius
        near_faces = near[faces].any(axis=1)
        near_edges = near[e[:, 0]] & near[e[:, 1]]
        local_volume = np.pi * radius ** 2 * 2.0 * NEAR_RADII * radius
        for t in tips:
            if deformer is not None:
                deformer.select(t)
            for axis in bend_axes(skeleton, j, t):
                for sign in (1.0, -1.0):
                    angle = sign * p.check_angle_deg
                    target = pos + Rotation.from_rotvec(np.radians(angle) * axis).apply(
                        skeleton.positions[t] - pos)
                    pose = drag(skeleton, None, t, target)
                    T = joint_transforms(skeleton, pose)
                    if method == "laplacian":
                        # one count of each posed mesh serves the guard, its contact step
                        # and the check, each from the pose counted before it differs
                        # from least (LBS, counted first, from the rest mesh, which the
                        # bend's rigid motion carries beyond the joint)
                        counted = PosedPairs(faces, near_faces | deformer.guard_faces,
                                             rest=rest, motions=T)
                        x = deformer.deform(pose, pairs=counted)
                        pairs = counted(x)
                        pairs = pairs[near_faces[pairs[:, 0]] | near_faces[pairs[:, 1]]]
                    else:
                        if method == "dqs":
                            x = dual_quaternion_skinning(mesh.vertices, skeleton, weights,
                                                         transforms=T)
                        else:
                            x = apply_blended(mesh.vertices, blend_transforms(W, T))
                        pairs = PosedPairs(faces, near_faces, rest=rest, motions=T)(x)
                    new = len(set(map(tuple, pairs.tolist())) - rest_pairs)
                    dv = (volume(x) - volume.rest) / local_volume if len(closed) else 0.0
                    ln = np.linalg.norm(x[e[near_edges, 0]] - x[e[near_edges, 1]], axis=1)
                    r = rest_len[near_edges]
                    ok = r > 0
                    stretch = float(np.abs(ln[ok] / r[ok] - 1.0).max(initial=0.0))
                    bends.append(BendCheck(t, tuple(float(a) for a in axis), float(angle), new,
                                           float(dv), stretch))
        if bends:
            n_near = max(int(near_faces.sum()), 1)
            pairs = max(b.new_pairs for b in bends)
            dv = max(abs(b.volume_change) for b in bends)
            stretch = max(b.edge_stretch for b in bends)
            badness = max(pairs / (p.check_pairs * n_near), dv / p.check_volume,
                          stretch / p.check_stretch)
        else:
            pairs, dv, stretch, badness = 0, 0.0, 0.0, 0.0
        out.append(JointCheck(j, tuple(bends), pairs, dv, stretch, float(badness),
                              np.flatnonzero(near)))
    return out


def vertex_badness(checks, vertices, positions) -> np.ndarray:
    """Each vertex's badness: that of the nearest bent joint whose neighbourhood holds it.

    For colouring the mesh by the check: a torso vertex in the neighbourhoods of
    the chest and of the head takes the nearer joint's figure, so each joint's
    colour shows around that joint.

    Parameters
    ----------
    checks : list of JointCheck
        As :func:`check_deformation` returns them.
    vertices : (V, 3) float64
        The rest mesh the check bent.
    positions : (J, 3) float64
        The skeleton's joint positions.

    Returns
    -------
    (V,) float64
        NaN where no bent joint's neighbourhood holds the vertex.
    """
    v = np.asarray(vertices, dtype=np.float64)
    bad = np.full(len(v), np.nan)
    best = np.full(len(v), np.inf)
    for c in checks:
        if not c.bends:
            continue
        d = np.linalg.norm(v[c.near] - positions[c.joint], axis=1)
        closer = d < best[c.near]
        bad[c.near[closer]] = c.badness
        best[c.near[closer]] = d[closer]
    return bad


class _Volume:
    """The enclosed volume of ``faces`` (volume.py's ``piece_volumes`` of one piece, the
    same sum of the same terms), each face's term computed again only where a vertex
    moved from ``rest``."""

    def __init__(self, rest, faces):
        self.vertices, self.faces = rest, faces
        t = rest[faces]
        self.six = det3(t[:, 0], t[:, 1], t[:, 2])
        self.rest = self.six.sum() / 6.0

    def __call__(self, x) -> float:
        f = self.faces
        ne = x != self.vertices
        rows = ne[:, 0] | ne[:, 1] | ne[:, 2]
        moved = np.flatnonzero(rows[f[:, 0]] | rows[f[:, 1]] | rows[f[:, 2]])
        six = self.six.copy()
        t = x[f[moved]]
        six[moved] = det3(t[:, 0], t[:, 1], t[:, 2])
        return six.sum() / 6.0


def _first_after(skeleton: Skeleton, root: int, tip: int) -> int:
    """The first joint below ``root`` on the way to ``tip``."""
    j = tip
    while int(skeleton.parents[j]) != root:
        j = int(skeleton.parents[j])
    return j


def check_report(checks, skeleton: Skeleton, mesh: Mesh, method: str,
                 params: Params | None = None, seconds: float | None = None,
                 mesh_path: str | None = None) -> dict:
    """The check as a JSON-ready dict (``skeletor-deform-check/1``)."""
    p = (params or Params()).deform
    joints = []
    for c in checks:
        joints.append({
            "joint": c.joint, "name": skeleton.names[c.joint], "kind": skeleton.kinds[c.joint],
            "bones": sorted({b.tip for b in c.bends}),
            "new_pairs": c.new_pairs, "volume_change": round(c.volume_change, 6),
            "edge_stretch": round(c.edge_stretch, 6), "badness": round(c.badness, 4),
            "flagged": c.flagged,
            "bends": [{"tip": b.tip, "axis": [round(a, 6) for a in b.axis],
                       "angle_deg": b.angle_deg, "new_pairs": b.new_pairs,
                       "volume_change": round(b.volume_change, 6),
                       "edge_stretch": round(b.edge_stretch, 6)} for b in c.bends],
        })
    out = {
        "format": "skeletor-deform-check/1",
        "mesh": mesh_path,
        "deform": method,
        "vertices": mesh.n_vertices,
        "angle_deg": p.check_angle_deg,
        "thresholds": {"pairs_per_near_face": p.check_pairs, "volume_change": p.check_volume,
                       "edge_stretch": p.check_stretch},
        "joints": joints,
        "flagged": [skeleton.names[c.joint] for c in checks if c.flagged],
    }
    if seconds is not None:
        out["seconds"] = round(float(seconds), 3)
    return out


def timed_check(mesh, skeleton, weights, method="laplacian", params=None, mesh_path=None):
    """:func:`check_deformation` and its :func:`check_report`, with the time it took."""
    t = time.perf_counter()
    checks = check_deformation(mesh, skeleton, weights, method, params)
    return check_report(checks, skeleton, mesh, method, params, time.perf_counter() - t,
                        mesh_path)
