"""The mesh's own mirror plane (issue 16): found on turned and moved shapes, robust to
small asymmetries, absent where there is none."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.params import Params
from skeletor_core.symmetry import SymmetryPlane, find_symmetry_plane
from skeletor_core.types import Mesh
from tests import shapes


@pytest.fixture(scope="module")
def figure():
    return shapes.figure()


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(min(1.0, abs(float(np.dot(a, b)))))))


def _check_plane(plane, normal, point, mesh):
    assert plane is not None
    assert _angle_deg(plane.normal, normal) < 1.0
    # the found plane passes within 0.5 % of the size of the true one, at the mesh's middle
    centre = mesh.vertices.mean(axis=0)
    along = plane.signed_distance(centre)[0] - float(np.dot(centre - point, plane.normal))
    assert abs(along) < 0.005 * mesh.scale


def test_plane_of_a_turned_and_moved_figure(figure):
    rot = Rotation.from_euler("xyz", [23.0, -61.0, 37.0], degrees=True).as_matrix()
    shift = np.array([3.2, -1.5, 7.0])
    moved = Mesh(figure.vertices @ rot.T + shift, figure.faces)
    plane = find_symmetry_plane(moved)
    _check_plane(plane, rot @ [1.0, 0.0, 0.0], shift, moved)
    assert plane.confidence > 0.9
    # the plane really maps the surface onto itself: vertices mirror onto vertices
    from scipy.spatial import cKDTree

    dist = cKDTree(moved.vertices).query(plane.reflect(moved.vertices))[0]
    assert np.median(dist) < 0.01 * moved.scale


@pytest.mark.parametrize("raise_deg, accessory", [(40.0, False), (90.0, False), (0.0, True)])
def test_plane_despite_a_raised_arm_or_a_bag(raise_deg, accessory):
    mesh = shapes.figure(arm_raise_deg=raise_deg, accessory=accessory)
    plane = find_symmetry_plane(mesh)
    # the left-right plane, not the front-back one the raised arm keeps
    _check_plane(plane, [1.0, 0.0, 0.0], np.zeros(3), mesh)
    assert plane.confidence < find_symmetry_plane(shapes.figure()).confidence


def test_no_plane_on_a_chiral_shape():
    mesh = shapes.chiral_chain()
    assert find_symmetry_plane(mesh) is None
    # it is the confidence that says so: with no minimum the best plane comes back, poor
    p = Params()
    loose = dataclasses.replace(p, symmetry=dataclasses.replace(p.symmetry, min_confidence=0.0))
    best = find_symmetry_plane(mesh, loose)
    assert best is not None and best.confidence < p.symmetry.min_confidence


def test_scale_free_and_cached(figure):
    plane = find_symmetry_plane(figure)
    assert find_symmetry_plane(figure) is plane
    big = figure.transformed(scale=40.0, translation=(1.0, 2.0, 3.0))
    scaled = find_symmetry_plane(big)
    assert _angle_deg(scaled.normal, plane.normal) < 0.2
    assert abs(scaled.confidence - plane.confidence) < 0.02
    assert abs(scaled.signed_distance([1.0, 2.0, 3.0])[0]) < 0.005 * big.scale


def test_reflect_and_signed_distance():
    plane = SymmetryPlane(normal=[0.0, 2.0, 0.0], point=[0.0, 1.0, 0.0], confidence=1.0)
    assert np.allclose(plane.normal, [0.0, 1.0, 0.0])
    pts = np.array([[1.0, 3.0, 2.0], [0.0, 1.0, 0.0], [5.0, -1.0, 0.0]])
    assert np.allclose(plane.signed_distance(pts), [2.0, 0.0, -2.0])
    assert np.allclose(plane.reflect(pts), [[1.0, -1.0, 2.0], [0.0, 1.0, 0.0], [5.0, 3.0, 0.0]])
    assert np.allclose(plane.reflect(plane.reflect(pts)), pts)
    homo = np.c_[pts, np.ones(3)] @ plane.matrix().T
    assert np.allclose(homo[:, :3], plane.reflect(pts))
    assert np.allclose(plane.reflect_vectors([[0.0, 1.0, 1.0]]), [[0.0, -1.0, 1.0]])


@pytest.mark.parametrize("kwargs, message", [
    (dict(normal=[0.0, 0.0, 0.0], point=[0, 0, 0], confidence=1.0), "normal"),
    (dict(normal=[1.0, 0.0], point=[0, 0, 0], confidence=1.0), "normal"),
    (dict(normal=[1.0, 0.0, 0.0], point=[0, np.nan, 0], confidence=1.0), "point"),
    (dict(normal=[1.0, 0.0, 0.0], point=[0, 0, 0], confidence=1.5), "confidence"),
])
def test_plane_validates(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SymmetryPlane(**kwargs)


def test_empty_and_wrong_input():
    assert find_symmetry_plane(Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))) is None
    with pytest.raises(TypeError, match="mesh"):
        find_symmetry_plane(np.zeros((3, 3)))


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["2982", "9000", "elephant", "wolf", "hand"])
def test_shared_models(name):
    """The plane maps the artist's skeleton onto itself; the hand has none."""
    from scipy.spatial import cKDTree

    from benchmarks.rig_quality import load_rignet_rig, load_tgf
    from skeletor_core.io import load_mesh
    from tests.conftest import shared_data

    if name.isdigit():
        mesh = load_mesh(shared_data("rignet", f"{name}_remesh.obj"))
        joints = load_rignet_rig(shared_data("rignet", f"{name}_ori_rig.txt"))[0]
    else:
        mesh = load_mesh(shared_data("rigged", f"{name}.obj"))
        joints = load_tgf(shared_data("rigged", f"{name}.tgf"))[0]
    plane = find_symmetry_plane(mesh)
    if name == "hand":
        assert plane is None
        return
    assert plane is not None and plane.confidence > 0.8
    mirrored = cKDTree(joints).query(plane.reflect(joints))[0]
    assert mirrored.max() < 0.01 * mesh.scale
