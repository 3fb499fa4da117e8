"""``skeletor-rig --preview R.png``: a picture of the rig, rendered off-screen with pyvista.

The mesh is coloured by part, bones are drawn as lines and joints as spheres
coloured by kind, in the window's colours (:mod:`skeletor_core.colors`), seen
from the camera of the session's first stroke (the view the user drew in).
Rendering lives in the app package: the core stays headless and imports this
only when the option is given.
"""

from __future__ import annotations

import numpy as np

from . import colors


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
    plotter.set_background(colors.PREVIEW_BACKGROUND)
    seg = result.segmentation
    if seg is not None:
        colours = colors.to_uint8(colors.part_palette(max(seg.count, 1)))[seg.face_labels]
        surf.cell_data["part"] = colours
        plotter.add_mesh(surf, scalars="part", rgb=True, opacity=0.45, smooth_shading=True)
    else:
        plotter.add_mesh(surf, color=colors.PREVIEW_MESH_COLOUR, opacity=0.45,
                         smooth_shading=True)
    sk = result.skeleton
    if sk is not None and sk.n_joints:
        child = np.flatnonzero(sk.parents >= 0)
        if len(child):
            pts = np.asarray(sk.positions)
            lines = np.hstack([np.full((len(child), 1), 2), sk.parents[child, None],
                               child[:, None]]).ravel()
            plotter.add_mesh(pv.PolyData(pts, lines=lines), color=colors.PREVIEW_BONE_COLOUR,
                             line_width=3)
        radius = 0.01 * mesh.scale
        for kind, colour in colors.JOINT_COLOURS.items():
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
