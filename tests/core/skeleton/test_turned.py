"""A turned model rigs alike: the skeleton stage asks the mesh, not the world's axes."""

from __future__ import annotations


import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.surface import depth
from skeletor_core.pipeline import rig
from skeletor_core.types import Mesh, Orientation, SketchSession
from tests import shapes

from .synthetic import turned_session


def _leaky_figure() -> Mesh:
    """shapes.figure with its hands, feet and head open at their tips, as a scan's are
    (its inside test then leans on the vote of its rays, and a ray may leave through a
    hole)."""
    mesh = shapes.figure()
    down = np.array([np.sin(np.pi / 4), -np.cos(np.pi / 4), 0.0])
    tips = [np.array([0.2 * s, 1.36, 0.0]) + 0.62 * down * [s, 1, 1] for s in (1, -1)]
    tips += [(0.11, 0.01, 0.0), (-0.11, 0.01, 0.0), (0.0, 1.77, 0.0)]
    far = cKDTree(np.array(tips)).query(mesh.face_centroids)[0] > 0.04
    return Mesh(mesh.vertices, mesh.faces[far])


def _session() -> SketchSession:
    cam = shapes.camera_looking_at((0.0, 0.9, 0.0), direction=(0, 0, -1), distance=5.0,
                                   parallel_scale=1.1, window_size=(800, 600))
    d = np.array([np.sin(np.pi / 4), -np.cos(np.pi / 4), 0.0])
    lines = [[(0.0, 0.9, 0.0), (0.0, 1.42, 0.0)], [(0.0, 1.48, 0.0), (0.0, 1.74, 0.0)]]
    for s in (1, -1):
        lines += [[(0.22 * s, 1.34, 0.0), tuple(np.array([0.2 * s, 1.36, 0]) + 0.6 * d * [s, 1, 1])],
                  [(0.09 * s, 0.86, 0.0), (0.11 * s, 0.06, 0.0)]]
    return SketchSession(tuple(shapes.stroke_along(cam, ln, n=30, jitter=0.7, seed=k)
                               for k, ln in enumerate(lines)))


def _articulations(skeleton) -> np.ndarray:
    return skeleton.positions[[j for j in range(skeleton.n_joints)
                               if skeleton.kinds[j] != "node"]]


def _same_joints(a, b, radius, label):
    assert len(b) == len(a), (label, len(a), len(b))
    off = cKDTree(b).query(a)[0]
    assert np.all(off <= 0.1 * radius), (label, (off / radius).max())


def test_a_turned_and_scaled_model_gets_the_same_joints():
    """Turning a leaky figure and its cameras and scaling it leaves every articulation
    joint of its skeleton where it was, within 0.1 local radius.

    The inside test's rays were fixed in the world: on a mesh with holes its answer
    changed with the model's turn, and so did the joints (up to 6.6 % of a shared
    model's size).  Checked on the skeleton the strokes build (any turn) and on the
    animator's rig of a Z-up copy told that it is Z-up (a Blender scan).
    """
    mesh, session = _leaky_figure(), _session()
    base = rig(mesh, session, until="skeleton")
    built = _articulations(base.built)
    radius = depth(mesh, built)
    turn = Rotation.random(random_state=1).as_matrix()
    moved = Mesh(3.0 * mesh.vertices @ turn.T, mesh.faces)
    res = rig(moved, turned_session(session, turn, 3.0), until="skeleton")
    _same_joints(built, _articulations(res.built) @ turn / 3.0, radius, "turned")
    # a Z-up copy facing -Y, with its orientation: the animator's rig too
    turn = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    moved = Mesh(2.0 * mesh.vertices @ turn.T, mesh.faces)
    res = rig(moved, turned_session(session, turn, 2.0), until="skeleton",
              orientation=Orientation(up="+Z", front="-Y"))
    full = _articulations(base.skeleton)
    _same_joints(full, _articulations(res.skeleton) @ turn / 2.0, depth(mesh, full), "z-up")
