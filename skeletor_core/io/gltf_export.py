"""Export a rig as glTF 2.0: the user's model as it came, with an animator's skeleton.

What the file holds (checked with the Khronos glTF-Validator, Blender and
three.js in the tests and benchmarks):

* **the model as it came**: one skinned mesh with a primitive per primitive
  of the source (:mod:`skeletor_core.io.scene`), each with its own material;
  the file's own vertices, split along its UV and normal seams, with their
  normals, tangents, UVs and colours; materials, textures and samplers
  carried over, the images embedded with the bytes of the source.  Each file
  vertex has the skin weights of the welded vertex it became
  (:attr:`LoadedMesh.vertex_map`), so a seam never tears;
* **an animator's skeleton** (:mod:`skeletor_core.skeleton.armature`): the
  articulation joints by default, each bone's vertices bound to the joint at
  its head, rest rotations with +Y along the bone, full inverse bind
  matrices, one root (``skin.skeleton``) that no branch turns, with a joint
  per branch of the root and of each junction at its head, so that a drag
  turns one branch alone, names from the skeleton
  (:mod:`skeletor_core.skeleton.names`);
* **glTF's frame**: +Y up, the front facing +Z, whatever the source's
  :class:`~skeletor_core.types.Orientation`; the skinned mesh node has no
  transform (a viewer places a skinned mesh by its joints only);
* optionally a pose: baked into the rest pose (the mesh as the deformation
  the user chose gives it), or an animation from rest made of rotations,
  plus a translation of the root.

Application data rides along where glTF allows it: ``_PART`` (the mesh part
of each vertex, an application attribute) and ``extras["skeletor"]`` on the
scene and on each joint node (kind, part, skeleton joint), which
:func:`~skeletor_core.io.gltf_import.import_glb` reads back.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..colors import part_palette
from ..skeleton.armature import Armature, armature_matrices, build_armature, rest_frames
from ..types import Mesh, Orientation, Pose, Segmentation, Skeleton, SkinWeights
from .gltf_file import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, BufferBuilder, write_gltf
from .scene import DEFAULT_MATERIAL, Primitive, Scene, srgb_to_linear

__all__ = ["FORMAT", "GLTF_EXTENSIONS", "ExportSummary", "export_rig", "export_glb"]

#: Written in the scene's ``extras["skeletor"]["format"]``.
FORMAT = "skeletor-glb/2"
#: What the exporter writes: binary glTF, or glTF with its buffer beside it.
GLTF_EXTENSIONS = (".glb", ".gltf")
#: Keyframe spacing of an exported animation, degrees of the largest rotation.
_KEY_STEP_DEG = 10.0


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote, for the report and the status bar."""

    paths: tuple
    vertices: int
    primitives: int
    materials: int
    images: int
    joints: int
    animation_channels: dict

    def to_dict(self) -> dict:
        return {"paths": list(self.paths), "vertices": self.vertices,
                "primitives": self.primitives, "materials": self.materials,
                "images": self.images, "joints": self.joints,
                "animation_channels": dict(self.animation_channels)}


def _plain_scene(mesh: Mesh) -> tuple[Scene, np.ndarray]:
    """A one-primitive scene of a welded mesh (no look of its own)."""
    return Scene(primitives=(Primitive(positions=mesh.vertices, faces=mesh.faces),)), \
        np.arange(mesh.n_vertices, dtype=np.int64)


def _check_inputs(mesh, skeleton, weights, pose, posed_vertices, segmentation, animate, duration):
    from ..checks import check_pose, check_weights

    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
    if skeleton.n_joints == 0:
        raise ValueError("skeleton must have at least one joint")
    check_weights(weights, mesh.n_vertices, skeleton.n_joints)
    if animate and pose is None:
        raise ValueError("animate=True needs a pose")
    if pose is not None:
        check_pose(pose, skeleton.n_joints)
    if posed_vertices is not None:
        if pose is None or animate:
            raise ValueError("posed_vertices is only used to bake a pose (pose given, "
                             "animate=False)")
        posed_vertices = np.asarray(posed_vertices, dtype=np.float64)
        if posed_vertices.shape != mesh.vertices.shape or not np.all(np.isfinite(posed_vertices)):
            raise ValueError(f"posed_vertices must be finite with shape {mesh.vertices.shape}, "
                             f"got {posed_vertices.shape}")
    if segmentation is not None and len(segmentation.face_labels) != mesh.n_faces:
        raise ValueError(f"segmentation must label the mesh's {mesh.n_faces} faces, "
                         f"got {len(segmentation.face_labels)} labels")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    return posed_vertices


def export_rig(path, source, skeleton: Skeleton, weights: SkinWeights, *,
               orientation: Orientation | None = None,
               segmentation: Segmentation | None = None, pose: Pose | None = None,
               animate: bool = False, posed_vertices=None, keep_nodes: bool = False,
               part_colours: bool = False, duration: float = 1.0) -> ExportSummary:
    """Write a rigged model as ``.glb`` (or ``.gltf`` with a ``.bin`` beside it).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its extension (``.glb`` or ``.gltf``) picks the kind.
    source : LoadedMesh or Mesh
        The model: a :class:`~skeletor_core.io.mesh.LoadedMesh` exports the
        file's own look; a bare :class:`Mesh` is written with a neutral material.
    skeleton : Skeleton
        One tree (the pipeline joins a forest's trees); see
        :func:`~skeletor_core.skeleton.names.animator_skeleton`.
    weights : SkinWeights
        One row per welded mesh vertex, indices into ``skeleton``.
    orientation : Orientation, optional
        Which ways the source's up and front point; the export turns them to
        glTF's +Y and +Z.
    segmentation : Segmentation, optional
        The mesh parts, written as ``_PART`` and used by ``part_colours``.
    pose : Pose, optional
        Baked into the rest pose, or with ``animate`` written as an animation.
    animate : bool
        Write ``pose`` as an animation from rest over ``duration`` seconds.
    posed_vertices : (V, 3) float64, optional
        With a baked pose: the deformed welded mesh to write (the deformation
        the user chose) instead of linear blend skinning.
    keep_nodes : bool
        Keep the skeleton's bone nodes as joints (an articulation-only
        skeleton by default).
    part_colours : bool
        Write ``COLOR_0`` as a colour per part, instead of the file's colours.
    duration : float

    Returns
    -------
    ExportSummary

    Raises
    ------
    ValueError
        The path's extension is not one this writes, or shapes and values do
        not fit together (the message names the parameter).
    OSError
        The file cannot be written (nothing is left behind).
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in GLTF_EXTENSIONS:
        raise ValueError(f"{os.path.basename(path) or path}: the exporter writes "
                         f"{' or '.join(GLTF_EXTENSIONS)}, not {ext or '(no extension)'}")
    mesh = getattr(source, "mesh", source)
    scene = getattr(source, "scene", None)
    vertex_map = getattr(source, "vertex_map", None)
    from_gltf = scene is not None and bool(getattr(source, "mesh", None)) and \
        str(mesh.path or "").lower().endswith(GLTF_EXTENSIONS)
    if scene is None or vertex_map is None:
        scene, vertex_map = _plain_scene(mesh)
    posed_vertices = _check_inputs(mesh, skeleton, weights, pose, posed_vertices, segmentation,
                                   animate, duration)
    if len(vertex_map) != scene.n_vertices or (len(vertex_map) and (
            vertex_map.min() < 0 or vertex_map.max() >= mesh.n_vertices)):
        raise ValueError("source.vertex_map must map each file vertex to a mesh vertex")
    orientation = orientation or Orientation()
    if len(skeleton.roots) != 1:
        if pose is not None:
            # joining the trees re-roots some of them, which changes what each rotation turns
            raise ValueError("a pose needs a skeleton of one tree: rig through the pipeline "
                             "(skeletor_core.rig), which joins the trees first")
        from ..skeleton.rooting import join_roots

        skeleton, weights, _ = join_roots(skeleton, weights)
    armature = build_armature(skeleton, orientation, keep_nodes=keep_nodes)
    to_gltf = orientation.to_gltf()

    # -- where everything is at the file's rest pose (mesh coordinates, then glTF's)
    welded = mesh.vertices
    normal_turn = None
    heads, tails = armature.heads, armature.tails
    if pose is not None and not animate:
        from ..deform.pose import joint_transforms

        t = joint_transforms(skeleton, pose)
        if posed_vertices is None:
            from ..deform.lbs import linear_blend_skinning

            posed_vertices = linear_blend_skinning(mesh.vertices, skeleton, weights,
                                                   transforms=t)
        welded = posed_vertices
        normal_turn = _blended_rotations(weights, t[:, :, :3])
        world = armature_matrices(armature, skeleton, pose)
        heads = world[:, :3, 3]
        tail_t = t[armature.key]
        tails = np.einsum("kab,kb->ka", tail_t[:, :, :3], armature.tails) + tail_t[:, :, 3]
    frames = rest_frames(heads @ to_gltf.T, tails @ to_gltf.T, Orientation())
    heads_g = heads @ to_gltf.T

    weights_a = _armature_weights(armature, weights)
    vertex_part = _vertex_parts(mesh, segmentation) if segmentation is not None else None

    doc = {"asset": {"version": "2.0", "generator": "skeletor-studio"},
           "scene": 0, "scenes": [], "nodes": [], "meshes": [], "skins": []}
    blob = BufferBuilder(doc)
    materials = [dict(m) for m in scene.materials]
    default_material = None
    prims = []
    n_out = armature.n_joints
    joint_dtype = np.uint8 if n_out <= 256 else np.uint16
    offsets = scene.offsets
    smooth_normals = None
    for pi, prim in enumerate(scene.primitives):
        rows = vertex_map[offsets[pi]:offsets[pi + 1]]
        positions = welded[rows] if normal_turn is not None else prim.positions
        normals = prim.normals
        if normals is None:
            if smooth_normals is None:
                smooth_normals = _vertex_normals(welded, mesh.faces)
            normals = smooth_normals[rows]
        elif normal_turn is not None:
            normals = np.einsum("nab,nb->na", normal_turn[rows], normals)
        attrs = {"POSITION": blob.accessor((positions @ to_gltf.T).astype(np.float32), "VEC3",
                                           ARRAY_BUFFER, bounds=True),
                 "NORMAL": blob.accessor(_unit32(normals @ to_gltf.T), "VEC3", ARRAY_BUFFER)}
        if prim.tangents is not None:
            xyz = prim.tangents[:, :3]
            if normal_turn is not None:
                xyz = np.einsum("nab,nb->na", normal_turn[rows], xyz)
            tangent = np.concatenate([_unit32(xyz @ to_gltf.T).astype(np.float64),
                                      np.where(prim.tangents[:, 3:4] < 0, -1.0, 1.0)], axis=1)
            attrs["TANGENT"] = blob.accessor(tangent.astype(np.float32), "VEC4", ARRAY_BUFFER)
        for k, uv in enumerate(prim.uvs):
            attrs[f"TEXCOORD_{k}"] = blob.accessor(uv.astype(np.float32), "VEC2", ARRAY_BUFFER)
        if part_colours and vertex_part is not None:
            n_parts = max(int(segmentation.count), 1)
            colours = srgb_to_linear(part_palette(n_parts))[vertex_part[rows]]
            attrs["COLOR_0"] = blob.accessor(colours.astype(np.float32), "VEC3", ARRAY_BUFFER)
        elif prim.colours is not None:
            attrs["COLOR_0"] = blob.accessor(np.clip(prim.colours, 0, 1).astype(np.float32),
                                             "VEC4", ARRAY_BUFFER)
        attrs["JOINTS_0"] = blob.accessor(weights_a.joints[rows].astype(joint_dtype), "VEC4",
                                          ARRAY_BUFFER)
        attrs["WEIGHTS_0"] = blob.accessor(_normalised_float32(weights_a.weights[rows]), "VEC4",
                                           ARRAY_BUFFER)
        if vertex_part is not None:
            # glTF allows application attributes whose name starts with "_"
            attrs["_PART"] = blob.accessor(vertex_part[rows].astype(np.float32), "SCALAR",
                                           ARRAY_BUFFER)
        n = prim.n_vertices
        index_dtype = np.uint16 if n < 65535 else np.uint32
        entry = {"attributes": attrs, "mode": 4,
                 "indices": blob.accessor(prim.faces.reshape(-1).astype(index_dtype), "SCALAR",
                                          ELEMENT_ARRAY_BUFFER, bounds=True)}
        material = prim.material
        if material is None and not from_gltf:
            if default_material is None:
                materials.append(dict(DEFAULT_MATERIAL))
                default_material = len(materials) - 1
            material = default_material
        if material is not None:
            entry["material"] = int(material)
        prims.append(entry)
    name = _mesh_name(mesh)
    doc["meshes"].append({"name": name, "primitives": prims})
    if materials:
        doc["materials"] = materials
    if scene.textures:
        doc["textures"] = [dict(t) for t in scene.textures]
    if scene.samplers:
        doc["samplers"] = [dict(s) for s in scene.samplers]
    if scene.images:
        doc["images"] = []
        for im in scene.images:
            entry = {"bufferView": blob.view(im.data), "mimeType": im.mime_type}
            if im.name:
                entry["name"] = str(im.name)
            doc["images"].append(entry)
    if scene.extensions_used:
        doc["extensionsUsed"] = list(scene.extensions_used)

    # -- joints: nodes 0..K-1 (root 0), then the skinned mesh node
    rest = np.tile(np.eye(4), (n_out, 1, 1))
    rest[:, :3, :3] = frames
    rest[:, :3, 3] = heads_g
    trans, rots = _local_trs(rest, armature.parents)
    quats = _quaternions(rots)
    for k in range(n_out):
        node = {"name": armature.names[k],
                "translation": [float(x) for x in trans[k]],
                "rotation": [float(x) for x in quats[k]],
                "extras": {"skeletor": {"kind": armature.kinds[k],
                                        "part": int(skeleton.parts[armature.joints[k]]),
                                        "joint": int(armature.joints[k])}}}
        kids = armature.children(k)
        if len(kids):
            node["children"] = [int(c) for c in kids]
        doc["nodes"].append(node)
    ibm = np.linalg.inv(rest)
    doc["skins"].append({"name": "skeleton", "skeleton": 0, "joints": list(range(n_out)),
                         "inverseBindMatrices": blob.accessor(
                             np.ascontiguousarray(ibm.transpose(0, 2, 1)).astype(np.float32),
                             "MAT4")})
    mesh_node = len(doc["nodes"])
    doc["nodes"].append({"name": name, "mesh": 0, "skin": 0})
    channels = {"rotation": 0, "translation": 0}
    if animate:
        channels = _add_animation(doc, blob, armature, skeleton, pose, to_gltf, rest, duration)
    doc["scenes"].append({"name": "rig", "nodes": [0, mesh_node], "extras": {"skeletor": {
        "format": FORMAT, "keep_nodes": bool(keep_nodes), "joints": int(n_out),
        "orientation": orientation.to_dict(),
        "pose": "none" if pose is None else ("animation" if animate else "baked")}}})
    paths = write_gltf(path, doc, bytes(blob.data))
    return ExportSummary(paths=tuple(paths), vertices=int(scene.n_vertices),
                         primitives=len(prims), materials=len(materials),
                         images=len(scene.images), joints=int(n_out),
                         animation_channels=channels)


def export_glb(path, mesh, skeleton, weights, **options) -> ExportSummary:
    """:func:`export_rig` under the name of the earlier API (``mesh`` may be a LoadedMesh)."""
    options.pop("articulation_only", None)
    return export_rig(path, mesh, skeleton, weights, **options)


def _armature_weights(armature: Armature, weights: SkinWeights) -> SkinWeights:
    from ..skeleton.armature import armature_weights

    return armature_weights(armature, weights)


def _blended_rotations(weights: SkinWeights, rotations: np.ndarray) -> np.ndarray:
    """(V, 3, 3): each vertex's weighted mean of its joints' rotations, made a rotation."""
    m = np.einsum("vk,vkab->vab", weights.weights, rotations[weights.joints])
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, 2] *= d[:, None]
    return u @ vt


def _vertex_parts(mesh: Mesh, segmentation: Segmentation) -> np.ndarray:
    """(V,) int64: the part most of each vertex's faces carry (ties: the smaller)."""
    from scipy.sparse import coo_matrix

    labels = np.repeat(segmentation.face_labels, 3)
    counts = coo_matrix((np.ones(labels.size), (mesh.faces.ravel(), labels)),
                        shape=(mesh.n_vertices, max(int(segmentation.count), 1))).toarray()
    return np.argmax(counts, axis=1).astype(np.int64)


def _unit32(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    length = np.linalg.norm(v, axis=1, keepdims=True)
    v = np.where(length > 1e-12, v / np.where(length > 1e-12, length, 1.0), [0.0, 0.0, 1.0])
    return v.astype(np.float32)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted normals; a vertex whose faces cancel takes one face's normal."""
    m = Mesh(vertices, faces)
    n = np.array(m.vertex_normals)
    bad = np.linalg.norm(n, axis=1) < 1e-12
    if bad.any():
        fallback = np.zeros_like(n)
        fallback[faces[::-1].ravel()] = np.repeat(m.face_normals[::-1], 3, axis=0)
        n[bad] = fallback[bad]
    return n


def _normalised_float32(w: np.ndarray) -> np.ndarray:
    """Rows of ``w`` (largest first) as float32 summing to 1 as the validator adds them.

    The validator sums a vertex's weights one by one in float32 and allows
    ``2e-7`` per non-zero weight; the rounding residual goes into the largest
    weight until the float32 sum is exactly 1.
    """
    out = (w / w.sum(axis=1, keepdims=True)).astype(np.float32)
    one = np.float32(1.0)
    for _ in range(4):
        total = ((out[:, 0] + out[:, 1]) + out[:, 2]) + out[:, 3]
        residual = one - total
        if not residual.any():
            break
        out[:, 0] += residual
    return out


def _local_trs(world: np.ndarray, parents: np.ndarray):
    """Local translation (K, 3) and rotation (K, 3, 3) of nodes with world matrices (K, 4, 4)."""
    local = world.copy()
    has = parents >= 0
    local[has] = np.linalg.inv(world[parents[has]]) @ world[has]
    return local[..., :3, 3], local[..., :3, :3]


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (x, y, z, w), w >= 0, of rotation matrices."""
    from scipy.spatial.transform import Rotation

    shape = rot.shape[:-2]
    u, _, vt = np.linalg.svd(rot.reshape(-1, 3, 3))
    q = Rotation.from_matrix(u @ vt).as_quat()
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(shape + (4,))


def _mesh_name(mesh: Mesh) -> str:
    if mesh.path:
        return os.path.splitext(os.path.basename(mesh.path))[0] or "mesh"
    return "mesh"


def _add_animation(doc, blob, armature, skeleton, pose, to_gltf, rest, duration) -> dict:
    """Keyframes from rest to ``pose``: rotation channels, and the translations that need one.

    Each key scales every joint rotation of the pose by the same fraction of its
    angle, so bones keep their lengths between keys.  A pose that turns each
    armature bone rigidly (drags do) needs a translation only at the root.
    """
    from scipy.spatial.transform import Rotation

    rotvec = Rotation.from_matrix(pose.rotations).as_rotvec()
    max_angle = float(np.degrees(np.linalg.norm(rotvec, axis=1).max()))
    if max_angle <= 1e-9:
        return {"rotation": 0, "translation": 0}
    n_keys = max(2, 1 + math.ceil(max_angle / _KEY_STEP_DEG))
    fractions = np.linspace(0.0, 1.0, n_keys)
    g = np.eye(4)
    g[:3, :3] = to_gltf
    g_inv = g.T.copy()
    trans = np.empty((n_keys, armature.n_joints, 3))
    rots = np.empty((n_keys, armature.n_joints, 3, 3))
    for i, f in enumerate(fractions):
        key_pose = Pose(Rotation.from_rotvec(rotvec * f).as_matrix())
        # the joint's transform in mesh coordinates, carried into glTF's frame
        moved = armature_matrices(armature, skeleton, key_pose) @ np.linalg.inv(
            armature.rest_matrices)
        world = g @ moved @ g_inv @ rest
        trans[i], rots[i] = _local_trs(world, armature.parents)
    quats = _quaternions(rots)
    for i in range(1, n_keys):  # the short way between keys
        flip = np.einsum("kc,kc->k", quats[i], quats[i - 1]) < 0
        quats[i, flip] *= -1.0
    scale = max(1.0, float(np.abs(rest[:, :3, 3]).max()))
    turned = np.flatnonzero(np.abs(quats - quats[0]).max(axis=(0, 2)) > 1e-7)
    moved = np.flatnonzero(np.abs(trans - trans[0]).max(axis=(0, 2)) > 1e-6 * scale)
    if len(turned) == 0 and len(moved) == 0:
        return {"rotation": 0, "translation": 0}
    times = blob.accessor((fractions * duration).astype(np.float32), "SCALAR", bounds=True)
    anim = {"name": "pose", "samplers": [], "channels": []}
    for k in turned:
        q = quats[:, k].astype(np.float32)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        anim["samplers"].append({"input": times, "output": blob.accessor(q, "VEC4"),
                                 "interpolation": "LINEAR"})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                 "target": {"node": int(k), "path": "rotation"}})
    for k in moved:
        anim["samplers"].append({"input": times, "output": blob.accessor(
            trans[:, k].astype(np.float32), "VEC3"), "interpolation": "LINEAR"})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                 "target": {"node": int(k), "path": "translation"}})
    doc["animations"] = [anim]
    return {"rotation": int(len(turned)), "translation": int(len(moved))}
