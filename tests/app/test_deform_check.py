"""The deformation menu (DQS) and the Check deformation command, in the real window (issue 13).

Real mouse clicks on the menu bar and its menus, real key presses, and the
window's own pixels.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest

from skeletor_core.types import SkinWeights
from skeletor_studio import colors
from skeletor_studio.viewport import Mode
from skeletor_studio.window import bone_screen_point
from tests.app.conftest import (
    MANNEQUIN_BONES,
    chroma_distance,
    forearm_tip,
    settle,
    to_widget,
)

pytestmark = pytest.mark.gui


def click_menu(qtbot, window, menu, action):
    """Click ``menu`` on the menu bar, then ``action`` in it, with the mouse."""
    bar = window.menuBar()
    QTest.mouseClick(bar, Qt.LeftButton, Qt.NoModifier,
                     bar.actionGeometry(menu.menuAction()).center())
    qtbot.waitUntil(menu.isVisible, timeout=3000)
    settle(qtbot)
    QTest.mouseClick(menu, Qt.LeftButton, Qt.NoModifier, menu.actionGeometry(action).center())
    qtbot.waitUntil(lambda: not menu.isVisible(), timeout=3000)
    settle(qtbot)


def test_dqs_chosen_in_the_menu_poses_the_dragged_limb(built, qtbot):
    from skeletor_core.deform import dual_quaternion_skinning, linear_blend_skinning

    w = built
    c = w.controller
    click_menu(qtbot, w, w.deformation_menu, w.act_deform["dqs"])
    assert c.deformation == "dqs" and c.session.deformation == "dqs"
    assert w.act_deform["dqs"].isChecked() and not w.act_laplacian.isChecked()
    assert not w.act_deform["laplacian"].isChecked()
    # drag the left hand up by 120 pixels
    w.set_mode(Mode.POSE)
    vp = w.viewport
    tip = forearm_tip(w)
    g = QPoint(*np.round(to_widget(w, bone_screen_point(w, tip, 0.7))).astype(int))
    QTest.mouseMove(vp.widget, g)
    settle(qtbot)
    QTest.mousePress(vp.widget, Qt.LeftButton, Qt.NoModifier, g)
    for k in range(1, 9):
        QTest.mouseMove(vp.widget, QPoint(g.x(), g.y() - 15 * k))
        settle(qtbot, 1)
    QTest.mouseRelease(vp.widget, Qt.LeftButton, Qt.NoModifier, QPoint(g.x(), g.y() - 120))
    settle(qtbot)
    s = c.session
    assert s.is_posed
    rest = s.mesh.vertices
    rig = s.rig
    dqs = dual_quaternion_skinning(rest, rig.skeleton, rig.weights, s.pose)
    lbs = linear_blend_skinning(rest, rig.skeleton, rig.weights, s.pose)
    shown = vp.mesh_vertices()
    assert np.abs(shown - dqs).max() < 1e-6 * s.mesh.scale
    # DQS is not LBS where the weights blend (the elbow), and the hand moved
    assert np.abs(shown - lbs).max() > 1e-4 * s.mesh.scale
    assert np.linalg.norm(shown - rest, axis=1).max() > 0.05
    # L turns the correction on: the menu follows
    QTest.keyClick(w, Qt.Key_L)
    settle(qtbot)
    assert c.deformation == "laplacian" and w.act_deform["laplacian"].isChecked()
    assert not w.act_deform["dqs"].isChecked()


def _bad_rgb(img):
    """(H, W) bool: pixels of the check's 'deforms badly' red."""
    return (chroma_distance(img, colors.CHECK_COLOURS[2]) < 0.06).reshape(img.shape[:2])


def test_check_deformation_colours_the_joints_and_the_mesh_near_them(built, qtbot):
    w = built
    c = w.controller
    vp = w.viewport
    click_menu(qtbot, w, w.deformation_menu, w.act_deform["lbs"])
    assert c.deformation == "lbs"
    # break the left forearm's skin next to the elbow: weighted to the right hand, its
    # elbow tears when bent (as a wrong stroke would make it)
    s = c.session
    rig = s.rig
    sk = rig.skeleton
    tip = forearm_tip(w)
    elbow = sk.bone_root(tip)
    right = min((j for j in range(sk.n_joints) if sk.kinds[j] == "end"),
                key=lambda j: np.linalg.norm(sk.positions[j] - MANNEQUIN_BONES["forearm_r"][1]))
    rest = s.mesh.vertices
    wj, ww = np.array(rig.weights.joints), np.array(rig.weights.weights)
    ring = np.flatnonzero((np.linalg.norm(rest - sk.positions[elbow], axis=1) < 0.06)
                          & (rest @ (sk.positions[tip] - sk.positions[elbow])
                             > sk.positions[elbow] @ (sk.positions[tip] - sk.positions[elbow])))
    assert len(ring) > 10
    wj[ring] = [right, 0, 0, 0]
    ww[ring] = [1.0, 0, 0, 0]
    broken = dataclasses.replace(rig, weights=SkinWeights(wj, ww, rig.weights.nearest))
    s.set_rig(broken, s.rig_key())
    settle(qtbot)
    before = vp.screenshot()
    assert _bad_rgb(before).sum() < 20              # no red before a check

    QTest.keyClick(w, Qt.Key_D, Qt.ControlModifier)   # Rig > Check deformation
    assert c.is_checking and not w.act_check.isEnabled()
    assert c.wait_for_check(180000)
    settle(qtbot)
    check = c.check
    assert check is not None and w.act_check.isEnabled()
    assert w.check_legend.isVisible() and w.act_clear_check.isEnabled()
    by_joint = {k.joint: k for k in check.checks}
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node"]
    assert set(by_joint) == set(art)                # every articulation joint, listed
    assert by_joint[elbow].flagged, by_joint[elbow].badness
    assert sk.names[elbow] in w.status_text()
    # the joints' glyphs take their badness colour (the neutral one with nothing to bend)
    rgb = vp.joints.data.point_data["rgb"]
    shown = vp._joint_split[0]
    for row, j in enumerate(shown):
        k = by_joint[j]
        want = colors.badness_colours([k.badness])[0] if k.bends else colors.MESH_COLOUR
        assert np.all(rgb[row] == colors.to_uint8([want])[0]), sk.names[j]
    # the other elbow, whose skin is intact, bends well: only the broken one is flagged
    other = min((j for j in art if sk.parents[j] >= 0),
                key=lambda j: np.linalg.norm(sk.positions[j] - MANNEQUIN_BONES["forearm_r"][0]))
    assert not by_joint[other].flagged, by_joint[other].badness
    # on screen: the broken elbow and the mesh around it are red, the intact elbow's
    # mesh shows its own (not red) colour
    img = vp.screenshot()
    bad = _bad_rgb(img)
    px, _ = vp.camera().project(sk.positions[[elbow, other]])
    (x, y), (xo, yo) = np.round(px).astype(int)
    assert bad[y - 12:y + 13, x - 12:x + 13].sum() > 100
    assert not bad[yo - 12:yo + 13, xo - 12:xo + 13].any()
    want = colors.badness_colours([by_joint[other].badness])[0]
    assert (chroma_distance(img[yo - 12:yo + 13, xo - 12:xo + 13], want) < 0.05).sum() > 100
    assert bad.sum() > _bad_rgb(before).sum() + 200

    # clear the check from the Rig menu: the colours go
    click_menu(qtbot, w, w.rig_menu, w.act_clear_check)
    assert c.check is None and not w.check_legend.isVisible()
    assert _bad_rgb(vp.screenshot()).sum() < 20
