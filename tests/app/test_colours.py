"""One palette for the window, the ``--preview`` picture and the glTF part colours."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest
from skeletor_studio import colors

from skeletor_core import colors as core
from skeletor_core.io import gltf_export


def test_window_preview_and_gltf_take_their_colours_from_the_core():
    assert colors.part_palette is core.part_palette
    assert gltf_export.part_palette is core.part_palette
    assert colors.JOINT_COLOURS is core.JOINT_COLOURS


def test_part_palette_hues_differ_and_grow_by_appending():
    pal = core.part_palette(12)
    assert pal.shape == (12, 3) and pal.min() >= 0.0 and pal.max() <= 1.0
    hues = np.array([colorsys.rgb_to_hsv(*c)[0] for c in pal])
    gap = np.abs(hues[:, None] - hues[None])
    gap = np.minimum(gap, 1.0 - gap)[~np.eye(12, dtype=bool)]
    assert gap.min() > 0.02            # a shaded rendering still tells them apart
    np.testing.assert_array_equal(core.part_palette(30)[:12], pal)
    assert core.part_palette(0).shape == (0, 3)


@pytest.mark.parametrize("n", [-1, 2.5, True])
def test_part_palette_rejects_a_bad_count(n):
    with pytest.raises(ValueError, match="n must be"):
        core.part_palette(n)


def test_exported_part_colours_are_the_window_colours(tube_rig, tmp_path):
    """COLOR_0 of a glTF export holds the window's colour of each part (linear RGB)."""
    path = tmp_path / "tube.glb"
    gltf_export.export_rig(path, tube_rig.mesh, tube_rig.skeleton, tube_rig.weights,
                           segmentation=tube_rig.segmentation, part_colours=True)
    from skeletor_core.io import load_mesh_detailed

    got = load_mesh_detailed(path).scene.primitives[0].colours[:, :3]
    srgb = np.where(got <= 0.0031308, got * 12.92, 1.055 * np.power(got, 1 / 2.4) - 0.055)
    seen = np.unique(np.round(srgb, 4), axis=0)
    dist = np.linalg.norm(seen[:, None] - colors.part_palette(2)[None], axis=2)
    assert len(seen) == 2 and dist.min(axis=0).max() < 1e-3 and dist.min(axis=1).max() < 1e-3
