"""skeletor-rig on inputs that used to break it: exit 2 with one line, no traceback,
no file left behind (issue 14, part 2).  Each case is a generated input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from skeletor_core import cli
from skeletor_core.errors import OutputError
from skeletor_core.io import save_mesh, write_pose, write_sketch
from skeletor_core.types import SketchSession, Stroke
from tests import shapes
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def tube():
    return shapes.cylinder(length=2.0, radius=0.2)


@pytest.fixture
def case(tmp_path, tube):
    """A folder with a tube, a one-stroke session along it and a pose; returns paths."""
    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2)
    save_mesh(tmp_path / "tube.obj", tube)
    write_sketch(tmp_path / "s.sketch.json",
                 SketchSession((shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)]),)))
    write_pose(tmp_path / "p.pose.json", [(3, np.array([1.0, 1.0, 0.0]))])
    return tmp_path


def files(folder) -> set:
    return {p.name for p in folder.iterdir()}


def _no_render(path, result):
    raise AssertionError("nothing is rendered in these tests")


def run(capsys, *argv) -> tuple[int, str]:
    code = cli.main([str(a) for a in argv], render_preview=_no_render)
    return code, capsys.readouterr().err


def assert_one_line(err: str, *words) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("skeletor-rig: ") and "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]


# --------------------------------------------------------------------------- tracebacks


@pytest.mark.parametrize("which", ["sketch", "pose"])
def test_deeply_nested_json_is_one_line(case, capsys, which):
    (case / "deep.json").write_text("[" * 100000 + "]" * 100000)
    before = files(case)
    if which == "sketch":
        argv = [case / "tube.obj", "--sketch", case / "deep.json"]
    else:
        argv = [case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                case / "deep.json", "--posed", case / "posed.obj"]
    code, err = run(capsys, *argv)
    assert code == 2
    assert_one_line(err, "deep.json", "nested too deeply")
    assert files(case) == before


def test_ctrl_c_prints_one_line_and_leaves_no_file(case, capsys, monkeypatch):
    from skeletor_core.io import gltf_export

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    # interrupted while the outputs are written: the posed mesh is already on disk
    monkeypatch.setattr(gltf_export, "export_rig", interrupted)
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                    case / "p.pose.json", "--posed", case / "posed.obj", "--out",
                    case / "rig.glb", "--report", case / "r.json")
    assert code == 130
    assert_one_line(err, "interrupted")
    assert files(case) == before


def signalled(case, script, argv, says, signum, meanwhile=lambda: None):
    """Run ``script`` (a ``python -c`` program) on ``argv`` in ``case``; once it prints
    ``says``, call ``meanwhile()`` and send it ``signum``; its status and stderr."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    proc = subprocess.Popen([sys.executable, "-c", script, *map(str, argv)], cwd=case, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == says
        meanwhile()
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, err


def test_ctrl_c_of_a_real_process(case):
    """A real SIGINT while the rig is built: one line, status 130, no file."""
    import signal

    # the process says when it is inside the rig, and the rig then waits for the signal
    script = (
        "import sys, time\n"
        "from skeletor_core import cli, pipeline\n"
        "def slow(*args, **kwargs):\n"
        "    print('rigging', flush=True)\n"
        "    time.sleep(60)\n"
        "pipeline.rig = slow\n"
        "sys.exit(cli.main(sys.argv[1:]))\n")
    before = files(case)
    code, err = signalled(case, script, [case / "tube.obj", "--sketch", case / "s.sketch.json",
                                         "--report", case / "r.json"], "rigging", signal.SIGINT)
    assert code == 130, err
    assert_one_line(err, "interrupted")
    assert files(case) == before


def test_kill_while_an_output_is_written_leaves_no_file(case):
    """SIGTERM (kill, timeout, a scheduler) while the posed mesh is half written: it used to
    end the process on the spot, leaving the hidden temporary file; now one line, status
    143, and no file at all."""
    import signal

    # the process says when the posed mesh's temporary file is half written, then waits
    script = (
        "import sys, time\n"
        "from skeletor_core import cli\n"
        "from skeletor_core.io import mesh\n"
        "real = mesh.np.savetxt\n"
        "def slow(fh, *args, **kwargs):\n"
        "    real(fh, *args, **kwargs)\n"
        "    fh.flush()\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(60)\n"
        "mesh.np.savetxt = slow\n"
        "sys.exit(cli.main(sys.argv[1:]))\n")
    before = files(case)

    def half_written():
        assert any(".tmp" in name for name in files(case) - before)

    code, err = signalled(case, script, [case / "tube.obj", "--sketch", case / "s.sketch.json",
                                         "--pose", case / "p.pose.json", "--posed",
                                         case / "posed.obj", "--report", case / "r.json"],
                          "writing", signal.SIGTERM, half_written)
    assert code == 143, err
    assert_one_line(err, "terminated")
    assert files(case) == before


def test_ctrl_c_while_the_command_starts(case):
    """A real SIGINT while the installed command still imports numpy (its first second):
    one line and status 130, not a KeyboardInterrupt traceback out of the imports."""
    script = (
        "import os, signal, sys\n"
        "class CtrlC:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'numpy':\n"
        "            sys.meta_path.remove(self)\n"
        "            os.kill(os.getpid(), signal.SIGINT)\n"
        "        return None\n"
        "sys.meta_path.insert(0, CtrlC())\n"
        "from skeletor_studio.rig_cli import main\n"   # what the installed script runs
        "sys.exit(main(sys.argv[1:]))\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    before = files(case)
    out = subprocess.run([sys.executable, "-c", script, str(case / "tube.obj"), "--sketch",
                          str(case / "s.sketch.json"), "--report", str(case / "r.json")],
                         cwd=case, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 130, out.stderr
    assert_one_line(out.stderr, "interrupted")
    assert files(case) == before


def test_internal_error_is_one_line_unless_debug(case, capsys, monkeypatch):
    from skeletor_core import pipeline

    def broken(*args, **kwargs):
        raise IndexError("index 7 is out of bounds for axis 0 with size 3")

    monkeypatch.setattr(pipeline, "rig", broken)
    argv = [case / "tube.obj", "--sketch", case / "s.sketch.json"]
    code, err = run(capsys, *argv)
    assert code == 1
    assert_one_line(err, "internal error", "IndexError", "--debug")
    with pytest.raises(IndexError):
        cli.main([str(a) for a in argv] + ["--debug"])
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    with pytest.raises(IndexError):
        cli.main([str(a) for a in argv])


def test_library_warnings_do_not_reach_stderr(case, capsys, monkeypatch):
    from skeletor_core import pipeline

    real = pipeline.rig

    def noisy(*args, **kwargs):
        np.float64(1e308) * 10.0
        warnings.warn("something numerical", RuntimeWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "rig", noisy)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json")
    assert code == 0 and err == ""


# --------------------------------------------------------------------------- output left behind


def test_failing_out_leaves_no_posed_file_and_names_no_internal_file(case, capsys):
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                    case / "p.pose.json", "--posed", case / "posed.obj", "--out",
                    case / "nodir" / "OUT.glb")
    assert code == 2
    assert_one_line(err, "--out", "OUT.glb", "does not exist")
    assert ".partial" not in err and ".tmp" not in err
    assert files(case) == before


def test_failing_report_leaves_neither_glb_nor_posed_mesh(case, capsys, monkeypatch):
    from skeletor_core.io import report

    def full_disk(path, rep):
        raise OutputError(f"{path}: cannot write the file (No space left on device)")

    monkeypatch.setattr(report, "write_report", full_disk)
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                    case / "p.pose.json", "--posed", case / "posed.obj", "--out",
                    case / "rig.glb", "--report", case / "r.json")
    assert code == 2
    assert_one_line(err, "r.json", "No space left")
    assert files(case) == before


@pytest.mark.parametrize("name", ["posed.xyz", "posed"])
def test_posed_without_a_mesh_extension_is_refused_up_front(case, capsys, name):
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                    case / "p.pose.json", "--posed", case / name)
    assert code == 2
    assert_one_line(err, "--posed", name, ".obj")
    assert "exporter" not in err
    assert files(case) == before


@pytest.mark.parametrize("option, name, words", [
    ("--out", "rig.obj", [".glb"]),
    ("--report", ".", ["folder"]),
    ("--report", "s.sketch.json", ["same file as --sketch"]),
    ("--preview", "nodir/p.png", ["does not exist"]),
    # found by fuzzing: a file where the folder should be was "the folder ... does not exist"
    ("--report", "tube.obj/r.json", ["tube.obj is a file, not a folder"]),
])
def test_output_paths_are_checked_before_the_mesh_is_loaded(case, capsys, monkeypatch,
                                                           option, name, words):
    from skeletor_core import io

    def never(*args, **kwargs):
        raise AssertionError("the mesh was loaded before the output paths were checked")

    monkeypatch.setattr(io, "load_mesh_detailed", never)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", option,
                    case / name)
    assert code == 2
    assert_one_line(err, option, *words)


def test_a_device_is_never_replaced(case, capsys):
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--report",
                    os.devnull)
    assert code == 2
    assert_one_line(err, "not a regular file")
    assert os.path.exists(os.devnull) and not os.path.isfile(os.devnull)


def test_every_output_of_a_good_run_is_complete(case, capsys):
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--pose",
                    case / "p.pose.json", "--posed", case / "posed.ply", "--out",
                    case / "rig.glb", "--report", case / "r.json")
    assert code == 0, err
    assert json.loads((case / "r.json").read_text())["format"] == "skeletor-report/1"
    assert (case / "rig.glb").read_bytes()[:4] == b"glTF"
    # no temporary file is left beside them
    assert files(case) == {"tube.obj", "s.sketch.json", "p.pose.json", "posed.ply",
                           "rig.glb", "r.json"}
    mode = os.stat(case / "r.json").st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask


# --------------------------------------------------------------------------- messages


def test_empty_and_single_point_sessions_say_what_is_wrong(case, capsys):
    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2)
    write_sketch(case / "empty.sketch.json", SketchSession(()))
    write_sketch(case / "taps.sketch.json",
                 SketchSession((Stroke(cam, [[400, 300]]), Stroke(cam, [[410, 200]]))))
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "empty.sketch.json")
    assert code == 2
    assert_one_line(err, "no strokes")
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "taps.sketch.json")
    assert code == 2
    assert_one_line(err, "single point")
    assert "hit" not in err


def test_a_folder_or_a_pipe_as_the_mesh(case, capsys):
    (case / "model.obj").mkdir()
    code, err = run(capsys, case / "model.obj", "--sketch", case / "s.sketch.json")
    assert code == 2
    assert_one_line(err, "model.obj", "folder")
    r, w = os.pipe()  # what a process substitution <(cat tube.obj) hands over
    try:
        code, err = run(capsys, f"/dev/fd/{r}", "--sketch", case / "s.sketch.json")
    finally:
        os.close(r)
        os.close(w)
    assert code == 2
    assert_one_line(err, "not a regular file", "pipe")
    assert "no such file" not in err


def test_a_fifo_as_the_sketch_does_not_block(case):
    os.mkfifo(case / "s.fifo.json")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    out = subprocess.run([sys.executable, "-m", "skeletor_core.cli", str(case / "tube.obj"),
                          "--sketch", str(case / "s.fifo.json")], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2
    assert_one_line(out.stderr, "s.fifo.json", "not a regular file")


# --------------------------------------------------------------------------- a valid mesh


def test_one_stroke_over_a_whole_component_rigs_what_it_drew(tmp_path, capsys):
    """A stroke along one leg of a T (one component, no part boundary) used to leave the
    part without a bone: 'skeleton must have at least one joint to skin to'.  With a
    second, unstroked component beside it, every vertex is still skinned."""
    from skeletor_core.types import Mesh

    t = shapes.t_shape(arm=1.0, radius=0.15)
    other = shapes.cylinder(length=1.0, radius=0.1, centre=(2.0, 0.0, 0.0))
    mesh = Mesh(np.concatenate([t.vertices, other.vertices]),
                np.concatenate([t.faces, other.faces + t.n_vertices]))
    cam = shapes.camera_looking_at((0.5, -0.3, 0), parallel_scale=1.6)
    save_mesh(tmp_path / "two.obj", mesh)
    write_sketch(tmp_path / "s.json", SketchSession(
        (shapes.stroke_along(cam, [(0, -0.3, 0), (0, -0.9, 0)]),)))
    code, err = run(capsys, tmp_path / "two.obj", "--sketch", tmp_path / "s.json", "--report",
                    tmp_path / "r.json")
    assert code == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    ends = np.array([j["position"] for j in report["joints"] if j["kind"] == "end"])
    for end in ([0, -0.3, 0], [0, -0.9, 0]):  # the bone runs where the stroke was drawn
        assert np.linalg.norm(ends - end, axis=1).min() < 0.1


def test_a_rig_without_joints_says_what_to_do(case, capsys, monkeypatch):
    from skeletor_core import skeleton
    from skeletor_core.types import Skeleton

    def nothing(mesh, *args, **kwargs):
        return Skeleton(positions=np.zeros((0, 3)), parents=np.zeros(0, np.int64), kinds=(),
                        parts=np.zeros(0, np.int64))

    monkeypatch.setattr(skeleton, "extract_skeleton", nothing)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json")
    assert code == 2
    assert_one_line(err, "no bone could be built", "draw a stroke along each limb")


def test_a_bad_command_line_is_one_line(case, capsys):
    for argv in ([case / "tube.obj"], [case / "tube.obj", "--sketch", "s", "--until", "x"],
                 [case / "tube.obj", "--sketch", "s", "--no-such-option"]):
        with pytest.raises(SystemExit) as exit_:
            cli.main([str(a) for a in argv])
        assert exit_.value.code == 2
        assert_one_line(capsys.readouterr().err, "--help")


def test_huge_coordinates_are_one_line_that_says_so(tmp_path, capsys):
    """A coordinate of 1e308: numpy's overflow warnings made stderr several lines long, and
    the message blamed degenerate faces."""
    (tmp_path / "huge.obj").write_text("v 0 0 0\nv 1e308 0 0\nv 0 1e308 0\nv 0 0 1e308\n"
                                       "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    cam = shapes.camera_looking_at((0, 0, 0))
    write_sketch(tmp_path / "s.json", SketchSession(
        (shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)]),)))
    code, err = run(capsys, tmp_path / "huge.obj", "--sketch", tmp_path / "s.json")
    assert code == 2
    assert_one_line(err, "huge.obj", "coordinates reach 1e+308", "scale the model down")


def test_a_gltf_buffer_never_replaces_an_input_or_another_output(case, capsys):
    """Found by fuzzing: ``--out R.gltf`` writes R.bin beside it, which no check saw:
    ``--report R.bin`` overwrote the buffer (a broken glTF, exit 0), and a session saved
    as R.bin was replaced by the buffer (the user's input gone)."""
    (case / "out").mkdir()
    session = (case / "s.sketch.json").read_bytes()
    (case / "r.bin").write_bytes(session)
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "r.bin", "--out",
                    case / "r.gltf")
    assert code == 2
    assert_one_line(err, "--out's buffer", "r.bin", "the same file as --sketch")
    assert (case / "r.bin").read_bytes() == session and files(case) == before
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", "--out",
                    case / "out" / "r.gltf", "--report", case / "out" / "r.bin")
    assert code == 2
    assert_one_line(err, "--out's buffer", "the same file as --report")
    assert files(case / "out") == set()


@pytest.mark.parametrize("option", ["--up", "--front"])
def test_an_empty_axis_is_refused_not_ignored(case, capsys, option):
    """Found by fuzzing: ``--up ""`` rigged with the session's axis, silently."""
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json", option, "",
                    "--report", case / "r.json")
    assert code == 2
    assert_one_line(err, option, "the axis is empty")
    assert not (case / "r.json").exists()


@pytest.mark.parametrize("option", ["--report", "--out", "--posed", "--pose", "--sketch"])
def test_an_empty_file_name_is_refused_not_ignored(case, capsys, option):
    """Found by fuzzing: ``--report ""`` (an unset shell variable) ran the whole rig and
    wrote nothing, exit 0; ``--pose ""`` dropped the pose without a word."""
    argv = {"--sketch": case / "s.sketch.json", "--report": case / "r.json"}
    argv[option] = ""
    if option == "--posed":
        argv["--pose"] = case / "p.pose.json"
    before = files(case)
    code, err = run(capsys, case / "tube.obj", *[x for kv in argv.items() for x in kv])
    assert code == 2
    assert_one_line(err, option, "the file name is empty")
    assert files(case) == before


def test_a_reader_that_stops_early_gets_no_traceback():
    """Found by fuzzing: ``skeletor-rig --set list | head`` ended in a BrokenPipeError
    traceback once head had its lines.  Here the reader is gone before the command
    writes (deterministic: every write fails as the one after head's exit does)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    read, write = os.pipe()
    os.close(read)
    try:
        out = subprocess.run([sys.executable, "-m", "skeletor_core.cli", "--set", "list"],
                             env=env, stdout=write, stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(write)
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr, out.stderr
    assert out.returncode == 141 and out.stderr == ""


def test_a_joint_name_clash_names_the_session_and_its_field(case, capsys):
    """Found by fuzzing: ``joint_names`` giving two joints one name said only "joint
    names: joint names must be unique; 'x' repeats", naming neither the session file nor
    its field.  A rename to a name the strokes give another joint (a session the app saved
    after an undo brought that joint back) replays: the user's name wins, and the automatic
    one takes ``.auto`` (no chain position), so the app's saved session always rigs."""
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "s.sketch.json",
                    "--until", "skeleton", "--report", case / "r.json")
    assert code == 0, err
    names = [j["name"] for j in json.loads((case / "r.json").read_text())["joints"]]
    first, last = names[0], names[-1]
    session = json.loads((case / "s.sketch.json").read_text())
    (case / "clash.sketch.json").write_text(
        json.dumps(session | {"joint_names": {first: "x", last: "x"}}))
    before = files(case)
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "clash.sketch.json",
                    "--until", "skeleton", "--report", case / "r2.json")
    assert code == 2
    assert_one_line(err, "clash.sketch.json: field 'joint_names'", "unique", repr(first),
                    repr(last), "'x'")
    assert files(case) == before
    (case / "mine.sketch.json").write_text(json.dumps(session | {"joint_names": {first: last}}))
    code, err = run(capsys, case / "tube.obj", "--sketch", case / "mine.sketch.json",
                    "--until", "skeleton", "--report", case / "r2.json")
    assert code == 0, err
    renamed = [j["name"] for j in json.loads((case / "r2.json").read_text())["joints"]]
    side = last[-2:] if last.endswith((".L", ".R")) else ""
    assert renamed[0] == last and renamed[-1] == f"{last[:len(last) - len(side)]}.auto{side}"
    assert renamed[1:-1] == names[1:-1]
