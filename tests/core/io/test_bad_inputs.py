"""Readers on broken, hostile or odd files: one plain sentence naming the file,
never an internal message, a recursion error or a hang (issue 14, part 2)."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from skeletor_core.errors import MeshLoadError, PoseFormatError, SketchFormatError
from skeletor_core.io import load_mesh, read_pose, read_sketch, save_mesh
from skeletor_core.io.mesh import _obj_zero_index_line
from tests import shapes

TRIANGLES_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n"


def plain(message: str) -> None:
    """One line, and none of the internal words the old messages leaked."""
    assert "\n" not in message
    for leak in ("local variable", "unpack", "inhomogeneous", "Traceback", "exporter",
                 "object has no attribute", "index out of range"):
        assert leak not in message, message


@pytest.mark.parametrize("face, line", [("f 0 1 2", 6), ("f 1 2 0", 6), ("f 1/0/1 2/1/2 3/1/3", 6),
                                        ("f 1//1 2//0 3//1", 6), ("f -0 2 3", 6)])
def test_obj_face_with_index_0_is_refused(tmp_path, face, line):
    (tmp_path / "zero.obj").write_text(TRIANGLES_OBJ.replace("f 1 2 4", face))
    with pytest.raises(MeshLoadError, match=rf"zero.obj: line {line}: .*vertex 0") as err:
        load_mesh(tmp_path / "zero.obj")
    plain(str(err.value))


def test_obj_zero_scan_ignores_coordinates_comments_and_other_numbers():
    text = (b"v 0 0 0\nvn 0 1 0\nvt 0 0\nf 10 20 30\nf 1 2 3 # 0\nf 100/0.5 2 3\n"
            b"usemtl 0\n")
    assert _obj_zero_index_line(text) is None
    assert _obj_zero_index_line(text + b"f 3 2 0") == 8
    # the chunks of the scan meet anywhere, even inside a line
    for chunk in (1, 2, 3, 7, 64):
        assert _obj_zero_index_line(text + b"f 3 2 0\n", chunk=chunk) == 8


@pytest.mark.parametrize("face, index", [("f 1 2 9", "9"), ("f 1 2 -5", "-5"),
                                         ("f 1/1 2/1 1099511627776/1", "1099511627776"),
                                         ("f 1//1 5//1 2//1 3//1", "5")])
def test_obj_face_index_out_of_range_names_its_line(tmp_path, face, index):
    """Found by fuzzing: a face past the file's vertices (trimesh raises an IndexError) was
    "cannot read the file as OBJ: it is damaged", without the line."""
    text = TRIANGLES_OBJ.replace("f 1 2 4", "# a comment\nf 1 2 4\n" + face)
    (tmp_path / "far.obj").write_text(text)
    with pytest.raises(MeshLoadError, match=rf"^far.obj: line 8: a face refers to vertex "
                                            rf"{index}, but the file has 4 vertices$") as err:
        load_mesh(tmp_path / "far.obj")
    plain(str(err.value))


def test_obj_negative_indices_in_range_still_load(tmp_path):
    (tmp_path / "neg.obj").write_text(TRIANGLES_OBJ.replace("f 1 2 4", "f -4 -3 -1"))
    assert load_mesh(tmp_path / "neg.obj").n_faces == 2


def test_a_valid_obj_still_loads(tmp_path):
    (tmp_path / "ok.obj").write_text(TRIANGLES_OBJ)
    assert load_mesh(tmp_path / "ok.obj").n_faces == 2


def test_broken_gltf_says_it_is_damaged(tmp_path):
    # a primitive whose POSITION accessor does not exist
    doc = {"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    (tmp_path / "broken.gltf").write_text(json.dumps(doc))
    with pytest.raises(MeshLoadError, match="broken.gltf: accessor 0 does not exist") as err:
        load_mesh(tmp_path / "broken.gltf")
    plain(str(err.value))


def test_broken_off_says_it_is_damaged(tmp_path):
    # a vertex line with two numbers
    (tmp_path / "broken.off").write_text("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(MeshLoadError, match="broken.off: .*damaged or not a valid OFF") as err:
        load_mesh(tmp_path / "broken.off")
    plain(str(err.value))


@pytest.mark.parametrize("reader, error", [(load_mesh, MeshLoadError),
                                           (read_sketch, SketchFormatError),
                                           (read_pose, PoseFormatError)])
def test_folder_and_fifo_are_named_for_what_they_are(tmp_path, reader, error):
    folder = tmp_path / "thing.json"
    folder.mkdir()
    with pytest.raises(error, match="thing.json: is a folder"):
        reader(folder)
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    # open() on a FIFO without a writer blocks forever: the reader must not open it
    with pytest.raises(error, match="pipe.obj: is not a regular file"):
        reader(fifo)


@pytest.mark.parametrize("reader, error", [(read_sketch, SketchFormatError),
                                           (read_pose, PoseFormatError)])
def test_json_readers_on_hostile_text(tmp_path, reader, error):
    cases = {
        "deep.json": "[" * 100000 + "]" * 100000,
        "deeper.json": '{"a":' * 50000 + "1" + "}" * 50000,
        "digits.json": '{"format": ' + "9" * 5000 + "}",
        "latin1.json": b'{"format": "\xe9"}',
    }
    for name, text in cases.items():
        path = tmp_path / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        with pytest.raises(error, match=name) as err:
            reader(path)
        plain(str(err.value))


def test_messages_quote_a_bad_value_briefly(tmp_path):
    big = {"format": "skeletor-sketch/1",
           "strokes": [{"camera": {"position": list(range(100000))}, "points": [[1, 2]]}]}
    (tmp_path / "s.json").write_text(json.dumps(big))
    with pytest.raises(SketchFormatError) as err:
        read_sketch(tmp_path / "s.json")
    assert len(str(err.value)) < 300


def test_save_mesh_refuses_an_unknown_extension_and_leaves_no_file(tmp_path):
    from skeletor_core.errors import OutputError

    mesh = shapes.cylinder()
    for name in ("posed.xyz", "posed"):
        with pytest.raises(OutputError, match=r"\.obj, \.ply, \.stl, \.off"):
            save_mesh(tmp_path / name, mesh)
    assert list(tmp_path.iterdir()) == []


def test_saved_formats_keep_the_vertices(tmp_path):
    mesh = shapes.cylinder()
    moved = mesh.vertices + np.array([0.0, 1.0, 0.0])
    for ext in (".obj", ".ply", ".stl", ".off"):
        save_mesh(tmp_path / f"m{ext}", mesh, moved)
        back = load_mesh(tmp_path / f"m{ext}")
        np.testing.assert_allclose(back.bounds, [moved.min(axis=0), moved.max(axis=0)],
                                   atol=1e-5)


def test_obj_vertex_without_three_coordinates_is_damaged(tmp_path):
    # found by the fuzzer: trimesh returns a flat array, which used to reach a reshape
    (tmp_path / "short.obj").write_text(TRIANGLES_OBJ.replace("v 0 0 1", "v  0.5 0.1"))
    with pytest.raises(MeshLoadError, match="short.obj: .*damaged") as err:
        load_mesh(tmp_path / "short.obj")
    plain(str(err.value))


def _gltf_of(mesh, nodes: int = 1, extra_accessor: dict | None = None) -> dict:
    """A glTF document (data URI) holding ``mesh`` once, placed by ``nodes`` nodes."""
    import base64

    pos = np.asarray(mesh.vertices, dtype="<f4").tobytes()
    idx = np.asarray(mesh.faces, dtype="<u4").tobytes()
    uri = "data:application/octet-stream;base64," + base64.b64encode(pos + idx).decode()
    accessors = [{"bufferView": 0, "componentType": 5126, "count": mesh.n_vertices,
                  "type": "VEC3"},
                 {"bufferView": 1, "componentType": 5125, "count": 3 * mesh.n_faces,
                  "type": "SCALAR"}]
    attributes = {"POSITION": 0}
    if extra_accessor is not None:
        accessors.append(extra_accessor)
        attributes["TEXCOORD_0"] = 2
    return {"asset": {"version": "2.0"},
            "buffers": [{"byteLength": len(pos) + len(idx), "uri": uri}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                            {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
            "accessors": accessors,
            "meshes": [{"primitives": [{"attributes": attributes, "indices": 1}]}],
            "nodes": [{"children": list(range(1, nodes + 1))}]
            + [{"mesh": 0, "translation": [3.0 * k, 0.0, 0.0]} for k in range(nodes)],
            "scenes": [{"nodes": [0]}], "scene": 0}


def test_a_scene_that_places_one_mesh_too_often_is_refused_before_placing_it(tmp_path):
    """Found by fuzzing: every glTF node naming a mesh copies it, so a 2 MB GLB whose
    20000 nodes place a 10k-vertex mesh asked for 2e8 vertices, 24 GB, and the kernel
    killed the command (exit 137, no message).  The copies are now held to a multiple
    of what the file stores."""
    tube = shapes.cylinder(length=2.0, radius=0.2, sections=64)  # ~ 4k vertices
    copies = 1_000_000 // tube.n_vertices + 20
    (tmp_path / "many.gltf").write_text(json.dumps(_gltf_of(tube, nodes=copies)))
    with pytest.raises(MeshLoadError, match=rf"many.gltf: its nodes place "
                                            rf"{copies * tube.n_vertices} vertices") as err:
        load_mesh(tmp_path / "many.gltf")
    plain(str(err.value))
    # a few copies (a character with both shoes from one mesh) still load, every one
    (tmp_path / "few.gltf").write_text(json.dumps(_gltf_of(tube, nodes=4)))
    assert load_mesh(tmp_path / "few.gltf").n_vertices == 4 * tube.n_vertices


def test_accessors_sharing_one_view_store_its_vertices_once(tmp_path):
    """Review 28 finding 13: the copies were held to a multiple of what the accessors
    claim, so K accessors reading one buffer view counted its vertices K times, and a
    663 KB glTF placing them K times ran out of memory (2.4 GB).  A view's vertices
    count once, however many accessors read it."""
    tube = shapes.cylinder(length=2.0, radius=0.2, sections=64)
    k = 1_000_000 // tube.n_vertices + 20
    doc = _gltf_of(tube)
    doc["accessors"] = [dict(doc["accessors"][0]) for _ in range(k)] + [doc["accessors"][1]]
    doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": a}, "indices": k}]}
                     for a in range(k)]
    doc["nodes"] = [{"children": list(range(1, k + 1))}] + [{"mesh": a} for a in range(k)]
    (tmp_path / "shared.gltf").write_text(json.dumps(doc))
    with pytest.raises(MeshLoadError, match=rf"shared.gltf: its nodes place "
                                            rf"{k * tube.n_vertices} vertices from the "
                                            rf"{tube.n_vertices} the file stores") as err:
        load_mesh(tmp_path / "shared.gltf")
    plain(str(err.value))


def test_an_accessor_without_data_cannot_claim_more_than_the_file_holds(tmp_path):
    """Found by fuzzing: an accessor with no buffer view is zeros of the count it claims;
    a count of 10^12 ended in "out of memory" (exit 1), 10^9 in gigabytes allocated."""
    tube = shapes.cylinder()
    claim = {"componentType": 5126, "count": 10 ** 12, "type": "VEC2"}
    (tmp_path / "claims.gltf").write_text(json.dumps(_gltf_of(tube, extra_accessor=claim)))
    with pytest.raises(MeshLoadError, match=r"claims.gltf: accessor 2 has no buffer view but "
                                            r"claims 1000000000000 elements") as err:
        load_mesh(tmp_path / "claims.gltf")
    plain(str(err.value))
    # zeros of the count the data justifies are glTF, and load
    honest = dict(claim, count=tube.n_vertices)
    (tmp_path / "zeros.gltf").write_text(json.dumps(_gltf_of(tube, extra_accessor=honest)))
    assert load_mesh(tmp_path / "zeros.gltf").n_vertices == tube.n_vertices


_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n"


def _write_named(folder, case: str) -> str:
    """A model that names another file: a FIFO beside it or /dev/zero; its file name."""
    os.mkfifo(folder / "fifo")
    target = "fifo" if case.endswith("fifo") else "/dev/zero"
    if case.startswith("gltf"):
        doc = _gltf_of(shapes.cylinder())
        doc["buffers"][0]["uri"] = target
        (folder / "m.gltf").write_text(json.dumps(doc))
        return "m.gltf"
    if case.startswith("mtl"):
        (folder / "m.obj").write_text(f"mtllib {target}\n" + _TRIANGLE)
    else:  # a texture of an MTL
        (folder / "a.mtl").write_text(f"newmtl a\nKd 1 0 0\nmap_Kd {target}\n")
        (folder / "m.obj").write_text("mtllib a.mtl\nusemtl a\nvt 0 0\nvt 1 0\nvt 0 1\n"
                                      + _TRIANGLE.replace("f 1 2 3", "f 1/1 2/2 3/3"))
    return "m.obj"


@pytest.mark.parametrize("case", ["gltf-zero", "gltf-fifo", "mtl-zero", "mtl-fifo",
                                  "texture-zero", "texture-fifo"])
def test_files_a_model_names_are_read_only_if_regular(tmp_path, case):
    """Found by fuzzing: a glTF buffer or an OBJ's MTL or texture named /dev/zero was read
    until memory ran out, and one named a FIFO blocked the load for ever.  A glTF buffer
    must be a regular file (one line says so); an MTL or a texture that is not one is
    skipped, as a missing one is.  Run in a child with a time and memory bound."""
    import resource
    import subprocess
    import sys

    from tests.conftest import ROOT

    name = _write_named(tmp_path, case)
    script = ("import sys\nfrom skeletor_core.io import load_mesh\n"
              "from skeletor_core.errors import MeshLoadError\n"
              "try:\n    print('faces', load_mesh(sys.argv[1]).n_faces)\n"
              "except MeshLoadError as exc:\n    print('error', exc)\n")

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "app")]))
    try:
        out = subprocess.run([sys.executable, "-c", script, str(tmp_path / name)], env=env,
                             capture_output=True, text=True, timeout=60, preexec_fn=limit)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{case}: the load blocked")
    assert out.returncode == 0, out.stderr[-300:]
    if case.startswith("gltf"):
        assert out.stdout.startswith("error m.gltf: buffer 0 refers to "), out.stdout
        assert "not a regular file" in out.stdout
        plain(out.stdout.strip())
    else:
        assert out.stdout.strip() == "faces 2", out.stdout


def test_a_pose_target_beyond_the_mesh_bound_is_named_in_plain_words(tmp_path):
    """Found by fuzzing: a target of 1e308 (finite) overflowed its direction from the pivot
    and the message was the internal "rotation_between needs two finite non-zero vectors".
    Targets are held to the bound meshes are (params.INPUT.max_coordinate), by the reader."""
    from skeletor_core.params import INPUT

    doc = {"format": "skeletor-pose/1", "drags": [{"joint": 3, "target": [0.5, 1.0, 0.0]},
                                                  {"joint": 4, "target": [1e308, 0.0, -1e308]}]}
    (tmp_path / "far.pose.json").write_text(json.dumps(doc))
    with pytest.raises(PoseFormatError, match=r"far.pose.json: drag 1: field 'target' reaches "
                                              r"1e\+308, beyond the 1e\+30") as err:
        read_pose(tmp_path / "far.pose.json")
    plain(str(err.value))
    doc["drags"][1]["target"] = [INPUT.max_coordinate, 0.0, 0.0]  # the bound itself is a target
    (tmp_path / "edge.pose.json").write_text(json.dumps(doc))
    assert len(read_pose(tmp_path / "edge.pose.json")) == 2


BIG = "1" + "0" * 400  # a JSON integer no float holds (Python parses it, float() cannot)


def _session_text(tmp_path) -> str:
    from skeletor_core.io import write_sketch
    from skeletor_core.types import SketchSession

    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2)
    write_sketch(tmp_path / "base.sketch.json",
                 SketchSession((shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)]),)))
    return (tmp_path / "base.sketch.json").read_text()


@pytest.mark.parametrize("field, words", [
    ("points", "points[0] must be two finite numbers"),
    ("parallel_scale", "field 'camera.parallel_scale' must be a positive number"),
    ("position", "field 'camera.position' must be 3 finite numbers"),
])
def test_an_integer_too_large_for_a_float_is_refused_by_its_field(tmp_path, field, words):
    """Found by fuzzing: a number of 400 digits passed the readers' "finite number" test
    (math.isfinite raised OverflowError on it): "internal error (OverflowError: int too
    large to convert to float)", exit 1."""
    doc = json.loads(_session_text(tmp_path))
    cam = doc["strokes"][0]["camera"]
    if field == "points":
        doc["strokes"][0]["points"][0][0] = "@BIG@"
    elif field == "position":
        cam["position"][0] = "@BIG@"
    else:
        cam[field] = "@BIG@"
    (tmp_path / "big.sketch.json").write_text(json.dumps(doc).replace('"@BIG@"', BIG))
    with pytest.raises(SketchFormatError,
                       match=rf"^big.sketch.json: stroke 0: .*{re.escape(words)}") as err:
        read_sketch(tmp_path / "big.sketch.json")
    plain(str(err.value))


def test_a_pose_with_an_integer_too_large_for_a_float_names_its_field(tmp_path):
    for field, words in (("target", "field 'target' must be 3 finite numbers"),
                         ("joint", "field 'joint' must be a joint index")):
        drag = {"joint": 3, "target": [1.0, 1.0, 0.0]}
        if field == "target":
            drag["target"][0] = "@BIG@"
        else:
            drag["joint"] = "@BIG@"
        text = json.dumps({"format": "skeletor-pose/1", "drags": [drag]})
        (tmp_path / "big.pose.json").write_text(text.replace('"@BIG@"', BIG))
        with pytest.raises(PoseFormatError, match=rf"^big.pose.json: drag 0: {words}") as err:
            read_pose(tmp_path / "big.pose.json")
        plain(str(err.value))
        assert len(str(err.value)) < 200


def test_a_gltf_holding_nan_is_refused_as_not_json(tmp_path):
    """Found by fuzzing: Python's JSON parser takes NaN and Infinity; a material factor of
    NaN was carried to the export, whose strict writer then failed: "internal error
    (ValueError: Out of range float values are not JSON compliant)", exit 1."""
    doc = _gltf_of(shapes.cylinder())
    doc["materials"] = [{"pbrMetallicRoughness": {"metallicFactor": "@NAN@"}}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    (tmp_path / "nan.gltf").write_text(json.dumps(doc).replace('"@NAN@"', "NaN"))
    with pytest.raises(MeshLoadError, match="^nan.gltf: the JSON holds NaN, which is not a "
                                            "JSON number$"):
        load_mesh(tmp_path / "nan.gltf")


def test_mtl_factors_that_are_not_finite_or_beyond_1_export_as_valid_gltf(tmp_path):
    """Found by fuzzing: ``Kd nan 0.5 inf`` or ``d nan`` in an OBJ's MTL reached the glTF
    export as NaN factors, and the export failed with an internal error (exit 1).
    glTF's factors are numbers in [0, 1]: a non-finite one is ignored, others clamped."""
    from skeletor_core.io import load_mesh_detailed

    save_mesh(tmp_path / "m.obj", shapes.cylinder())
    (tmp_path / "mtl.obj").write_text("mtllib m.mtl\nusemtl a\n" +
                                      (tmp_path / "m.obj").read_text())
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 2.0 0.5 -1\nd nan\nPm inf\nPr 7\n")
    (material,) = load_mesh_detailed(tmp_path / "mtl.obj").scene.materials
    json.dumps(material, allow_nan=False)  # what the export writes, strictly
    pbr = material["pbrMetallicRoughness"]
    factors = [*pbr["baseColorFactor"], pbr["metallicFactor"], pbr["roughnessFactor"]]
    assert all(0.0 <= f <= 1.0 for f in factors), factors
    assert pbr["baseColorFactor"][0] == 1.0 and pbr["baseColorFactor"][2] == 0.0
    assert pbr["baseColorFactor"][3] == 1.0 and pbr["metallicFactor"] == 0.0
    assert pbr["roughnessFactor"] == 1.0


@pytest.mark.parametrize("written, where", [
    ("tex\\textured.png", "tex"),                               # a Windows relative path
    ("C:\\Users\\art\\model\\textured.png", "."),              # another machine's path
    ("/home/art/model/textured.png", "."),
])
def test_an_mtl_texture_named_the_windows_way_or_elsewhere_is_found(tmp_path, written, where):
    """Review 29 finding 1: ``map_Kd tex\\skin.png`` (the file at tex/skin.png), or an
    absolute path from another machine with the file beside the MTL, was dropped without
    a word: the export had no image.  Blender's OBJ import finds them."""
    from skeletor_core.io import load_mesh_detailed

    obj = shapes.write_textured_obj(shapes.cylinder(), tmp_path)
    png = (tmp_path / "textured.png").read_bytes()
    (tmp_path / "textured.png").unlink()
    (tmp_path / where).mkdir(exist_ok=True)
    (tmp_path / where / "textured.png").write_bytes(png)
    mtl = tmp_path / "textured.mtl"
    mtl.write_text(mtl.read_text().replace("map_Kd textured.png", f"map_Kd {written}"))
    loaded = load_mesh_detailed(obj)
    assert [im.data for im in loaded.scene.images] == [png]
    assert not [n for n in loaded.notes if "not found" in n], loaded.notes


def test_a_missing_texture_or_material_library_is_said_in_the_notes(tmp_path):
    """... and a texture (or an MTL) found nowhere is said in the mesh's notes, which the
    report and the app show, instead of nothing."""
    from skeletor_core.io import load_mesh_detailed

    obj = shapes.write_textured_obj(shapes.cylinder(), tmp_path)
    (tmp_path / "textured.png").unlink()
    loaded = load_mesh_detailed(obj)
    assert not loaded.scene.images
    assert "texture textured.png of material skin not found: exported without it" \
        in loaded.notes
    (tmp_path / "textured.mtl").unlink()
    loaded = load_mesh_detailed(obj)
    assert "material library textured.mtl not found: its materials are not exported" \
        in loaded.notes
