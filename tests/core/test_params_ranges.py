"""Every parameter has a valid range, checked once, with a message naming it (issue 14)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from skeletor_core import cli
from skeletor_core.io import save_mesh, write_sketch
from skeletor_core.params import (SURFACE, Params, SurfaceParams, check_params, check_value,
                                  describe, interval, with_value)
from skeletor_core.pipeline import rig
from skeletor_core.types import SketchSession
from tests import shapes

#: The values the fuzzing run found accepted silently (exit 0) or crashing, and more.
REFUSED = [
    "skeleton.max_bands=0", "skeleton.max_bands=-1", "skeleton.max_bands=2.5",
    "segmentation.weights_546=nan,0,0,0", "segmentation.weights_546=0,0,0,0",
    "segmentation.weights_546=-1,1,1,1", "segmentation.weights_542=1,1,1",
    "skeleton.band_width=0", "skeleton.band_width=-1", "skeleton.band_width=nan",
    "skinning.blend_radii=-1", "skinning.blend_radii=nan",
    "skeleton.junction_merge_radii=-1", "skeleton.min_bone_radii=inf",
    "segmentation.bone_tolerance=-1", "deform.blend_tolerance=-1", "deform.roi_extent=nan",
    "skeleton.dp_split_angle_deg=-10", "deform.rotation_iterations=1000000",
    "projection.max_screen_step=0", "smoothing.max_iterations=1e9",
    "clustering.locality_stations=100000", "skeleton.min_bands=300",
]


def test_every_parameter_has_a_range_or_choices():
    for row in describe():
        key = f"{row['group']}.{row['name']}"
        if isinstance(row["default"], bool):
            continue
        assert "range" in row or "choices" in row, f"{key} has no valid range"
        if "range" in row:
            lo, hi = row["range"]
            assert np.isfinite([lo, hi]).all() and lo <= hi, key
            assert row.get("open", "") in ("", "lo", "hi", "both"), key
    check_params(Params())  # every default lies in its range


def test_the_fixed_surface_thresholds_lie_in_their_ranges():
    # not settable per rig (geometry/surface.py caches what they decide on the mesh),
    # but declared like the others, each with its range
    specs = dataclasses.fields(SurfaceParams)
    assert specs
    for spec in specs:
        assert "range" in spec.metadata and "project's own" in spec.metadata["doc"], spec.name
        check_value("surface", spec, getattr(SURFACE, spec.name))


def test_the_input_bounds_lie_in_their_ranges_and_are_the_readers():
    # the readers' bounds (a file loads the same whatever a rig sets), declared like the
    # others; the readers' messages quote them, so a change shows there
    from skeletor_core.errors import MeshLoadError
    from skeletor_core.io.mesh import clean_mesh
    from skeletor_core.params import INPUT, InputParams

    specs = dataclasses.fields(InputParams)
    assert {s.name for s in specs} >= {"max_coordinate", "min_extent", "instance_factor",
                                       "instanced_floor"}
    for spec in specs:
        assert "range" in spec.metadata and "project's own" in spec.metadata["doc"], spec.name
        check_value("input", spec, getattr(INPUT, spec.name))
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(MeshLoadError, match=re.escape(f"beyond the {INPUT.max_coordinate:g} ")):
        clean_mesh(tri * INPUT.max_coordinate * 2, [[0, 1, 2]])
    with pytest.raises(MeshLoadError, match=re.escape(f"below the {INPUT.min_extent:g} ")):
        clean_mesh(tri * INPUT.min_extent / 10, [[0, 1, 2]])


@pytest.mark.parametrize("setting", REFUSED)
def test_bad_settings_are_refused_by_name(setting, capsys, tmp_path):
    mesh = tmp_path / "m.obj"
    save_mesh(mesh, shapes.cylinder())
    code = cli.main([str(mesh), "--sketch", str(tmp_path / "missing.json"), "--set", setting])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    key = setting.partition("=")[0]
    assert err.startswith(f"skeletor-rig: --set {setting!r}: params.{key} ") or \
        f"params.{key} must be" in err, err


def test_messages_say_the_range():
    with pytest.raises(ValueError, match=r"params.skeleton.max_bands must be in \[2, 4096\], "
                                         r"got 0$"):
        with_value(Params(), "skeleton", "max_bands", 0)
    with pytest.raises(ValueError, match=r"dp_split_angle_deg must be in \(0, 180\], got -10"):
        with_value(Params(), "skeleton", "dp_split_angle_deg", "-10")
    with pytest.raises(ValueError, match="band_width must be a number in"):
        with_value(Params(), "skeleton", "band_width", float("nan"))
    rows = {(r["group"], r["name"]): r for r in describe()}
    assert interval(rows["topology", "min_piece_fraction"]) == "[0, 0.5)"
    assert interval(rows["smoothing", "angle_deg"]) == "(0, 180]"


def test_with_value_reads_text_and_keeps_types():
    p = with_value(Params(), "skeleton", "max_bands", "1e3")
    assert p.skeleton.max_bands == 1000 and isinstance(p.skeleton.max_bands, int)
    p = with_value(p, "segmentation", "weights_546", "1,0,0,0")
    assert p.segmentation.weights_546 == (1.0, 0.0, 0.0, 0.0)
    p = with_value(p, "skinning", "blend_radii", np.float32(2.0))
    assert p.skinning.blend_radii == 2.0 and type(p.skinning.blend_radii) is float


def test_rig_checks_every_group_before_any_stage(monkeypatch):
    """A bad value built around with_value is refused by rig() itself, by name, before
    the sketch stage runs (it used to surface as a ZeroDivisionError in the skeleton)."""
    from skeletor_core import sketch

    def never(*args, **kwargs):
        raise AssertionError("a stage ran with a bad parameter")

    monkeypatch.setattr(sketch, "analyse_sketch", never)
    p = Params()
    for group, name, value in [("skeleton", "max_bands", 0), ("deform", "roi_extent", np.nan),
                               ("skinning", "blend_radii", -1.0),
                               ("segmentation", "weights_546", (0.0, 0.0, 0.0, 0.0))]:
        bad = dataclasses.replace(p, **{group: dataclasses.replace(getattr(p, group),
                                                                   **{name: value})})
        with pytest.raises(ValueError, match=f"params.{group}.{name}"):
            rig(shapes.cylinder(), SketchSession(()), bad)


@pytest.mark.parametrize("setting", ["skeleton.max_bands=2", "skeleton.band_width=100",
                                     "deform.rotation_iterations=20",
                                     "skeleton.min_bone_radii=100",
                                     "segmentation.weights_546=0,0,0,1e6",
                                     "smoothing.max_iterations=0"])
def test_the_ends_of_a_range_rig(setting, capsys, tmp_path):
    """A value at the end of its range is valid: the whole rig and pose go through."""
    mesh = shapes.bent_tube(1.0, 1.0, 90.0, radius=0.15)
    cam = shapes.camera_looking_at((0.5, -0.5, 0), parallel_scale=1.2)
    save_mesh(tmp_path / "m.obj", mesh)
    write_sketch(tmp_path / "s.json", SketchSession((
        shapes.stroke_along(cam, [(0, -1, 0), (0, 0, 0)]),
        shapes.stroke_along(cam, [(0, 0, 0), (1, 0, 0)]))))
    (tmp_path / "p.json").write_text('{"format": "skeletor-pose/1", "drags": '
                                     '[{"joint": 2, "target": [1, 1, 1]}]}')
    code = cli.main([str(tmp_path / "m.obj"), "--sketch", str(tmp_path / "s.json"), "--pose",
                     str(tmp_path / "p.json"), "--posed", str(tmp_path / "posed.obj"),
                     "--set", setting])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "posed.obj").exists()


def test_a_solver_that_is_not_installed_is_refused_up_front(capsys, tmp_path, monkeypatch):
    from skeletor_core.deform import solvers

    monkeypatch.setattr(solvers, "available_backends", lambda: ("superlu",))
    save_mesh(tmp_path / "m.obj", shapes.cylinder())
    (tmp_path / "p.json").write_text('{"format": "skeletor-pose/1", "drags": []}')
    code = cli.main([str(tmp_path / "m.obj"), "--sketch", str(tmp_path / "none.json"),
                     "--pose", str(tmp_path / "p.json"), "--posed", str(tmp_path / "o.obj"),
                     "--set", "deform.solver=cholespy"])
    err = capsys.readouterr().err
    assert code == 2 and "not installed" in err and len(err.strip().splitlines()) == 1
