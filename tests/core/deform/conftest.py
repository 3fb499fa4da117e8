"""Rigged test shapes for posing: tubes with a joint chain on their axis and smooth weights.

The skeleton and weights are made here, from the shape's known axis: test
data, not a stand-in for the skinning stage.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests import shapes
from skeletor_core.types import Skeleton, SkinWeights


def smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def chain_weights(y, joint_y, blend):
    """Weights of points at axial coordinates ``y`` on a chain of joints at ``joint_y``.

    Joint ``k >= 1`` carries the segment ``joint_y[k-1] .. joint_y[k]``; across
    each interior joint the weight passes smoothly from one segment to the next
    over ``joint_y[k] +- blend``.  Returns ``SkinWeights`` (two influences used).
    """
    y = np.asarray(y, dtype=np.float64)
    n = len(joint_y)
    seg = np.clip(np.searchsorted(joint_y, y, side="right"), 1, n - 1)  # 1..n-1
    joints = np.zeros((len(y), 4), dtype=np.int64)
    weights = np.zeros((len(y), 4))
    joints[:, 0] = seg
    weights[:, 0] = 1.0
    if blend > 0:
        for k in range(1, n - 1):  # interior joint k between segments k and k+1
            near = np.abs(y - joint_y[k]) < blend
            t = smoothstep((y[near] - joint_y[k] + blend) / (2 * blend))
            joints[near, 0] = k
            joints[near, 1] = k + 1
            weights[near, 0] = 1.0 - t
            weights[near, 1] = t
    nearest = np.where(weights[:, 1] > 0.5, joints[:, 1], joints[:, 0])
    return SkinWeights(joints, weights, nearest)


class Rig:
    """A mesh with a skeleton and skin weights, and the index of its elbow joint."""

    def __init__(self, mesh, skeleton, weights, elbow, tip):
        self.mesh = mesh
        self.skeleton = skeleton
        self.weights = weights
        self.elbow = elbow
        self.tip = tip


def tube_rig(length=2.0, radius=0.15, blend=0.15, nodes=1, sections=32, mesh=None) -> Rig:
    """A straight tube along +y with joints end - nodes - boundary (elbow, y=0) - nodes - end."""
    if mesh is None:
        mesh = shapes.cylinder(length, radius, sections=sections)
    half = length / 2
    ys = [-half]
    kinds = ["end"]
    ys += list(np.linspace(-half, 0, nodes + 2)[1:-1])
    kinds += ["node"] * nodes
    ys.append(0.0)
    kinds.append("boundary")
    elbow = len(ys) - 1
    ys += list(np.linspace(0, half, nodes + 2)[1:-1])
    kinds += ["node"] * nodes
    ys.append(half)
    kinds.append("end")
    n = len(ys)
    positions = np.stack([np.zeros(n), ys, np.zeros(n)], axis=1)
    skeleton = Skeleton(positions, np.arange(n) - 1, tuple(kinds), np.zeros(n, dtype=np.int64))
    weights = chain_weights(mesh.vertices[:, 1], np.array(ys), blend)
    return Rig(mesh, skeleton, weights, elbow, n - 1)


def bend_target(rig: Rig, angle_deg: float):
    """A point that bends the tube's upper half by ``angle_deg`` toward +x about the elbow."""
    a = np.radians(angle_deg)
    return rig.skeleton.positions[rig.elbow] + np.array([np.sin(a), np.cos(a), 0.0])


@pytest.fixture(scope="session")
def arm():
    """A tube of radius 0.15 and length 2 on y, elbow at the origin, weights blending +-0.15."""
    return tube_rig()


@pytest.fixture(scope="session")
def ridged_arm():
    """The same arm with ring ridges (surface detail) every 0.12 along it."""
    r0 = 0.15
    mesh = shapes.tube([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]],
                       lambda s: r0 * (1 + 0.12 * np.sin(2 * np.pi * s / 0.12)),
                       sections=32, ring_step=0.01)
    return tube_rig(mesh=mesh, blend=0.1)


@pytest.fixture(scope="session")
def branching_skeleton():
    """A junction with three branches, two of them bones with a node.

    ::

        0 junction (0, 0, 0)
        |- 1 node (-0.5, 0, 0) - 2 end (-1, 0, 0)
        |- 3 boundary (0.5, 0, 0) - 4 node (0.75, 0, 0) - 5 end (1, 0, 0)
        `- 6 end (0, -1, 0)
    """
    pos = [[0, 0, 0], [-0.5, 0, 0], [-1, 0, 0], [0.5, 0, 0], [0.75, 0, 0], [1, 0, 0],
           [0, -1, 0]]
    parents = [-1, 0, 1, 0, 3, 4, 0]
    kinds = ("junction", "node", "end", "boundary", "node", "end", "end")
    return Skeleton(np.array(pos, float), parents, kinds, np.zeros(7, dtype=np.int64))
