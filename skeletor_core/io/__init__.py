"""Reading and writing files: meshes, sketch sessions, pose files, reports, glTF."""

from .gltf_export import export_glb, export_rig
from .gltf_import import RiggedMesh, import_glb
from .mesh import MESH_EXTENSIONS, LoadedMesh, clean_mesh, load_mesh, load_mesh_detailed, save_mesh
from .pose import read_pose, write_pose
from .sketch import read_sketch, resolve_mesh_path, session_from_dict, session_to_dict, write_sketch

__all__ = [
    "RiggedMesh", "export_glb", "export_rig", "import_glb",
    "MESH_EXTENSIONS", "LoadedMesh", "clean_mesh", "load_mesh", "load_mesh_detailed", "save_mesh",
    "read_pose", "write_pose",
    "read_sketch", "resolve_mesh_path", "session_from_dict", "session_to_dict", "write_sketch",
]
