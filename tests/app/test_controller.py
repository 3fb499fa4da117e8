"""The session speaks for itself: its events reach the window, on the GUI thread."""

from __future__ import annotations

import pytest
from PySide6.QtCore import QCoreApplication, QThread

from skeletor_core.io import read_sketch
from tests.app.conftest import MANNEQUIN_SESSION, settle

pytestmark = pytest.mark.gui


def test_an_edit_of_the_session_itself_redraws_the_window(studio, qtbot):
    """No re-announcing by hand: a script editing the session updates the views."""
    c = studio.controller
    c.set_auto_update(False)
    strokes = read_sketch(MANNEQUIN_SESSION).strokes[:3]
    c.session.replace_strokes(strokes, "Script")
    settle(qtbot)
    assert studio.stroke_panel.list.count() == 3
    assert studio.isWindowModified()
    assert studio.act_undo.text() == "&Undo Script"
    assert studio.viewport.sketched.data.n_cells >= 3   # their bones are drawn
    c.session.undo()
    settle(qtbot)
    assert studio.stroke_panel.list.count() == 0 and not studio.isWindowModified()


def test_session_events_from_a_worker_thread_are_handled_on_the_gui_thread(studio, qtbot):
    c = studio.controller
    gui = QCoreApplication.instance().thread()
    seen = []
    c.deformation_changed.connect(lambda: seen.append(QThread.currentThread()))

    class Edit(QThread):
        def run(self):
            c.session.set_deformation("lbs")

    edit = Edit()
    edit.start()
    assert edit.wait(10000)
    assert seen == []                      # queued for the GUI thread, not run in the worker
    qtbot.waitUntil(lambda: bool(seen), timeout=3000)
    assert seen == [gui]
    assert not studio.act_laplacian.isChecked()
    # the window's toggle goes through the controller to the session and back
    studio.act_laplacian.trigger()
    assert c.session.deformation == "laplacian" and studio.act_laplacian.isChecked()


def test_every_session_event_has_its_qt_signal():
    from skeletor_core.session import EVENTS
    from skeletor_studio.controller import QT_SIGNAL_OF, Controller

    assert set(QT_SIGNAL_OF) == set(EVENTS)
    for signal in QT_SIGNAL_OF.values():
        assert hasattr(Controller, signal), signal
