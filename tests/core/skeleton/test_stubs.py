"""Bones of parts too small for a level-set diagram (issue 13's failed bends of 9000's
forearm: a bone that moves no vertex)."""

from __future__ import annotations

import numpy as np

from skeletor_core.geometry.geodesics import part_mesh
from skeletor_core.params import Params
from skeletor_core.skeleton.part_bones import part_bones
from skeletor_core.skeleton.state import State
from skeletor_core.types import Mesh
from tests.core.skeleton.synthetic import reference_bones_for, segmentation_from_labels

SHEAR = 0.5


def _coarse_strip():
    """A thin strip of big triangles (a triangular prism along +y), its sections
    sheared (y + SHEAR x), labelled 0 | 1 | 2 along it: part 1 is one band of 6 faces,
    as 9000's forearm is on its low-poly arm."""
    stations = np.array([-0.45, -0.25, -0.05, 0.05, 0.25, 0.45])
    section = np.array([[-0.3, -0.04], [0.3, -0.04], [0.0, 0.04]])
    vertices = np.array([[x, y + SHEAR * x, z] for y in stations for x, z in section])
    faces, labels = [], []
    for i, part in enumerate([0, 0, 1, 2, 2]):
        for j in range(3):
            a, b = 3 * i + j, 3 * i + (j + 1) % 3
            faces += [[a, b, b + 3], [a, b + 3, a + 3]]
            labels += [part] * 2
    n = len(vertices)
    faces += [[0, 2, 1], [n - 3, n - 2, n - 1]]
    labels += [0, 2]
    return Mesh(vertices, np.array(faces)), np.array(labels)


def test_a_two_end_part_too_small_for_a_diagram_is_one_bone_between_its_neighbours():
    mesh, labels = _coarse_strip()
    seg = segmentation_from_labels(mesh, labels)
    sp = Params().skeleton

    def on_strip(y):  # near the strip's edge, where the stroke runs
        return [0.26, y + SHEAR * 0.26, -0.03]

    # the strokes leave gaps where they meet: the middle one starts past its
    # neighbour's end and ends past the next boundary's joint, as drawn on 9000's arm
    lines = [np.array([on_strip(-0.40), on_strip(-0.10)]),
             np.array([on_strip(-0.05), on_strip(0.05)]),
             np.array([on_strip(0.05), on_strip(0.40)])]
    ref = reference_bones_for(mesh, labels, lines)
    ends = [b for b in seg.boundaries if 1 in b.parts]
    pm = part_mesh(mesh, np.flatnonzero(labels == 1), owner=seg)
    assert len(ends) == 2 and len(pm.faces) < sp.min_part_faces
    state = State()
    joints = [state.add_joint(on_strip(-0.10 if 0 in b.parts else 0.04), "boundary", 1)
              for b in ends]
    part_bones(mesh, pm, 1, ends, joints, ref[1], state, sp)
    # one bone, from one neighbour's joint to the other's: no junction of its own at
    # its stroke's start (an articulation the user did not draw, whose bones hold no
    # vertex of the part's few faces), no bone to a free end beside it
    assert len(state.bones) == 1
    bone = state.bones[0]
    assert {bone.head, bone.tail} == set(joints)
    assert all(j.kind == "boundary" for j in state.joints)
