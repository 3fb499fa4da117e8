"""The segmentation of a model does not depend on its scale or turn, down to the last face.

Mirror-image faces and pieces of a symmetric model are equal to the thesis'
metric; a choice between them must not be left to the last bits of their
floats (which a scale of 1 + 1e-9 or a turn changes), nor to the world's axes.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.segmentation import segment
from skeletor_core.types import Mesh, ReferenceBone
from tests.conftest import shared_data
from tests.core.skeleton.synthetic import turned_session

from .helpers import stroke_bone


def _moved(mesh: Mesh, bones, turn: np.ndarray, scale: float):
    t = scale * turn
    return (Mesh(mesh.vertices @ t.T, mesh.faces),
            [ReferenceBone(b.points @ t.T, b.seed_faces, strokes=b.strokes, members=b.members)
             for b in bones])


def _assert_same_labels(mesh, bones, moves):
    ref = segment(mesh, bones).face_labels
    for label, turn, scale in moves:
        got = segment(*_moved(mesh, bones, turn, scale)).face_labels
        assert int((got != ref).sum()) == 0, (label, int((got != ref).sum()), len(ref))


def test_a_turned_t_shape_keeps_every_label(t_shape):
    """A T whose arms part is seeded at both tips and cut in two by the stem's part.

    The distance term was measured in units of the world-aligned bounding box's
    diagonal, which grows when the model turns: a random turn moved 56 of 13056
    faces.  The box along the principal axes is the same in every turn.
    """
    c = t_shape.face_centroids
    arms = stroke_bone(t_shape, (-0.9, 0, 0), (0.9, 0, 0))
    arms = ReferenceBone(arms.points, arms.seed_faces[np.abs(c[arms.seed_faces, 0]) > 0.5])
    bones = [stroke_bone(t_shape, (0, -0.9, 0), (0, 0.1, 0)), arms]
    _assert_same_labels(t_shape, bones, [
        ("x(1+1e-9)", np.eye(3), 1.0 + 1e-9),
        ("turn 1", Rotation.random(random_state=1).as_matrix(), 1.0),
        ("turn 6 x3", Rotation.random(random_state=6).as_matrix(), 3.0)])


@pytest.mark.shared_data
def test_11814_careful_keeps_every_label_scaled_or_turned():
    """11814 (a symmetric fish) segmented from its careful session's strokes.

    One of its parts grows in two mirror-image pieces with as many seeds each,
    at distances and areas that differ in the last bits only; which one is the
    main piece was decided by those bits: scaling the model and its cameras by
    1 + 1e-9 gave 82 of 3474 faces to other parts, and the rig lost a fin's
    joint and moved its root.  A turn changed 256 faces (the world-aligned box).
    """
    from skeletor_core.io.mesh import load_mesh
    from skeletor_core.io.sketch import read_sketch
    from skeletor_core.pipeline import rig

    mesh = load_mesh(shared_data("rignet", "11814_remesh.obj"))
    session = read_sketch(shared_data("rignet", "sketches", "11814.careful.sketch.json"))
    ref = rig(mesh, session, until="segmentation").segmentation.face_labels
    for label, turn, scale in [
            ("x(1+1e-9)", np.eye(3), 1.0 + 1e-9),
            ("turn 7", Rotation.random(random_state=7).as_matrix(), 1.0),
            ("z-up x3", Rotation.from_euler("x", 90, degrees=True).as_matrix(), 3.0)]:
        moved = Mesh(scale * mesh.vertices @ turn.T, mesh.faces)
        got = rig(moved, turned_session(session, turn, scale),
                  until="segmentation").segmentation.face_labels
        assert int((got != ref).sum()) == 0, (label, int((got != ref).sum()), len(ref))
