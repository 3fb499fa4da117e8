"""Mesh loading: formats, cleaning, and a clear error for every kind of bad file."""

import numpy as np
import pytest

from tests import shapes
from skeletor_core.errors import MeshLoadError
from skeletor_core.io import load_mesh, load_mesh_detailed, save_mesh
from tests.conftest import RESOURCES, shared_data

QUAD_OBJ = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\nf 1 2 5\n"


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_formats_round_trip_keep_coordinates(tmp_path, ext):
    mesh = shapes.cylinder(length=2.0, radius=0.2, centre=(5.0, -3.0, 2.0))
    path = tmp_path / f"tube{ext}"
    if ext == ".glb":
        mesh.trimesh().export(path)
    else:
        save_mesh(path, mesh)
    loaded = load_mesh(path)
    assert loaded.n_faces == mesh.n_faces
    # the file's coordinates are kept: no recentring, no rescaling
    np.testing.assert_allclose(loaded.bounds, mesh.bounds, atol=1e-5)


def test_polygons_are_triangulated(tmp_path):
    mesh = load_mesh(write(tmp_path, "quad.obj", QUAD_OBJ))
    assert mesh.n_faces == 3
    assert mesh.faces.shape == (3, 3)


def test_duplicate_vertices_merged_degenerate_and_duplicate_faces_dropped(tmp_path):
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 2 0 0\nv 0 0 1\n"
            "f 1 2 3\n"      # good
            "f 1 4 6\n"      # uses the duplicate of vertex 2: after merging, a new good face
            "f 1 2 5\n"      # collinear: zero area
            "f 3 2 1\n"      # the first face again, other winding
            "f 1 1 3\n")     # repeated index
    lm = load_mesh_detailed(write(tmp_path, "dirty.obj", text))
    assert lm.mesh.n_faces == 2
    assert lm.mesh.n_vertices == 4  # vertex 5 is used only by the degenerate face
    joined = " ".join(lm.notes)
    assert "duplicate vertices" in joined and "degenerate" in joined and "duplicate faces" in joined


def test_every_component_is_kept(tmp_path):
    a = shapes.cylinder(centre=(0, 0, 0))
    b = shapes.cylinder(centre=(3, 0, 0))
    verts = np.concatenate([a.vertices, b.vertices])
    faces = np.concatenate([a.faces, b.faces + a.n_vertices])
    from skeletor_core.types import Mesh

    path = tmp_path / "two.obj"
    save_mesh(path, Mesh(verts, faces))
    lm = load_mesh_detailed(path)
    assert lm.mesh.n_components == 2
    assert lm.mesh.n_faces == a.n_faces + b.n_faces
    assert any("2 separate pieces" in n for n in lm.notes)


def test_file_vertex_order_is_kept(tmp_path):
    mesh = shapes.cylinder()
    path = tmp_path / "c.obj"
    save_mesh(path, mesh)
    np.testing.assert_allclose(load_mesh(path).vertices, mesh.vertices, atol=1e-7)


def test_holes_are_reported(tmp_path):
    lm = load_mesh_detailed(write(tmp_path, "open.obj", QUAD_OBJ))
    assert any("hole" in n for n in lm.notes)


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("empty.obj", "", "empty"),
        ("cloud.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "point cloud"),
        ("nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
        ("inf.obj", "v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("garbage.ply", "this is not a ply file\n", "cannot read"),
        ("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "degenerate"),
        ("mesh.xyz", "1 2 3\n", "unsupported"),
    ],
)
def test_bad_files_get_a_clear_error_naming_the_file(tmp_path, name, content, message):
    path = write(tmp_path, name, content)
    with pytest.raises(MeshLoadError) as err:
        load_mesh(path)
    assert name in str(err.value)
    assert message.lower() in str(err.value).lower()


def test_missing_file(tmp_path):
    with pytest.raises(MeshLoadError, match="nothere.obj: no such file"):
        load_mesh(tmp_path / "nothere.obj")


def test_binary_garbage_glb(tmp_path):
    p = tmp_path / "broken.glb"
    p.write_bytes(b"glTF\x02\x00\x00\x00garbage" * 3)
    with pytest.raises(MeshLoadError, match="broken.glb"):
        load_mesh(p)


def test_bundled_model_loads_clean():
    lm = load_mesh_detailed(RESOURCES / "mannequin.obj")
    assert lm.mesh.n_components == 1 and lm.mesh.is_watertight
    assert lm.notes == ()


def test_shared_models_load():
    folder = shared_data("rignet")
    for path in sorted(folder.glob("*_remesh.obj")):
        mesh = load_mesh(path)
        assert mesh.n_faces > 1000
        assert np.isfinite(mesh.vertices).all()
    for path in sorted(shared_data("psb").glob("*.off"))[:5]:
        assert load_mesh(path).is_watertight
