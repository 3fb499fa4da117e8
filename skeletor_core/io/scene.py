"""The model as the file has it: primitives with their normals, UVs, colours and materials.

The pipeline rigs a welded, cleaned :class:`~skeletor_core.types.Mesh`
(:mod:`skeletor_core.io.mesh`), but the user's model is more than that: its
vertices are split along UV and normal seams, its faces carry materials and
its materials textures.  :func:`read_scene` reads that look, and the export
writes it back, each file vertex with the skin weights of the welded vertex
it became (:attr:`LoadedMesh.vertex_map`).

Materials are kept as glTF 2.0 material objects (a ``dict`` of the glTF
JSON schema, texture indices into :attr:`Scene.textures`): a glTF source's
own materials are carried over as they are, and an OBJ's MTL (``Kd``, ``d``,
``map_Kd``, ``map_Bump``/``norm``, ``Ke``/``map_Ke``) and a PLY's vertex
colours are translated into one.  Images keep the bytes of the file.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

import numpy as np

from ..errors import GltfError, MeshLoadError
from ..geometry.polylines import unit
from ..params import INPUT
from .files import is_index, is_regular_file, short_repr

__all__ = ["Primitive", "SourceImage", "Scene", "read_scene", "DEFAULT_MATERIAL",
           "srgb_to_linear"]

#: The material of a model whose file has none (glTF's own default is fully metallic).
DEFAULT_MATERIAL = {"name": "default", "doubleSided": False, "pbrMetallicRoughness": {
    "baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8}}

#: Extensions of materials and textures that are carried over from a glTF source.
_KEPT_EXTENSION = re.compile(r"^(KHR_materials_\w+|KHR_texture_transform|KHR_texture_basisu|"
                             r"EXT_texture_webp|EXT_texture_avif)$")


@dataclass(frozen=True, eq=False)
class Primitive:
    """One triangle list with one material, as the file has it.

    Parameters
    ----------
    positions : (N, 3) float64
        Where a viewer shows each vertex: node transforms applied, and a
        skinned mesh placed by its joints at rest (glTF ignores the skinned
        mesh node's own transform).
    faces : (M, 3) int64
        Indices into ``positions``.
    normals : (N, 3) float64 or None
        The file's unit normals, in the same frame as ``positions``.
    tangents : (N, 4) float64 or None
        glTF ``TANGENT`` (xyz and handedness w).
    uvs : tuple of (N, 2) float64
        ``TEXCOORD_0``, ``TEXCOORD_1``... with glTF's origin (top-left).
    colours : (N, 4) float64 or None
        Linear RGBA vertex colours (``COLOR_0``).
    material : int or None
        Index into :attr:`Scene.materials`.
    name : str
    node : int
        The glTF node it came from (``-1`` for other formats).
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    tangents: np.ndarray | None = None
    uvs: tuple = ()
    colours: np.ndarray | None = None
    material: int | None = None
    name: str = ""
    node: int = -1

    @property
    def n_vertices(self) -> int:
        return len(self.positions)


@dataclass(frozen=True, eq=False)
class SourceImage:
    """An image exactly as the file holds it (encoded bytes)."""

    data: bytes
    mime_type: str
    name: str | None = None


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything of a model's look.

    Attributes
    ----------
    primitives : tuple of Primitive
    materials : tuple of dict
        glTF material objects; texture references index :attr:`textures`.
    textures, samplers : tuple of dict
        glTF texture and sampler objects; a texture's ``source`` indexes
        :attr:`images`.
    images : tuple of SourceImage
    extensions_used : tuple of str
        The glTF extensions the materials and textures use.
    """

    primitives: tuple
    materials: tuple = ()
    textures: tuple = ()
    samplers: tuple = ()
    images: tuple = ()
    extensions_used: tuple = ()

    @property
    def n_vertices(self) -> int:
        return sum(p.n_vertices for p in self.primitives)

    @property
    def offsets(self) -> np.ndarray:
        """(P + 1,) int64: where each primitive's vertices start in the concatenation."""
        return np.concatenate([[0], np.cumsum([p.n_vertices for p in self.primitives])]) \
            .astype(np.int64)

    def positions(self) -> np.ndarray:
        """(N, 3): every primitive's positions, concatenated."""
        return np.concatenate([p.positions for p in self.primitives]).reshape(-1, 3)

    def faces(self) -> np.ndarray:
        """(M, 3): every primitive's faces, as indices into :meth:`positions`."""
        return np.concatenate([p.faces + o for p, o in zip(self.primitives, self.offsets)]) \
            .reshape(-1, 3).astype(np.int64)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB components in 0..1 to linear ones (glTF colours are linear)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def read_scene(path: str, name: str, ext: str) -> tuple[Scene, list]:
    """Read a mesh file's primitives and look; ``(scene, notes)``.

    Raises
    ------
    MeshLoadError
        The file cannot be read, holds a point cloud or no triangle mesh.
    """
    if ext in (".glb", ".gltf"):
        try:
            return _read_gltf_scene(path, name)
        except GltfError as exc:
            raise MeshLoadError(str(exc)) from None
    return _read_trimesh_scene(path, name, ext)


# --------------------------------------------------------------------------- glTF


def _node_matrix(node: dict) -> np.ndarray:
    m = node.get("matrix")
    if isinstance(m, list) and len(m) == 16:
        return np.asarray(m, dtype=np.float64).reshape(4, 4).T
    t = np.asarray(node.get("translation", [0.0, 0.0, 0.0]), dtype=np.float64)
    q = np.asarray(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)
    s = np.asarray(node.get("scale", [1.0, 1.0, 1.0]), dtype=np.float64)
    if t.shape != (3,) or q.shape != (4,) or s.shape != (3,):
        raise GltfError("a node has a malformed translation, rotation or scale")
    return trs_matrix(t, q, s)


def trs_matrix(t, q, s) -> np.ndarray:
    """4x4 matrix of a glTF translation, rotation quaternion (x, y, z, w) and scale."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q)
    x, y, z, w = q / n if n > 0 else (0.0, 0.0, 0.0, 1.0)
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = rot * np.asarray(s, dtype=np.float64)[None, :]
    m[:3, 3] = t
    return m


def _entries(value, name: str, where: str) -> list:
    """A glTF array field that may be absent (``[]``), else it must be an array."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise GltfError(f"{name}: {where} must be an array, got {short_repr(value)}")
    return value


def node_world_matrices(doc) -> tuple[np.ndarray, np.ndarray]:
    """World matrix (N, 4, 4) and parent (N,) of every node at its default (rest) transform."""
    nodes = doc.list("nodes")
    n = len(nodes)
    parent = np.full(n, -1, dtype=np.int64)
    for i, node in enumerate(nodes):
        if not isinstance(node, dict):
            raise GltfError(f"{doc.name}: node {i} is not an object")
        for c in _entries(node.get("children"), doc.name, f"node {i}'s 'children'"):
            if not is_index(c, n) or c == i \
                    or parent[c] >= 0:
                raise GltfError(f"{doc.name}: node {i} has an invalid child {c!r}")
            parent[c] = i
    try:
        local = np.array([_node_matrix(node) for node in nodes]).reshape(n, 4, 4)
    except (GltfError, ValueError, TypeError, OverflowError):
        raise GltfError(f"{doc.name}: a node has a malformed transform") from None
    if not np.all(np.isfinite(local)):
        raise GltfError(f"{doc.name}: a node transform holds NaN or infinite values")
    world = np.empty_like(local)
    done = np.zeros(n, bool)
    for i in range(n):
        chain, k = [], i
        while k >= 0 and not done[k]:
            chain.append(k)
            k = int(parent[k])
            if len(chain) > n:
                raise GltfError(f"{doc.name}: the node hierarchy has a cycle")
        for c in reversed(chain):
            p = int(parent[c])
            world[c] = world[p] @ local[c] if p >= 0 else local[c]
            done[c] = True
    return world, parent


def _scene_nodes(doc) -> list:
    """Nodes of the default scene, parents before children; every root when there is none."""
    nodes = doc.list("nodes")
    scenes = doc.list("scenes")
    index = doc.json.get("scene", 0 if scenes else None)
    if scenes and isinstance(index, int) and 0 <= index < len(scenes):
        if not isinstance(scenes[index], dict):
            raise GltfError(f"{doc.name}: scene {index} is not an object")
        roots = _entries(scenes[index].get("nodes"), doc.name, f"scene {index}'s 'nodes'")
    else:
        children = {c for n in nodes if isinstance(n, dict)
                    for c in (n.get("children") if isinstance(n.get("children"), list) else [])
                    if isinstance(c, int)}
        roots = [i for i in range(len(nodes)) if i not in children]
    out, stack, seen = [], list(reversed(roots)), set()
    while stack:
        i = stack.pop()
        if not is_index(i, len(nodes)) or i in seen:
            continue
        seen.add(i)
        out.append(i)
        stack.extend(reversed(nodes[i].get("children", []) or []))
    return out


def _check_instancing(doc, nodes: list) -> None:
    """Refuse a scene that places more vertices than the file could justify, before any is
    placed: the nodes copy their mesh each, so a file of a few megabytes can ask for
    billions (``params.InputParams.instance_factor`` and ``instanced_floor``).  Malformed
    entries are skipped here (the reader names them)."""
    meshes = doc.list("meshes")
    accessors = doc.list("accessors")

    def count(a):
        if not is_index(a, len(accessors)) \
                or not isinstance(accessors[a], dict):
            return 0
        c = accessors[a].get("count")
        return c if isinstance(c, int) and not isinstance(c, bool) and c > 0 else 0

    views = doc.list("bufferViews")

    def held(a):
        """The vertices accessor ``a``'s buffer view can hold (its view, None without one):
        a position takes at least 4 bytes (KHR_mesh_quantization's aligned bytes), and
        accessors sharing a view hold its vertices once."""
        v = accessors[a].get("bufferView") if count(a) else None
        if not is_index(v, len(views)) \
                or not isinstance(views[v], dict):
            return None, 0
        size = views[v].get("byteLength")
        size = size if isinstance(size, int) and not isinstance(size, bool) and size > 0 else 0
        return v, min(count(a), size // 4)

    placed, stored = 0, {}
    for ni in nodes:
        m = doc.list("nodes")[ni].get("mesh")
        if not is_index(m, len(meshes)) \
                or not isinstance(meshes[m], dict):
            continue
        prims = meshes[m].get("primitives")
        for prim in prims if isinstance(prims, list) else []:
            attrs = prim.get("attributes") if isinstance(prim, dict) else None
            a = attrs.get("POSITION") if isinstance(attrs, dict) else None
            placed += count(a)
            v, n = held(a)
            if v is not None:  # zeros without a view store nothing
                stored[v] = max(stored.get(v, 0), n)
    factor, floor = INPUT.instance_factor, INPUT.instanced_floor
    limit = max(factor * sum(stored.values()), floor)
    if placed > limit:
        raise GltfError(f"{doc.name}: its nodes place {placed} vertices from the "
                        f"{sum(stored.values())} the file stores, more than the "
                        f"{factor} copies (or {floor} vertices) the loader "
                        "takes; export the character as one mesh")


def _triangles(mode: int, indices: np.ndarray) -> np.ndarray | None:
    if mode == 4:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    if mode == 5 and len(indices) >= 3:  # strip: alternate the winding
        k = np.arange(len(indices) - 2)
        tri = np.stack([indices[k], indices[k + 1], indices[k + 2]], axis=1)
        odd = k % 2 == 1
        tri[odd] = tri[odd][:, [1, 0, 2]]
        return tri
    if mode == 6 and len(indices) >= 3:  # fan
        k = np.arange(1, len(indices) - 1)
        return np.stack([np.full(len(k), indices[0]), indices[k], indices[k + 1]], axis=1)
    return None


def _inverse(a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) inverses; a singular matrix (a node scaled to 0 flattens its mesh) gives
    the identity, so its normals stay as the file has them."""
    det = np.linalg.det(a)
    ok = np.flatnonzero(np.isfinite(det) & (det != 0))
    out = np.broadcast_to(np.eye(3), a.shape).copy()
    if len(ok):
        with np.errstate(all="ignore"):
            inv = np.linalg.inv(a[ok])
        fine = np.isfinite(inv).all(axis=(1, 2))
        out[ok[fine]] = inv[fine]
    return out


def skin_matrices(doc, skin_index: int, world: np.ndarray) -> np.ndarray:
    """(J, 4, 4): each joint's world matrix times its inverse bind matrix."""
    skin = doc.item("skins", skin_index, "skin")
    joints = _entries(skin.get("joints"), doc.name, f"skin {skin_index}'s 'joints'")
    n_nodes = len(world)
    if not joints or any(not is_index(j, n_nodes)
                         for j in joints):
        raise GltfError(f"{doc.name}: skin {skin_index} names a joint node that does not exist")
    if skin.get("inverseBindMatrices") is not None:
        ibm = doc.accessor(skin["inverseBindMatrices"])
        if ibm.shape[1] != 16:
            raise GltfError(f"{doc.name}: skin {skin_index}'s inverse bind matrices must be "
                            "MAT4")
        ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)
        if len(ibm) != len(joints):
            raise GltfError(f"{doc.name}: skin {skin_index} has {len(joints)} joints but "
                            f"{len(ibm)} inverse bind matrices")
    else:
        ibm = np.tile(np.eye(4), (len(joints), 1, 1))
    return world[np.asarray(joints)] @ ibm


def skin_attributes(doc, attrs: dict, n: int, n_joints: int, where: str):
    """JOINTS_k / WEIGHTS_k of a primitive as (n, 4k) arrays; weights of bad joints dropped."""
    js, ws = [], []
    k = 0
    while f"JOINTS_{k}" in attrs and f"WEIGHTS_{k}" in attrs:
        j = doc.accessor(attrs[f"JOINTS_{k}"])
        w = doc.accessor(attrs[f"WEIGHTS_{k}"])
        if j.dtype.kind != "i":
            raise GltfError(f"{doc.name}: {where}: JOINTS_{k} must hold unnormalised unsigned "
                            "bytes or shorts (joint indices), not fractions")
        if j.shape != (n, 4) or w.shape != (n, 4):
            raise GltfError(f"{doc.name}: {where}: JOINTS_{k}/WEIGHTS_{k} must be VEC4 with one "
                            "element per vertex")
        js.append(j)
        ws.append(w)
        k += 1
    if not js:
        return None, None
    j = np.concatenate(js, axis=1)
    w = np.concatenate(ws, axis=1)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise GltfError(f"{doc.name}: {where}: WEIGHTS holds negative or non-finite values")
    bad = (j < 0) | (j >= n_joints)
    w = np.where(bad, 0.0, w)
    return np.where(bad, 0, j), w


def _read_gltf_scene(path: str, name: str) -> tuple[Scene, list]:
    from .gltf_file import read_gltf

    doc = read_gltf(path)
    notes = []
    used = {e for e in doc.list("extensionsUsed") if isinstance(e, str)}
    required = {e for e in doc.list("extensionsRequired") if isinstance(e, str)}
    for ext in sorted(required & {"KHR_draco_mesh_compression", "EXT_meshopt_compression"}):
        raise GltfError(f"{name}: the meshes are compressed with {ext}, which is not "
                        "supported; save the file without mesh compression")
    world, _ = node_world_matrices(doc)
    primitives = []
    skins_seen = set()
    morphs = False
    nodes = _scene_nodes(doc)
    _check_instancing(doc, nodes)
    for ni in nodes:
        node = doc.list("nodes")[ni]
        if node.get("mesh") is None:
            continue
        mesh = doc.item("meshes", node["mesh"], "mesh")
        skin_index = node.get("skin")
        skinning = None
        if skin_index is not None:
            skinning = skin_matrices(doc, skin_index, world)
            skins_seen.add(skin_index)
        for pi, prim in enumerate(_entries(mesh.get("primitives"), name,
                                           f"mesh {node['mesh']}'s 'primitives'")):
            where = f"mesh {node['mesh']} primitive {pi}"
            if not isinstance(prim, dict) or not isinstance(prim.get("attributes"), dict):
                raise GltfError(f"{name}: {where} is malformed")
            attrs = prim["attributes"]
            if attrs.get("POSITION") is None:
                continue
            mode = prim.get("mode", 4)
            v = doc.accessor(attrs["POSITION"])
            if v.shape[1] != 3:
                raise GltfError(f"{name}: {where}: POSITION must be VEC3")
            n = len(v)
            idx = (doc.accessor(prim["indices"]).ravel() if prim.get("indices") is not None
                   else np.arange(n, dtype=np.int64))
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise GltfError(f"{name}: {where}: indices refer to missing vertices")
            faces = _triangles(mode, idx)
            if faces is None:
                notes.append(f"skipped {where}: points or lines, not triangles")
                continue
            morphs = morphs or bool(prim.get("targets"))
            normals = doc.accessor(attrs["NORMAL"]) if attrs.get("NORMAL") is not None else None
            tangents = doc.accessor(attrs["TANGENT"]) if attrs.get("TANGENT") is not None \
                else None
            uvs, k = [], 0
            while attrs.get(f"TEXCOORD_{k}") is not None:
                uvs.append(doc.accessor(attrs[f"TEXCOORD_{k}"])[:, :2])
                k += 1
            colours = None
            if attrs.get("COLOR_0") is not None:
                c = doc.accessor(attrs["COLOR_0"])
                colours = np.concatenate([c, np.ones((len(c), 1))], axis=1) if c.shape[1] == 3 \
                    else c[:, :4]
            for arr, what, widths in ((normals, "NORMAL", (3,)), (tangents, "TANGENT", (3, 4)),
                                      (colours, "COLOR_0", (4,)),
                                      *((u, f"TEXCOORD_{i}", (2,)) for i, u in enumerate(uvs))):
                if arr is not None and len(arr) != n:
                    raise GltfError(f"{name}: {where}: {what} has {len(arr)} elements, "
                                    f"POSITION {n}")
                if arr is not None and arr.shape[1] not in widths:
                    kinds = {"COLOR_0": "VEC3 or VEC4", "NORMAL": "VEC3", "TANGENT": "VEC4"}
                    raise GltfError(f"{name}: {where}: {what} must be "
                                    f"{kinds.get(what, 'VEC2')}")
            if skinning is not None:
                j, w = skin_attributes(doc, attrs, n, len(skinning), where)
                if j is None:
                    m = np.broadcast_to(world[ni], (n, 4, 4))
                else:
                    total = w.sum(axis=1, keepdims=True)
                    w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
                    m = np.einsum("nk,nkab->nab", w, skinning[j])
                    m[total[:, 0] <= 0] = world[ni]
            else:
                m = np.broadcast_to(world[ni], (n, 4, 4))
            positions = np.einsum("nab,nb->na", m[:, :3, :3], v) + m[:, :3, 3]
            if normals is not None:
                normals = unit(np.einsum("nba,nb->na", _inverse(m[:, :3, :3]), normals))
            if tangents is not None:
                xyz = unit(np.einsum("nab,nb->na", m[:, :3, :3], tangents[:, :3]))
                tangents = np.concatenate([xyz, tangents[:, 3:4] if tangents.shape[1] > 3
                                           else np.ones((n, 1))], axis=1)
            if np.linalg.det(m[0, :3, :3]) < 0:  # a mirroring transform flips the winding
                faces = faces[:, [0, 2, 1]]
            material = prim.get("material")
            if material is not None:
                doc.item("materials", material, "material")
            primitives.append(Primitive(
                positions=positions, faces=faces.astype(np.int64), normals=normals,
                tangents=tangents, uvs=tuple(uvs), colours=colours, material=material,
                name=str(mesh.get("name") or node.get("name") or f"mesh{node['mesh']}"),
                node=int(ni)))
    if not primitives:
        raise GltfError(f"{name}: the file holds no triangle mesh")
    if skins_seen or doc.list("animations"):
        n_joints = sum(len(doc.item("skins", s).get("joints") or []) for s in skins_seen)
        notes.append(f"the file's own rig ({len(skins_seen)} skin, {n_joints} joints, "
                     f"{len(doc.list('animations'))} animations) is replaced by the new rig")
    if morphs:
        notes.append("morph targets are not kept")
    images = []
    for i in range(len(doc.list("images"))):
        data, mime = doc.image_bytes(i)
        images.append(SourceImage(data, mime, doc.list("images")[i].get("name")))
    kept = tuple(sorted(e for e in used if _KEPT_EXTENSION.match(str(e))))
    dropped = sorted(str(e) for e in used if not _KEPT_EXTENSION.match(str(e))
                     and e != "KHR_mesh_quantization")
    if dropped:
        notes.append(f"glTF extensions not carried over: {', '.join(dropped)}")
    for key, what in (("materials", "material"), ("textures", "texture"),
                      ("samplers", "sampler")):
        for i, entry in enumerate(doc.list(key)):
            if not isinstance(entry, dict):  # carried to the export as they are
                raise GltfError(f"{name}: {what} {i} is not an object")
    return Scene(primitives=tuple(primitives), materials=tuple(doc.list("materials")),
                 textures=tuple(doc.list("textures")), samplers=tuple(doc.list("samplers")),
                 images=tuple(images), extensions_used=kept), notes


# --------------------------------------------------------------------------- OBJ, PLY, STL, OFF


def _read_trimesh_scene(path: str, name: str, ext: str) -> tuple[Scene, list]:
    import trimesh

    with open(path, "rb") as fh:
        head = fh.read()
    has_uv = ext == ".obj" and re.search(rb"^\s*vt\s", head, re.M) is not None
    try:
        # OBJ: keep the file's vertex order where nothing splits it (no UVs); with UVs,
        # trimesh's ordered loader loses them, so vertices come split at the seams
        kwargs = {"maintain_order": not has_uv} if ext == ".obj" else {}
        loaded = trimesh.load(path, process=False, force=None, resolver=_regular_files(path),
                              **kwargs)
    except OSError as exc:
        raise MeshLoadError(f"{name}: cannot read the file ({exc.strerror or exc})") from None
    except Exception:  # noqa: BLE001 (trimesh raises many kinds for bad files)
        fmt = ext[1:].upper()
        if ext == ".obj":
            from .mesh import obj_index_out_of_range

            where = obj_index_out_of_range(head)
            if where is not None:
                raise MeshLoadError(f"{name}: {where}") from None
        raise MeshLoadError(f"{name}: cannot read the file as {fmt}: it is damaged or not "
                            f"a valid {fmt} file") from None
    if isinstance(loaded, trimesh.PointCloud):
        raise MeshLoadError(f"{name}: the file holds a point cloud, not a mesh with faces")
    if isinstance(loaded, trimesh.Trimesh):
        parts = [(loaded, np.eye(4))]
    elif isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if isinstance(geom, trimesh.Trimesh):
                parts.append((geom, np.asarray(transform, dtype=np.float64)))
        if not parts:
            if any(isinstance(g, trimesh.PointCloud) for g in loaded.geometry.values()):
                raise MeshLoadError(f"{name}: the file holds a point cloud, not a mesh with faces")
            raise MeshLoadError(f"{name}: the file holds no mesh (empty or unreadable)")
    else:
        raise MeshLoadError(f"{name}: the file holds {type(loaded).__name__}, not a triangle mesh")

    notes = []
    mtl = _obj_materials(path, head, notes) if ext == ".obj" else {}
    materials, textures, images, by_name = [], [], [], {}
    primitives = []
    for geom, transform in parts:
        try:
            v = np.asarray(geom.vertices, dtype=np.float64)
            f = np.asarray(geom.faces, dtype=np.int64)
        except (TypeError, ValueError):
            v = f = np.zeros(0)
        if v.ndim != 2 or v.shape[1:] != (3,) or (f.size and (f.ndim != 2 or f.shape[1:] != (3,))):
            # a vertex line with two numbers, a face of one corner: trimesh's arrays come
            # out ragged or flat
            fmt = ext[1:].upper()
            raise MeshLoadError(f"{name}: cannot read the file as {fmt}: it is damaged (a vertex "
                                "without three coordinates, or a face without three corners)")
        f = f.reshape(-1, 3)
        if not np.allclose(transform, np.eye(4)):
            v = v @ transform[:3, :3].T + transform[:3, 3]
        normals = None
        cached = geom._cache.cache.get("vertex_normals") if hasattr(geom, "_cache") else None
        if cached is not None and np.shape(cached) == v.shape:
            normals = unit(np.asarray(cached, dtype=np.float64) @
                            np.linalg.inv(transform[:3, :3]))
        visual = geom.visual
        uvs, colours, material = (), None, None
        if getattr(visual, "kind", None) == "texture" or type(visual).__name__ == "TextureVisuals":
            uv = getattr(visual, "uv", None)
            if uv is not None and np.shape(uv) == (len(v), 2):
                uv = np.asarray(uv, dtype=np.float64)
                uvs = (np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1),)  # OBJ's v runs up
            mat = getattr(visual, "material", None)
            mat_name = getattr(mat, "name", None)
            if mat_name is not None:
                if mat_name not in by_name:
                    by_name[mat_name] = len(materials)
                    materials.append(_mtl_material(mat_name, mtl.get(mat_name), mat, path,
                                                   textures, images, notes))
                material = by_name[mat_name]
        elif getattr(visual, "kind", None) == "vertex":
            vc = np.asarray(visual.vertex_colors, dtype=np.float64)
            if vc.shape == (len(v), 4):
                colours = np.concatenate([srgb_to_linear(vc[:, :3] / 255.0), vc[:, 3:] / 255.0],
                                         axis=1)
        primitives.append(Primitive(positions=v, faces=f, normals=normals, uvs=uvs,
                                    colours=colours, material=material,
                                    name=str(geom.metadata.get("name", "") or "")))
    if not primitives:
        raise MeshLoadError(f"{name}: the file holds no mesh (empty or unreadable)")
    return Scene(primitives=tuple(primitives), materials=tuple(materials),
                 textures=tuple(textures), samplers=({"wrapS": 10497, "wrapT": 10497},)
                 if textures else (), images=tuple(images)), notes


def _regular_files(path: str):
    """trimesh's resolver of the files a mesh names (an OBJ's MTL and textures), reading
    only regular files: a FIFO named ``mtllib`` blocked the load for ever."""
    from trimesh.resolvers import FilePathResolver

    class Regular(FilePathResolver):
        def get(self, name):
            for candidate in (name.strip(), name.strip().lstrip("/"), os.path.split(name)[-1]):
                try:
                    where = self.absolute(candidate)
                except ValueError:
                    continue
                if where.exists() and not is_regular_file(where):
                    raise FileNotFoundError(name)
            return super().get(name)

    return Regular(path)


def named_file(folder: str, name: str) -> str | None:
    """The regular file an OBJ or MTL statement names, relative to ``folder``, or None.

    As written first; then with Windows' ``\\`` as ``/`` (``map_Kd tex\\skin.png``);
    then its base name in ``folder`` (an absolute path from another machine, with
    the file copied beside the model), as Blender's and trimesh's resolvers do.
    A device or a pipe is never a match (a read would never finish).
    """
    slashed = name.replace("\\", "/")
    for candidate in (name, slashed, slashed.rsplit("/", 1)[-1]):
        if candidate and is_regular_file(os.path.join(folder, candidate)):
            return os.path.join(folder, candidate)
    return None


def _obj_materials(path: str, head: bytes, notes: list | None = None) -> dict:
    """The MTL libraries an OBJ names: ``{material name: {key: [values]}}``; a library
    that is not found is said in ``notes``."""
    out = {}
    folder = os.path.dirname(os.path.abspath(path))
    for m in re.finditer(rb"^\s*mtllib\s+(.+?)\s*$", head, re.M):
        written = m.group(1).decode("utf-8", "replace")
        mtl_path = named_file(folder, written)
        if mtl_path is None:
            if notes is not None:
                notes.append(f"material library {written} not found: its materials are "
                             "not exported")
            continue
        try:
            with open(mtl_path, encoding="utf-8", errors="replace") as fh:
                text = fh.read()
        except OSError:
            continue
        current = None
        for line in text.splitlines():
            parts = line.strip().split(None, 1)
            if len(parts) < 2 or parts[0].startswith("#"):
                continue
            key, value = parts[0].lower(), parts[1].strip()
            if key == "newmtl":
                current = out.setdefault(value, {"__dir__": os.path.dirname(mtl_path)})
            elif current is not None:
                current[key] = value
    return out


def _texture_file(value: str) -> str:
    """The file name of an MTL map statement, without its options (``-bm 1 bump.png``)."""
    words = value.split()
    i, takes = 0, {"-bm": 1, "-s": 3, "-o": 3, "-t": 3, "-mm": 2, "-blendu": 1, "-blendv": 1,
                   "-boost": 1, "-texres": 1, "-clamp": 1, "-imfchan": 1, "-cc": 1}
    while i < len(words) and words[i] in takes:
        i += 1 + takes[words[i]]
    return " ".join(words[i:])


def _mtl_material(mat_name, spec, trimesh_material, obj_path, textures, images,
                  notes: list) -> dict:
    """A glTF material for an OBJ material; textures and images appended to the lists, a
    texture that is not found said in ``notes``."""

    def floats(key, n):
        """The statement's first n numbers, each in [0, 1] as glTF's factors are; None if
        absent, unreadable or not finite (``Kd nan 0 inf``: nothing a JSON file holds)."""
        try:
            vals = [float(x) for x in spec[key].split()[:n]]
        except (KeyError, ValueError, TypeError):
            return None
        if not all(math.isfinite(v) for v in vals):
            return None
        vals = [min(max(v, 0.0), 1.0) for v in vals]
        return vals if len(vals) == n else (vals * n if len(vals) == 1 else None)

    def texture(key):
        if spec is None or key not in spec:
            return None
        file_name = _texture_file(spec[key])
        where = named_file(spec["__dir__"], file_name)
        if where is None:
            notes.append(f"texture {file_name} of material {mat_name} not found: exported "
                         "without it")
            return None
        try:
            with open(where, "rb") as fh:
                data = fh.read()
        except OSError as exc:
            notes.append(f"texture {file_name} of material {mat_name} cannot be read "
                         f"({exc.strerror or exc}): exported without it")
            return None
        from .gltf_file import _sniff_mime

        images.append(SourceImage(data, _sniff_mime(data), os.path.basename(file_name)))
        textures.append({"source": len(images) - 1, "sampler": 0})
        return {"index": len(textures) - 1}

    spec = spec or {}
    kd = floats("kd", 3)
    if kd is None:
        diffuse = getattr(trimesh_material, "diffuse", None)
        kd = (list(np.asarray(diffuse, float)[:3] / 255.0) if diffuse is not None
              else [0.8, 0.8, 0.8])
    alpha = floats("d", 1)
    if alpha is None and floats("tr", 1) is not None:
        alpha = [1.0 - floats("tr", 1)[0]]
    alpha = alpha[0] if alpha else 1.0
    pbr = {"baseColorFactor": [*map(float, srgb_to_linear(np.asarray(kd))), float(alpha)],
           "metallicFactor": float((floats("pm", 1) or [0.0])[0]),
           "roughnessFactor": float((floats("pr", 1) or [0.8])[0])}
    out = {"name": str(mat_name), "pbrMetallicRoughness": pbr, "doubleSided": False}
    base = texture("map_kd")
    if base is not None:
        pbr["baseColorTexture"] = base
        pbr["baseColorFactor"][:3] = [1.0, 1.0, 1.0]
    normal = texture("norm") or texture("map_bump") or texture("bump")
    if normal is not None:
        out["normalTexture"] = normal
    ke = floats("ke", 3)
    emissive = texture("map_ke")
    if emissive is not None:
        out["emissiveTexture"] = emissive
        out["emissiveFactor"] = [1.0, 1.0, 1.0]
    elif ke is not None and any(ke):
        out["emissiveFactor"] = [float(min(max(x, 0.0), 1.0)) for x in ke]
    if alpha < 1.0:
        out["alphaMode"] = "BLEND"
    return out
