"""The segmentation of a model does not depend on its scale or turn, down to the last face.

Mirror-image faces and pieces of a symmetric model are equal to the thesis'
metric; a choice between them must not be left to the last bits of their
floats (which a scale of 1 + 1e-9 or a turn changes), nor to the world's axes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skeletor_core.types import Mesh
from tests.conftest import shared_data


def _turned_session(session, turn: np.ndarray, scale: float):
    """The session seen by cameras turned and scaled with the model (the same strokes)."""
    strokes = []
    for st in session.strokes:
        c = st.camera
        strokes.append(dataclasses.replace(st, camera=dataclasses.replace(
            c, position=scale * (turn @ c.position), focal_point=scale * (turn @ c.focal_point),
            view_up=turn @ c.view_up, parallel_scale=c.parallel_scale * scale)))
    return dataclasses.replace(session, strokes=tuple(strokes))


@pytest.mark.shared_data
def test_11814_careful_keeps_every_label_scaled_or_turned():
    """11814 (a symmetric fish) segmented from its careful session's strokes.

    One of its parts grows in two mirror-image pieces with as many seeds each,
    at distances and areas that differ in the last bits only; which one is the
    main piece was decided by those bits: scaling the model and its cameras by
    1 + 1e-9 gave 82 of 3474 faces to other parts, and the rig lost a fin's
    joint and moved its root.
    """
    from skeletor_core.io.mesh import load_mesh
    from skeletor_core.io.sketch import read_sketch
    from skeletor_core.pipeline import rig

    mesh = load_mesh(shared_data("rignet", "11814_remesh.obj"))
    session = read_sketch(shared_data("rignet", "sketches", "11814.careful.sketch.json"))
    ref = rig(mesh, session, until="segmentation").segmentation.face_labels
    for label, turn, scale in [
            ("x(1+1e-9)", np.eye(3), 1.0 + 1e-9),
            ("x3", np.eye(3), 3.0)]:
        moved = Mesh(scale * mesh.vertices @ turn.T, mesh.faces)
        got = rig(moved, _turned_session(session, turn, scale),
                  until="segmentation").segmentation.face_labels
        assert int((got != ref).sum()) == 0, (label, int((got != ref).sum()), len(ref))
