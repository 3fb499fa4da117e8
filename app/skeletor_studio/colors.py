"""Colours of the window: the core's part and joint-kind colours, and the window's own.

The colours that mean something (a part, a joint kind) come from
:mod:`skeletor_core.colors`, which the ``--preview`` picture and the glTF
export use too, so the window, the preview and an exported file agree.
This module adds what only the window draws: background, mesh, bones,
hover and drag highlights, strokes.
"""

from __future__ import annotations

import numpy as np

from skeletor_core.colors import CHECK_COLOURS, JOINT_COLOURS, badness_colours, part_palette

__all__ = [
    "BACKGROUND_BOTTOM", "BACKGROUND_TOP", "BONE_COLOUR", "BONE_DRAG_COLOUR",
    "BONE_HOVER_COLOUR", "CHECK_COLOURS", "JOINT_COLOURS", "LIVE_STROKE_COLOUR", "MESH_COLOUR",
    "MISSED_COLOUR", "PREVIEW_BACKGROUND", "PREVIEW_BONE_COLOUR", "PREVIEW_MESH_COLOUR",
    "STROKE_COLOUR", "STROKE_SELECTED_COLOUR", "WIREFRAME_COLOUR", "badness_colours", "darker",
    "part_palette",
    "to_uint8",
]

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
#: The ``--preview`` picture: a light background, so dark bones and a light mesh.
PREVIEW_BACKGROUND = (1.0, 1.0, 1.0)
PREVIEW_BONE_COLOUR = (0.1, 0.1, 0.1)
PREVIEW_MESH_COLOUR = (0.85, 0.85, 0.85)


def to_uint8(rgb) -> np.ndarray:
    """Colours in [0, 1] as uint8 (what VTK's direct scalars take)."""
    return np.clip(np.round(np.asarray(rgb, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def darker(rgb, factor: float = 0.6) -> np.ndarray:
    """The colours ``rgb`` scaled toward black by ``factor``."""
    return np.asarray(rgb, dtype=np.float64) * factor
