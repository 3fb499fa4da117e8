"""Read a rigged glTF back to pose it again: the exported files, and other skinned glTFs.

A glTF skin binds each vertex to joint nodes that turn about their own
origins (a bone's vertices belong to the joint at its head).  The core's
:class:`~skeletor_core.types.SkinWeights` key a piece of bone by the joint at
its end instead (a weight on ``j`` follows the segment ``parent(j) -> j``,
turned about ``parent(j)``).  So a vertex bound to node ``k`` is keyed here by
``k``'s main child (the one its +Y points to), and a bound tip node gets a
child of its own along its +Y; the pose of an animation becomes, for each
joint ``j``, the turn of ``parent(j)`` relative to its own parent.  A file
this project wrote has a joint per branch of the root and of each junction,
at the hub (:data:`~skeletor_core.skeleton.armature.BRANCH_KIND`), and an
unweighted tip of the root: those are folded back, a hub's own vertices keyed
by the hub (its own frame), so the skeleton comes back with the report's joints.  The mesh
is the welded one the pipeline uses (:mod:`skeletor_core.io.mesh`), placed as
a viewer shows it, with the file's look in :attr:`RiggedMesh.loaded`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import GltfError, MeshLoadError
from ..geometry.polylines import unit
from ..skeleton.armature import BRANCH_KIND, ROOT_TIP_KIND, merge_influences
from ..types import JOINT_KINDS, Mesh, Pose, Segmentation, Skeleton, SkinWeights
from .files import is_index
from .gltf_file import read_gltf
from .scene import _node_matrix, node_world_matrices, skin_attributes, trs_matrix

__all__ = ["RiggedMesh", "import_glb", "rig_segmentation", "dominant_joints"]


@dataclass(frozen=True, eq=False)
class RiggedMesh:
    """A rig read from a glTF file by :func:`import_glb`.

    Unpacks as ``mesh, skeleton, weights = import_glb(path)``.

    Attributes
    ----------
    mesh : Mesh
        The welded mesh at the file's rest pose.
    skeleton : Skeleton
        The skin's joints (parents first), plus a tip for each bound tip joint.
    weights : SkinWeights
        One row per mesh vertex, in the core's convention (see the module notes).
    loaded : LoadedMesh
        The mesh with the file's own vertices and look, for a new export.
    pose : Pose or None
        The pose at the end of the file's first animation.
    segmentation : Segmentation or None
        The mesh parts: the ``_PART`` attribute of a file this project wrote,
        else the bone of each face's dominant joint.
    ours : bool
        The file was written by this project (``skeletor-glb``).
    """

    mesh: Mesh
    skeleton: Skeleton
    weights: SkinWeights
    loaded: object = None
    pose: Pose | None = None
    segmentation: Segmentation | None = None
    ours: bool = False

    def __iter__(self):
        return iter((self.mesh, self.skeleton, self.weights))


def import_glb(path) -> RiggedMesh:
    """Read the first skin of a ``.glb`` or ``.gltf`` with the mesh it deforms.

    Every triangle primitive of the default scene is read (as
    :func:`~skeletor_core.io.mesh.load_mesh_detailed` does); a primitive that
    is not skinned follows, rigidly, the joint its node hangs under, or the
    nearest joint.

    Raises
    ------
    GltfError
        The file is missing or unreadable, or has no skin.  The message names
        the file.
    """
    from .mesh import load_mesh_detailed

    path = os.fspath(path)
    name = os.path.basename(path) or path
    if not os.path.isfile(path):
        raise GltfError(f"{name}: no such file")
    doc = read_gltf(path)
    skins = doc.list("skins")
    if not skins:
        raise GltfError(f"{name}: the file has no skin, so it is not a rigged glTF")
    try:
        loaded = load_mesh_detailed(path)
    except MeshLoadError as exc:
        raise GltfError(str(exc)) from None
    world, node_parent = node_world_matrices(doc)
    skin = doc.item("skins", 0, "skin")
    joint_nodes = skin.get("joints")
    if not isinstance(joint_nodes, list) or not joint_nodes or any(
            not is_index(j, len(world))
            for j in joint_nodes):
        raise GltfError(f"{name}: skin 0 has no joints or names a node that does not exist")
    if len(set(joint_nodes)) != len(joint_nodes):
        raise GltfError(f"{name}: skin 0 names a joint node twice")
    n = len(joint_nodes)
    index = {node: k for k, node in enumerate(joint_nodes)}
    parents = np.full(n, -1, dtype=np.int64)
    for k, node in enumerate(joint_nodes):
        p = int(node_parent[node])
        while p >= 0 and p not in index:
            p = int(node_parent[p])
        parents[k] = index[p] if p >= 0 else -1
    rest = world[joint_nodes]
    flat = np.flatnonzero(np.linalg.det(rest[:, :3, :3]) == 0)
    if len(flat):
        raise GltfError(f"{name}: skin 0's joint node {joint_nodes[int(flat[0])]} is scaled to "
                        "0, so its bone has no direction to turn")
    heads = rest[:, :3, 3]
    extras = [_skeletor(doc.list("nodes")[node]) for node in joint_nodes]

    # -- per file vertex: glTF joints and weights (skin 0), or rigid to a joint
    scene = loaded.scene
    js, ws = [], []
    for prim in scene.primitives:
        nv = prim.n_vertices
        j = w = None
        node = doc.list("nodes")[prim.node] if prim.node >= 0 else {}
        if node.get("skin") == 0:
            j, w = _primitive_skin(doc, node, prim, n)
        if j is None or not np.any(w.sum(axis=1) > 0):
            k = _rigid_joint(prim, node_parent, index, heads)
            j = np.zeros((nv, 4), dtype=np.int64)
            j[:, 0] = k
            w = np.zeros((nv, 4))
            w[:, 0] = 1.0
        js.append(j)
        ws.append(w)
    width = max(a.shape[1] for a in js)
    jg = np.concatenate([np.pad(a, ((0, 0), (0, width - a.shape[1]))) for a in js])
    wg = np.concatenate([np.pad(a, ((0, 0), (0, width - a.shape[1]))) for a in ws])
    empty = wg.sum(axis=1) <= 0
    if empty.any():
        wg[empty, 0] = 1.0
    # the four largest, on the welded vertices (a welded vertex takes its first file vertex)
    top = np.argsort(-wg, axis=1, kind="stable")[:, :4]
    jg = np.take_along_axis(jg, top, axis=1)
    wg = np.take_along_axis(wg, top, axis=1)
    first = loaded.source_vertex
    jg, wg = jg[first], wg[first]

    # -- the core's skeleton: each joint's vertices keyed by its main child, or a new tip
    y_axis = unit(rest[:, :3, 1])
    children = [np.flatnonzero(parents == k) for k in range(n)]
    bound = np.zeros(n, bool)
    bound[jg[wg > 0]] = True
    key = np.empty(n, dtype=np.int64)
    positions, par, kinds, parts, names = list(heads), list(parents), [], [], []
    for k in range(n):
        kind = extras[k].get("kind")
        if kind not in JOINT_KINDS:
            kind = "end" if len(children[k]) == 0 else ("junction" if len(children[k]) > 1
                                                        else "boundary")
        kinds.append(kind)
        part = extras[k].get("part")
        parts.append(int(part) if isinstance(part, int) and not isinstance(part, bool) else -1)
        names.append(str(doc.list("nodes")[joint_nodes[k]].get("name") or f"joint_{k}"))
    # the exporter's branch joints (each at its hub, the root or a junction, with one
    # child): folded back into their hub
    folded = np.array([extras[k].get("kind") == BRANCH_KIND and parents[k] >= 0
                       and len(children[k]) == 1 for k in range(n)], dtype=bool)
    hubs = {int(parents[k]) for k in np.flatnonzero(folded)}
    still_roots = {k for k in hubs if parents[k] < 0}
    folded |= np.array([extras[k].get("kind") == ROOT_TIP_KIND and int(parents[k]) in still_roots
                        and len(children[k]) == 0 and not bound[k] for k in range(n)],
                       dtype=bool)
    tips = {}
    for k in range(n):
        if k in hubs:
            key[k] = k  # the hub's own frame, which moves with the bone leading to it
        elif len(children[k]):
            d = heads[children[k]] - heads[k]
            length = np.linalg.norm(d, axis=1)
            score = np.where(length > 0, (d @ y_axis[k]) / np.where(length > 0, length, 1), -2)
            key[k] = int(children[k][int(np.argmax(score))])
        elif bound[k]:
            reach = np.linalg.norm(heads[k] - heads[parents[k]]) if parents[k] >= 0 else 0.0
            reach = reach or 0.1 * (float(np.ptp(heads, axis=0).max()) or 1.0)
            tips[k] = len(positions)
            key[k] = len(positions)
            positions.append(heads[k] + 0.5 * reach * y_axis[k])
            par.append(k)
            kinds.append("end")
            parts.append(parts[k])
            names.append(f"{names[k]}_tip")
        else:
            key[k] = k
    total_all = len(positions)
    par_all = np.array(par, dtype=np.int64)
    kept = np.flatnonzero(~np.concatenate([folded, np.zeros(total_all - n, bool)]))
    renumber = np.full(total_all, -1, dtype=np.int64)
    renumber[kept] = np.arange(len(kept))
    lifted = np.array([par_all[p] if p >= 0 and p < n and folded[p] else p for p in par_all])
    positions = np.array(positions)[kept]
    par = np.where(lifted[kept] >= 0, renumber[np.maximum(lifted[kept], 0)], -1)
    kinds = [kinds[i] for i in kept]
    parts = [parts[i] for i in kept]
    names = [names[i] for i in kept]
    key = renumber[key]
    total = len(kept)
    bone_part = _bone_labels(par, kinds)
    parts = np.array([p if p >= 0 else bone_part[i] for i, p in enumerate(parts)], np.int64)
    kinds = list(kinds)
    for k in tips:  # a bound tip turns its bone: it is an articulation now
        if kinds[renumber[k]] == "node":
            kinds[renumber[k]] = "boundary"
    skeleton_raw = Skeleton(positions=positions, parents=par, kinds=tuple(kinds), parts=parts,
                            names=tuple(names)) if _parents_first(par) else None
    order = np.arange(total) if skeleton_raw is not None else _order_parents_first(par)
    rank = np.empty(total, dtype=np.int64)
    rank[order] = np.arange(total)
    skeleton = skeleton_raw if skeleton_raw is not None else Skeleton(
        positions=positions[order], parents=np.where(par[order] >= 0,
                                                     rank[np.maximum(par[order], 0)], -1),
        kinds=tuple(kinds[o] for o in order), parts=parts[order],
        names=tuple(names[o] for o in order))
    j4, w4 = merge_influences(rank[key[jg]], wg)
    w4 = w4 / w4.sum(axis=1, keepdims=True)
    weights = SkinWeights(j4, w4, j4[:, 0])

    # -- the pose at the end of the first animation
    pose = None
    if doc.list("animations"):
        end_world = _animated_world(doc, world, node_parent)[joint_nodes]
        motion = end_world @ np.linalg.inv(rest)
        rot = _orthonormal(motion[:, :3, :3])
        rotations = np.tile(np.eye(3), (total_all, 1, 1))
        for j in range(total_all):
            p = int(par_all[j])
            if p < 0:
                if j in still_roots:  # no branch turns it: its own turn
                    rotations[j] = rot[j]
                continue
            pp = int(par_all[p])
            rotations[j] = rot[p] if pp < 0 else rot[pp].T @ rot[p]
        pose = Pose(rotations[kept][order])
        if pose.is_identity:
            pose = None

    # -- parts: the exporter's _PART, else each face's dominant joint's bone
    ours = str(_skeletor(_default_scene(doc)).get("format", "")).startswith("skeletor-glb")
    vertex_part = _read_parts(doc, scene, loaded)
    segmentation = rig_segmentation(loaded.mesh, skeleton, weights, vertex_part)
    return RiggedMesh(mesh=loaded.mesh, skeleton=skeleton, weights=weights, loaded=loaded,
                      pose=pose, segmentation=segmentation, ours=ours)


def _skeletor(obj) -> dict:
    extras = obj.get("extras") if isinstance(obj, dict) else None
    if isinstance(extras, dict) and isinstance(extras.get("skeletor"), dict):
        return extras["skeletor"]
    return {}


def _default_scene(doc) -> dict:
    scenes = doc.list("scenes")
    i = doc.json.get("scene", 0)
    return scenes[i] if isinstance(i, int) and 0 <= i < len(scenes) else {}


def _primitive_skin(doc, node: dict, prim, n_joints: int):
    """JOINTS/WEIGHTS of the glTF primitive behind ``prim`` (matched by its vertex count)."""
    mesh = doc.item("meshes", node["mesh"], "mesh")
    for entry in mesh.get("primitives", []) or []:
        attrs = entry.get("attributes", {})
        if attrs.get("POSITION") is None:
            continue
        count = doc.item("accessors", attrs["POSITION"], "accessor").get("count")
        if count != prim.n_vertices or entry.get("material") != prim.material:
            continue
        j, w = skin_attributes(doc, attrs, prim.n_vertices, n_joints, "a skinned primitive")
        if j is not None:
            return j, w
    return None, None


def _rigid_joint(prim, node_parent, index, heads) -> int:
    """The joint an unskinned primitive follows: its node's joint ancestor, else the nearest."""
    p = prim.node
    while p >= 0:
        if p in index:
            return index[p]
        p = int(node_parent[p])
    centre = prim.positions.mean(axis=0)
    return int(np.argmin(np.linalg.norm(heads - centre, axis=1)))


def _orthonormal(m: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(m)
    return u @ vt


def _parents_first(par: np.ndarray) -> bool:
    return bool(np.all(par < np.arange(len(par))))


def _order_parents_first(par: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(par), dtype=np.int64)
    for k in range(len(par)):
        p, d = par[k], 0
        while p >= 0 and d <= len(par):
            p, d = par[p], d + 1
        if d > len(par):
            raise GltfError("the skin's joints form a cycle")
        depth[k] = d
    return np.argsort(depth, kind="stable")


def _bone_labels(par: np.ndarray, kinds) -> np.ndarray:
    """A label per joint: the index of the articulation joint heading its segment's bone."""
    out = np.zeros(len(par), dtype=np.int64)
    order = _order_parents_first(par)
    head = np.zeros(len(par), dtype=np.int64)
    for j in order:
        p = int(par[j])
        if p < 0:
            head[j] = j
            out[j] = j
            continue
        h = p if kinds[p] != "node" else head[p]
        head[j] = j if kinds[j] != "node" else h
        out[j] = h
    _, labels = np.unique(out, return_inverse=True)
    return labels.astype(np.int64).ravel()


def _animated_world(doc, world: np.ndarray, node_parent: np.ndarray) -> np.ndarray:
    """World matrices at the last keyframe of animation 0 (other nodes at rest)."""
    nodes = doc.list("nodes")
    anim = doc.item("animations", 0, "animation")
    channels, samplers = anim.get("channels"), anim.get("samplers")
    for field, value in (("channels", channels), ("samplers", samplers)):
        if value is not None and not isinstance(value, list):
            raise GltfError(f"{doc.name}: animation 0's '{field}' must be an array")
    trs = {}
    for c, channel in enumerate(channels or []):
        target = channel.get("target") if isinstance(channel, dict) else None
        if not isinstance(target, dict):
            raise GltfError(f"{doc.name}: animation 0's channel {c} has no target object")
        node = target.get("node")
        path = target.get("path")
        if not is_index(node, len(nodes)) \
                or not isinstance(path, str) or path not in ("translation", "rotation", "scale"):
            continue
        s = channel.get("sampler")
        if not is_index(s, len(samplers or [])) \
                or not isinstance(samplers[s], dict):
            raise GltfError(f"{doc.name}: animation 0 has a channel with an invalid sampler")
        out = doc.accessor(samplers[s].get("output"))
        width = 4 if path == "rotation" else 3
        if out.shape[1] != width:
            raise GltfError(f"{doc.name}: animation 0's sampler {s} must output "
                            f"{'VEC4' if width == 4 else 'VEC3'} for {path}")
        if len(out) == 0:
            continue
        value = out[-2] if samplers[s].get("interpolation") == "CUBICSPLINE" and len(out) > 1 \
            else out[-1]
        if node not in trs:
            spec = nodes[node]
            trs[node] = [np.asarray(spec.get("translation", [0, 0, 0]), float),
                         np.asarray(spec.get("rotation", [0, 0, 0, 1]), float),
                         np.asarray(spec.get("scale", [1, 1, 1]), float)]
        trs[node][{"translation": 0, "rotation": 1, "scale": 2}[path]] = np.asarray(value, float)
    if not trs:
        return world
    # each node's own transform, as the world matrices were made of (no inverse: a node
    # scaled to 0 has none)
    local = np.array([_node_matrix(n) for n in nodes]).reshape(len(nodes), 4, 4)
    for node, (t, r, s) in trs.items():
        local[node] = trs_matrix(t, r, s)
    out = np.empty_like(local)
    order = _order_parents_first(node_parent)
    for i in order:
        p = int(node_parent[i])
        out[i] = out[p] @ local[i] if p >= 0 else local[i]
    return out


def _read_parts(doc, scene, loaded) -> np.ndarray | None:
    """(V,) the ``_PART`` of each welded vertex, when every primitive carries it."""
    parts = []
    for prim in scene.primitives:
        node = doc.list("nodes")[prim.node] if prim.node >= 0 else {}
        found = None
        if node.get("mesh") is not None:
            for entry in doc.item("meshes", node["mesh"]).get("primitives", []) or []:
                attrs = entry.get("attributes", {})
                if attrs.get("_PART") is None or attrs.get("POSITION") is None:
                    continue
                count = doc.item("accessors", attrs["POSITION"]).get("count")
                if count == prim.n_vertices and entry.get("material") == prim.material:
                    found = np.rint(doc.accessor(attrs["_PART"]).ravel()).astype(np.int64)
                    break
        if found is None or len(found) != prim.n_vertices or (found.size and found.min() < 0):
            return None
        parts.append(found)
    return np.concatenate(parts)[loaded.source_vertex]


def dominant_joints(faces: np.ndarray, weights: SkinWeights, n_joints: int) -> np.ndarray:
    """(F,) int64: the joint carrying most skin weight over each face's three vertices.

    Repeated joints of a row add up; ties go to the smaller joint index.
    """
    from scipy.sparse import coo_matrix

    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    if len(faces) == 0:
        return np.zeros(0, dtype=np.int64)
    rows = np.repeat(np.arange(len(faces)), 3 * weights.joints.shape[1])
    per_face = coo_matrix((weights.weights[faces].ravel(), (rows, weights.joints[faces].ravel())),
                          shape=(len(faces), int(n_joints))).tocsr()
    per_face.sum_duplicates()
    return np.asarray(per_face.argmax(axis=1)).ravel().astype(np.int64)


def rig_segmentation(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                     vertex_parts: np.ndarray | None = None) -> Segmentation:
    """The mesh's parts for a rig read from a file, to colour it like a freshly built rig.

    With ``vertex_parts`` (the exporter's ``_PART``) a face takes the part two
    or three of its vertices share, else its dominant joint's part.  Without
    them, each face is labelled by the bone (:meth:`Skeleton.bones`) of its
    dominant joint, numbered densely.
    """
    dominant = dominant_joints(mesh.faces, weights, skeleton.n_joints)
    if vertex_parts is not None and len(vertex_parts) == mesh.n_vertices:
        a, b, c = vertex_parts[mesh.faces].T
        labels = np.where((a == b) | (a == c), a, np.where(b == c, b,
                                                            skeleton.parts[dominant]))
        labels = np.clip(labels, 0, None)
        return Segmentation(labels, int(labels.max()) + 1 if labels.size else 0)
    bone = np.full(skeleton.n_joints, -1, dtype=np.int64)
    chains = skeleton.bones()
    for k, chain in enumerate(chains):
        bone[chain[1:]] = k
    roots = np.flatnonzero(bone < 0)
    bone[roots] = len(chains) + np.arange(len(roots))
    _, labels = np.unique(bone[dominant], return_inverse=True)
    labels = labels.astype(np.int64).ravel()
    return Segmentation(labels, int(labels.max()) + 1 if labels.size else 0)
