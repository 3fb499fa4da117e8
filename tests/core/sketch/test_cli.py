"""The headless rigger up to the sketch stage: report, exit codes, one-line errors."""

import json
import subprocess
import sys

import numpy as np

from skeletor_core.cli import main
from skeletor_core.io import read_sketch, write_sketch
from skeletor_core.types import SketchSession, Stroke
from tests.conftest import RESOURCES, ROOT

MESH = RESOURCES / "mannequin.obj"
SKETCH = RESOURCES / "mannequin.sketch.json"


def test_rigger_writes_the_sketch_report(tmp_path):
    report = tmp_path / "r.json"
    out = subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli", str(MESH), "--sketch",
                          str(SKETCH), "--report", str(report), "--until", "sketch"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    r = json.loads(report.read_text())
    assert r["format"] == "skeletor-report/1"
    assert r["mesh"]["faces"] > 10000 and r["mesh"]["vertices"] > 5000
    assert r["strokes"] == {"count": 10, "hit": 10}
    assert len(r["reference_bones"]) == 10
    for b in r["reference_bones"]:
        pts = np.asarray(b["points"])
        assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) >= 2
        assert b["strokes"] and all(isinstance(s, int) for s in b["strokes"])
    assert "sketch" in r["timings_s"]


def test_strokes_that_miss_give_an_empty_sketch_report(tmp_path, capsys):
    session = read_sketch(SKETCH)
    cam = session.strokes[0].camera
    write_sketch(tmp_path / "miss.sketch.json",
                 SketchSession((Stroke(cam, [[2.0, 2.0], [30.0, 4.0]]), Stroke(cam, [[5.0, 5.0]]))))
    report = tmp_path / "r.json"
    assert main([str(MESH), "--sketch", str(tmp_path / "miss.sketch.json"), "--report",
                 str(report), "--until", "sketch"]) == 0
    r = json.loads(report.read_text())
    assert r["strokes"] == {"count": 2, "hit": 0} and r["reference_bones"] == []
    # the whole rig cannot be built from it: an input error, one line
    assert main([str(MESH), "--sketch", str(tmp_path / "miss.sketch.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("skeletor-rig:") and "no stroke hit the mesh" in err
    assert len(err.splitlines()) == 1


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    (tmp_path / "bad.sketch.json").write_text('{"format": "skeletor-sketch/1", "strokes": '
                                              '[{"points": [[1, 2]]}]}')
    cases = [
        [str(tmp_path / "none.obj"), "--sketch", str(SKETCH), "--until", "sketch"],
        [str(MESH), "--sketch", str(tmp_path / "none.sketch.json"), "--until", "sketch"],
        [str(MESH), "--sketch", str(tmp_path / "bad.sketch.json"), "--until", "sketch"],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("skeletor-rig:") and len(err.splitlines()) == 1, err


def test_set_changes_a_thesis_parameter(tmp_path, capsys):
    """``--set topology.split_angle_deg=175`` splits the strokes at every slight bend
    (4.3), so the mannequin's ten strokes give more reference bones."""
    counts = {}
    for value in ("100", "175"):
        report = tmp_path / f"r{value}.json"
        assert main([str(MESH), "--sketch", str(SKETCH), "--report", str(report), "--until",
                     "sketch", "--set", f"topology.split_angle_deg={value}"]) == 0
        counts[value] = len(json.loads(report.read_text())["reference_bones"])
    assert counts["100"] == 10 and counts["175"] > 15
    assert main(["--set", "list"]) == 0
    listed = capsys.readouterr().out
    assert "topology.split_angle_deg = 100.0  (0, 180]  §4.3" in listed
    assert "deform.rotation_iterations = 0" in listed


def test_set_rejects_what_it_cannot_apply_by_name(capsys):
    cases = {
        "topology.split_angle=120": "unknown parameter topology.split_angle",
        "topology.split_angle_deg": "GROUP.NAME=VALUE",
        "nogroup.x=1": "unknown parameter nogroup.x",
        "split_angle_deg=120": "GROUP.NAME=VALUE",
        "topology.split_angle_deg=wide": "split_angle_deg must be a number in (0, 180]",
        "deform.preserve_volume=maybe": "true or false",
        "segmentation.metric=9.9.9": "segmentation.metric must be one of",
    }
    for setting, message in cases.items():
        assert main([str(MESH), "--sketch", str(SKETCH), "--until", "sketch",
                     "--set", setting]) == 2, setting
        err = capsys.readouterr().err.strip()
        assert err.startswith("skeletor-rig: --set") and message in err, err
        assert len(err.splitlines()) == 1
