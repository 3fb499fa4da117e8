"""Generate the bundled default model and its sketch session.

The mannequin is a smooth union of capsules (head, neck, chest, belly, pelvis,
upper arms, forearms, hands, thighs, shins, feet) in an A-pose, contoured by
marching cubes.  Y is up, the feet stand on y = 0, the figure faces +z and is
1.75 units tall.  The sketch session draws one stroke per bone from the front,
as a careful user would: spine, head, upper arms, forearms, thighs, shins.

Run from the project root:  python tools/make_mannequin.py
It rewrites resources/mannequin.obj and resources/mannequin.sketch.json.
"""

from __future__ import annotations

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.join(ROOT, "resources")
sys.path.insert(0, ROOT)

from tests import shapes  # noqa: E402
from skeletor_core.io import save_mesh, write_sketch  # noqa: E402
from skeletor_core.types import SketchSession  # noqa: E402


def _arm(side: float):
    sh = np.array([0.19 * side, 1.38, 0.0])
    d = np.array([np.cos(np.radians(40)) * side, -np.sin(np.radians(40)), 0.0])
    elbow = sh + 0.27 * d
    wrist = elbow + 0.25 * d + np.array([0, 0, 0.02])
    tip = wrist + 0.15 * d
    return sh, elbow, wrist, tip


def _leg(side: float):
    hip = np.array([0.09 * side, 0.90, 0.0])
    knee = np.array([0.11 * side, 0.50, 0.01])
    ankle = np.array([0.12 * side, 0.09, -0.01])
    toe = np.array([0.13 * side, 0.04, 0.15])
    return hip, knee, ankle, toe


def capsules():
    caps = [
        ((-0.08, 0.93, 0.0), (0.08, 0.93, 0.0), 0.11),   # pelvis
        ((0.0, 0.95, 0.0), (0.0, 1.22, 0.0), 0.105),      # belly
        ((-0.09, 1.30, 0.0), (0.09, 1.30, 0.0), 0.12),   # chest
        ((0.0, 1.38, 0.0), (0.0, 1.52, 0.0), 0.048),      # neck
        ((0.0, 1.60, 0.015), (0.0, 1.67, 0.0), 0.095),    # head
    ]
    for side in (-1.0, 1.0):
        sh, elbow, wrist, tip = _arm(side)
        caps += [(sh, elbow, 0.048), (elbow, wrist, 0.038), (wrist, tip, 0.032)]
        hip, knee, ankle, toe = _leg(side)
        caps += [(hip, knee, 0.072), (knee, ankle, 0.052), (ankle, toe, 0.04)]
    return caps


def bones():
    """The bones a careful user strokes: (name, polyline)."""
    out = [("spine", [(0.0, 0.90, 0.0), (0.0, 1.40, 0.0)]),
           ("head", [(0.0, 1.46, 0.0), (0.0, 1.74, 0.0)])]
    for side, tag in ((1.0, "l"), (-1.0, "r")):
        sh, elbow, _, tip = _arm(side)
        out += [(f"upper_arm_{tag}", [sh, elbow]), (f"forearm_{tag}", [elbow, tip])]
        hip, knee, ankle, _ = _leg(side)
        out += [(f"thigh_{tag}", [hip, knee]), (f"shin_{tag}", [knee, ankle])]
    return out


def front_camera():
    return shapes.camera_looking_at((0.0, 0.88, 0.0), direction=(0, 0, -1), distance=5.0,
                                    parallel_scale=1.0, window_size=(800, 600))


def make_mesh(resolution: float = 0.016):
    sdf = shapes.capsules_sdf(capsules(), blend=0.01)
    return shapes.implicit_surface(sdf, [[-0.9, -0.08, -0.2], [0.9, 1.85, 0.3]], resolution,
                                   smooth_iterations=15)


def make_session(mesh_name: str = "mannequin.obj") -> SketchSession:
    cam = front_camera()
    strokes = []
    for i, (_, poly) in enumerate(bones()):
        strokes.append(shapes.stroke_along(cam, poly, n=30, jitter=1.0, seed=i))
    return SketchSession(strokes=tuple(strokes), mesh=mesh_name)


def main():
    mesh = make_mesh()
    save_mesh(os.path.join(HERE, "mannequin.obj"), mesh)
    write_sketch(os.path.join(HERE, "mannequin.sketch.json"), make_session())
    print(f"mannequin: {mesh.n_vertices} vertices, {mesh.n_faces} faces, "
          f"watertight={mesh.is_watertight}, components={mesh.n_components}")


if __name__ == "__main__":
    main()
