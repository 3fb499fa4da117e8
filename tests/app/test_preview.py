"""``skeletor-rig --preview``: the off-screen picture of a rig (skeletor_studio.preview)."""

from __future__ import annotations

import numpy as np
import pytest

from skeletor_core.pipeline import RigResult
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.types import Skeleton, SketchSession
from tests import shapes
from tests.app.conftest import colour_near
from tests.core.skeleton.synthetic import reference_bones_for, segmentation_from_labels


def test_preview_draws_parts_bones_and_joints_from_the_first_stroke_camera(tmp_path):
    pytest.importorskip("pyvista")
    from skeletor_studio.preview import render_preview

    mesh = shapes.bent_tube(1.0, 1.0, 90.0, radius=0.15)
    c = mesh.face_centroids
    labels = (c[:, 0] + c[:, 1] > 0).astype(np.int64)
    seg = segmentation_from_labels(mesh, labels)
    sk = extract_skeleton(mesh, seg, reference_bones_for(
        mesh, labels, [[[0, -1, 0], [0, 0, 0]], [[0, 0, 0], [1, 0, 0]]]))
    cam = shapes.camera_looking_at((0.3, -0.3, 0.0), parallel_scale=0.9, window_size=(320, 240))
    session = SketchSession((shapes.stroke_along(cam, [[0, -1, 0], [0, 0, 0]]),))
    out = tmp_path / "rig.png"
    render_preview(out, RigResult(mesh=mesh, session=session, segmentation=seg, skeleton=sk))
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape == (240, 320, 3)
    background = np.all(img == 255, axis=2)
    assert 0.05 < 1 - background.mean() < 0.9  # the tube fills part of the view
    # two part colours, dark bone lines and the joints' colours are visible
    fg = img[~background]
    assert len(np.unique(fg // 32, axis=0)) > 4
    assert (fg.max(axis=1) < 100).sum() > 20


def test_preview_draws_each_joint_kind_in_the_window_colour(tmp_path):
    """Free ends were blue in the preview and green in the window: one palette now."""
    pytest.importorskip("pyvista")
    from skeletor_studio import colors
    from skeletor_studio.preview import render_preview

    mesh = shapes.bent_tube(1.0, 1.0, 90.0, radius=0.15)
    # joints beside the tube, so that no translucent surface tints them
    sk = Skeleton(positions=[[-0.6, -0.9, 0], [-0.6, -0.3, 0], [-0.6, 0.3, 0], [-0.6, 0.6, 0],
                             [-0.2, 0.6, 0], [-0.9, 0.6, 0]],
                  parents=[-1, 0, 1, 2, 3, 3], kinds=("end", "node", "boundary", "junction",
                                                      "end", "end"), parts=[0, 0, 0, 1, 1, 2])
    cam = shapes.camera_looking_at((0.0, 0.0, 0.0), parallel_scale=1.2, window_size=(320, 320))
    session = SketchSession((shapes.stroke_along(cam, [[0, -1, 0], [0, 0, 0]]),))
    out = tmp_path / "rig.png"
    render_preview(out, RigResult(mesh=mesh, session=session, skeleton=sk))
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    px, _ = cam.project(sk.positions)
    for j, kind in enumerate(sk.kinds):
        if kind == "node":
            continue   # drawn small, under the bone line
        assert colour_near(img, px[j], colors.JOINT_COLOURS[kind], radius=2), (j, kind)
        for other, rgb in colors.JOINT_COLOURS.items():
            if other not in (kind, "node"):
                assert not colour_near(img, px[j], rgb, radius=2), (j, kind, other)


@pytest.mark.parametrize("display", [None, "dead"])
def test_headless_preview_prints_nothing(tmp_path, display):
    """Without an X display, or with a DISPLAY no server answers at (an ssh session
    without X forwarding), the preview renders off-screen (EGL) with an empty stderr: VTK
    used to print its coloured 'bad X server connection' warning first."""
    import os
    import subprocess
    import sys

    pytest.importorskip("pyvista")
    from skeletor_core.io import save_mesh, write_sketch
    from tests.conftest import ROOT

    mesh = shapes.cylinder(length=2.0, radius=0.2)
    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2, window_size=(320, 240))
    save_mesh(tmp_path / "tube.obj", mesh)
    write_sketch(tmp_path / "s.json", SketchSession(
        (shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)]),)))
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "app")])
    if display == "dead":
        n = next(n for n in range(977, 1100) if not os.path.exists(f"/tmp/.X11-unix/X{n}"))
        env["DISPLAY"] = f":{n}"
    out = subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli",
                          str(tmp_path / "tube.obj"),
                          "--sketch", str(tmp_path / "s.json"), "--until", "sketch", "--preview",
                          str(tmp_path / "p.png")], env=env, capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "p.png").convert("RGB")).astype(int)
    assert img.shape == (240, 320, 3) and (img != 255).any()
