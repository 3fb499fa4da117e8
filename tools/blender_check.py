"""Import a .glb in Blender (headless) and report what it built: a manual check, not CI.

    blender -b --factory-startup --python tools/blender_check.py -- FILE.glb [OUT.npy]

Prints one JSON line (prefixed ``BLENDER_CHECK``) with the armature's bone
count, the mesh's vertex and vertex-group counts, the actions and the frame
range.  With OUT.npy it also writes the mesh's vertex positions evaluated at
the scene's last frame (after the armature modifier), in Blender's vertex
order, to compare with the project's own skinning.

Debian's Blender 3.4 importer needs ``numpy.bool``, which numpy 1.24+
removed; the shim below restores it before the importer loads.
"""

import json
import sys

import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool  # shim for Debian's Blender glTF importer

import bpy  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not argv:
    raise SystemExit("usage: blender -b --python tools/blender_check.py -- FILE.glb [OUT.npy]")
path = argv[0]

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)

armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
scene = bpy.context.scene
info = {
    "file": path,
    "blender": bpy.app.version_string,
    "armatures": len(armatures),
    "bones": [len(a.data.bones) for a in armatures],
    "bone_names": [b.name for b in armatures[0].data.bones][:8] if armatures else [],
    "meshes": len(meshes),
    "vertices": [len(m.data.vertices) for m in meshes],
    "vertex_groups": [len(m.vertex_groups) for m in meshes],
    "armature_modifiers": [sum(mod.type == "ARMATURE" for mod in m.modifiers) for m in meshes],
    "actions": [a.name for a in bpy.data.actions],
    "frame_range": [scene.frame_start, scene.frame_end],
    "colour_attributes": [list(m.data.color_attributes.keys()) for m in meshes]
    if hasattr(meshes[0].data, "color_attributes") else [],
}
if len(argv) > 1 and meshes:
    if bpy.data.actions and armatures:
        arm = armatures[0]
        if arm.animation_data is None:
            arm.animation_data_create()
        if arm.animation_data.action is None:
            arm.animation_data.action = bpy.data.actions[0]
        end = int(round(arm.animation_data.action.frame_range[1]))
        info["evaluated_frame"] = end
        scene.frame_set(end)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    obj = meshes[0].evaluated_get(depsgraph)
    data = obj.to_mesh()
    world = numpy.array(obj.matrix_world)
    co = numpy.array([v.co[:] for v in data.vertices], dtype=float)
    co = co @ world[:3, :3].T + world[:3, 3]
    numpy.save(argv[1], co)
    obj.to_mesh_clear()
print("BLENDER_CHECK " + json.dumps(info))
