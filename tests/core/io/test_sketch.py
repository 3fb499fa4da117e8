"""Sketch sessions follow spec/sketch-format.md exactly; bad files name field and stroke."""

import json

import numpy as np
import pytest

from skeletor_core.errors import SketchFormatError
from skeletor_core.io import read_sketch, write_sketch
from skeletor_core.types import Camera, SketchSession, Stroke
from tests.conftest import RESOURCES, RIGNET_IDS, SKETCH_STYLES, shared_data

CAMERA = {"position": [0.0, 0.5, 4.0], "focal_point": [0.0, 0.5, 0.0], "view_up": [0.0, 1.0, 0.0],
          "parallel_projection": True, "parallel_scale": 0.6, "view_angle": 30.0,
          "window_size": [800, 600]}


def session_file(tmp_path, strokes, **top):
    data = {"format": "skeletor-sketch/1", "strokes": strokes, **top}
    p = tmp_path / "s.sketch.json"
    p.write_text(json.dumps(data))
    return p


def test_spec_example_reads(tmp_path):
    p = session_file(tmp_path, [{"camera": CAMERA, "points": [[412.0, 130.5], [412.8, 134.0]]}],
                     mesh="model.obj")
    s = read_sketch(p)
    assert s.mesh == "model.obj"
    assert len(s.strokes) == 1
    np.testing.assert_allclose(s.strokes[0].points, [[412.0, 130.5], [412.8, 134.0]])
    assert s.strokes[0].camera.parallel_scale == 0.6


def test_round_trip(tmp_path):
    cam = Camera(**CAMERA)
    persp = Camera(position=[1, 2, 3], focal_point=[0, 0, 0], view_up=[0, 0, 1],
                   parallel_projection=False, view_angle=40.0, window_size=(640, 480))
    s = SketchSession(strokes=(Stroke(cam, [[1.5, 2.5]]), Stroke(persp, [[3, 4], [5, 6]])),
                      mesh="../m.obj")
    p = tmp_path / "out.sketch.json"
    write_sketch(p, s)
    back = read_sketch(p)
    assert back.mesh == s.mesh and len(back.strokes) == 2
    for a, b in zip(s.strokes, back.strokes):
        np.testing.assert_array_equal(a.points, b.points)
        assert a.camera.to_dict() == b.camera.to_dict()


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(format="skeletor-sketch/2"), "field 'format'"),
        (lambda d: d.update(strokes={}), "field 'strokes'"),
        (lambda d: d["strokes"][1].update(points=[]), "stroke 1: field 'points'"),
        (lambda d: d["strokes"][1].update(points=[[1, 2], [3]]), "stroke 1: points[1]"),
        (lambda d: d["strokes"][1].update(points=[[1, "a"]]), "stroke 1: points[0]"),
        (lambda d: d["strokes"][1]["camera"].pop("position"), "stroke 1: field 'camera.position'"),
        (lambda d: d["strokes"][1]["camera"].update(parallel_scale=-1),
         "stroke 1: field 'camera.parallel_scale'"),
        (lambda d: d["strokes"][1]["camera"].update(parallel_projection=False, view_angle=None),
         "stroke 1: field 'camera.view_angle'"),
        (lambda d: d["strokes"][1]["camera"].update(window_size=[0, 600]),
         "stroke 1: field 'camera.window_size'"),
        (lambda d: d["strokes"][1]["camera"].update(focal_point=[0.0, 0.5, 4.0]),
         "stroke 1: camera.position and camera.focal_point must differ"),
        (lambda d: d["strokes"][1].pop("camera"), "stroke 1: field 'camera'"),
        (lambda d: d.update(mesh=3), "field 'mesh'"),
    ],
)
def test_malformed_files_name_field_and_stroke(tmp_path, mutate, message):
    data = {"format": "skeletor-sketch/1",
            "strokes": [{"camera": dict(CAMERA), "points": [[1, 2]]},
                        {"camera": dict(CAMERA), "points": [[1, 2], [3, 4]]}]}
    mutate(data)
    p = tmp_path / "bad.sketch.json"
    p.write_text(json.dumps(data))
    with pytest.raises(SketchFormatError) as err:
        read_sketch(p)
    assert str(err.value).startswith("bad.sketch.json: ")
    assert message in str(err.value)


def test_not_json(tmp_path):
    p = tmp_path / "broken.sketch.json"
    p.write_text("{ not json")
    with pytest.raises(SketchFormatError, match="broken.sketch.json: not valid JSON"):
        read_sketch(p)


def test_one_point_stroke_is_valid(tmp_path):
    p = session_file(tmp_path, [{"camera": CAMERA, "points": [[10, 10]]}])
    assert len(read_sketch(p).strokes[0].points) == 1


def test_bundled_session_reads():
    s = read_sketch(RESOURCES / "mannequin.sketch.json")
    assert len(s.strokes) >= 10 and s.mesh == "mannequin.obj"


def test_shared_sessions_read():
    folder = shared_data("rignet", "sketches")
    for mid in RIGNET_IDS:
        for style in SKETCH_STYLES:
            s = read_sketch(folder / f"{mid}.{style}.sketch.json")
            assert s.strokes


def test_mirror_field(tmp_path):
    """``"mirror": true`` reads and writes back; absent or false is drawn as is."""
    cam = Camera(**CAMERA)
    s = SketchSession(strokes=(Stroke(cam, [[1.0, 2.0]]),), mirror=True)
    p = tmp_path / "half.sketch.json"
    write_sketch(p, s)
    assert json.loads(p.read_text())["mirror"] is True
    assert read_sketch(p).mirror is True
    write_sketch(p, SketchSession(strokes=s.strokes))
    assert "mirror" not in json.loads(p.read_text())
    assert read_sketch(p).mirror is False
    assert read_sketch(session_file(tmp_path, [], mirror=False)).mirror is False
    for bad in ("yes", 1, None):
        with pytest.raises(SketchFormatError, match="field 'mirror' must be true or false"):
            read_sketch(session_file(tmp_path, [], mirror=bad))


def test_shared_half_sessions_say_mirror():
    folder = shared_data("rignet", "sketches")
    for mid in RIGNET_IDS:
        assert read_sketch(folder / f"{mid}.half.sketch.json").mirror is True
    # the hand is not symmetric: its half session is the careful one, drawn as is
    assert read_sketch(shared_data("rigged", "sketches", "hand.half.sketch.json")).mirror is False
