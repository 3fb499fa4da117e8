"""The model comes back whole in the app (issue 11): its texture, its joints by name, the export.

Real windows, real pixels: the textured model is a mannequin OBJ+MTL+PNG made
by ``tests/shapes.write_textured_obj`` (its lower half a plain blue cloth, its
upper half a texture without blue-dominant colours).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from tests import shapes
from tests.app.conftest import MANNEQUIN, MANNEQUIN_SESSION, chroma_distance, settle

pytestmark = pytest.mark.gui

#: The textured mannequin's cloth (its MTL's Kd), as the window shows it.
CLOTH = (0.2, 0.3, 0.8)


@pytest.fixture
def textured(tmp_path_factory, mannequin):
    folder = tmp_path_factory.mktemp("textured")
    return shapes.write_textured_obj(mannequin, folder, "mannequin")


def _cloth_pixels(img) -> int:
    return int(np.count_nonzero(chroma_distance(img.reshape(-1, 3), CLOTH) < 0.08))


def test_the_mesh_layer_shows_the_models_texture_and_parts_cover_it(make_studio, qtbot,
                                                                     textured):
    w = make_studio(mesh=str(textured))
    vp = w.viewport
    assert vp.has_look
    img = vp.screenshot()
    cloth = _cloth_pixels(img)
    assert cloth > 2000  # the legs in their material's colour
    # the texture: colours the plain grey surface never has, above the cloth
    upper = img[: img.shape[0] // 2].reshape(-1, 3).astype(int)
    assert np.count_nonzero(np.ptp(upper, axis=1) > 60) > 1000
    # with the strokes built, the Parts layer covers the look; without it the look is back
    assert w.controller.open_sketch(str(MANNEQUIN_SESSION), on_current_mesh=True)
    assert w.controller.wait_for_build(120000)
    settle(qtbot)
    assert _cloth_pixels(vp.screenshot()) < cloth // 10
    w.display_panel.boxes["parts"].setChecked(False)
    settle(qtbot)
    assert _cloth_pixels(vp.screenshot()) > 0.75 * cloth  # the skeleton is drawn over it
    w.display_panel.boxes["mesh"].setChecked(False)
    settle(qtbot)
    assert _cloth_pixels(vp.screenshot()) == 0


def test_the_skeleton_shown_is_the_articulations_named_and_renamable(make_studio, qtbot,
                                                                      tmp_path):
    w = make_studio(sketch=str(MANNEQUIN_SESSION))
    c = w.controller
    assert c.wait_for_build(120000)
    settle(qtbot)
    sk = c.rig.skeleton
    art = [sk.names[j] for j in range(sk.n_joints) if sk.kinds[j] != "node"]
    assert w.joints_panel.names() == art
    assert {"hips", "leftUpperArm", "rightLowerLeg", "head"} <= set(art)
    # bone nodes are not shown: the Bone nodes layer starts off
    assert not w.display_panel.boxes["nodes"].isChecked()
    assert not w.viewport.nodes.actor.GetVisibility()
    assert w.viewport.joints.actor.GetVisibility()
    # rename in the panel, as a user edits the item
    hand = sk.names.index("leftHand")
    w.joints_panel.item_of(hand).setText(0, "hand.L")
    settle(qtbot)
    assert c.rig.skeleton.names[hand] == "hand.L"
    assert "hand.L" in w.joints_panel.names() and c.modified
    # a name already taken is refused and the list shows the name the joint has
    w.joints_panel.item_of(hand).setText(0, "rightHand")
    settle(qtbot)
    assert c.rig.skeleton.names[hand] == "hand.L" and "rightHand" in c.rig.skeleton.names
    assert w.joints_panel.item_of(hand).text(0) == "hand.L"
    # the rename is saved in the session and survives a rebuild of it
    path = tmp_path / "named.sketch.json"
    assert w.save_sketch(str(path))
    assert json.loads(path.read_text())["joint_names"] == {"leftHand": "hand.L"}
    w2 = make_studio(mesh=str(MANNEQUIN), sketch=str(path))
    assert w2.controller.wait_for_build(120000)
    assert "hand.L" in w2.controller.rig.skeleton.names


def test_the_export_dialog_writes_what_it_offers(make_studio, qtbot, tmp_path, textured):
    from tests.gltf_validator import problems, require_validator, validate

    w = make_studio(mesh=str(textured))
    c = w.controller
    assert c.open_sketch(str(MANNEQUIN_SESSION), on_current_mesh=True)
    assert c.wait_for_build(120000)
    settle(qtbot)
    out = tmp_path / "rig.gltf"

    def fill():
        dialog = next(d for d in QtWidgets.QApplication.topLevelWidgets()
                      if d.isVisible() and d.windowTitle() == "Export rigged glTF")
        dialog.path.setText(str(out))
        dialog.keep_nodes.setChecked(True)
        dialog.findChild(QtWidgets.QDialogButtonBox).button(
            QtWidgets.QDialogButtonBox.Save).click()

    QtCore.QTimer.singleShot(300, fill)
    assert w.export_glb()
    assert (tmp_path / "rig.bin").exists()
    doc = json.loads(out.read_text())
    # the nodes were kept; a joint per branch of the root and of each junction, the root's tip
    sk = c.rig.skeleton
    hubs = [j for j in range(sk.n_joints) if sk.parents[j] < 0 or len(sk.children[j]) >= 2]
    assert len(doc["skins"][0]["joints"]) == sk.n_joints + sum(len(sk.children[j])
                                                               for j in hubs) + 1
    assert len(doc["materials"]) == 2 and len(doc["images"]) == 1
    assert all("TEXCOORD_0" in p["attributes"] for p in doc["meshes"][0]["primitives"])
    require_validator()
    for summary in validate(out):
        assert problems(summary) == [], summary
    assert "2 materials" in w.status_text()
