"""Screen-space geometry of the viewport tools: picking bones, drag targets.

Plain numpy over :class:`~skeletor_core.types.Camera`, so the same camera that
is recorded with a stroke also decides what the mouse is over.
"""

from __future__ import annotations

import numpy as np

from skeletor_core.types import Camera, Skeleton


def segment_distances(points_px: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from one screen point to each of several screen segments.

    Parameters
    ----------
    points_px : (2,) float64
        The mouse, in pixels.
    a, b : (S, 2) float64
        Segment ends, in pixels.

    Returns
    -------
    (S,) float64
    """
    p = np.asarray(points_px, dtype=np.float64).reshape(2)
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.divide(np.einsum("ij,ij->i", p - a, ab), denom, out=np.zeros(len(a)), where=denom > 0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return np.linalg.norm(closest - p, axis=1)


def pick_segment(camera: Camera, skeleton: Skeleton, joints: np.ndarray, pixel,
                 tolerance: float) -> int | None:
    """The joint ``j`` whose segment ``parent(j) -> j`` is under the mouse.

    Parameters
    ----------
    camera : Camera
    skeleton : Skeleton
    joints : (J, 3) float64
        Joint positions as shown (posed).
    pixel : (2,) float64
        Mouse position in pixels (origin top-left).
    tolerance : float
        How far from a segment, in pixels, still counts as on it.

    Returns
    -------
    int or None
        The segment's end joint; where several segments are within reach the
        closest on screen wins, and among equally close ones the nearest to
        the camera.
    """
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (skeleton.n_joints, 3):
        raise ValueError(f"joints must have shape ({skeleton.n_joints}, 3), got {joints.shape}")
    child = np.flatnonzero(skeleton.parents >= 0)
    if len(child) == 0:
        return None
    px, depth = camera.project(joints)
    parent = skeleton.parents[child]
    dist = segment_distances(pixel, px[parent], px[child])
    near = dist <= tolerance
    if not near.any():
        return None
    seg_depth = 0.5 * (depth[parent] + depth[child])
    # round the screen distance to whole pixels so that depth breaks near ties
    order = np.lexsort((seg_depth[near], np.round(dist[near])))
    return int(child[near][order[0]])


def bone_chain(skeleton: Skeleton, tip: int) -> list[int]:
    """The joints of the bone ending at ``tip``: its segments' end joints, tip first.

    The bone runs from the tip's nearest articulation ancestor (its root
    joint, which stays fixed in a drag) down to the tip.
    """
    root = skeleton.bone_root(tip)
    chain = []
    j = int(tip)
    while j >= 0 and j != root:
        chain.append(j)
        j = int(skeleton.parents[j])
    return chain


def pick_joint(camera: Camera, skeleton: Skeleton, pixel, tolerance: float) -> int | None:
    """The articulation joint (kind other than ``node``) drawn nearest the mouse, within
    ``tolerance`` pixels, the one nearest the eye on a tie; or None."""
    art = np.array([j for j in range(skeleton.n_joints) if skeleton.kinds[j] != "node"],
                   dtype=np.int64)
    if len(art) == 0:
        return None
    px, depth = camera.project(skeleton.positions[art])
    d = np.linalg.norm(px - np.asarray(pixel, dtype=np.float64), axis=1)
    ok = d <= tolerance
    if not ok.any():
        return None
    cand = np.flatnonzero(ok)
    return int(art[cand[np.lexsort((depth[cand], np.round(d[cand], 1)))[0]]])


def drag_target(camera: Camera, anchor, pixel) -> np.ndarray:
    """The 3D point under the mouse on the plane through ``anchor`` parallel to the screen.

    Parameters
    ----------
    camera : Camera
    anchor : (3,) float64
        The dragged bone's tip (as posed when the drag started).
    pixel : (2,) float64
        Mouse position in pixels.

    Returns
    -------
    (3,) float64
    """
    anchor = np.asarray(anchor, dtype=np.float64).reshape(3)
    d, _, _ = camera.basis()
    origin, direction = camera.rays(np.asarray(pixel, dtype=np.float64).reshape(1, 2))
    origin, direction = origin[0], direction[0]
    denom = float(direction @ d)
    if abs(denom) < 1e-12:  # cannot happen for rays of this camera; keep the anchor
        return anchor.copy()
    t = float((anchor - origin) @ d) / denom
    return origin + t * direction
