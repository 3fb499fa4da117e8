"""Synthetic segmentations for the skeleton and skinning tests.

Faces of generated shapes are labelled by geometric rules (not by region
growing), so that these tests know the answer; the boundary loops come from
the segmentation stage's :func:`~skeletor_core.segmentation.find_boundaries`.
"""

from __future__ import annotations

import numpy as np

from skeletor_core.types import Mesh, ReferenceBone, Segmentation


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
