"""Writers leave a whole file or none: skeletor_core.io.atomic."""

from __future__ import annotations

import os

import pytest

from skeletor_core.io.atomic import atomic_write


def test_a_complete_write_replaces_the_target(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with atomic_write(target) as fh:
        fh.write("new")
        assert target.read_text() == "old"  # not replaced before the write is whole
    assert target.read_text() == "new"
    assert sorted(os.listdir(tmp_path)) == ["out.txt"]


def test_an_interrupted_write_leaves_nothing(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError):
        with atomic_write(target, "wb") as fh:
            fh.write(b"half")
            raise RuntimeError("interrupted")
    assert os.listdir(tmp_path) == []
    target.write_bytes(b"kept")
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target, "wb") as fh:
            fh.write(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"kept" and os.listdir(tmp_path) == ["out.bin"]


def test_a_missing_folder_fails_before_anything_is_written(tmp_path):
    with pytest.raises(FileNotFoundError):
        with atomic_write(tmp_path / "nodir" / "out.txt") as fh:
            fh.write("x")
    assert os.listdir(tmp_path) == []
