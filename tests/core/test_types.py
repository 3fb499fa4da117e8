"""The data types: cameras invert their own rays, meshes derive the right topology."""

import numpy as np
import pytest

from tests import shapes
from skeletor_core.types import Camera, Mesh, Pose, Skeleton, Stroke


@pytest.mark.parametrize("parallel", [True, False])
def test_camera_rays_and_project_are_inverse(parallel, rng):
    cam = Camera(position=[1.0, 2.0, 5.0], focal_point=[0.2, 0.1, -0.3], view_up=[0.1, 1.0, 0.0],
                 parallel_projection=parallel, parallel_scale=0.7, view_angle=35.0,
                 window_size=(640, 480))
    pix = rng.uniform([0, 0], [640, 480], size=(50, 2))
    origins, dirs = cam.rays(pix)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    pts = origins + dirs * rng.uniform(1.0, 8.0, size=(50, 1))
    back, depth = cam.project(pts)
    np.testing.assert_allclose(back, pix, atol=1e-8)
    assert np.all(depth > 0)


def test_spec_camera_conventions():
    # the spec's example: orthographic, parallel_scale half the viewport height
    cam = Camera(position=[0, 0.5, 4], focal_point=[0, 0.5, 0], view_up=[0, 1, 0],
                 parallel_scale=0.6, window_size=(800, 600))
    o, d = cam.rays([[400, 300], [800, 0]])
    np.testing.assert_allclose(o[0], [0, 0.5, 4])
    np.testing.assert_allclose(d[0], [0, 0, -1])
    # top-right corner: x right by scale*W/H, y up by scale (y is down on screen)
    np.testing.assert_allclose(o[1], [0.6 * 800 / 600, 0.5 + 0.6, 4])


def test_camera_transformed_sees_the_same(rng):
    cam = shapes.camera_looking_at([0, 0, 0], direction=(1, -0.2, -1))
    pts = rng.normal(size=(10, 3))
    pix, _ = cam.project(pts)
    cam2 = cam.transformed(3.0, (1, 2, 3))
    pix2, _ = cam2.project(pts * 3.0 + [1, 2, 3])
    np.testing.assert_allclose(pix, pix2, atol=1e-9)


def test_mesh_topology_of_a_closed_tube(cylinder):
    assert cylinder.is_watertight
    assert cylinder.n_components == 1
    nb = cylinder.face_neighbors
    assert (nb >= 0).all()
    # adjacency is symmetric
    f = np.repeat(np.arange(cylinder.n_faces), 3)
    assert all(f[k] in nb[nb.ravel()[k]] for k in range(0, len(f), 97))
    # Euler characteristic of a sphere
    assert cylinder.n_vertices - len(cylinder.edges) + cylinder.n_faces == 2
    # outward normals: they point away from the axis on the tube's side
    side = np.abs(cylinder.face_centroids[:, 1]) < 0.5
    radial = cylinder.face_centroids[side] * [1, 0, 1]
    assert np.all(np.einsum("ij,ij->i", radial, cylinder.face_normals[side]) > 0)


def test_mesh_rejects_bad_arrays():
    with pytest.raises(ValueError, match="vertices must have shape"):
        Mesh(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="finite"):
        Mesh([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="faces index"):
        Mesh(np.zeros((3, 3)), [[0, 1, 3]])


def test_stroke_needs_a_point():
    cam = shapes.camera_looking_at([0, 0, 0])
    with pytest.raises(ValueError, match="at least one point"):
        Stroke(cam, np.zeros((0, 2)))


def test_skeleton_bones_and_pivots():
    #  0 junction - 1 node - 2 boundary - 3 node - 4 end ; 0 - 5 end
    sk = Skeleton(positions=np.arange(18.0).reshape(6, 3), parents=[-1, 0, 1, 2, 3, 0],
                  kinds=["junction", "node", "boundary", "node", "end", "end"],
                  parts=[0, 0, 0, 1, 1, 0])
    assert [b.tolist() for b in sk.bones()] == [[0, 1, 2], [0, 5], [2, 3, 4]]
    assert sk.bone_root(4) == 2 and sk.bone_root(2) == 0 and sk.bone_root(0) == -1
    assert sk.subtree(2).tolist() == [2, 3, 4]
    with pytest.raises(ValueError, match="parents"):
        Skeleton(np.zeros((2, 3)), [1, -1], ["end", "end"], [0, 0])


def test_identity_pose():
    assert Pose.identity(4).is_identity
