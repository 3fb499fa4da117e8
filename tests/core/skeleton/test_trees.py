"""The tree a user poses: no neighbour hangs from a limb's tip (issue 12, trees)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.surface import depth
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.types import Mesh
from tests import shapes

from .synthetic import label_by_nearest_polyline, reference_bones_for, segmentation_from_labels

BODY, LEG, TIP = 0.4, 0.25, 0.95


def _stubby_leg_rig(turn=None, scale: float = 1.0):
    """A stubby hind leg's build (1347's): a thick body (r 0.4) and a thick, short leg
    (r 0.25) out to (0.95, 0, 0), stroked from the body's centre, whose region touches the
    body's upper and lower parts at its root, where their strokes start too.  The leg
    reaches fewer than four of its own radii from there, but leaves the body: its end
    lies two of its radii beyond the body's depth.  The mesh, rays and strokes turned by
    ``turn`` and scaled by ``scale``; the skeleton is returned in the unturned frame,
    with the mesh (turned)."""
    caps = [((0, 0, 0), (TIP, 0, 0), LEG), ((0, 0, 0), (0, 0.7, 0), BODY),
            ((0, 0, 0), (0, -0.8, 0), BODY)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-0.6, -1.4, -0.6], [1.4, 1.3, 0.6]], 0.04)
    lines = [np.array(line, dtype=np.float64) for line in (
        [[0, 0, 0], [TIP, 0, 0]], [[0, 0.1, 0], [0, 0.9, 0]], [[0, -0.1, 0], [0, -1.0, 0]])]
    turn = np.eye(3) if turn is None else np.asarray(turn, dtype=np.float64)
    mesh = Mesh(scale * mesh.vertices @ turn.T, mesh.faces)
    lines = [scale * line @ turn.T for line in lines]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    return dataclasses.replace(sk, positions=sk.positions @ turn / scale), mesh


def _above(sk, j: int) -> int:
    """The articulation joint ``j`` hangs from (its nearest non-node ancestor)."""
    j = int(sk.parents[j])
    while j >= 0 and sk.kinds[j] == "node":
        j = int(sk.parents[j])
    return j


def test_the_stubby_leg_is_a_short_limb_in_its_own_radii():
    # the shape is the case: under four of the leg's own radii from the centre (the old
    # reach rule's), yet more than one of them beyond the body's depth there
    _, mesh = _stubby_leg_rig()
    own = float(depth(mesh, np.array([0.5 * TIP, 0.0, 0.0])))
    centre = float(depth(mesh, np.zeros(3)))
    assert 4 * own > TIP
    assert TIP - centre > 1.0 * own


@pytest.mark.parametrize("turned", [False, True])
def test_a_stubby_leg_does_not_carry_the_body_at_its_foot(turned):
    # the leg touches the body's upper and lower parts at its root, where the strokes
    # start: the upper part hangs from a joint in the body, not from a junction out by
    # the leg's foot, and the foot hangs from the leg's root; the same on the model
    # turned and scaled
    turn = Rotation.from_rotvec([0.9, -1.7, 0.4]).as_matrix() if turned else None
    sk, _ = _stubby_leg_rig(turn=turn, scale=3.0 if turned else 1.0)
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
    up = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [0, 0.9, 0]))
    foot = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [TIP, 0, 0]))
    path, j = [], int(sk.parents[up])
    while j >= 0:
        path.append(j)
        j = int(sk.parents[j])
    assert max(float(sk.positions[k, 0]) for k in path) < BODY
    hub = _above(sk, foot)
    while sk.kinds[hub] == "joint":
        hub = _above(sk, hub)
    assert np.linalg.norm(sk.positions[hub]) < BODY
