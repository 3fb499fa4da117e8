"""Atomic outputs: every writer goes to a temporary name in the target's folder and
renames it; a write interrupted by an exception leaves no file (issue 14)."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from skeletor_core.errors import OutputError
from skeletor_core.io import atomic, export_glb, save_mesh, write_pose, write_sketch
from skeletor_core.io.atomic import atomic_write, check_writable, staged
from skeletor_core.io.report import write_report
from skeletor_core.types import Skeleton, SketchSession
from tests import shapes


@pytest.fixture(scope="module")
def rigged():
    """A tube with a two-joint skeleton and hard weights (enough for every writer)."""
    from skeletor_core.types import SkinWeights

    mesh = shapes.cylinder(length=2.0, radius=0.2)
    sk = Skeleton(positions=[[0, -1, 0], [0, 1, 0]], parents=[-1, 0], kinds=["end", "end"],
                  names=["root", "tip"], parts=[0, 0])
    n = mesh.n_vertices
    weights = SkinWeights(joints=np.zeros((n, 4), np.int64),
                          weights=np.tile([1.0, 0, 0, 0], (n, 1)),
                          nearest=np.zeros(n, np.int64))
    return mesh, sk, weights


def writers(rigged):
    mesh, sk, weights = rigged
    cam = shapes.camera_looking_at((0, 0, 0))
    session = SketchSession((shapes.stroke_along(cam, [(0, -1, 0), (0, 1, 0)]),))
    return {
        "report.json": lambda p: write_report(p, {"format": "skeletor-report/1", "x": [1] * 999}),
        "pose.json": lambda p: write_pose(p, [(1, np.ones(3))] * 99),
        "s.sketch.json": lambda p: write_sketch(p, session),
        "posed.obj": lambda p: save_mesh(p, mesh),
        "posed.ply": lambda p: save_mesh(p, mesh),
        "posed.stl": lambda p: save_mesh(p, mesh),
        "posed.off": lambda p: save_mesh(p, mesh),
        "rig.glb": lambda p: export_glb(p, mesh, sk, weights),
    }


class _Full:
    """A file whose writes fail with 'No space left on device' after ``room`` bytes."""

    def __init__(self, fh, room):
        self._fh, self._room = fh, room

    def write(self, data):
        if len(data) > self._room:
            self._fh.write(data[:self._room])
            self._fh.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(data)
        return self._fh.write(data)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


@pytest.mark.parametrize("name", ["report.json", "pose.json", "s.sketch.json", "posed.obj",
                                  "posed.ply", "posed.stl", "posed.off", "rig.glb"])
def test_a_write_that_fails_halfway_leaves_no_file(tmp_path, monkeypatch, rigged, name):
    write = writers(rigged)[name]
    real_open = open
    monkeypatch.setattr(atomic, "open", lambda *a, **k: _Full(real_open(*a, **k), 100),
                        raising=False)
    with pytest.raises(OutputError, match=f"{name}: cannot write the file .*No space left"):
        write(tmp_path / name)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["report.json", "pose.json", "s.sketch.json", "posed.obj",
                                  "posed.ply", "posed.stl", "posed.off", "rig.glb"])
def test_each_writer_renames_a_temporary_file_of_the_same_folder(tmp_path, monkeypatch,
                                                                 rigged, name):
    write = writers(rigged)[name]
    target = tmp_path / name
    target.write_text("the old file")
    renames = []
    real = os.replace

    def replace(src, dst):
        renames.append((src, dst))
        assert target.read_text() == "the old file"  # untouched until the rename
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    write(target)
    assert len(renames) == 1
    src, dst = renames[0]
    assert os.path.dirname(os.path.abspath(src)) == str(tmp_path) and dst == str(target)
    assert os.path.basename(src).startswith(".") and src.endswith(os.path.splitext(name)[1])
    assert target.read_bytes() != b"the old file"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_an_exception_inside_the_block_leaves_the_old_file(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old")
    with pytest.raises(ZeroDivisionError), atomic_write(target) as fh:
        fh.write("half a rep")
        1 / 0  # noqa: B018
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_staged_writes_all_or_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), staged():
        with atomic_write(tmp_path / "a.json") as fh:
            fh.write("a")
        with atomic_write(tmp_path / "b.json") as fh:
            fh.write("b")
        assert list(tmp_path.iterdir()) != []  # only the temporary files
        assert not (tmp_path / "a.json").exists()
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    with staged():
        with atomic_write(tmp_path / "a.json") as fh:
            fh.write("a")
        with atomic_write(tmp_path / "b.json") as fh:
            fh.write("b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]


def test_errors_name_the_target_not_the_temporary_file(tmp_path):
    with pytest.raises(OutputError) as err, atomic_write(tmp_path / "nodir" / "r.json"):
        pass
    assert "nodir/r.json" in str(err.value) and ".tmp" not in str(err.value)


def test_check_writable(tmp_path):
    check_writable(tmp_path / "new.json")
    with pytest.raises(OutputError, match="is a folder"):
        check_writable(tmp_path)
    with pytest.raises(OutputError, match="does not exist"):
        check_writable(tmp_path / "no" / "x.json")
    with pytest.raises(OutputError, match="not a regular file"):
        check_writable(os.devnull)
    assert list(tmp_path.iterdir()) == []


def test_a_link_is_followed_not_replaced(tmp_path):
    (tmp_path / "real.json").write_text("old")
    os.symlink(tmp_path / "real.json", tmp_path / "link.json")
    with atomic_write(tmp_path / "link.json") as fh:
        fh.write("new")
    assert os.path.islink(tmp_path / "link.json")
    assert (tmp_path / "real.json").read_text() == "new"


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
    with pytest.raises(RuntimeError), atomic_write(target, "wb") as fh:
        fh.write(b"half")
        raise RuntimeError("interrupted")
    assert os.listdir(tmp_path) == []
    target.write_bytes(b"kept")
    with pytest.raises(KeyboardInterrupt), atomic_write(target, "wb") as fh:
        fh.write(b"half")
        raise KeyboardInterrupt
    assert target.read_bytes() == b"kept" and os.listdir(tmp_path) == ["out.bin"]


def test_a_missing_folder_fails_before_anything_is_written(tmp_path):
    # an input error of the user's (exit 2), naming the target
    with (pytest.raises(OutputError, match="nodir/out.txt: cannot write"),
          atomic_write(tmp_path / "nodir" / "out.txt") as fh):
        fh.write("x")
    assert os.listdir(tmp_path) == []
