"""The colours that carry meaning: one per mesh part, one per joint kind.

Part ``i`` grew from reference bone ``i`` (thesis ch. 5), so a reference
bone, the sketched bones merged into it and the part it grew share one
colour.  The app's viewport, its ``--preview`` picture and the glTF export's
part colours (``COLOR_0``) all take their colours from here, so that a part
or a joint kind looks the same in the window, in the preview and in Blender.
Colours are sRGB in 0..1; what only the window draws (background, hover,
strokes) stays in the app.
"""

from __future__ import annotations

import colorsys

import numpy as np

__all__ = ["CHECK_COLOURS", "JOINT_COLOURS", "badness_colours", "part_palette"]

#: Joint colour by kind (the ``skeletor-report/1`` kinds).
JOINT_COLOURS = {
    "junction": (0.92, 0.16, 0.16),
    "boundary": (1.00, 0.78, 0.05),
    "end": (0.15, 0.80, 0.30),
    "node": (0.55, 0.72, 1.00),
    "joint": (0.80, 0.35, 0.95),
}


def part_palette(n: int) -> np.ndarray:
    """``n`` colours of distinct hues, one per part.

    Hues step by the golden angle, so parts of neighbouring index differ
    strongly; saturation and value alternate a little to separate colours
    of close hue when there are many.  They differ in hue, not only in
    lightness, so a shaded rendering still tells them apart.

    Parameters
    ----------
    n : int
        How many colours, >= 0.

    Returns
    -------
    (n, 3) float64
        sRGB in [0, 1]; the first ``k`` colours are the same for every ``n >= k``.
    """
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    golden = 0.618033988749895
    out = np.empty((int(n), 3))
    for i in range(int(n)):
        h = (0.02 + i * golden) % 1.0
        s = 0.85 if i % 2 == 0 else 0.65
        v = 0.95 if (i // 2) % 2 == 0 else 0.80
        out[i] = colorsys.hsv_to_rgb(h, s, v)
    return out


#: The deformation check's colours (:mod:`skeletor_core.deform.check`): a joint that bends
#: well, one at its threshold (badness 1), and one at twice it or worse.
CHECK_COLOURS = ((0.20, 0.72, 0.30), (1.00, 0.80, 0.10), (0.90, 0.12, 0.10))


def badness_colours(badness) -> np.ndarray:
    """The check's colour of each badness: green at 0, yellow at 1 (flagged above), red at 2+.

    Parameters
    ----------
    badness : (N,) float
        :attr:`skeletor_core.deform.check.JointCheck.badness`, >= 0.

    Returns
    -------
    (N, 3) float64
        sRGB in [0, 1], linear between the three :data:`CHECK_COLOURS`.
    """
    b = np.clip(np.nan_to_num(np.asarray(badness, dtype=np.float64), nan=2.0), 0.0, 2.0)
    good, limit, bad = (np.array(c) for c in CHECK_COLOURS)
    lo = np.minimum(b, 1.0)[:, None]
    hi = np.maximum(b - 1.0, 0.0)[:, None]
    return np.where(b[:, None] <= 1.0, good + lo * (limit - good), limit + hi * (bad - limit))
