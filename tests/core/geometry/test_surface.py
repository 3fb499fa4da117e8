"""Cross-sections and inside tests of a mesh (skeletor_core.geometry.surface)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.surface import (mesh_frame, points_inside, section_flatness,
                                            section_radii)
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


def test_the_inside_test_of_a_mesh_with_holes_turns_with_it():
    """On a mesh with holes a ray may leave through one, so the parity vote depends on
    its rays' directions: taken in the mesh's own frame, the answer for every point is
    the same after turning (and scaling) the mesh and the points together.  With rays
    fixed in the world, dozens of these 4000 points changed their answer."""
    figure = shapes.figure()
    holes = np.array([(0.0, 1.15, 0.15), (0.15, 1.0, -0.1), (-0.1, 0.5, 0.07),
                      (0.3, 1.2, 0.0), (-0.35, 1.0, -0.04), (0.0, 1.7, 0.1)])
    leaky = Mesh(figure.vertices,
                 figure.faces[cKDTree(holes).query(figure.face_centroids)[0] > 0.08])
    points = np.random.default_rng(0).uniform(leaky.bounds[0], leaky.bounds[1], (4000, 3))
    inside = points_inside(leaky, points)
    assert 200 < inside.sum() < 1000
    for seed, scale in ((1, 1.0), (4, 30.0)):
        turn = Rotation.random(random_state=seed).as_matrix()
        turned = Mesh(scale * leaky.vertices @ turn.T + 5.0, leaky.faces)
        assert np.allclose(mesh_frame(turned), mesh_frame(leaky) @ turn.T, atol=1e-9)
        assert np.array_equal(points_inside(turned, scale * points @ turn.T + 5.0), inside)
    # a watertight mesh: the vote is the mesh's inside
    tube = shapes.cylinder(2.0, 0.2)
    assert points_inside(tube, np.array([[0.0, 0.5, 0.1], [0.0, 0.5, 0.3]])).tolist() == [
        True, False]
