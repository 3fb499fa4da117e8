"""Cross-sections of a mesh (skeletor_core.geometry.surface)."""

from __future__ import annotations

import numpy as np
import trimesh

from skeletor_core.geometry.surface import section_flatness, section_radii
from skeletor_core.types import Mesh
from tests import shapes


def test_a_round_section_is_not_flat_and_a_slab_is_as_flat_as_it_is_wide():
    tube = shapes.cylinder(2.0, 0.2)
    along = np.array([[0.0, 1.0, 0.0]])
    assert abs(section_flatness(tube, np.zeros((1, 3)), along)[0] - 1.0) < 0.1
    box = trimesh.creation.box((0.6, 2.0, 0.15))
    slab = Mesh(np.asarray(box.vertices), np.asarray(box.faces))
    flat = section_flatness(slab, np.zeros((1, 3)), along)[0]
    # the section is 0.6 wide and 0.15 thick (the 16 rays run along both axes)
    assert abs(flat - 0.6 / 0.15) < 0.05
    # the radius along the same rays: unchanged by the shared ray casting
    assert abs(section_radii(tube, np.zeros((1, 3)), along)[0] - 0.2) < 0.01


def test_a_section_with_a_missing_ray_has_no_flatness():
    tube = shapes.cylinder(2.0, 0.2)
    outside = np.array([[1.0, 0.0, 0.0]])
    assert np.isnan(section_flatness(tube, outside, np.array([[0.0, 1.0, 0.0]]))[0])
    assert np.isnan(section_flatness(tube, np.zeros((1, 3)), np.zeros((1, 3)))[0])
