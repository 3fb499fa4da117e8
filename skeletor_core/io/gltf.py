"""Rigged binary glTF 2.0: export a skinned rig, import it back.

The export writes what Blender, three.js and game engines load as a skinned
character (checked with the Khronos glTF-Validator in the tests):

* one mesh with one triangle primitive: ``POSITION``, ``NORMAL``, indices,
  optionally ``COLOR_0`` (a colour per mesh part), ``JOINTS_0``/``WEIGHTS_0``
  and an application attribute ``_NEAREST`` (the joint each vertex was mapped
  to, :attr:`SkinWeights.nearest`);
* one skin whose joints are the skeleton's joints, in the skeleton's order,
  as a node hierarchy under a non-joint ``Armature`` node (the common root the
  validator asks for, also when the skeleton is a forest); each joint node has
  its rest offset from its parent as local translation and no rotation, so its
  inverse bind matrix is a pure translation by ``-position``;
* joint names from :attr:`Skeleton.names` (made unique; ``part<P>_<i>`` when
  the skeleton only has the default ``joint_<j>`` names), the joint kind, part
  and source joint in each node's ``extras["skeletor"]``;
* optionally the pose, baked into the rest pose or as an animation from rest.

Vertex-order contract
    Vertex ``i`` of the file is vertex ``i`` of the :class:`Mesh` given to
    :func:`export_glb` and triangle ``k`` is its face ``k``: nothing is split,
    merged or reordered (for a mesh that came from a file,
    :attr:`LoadedMesh.source_vertex` maps these vertices to the file's).
    :func:`import_glb` returns the vertices in the same order.

The pose convention
    ``Pose.rotations[j]`` turns the segment ``parent(j) -> j`` about the
    parent's rest position, and a vertex weighted to ``j`` moves by
    ``T_j = T_parent(j) o Rot(R_j about p_parent(j))``.  A glTF node instead
    rotates about its own origin, and a vertex weighted to node ``j`` moves by
    ``G_j @ IBM_j`` with ``G_j`` the node's world matrix.  With the rest world
    matrices ``translate(p_j)`` (so ``IBM_j = translate(-p_j)``) the two agree
    when ``G_j = T_j @ translate(p_j)``; the exporter computes these world
    matrices and writes each node's local matrix ``G_parent^-1 @ G_j`` as a
    rotation and a translation.  For the full skeleton the local rotation of
    ``j`` is ``R_j`` and its local translation ``R_j (p_j - p_parent)``: a
    rotated non-root joint needs a translation channel as well as a rotation
    channel, and only those joints get channels.

Articulation-only export
    The kept joints are the articulations (kind not ``node``), the roots, the
    leaves and any node that does not have exactly one child.  A removed node
    lies inside a bone ``a -> n1 -> ... -> b``; its weight (the vertex follows
    the segment ending at the node) is merged into ``b``, the kept joint that
    ends its bone, because in the reduced skeleton the whole bone is the one
    segment ``a -> b`` whose transform is ``T_b``.  Merging into ``a`` instead
    would make the bone's skin follow the bone before it.  For every pose that
    turns each bone rigidly about its root articulation (rotations only on the
    first segment of a bone, i.e. ``R_j = I`` wherever ``parent(j)`` is a
    removed node), ``T_n1 = ... = T_b`` and the articulation-only file deforms
    exactly like the full one; drags (``spec/pose-format.md``) produce such
    poses.  A pose that bends a bone at its nodes cannot be shown without
    those nodes: the kept joints still get their exact transforms, the merged
    skin follows the bone's end.
"""

from __future__ import annotations

import base64
import math
import os
import urllib.parse
import warnings
from dataclasses import dataclass

import numpy as np

from ..colors import part_palette  # the part colours of the app too
from ..errors import GltfError
from ..types import JOINT_KINDS, Mesh, Pose, Segmentation, Skeleton, SkinWeights
from .atomic import atomic_write

__all__ = [
    "FORMAT",
    "RiggedMesh",
    "articulation_rig",
    "export_glb",
    "import_glb",
    "part_palette",
    "dominant_joints",
    "rig_segmentation",
    "skin_vertex_parts",
]

#: Written in the scene's ``extras["skeletor"]["format"]``.
FORMAT = "skeletor-glb/1"

# glTF constants
_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_COMPONENT_DTYPE = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                    5125: np.uint32, 5126: np.float32}
_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

#: Keyframe spacing of an exported animation, degrees of the largest rotation.
_KEY_STEP_DEG = 10.0


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class RiggedMesh:
    """A rig read from a glTF file by :func:`import_glb`.

    Unpacks as ``mesh, skeleton, weights = import_glb(path)``.

    Attributes
    ----------
    mesh : Mesh
        The skinned mesh in its bind (rest) pose, vertices in the file's order.
    skeleton : Skeleton
        The skin's joints in bind pose, in the skin's order (reordered parents
        first if the file's order is not).
    weights : SkinWeights
        Indices into ``skeleton``.
    pose : Pose or None
        The pose at the end of the file's first animation, ``None`` without
        an animation.
    colours : (V, 3) float64 or None
        ``COLOR_0`` (linear RGB) when present.
    source_joints : (J,) int64
        For each joint, its index in the skeleton the file was exported from
        (differs from ``arange(J)`` for an articulation-only export).
    articulation_only : bool
        The file was written with ``articulation_only=True``.
    segmentation : Segmentation or None
        The mesh's parts (:func:`rig_segmentation`): the part colours of a
        file this module wrote with ``part_colours=True``, else each face's
        dominant joint's part (or bone, for a skeleton without parts).
    """

    mesh: Mesh
    skeleton: Skeleton
    weights: SkinWeights
    pose: Pose | None = None
    colours: np.ndarray | None = None
    source_joints: np.ndarray | None = None
    articulation_only: bool = False
    segmentation: Segmentation | None = None

    def __iter__(self):
        return iter((self.mesh, self.skeleton, self.weights))


# --------------------------------------------------------------------------- rig helpers


def articulation_rig(skeleton: Skeleton, weights: SkinWeights | None = None):
    """The skeleton of articulation joints only, with node weights merged into their bone.

    Parameters
    ----------
    skeleton : Skeleton
    weights : SkinWeights, optional

    Returns
    -------
    reduced : Skeleton
        The kept joints (see the module notes), each parented to its nearest
        kept ancestor.
    reduced_weights : SkinWeights or None
        ``weights`` with every joint index mapped to its owner and duplicate
        influences of a vertex summed.
    kept : (K,) int64
        Index in ``skeleton`` of each joint of ``reduced``.
    owner : (J,) int64
        For each joint of ``skeleton``, the index in ``reduced`` of the joint
        that takes its weight: itself when kept, else the kept joint that
        ends its bone.
    """
    n = skeleton.n_joints
    n_children = np.array([len(c) for c in skeleton.children], dtype=np.int64)
    is_node = np.array([k == "node" for k in skeleton.kinds])
    keep = ~is_node | (skeleton.parents < 0) | (n_children != 1)
    kept = np.flatnonzero(keep)
    index_of = np.full(n, -1, dtype=np.int64)
    index_of[kept] = np.arange(len(kept))
    # a removed node has exactly one child: walk down to the kept joint ending its bone
    owner = index_of.copy()
    for j in range(n - 1, -1, -1):  # children come after parents
        if owner[j] < 0:
            owner[j] = owner[int(skeleton.children[j][0])]
    parents = np.empty(len(kept), dtype=np.int64)
    for k, j in enumerate(kept):
        p = int(skeleton.parents[j])
        while p >= 0 and not keep[p]:
            p = int(skeleton.parents[p])
        parents[k] = index_of[p] if p >= 0 else -1
    reduced = Skeleton(
        positions=skeleton.positions[kept],
        parents=parents,
        kinds=tuple(skeleton.kinds[j] for j in kept),
        parts=skeleton.parts[kept],
        names=tuple(skeleton.names[j] for j in kept),
    )
    reduced_weights = None
    if weights is not None:
        _check_weights(weights, n, None)
        j4, w4 = _merge_influences(owner[weights.joints], weights.weights)
        nearest = np.where(weights.nearest >= 0, owner[np.clip(weights.nearest, 0, n - 1)], -1)
        reduced_weights = SkinWeights(j4, w4, nearest)
    return reduced, reduced_weights, kept, owner


def _merge_influences(joints: np.ndarray, weights: np.ndarray):
    """Sum repeated joints of a row, sort by weight (largest first), zero slots to joint 0."""
    j = np.array(joints, dtype=np.int64)
    w = np.array(weights, dtype=np.float64)
    w[w <= 0] = 0.0
    for k in range(1, 4):
        for m in range(k):
            same = (j[:, m] == j[:, k]) & (w[:, k] > 0)
            w[same, m] += w[same, k]
            w[same, k] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")
    j = np.take_along_axis(j, order, axis=1)
    w = np.take_along_axis(w, order, axis=1)
    j[w == 0] = 0
    return j, w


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


def _pose_transforms(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    """(J, 4, 4) float64: the deform stage's ``T_j`` of every joint, as 4x4 matrices."""
    from ..deform.pose import joint_transforms

    out = np.tile(np.eye(4), (skeleton.n_joints, 1, 1))
    out[:, :3, :] = joint_transforms(skeleton, pose)
    return out


# --------------------------------------------------------------------------- colours


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _vertex_parts(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                  segmentation: Segmentation | None) -> np.ndarray:
    """(V,) int64: the part of each vertex.

    With a segmentation: the label most of the vertex's faces carry (ties to
    the smaller label), so no vertex has to be split at a part boundary.
    Without one: the part of the joint with the largest weight.
    """
    if segmentation is None:
        return skeleton.parts[weights.joints[np.arange(mesh.n_vertices),
                                             np.argmax(weights.weights, axis=1)]]
    from scipy.sparse import coo_matrix

    labels = np.repeat(segmentation.face_labels, 3)
    counts = coo_matrix((np.ones(labels.size), (mesh.faces.ravel(), labels)),
                        shape=(mesh.n_vertices, segmentation.count)).toarray()
    return np.argmax(counts, axis=1).astype(np.int64)


def dominant_joints(faces: np.ndarray, weights: SkinWeights, n_joints: int) -> np.ndarray:
    """(F,) int64: the joint carrying most skin weight over each face's three vertices.

    Parameters
    ----------
    faces : (F, 3) int64
    weights : SkinWeights
        One row per vertex; repeated joints of a row add up.
    n_joints : int

    Returns
    -------
    (F,) int64
        Ties go to the smaller joint index.
    """
    from scipy.sparse import coo_matrix

    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    n_faces = len(faces)
    if n_faces == 0:
        return np.zeros(0, dtype=np.int64)
    rows = np.repeat(np.arange(n_faces), 3 * weights.joints.shape[1])
    per_face = coo_matrix((weights.weights[faces].ravel(),
                           (rows, weights.joints[faces].ravel())),
                          shape=(n_faces, int(n_joints))).tocsr()
    per_face.sum_duplicates()
    return np.asarray(per_face.argmax(axis=1)).ravel().astype(np.int64)


def _joint_bones(skeleton: Skeleton) -> np.ndarray:
    """(J,) int64: for each joint, the bone its segment ``parent -> j`` lies on.

    Bones are the chains of :meth:`Skeleton.bones`, numbered in that order;
    each root (which has no segment) gets a label of its own after them.
    """
    bone = np.full(skeleton.n_joints, -1, dtype=np.int64)
    chains = skeleton.bones()
    for k, chain in enumerate(chains):
        bone[chain[1:]] = k
    roots = np.flatnonzero(bone < 0)
    bone[roots] = len(chains) + np.arange(len(roots))
    return bone


def _colour_labels(colours: np.ndarray, n_parts: int) -> np.ndarray | None:
    """(V,) part labels from ``COLOR_0`` written by ``part_colours=True``, or None.

    None when a colour is not a colour of :func:`part_palette` (the file's
    colours mean something else) or when there are more parts than palette
    colours (the palette repeats, so a colour no longer names one part).
    """
    palette = _srgb_to_linear(part_palette(_PALETTE_SIZE))
    if n_parts > _PALETTE_SIZE or colours is None or len(colours) == 0:
        return None
    dist = np.linalg.norm(np.asarray(colours, np.float64)[:, None, :] - palette[None], axis=2)
    labels = np.argmin(dist, axis=1)
    if dist[np.arange(len(labels)), labels].max() > 2e-3 or labels.max() >= n_parts:
        return None
    return labels.astype(np.int64)


def skin_vertex_parts(skeleton: Skeleton, weights: SkinWeights) -> np.ndarray:
    """(V,) int64: the part of each vertex, read back from the skin (thesis 6.2.4).

    The skinning maps each vertex to the nearest node of its own part
    (:attr:`SkinWeights.nearest`) and, across a part boundary, lets the
    parent part's vertices blend toward the child part's first segment while
    the child's follow only the child's own segments.  So a vertex whose whole
    weight lies on segments of one part that meets at its node (a part of
    ``parent(n) -> n`` or of ``n -> child``) is in that part; a vertex whose
    weight is shared between parts is on the parent side, the part of the
    segment ending at its node (``skeleton.parts[nearest]``).

    Parameters
    ----------
    skeleton : Skeleton
        ``skeleton.parts[j]`` is the part of the segment ``parent -> j``.
    weights : SkinWeights
        Indices into ``skeleton``.

    Returns
    -------
    (V,) int64
        Labels in ``0..skeleton.parts.max()``.
    """
    from scipy.sparse import coo_matrix

    _check_weights(weights, skeleton.n_joints, None)
    n_v = len(weights.joints)
    n_parts = int(skeleton.parts.max()) + 1
    nearest = weights.nearest
    if nearest.size and (nearest.min() < 0 or nearest.max() >= skeleton.n_joints):
        raise ValueError(f"weights.nearest must index the skeleton's {skeleton.n_joints} "
                         f"joints, found {int(nearest.min())}..{int(nearest.max())}")
    # the parts of the segments that meet at each joint
    meets = np.zeros((skeleton.n_joints, n_parts), dtype=bool)
    meets[np.arange(skeleton.n_joints), skeleton.parts] = True
    child = np.flatnonzero(skeleton.parents >= 0)
    meets[skeleton.parents[child], skeleton.parts[child]] = True
    per_part = coo_matrix((weights.weights.ravel(),
                           (np.repeat(np.arange(n_v), weights.joints.shape[1]),
                            skeleton.parts[weights.joints].ravel())),
                          shape=(n_v, n_parts)).toarray()
    best = np.argmax(per_part, axis=1)
    whole = per_part[np.arange(n_v), best] >= 1.0 - 1e-6 * per_part.sum(axis=1)
    return np.where(whole & meets[nearest, best], best, skeleton.parts[nearest])


def rig_segmentation(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                     colours: np.ndarray | None = None,
                     parts_recorded: bool = True) -> Segmentation:
    """The mesh's parts for a rig read from a file, to colour it like a freshly built rig.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
        ``skeleton.parts[j]`` is the part of the segment ``parent -> j``.
    weights : SkinWeights
        One row per mesh vertex, indices into ``skeleton``.
    colours : (V, 3) float64, optional
        ``COLOR_0`` of a file :func:`export_glb` wrote with ``part_colours``:
        a :func:`part_palette` colour per vertex naming its part (the label
        most of the vertex's faces carried).  Used as the vertex parts when
        every colour is a palette colour of a part of ``skeleton``; ignored
        otherwise (colours that mean something else, or more parts than the
        palette has colours, so that a colour no longer names one part).
    parts_recorded : bool
        Whether ``skeleton.parts`` are the parts the rig was built with (the
        file's ``extras["skeletor"]``).

    Returns
    -------
    Segmentation
        One label per face and no boundaries (the file does not carry them).

    Notes
    -----
    With recorded parts, each vertex gets a part (from ``colours``, else
    :func:`skin_vertex_parts`) and a face the part two or three of its
    vertices share; a face whose three vertices differ takes the part of its
    dominant joint (:func:`dominant_joints`: a weight on ``j`` means the
    vertex follows the segment ending at ``j``, which lies in
    ``skeleton.parts[j]``).  The dominant joint alone is not used for every
    face because the skinning blends the parent part's vertices near a
    boundary toward the child's segment, fully at the boundary loop, so it
    would give a band of the parent part to the child (on the bundled
    mannequin's rig, 84 % of the faces get the part they were built in that
    way, 98 % with the skin's vertex parts).

    Without recorded parts (a foreign rig) each face's label is the bone
    (:meth:`Skeleton.bones`) of its dominant joint, numbered densely.

    Raises
    ------
    ValueError
        ``weights`` or ``colours`` do not have one row per vertex.
    """
    _check_weights(weights, skeleton.n_joints, mesh.n_vertices)
    if colours is not None:
        colours = np.asarray(colours, dtype=np.float64)
        if colours.shape != (mesh.n_vertices, 3):
            raise ValueError(f"colours must have shape ({mesh.n_vertices}, 3), "
                             f"got {colours.shape}")
    dominant = dominant_joints(mesh.faces, weights, skeleton.n_joints)
    if not parts_recorded:
        _, labels = np.unique(_joint_bones(skeleton)[dominant], return_inverse=True)
        labels = labels.astype(np.int64).ravel()
        return Segmentation(labels, int(labels.max()) + 1 if labels.size else 0)
    n_parts = int(skeleton.parts.max()) + 1
    vertex = _colour_labels(colours, n_parts) if colours is not None else None
    if vertex is None:
        vertex = skin_vertex_parts(skeleton, weights)
    a, b, c = vertex[mesh.faces].T
    labels = np.where((a == b) | (a == c), a, np.where(b == c, b, skeleton.parts[dominant]))
    return Segmentation(labels, n_parts)


#: Distinct colours of :func:`part_palette` before it repeats.
_PALETTE_SIZE = 12


# --------------------------------------------------------------------------- export


class _Blob:
    """The binary chunk: buffer views appended 4-byte aligned."""

    def __init__(self, pygltflib, gltf):
        self.g = pygltflib
        self.gltf = gltf
        self.data = bytearray()

    def view(self, array: np.ndarray, target: int | None = None) -> int:
        raw = np.ascontiguousarray(array).tobytes()
        offset = len(self.data)
        self.data += raw
        self.data += b"\x00" * (-len(self.data) % 4)
        self.gltf.bufferViews.append(self.g.BufferView(
            buffer=0, byteOffset=offset, byteLength=len(raw), target=target))
        return len(self.gltf.bufferViews) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None,
                 bounds: bool = False) -> int:
        component = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint8): _UBYTE,
                     np.dtype(np.uint16): _USHORT, np.dtype(np.uint32): _UINT}[array.dtype]
        view = self.view(array, target)
        flat = array.reshape(len(array), -1)
        acc = self.g.Accessor(bufferView=view, byteOffset=0, componentType=component,
                              count=len(array), type=kind)
        if bounds:
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def _joint_names(skeleton: Skeleton, source: np.ndarray) -> list[str]:
    """The skeleton's names, or ``part<P>_<i>`` when it only has the default ``joint_<j>``.

    ``i`` counts the joints of part ``P`` in skeleton order, so the names say
    which part a joint belongs to rather than being bare numbers.
    """
    names = list(skeleton.names)
    if names != [f"joint_{int(j)}" for j in source] and names != [
            f"joint_{k}" for k in range(skeleton.n_joints)]:
        return names
    seen: dict[int, int] = {}
    out = []
    for part in skeleton.parts:
        part = int(part)
        seen[part] = seen.get(part, 0) + 1
        out.append(f"part{part}_{seen[part]}")
    return out


def _unique_names(names) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for name in names:
        base = str(name) or "joint"
        candidate = base
        while candidate in seen:
            seen[base] += 1
            candidate = f"{base}.{seen[base]}"
        seen.setdefault(candidate, 0)
        out.append(candidate)
    return out


def _unit_float32(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Rows of ``v`` as float32 unit vectors; zero rows take ``fallback`` rows."""
    length = np.linalg.norm(v, axis=1)
    v = np.where((length > 1e-12)[:, None], v, fallback)
    length = np.linalg.norm(v, axis=1)
    v = np.where((length > 1e-12)[:, None], v, np.array([0.0, 0.0, 1.0]))
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) float32 unit normals; a vertex whose faces cancel takes one face's normal."""
    m = Mesh(vertices, faces)
    fallback = np.zeros_like(vertices)
    fallback[faces[::-1].ravel()] = np.repeat(m.face_normals[::-1], 3, axis=0)
    return _unit_float32(np.asarray(m.vertex_normals), fallback)


def _check_weights(weights: SkinWeights, n_joints: int, n_vertices: int | None) -> None:
    if not isinstance(weights, SkinWeights):
        raise TypeError(f"weights must be a SkinWeights, got {type(weights).__name__}")
    if n_vertices is not None and len(weights.joints) != n_vertices:
        raise ValueError(f"weights must have one row per mesh vertex ({n_vertices}), "
                         f"got weights.joints of shape {weights.joints.shape}")
    if weights.joints.size and (weights.joints.min() < 0 or weights.joints.max() >= n_joints):
        raise ValueError(f"weights.joints must index the skeleton's {n_joints} joints, found "
                         f"{int(weights.joints.min())}..{int(weights.joints.max())}")
    if not np.all(np.isfinite(weights.weights)) or np.any(weights.weights < 0):
        raise ValueError("weights.weights must be finite and non-negative")
    empty = np.flatnonzero(weights.weights.sum(axis=1) <= 0)
    if len(empty):
        raise ValueError(f"weights: {len(empty)} vertices have no weight (first: vertex "
                         f"{int(empty[0])}); every vertex must follow some joint")


def _check_pose(pose, n_joints: int) -> None:
    if not isinstance(pose, Pose):
        raise TypeError(f"pose must be a Pose, got {type(pose).__name__}")
    if pose.rotations.shape != (n_joints, 3, 3):
        raise ValueError(f"pose.rotations must have shape ({n_joints}, 3, 3), "
                         f"got {pose.rotations.shape}")
    r = pose.rotations
    if not np.all(np.isfinite(r)):
        raise ValueError("pose.rotations must be finite")
    err = np.abs(np.einsum("jab,jcb->jac", r, r) - np.eye(3)).max(axis=(1, 2))
    bad = np.flatnonzero((err > 1e-6) | (np.linalg.det(r) < 0))
    if len(bad):
        raise ValueError(f"pose.rotations[{int(bad[0])}] is not a proper rotation matrix")


def _local_trs(world: np.ndarray, parents: np.ndarray):
    """Local translation (K, 3) and rotation matrix (K, 3, 3) of nodes with ``world`` (K, 4, 4)."""
    local = world.copy()
    has_parent = parents >= 0
    local[has_parent] = np.linalg.inv(world[parents[has_parent]]) @ world[has_parent]
    return local[:, :3, 3], local[:, :3, :3]


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """(..., 4) float64 unit quaternions (x, y, z, w) of rotation matrices, w >= 0."""
    from scipy.spatial.transform import Rotation

    shape = rot.shape[:-2]
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat()
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(shape + (4,))


def export_glb(path, mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
               segmentation: Segmentation | None = None, pose: Pose | None = None,
               animate: bool = False, articulation_only: bool = False,
               part_colours: bool = False, posed_vertices=None,
               duration: float = 1.0) -> None:
    """Write a skinned mesh as binary glTF 2.0.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.glb`` file to write.
    mesh : Mesh
        Written vertex for vertex and face for face (the vertex-order
        contract in the module notes).
    skeleton : Skeleton
        The skin's joints, in this order (``articulation_only`` keeps a subset).
    weights : SkinWeights
        One row per mesh vertex; rows are renormalised to sum to 1 in float32
        and repeated joints of a row are summed.
    segmentation : Segmentation, optional
        Gives the vertex colours of ``part_colours``.
    pose : Pose, optional
        The current pose, one rotation per joint of ``skeleton``.  Without
        ``animate`` it is baked: the mesh is posed by linear blend skinning
        (or set to ``posed_vertices``) and the posed joints become the file's
        rest pose.  With ``animate`` the rest pose is written and an
        animation ``pose`` turns it into ``pose`` over ``duration`` seconds.
    animate : bool
        Export ``pose`` as an animation (needs ``pose``).  Keyframes are
        spaced at most 10 degrees of the largest rotation apart, each the
        pose with every rotation scaled by the same fraction of its angle, so
        the bones keep their lengths between keys.  A pose without any
        rotation writes no animation.
    articulation_only : bool
        Keep only the articulation joints (and roots and leaves), with each
        node's weight merged into the joint that ends its bone; see
        :func:`articulation_rig`.
    part_colours : bool
        Write ``COLOR_0`` with a colour per part (:func:`part_palette`), per
        vertex from ``segmentation`` (the label most of its faces carry) or,
        without one, from the part of its largest-weight joint.
    posed_vertices : (V, 3) float64, optional
        With ``pose`` and no ``animate``: the posed mesh to bake (e.g. the
        Laplacian-corrected deformation the app shows) instead of plain LBS.
    duration : float
        Length of the animation in seconds.

    Raises
    ------
    ValueError
        Shapes or values that do not fit together (the message names the
        parameter).
    OSError
        The file cannot be written.
    """
    import pygltflib as g

    path = os.fspath(path)
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
    if skeleton.n_joints == 0:
        raise ValueError("skeleton must have at least one joint")
    if mesh.n_faces == 0:
        raise ValueError("mesh must have at least one face")
    _check_weights(weights, skeleton.n_joints, mesh.n_vertices)
    if animate and pose is None:
        raise ValueError("animate=True needs a pose")
    if pose is not None:
        _check_pose(pose, skeleton.n_joints)
    if posed_vertices is not None:
        if pose is None or animate:
            raise ValueError("posed_vertices is only used to bake a pose (pose given, "
                             "animate=False)")
        posed_vertices = np.asarray(posed_vertices, dtype=np.float64)
        if posed_vertices.shape != mesh.vertices.shape:
            raise ValueError(f"posed_vertices must have shape {mesh.vertices.shape}, "
                             f"got {posed_vertices.shape}")
        if not np.all(np.isfinite(posed_vertices)):
            raise ValueError("posed_vertices must be finite")
    if segmentation is not None and len(segmentation.face_labels) != mesh.n_faces:
        raise ValueError(f"segmentation must label the mesh's {mesh.n_faces} faces, "
                         f"got {len(segmentation.face_labels)} labels")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")

    full_positions = skeleton.positions
    vertices = mesh.vertices
    if pose is not None and not animate:
        transforms = _pose_transforms(skeleton, pose)
        full_positions = np.einsum("jab,jb->ja", transforms[:, :3, :3],
                                   skeleton.positions) + transforms[:, :3, 3]
        if posed_vertices is not None:
            vertices = posed_vertices
        else:
            from ..deform.lbs import linear_blend_skinning

            vertices = linear_blend_skinning(mesh.vertices, skeleton, weights,
                                             transforms=transforms[:, :3, :])

    if articulation_only:
        out_skel, out_weights, kept, _ = articulation_rig(skeleton, weights)
    else:
        j4, w4 = _merge_influences(weights.joints, weights.weights)
        out_skel = skeleton
        out_weights = SkinWeights(j4, w4, weights.nearest)
        kept = np.arange(skeleton.n_joints)
    positions = full_positions[kept]
    parents = out_skel.parents
    n_out = out_skel.n_joints

    gltf = g.GLTF2()
    gltf.asset = g.Asset(version="2.0", generator="skeletor-studio (pygltflib)")
    blob = _Blob(g, gltf)

    # -- geometry
    attributes = g.Attributes()
    attributes.POSITION = blob.accessor(vertices.astype(np.float32), "VEC3", _ARRAY_BUFFER,
                                        bounds=True)
    attributes.NORMAL = blob.accessor(_vertex_normals(vertices, mesh.faces), "VEC3",
                                      _ARRAY_BUFFER)
    if part_colours:
        parts = _vertex_parts(mesh, skeleton, weights, segmentation)
        n_parts = segmentation.count if segmentation is not None else int(skeleton.parts.max()) + 1
        colours = _srgb_to_linear(part_palette(max(n_parts, 1)))[parts]
        attributes.COLOR_0 = blob.accessor(colours.astype(np.float32), "VEC3", _ARRAY_BUFFER)
    joint_dtype = np.uint8 if n_out <= 256 else np.uint16
    attributes.JOINTS_0 = blob.accessor(out_weights.joints.astype(joint_dtype), "VEC4",
                                        _ARRAY_BUFFER)
    attributes.WEIGHTS_0 = blob.accessor(_normalised_float32(out_weights.weights), "VEC4",
                                         _ARRAY_BUFFER)
    nearest = out_weights.nearest
    if nearest.size and nearest.min() >= 0 and nearest.max() < n_out:
        # glTF allows application attributes whose name starts with "_"
        setattr(attributes, "_NEAREST", blob.accessor(
            nearest.astype(np.float32), "SCALAR", _ARRAY_BUFFER))
    index_dtype = np.uint16 if mesh.n_vertices < 65535 else np.uint32
    indices = blob.accessor(mesh.faces.reshape(-1).astype(index_dtype), "SCALAR",
                            _ELEMENT_ARRAY_BUFFER, bounds=True)
    gltf.materials.append(g.Material(
        name="skin", doubleSided=True,
        pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0, roughnessFactor=0.8)))
    gltf.meshes.append(g.Mesh(name=_mesh_name(mesh), primitives=[g.Primitive(
        attributes=attributes, indices=indices, material=0, mode=4)]))

    # -- joints: node 0 is the armature, nodes 1..n_out the joints, then the mesh node
    names = _unique_names(_joint_names(out_skel, kept))
    rest_offsets = positions - np.where(parents[:, None] >= 0, positions[parents], 0.0)
    gltf.nodes.append(g.Node(name="Armature", children=[int(k) + 1 for k in np.flatnonzero(
        parents < 0)]))
    for k in range(n_out):
        gltf.nodes.append(g.Node(
            name=names[k],
            translation=[float(x) for x in rest_offsets[k]],
            children=[int(c) + 1 for c in out_skel.children[k]],
            extras={"skeletor": {"kind": out_skel.kinds[k], "part": int(out_skel.parts[k]),
                                 "source_joint": int(kept[k])}},
        ))
    ibm = np.tile(np.eye(4), (n_out, 1, 1))
    ibm[:, :3, 3] = -positions
    # glTF matrices are column-major
    ibm_acc = blob.accessor(np.ascontiguousarray(ibm.transpose(0, 2, 1)).astype(np.float32),
                            "MAT4")
    gltf.skins.append(g.Skin(name="skeleton", inverseBindMatrices=ibm_acc, skeleton=0,
                             joints=list(range(1, n_out + 1))))
    mesh_node = len(gltf.nodes)
    gltf.nodes.append(g.Node(name=_mesh_name(mesh), mesh=0, skin=0))

    # -- animation
    if animate:
        _add_animation(g, gltf, blob, skeleton, pose, kept, parents, positions, duration)

    gltf.scenes.append(g.Scene(name="rig", nodes=[0, mesh_node], extras={"skeletor": {
        "format": FORMAT, "articulation_only": bool(articulation_only),
        "joints": int(n_out), "vertices": int(mesh.n_vertices),
        "pose": "none" if pose is None else ("animation" if animate else "baked"),
    }}))
    gltf.scene = 0
    gltf.buffers.append(g.Buffer(byteLength=len(blob.data)))
    gltf.set_binary_blob(bytes(blob.data))
    # written beside the target and renamed, so a failed export never leaves half a file
    data = b"".join(gltf.save_to_bytes())
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def _mesh_name(mesh: Mesh) -> str:
    if mesh.path:
        return os.path.splitext(os.path.basename(mesh.path))[0] or "mesh"
    return "mesh"


def _add_animation(g, gltf, blob, skeleton, pose, kept, parents, positions, duration) -> None:
    """Keyframes from rest to ``pose``: a rotation and, where needed, a translation channel."""
    from scipy.spatial.transform import Rotation

    rotvec = Rotation.from_matrix(pose.rotations).as_rotvec()
    max_angle = float(np.degrees(np.linalg.norm(rotvec, axis=1).max()))
    if max_angle <= 1e-9:
        return
    n_keys = max(2, 1 + math.ceil(max_angle / _KEY_STEP_DEG))
    fractions = np.linspace(0.0, 1.0, n_keys)
    rest_world = np.tile(np.eye(4), (len(kept), 1, 1))
    rest_world[:, :3, 3] = positions
    trans = np.empty((n_keys, len(kept), 3))
    rots = np.empty((n_keys, len(kept), 3, 3))
    for i, f in enumerate(fractions):
        key_pose = Pose(Rotation.from_rotvec(rotvec * f).as_matrix())
        world = _pose_transforms(skeleton, key_pose)[kept] @ rest_world
        trans[i], rots[i] = _local_trs(world, parents)
    quats = _quaternions(rots)  # (keys, K, 4)
    # consecutive keys on the same hemisphere so interpolation takes the short way
    for i in range(1, n_keys):
        flip = np.einsum("kc,kc->k", quats[i], quats[i - 1]) < 0
        quats[i, flip] *= -1.0
    scale = max(1.0, float(np.abs(positions).max()))
    rotated = np.flatnonzero(np.abs(quats[:, :, :3]).max(axis=(0, 2)) > 1e-12)
    moved = np.flatnonzero(np.abs(trans - trans[0]).max(axis=(0, 2)) > 1e-12 * scale)
    if len(rotated) == 0 and len(moved) == 0:
        return
    times = blob.accessor((fractions * duration).astype(np.float32), "SCALAR", bounds=True)
    anim = g.Animation(name="pose", samplers=[], channels=[])
    for k in rotated:
        q = quats[:, k].astype(np.float32)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        anim.samplers.append(g.AnimationSampler(
            input=times, output=blob.accessor(q, "VEC4"), interpolation="LINEAR"))
        anim.channels.append(g.AnimationChannel(
            sampler=len(anim.samplers) - 1,
            target=g.AnimationChannelTarget(node=int(k) + 1, path="rotation")))
    for k in moved:
        anim.samplers.append(g.AnimationSampler(
            input=times, output=blob.accessor(trans[:, k].astype(np.float32), "VEC3"),
            interpolation="LINEAR"))
        anim.channels.append(g.AnimationChannel(
            sampler=len(anim.samplers) - 1,
            target=g.AnimationChannelTarget(node=int(k) + 1, path="translation")))
    gltf.animations.append(anim)


# --------------------------------------------------------------------------- import


def import_glb(path) -> RiggedMesh:
    """Read a rigged glTF (``.glb`` or ``.gltf``) back as mesh, skeleton and weights.

    Written for the files of :func:`export_glb`, and reads other skinned
    glTF files too: the first skin is used, with every triangle primitive of
    every mesh node that uses it (in node then primitive order).  Joint
    positions are the bind pose (the inverses of the inverse bind matrices,
    or the node hierarchy's own rest transforms where those agree, which keeps
    the JSON's double precision).  Joint kinds and parts come from the nodes'
    ``extras["skeletor"]``; without them a joint with no child is an ``end``,
    one with several a ``junction``, and one with a single child a
    ``boundary``, and each joint's part is the index of its parent's bone.
    The mesh's parts (:attr:`RiggedMesh.segmentation`) come from
    :func:`rig_segmentation`: the part colours of a file written here with
    ``part_colours=True``, else the skin weights.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    RiggedMesh
        Unpacks as ``mesh, skeleton, weights``.

    Raises
    ------
    GltfError
        The file is missing or unreadable, or is not a rigged glTF (no skin,
        no skinned triangle mesh, missing ``JOINTS_0``/``WEIGHTS_0``...).  The
        message names the file.
    """
    import pygltflib as g

    path = os.fspath(path)
    name = os.path.basename(path) or path
    if not os.path.isfile(path):
        raise GltfError(f"{name}: no such file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pygltflib warns about chunks it skips
            gltf = g.GLTF2().load(path)
    except Exception as exc:  # pygltflib raises many kinds for bad files
        raise GltfError(f"{name}: cannot read the file as glTF ({type(exc).__name__}: {exc})") \
            from None
    if gltf is None or not gltf.asset or not str(gltf.asset.version or "").startswith("2"):
        raise GltfError(f"{name}: not a glTF 2.0 file")
    reader = _AccessorReader(gltf, path, name)
    if not gltf.skins:
        raise GltfError(f"{name}: the file has no skin, so it is not a rigged glTF")
    skin = gltf.skins[0]
    joint_nodes = [int(j) for j in (skin.joints or [])]
    if not joint_nodes:
        raise GltfError(f"{name}: skin 0 has no joints")
    n_nodes = len(gltf.nodes)
    if any(j < 0 or j >= n_nodes for j in joint_nodes):
        raise GltfError(f"{name}: skin 0 names a joint node that does not exist")
    n_joints = len(joint_nodes)

    # -- node hierarchy and rest (default) world matrices
    node_parent = np.full(n_nodes, -1, dtype=np.int64)
    for i, node in enumerate(gltf.nodes):
        for c in node.children or []:
            if not 0 <= c < n_nodes or node_parent[c] >= 0:
                raise GltfError(f"{name}: node {i} has an invalid child {c}")
            node_parent[c] = i
    node_local = np.array([_node_matrix(node) for node in gltf.nodes])
    node_world = _world_matrices(node_local, node_parent, name)

    # -- bind pose
    if skin.inverseBindMatrices is not None:
        ibm = reader.read(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        if len(ibm) != n_joints:
            raise GltfError(f"{name}: skin 0 has {n_joints} joints but {len(ibm)} inverse bind "
                            "matrices")
        try:
            bind = np.linalg.inv(ibm.astype(np.float64))
        except np.linalg.LinAlgError:
            raise GltfError(f"{name}: an inverse bind matrix is singular") from None
    else:
        bind = np.tile(np.eye(4), (n_joints, 1, 1))
    rest = node_world[joint_nodes]
    scale = max(1.0, float(np.abs(bind[:, :3, 3]).max()))
    if np.abs(rest - bind).max() <= 1e-5 * scale:
        bind = rest  # the same pose in double precision
    positions = bind[:, :3, 3]

    # -- joint parents: nearest ancestor node that is a joint
    joint_index = {node: k for k, node in enumerate(joint_nodes)}
    parents = np.full(n_joints, -1, dtype=np.int64)
    for k, node in enumerate(joint_nodes):
        p = int(node_parent[node])
        while p >= 0 and p not in joint_index:
            p = int(node_parent[p])
        parents[k] = joint_index[p] if p >= 0 else -1
    order = _parents_first(parents)
    rank = np.empty(n_joints, dtype=np.int64)
    rank[order] = np.arange(n_joints)
    parents = np.where(parents[order] >= 0, rank[np.maximum(parents[order], 0)], -1)
    joint_nodes = [joint_nodes[k] for k in order]
    positions = positions[order]
    bind = bind[order]

    # -- kinds, parts, names, source joints
    extras = [_skeletor_extras(gltf.nodes[n]) for n in joint_nodes]
    n_children = np.bincount(parents[parents >= 0], minlength=n_joints)
    kinds, parts, source = [], [], []
    parts_recorded = True
    for k, ex in enumerate(extras):
        kind = ex.get("kind")
        if kind not in JOINT_KINDS:
            kind = "end" if n_children[k] == 0 else ("junction" if n_children[k] > 1
                                                      else "boundary")
        kinds.append(kind)
        part = ex.get("part")
        recorded = isinstance(part, int) and not isinstance(part, bool) and part >= 0
        parts_recorded = parts_recorded and recorded
        parts.append(int(part) if recorded else max(int(parents[k]), 0))
        sj = ex.get("source_joint")
        source.append(int(sj) if isinstance(sj, int) and not isinstance(sj, bool) else k)
    names = [gltf.nodes[n].name or f"joint_{k}" for k, n in enumerate(joint_nodes)]
    skeleton = Skeleton(positions=positions, parents=parents, kinds=tuple(kinds),
                        parts=np.array(parts, dtype=np.int64), names=tuple(names))

    # -- the skinned mesh
    vertices, faces, joints, weights, colours, nearest = _read_skinned_primitives(
        gltf, reader, 0, name)
    joints = rank[joints] if joints.size else joints
    if nearest is not None:
        nearest = rank[nearest]
    j4, w4 = _merge_influences(joints, weights)
    totals = w4.sum(axis=1)
    if np.any(totals <= 0):
        raise GltfError(f"{name}: {int((totals <= 0).sum())} vertices have no skin weight")
    w4 = w4 / totals[:, None]
    if nearest is None:
        nearest = j4[:, 0]
    mesh = Mesh(vertices, faces, path=path)
    skin_weights = SkinWeights(j4, w4, nearest)

    # -- pose at the end of the first animation
    pose = None
    if gltf.animations:
        end_local = _animated_locals(gltf, reader, node_local, name)
        end_world = _world_matrices(end_local, node_parent, name)[joint_nodes]
        transforms = end_world @ np.linalg.inv(bind)
        rot = transforms[:, :3, :3]
        par = np.maximum(parents, 0)
        relative = np.einsum("jba,jbc->jac", rot[par], rot)
        relative[parents < 0] = rot[parents < 0]
        u, _, vt = np.linalg.svd(relative)
        pose = Pose(u @ vt)

    scene_extras = {}
    if gltf.scenes:
        scene = gltf.scenes[gltf.scene or 0] if (gltf.scene or 0) < len(gltf.scenes) else None
        scene_extras = _skeletor_extras(scene) if scene is not None else {}
    # -- parts: COLOR_0 names them only in a file this module wrote
    ours = scene_extras.get("format") == FORMAT
    segmentation = rig_segmentation(mesh, skeleton, skin_weights,
                                    colours=colours if ours else None,
                                    parts_recorded=parts_recorded)
    return RiggedMesh(mesh=mesh, skeleton=skeleton, weights=skin_weights, pose=pose,
                      colours=colours, source_joints=np.array(source, dtype=np.int64),
                      articulation_only=bool(scene_extras.get("articulation_only", False)),
                      segmentation=segmentation)


def _skeletor_extras(obj) -> dict:
    extras = getattr(obj, "extras", None)
    if isinstance(extras, dict) and isinstance(extras.get("skeletor"), dict):
        return extras["skeletor"]
    return {}


def _parents_first(parents: np.ndarray) -> np.ndarray:
    """An order of the joints in which each parent comes before its children."""
    n = len(parents)
    if np.all(parents < np.arange(n)):
        return np.arange(n)
    depth = np.zeros(n, dtype=np.int64)
    for k in range(n):
        p, d = parents[k], 0
        while p >= 0:
            p, d = parents[p], d + 1
        depth[k] = d
    return np.argsort(depth, kind="stable")


def _trs_matrix(t, r, s) -> np.ndarray:
    x, y, z, w = r
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = rot * np.asarray(s, float)[None, :]
    m[:3, 3] = t
    return m


def _node_trs(node):
    t = np.asarray(node.translation if node.translation is not None else [0, 0, 0], float)
    r = np.asarray(node.rotation if node.rotation is not None else [0, 0, 0, 1], float)
    s = np.asarray(node.scale if node.scale is not None else [1, 1, 1], float)
    norm = np.linalg.norm(r)
    r = r / norm if norm > 0 else np.array([0.0, 0.0, 0.0, 1.0])
    return t, r, s


def _node_matrix(node) -> np.ndarray:
    if node.matrix is not None and len(node.matrix) == 16:
        return np.asarray(node.matrix, float).reshape(4, 4).T
    return _trs_matrix(*_node_trs(node))


def _world_matrices(local: np.ndarray, parent: np.ndarray, name: str) -> np.ndarray:
    n = len(local)
    world = np.empty_like(local)
    done = np.zeros(n, bool)
    for i in range(n):
        chain = []
        k = i
        while k >= 0 and not done[k]:
            chain.append(k)
            k = int(parent[k])
            if len(chain) > n:
                raise GltfError(f"{name}: the node hierarchy has a cycle")
        for c in reversed(chain):
            p = int(parent[c])
            world[c] = world[p] @ local[c] if p >= 0 else local[c]
            done[c] = True
    return world


def _animated_locals(gltf, reader, node_local: np.ndarray, name: str) -> np.ndarray:
    """Local node matrices at the last keyframe of animation 0 (others at rest)."""
    anim = gltf.animations[0]
    trs = {}
    for channel in anim.channels or []:
        target = channel.target
        if target is None or target.node is None or target.path not in (
                "translation", "rotation", "scale"):
            continue
        if not 0 <= channel.sampler < len(anim.samplers or []):
            raise GltfError(f"{name}: animation 0 has a channel with an invalid sampler")
        sampler = anim.samplers[channel.sampler]
        out = reader.read(sampler.output)
        width = 4 if target.path == "rotation" else 3
        out = out.reshape(-1, width)
        # a cubic-spline sampler stores (in-tangent, value, out-tangent) per key
        value = out[-2] if sampler.interpolation == "CUBICSPLINE" else out[-1]
        node = int(target.node)
        if node not in trs:
            trs[node] = list(_node_trs(gltf.nodes[node]))
        slot = {"translation": 0, "rotation": 1, "scale": 2}[target.path]
        if slot == 1:
            value = value / (np.linalg.norm(value) or 1.0)
        trs[node][slot] = np.asarray(value, float)
    local = node_local.copy()
    for node, (t, r, s) in trs.items():
        local[node] = _trs_matrix(t, r, s)
    return local


class _AccessorReader:
    """Accessor data as numpy arrays (normalised integers scaled to 0..1)."""

    def __init__(self, gltf, path: str, name: str):
        self.gltf = gltf
        self.dir = os.path.dirname(os.path.abspath(path))
        self.name = name
        self._buffers: dict[int, bytes] = {}

    def _buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            if not 0 <= i < len(self.gltf.buffers):
                raise GltfError(f"{self.name}: a buffer view refers to missing buffer {i}")
            uri = self.gltf.buffers[i].uri
            try:
                if uri is None:
                    data = self.gltf.binary_blob()
                    if data is None:
                        raise GltfError(f"{self.name}: buffer {i} has no data")
                elif uri.startswith("data:"):
                    data = base64.b64decode(uri.split(",", 1)[1])
                else:
                    with open(os.path.join(self.dir, urllib.parse.unquote(uri)), "rb") as fh:
                        data = fh.read()
            except (OSError, ValueError, IndexError) as exc:
                raise GltfError(f"{self.name}: cannot read buffer {i} ({exc})") from None
            self._buffers[i] = bytes(data)
        return self._buffers[i]

    def read(self, index) -> np.ndarray:
        name = self.name
        if index is None or not 0 <= index < len(self.gltf.accessors):
            raise GltfError(f"{name}: accessor {index} does not exist")
        acc = self.gltf.accessors[index]
        if acc.sparse is not None:
            raise GltfError(f"{name}: accessor {index} is sparse, which is not supported")
        dtype = _COMPONENT_DTYPE.get(acc.componentType)
        width = _TYPE_SIZE.get(acc.type)
        if dtype is None or width is None:
            raise GltfError(f"{name}: accessor {index} has an unknown component type or type")
        dtype = np.dtype(dtype).newbyteorder("<")
        count = int(acc.count)
        if acc.bufferView is None:
            return np.zeros((count, width), dtype=np.float64)
        if not 0 <= acc.bufferView < len(self.gltf.bufferViews):
            raise GltfError(f"{name}: accessor {index} refers to missing buffer view")
        view = self.gltf.bufferViews[acc.bufferView]
        data = self._buffer(view.buffer)
        start = int(view.byteOffset or 0) + int(acc.byteOffset or 0)
        element = dtype.itemsize * width
        stride = int(view.byteStride or element)
        end = start + stride * (count - 1) + element if count else start
        if end > int(view.byteOffset or 0) + int(view.byteLength) or end > len(data):
            raise GltfError(f"{name}: accessor {index} reads past the end of its buffer")
        if count == 0:
            return np.zeros((0, width), dtype=np.float64)
        if acc.type.startswith("MAT") and dtype.itemsize < 4:
            raise GltfError(f"{name}: accessor {index}: padded matrix columns are not supported")
        raw = np.lib.stride_tricks.as_strided(
            np.frombuffer(data, dtype=np.uint8, count=end - start, offset=start),
            shape=(count, element), strides=(stride, 1))
        arr = np.ascontiguousarray(raw).view(dtype).reshape(count, width)
        if acc.normalized and dtype.kind in "ui":
            info = np.iinfo(dtype)
            return np.maximum(arr.astype(np.float64) / info.max, -1.0)
        return arr.astype(np.float64) if dtype.kind == "f" else arr.astype(np.int64)


def _read_skinned_primitives(gltf, reader, skin_index: int, name: str):
    """Concatenate every triangle primitive of the mesh nodes that use ``skin_index``."""
    mesh_nodes = [n for n in gltf.nodes if n.skin == skin_index and n.mesh is not None]
    if not mesh_nodes:
        raise GltfError(f"{name}: no mesh node uses skin {skin_index}, so nothing is skinned")
    parts = {k: [] for k in ("v", "f", "j", "w", "c", "n")}
    offset = 0
    has_colour = has_nearest = True
    for node in mesh_nodes:
        if not 0 <= node.mesh < len(gltf.meshes):
            raise GltfError(f"{name}: a node refers to missing mesh {node.mesh}")
        for pi, prim in enumerate(gltf.meshes[node.mesh].primitives or []):
            mode = 4 if prim.mode is None else prim.mode
            if mode != 4:
                raise GltfError(f"{name}: mesh {node.mesh} primitive {pi} is not a triangle "
                                f"list (mode {mode})")
            attrs = prim.attributes
            if getattr(attrs, "POSITION", None) is None:
                raise GltfError(f"{name}: mesh {node.mesh} primitive {pi} has no POSITION")
            if getattr(attrs, "JOINTS_0", None) is None or getattr(attrs, "WEIGHTS_0", None) \
                    is None:
                raise GltfError(f"{name}: mesh {node.mesh} primitive {pi} has no JOINTS_0/"
                                "WEIGHTS_0, so it is not skinned")
            v = reader.read(attrs.POSITION)
            nv = len(v)
            if prim.indices is not None:
                f = reader.read(prim.indices).reshape(-1)
            else:
                f = np.arange(nv)
            if len(f) % 3:
                raise GltfError(f"{name}: mesh {node.mesh} primitive {pi} has an index count "
                                "that is not a multiple of 3")
            j = reader.read(attrs.JOINTS_0)
            w = reader.read(attrs.WEIGHTS_0)
            if len(j) != nv or len(w) != nv or j.shape[1] != 4 or w.shape[1] != 4:
                raise GltfError(f"{name}: mesh {node.mesh} primitive {pi}: JOINTS_0/WEIGHTS_0 "
                                "must be VEC4 with one element per vertex")
            extra_j = getattr(attrs, "JOINTS_1", None)
            extra_w = getattr(attrs, "WEIGHTS_1", None)
            if extra_j is not None and extra_w is not None:
                # more than four influences: keep the four largest (renormalised later)
                j = np.concatenate([j, reader.read(extra_j)], axis=1)
                w = np.concatenate([w, reader.read(extra_w)], axis=1)
                top = np.argsort(-w, axis=1, kind="stable")[:, :4]
                j = np.take_along_axis(j, top, axis=1)
                w = np.take_along_axis(w, top, axis=1)
            n_joints = len(gltf.skins[skin_index].joints)
            if j.size and (j.min() < 0 or j.max() >= n_joints):
                raise GltfError(f"{name}: JOINTS_0 refers to joint {int(j.max())} but the skin "
                                f"has {n_joints} joints")
            parts["v"].append(v)
            parts["f"].append(f.reshape(-1, 3) + offset)
            parts["j"].append(j)
            parts["w"].append(w)
            c = getattr(attrs, "COLOR_0", None)
            if c is not None:
                parts["c"].append(reader.read(c)[:, :3])
            else:
                has_colour = False
            nn = getattr(attrs, "_NEAREST", None)
            if nn is not None:
                parts["n"].append(np.rint(reader.read(nn).reshape(-1)).astype(np.int64))
            else:
                has_nearest = False
            offset += nv
    if not parts["v"]:
        raise GltfError(f"{name}: the skinned mesh has no primitives")
    vertices = np.concatenate(parts["v"])
    faces = np.concatenate(parts["f"]).astype(np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise GltfError(f"{name}: triangle indices refer to missing vertices")
    if not np.all(np.isfinite(vertices)):
        raise GltfError(f"{name}: POSITION holds NaN or infinite values")
    weights = np.concatenate(parts["w"])
    if not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise GltfError(f"{name}: WEIGHTS_0 holds negative or non-finite values")
    joints = np.concatenate(parts["j"]).astype(np.int64)
    colours = np.concatenate(parts["c"]) if has_colour else None
    nearest = np.concatenate(parts["n"]) if has_nearest else None
    n_joints = len(gltf.skins[skin_index].joints)
    if nearest is not None and (nearest.min() < 0 or nearest.max() >= n_joints):
        nearest = None
    return vertices, faces, joints, weights, colours, nearest
