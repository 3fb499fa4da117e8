"""What the viewport draws, computed without a display: painted strokes, colours."""

from __future__ import annotations

import numpy as np

from skeletor_studio import colors, scene
from tests.shapes import camera_looking_at, stroke_along
from skeletor_core.types import Skeleton, Stroke


def test_painted_stroke_lies_on_the_front_surface(cylinder):
    cam = camera_looking_at((0, 0, 0), distance=5.0, parallel_scale=1.5)
    stroke = stroke_along(cam, [(0, -0.8, 0), (0, 0.8, 0)], n=30)
    runs = scene.painted_stroke(cylinder, stroke, lift=0.0)
    assert len(runs) == 1 and len(runs[0]) == 30
    # the cylinder (radius 0.2 about y) is seen from +z: first hits at z = +0.2
    np.testing.assert_allclose(runs[0][:, 2], 0.2, atol=0.01)
    lifted = scene.painted_stroke(cylinder, stroke)
    assert np.all(lifted[0][:, 2] > runs[0][:, 2])


def test_painted_stroke_breaks_where_rays_miss(cylinder):
    cam = camera_looking_at((0, 0, 0), distance=5.0, parallel_scale=1.5)
    w, _ = cam.window_size
    px, _ = cam.project(np.array([[0, -0.5, 0], [0, 0.5, 0]]))
    # across the tube: left of it, over it, right of it
    pts = np.column_stack([np.linspace(w * 0.2, w * 0.8, 60), np.full(60, px[0, 1])])
    runs = scene.painted_stroke(cylinder, Stroke(cam, pts))
    assert len(runs) == 1
    assert 2 <= len(runs[0]) < 30
    missed = Stroke(cam, [[5.0, 5.0], [10.0, 5.0]])
    assert scene.painted_stroke(cylinder, missed) == []


def test_palette_hues_are_distinct():
    pal = colors.part_palette(24)
    chroma = pal / np.linalg.norm(pal, axis=1, keepdims=True)
    cos = chroma @ chroma.T
    np.fill_diagonal(cos, 0)
    assert cos.max() < 0.9999
    assert np.all(pal.max(axis=1) - pal.min(axis=1) > 0.3)  # saturated, never grey


def test_bone_colours_mark_the_chain():
    pos = np.zeros((4, 3))
    pos[:, 0] = np.arange(4)
    sk = Skeleton(pos, [-1, 0, 1, 2], ("junction", "node", "boundary", "end"), [0, 0, 0, 1])
    rgb = scene.bone_colours(sk, [2, 1])
    assert rgb.shape == (3, 3)
    np.testing.assert_allclose(rgb[0], colors.BONE_HOVER_COLOUR)
    np.testing.assert_allclose(rgb[1], colors.BONE_HOVER_COLOUR)
    np.testing.assert_allclose(rgb[2], colors.BONE_COLOUR)
