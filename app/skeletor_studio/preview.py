"""``skeletor-rig --preview R.png``: a picture of the rig, rendered off-screen with pyvista.

The mesh is coloured by part, bones are drawn as lines and joints as spheres
coloured by kind, seen from the camera of the session's first stroke (the
view the user drew in).  Rendering lives in the app package: the core stays
headless and imports this only when the option is given.
"""

from __future__ import annotations

import numpy as np

#: Joint colours by kind (RGB 0..1).
KIND_COLOURS = {
    "junction": (0.85, 0.1, 0.1),
    "boundary": (1.0, 0.75, 0.0),
    "end": (0.1, 0.6, 1.0),
    "node": (0.25, 0.25, 0.25),
}


def part_colours(n: int) -> np.ndarray:
    """(n, 3) distinct, light colours (golden-ratio hues)."""
    import colorsys

    return np.array([colorsys.hsv_to_rgb((0.12 + 0.618034 * i) % 1.0, 0.45, 0.95)
                     for i in range(max(n, 1))])


def render_preview(path, result, window_size=None) -> None:
    """Write a PNG of a :class:`~skeletor_core.pipeline.RigResult`.

    Parameters
    ----------
    path : str or os.PathLike
    result : RigResult
        Whatever stages ran: the mesh always, parts, bones and joints when present.
    window_size : (int, int), optional
        Picture size; default the first stroke's camera window.
    """
    import pyvista as pv

    mesh = result.mesh
    faces = np.hstack([np.full((mesh.n_faces, 1), 3), mesh.faces]).ravel()
    surf = pv.PolyData(np.asarray(mesh.vertices), faces)
    strokes = result.session.strokes if result.session is not None else ()
    cam = strokes[0].camera if strokes else None
    size = window_size or (cam.window_size if cam is not None else (800, 600))
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    plotter.set_background("white")
    seg = result.segmentation
    if seg is not None:
        colours = (part_colours(seg.count)[seg.face_labels] * 255).astype(np.uint8)
        surf.cell_data["part"] = colours
        plotter.add_mesh(surf, scalars="part", rgb=True, opacity=0.45, smooth_shading=True)
    else:
        plotter.add_mesh(surf, color=(0.85, 0.85, 0.85), opacity=0.45, smooth_shading=True)
    sk = result.skeleton
    if sk is not None and sk.n_joints:
        child = np.flatnonzero(sk.parents >= 0)
        if len(child):
            pts = np.asarray(sk.positions)
            lines = np.hstack([np.full((len(child), 1), 2), sk.parents[child, None],
                               child[:, None]]).ravel()
            plotter.add_mesh(pv.PolyData(pts, lines=lines), color=(0.1, 0.1, 0.1),
                             line_width=3)
        radius = 0.01 * mesh.scale
        for kind, colour in KIND_COLOURS.items():
            sel = [j for j in range(sk.n_joints) if sk.kinds[j] == kind]
            if not sel:
                continue
            r = radius * (0.5 if kind == "node" else 1.0)
            glyphs = pv.PolyData(np.asarray(sk.positions)[sel]).glyph(
                geom=pv.Sphere(radius=r), scale=False, orient=False)
            plotter.add_mesh(glyphs, color=colour)
    if cam is not None:
        pc = plotter.camera
        pc.position = tuple(cam.position)
        pc.focal_point = tuple(cam.focal_point)
        pc.up = tuple(cam.view_up)
        if cam.parallel_projection:
            pc.parallel_projection = True
            pc.parallel_scale = cam.parallel_scale
        else:
            pc.view_angle = cam.view_angle
        plotter.renderer.ResetCameraClippingRange()
    else:
        plotter.view_isometric()
    plotter.screenshot(str(path))
    plotter.close()
