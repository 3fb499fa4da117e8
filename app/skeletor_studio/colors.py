"""Colours of the viewport: parts and clusters, joint kinds, bones, strokes.

Part ``i`` grew from reference bone ``i`` (thesis ch. 5), so a reference
bone, the sketched bones merged into it and the part it grew share one colour.
The palette's colours differ in hue, not only in lightness, so that a shaded
rendering still tells them apart (the GUI tests count them in screenshots).
"""

from __future__ import annotations

import colorsys

import numpy as np

#: Joint colour by kind (``skeletor-report/1`` kinds).
JOINT_COLOURS = {
    "junction": (0.92, 0.16, 0.16),
    "boundary": (1.00, 0.78, 0.05),
    "end": (0.15, 0.80, 0.30),
    "node": (0.55, 0.72, 1.00),
}
MESH_COLOUR = (0.80, 0.80, 0.78)
WIREFRAME_COLOUR = (0.25, 0.25, 0.28)
BACKGROUND_TOP = (0.32, 0.34, 0.43)
BACKGROUND_BOTTOM = (0.10, 0.10, 0.12)
BONE_COLOUR = (0.96, 0.96, 0.96)
BONE_HOVER_COLOUR = (1.00, 0.85, 0.10)
BONE_DRAG_COLOUR = (1.00, 0.45, 0.05)
STROKE_COLOUR = (0.05, 0.05, 0.05)
STROKE_SELECTED_COLOUR = (1.0, 1.0, 1.0)
LIVE_STROKE_COLOUR = (1.0, 0.95, 0.2)
MISSED_COLOUR = (0.45, 0.45, 0.45)


def palette(n: int) -> np.ndarray:
    """``n`` colours of distinct hues.

    Hues step by the golden angle so neighbours in index differ strongly;
    saturation and value alternate a little to separate colours of close
    hue when there are many.

    Returns
    -------
    (n, 3) float64 in [0, 1]
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    golden = 0.618033988749895
    out = np.empty((n, 3))
    for i in range(n):
        h = (0.02 + i * golden) % 1.0
        s = 0.85 if i % 2 == 0 else 0.65
        v = 0.95 if (i // 2) % 2 == 0 else 0.80
        out[i] = colorsys.hsv_to_rgb(h, s, v)
    return out


def to_uint8(rgb) -> np.ndarray:
    """Colours in [0, 1] as uint8 (what VTK's direct scalars take)."""
    return np.clip(np.round(np.asarray(rgb, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def darker(rgb, factor: float = 0.6) -> np.ndarray:
    return np.asarray(rgb, dtype=np.float64) * factor
