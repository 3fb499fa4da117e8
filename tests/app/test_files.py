"""Files in the app: sessions, title and unsaved mark, autosave and recovery, closing, params."""

from __future__ import annotations

import json
import os

import pytest
from PySide6.QtWidgets import QMessageBox

from skeletor_core.io import read_sketch
from tests.app.conftest import (
    MANNEQUIN,
    MANNEQUIN_BONES,
    MANNEQUIN_SESSION,
    draw_stroke,
    limb_pixels,
    settle,
)

pytestmark = pytest.mark.gui

B = QMessageBox.StandardButton


def draw_limbs(qtbot, window, names):
    for name in names:
        a, b = MANNEQUIN_BONES[name]
        draw_stroke(qtbot, window, limb_pixels(window, a, b))


def test_title_marks_unsaved_strokes_and_save_clears_it(studio, qtbot, tmp_path):
    c = studio.controller
    c.set_auto_update(False)
    assert studio.windowTitle().startswith("mannequin.obj")
    assert not studio.isWindowModified()
    draw_limbs(qtbot, studio, ["thigh_l"])
    assert studio.isWindowModified()
    path = tmp_path / "mine.sketch.json"
    assert studio.save_sketch(str(path))
    assert not studio.isWindowModified()
    assert studio.windowTitle().startswith("mine.sketch.json")
    saved = read_sketch(path)
    assert len(saved.strokes) == 1
    # the mesh is named relative to the session file, as the format asks
    assert os.path.normpath(os.path.join(tmp_path, saved.mesh)) == str(MANNEQUIN)
    assert saved.strokes[0].camera.to_dict() == c.session.strokes[0].camera.to_dict()
    # undo back past the save marks it modified again
    studio.act_undo.trigger()
    assert studio.isWindowModified()


def test_open_session_from_the_command_line(make_studio):
    w = make_studio(sketch=str(MANNEQUIN_SESSION))
    w.controller.wait_for_build()
    s = w.controller.session
    assert s.n_strokes == 10 and not w.isWindowModified()
    assert w.controller.mesh_path == str(MANNEQUIN)
    assert w.controller.session_path == str(MANNEQUIN_SESSION)
    assert "mannequin.sketch.json" in w.windowTitle()


def test_autosave_and_recovery_after_a_crash(make_studio, qtbot, studio_home):
    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["thigh_l", "thigh_r"])
    auto = w.controller.autosave_file()
    assert auto and os.path.isfile(auto)
    with open(auto, encoding="utf-8") as fh:
        data = json.load(fh)
    assert data["format"] == "skeletor-sketch/1" and len(data["strokes"]) == 2
    assert os.path.abspath(data["mesh"]) == str(MANNEQUIN)
    strokes = w.controller.session.strokes
    # "crash": the next start finds the autosave and offers it back
    asked = []

    def answer(title, text, buttons, default):
        asked.append(text)
        return B.Yes

    w2 = make_studio(answer=answer)
    w2.offer_recovery()
    assert asked and "2 strokes" in asked[0]
    s2 = w2.controller.session
    assert s2.n_strokes == 2 and w2.isWindowModified()
    for a, b in zip(strokes, s2.strokes):
        assert a.camera.to_dict() == b.camera.to_dict()
    # saving removes the autosave
    w2.save_sketch(str(studio_home / "kept.sketch.json"))
    assert not os.path.exists(auto)


def test_declining_recovery_removes_the_autosave(make_studio, qtbot):
    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["shin_l"])
    auto = w.controller.autosave_file()
    assert os.path.isfile(auto)
    w2 = make_studio(answer=lambda *a: B.No)
    w2.offer_recovery()
    assert w2.controller.session.n_strokes == 0
    assert not os.path.exists(auto)


def _recording(answer, asked):
    """An ``ask`` that records each question's title and answers ``answer``."""
    def ask(title, text, buttons, default):
        asked.append(title)
        return answer
    return ask


def _relaunch_offers(make_studio, mesh=None):
    """Start the app again as ``skeletor-studio`` does and say what recovery it offers.

    Returns the titles of the questions asked and the window (which answered
    Yes to a recovery offer).
    """
    asked = []
    w = make_studio(mesh, answer=_recording(B.Yes, asked))
    w.offer_recovery()      # what main() runs once the window is up
    return asked, w


def test_discard_on_quit_means_no_recovery_at_the_next_start(make_studio, qtbot):
    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["thigh_l"])
    auto = w.controller.autosave_file()
    assert os.path.isfile(auto)
    asked = []
    w.ask = _recording(B.Discard, asked)
    assert w.close()
    assert asked == ["Unsaved strokes"]
    assert not os.path.exists(auto)
    offers, w2 = _relaunch_offers(make_studio)
    assert offers == []
    assert w2.controller.session.n_strokes == 0 and not w2.isWindowModified()


def test_without_discard_the_strokes_are_offered_back(make_studio, qtbot):
    """A crash (no close at all), or a quit cancelled and then a crash: recovery offered."""
    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["thigh_l", "shin_l"])
    auto = w.controller.autosave_file()
    asked = []
    w.ask = _recording(B.Cancel, asked)
    assert not w.close()
    assert asked == ["Unsaved strokes"] and w.isVisible()
    assert os.path.isfile(auto)
    # the process dies here: no close, no answer
    offers, w2 = _relaunch_offers(make_studio)
    assert offers == ["Recover strokes"]
    assert w2.controller.session.n_strokes == 2 and w2.isWindowModified()
    for a, b in zip(w.controller.session.strokes, w2.controller.session.strokes):
        assert a.camera.to_dict() == b.camera.to_dict()


def test_reopening_the_saved_session_after_a_crash_offers_the_newer_strokes(make_studio, qtbot,
                                                                          tmp_path):
    """The usual way back after a crash is to open the session again: the strokes drawn
    since it was saved must still be offered, not wiped by opening it."""
    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["thigh_l"])
    saved = tmp_path / "work.sketch.json"
    assert w.save_sketch(str(saved))
    draw_limbs(qtbot, w, ["shin_l"])
    auto = w.controller.autosave_file()
    assert os.path.isfile(auto)
    # the process dies here; the user opens the session they saved
    asked = []
    w2 = make_studio(sketch=str(saved), answer=_recording(B.Yes, asked))
    assert w2.controller.session.n_strokes == 1
    assert os.path.isfile(auto)
    w2.offer_recovery()
    assert asked == ["Recover strokes"]
    assert w2.controller.session.n_strokes == 2 and w2.isWindowModified()


def test_discard_when_opening_another_mesh_drops_that_mesh_autosave(make_studio, qtbot,
                                                                    tmp_path):
    from tests import shapes
    from skeletor_core.io import save_mesh

    w = make_studio()
    w.controller.set_auto_update(False)
    draw_limbs(qtbot, w, ["thigh_l"])
    auto = w.controller.autosave_file()
    assert os.path.isfile(auto)
    # the other file does not open: the strokes stay on screen, so does their autosave
    w.ask = lambda *a: B.Discard
    assert not w.open_mesh(str(tmp_path / "missing.obj"))
    assert w.controller.session.n_strokes == 1 and os.path.isfile(auto)
    assert w.error_box is not None and w.error_box.isVisible()
    w.error_box.close()
    tube = tmp_path / "tube.obj"
    save_mesh(tube, shapes.cylinder())
    assert w.open_mesh(str(tube))
    assert not os.path.exists(auto)
    offers, _ = _relaunch_offers(make_studio)
    assert offers == []


def test_undoing_every_stroke_removes_the_autosave(studio, qtbot):
    studio.controller.set_auto_update(False)
    draw_limbs(qtbot, studio, ["shin_r"])
    auto = studio.controller.autosave_file()
    assert os.path.isfile(auto)
    studio.act_undo.trigger()
    assert not os.path.exists(auto)


def test_closing_with_unsaved_strokes_asks_first(studio, qtbot, tmp_path):
    studio.controller.set_auto_update(False)
    draw_limbs(qtbot, studio, ["thigh_l"])
    asked = []
    studio.ask = lambda title, text, buttons, default: (asked.append(title), B.Cancel)[1]
    assert not studio.close()
    assert asked == ["Unsaved strokes"] and studio.isVisible()
    target = tmp_path / "on-close.sketch.json"
    studio.get_save_path = lambda *a: str(target)
    studio.ask = lambda *a: B.Save
    assert studio.close()
    assert len(read_sketch(target).strokes) == 1


def test_opening_another_mesh_asks_about_unsaved_strokes(studio, qtbot, tmp_path):
    from tests import shapes
    from skeletor_core.io import save_mesh

    studio.controller.set_auto_update(False)
    draw_limbs(qtbot, studio, ["thigh_l"])
    path = tmp_path / "tube.obj"
    save_mesh(path, shapes.cylinder())
    studio.ask = lambda *a: B.Cancel
    assert not studio.open_mesh(str(path))
    assert studio.controller.mesh_path == str(MANNEQUIN)
    studio.ask = lambda *a: B.Discard
    assert studio.open_mesh(str(path))
    assert studio.controller.session.n_strokes == 0
    assert "tube.obj" in studio.windowTitle()


def test_parameter_panel_changes_and_resets(studio, qtbot):
    c = studio.controller
    c.set_auto_update(False)
    draw_limbs(qtbot, studio, ["upper_arm_l"])
    editor = studio.params_panel.editors[("clustering", "max_angle_deg")]
    assert editor.value() == pytest.approx(45.0)
    assert "4.4" in editor.toolTip()
    editor.setValue(30.0)
    qtbot.waitUntil(lambda: c.params.clustering.max_angle_deg == 30.0, timeout=3000)
    assert c.session.params.clustering.max_angle_deg == 30.0
    assert c.session.n_strokes == 1 and c.session.hit == (True,)
    studio.params_panel.reset_button.click()
    settle(qtbot)
    assert c.params.clustering.max_angle_deg == 45.0
    assert editor.value() == pytest.approx(45.0)
