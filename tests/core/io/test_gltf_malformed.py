"""glTF files whose JSON has a field of the wrong type or shape: one plain GltfError naming
the file and the field, never a TypeError, AttributeError or IndexError (found by a
structure-aware fuzzing of the glTF readers: the load for rigging and the import of a
rigged file)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skeletor_core import cli
from skeletor_core.errors import SkeletorError
from skeletor_core.io import import_glb, load_mesh, save_mesh, write_pose, write_sketch
from skeletor_core.types import SketchSession
from tests import shapes


@pytest.fixture(scope="module")
def rigged(tmp_path_factory):
    """A rigged tube exported as .gltf (JSON with its .bin beside it), posed as an
    animation: the folder and the parsed JSON."""
    folder = tmp_path_factory.mktemp("rigged")
    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=1.2)
    save_mesh(folder / "tube.obj", shapes.cylinder(length=2.0, radius=0.2))
    write_sketch(folder / "s.sketch.json",
                 SketchSession((shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)]),)))
    write_pose(folder / "p.pose.json", [(3, np.array([1.0, 1.0, 0.0]))])
    code = cli.main([str(folder / "tube.obj"), "--sketch", str(folder / "s.sketch.json"),
                     "--pose", str(folder / "p.pose.json"), "--animate",
                     "--out", str(folder / "rig.gltf")])
    assert code == 0
    doc = json.loads((folder / "rig.gltf").read_text())
    assert doc["animations"] and doc["skins"]
    return folder, doc


def _first(doc, key):
    return doc[key][0]


def _normal_vec4(doc):
    # a NORMAL that is VEC4 (each vertex's normal 4 numbers): the same count as POSITION
    prim = doc["meshes"][0]["primitives"][0]
    pos = doc["accessors"][prim["attributes"]["POSITION"]]
    view = doc["bufferViews"][pos["bufferView"]]
    doc["bufferViews"].append({"buffer": 0, "byteOffset": 0,
                               "byteLength": doc["buffers"][0]["byteLength"]})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126,
                             "count": pos["count"], "type": "VEC4"})
    assert 16 * pos["count"] <= doc["buffers"][0]["byteLength"], view
    prim["attributes"]["NORMAL"] = len(doc["accessors"]) - 1


def _accessor_of(doc, attribute):
    prim = doc["meshes"][0]["primitives"][0]
    return doc["accessors"][prim["attributes"][attribute]]


MALFORMED = {
    # field set to a value of the wrong kind -> words the message must hold
    "children": (lambda d: next(n for n in d["nodes"] if "children" in n).update(children=1),
                 "'children' must be an array"),
    "scene": (lambda d: d.update(scenes=[3]), "scene 0 is not an object"),
    "scene nodes": (lambda d: _first(d, "scenes").update(nodes=0),
                    "scene 0's 'nodes' must be an array"),
    "primitives": (lambda d: _first(d, "meshes").update(primitives=5),
                   "mesh 0's 'primitives' must be an array"),
    "componentType": (lambda d: _accessor_of(d, "POSITION").update(componentType=[5126]),
                      "unknown type or count"),
    "type": (lambda d: _accessor_of(d, "POSITION").update(type={"VEC3": 1}),
             "unknown type or count"),
    "skin joints": (lambda d: _first(d, "skins").update(joints=7),
                    "skin 0's 'joints' must be an array"),
    "inverse bind matrices": (lambda d: _first(d, "skins").update(
        inverseBindMatrices=d["meshes"][0]["primitives"][0]["attributes"]["POSITION"]),
        "inverse bind matrices must be MAT4"),
    "float joints": (lambda d: _accessor_of(d, "JOINTS_0").update(componentType=5126,
                                                                   count=0),
                     "JOINTS_0 must hold"),
    "normal vec4": (_normal_vec4, "NORMAL must be VEC3"),
    "buffer name with NUL": (lambda d: _first(d, "buffers").update(uri="rig\u0000.bin"),
                             "NUL"),
    # carried to the export as they are (the export's dict() of them failed)
    "material": (lambda d: d["materials"].append(2.5), "material 1 is not an object"),
    "texture": (lambda d: d.update(textures=[[0]]), "texture 0 is not an object"),
    "sampler": (lambda d: d.update(samplers=["linear"]), "sampler 0 is not an object"),
}


def _animation(doc):
    return doc["animations"][0]


def _sampler_of(doc, path):
    anim = _animation(doc)
    channel = next(c for c in anim["channels"] if c["target"]["path"] == path)
    return anim["samplers"][channel["sampler"]]


def _unbound(doc):
    for node in doc["nodes"]:
        node.pop("skin", None)
    return doc["skins"][0]


def _scale_joint_to_zero(doc):
    joint = doc["nodes"][doc["skins"][0]["joints"][-1]]
    joint.pop("matrix", None)
    joint["scale"] = [0.0, 0.0, 0.0]


#: Malformed fields that only the import of a rigged file reads (skin 0, animation 0).
MALFORMED_RIG = {
    "animation": (lambda d: d.update(animations=[7]), "animation 0 does not exist"),
    "channels": (lambda d: _animation(d).update(channels=3),
                 "animation 0's 'channels' must be an array"),
    "channel": (lambda d: _animation(d)["channels"].insert(0, "x"),
                "channel 0 has no target object"),
    "samplers": (lambda d: _animation(d).update(samplers={"0": 1}),
                 "animation 0's 'samplers' must be an array"),
    "sampler": (lambda d: _animation(d)["samplers"].__setitem__(0, 1),
                "invalid sampler"),
    "output": (lambda d: _sampler_of(d, "rotation").update(
        output=_sampler_of(d, "rotation")["input"]), "must output VEC4 for rotation"),
    # skin 0 bound to no mesh node: only the import reads its joints
    "skin joints": (lambda d: _unbound(d).update(joints=["1"]),
                    "skin 0 has no joints or names a node"),
    "joint twice": (lambda d: _unbound(d)["joints"].append(d["skins"][0]["joints"][0]),
                    "names a joint node twice"),
    "joint scaled to 0": (_scale_joint_to_zero, "is scaled to 0"),
}


def _assert_refused(rigged, cases, case, stem, readers):
    """The rigged glTF changed by ``cases[case]`` is one plain line naming the file and
    the case's words, from each of ``readers``."""
    folder, doc = rigged
    doc = json.loads(json.dumps(doc))
    change, words = cases[case]
    change(doc)
    path = folder / f"{stem}-{case.replace(' ', '-')}.gltf"
    path.write_text(json.dumps(doc))
    for reader in readers:
        with pytest.raises(SkeletorError) as err:
            reader(path)
        message = str(err.value)
        assert message.startswith(f"{path.name}: ") and words in message, message
        assert "\n" not in message


@pytest.mark.parametrize("case", sorted(MALFORMED_RIG))
def test_a_malformed_rig_field_is_one_plain_error_of_the_import(rigged, case):
    """Found by fuzzing the import: AttributeError, TypeError, ValueError (a reshape),
    numpy's LinAlgError (a joint scaled to 0)."""
    _assert_refused(rigged, MALFORMED_RIG, case, "badrig", (import_glb,))


def test_the_animated_pose_is_read_as_before(rigged):
    folder, _ = rigged
    pose = import_glb(folder / "rig.gltf").pose
    assert pose is not None and not pose.is_identity


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_a_malformed_gltf_field_is_one_plain_error(rigged, case):
    _assert_refused(rigged, MALFORMED, case, "bad", (load_mesh, import_glb))


def test_extensions_listed_as_non_strings_are_ignored(rigged):
    folder, doc = rigged
    doc = json.loads(json.dumps(doc)) | {"extensionsUsed": [["x"], {"y": 1}, 3]}
    (folder / "ext.gltf").write_text(json.dumps(doc))
    assert import_glb(folder / "ext.gltf").mesh.n_faces == load_mesh(folder / "rig.gltf").n_faces


def test_a_node_scaled_to_zero_keeps_the_others_and_their_normals(rigged):
    """A node with scale 0 (a hidden copy) made the normals' inverse transform singular:
    numpy's LinAlgError.  The copy is flattened (its faces dropped as degenerate), the
    other node loads with its normals as before."""
    from skeletor_core.io import load_mesh_detailed

    folder, doc = rigged
    doc = json.loads(json.dumps(doc))
    doc["skins"], doc["animations"] = [], []
    for node in doc["nodes"]:
        node.pop("skin", None)
    (folder / "plain.gltf").write_text(json.dumps(doc))
    holder = next(i for i, n in enumerate(doc["nodes"]) if "mesh" in n)
    doc["nodes"].append(dict(doc["nodes"][holder], scale=[0.0, 0.0, 0.0], name="hidden"))
    doc["scenes"][doc.get("scene", 0)]["nodes"].append(len(doc["nodes"]) - 1)
    (folder / "hidden.gltf").write_text(json.dumps(doc))
    one = load_mesh_detailed(folder / "plain.gltf")
    both = load_mesh_detailed(folder / "hidden.gltf")
    assert both.mesh.n_faces == one.mesh.n_faces
    np.testing.assert_array_equal(both.mesh.vertices, one.mesh.vertices)
    normals = one.scene.primitives[0].normals
    assert normals is not None and np.isfinite(normals).all()
    np.testing.assert_array_equal(both.scene.primitives[0].normals, normals)


def test_an_image_whose_mime_type_is_no_string_is_sniffed(rigged):
    """Found by fuzzing: a mimeType of 3 was carried to the export as it was (an invalid
    glTF); the type is now read from the image's bytes, as for a missing one."""
    import base64

    folder, doc = rigged
    doc = json.loads(json.dumps(doc))
    png = b"\x89PNG\r\n\x1a\n" + bytes(32)
    doc["images"] = [{"uri": "data:;base64," + base64.b64encode(png).decode(), "mimeType": 3}]
    doc["textures"] = [{"source": 0}]
    doc["materials"][0].setdefault("pbrMetallicRoughness", {})["baseColorTexture"] = \
        {"index": 0}
    (folder / "mime.gltf").write_text(json.dumps(doc))
    from skeletor_core.io import load_mesh_detailed

    (image,) = load_mesh_detailed(folder / "mime.gltf").scene.images
    assert image.mime_type == "image/png" and image.data == png
