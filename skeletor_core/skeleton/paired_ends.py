"""Mirrored end joints: a symmetric character's two hands end where both strokes say.

A limb's end joint sits where its stroke ended (6.2.2), and a quick stroke
over- or undershoots the tip by a local radius or two, on each side of the
body independently.  Where the mesh has a mirror plane
(:func:`skeletor_core.symmetry.find_symmetry_plane`), the end joint of a left
limb and that of its right twin are one joint seen twice: each is moved,
along its own bone only, to the place nearest the mean of itself and its
twin's mirror image, so that each side's overshoot evens out the other's
undershoot (this project's own; mirror mode, :mod:`skeletor_core.mirror`,
makes the whole rig symmetric, this only its free ends' reach).  Only along
the bone: on a posed model (one arm raised a little) the twins' images do
not meet, and their mean lies off both limbs.
"""

from __future__ import annotations

import numpy as np

from ..geometry.polylines import arc_lengths, closest_point
from ..geometry.surface import points_inside, section_radii
from ..types import Mesh
from .state import State


def mirror_paired_ends(mesh: Mesh, state: State, plane, reach_radii: float,
                       min_radii: float) -> None:
    """Move each pair of mirrored ``end`` joints along their bones toward the pair's mean.

    Two free ends pair when each is the other's nearest end after reflection
    across ``plane``, they lie on opposite sides of it (an end on the plane,
    a head or a tail, is its own image), and the image lies within
    ``reach_radii`` of the ends' local radii (their sections across their
    bones) of the other, but farther than ``min_radii`` of them (a pair
    mirrored that well already stays: the plane, fitted to the surface, is
    itself only about that sure).  Each moves to the point of its own bone, or
    of the bone's straight extension past the end, nearest the pair's mean
    (its mirror image for the other side); a bone node that the move leaves
    beyond its end is dropped.  A pair whose new places are not both inside
    the mesh stays.

    Parameters
    ----------
    mesh : Mesh
    state : State
    plane : SymmetryPlane or None
        ``None`` (no mirror plane) or ``reach_radii`` 0: nothing moves.
    reach_radii, min_radii : float
    """
    if plane is None or reach_radii <= 0:
        return
    degree = state.degrees()
    ends = [i for i, j in enumerate(state.joints) if j.kind == "end" and degree[i] == 1]
    if len(ends) < 2:
        return
    normal = np.asarray(plane.normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    pos = np.array([state.joints[i].position for i in ends])
    side = (pos - plane.point) @ normal
    image = pos - 2.0 * side[:, None] * normal
    radius = _end_radii(mesh, state, ends)
    dist = np.linalg.norm(pos[:, None] - image[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    nearest = np.argmin(dist, axis=1)
    for a in range(len(ends)):
        b = int(nearest[a])
        if b <= a or nearest[b] != a or side[a] * side[b] >= 0:
            continue
        if min(abs(side[a]), abs(side[b])) < max(radius[a], radius[b]):
            continue  # an end at the plane: its image is itself
        if dist[a, b] > reach_radii * max(radius[a], radius[b]):
            continue
        if dist[a, b] <= min_radii * min(radius[a], radius[b]):
            continue  # mirrored already, as far as the plane (fitted to a surface) tells
        qa = 0.5 * (pos[a] + image[b])
        qb = qa - 2.0 * ((qa - plane.point) @ normal) * normal
        ta, sa = _along_own_bone(state, ends[a], qa, radius[a])
        tb, sb = _along_own_bone(state, ends[b], qb, radius[b])
        if not points_inside(mesh, np.stack([ta, tb])).all():
            continue
        _move_end(state, ends[a], ta, sa)
        _move_end(state, ends[b], tb, sb)


def _end_line(state: State, j: int):
    """End joint ``j``'s bone, whether ``j`` is its head, and its polyline from ``j`` inward."""
    bone = next(b for b in state.bones if j in (b.head, b.tail))
    at_head = bone.head == j
    line = state.line(bone)
    return bone, at_head, (line if at_head else line[::-1])


def _along_own_bone(state: State, j: int, goal: np.ndarray, radius: float):
    """The point of end ``j``'s bone, or of its straight extension, nearest ``goal``.

    The extension runs on past the end along the bone's last stretch (the
    chord over one local ``radius`` of arc, or the whole bone if shorter; the
    last segment where the radius is unknown), so an end moves only along its
    own limb: a pose that breaks the mirror (one arm raised a little) cannot
    push it sideways off that limb.

    Returns
    -------
    point : (3,) float64
    arc : float
        Its arc length from the end along the bone, negative on the extension.
    """
    _, _, line = _end_line(state, j)
    arc = arc_lengths(line)
    on_line, seg, t, d_line = closest_point(line, goal)
    s = float(arc[seg] + t * (arc[seg + 1] - arc[seg]))
    stretch = min(radius if radius > 0 else arc[1], arc[-1])
    back = np.array([np.interp(stretch, arc, line[:, k]) for k in range(3)])
    u = line[0] - back
    norm = np.linalg.norm(u)
    if norm > 0:
        u = u / norm
        out = float((goal - line[0]) @ u)
        if out > 0 and np.linalg.norm(goal - line[0] - out * u) < d_line:
            return line[0] + out * u, -out
    return on_line, s


def _move_end(state: State, j: int, target: np.ndarray, s: float) -> None:
    """Put end joint ``j`` at ``target``, ``s`` along its bone from the end (< 0: beyond).

    Nodes past ``target`` are dropped; an end moved out beyond the bone keeps
    its old place as the bone's last node, so that the bone runs on straight.
    """
    bone, at_head, line = _end_line(state, j)
    arc = arc_lengths(line)
    nodes = line[1:-1][arc[1:-1] > s]
    if s < 0:
        nodes = np.vstack([line[0][None], nodes])
    bone.nodes = nodes if at_head else nodes[::-1].copy()
    state.joints[j].position = np.asarray(target, dtype=np.float64)


def _end_radii(mesh: Mesh, state: State, ends: list) -> np.ndarray:
    """(E,) float64: the radius of each end joint's section across its bone's last stretch.

    The depth (nearest vertex) of an end half a radius inside a round tip is
    the distance to the cap; the section across the bone is the limb's own.
    """
    pos = np.array([state.joints[j].position for j in ends])
    direction = np.zeros_like(pos)
    for k, j in enumerate(ends):
        line = _end_line(state, j)[2]
        direction[k] = line[0] - line[1]
    radius = section_radii(mesh, pos, direction)
    return np.where(np.isfinite(radius), radius, 0.0)
