"""Screen-space helpers of Pose mode: segment distance, bone picking, drag target."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_studio.picking import bone_chain, drag_target, pick_segment, segment_distances
from tests.shapes import camera_looking_at
from skeletor_core.types import Skeleton


@pytest.fixture
def arm():
    """A chain root(junction) -> node -> elbow(boundary) -> node -> hand(end), along +x."""
    pos = np.array([[0, 0, 0], [0.25, 0, 0], [0.5, 0, 0], [0.75, 0, 0], [1.0, 0, 0]], float)
    return Skeleton(pos, [-1, 0, 1, 2, 3], ("junction", "node", "boundary", "node", "end"),
                    [0, 0, 0, 1, 1])


def test_segment_distances():
    a = np.array([[0.0, 0.0], [10.0, 10.0]])
    b = np.array([[10.0, 0.0], [10.0, 10.0]])  # the second is a point
    d = segment_distances([5.0, 3.0], a, b)
    np.testing.assert_allclose(d, [3.0, np.hypot(5, 7)])
    np.testing.assert_allclose(segment_distances([-4.0, 3.0], a[:1], b[:1]), [5.0])


@pytest.mark.parametrize("parallel", [True, False])
def test_pick_segment_finds_the_bone_under_the_mouse(arm, parallel):
    cam = camera_looking_at((0.5, 0, 0), distance=5.0, parallel_scale=1.0, parallel=parallel)
    px, _ = cam.project(arm.positions)
    mouse = 0.5 * (px[3] + px[4]) + [0.0, 4.0]   # 4 px below the segment 3 -> 4
    assert pick_segment(cam, arm, arm.positions, mouse, tolerance=6.0) == 4
    assert pick_segment(cam, arm, arm.positions, mouse + [0, 10.0], tolerance=6.0) is None
    assert pick_segment(cam, arm, arm.positions, 0.5 * (px[0] + px[1]), tolerance=2.0) == 1


def test_pick_prefers_the_nearer_of_overlapping_segments():
    # two segments one behind the other along the view direction (-z)
    pos = np.array([[0, 0, 0], [1, 0, 0.5], [0, 0, 0], [1, 0, -0.5]], float)
    sk = Skeleton(pos, [-1, 0, -1, 2], ("junction", "end", "junction", "end"), [0, 0, 1, 1])
    cam = camera_looking_at((0.5, 0, 0), distance=5.0)
    px, _ = cam.project(pos)
    assert pick_segment(cam, sk, pos, 0.5 * (px[0] + px[1]), tolerance=3.0) == 1


def test_bone_chain_runs_from_the_tip_to_its_root(arm):
    assert bone_chain(arm, 4) == [4, 3]
    assert bone_chain(arm, 2) == [2, 1]


@pytest.mark.parametrize("parallel", [True, False])
def test_drag_target_lies_on_the_view_plane_through_the_anchor(parallel):
    cam = camera_looking_at((0, 0, 0), direction=(1.0, -0.3, -1.0), up=(0, 1, 0),
                            distance=4.0, parallel=parallel, view_angle=40.0)
    anchor = np.array([0.2, 0.1, -0.3])
    pixel = np.array([500.0, 200.0])
    t = drag_target(cam, anchor, pixel)
    d, _, _ = cam.basis()
    assert abs((t - anchor) @ d) < 1e-9              # on the plane parallel to the screen
    back, _ = cam.project(t[None])
    np.testing.assert_allclose(back[0], pixel, atol=1e-6)   # under the mouse
    # the anchor's own pixel gives the anchor
    apx, _ = cam.project(anchor[None])
    np.testing.assert_allclose(drag_target(cam, anchor, apx[0]), anchor, atol=1e-9)
