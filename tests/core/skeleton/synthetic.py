"""Synthetic segmentations for the skeleton and skinning tests.

Faces of generated shapes are labelled by geometric rules (not by region
growing), so that these tests know the answer; the boundary loops come from
the segmentation stage's :func:`~skeletor_core.segmentation.find_boundaries`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from skeletor_core.types import Mesh, ReferenceBone, Segmentation, SketchSession


def boundaries_from_labels(mesh: Mesh, labels) -> tuple:
    """Segment and open-end boundary loops of a face labelling."""
    from skeletor_core.segmentation import find_boundaries

    return find_boundaries(mesh, np.asarray(labels, dtype=np.int64))


def segmentation_from_labels(mesh: Mesh, labels) -> Segmentation:
    labels = np.asarray(labels, dtype=np.int64)
    return Segmentation(labels, int(labels.max()) + 1, boundaries_from_labels(mesh, labels))


def reference_bones_for(mesh: Mesh, labels, polylines) -> list:
    """One reference bone per part: the given polyline, seeded with the part's faces."""
    labels = np.asarray(labels, dtype=np.int64)
    return [ReferenceBone(np.asarray(pl, float), np.flatnonzero(labels == i), (i,), ((i, 0),))
            for i, pl in enumerate(polylines)]


def label_by_nearest_polyline(mesh: Mesh, polylines) -> np.ndarray:
    """Label each face by the nearest polyline (a stand-in segmentation)."""
    from skeletor_core.geometry.polylines import polyline_distances

    c = mesh.face_centroids
    d = np.stack([polyline_distances(np.asarray(pl, float), c) for pl in polylines], axis=1)
    return np.argmin(d, axis=1)


def turned_session(session: SketchSession, turn: np.ndarray, scale: float) -> SketchSession:
    """The same session seen by cameras turned and scaled with the model: the strokes
    on the screen are the very same."""
    strokes = []
    for st in session.strokes:
        c = st.camera
        strokes.append(dataclasses.replace(st, camera=dataclasses.replace(
            c, position=scale * (turn @ c.position), focal_point=scale * (turn @ c.focal_point),
            view_up=turn @ c.view_up, parallel_scale=c.parallel_scale * scale)))
    return dataclasses.replace(session, strokes=tuple(strokes))


def above(sk, j: int) -> int:
    """The articulation joint ``j`` hangs from (its nearest non-node ancestor)."""
    j = int(sk.parents[j])
    while j >= 0 and sk.kinds[j] == "node":
        j = int(sk.parents[j])
    return j


def stubby_limb_rig(limb: float, tip: float, body: float = 0.4, box_x: float = 1.6,
                    turn=None, scale: float = 1.0):
    """A thick body (radius ``body``) and a stubby limb (radius ``limb``) out to
    (``tip``, 0, 0), stroked from the body's centre, whose region touches the body's
    upper and lower parts at its root, where their strokes start too (an elephant's arm,
    1347's hind leg).  The mesh is sampled on a grid out to x = ``box_x``; the mesh,
    rays and strokes are turned by ``turn`` and scaled by ``scale``.  Returns the
    skeleton, in the unturned frame, and the (turned) mesh."""
    from skeletor_core.skeleton import extract_skeleton
    from tests import shapes

    caps = [((0, 0, 0), (tip, 0, 0), limb), ((0, 0, 0), (0, 0.7, 0), body),
            ((0, 0, 0), (0, -0.8, 0), body)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-0.6, -1.4, -0.6], [box_x, 1.3, 0.6]], 0.04)
    lines = [np.array(line, dtype=np.float64) for line in (
        [[0, 0, 0], [tip, 0, 0]], [[0, 0.1, 0], [0, 0.9, 0]], [[0, -0.1, 0], [0, -1.0, 0]])]
    turn = np.eye(3) if turn is None else np.asarray(turn, dtype=np.float64)
    mesh = Mesh(scale * mesh.vertices @ turn.T, mesh.faces)
    lines = [scale * line @ turn.T for line in lines]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    return dataclasses.replace(sk, positions=sk.positions @ turn / scale), mesh
