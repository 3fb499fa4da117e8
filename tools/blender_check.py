"""Import a glTF in Blender (headless, default import options) and report what it built.

    blender -b --factory-startup --python tools/blender_check.py -- FILE.glb OUT.npz \
        [--turn BONE ...] [--all-bones] [--end]

A manual check and the Blender half of ``benchmarks/gltf_consumers.py``, not
CI.  Prints one JSON line (prefixed ``BLENDER_CHECK``): armatures, bones
(names in order, parent of each, roots), meshes, vertex groups, materials
(and whether each one's Base Color comes from an image texture), images
(pixel size, so an image that did not decode shows as 0 x 0), UV layers,
actions and the frame range.  OUT.npz holds, in world coordinates (Blender
is Z up), the evaluated mesh at rest (``rest``), each bone's world head,
tail and X axis (``heads``, ``tails``, ``x_axes``), and with:

* ``--turn BONE`` (repeatable) or ``--all-bones`` (every bone with a
  parent): the evaluated mesh after turning that bone 45 degrees about its
  own X axis in pose mode (``turn:BONE``), the others at rest;
* ``--end``: the evaluated mesh at the last frame of the first action
  (``end``), with the frame in the JSON.

Debian's Blender 3.4 importer needs ``numpy.bool``, which numpy 1.24+
removed; the shim below restores it before the importer loads.
"""

import json
import math
import sys
import warnings

import numpy

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # numpy warns on the hasattr of its removed alias
    if not hasattr(numpy, "bool"):
        numpy.bool = bool  # shim for Debian's Blender glTF importer

import bpy
from mathutils import Quaternion

USAGE = ("usage: blender -b --factory-startup --python tools/blender_check.py -- FILE.glb "
         "OUT.npz [--turn BONE ...] [--all-bones] [--end]")


def parse(argv):
    files, turn, all_bones, end = [], [], False, False
    it = iter(argv)
    for a in it:
        if a == "--turn":
            turn.append(next(it, None))
        elif a == "--all-bones":
            all_bones = True
        elif a == "--end":
            end = True
        else:
            files.append(a)
    if len(files) != 2 or None in turn:
        raise SystemExit(USAGE)
    return files[0], files[1], turn, all_bones, end


def evaluated(obj) -> numpy.ndarray:
    """(V, 3) world positions of a mesh object after its modifiers (the armature's)."""
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    data = ev.to_mesh()
    co = numpy.empty(3 * len(data.vertices))
    data.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    world = numpy.array(ev.matrix_world)
    return co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]


def base_colour_textured(mat) -> bool:
    """Whether the material's Principled BSDF takes Base Color from an image texture node."""
    if not mat.use_nodes:
        return False
    for node in mat.node_tree.nodes:
        if node.type != "BSDF_PRINCIPLED":
            continue
        stack = [link.from_node for link in node.inputs["Base Color"].links]
        while stack:  # through colour-space, mix or vertex-colour nodes
            n = stack.pop()
            if n.type == "TEX_IMAGE" and n.image is not None:
                return True
            stack.extend(link.from_node for i in n.inputs for link in i.links)
    return False


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    path, out, turn, all_bones, end = parse(argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)  # the default options, as a user gets them

    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    scene = bpy.context.scene
    info = {
        "file": path, "blender": bpy.app.version_string, "armatures": len(armatures),
        "meshes": len(meshes), "vertices": [len(m.data.vertices) for m in meshes],
        "vertex_groups": [len(m.vertex_groups) for m in meshes],
        "armature_modifiers": [sum(mod.type == "ARMATURE" for mod in m.modifiers)
                               for m in meshes],
        "uv_layers": [len(m.data.uv_layers) for m in meshes],
        "material_slots": [len(m.material_slots) for m in meshes],
        "materials": [{"name": mat.name, "textured": base_colour_textured(mat)}
                      for mat in bpy.data.materials],
        "images": [{"name": im.name, "size": list(im.size), "packed": im.packed_file is not None}
                   for im in bpy.data.images],
        "actions": [a.name for a in bpy.data.actions],
        "frame_range": [scene.frame_start, scene.frame_end],
    }
    arrays = {}
    if armatures and meshes:
        arm, body = armatures[0], meshes[0]
        bones = arm.data.bones
        info["bones"] = [b.name for b in bones]
        info["bone_parents"] = [b.parent.name if b.parent else None for b in bones]
        info["roots"] = [b.name for b in bones if b.parent is None]
        mw = numpy.array(arm.matrix_world)
        heads = numpy.array([b.head_local[:] for b in bones], float)
        tails = numpy.array([b.tail_local[:] for b in bones], float)
        arrays["heads"] = heads @ mw[:3, :3].T + mw[:3, 3]
        arrays["tails"] = tails @ mw[:3, :3].T + mw[:3, 3]
        x_axes = numpy.array([numpy.array(b.matrix_local)[:3, 0] for b in bones], float)
        arrays["x_axes"] = x_axes @ mw[:3, :3].T  # what a turn about the bone's X turns about
        if arm.animation_data is not None and arm.animation_data.action is not None:
            arm.animation_data.action = None  # the rest pose, whatever the importer set
        for pb in arm.pose.bones:
            pb.rotation_mode = "QUATERNION"
            pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
            pb.location = (0.0, 0.0, 0.0)
        scene.frame_set(scene.frame_start)
        arrays["rest"] = evaluated(body)
        names = [b.name for b in bones if b.parent is not None] if all_bones else turn
        for name in names:
            pb = arm.pose.bones.get(name)
            if pb is None:
                info.setdefault("missing_bones", []).append(name)
                continue
            pb.rotation_quaternion = Quaternion((1.0, 0.0, 0.0), math.radians(45.0))
            arrays["turn:" + name] = evaluated(body)
            pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
        if end and bpy.data.actions:
            if arm.animation_data is None:
                arm.animation_data_create()
            arm.animation_data.action = bpy.data.actions[0]
            last = math.ceil(arm.animation_data.action.frame_range[1] - 1e-6)
            info["end_frame"] = last
            info["fps"] = scene.render.fps / scene.render.fps_base
            scene.frame_set(last)
            arrays["end"] = evaluated(body)
    elif meshes:
        arrays["rest"] = evaluated(meshes[0])
    numpy.savez(out, **arrays)
    print("BLENDER_CHECK " + json.dumps(info))


main()
