"""Synthetic segmentations of the generated shapes, shared by the skeleton and skinning tests."""

from __future__ import annotations

import numpy as np
import pytest

from tests import shapes

from .synthetic import (label_by_nearest_polyline, reference_bones_for,
                        segmentation_from_labels)


def _cylinder_case(mesh):
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    return mesh, segmentation_from_labels(mesh, labels), reference_bones_for(
        mesh, labels, [[[0, -1.2, 0], [0, 1.2, 0]]])


@pytest.fixture(scope="session")
def cylinder_case(cylinder):
    """The tube stroked once from tip to tip: one part, no boundary."""
    return _cylinder_case(cylinder)


@pytest.fixture(scope="session")
def l_case(l_tube):
    """The L split at its bend plane (x + y = 0) into two parts."""
    c = l_tube.face_centroids
    labels = (c[:, 0] + c[:, 1] > 0).astype(np.int64)
    # the strokes' bones follow the tube's axis, split at the bend plane
    axis = shapes.bent_path(1.0, 1.0, 90.0, 1.5 * 0.15)
    axis = np.vstack([[0, -1.15, 0], axis[1:-1], [1.15, 0, 0]])
    side = axis[:, 0] + axis[:, 1] > 0
    mid = np.array([0.225 * (1 - 2 ** -0.5), -0.225 * (1 - 2 ** -0.5), 0.0])
    first = np.vstack([axis[~side], mid])
    second = np.vstack([mid, axis[side]])
    return l_tube, segmentation_from_labels(l_tube, labels), reference_bones_for(
        l_tube, labels, [first, second])


@pytest.fixture(scope="session")
def t_case(t_shape):
    """The T split by distance to the junction: a centre part and three arms."""
    c = t_shape.face_centroids
    r = np.linalg.norm(c, axis=1)
    labels = np.where(r < 0.3, 0, np.where(c[:, 1] < -0.2, 3, np.where(c[:, 0] < 0, 1, 2)))
    bones = [[[0, 0, 0], [0, -0.1, 0]], [[0, 0, 0], [-1.15, 0, 0]], [[0, 0, 0], [1.15, 0, 0]],
             [[0, 0, 0], [0, -1.15, 0]]]
    return t_shape, segmentation_from_labels(t_shape, labels), reference_bones_for(
        t_shape, labels, bones)


def mannequin_bones():
    """The bones of the bundled mannequin's careful session (tools/make_mannequin.py)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "tools" / "make_mannequin.py"
    spec = importlib.util.spec_from_file_location("make_mannequin", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return [(name, np.asarray(poly, float)) for name, poly in mod.bones()]


@pytest.fixture(scope="session")
def mannequin_case(mannequin):
    """The mannequin labelled by nearest stroked bone (a stand-in segmentation)."""
    bones = mannequin_bones()
    polys = [p for _, p in bones]
    labels = label_by_nearest_polyline(mannequin, polys)
    return mannequin, segmentation_from_labels(mannequin, labels), reference_bones_for(
        mannequin, labels, polys), [n for n, _ in bones]
