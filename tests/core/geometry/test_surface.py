"""Cross-sections of a mesh (skeletor_core.geometry.surface)."""

from __future__ import annotations

import numpy as np
import pytest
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


@pytest.mark.parametrize("rays", [0, 1, 2, 5, 7, 8.0, True])
def test_section_flatness_refuses_a_ray_count_that_is_not_even_and_at_least_4(rays):
    # 0 divided by zero, 1 failed in the ray casting, 5 paired rays that are not opposite
    tube = shapes.cylinder(2.0, 0.2)
    with pytest.raises(ValueError, match="rays"):
        section_flatness(tube, np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]]), rays=rays)
    assert np.isfinite(section_flatness(tube, np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]]),
                                        rays=4)[0])
