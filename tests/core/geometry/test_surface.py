"""Cross-sections and inside tests of a mesh (skeletor_core.geometry.surface)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.surface import (centre_in_sections, mesh_frame, points_inside,
                                            section_flatness, section_radii)
from skeletor_core.types import Mesh
from tests import shapes

def test_a_round_section_is_not_flat_and_a_slab_is_as_flat_as_it_is_wide():
    tube = shapes.cylinder(2.0, 0.2)
    along = np.array([[0.0, 1.0, 0.0]])
    assert abs(section_flatness(tube, np.zeros((1, 3)), along)[0] - 1.0) < 0.1
    box = trimesh.creation.box((0.6, 2.0, 0.15))
    slab = Mesh(np.asarray(box.vertices), np.asarray(box.faces))
    flat = section_flatness(slab, np.zeros((1, 3)), along)[0]
    # the section is 0.6 wide and 0.15 thick
    assert abs(flat - 0.6 / 0.15) < 0.05
    # the radius along the same rays: unchanged by the shared ray casting
    assert abs(section_radii(tube, np.zeros((1, 3)), along)[0] - 0.2) < 0.01


def test_a_section_with_a_missing_ray_has_no_flatness():
    tube = shapes.cylinder(2.0, 0.2)
    outside = np.array([[1.0, 0.0, 0.0]])
    assert np.isnan(section_flatness(tube, outside, np.array([[0.0, 1.0, 0.0]]))[0])
    assert np.isnan(section_flatness(tube, np.zeros((1, 3)), np.zeros((1, 3)))[0])


def test_a_slab_with_a_hole_in_its_flat_side_reads_its_flatness_from_the_rays_that_hit():
    """A palm-like 4:1 slab with a hole in one flat face: the rays that leave through
    it miss.  With most rays hitting, the section is the polygon of the hits (a
    straight edge across the gap) and reads the slab's W / T; with every ray required,
    or more rays missing than ``min_hits`` allows, it has none."""
    box = trimesh.creation.box((0.6, 2.0, 0.15))
    verts, faces = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, 0.02)
    whole = Mesh(verts, np.asarray(faces))
    centroids = whole.face_centroids
    hole = np.linalg.norm(centroids - [0.05, 0.0, 0.075], axis=1) < 0.05
    holed = Mesh(verts, np.asarray(faces)[~hole])
    pts = np.array([[0.0, y, 0.0] for y in (-0.02, 0.0, 0.03)])
    along = np.tile([0.0, 1.0, 0.0], (3, 1))
    assert np.isnan(section_flatness(holed, pts, along)).all()  # every ray required
    flat = section_flatness(holed, pts, along, min_hits=0.75)
    assert np.abs(flat / (0.6 / 0.15) - 1.0).max() < 0.03
    # both flat faces open there, only the narrow sides left: most rays miss, no flatness
    big = Mesh(verts, np.asarray(faces)[(np.abs(centroids[:, 1]) > 0.1)
                                        | (np.abs(centroids[:, 0]) > 0.29)])
    assert np.isfinite(section_flatness(big, pts, along, min_hits=0.1)).sum() > 0
    assert np.isnan(section_flatness(big, pts, along, min_hits=0.75)).all()
    assert np.isfinite(section_flatness(whole, pts, along, min_hits=0.75)).all()
    for bad in (0.0, -0.5, 1.5, np.nan):
        with pytest.raises(ValueError, match="min_hits"):
            section_flatness(whole, pts, along, min_hits=bad)


def _pieces(*meshes) -> Mesh:
    """One mesh of several pieces (connected components)."""
    verts, faces, base = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces) + base)
        base += len(m.vertices)
    return Mesh(np.vstack(verts), np.vstack(faces))


def test_an_inner_shell_does_not_thin_a_section():
    """A round tube (r 0.2) holding a small sphere off its axis (an eye in a head, a
    tooth, an accessory sunk into the skin, a piece of its own): one ray of the fan
    meets the sphere first.  The section reads the tube's radius and roundness, behind
    the sphere; its half chord pulled the radius down 12-17 % (review25, finding 2).
    A tube split lengthwise into two pieces (a seam along a limb) reads its radius too:
    there a ray leaves through the piece it first hits."""
    tube = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=64)
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    pts = np.array([[0.0, y, 0.0] for y in np.linspace(-0.3, 0.3, 7)])
    along = np.tile([0.0, 1.0, 0.0], (len(pts), 1))
    for off, rad in ((0.12, 0.05), (0.10, 0.06)):
        for ang in (0.0, 22.5, 45.0):
            eye = trimesh.creation.icosphere(3, rad)
            eye.apply_translation([off * np.cos(np.radians(ang)), 0.0,
                                   off * np.sin(np.radians(ang))])
            mesh = _pieces(tube, eye)
            assert np.abs(section_radii(mesh, pts, along) / 0.2 - 1.0).max() < 0.01
            assert np.abs(section_flatness(mesh, pts, along) - 1.0).max() < 0.02
    # a seam along the tube: the faces with x > 0 a piece of their own
    right = tube.triangles_center[:, 0] > 0
    halves = [trimesh.Trimesh(tube.vertices, tube.faces[side], process=False)
              for side in (right, ~right)]
    for h in halves:
        h.remove_unreferenced_vertices()
    seam = _pieces(*halves)
    assert seam.face_components.max() == 1
    assert np.abs(section_radii(seam, pts, along) / 0.2 - 1.0).max() < 0.01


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


def test_the_section_fan_turns_with_the_mesh():
    """An elliptical (2:1) tube with a bend, turned by a random rotation, scaled and
    moved (and a Z-up copy), has the same section radii, flatness and centres along
    its axis, to 1e-9 of its size.  The fan is even, so the signs of the mesh's
    axes (set by rounding on this mirror-symmetric tube) do not matter; an odd
    one is refused.

    The fan of rays across a section took its phase from the world's x or y axis.
    A round tube's sections read alike at any phase; a flat one's do not (its
    median radius changes by up to 8 % with the phase), so turning a model moved
    its joints by up to 6 % of its size.
    """
    tube = shapes.bent_tube(1.0, 1.0, 70.0, radius=0.15)
    mesh = Mesh(tube.vertices * [1.0, 1.0, 0.5], tube.faces)
    axis = shapes.bent_path(1.0, 1.0, 70.0, 0.225)
    s = np.linspace(0.1, 1.9, 23)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(axis, axis=0), axis=1))])
    pts = np.stack([np.interp(s, arc, axis[:, k]) for k in range(3)], axis=1)
    dirs = np.gradient(pts, axis=0)
    pts = pts + [0.03, 0.0, 0.02]  # off the axis: the centring has work to do
    size = float(np.ptp(mesh.vertices, axis=0).max())

    def read(m, p, d):
        return (section_radii(m, p, d), section_flatness(m, p, d),
                centre_in_sections(m, p, d))

    radii, flat, centre = read(mesh, pts, dirs)
    assert np.isfinite(radii).all() and np.isfinite(flat).all()
    assert flat.min() > 1.5  # the sections are flat: the fan's phase matters
    turns = [(Rotation.random(random_state=seed).as_matrix(), scale, shift)
             for seed, scale, shift in ((1, 3.0, (4.0, -2.0, 7.0)), (2, 0.25, (0.0, 0.0, 0.0)))]
    turns.append((Rotation.from_euler("x", 90, degrees=True).as_matrix(), 2.0, (0.0, 0.0, 0.0)))
    for turn, scale, shift in turns:
        m = Mesh(scale * mesh.vertices @ turn.T + shift, mesh.faces)
        r, f, c = read(m, scale * pts @ turn.T + shift, dirs @ turn.T)
        assert np.abs(r / scale - radii).max() <= 1e-9 * size
        assert np.abs(f - flat).max() <= 1e-9
        assert np.abs((c - shift) @ turn / scale - centre).max() <= 1e-9 * size
    for fan in (section_radii, centre_in_sections):
        with pytest.raises(ValueError, match="rays must be an even integer"):
            fan(mesh, pts, dirs, rays=7)


def _twisted_slab(width: float, thickness: float) -> Mesh:
    """A 2 long slab along ``+y``, ``width`` by ``thickness``, its flat side turning 90
    degrees from end to end."""
    box = trimesh.creation.box((width, 2.0, thickness))
    verts, faces = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, 0.03)
    turn = np.radians(45.0) * (verts[:, 1] + 1.0)  # 0 to 90 degrees from end to end
    verts = np.column_stack([np.cos(turn) * verts[:, 0] - np.sin(turn) * verts[:, 2],
                             verts[:, 1],
                             np.sin(turn) * verts[:, 0] + np.cos(turn) * verts[:, 2]])
    return Mesh(verts, np.asarray(faces))


def _along_the_axis():
    """33 points on the ``y`` axis from -0.8 to 0.8, and their direction ``+y``."""
    y = np.linspace(-0.8, 0.8, 33)
    return (np.column_stack([np.zeros_like(y), y, np.zeros_like(y)]),
            np.tile([0.0, 1.0, 0.0], (len(y), 1)))


@pytest.mark.parametrize("section", ["ellipse", "slab"])
def test_a_flat_limb_has_one_section_radius_however_its_flat_side_turns(section):
    """The rays of a section's fan fall where the mesh's frame puts them, not where the
    limb's flat side faces: a flat limb twisting along its length (a wing, a forearm)
    must read one radius all along, or its rules see waists and steps that are the
    fan's phase.  The 8-ray median read this 4:1 limb 21 % (the slab 31 %) thicker where
    its rays fell across the flat side's diagonal than where they fell along its axes."""
    if section == "ellipse":
        limb = shapes.flat_tube(2.0, 0.2, 0.05, twist_deg=90.0)
        # the fan's answer on an ellipse: sqrt(2) a b / sqrt(a^2 + b^2)
        expected = np.sqrt(2.0) * 0.2 * 0.05 / np.hypot(0.2, 0.05)
    else:
        limb, expected = _twisted_slab(0.4, 0.1), None
    pts, along = _along_the_axis()
    radii = section_radii(limb, pts, along)
    assert np.isfinite(radii).all()
    assert radii.max() / radii.min() - 1.0 < (0.01 if expected else 0.04)
    if expected:
        assert np.abs(radii / expected - 1.0).max() < 0.01


@pytest.mark.parametrize("section, flatness", [("ellipse", 4.0), ("slab", 4.0), ("slab", 2.0)])
def test_a_flat_limb_reads_one_flatness_however_its_flat_side_turns(section, flatness):
    """A palm or a wing is told by its width over its thickness (the digit joints'
    palm test, the sketch's sheet test): a twisting flat limb must read that one
    value all along, not a draw of where the fan's rays fall on its outline.  The
    longest chord over the shortest read this 4:1 ellipse 3.1 to 4.0 and a 2:1 slab
    2.0 to 2.2 (the 4:1 slab within 2 %, its diagonal is never far from a chord)."""
    if section == "ellipse":
        limb = shapes.flat_tube(2.0, 0.2, 0.2 / flatness, twist_deg=90.0)
    else:
        limb = _twisted_slab(0.4, 0.4 / flatness)
    pts, along = _along_the_axis()
    flat = section_flatness(limb, pts, along)
    assert np.isfinite(flat).all()
    assert flat.max() / flat.min() - 1.0 < 0.02
    # the width over the thickness (the 48-ray polygon cuts an ellipse's ends a little)
    assert np.abs(flat / flatness - 1.0).max() < 0.03
