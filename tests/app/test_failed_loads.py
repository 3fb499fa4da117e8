"""A file that fails to open leaves the window as it was: its title, its strokes, its mesh
(issue 14: the title used to take the failed sketch's name)."""

from __future__ import annotations

import json

import pytest
from PySide6.QtWidgets import QMessageBox

from tests.app.conftest import MANNEQUIN_SESSION

pytestmark = pytest.mark.gui


def _failing_sessions(tmp_path):
    good = json.loads(MANNEQUIN_SESSION.read_text())
    broken_mesh = tmp_path / "broken.obj"
    broken_mesh.write_text("v 0 0 0\nv 1 0\nf 1 2 3\n")
    cases = {
        "not-json.sketch.json": "{",
        "deep.sketch.json": "[" * 100000 + "]" * 100000,
        "format.sketch.json": json.dumps(dict(good, format="other/1")),
        "stroke.sketch.json": json.dumps(dict(good, strokes=[{"points": [[1, 2]]}])),
        "broken-mesh.sketch.json": json.dumps(dict(good, mesh="broken.obj")),
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        yield tmp_path / name


def test_a_failed_sketch_load_keeps_the_title(studio, tmp_path, monkeypatch):
    monkeypatch.setattr(QMessageBox, "exec", lambda self: QMessageBox.StandardButton.Ok)
    c = studio.controller
    c.wait_for_build()
    title, mesh, strokes = studio.windowTitle(), c.mesh_path, c.session.n_strokes
    for path in _failing_sessions(tmp_path):
        assert not studio.open_sketch(str(path)), path.name
        assert studio.windowTitle() == title, path.name
        assert c.mesh_path == mesh and c.session.n_strokes == strokes, path.name
        assert path.name in studio.status_text()


def test_a_session_whose_strokes_fail_leaves_the_window_as_it_was(studio, tmp_path,
                                                                  monkeypatch):
    """The file reads, its mesh loads, then projecting its strokes fails: the open fails
    whole (it used to switch first, so the title took the session's name)."""
    from skeletor_core import sketch

    monkeypatch.setattr(QMessageBox, "exec", lambda self: QMessageBox.StandardButton.Ok)
    c = studio.controller
    c.wait_for_build()
    title, strokes = studio.windowTitle(), c.session.n_strokes
    path = tmp_path / "other.sketch.json"
    good = json.loads(MANNEQUIN_SESSION.read_text())
    good["mesh"] = str(MANNEQUIN_SESSION.parent / good["mesh"])
    path.write_text(json.dumps(dict(good, strokes=good["strokes"][:3])))

    def broken(*args, **kwargs):
        raise RuntimeError("the projection failed")

    monkeypatch.setattr(sketch, "project_stroke", broken)
    assert not studio.open_sketch(str(path))
    assert studio.windowTitle() == title
    assert c.session.n_strokes == strokes
    assert "other.sketch.json" in studio.status_text()
