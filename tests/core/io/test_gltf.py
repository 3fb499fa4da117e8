"""Rigged glTF export and import (issue 6).

The glTF side is checked two independent ways: the Khronos validator reads
every file (zero errors and zero warnings), and a small evaluator written
here from the glTF spec (node TRS, animation sampling, ``G_j @ IBM_j``
skinning) computes what a viewer shows, which must equal linear blend
skinning under the project's Pose convention.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from skeletor_core.errors import GltfError
from skeletor_core.io import load_mesh_detailed
from skeletor_core.io.gltf import (
    articulation_rig,
    dominant_joints,
    export_glb,
    import_glb,
    part_palette,
    rig_segmentation,
)
from skeletor_core.types import Pose, Segmentation, Skeleton, SkinWeights
from tests.conftest import RIGNET_IDS, shared_data
from tests.gltf_validator import problems, require_validator, validate

# --------------------------------------------------------------------------- fixtures


def _t_skeleton() -> Skeleton:
    """A junction at the origin with three arms (-x, +x, -y), with nodes and a boundary."""
    pos = [
        (0, 0, 0),                                            # 0 junction (root)
        (-1 / 3, 0, 0), (-2 / 3, 0, 0), (-1.0, 0.02, 0),      # 1, 2 nodes, 3 end
        (0.25, 0, 0), (0.5, 0.01, 0), (0.75, 0, 0), (1.0, 0, 0),  # 4 node, 5 boundary, 6 node, 7 end
        (0, -0.5, 0), (0, -1.0, 0),                           # 8 node, 9 end
    ]
    parents = [-1, 0, 1, 2, 0, 4, 5, 6, 0, 8]
    kinds = ("junction", "node", "node", "end", "node", "boundary", "node", "end", "node", "end")
    parts = [0, 1, 1, 1, 2, 2, 3, 3, 4, 4]
    names = ("hips", "arm_l_1", "arm_l_2", "arm_l_end", "arm_r_1", "elbow_r", "arm_r_2",
             "arm_r_end", "leg_1", "leg_end")
    return Skeleton(np.array(pos, float), parents, kinds, parts, names)


def _segment_weights(vertices: np.ndarray, skel: Skeleton, rng) -> SkinWeights:
    """Weights to the segment ending at each joint, blended near its start, plus noise.

    Some rows get extra small influences and repeated joints, to exercise the
    merging and float32 renormalisation of the exporter.
    """
    ends = np.flatnonzero(skel.parents >= 0)
    a = skel.positions[skel.parents[ends]]
    b = skel.positions[ends]
    ab = b - a
    t = np.clip(np.einsum("vsc,sc->vs", vertices[:, None] - a, ab) / (ab * ab).sum(1), 0, 1)
    d = np.linalg.norm(vertices[:, None] - (a + t[..., None] * ab), axis=2)
    s = np.argmin(d, axis=1)
    tv = t[np.arange(len(vertices)), s]
    joint = ends[s]
    prev = skel.parents[joint]
    nv = len(vertices)
    J = np.zeros((nv, 4), np.int64)
    W = np.zeros((nv, 4))
    J[:, 0] = joint
    blend = np.clip(tv / 0.4 + 0.5, 0.5, 1.0)
    W[:, 0] = blend
    J[:, 1] = prev
    W[:, 1] = 1.0 - blend
    extra = rng.random(nv) < 0.4
    J[extra, 2] = rng.integers(0, skel.n_joints, extra.sum())
    W[extra, 2] = 0.03 * rng.random(extra.sum())
    dup = rng.random(nv) < 0.1
    J[dup, 3] = J[dup, 0]
    W[dup, 3] = 0.05
    W[W == 0] = 0.0
    J[W == 0] = 0
    W /= W.sum(axis=1, keepdims=True)
    return SkinWeights(J, W, joint)


@pytest.fixture(scope="module")
def t_rig(t_shape):
    skel = _t_skeleton()
    weights = _segment_weights(t_shape.vertices, skel, np.random.default_rng(7))
    # parts of faces: the part of the segment most of its vertices follow
    vpart = skel.parts[weights.nearest]
    labels = np.max(vpart[t_shape.faces], axis=1)
    seg = Segmentation(labels, int(skel.parts.max()) + 1)
    return t_shape, skel, weights, seg


def _random_pose(skel: Skeleton, rng, rigid_bones: bool = False, max_deg: float = 60.0) -> Pose:
    """Random rotations; with ``rigid_bones`` only on the first segment of each bone."""
    rot = Rotation.from_rotvec(rng.normal(size=(skel.n_joints, 3)) * np.radians(max_deg) / 2)
    mats = rot.as_matrix()
    if rigid_bones:
        _, _, kept, _ = articulation_rig(skel)
        keep = np.zeros(skel.n_joints, bool)
        keep[kept] = True
        inside = (skel.parents >= 0) & ~keep[np.maximum(skel.parents, 0)]
        mats[inside] = np.eye(3)
    return Pose(mats)


# --------------------------------------------------------------------------- reference maths


def reference_transforms(skel: Skeleton, pose: Pose):
    """``(M, c)`` per joint with ``T_j(x) = M_j x + c_j``, straight from the Pose docstring."""
    n = skel.n_joints
    M = np.zeros((n, 3, 3))
    c = np.zeros((n, 3))
    for j in range(n):
        p = skel.parents[j]
        pivot = skel.positions[p] if p >= 0 else skel.positions[j]
        R = pose.rotations[j]
        # Rot(R about pivot): x -> R (x - pivot) + pivot
        if p < 0:
            M[j], c[j] = R, pivot - R @ pivot
        else:
            M[j] = M[p] @ R
            c[j] = M[p] @ (pivot - R @ pivot) + c[p]
    return M, c


def reference_lbs(vertices, skel, weights, pose):
    M, c = reference_transforms(skel, pose)
    moved = np.einsum("jab,vb->vja", M, vertices) + c[None]  # (V, J, 3)
    dense = weights.dense(skel.n_joints)
    return np.einsum("vj,vja->va", dense, moved)


def reference_joints(skel, pose):
    M, c = reference_transforms(skel, pose)
    return np.einsum("jab,jb->ja", M, skel.positions) + c


# --------------------------------------------------------------------------- a glTF viewer


class Viewer:
    """What a glTF viewer computes from our files, written from the spec."""

    def __init__(self, path):
        import pygltflib

        self.g = pygltflib.GLTF2().load(str(path))
        self.blob = self.g.binary_blob()

    def accessor(self, i):
        acc = self.g.accessors[i]
        view = self.g.bufferViews[acc.bufferView]
        dtype = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[
            acc.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
        assert view.byteStride in (None, 0)
        arr = np.frombuffer(self.blob, dtype, acc.count * width,
                            view.byteOffset + (acc.byteOffset or 0))
        return arr.reshape(acc.count, width)

    @property
    def primitive(self):
        return self.g.meshes[0].primitives[0]

    def locals(self, time=None):
        out = []
        for i, node in enumerate(self.g.nodes):
            t = np.array(node.translation or [0, 0, 0], float)
            q = np.array(node.rotation or [0, 0, 0, 1], float)
            if time is not None and self.g.animations:
                for ch in self.g.animations[0].channels:
                    if ch.target.node != i:
                        continue
                    s = self.g.animations[0].samplers[ch.sampler]
                    times = self.accessor(s.input).ravel().astype(float)
                    values = self.accessor(s.output).astype(float)
                    tt = np.clip(time, times[0], times[-1])
                    if ch.target.path == "translation":
                        t = np.array([np.interp(tt, times, values[:, k]) for k in range(3)])
                    else:
                        q = Slerp(times, Rotation.from_quat(values))([tt]).as_quat()[0]
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(q).as_matrix()
            m[:3, 3] = t
            out.append(m)
        return out

    def world(self, time=None):
        local = self.locals(time)
        parent = {c: i for i, n in enumerate(self.g.nodes) for c in (n.children or [])}
        world = {}

        def get(i):
            if i not in world:
                world[i] = get(parent[i]) @ local[i] if i in parent else local[i]
            return world[i]

        return np.array([get(i) for i in range(len(self.g.nodes))])

    def skinned(self, time=None):
        skin = self.g.skins[0]
        ibm = self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        joint_mats = self.world(time)[skin.joints] @ ibm.astype(float)
        attrs = self.primitive.attributes
        v = self.accessor(attrs.POSITION).astype(float)
        j = self.accessor(attrs.JOINTS_0).astype(int)
        w = self.accessor(attrs.WEIGHTS_0).astype(float)
        m = np.einsum("vk,vkab->vab", w, joint_mats[j])
        return np.einsum("vab,vb->va", m[:, :3, :3], v) + m[:, :3, 3]

    def end_time(self):
        s = self.g.animations[0].samplers[0]
        return float(self.accessor(s.input).max())

    def key_times(self):
        s = self.g.animations[0].samplers[0]
        return self.accessor(s.input).ravel().astype(float)


# --------------------------------------------------------------------------- validator

VARIANTS = [
    dict(),
    dict(part_colours=True),
    dict(articulation_only=True),
    dict(articulation_only=True, part_colours=True),
    dict(pose=True),
    dict(pose=True, animate=True),
    dict(pose=True, animate=True, part_colours=True),
    dict(pose=True, articulation_only=True),
    dict(pose=True, animate=True, articulation_only=True),
    dict(pose=True, animate=True, articulation_only=True, part_colours=True),
]


def _export_variant(path, mesh, skel, weights, seg, pose, variant):
    kw = dict(variant)
    if kw.pop("pose", False):
        kw["pose"] = pose
    export_glb(path, mesh, skel, weights, segmentation=seg, **kw)


def test_validator_accepts_every_variant_of_a_generated_rig(t_rig, tmp_path):
    require_validator()
    mesh, skel, weights, seg = t_rig
    pose = _random_pose(skel, np.random.default_rng(3))
    paths = []
    for i, variant in enumerate(VARIANTS):
        p = tmp_path / f"variant{i}.glb"
        _export_variant(p, mesh, skel, weights, seg, pose, variant)
        paths.append(p)
    results = validate(*paths)
    assert len(results) == len(VARIANTS)
    for variant, summary in zip(VARIANTS, results):
        assert problems(summary) == [], variant
        assert summary["errors"] == 0 and summary["warnings"] == 0, variant


def _scale_weights_in_file(src, dst, factor):
    """Rewrite a .glb with every WEIGHTS_0 value multiplied by ``factor``."""
    import pygltflib

    g = pygltflib.GLTF2().load(str(src))
    blob = bytearray(g.binary_blob())
    acc = g.accessors[g.meshes[0].primitives[0].attributes.WEIGHTS_0]
    view = g.bufferViews[acc.bufferView]
    start = view.byteOffset + (acc.byteOffset or 0)
    w = np.frombuffer(bytes(blob[start:start + acc.count * 16]), np.float32) * np.float32(factor)
    blob[start:start + acc.count * 16] = w.astype(np.float32).tobytes()
    g.set_binary_blob(bytes(blob))
    g.save_binary(str(dst))


def test_validator_rejects_weights_scaled_by_0_7(t_rig, tmp_path):
    require_validator()
    mesh, skel, weights, seg = t_rig
    good = tmp_path / "good.glb"
    bad = tmp_path / "bad.glb"
    export_glb(good, mesh, skel, weights)
    _scale_weights_in_file(good, bad, 0.7)
    ok, broken = validate(good, bad)
    assert problems(ok) == []
    assert broken["errors"] > 0
    codes = {m["code"] for m in broken["messages"] if m["severity"] == "error"}
    assert "ACCESSOR_WEIGHTS_NON_NORMALIZED" in codes
    assert problems(broken)


def test_validator_accepts_a_forest_and_many_joints(tmp_path, cylinder):
    """Two roots (the Armature node is their common root) and > 256 joints (uint16 JOINTS_0)."""
    require_validator()
    n = 300
    y = np.linspace(-1, 1, n)
    pos = np.c_[np.zeros(n), y, np.zeros(n)]
    parents = np.arange(-1, n - 1)
    parents[n // 2] = -1  # a second tree
    kinds = ["node"] * n
    for j in (0, n // 2 - 1, n // 2, n - 1):
        kinds[j] = "end"
    skel = Skeleton(pos, parents, tuple(kinds), np.zeros(n, int))
    nearest = np.clip(np.searchsorted(y, cylinder.vertices[:, 1]), 0, n - 1)
    J = np.zeros((cylinder.n_vertices, 4), int)
    J[:, 0] = nearest
    W = np.zeros((cylinder.n_vertices, 4))
    W[:, 0] = 1
    weights = SkinWeights(J, W, nearest)
    pose = _random_pose(skel, np.random.default_rng(5), max_deg=4)
    full = tmp_path / "forest.glb"
    anim = tmp_path / "forest_anim.glb"
    art = tmp_path / "forest_art.glb"
    export_glb(full, cylinder, skel, weights)
    export_glb(anim, cylinder, skel, weights, pose=pose, animate=True)
    export_glb(art, cylinder, skel, weights, articulation_only=True)
    for summary in validate(full, anim, art):
        assert problems(summary) == []
    g = Viewer(full).g
    assert g.accessors[g.meshes[0].primitives[0].attributes.JOINTS_0].componentType == 5123
    assert import_glb(art).skeleton.n_joints == 4


# --------------------------------------------------------------------------- structure


def test_file_structure(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "rig.glb"
    export_glb(p, mesh, skel, weights, segmentation=seg, part_colours=True)
    v = Viewer(p)
    g = v.g
    assert len(g.skins) == 1 and len(g.meshes) == 1
    skin = g.skins[0]
    assert [g.nodes[k].name for k in skin.joints] == list(skel.names)
    for j, k in enumerate(skin.joints):
        node = g.nodes[k]
        assert node.rotation is None and node.matrix is None
        p_par = skel.positions[skel.parents[j]] if skel.parents[j] >= 0 else 0.0
        np.testing.assert_allclose(node.translation, skel.positions[j] - p_par, atol=1e-12)
        assert node.extras["skeletor"]["kind"] == skel.kinds[j]
        assert node.extras["skeletor"]["part"] == skel.parts[j]
        assert sorted(g.nodes[c].name for c in node.children or []) == sorted(
            skel.names[c] for c in skel.children[j])
    ibm = v.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    np.testing.assert_allclose(ibm[:, :3, 3], -skel.positions, atol=1e-6)
    np.testing.assert_allclose(ibm[:, :3, :3], np.broadcast_to(np.eye(3), (10, 3, 3)))
    w = v.accessor(v.primitive.attributes.WEIGHTS_0)
    j = v.accessor(v.primitive.attributes.JOINTS_0)
    total = ((w[:, 0] + w[:, 1]) + w[:, 2]) + w[:, 3]  # float32, in slot order
    assert np.all(np.abs(total - np.float32(1)) <= 2e-7 * (w > 0).sum(axis=1))
    assert np.all(j[w == 0] == 0)
    np.testing.assert_allclose(
        np.sort(SkinWeights(j.astype(int), w.astype(float), weights.nearest).dense(10), axis=1),
        np.sort(weights.dense(10), axis=1), atol=1e-6)
    colours = v.accessor(v.primitive.attributes.COLOR_0)
    assert colours.shape == (mesh.n_vertices, 3)
    assert len(np.unique(colours, axis=0)) == len(np.unique(seg.face_labels))
    palette = part_palette(seg.count)
    linear = np.where(palette <= 0.04045, palette / 12.92, ((palette + 0.055) / 1.055) ** 2.4)
    lo = np.full(mesh.n_vertices, seg.count)
    hi = np.full(mesh.n_vertices, -1)
    np.minimum.at(lo, mesh.faces.ravel(), np.repeat(seg.face_labels, 3))
    np.maximum.at(hi, mesh.faces.ravel(), np.repeat(seg.face_labels, 3))
    inner = lo == hi  # every face around the vertex in one part
    assert inner.sum() > 0.8 * mesh.n_vertices
    np.testing.assert_allclose(colours[inner], linear[lo[inner]], atol=1e-6)
    n = np.linalg.norm(v.accessor(v.primitive.attributes.NORMAL), axis=1)
    np.testing.assert_allclose(n, 1.0, atol=1e-6)


def test_vertex_order_contract(t_rig, tmp_path):
    """The file's vertices and triangles are the mesh's, in order, also as trimesh reads them."""
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "rig.glb"
    export_glb(p, mesh, skel, weights, segmentation=seg, part_colours=True)
    v = Viewer(p)
    np.testing.assert_allclose(v.accessor(v.primitive.attributes.POSITION), mesh.vertices,
                               atol=1e-6)
    np.testing.assert_array_equal(v.accessor(v.primitive.indices).reshape(-1, 3), mesh.faces)
    loaded = load_mesh_detailed(p)  # the project's own loader (trimesh)
    np.testing.assert_allclose(loaded.mesh.vertices, mesh.vertices, atol=1e-6)
    np.testing.assert_array_equal(loaded.mesh.faces, mesh.faces)
    np.testing.assert_array_equal(loaded.source_vertex, np.arange(mesh.n_vertices))


def test_part_colours_without_segmentation_follow_the_heaviest_joint(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    p = tmp_path / "rig.glb"
    export_glb(p, mesh, skel, weights, part_colours=True)
    colours = import_glb(p).colours
    heaviest = weights.joints[np.arange(mesh.n_vertices), np.argmax(weights.weights, axis=1)]
    palette = part_palette(int(skel.parts.max()) + 1)
    linear = np.where(palette <= 0.04045, palette / 12.92, ((palette + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(colours, linear[skel.parts[heaviest]], atol=1e-6)


def test_joint_names_say_something_and_are_unique(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    unnamed = Skeleton(skel.positions, skel.parents, skel.kinds, skel.parts)  # joint_0...
    p = tmp_path / "unnamed.glb"
    export_glb(p, mesh, unnamed, weights)
    assert import_glb(p).skeleton.names == (
        "part0_1", "part1_1", "part1_2", "part1_3", "part2_1", "part2_2", "part3_1", "part3_2",
        "part4_1", "part4_2")
    q = tmp_path / "unnamed_art.glb"
    export_glb(q, mesh, unnamed, weights, articulation_only=True)
    assert import_glb(q).skeleton.names == ("part0_1", "part1_1", "part2_1", "part3_1",
                                            "part4_1")
    twice = Skeleton(skel.positions, skel.parents, skel.kinds, skel.parts,
                     names=("arm",) * 5 + ("leg",) * 5)
    r = tmp_path / "twice.glb"
    export_glb(r, mesh, twice, weights)
    names = import_glb(r).skeleton.names
    assert len(set(names)) == 10 and names[:2] == ("arm", "arm.1")


# --------------------------------------------------------------------------- round trip


def test_round_trip_keeps_mesh_skeleton_weights_and_poses(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "rig.glb"
    export_glb(p, mesh, skel, weights)
    rigged = import_glb(p)
    m2, s2, w2 = rigged
    assert np.abs(m2.vertices - mesh.vertices).max() <= 1e-6
    np.testing.assert_array_equal(m2.faces, mesh.faces)
    np.testing.assert_allclose(s2.positions, skel.positions, atol=1e-12)
    np.testing.assert_array_equal(s2.parents, skel.parents)
    assert s2.kinds == skel.kinds and s2.names == skel.names
    np.testing.assert_array_equal(s2.parts, skel.parts)
    assert np.abs(w2.dense(10) - weights.dense(10)).max() <= 1e-4
    np.testing.assert_array_equal(w2.nearest, weights.nearest)
    assert rigged.pose is None and not rigged.articulation_only
    np.testing.assert_array_equal(rigged.source_joints, np.arange(10))
    pose = _random_pose(skel, np.random.default_rng(11))
    np.testing.assert_allclose(reference_lbs(m2.vertices, s2, w2, pose),
                               reference_lbs(mesh.vertices, skel, weights, pose), atol=1e-5)


def test_round_trip_of_an_animation_gives_back_the_pose(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    pose = _random_pose(skel, np.random.default_rng(12))
    p = tmp_path / "anim.glb"
    export_glb(p, mesh, skel, weights, pose=pose, animate=True)
    rigged = import_glb(p)
    np.testing.assert_allclose(rigged.skeleton.positions, skel.positions, atol=1e-12)
    assert rigged.pose is not None
    np.testing.assert_allclose(rigged.pose.rotations, pose.rotations, atol=1e-6)


# --------------------------------------------------------------------------- poses


def test_animation_shows_the_lbs_pose(t_rig, tmp_path):
    """At the last key the viewer shows LBS of the pose, at every key LBS of the partial pose."""
    mesh, skel, weights, _ = t_rig
    pose = _random_pose(skel, np.random.default_rng(21), max_deg=90)
    p = tmp_path / "anim.glb"
    export_glb(p, mesh, skel, weights, pose=pose, animate=True, duration=2.0)
    v = Viewer(p)
    np.testing.assert_allclose(v.skinned(None), mesh.vertices, atol=2e-6)  # rest without playing
    times = v.key_times()
    assert times[0] == 0 and times[-1] == pytest.approx(2.0)
    # keys no more than 10 degrees apart
    angle = np.degrees(np.linalg.norm(Rotation.from_matrix(pose.rotations).as_rotvec(), axis=1))
    assert len(times) - 1 >= angle.max() / 10
    rotvec = Rotation.from_matrix(pose.rotations).as_rotvec()
    for t in times[[0, len(times) // 2, -1]]:
        f = t / times[-1]
        partial = Pose(Rotation.from_rotvec(rotvec * f).as_matrix())
        np.testing.assert_allclose(v.skinned(t), reference_lbs(mesh.vertices, skel, weights,
                                                               partial), atol=1e-5)
    # channels: a rotation for every rotated joint, a translation only where it moves
    channels = [(v.g.nodes[c.target.node].name, c.target.path)
                for c in v.g.animations[0].channels]
    rotated = {skel.names[j] for j in range(10)}
    assert {n for n, path in channels if path == "rotation"} == rotated
    moved = {n for n, path in channels if path == "translation"}
    assert moved == {skel.names[j] for j in range(10) if skel.parents[j] >= 0}


def test_animation_writes_only_the_channels_a_pose_needs(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    rot = np.tile(np.eye(3), (10, 1, 1))
    rot[5] = Rotation.from_euler("z", 40, degrees=True).as_matrix()  # the elbow's segment
    p = tmp_path / "anim.glb"
    export_glb(p, mesh, skel, weights, pose=Pose(rot), animate=True)
    v = Viewer(p)
    channels = sorted((v.g.nodes[c.target.node].name, c.target.path)
                      for c in v.g.animations[0].channels)
    assert channels == [("elbow_r", "rotation"), ("elbow_r", "translation")]
    np.testing.assert_allclose(v.skinned(v.end_time()),
                               reference_lbs(mesh.vertices, skel, weights, Pose(rot)), atol=1e-5)
    # the identity pose has nothing to animate
    q = tmp_path / "still.glb"
    export_glb(q, mesh, skel, weights, pose=Pose.identity(10), animate=True)
    assert not Viewer(q).g.animations


def test_baked_pose_is_the_new_rest_pose(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    pose = _random_pose(skel, np.random.default_rng(31))
    p = tmp_path / "baked.glb"
    export_glb(p, mesh, skel, weights, pose=pose)
    want = reference_lbs(mesh.vertices, skel, weights, pose)
    v = Viewer(p)
    assert not v.g.animations
    np.testing.assert_allclose(v.skinned(), want, atol=2e-6)
    m2, s2, w2 = import_glb(p)
    np.testing.assert_allclose(m2.vertices, want, atol=2e-6)
    np.testing.assert_allclose(s2.positions, reference_joints(skel, pose), atol=1e-9)
    np.testing.assert_array_equal(m2.faces, mesh.faces)
    # a given posed mesh (e.g. the Laplacian result) is baked as it is
    q = tmp_path / "given.glb"
    given = want + 0.001
    export_glb(q, mesh, skel, weights, pose=pose, posed_vertices=given)
    np.testing.assert_allclose(import_glb(q).mesh.vertices, given, atol=2e-6)


# --------------------------------------------------------------------------- articulation only


def test_articulation_rig_merges_node_weights_into_the_joint_ending_their_bone():
    skel = _t_skeleton()
    reduced, _, kept, owner = articulation_rig(skel)
    np.testing.assert_array_equal(kept, [0, 3, 5, 7, 9])
    assert reduced.names == ("hips", "arm_l_end", "elbow_r", "arm_r_end", "leg_end")
    np.testing.assert_array_equal(reduced.parents, [-1, 0, 0, 2, 0])
    # nodes 1, 2 -> arm_l_end; 4 -> elbow_r; 6 -> arm_r_end; 8 -> leg_end
    np.testing.assert_array_equal(owner, [0, 1, 1, 1, 2, 2, 3, 3, 4, 4])
    J = np.array([[1, 2, 0, 0], [4, 5, 6, 0], [8, 0, 0, 0]])
    W = np.array([[0.5, 0.3, 0.2, 0], [0.2, 0.3, 0.5, 0], [1, 0, 0, 0]])
    _, w, _, _ = articulation_rig(skel, SkinWeights(J, W, J[:, 0]))
    np.testing.assert_array_equal(w.joints, [[1, 0, 0, 0], [2, 3, 0, 0], [4, 0, 0, 0]])
    np.testing.assert_allclose(w.weights, [[0.8, 0.2, 0, 0], [0.5, 0.5, 0, 0], [1, 0, 0, 0]])
    np.testing.assert_array_equal(w.nearest, [1, 2, 4])


def test_articulation_only_export_deforms_like_the_full_rig(t_rig, tmp_path):
    """Under poses that turn each bone rigidly about its root, both files show the same mesh."""
    mesh, skel, weights, _ = t_rig
    pose = _random_pose(skel, np.random.default_rng(41), rigid_bones=True, max_deg=80)
    want = reference_lbs(mesh.vertices, skel, weights, pose)
    full = tmp_path / "full.glb"
    art = tmp_path / "art.glb"
    export_glb(full, mesh, skel, weights, pose=pose, animate=True)
    export_glb(art, mesh, skel, weights, pose=pose, animate=True, articulation_only=True)
    vf, va = Viewer(full), Viewer(art)
    np.testing.assert_allclose(vf.skinned(vf.end_time()), want, atol=1e-5)
    np.testing.assert_allclose(va.skinned(va.end_time()), want, atol=1e-5)
    # the reduced rig read back, posed with the pose read back, is the same again
    rigged = import_glb(art)
    assert rigged.articulation_only and rigged.skeleton.n_joints == 5
    np.testing.assert_array_equal(rigged.source_joints, [0, 3, 5, 7, 9])
    np.testing.assert_allclose(
        reference_lbs(rigged.mesh.vertices, rigged.skeleton, rigged.weights, rigged.pose),
        want, atol=1e-5)
    # baked: the same posed mesh, the kept joints at their posed places
    baked = tmp_path / "art_baked.glb"
    export_glb(baked, mesh, skel, weights, pose=pose, articulation_only=True)
    m2, s2, _ = import_glb(baked)
    np.testing.assert_allclose(m2.vertices, want, atol=2e-6)
    np.testing.assert_allclose(s2.positions, reference_joints(skel, pose)[[0, 3, 5, 7, 9]],
                               atol=1e-9)


def test_articulation_only_keeps_kept_joint_transforms_under_bending(t_rig, tmp_path):
    """A pose that bends bones at nodes: the kept joints still land where the full rig puts them."""
    mesh, skel, weights, _ = t_rig
    pose = _random_pose(skel, np.random.default_rng(43))
    art = tmp_path / "art.glb"
    export_glb(art, mesh, skel, weights, pose=pose, animate=True, articulation_only=True)
    v = Viewer(art)
    world = v.world(v.end_time())[v.g.skins[0].joints]
    np.testing.assert_allclose(world[:, :3, 3], reference_joints(skel, pose)[[0, 3, 5, 7, 9]],
                               atol=1e-5)


# --------------------------------------------------------------------------- errors


def test_import_rejects_files_that_are_not_rigged(tmp_path, cylinder):
    missing = tmp_path / "nothere.glb"
    with pytest.raises(GltfError, match="nothere.glb: no such file"):
        import_glb(missing)
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"glTF\x02\x00\x00\x00garbage that is not a glb")
    with pytest.raises(GltfError, match="garbage.glb: cannot read"):
        import_glb(garbage)
    plain = tmp_path / "plain.glb"
    cylinder.trimesh().export(plain)
    with pytest.raises(GltfError, match="plain.glb: the file has no skin"):
        import_glb(plain)
    text = tmp_path / "notes.gltf"
    text.write_text("this is not json")
    with pytest.raises(GltfError, match="notes.gltf"):
        import_glb(text)


def _tamper_json(src, dst, edit):
    """Rewrite the JSON chunk of a .glb through ``edit(dict)``."""
    data = src.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    edit(doc)
    raw = json.dumps(doc).encode()
    raw += b" " * (-len(raw) % 4)
    rest = data[20 + length:]
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(raw) + len(rest))
    out += struct.pack("<II", len(raw), 0x4E4F534A) + raw + rest
    dst.write_bytes(out)


def test_import_names_what_is_missing(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    good = tmp_path / "good.glb"
    export_glb(good, mesh, skel, weights)

    def drop_weights(doc):
        del doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"]

    def unskin(doc):
        for node in doc["nodes"]:
            node.pop("skin", None)

    def lines(doc):
        doc["meshes"][0]["primitives"][0]["mode"] = 1

    for edit, message in ((drop_weights, "no JOINTS_0/WEIGHTS_0"),
                          (unskin, "no mesh node uses skin 0"),
                          (lines, "not a triangle list")):
        bad = tmp_path / f"{edit.__name__}.glb"
        _tamper_json(good, bad, edit)
        with pytest.raises(GltfError, match=f"{bad.name}: .*{message}"):
            import_glb(bad)


def test_import_of_a_foreign_rig_without_extras(t_rig, tmp_path):
    """Kinds come from the hierarchy when the file has no skeletor extras."""
    mesh, skel, weights, _ = t_rig
    good = tmp_path / "good.glb"
    export_glb(good, mesh, skel, weights)
    bare = tmp_path / "bare.glb"

    def strip(doc):
        for node in doc["nodes"]:
            node.pop("extras", None)
        doc["scenes"][0].pop("extras", None)

    _tamper_json(good, bare, strip)
    rigged = import_glb(bare)
    assert rigged.skeleton.kinds == ("junction", "boundary", "boundary", "end", "boundary",
                                     "boundary", "boundary", "end", "boundary", "end")
    np.testing.assert_allclose(rigged.skeleton.positions, skel.positions, atol=1e-12)


# --------------------------------------------------------------------------- parts of an imported rig


def _face_mode(vertex_labels, faces, fallback):
    """The label two or three of a face's vertices share, else ``fallback``."""
    a, b, c = vertex_labels[faces].T
    return np.where((a == b) | (a == c), a, np.where(b == c, b, fallback))


def test_imported_parts_come_from_the_part_colours(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "coloured.glb"
    export_glb(p, mesh, skel, weights, segmentation=seg, part_colours=True)
    got = import_glb(p).segmentation
    assert got.count == seg.count and len(got.face_labels) == mesh.n_faces
    # the part each vertex was written with: the label most of its faces carry
    counts = np.zeros((mesh.n_vertices, seg.count))
    np.add.at(counts, (mesh.faces.ravel(), np.repeat(seg.face_labels, 3)), 1)
    vertex = np.argmax(counts, axis=1)
    a, b, c = vertex[mesh.faces].T
    agreed = (a == b) | (a == c) | (b == c)
    np.testing.assert_array_equal(got.face_labels[agreed],
                                  _face_mode(vertex, mesh.faces, -1)[agreed])
    assert np.mean(got.face_labels == seg.face_labels) > 0.99


def test_imported_parts_without_colours_come_from_the_skin(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "plain.glb"
    export_glb(p, mesh, skel, weights, segmentation=seg)
    rigged = import_glb(p)
    assert rigged.colours is None
    got = rigged.segmentation
    assert got.count == seg.count
    assert np.mean(got.face_labels == seg.face_labels) > 0.97
    # a face all of whose vertices follow one part's segments only is in that part
    part_w = np.zeros((mesh.n_vertices, seg.count))
    rows = np.repeat(np.arange(mesh.n_vertices), 4)
    np.add.at(part_w, (rows, skel.parts[weights.joints].ravel()), weights.weights.ravel())
    pure = part_w.max(axis=1) >= 1 - 1e-6
    only = np.argmax(part_w, axis=1)
    rigid = pure[mesh.faces].all(axis=1) & (only[mesh.faces] == only[mesh.faces][:, :1]).all(1)
    assert rigid.sum() > mesh.n_faces // 10, rigid.sum()
    np.testing.assert_array_equal(got.face_labels[rigid], only[mesh.faces[rigid, 0]])
    # the same as asking for it directly
    again = rig_segmentation(mesh, skel, weights)
    np.testing.assert_array_equal(again.face_labels, got.face_labels)


def test_colours_that_are_not_part_colours_are_not_read_as_parts(t_rig):
    mesh, skel, weights, _ = t_rig
    plain = rig_segmentation(mesh, skel, weights)
    painted = np.random.default_rng(3).random((mesh.n_vertices, 3))
    np.testing.assert_array_equal(
        rig_segmentation(mesh, skel, weights, colours=painted).face_labels, plain.face_labels)
    with pytest.raises(ValueError, match="colours must have shape"):
        rig_segmentation(mesh, skel, weights, colours=painted[:10])


def test_foreign_rig_parts_are_the_bones_of_the_dominant_joints(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    good = tmp_path / "good.glb"
    export_glb(good, mesh, skel, weights, segmentation=seg, part_colours=True)
    bare = tmp_path / "bare.glb"

    def strip(doc):
        for node in doc["nodes"]:
            node.pop("extras", None)
        doc["scenes"][0].pop("extras", None)

    _tamper_json(good, bare, strip)
    rigged = import_glb(bare)
    assert rigged.colours is not None  # COLOR_0 is there, but nothing says it is parts
    got = rigged.segmentation
    # without kinds every joint is an articulation: a bone per segment, so faces share
    # a label exactly when they share a dominant joint
    dominant = dominant_joints(mesh.faces, rigged.weights, rigged.skeleton.n_joints)
    used = np.unique(dominant)
    assert got.count == len(used) > 1
    pairs = np.unique(np.stack([dominant, got.face_labels]), axis=1)
    assert pairs.shape[1] == len(used) == len(np.unique(got.face_labels))


def test_dominant_joint_sums_each_joints_weight_over_the_face():
    faces = np.array([[0, 1, 2], [1, 2, 3]])
    weights = SkinWeights(np.array([[0, 1, 0, 0], [1, 2, 0, 0], [2, 1, 0, 0], [2, 0, 0, 0]]),
                          np.array([[0.6, 0.4, 0, 0], [0.5, 0.5, 0, 0], [0.7, 0.3, 0, 0],
                                    [1.0, 0, 0, 0]]),
                          np.array([0, 1, 2, 2]))
    # face 0: joint 0 0.6, joint 1 0.4 + 0.5 + 0.3 = 1.2, joint 2 0.5 + 0.7 = 1.2 (tie: 1)
    # face 1: joint 1 0.8, joint 2 2.2
    np.testing.assert_array_equal(dominant_joints(faces, weights, 3), [1, 2])


def test_export_validates_its_input(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    p = tmp_path / "x.glb"
    short = SkinWeights(weights.joints[:-1], weights.weights[:-1], weights.nearest[:-1])
    with pytest.raises(ValueError, match="one row per mesh vertex"):
        export_glb(p, mesh, skel, short)
    with pytest.raises(ValueError, match=r"pose.rotations must have shape \(10, 3, 3\)"):
        export_glb(p, mesh, skel, weights, pose=Pose.identity(3))
    with pytest.raises(ValueError, match="animate=True needs a pose"):
        export_glb(p, mesh, skel, weights, animate=True)
    bad = np.tile(np.eye(3), (10, 1, 1))
    bad[2] *= 2
    with pytest.raises(ValueError, match=r"pose.rotations\[2\] is not a proper rotation"):
        export_glb(p, mesh, skel, weights, pose=Pose(bad))
    zero = SkinWeights(weights.joints, np.where(np.arange(mesh.n_vertices)[:, None] == 4, 0,
                                                weights.weights), weights.nearest)
    with pytest.raises(ValueError, match="first: vertex 4"):
        export_glb(p, mesh, skel, zero)
    with pytest.raises(ValueError, match="segmentation must label"):
        export_glb(p, mesh, skel, weights, segmentation=Segmentation([0], 1))
    oob = SkinWeights(np.where(weights.joints == 0, 10, weights.joints), weights.weights,
                      weights.nearest)
    with pytest.raises(ValueError, match="weights.joints must index"):
        export_glb(p, mesh, skel, oob)
    assert not p.exists()


# --------------------------------------------------------------------------- real rigs


@pytest.mark.shared_data
@pytest.mark.parametrize("model", RIGNET_IDS)
def test_validator_accepts_the_rig_of_every_rignet_model(model, tmp_path):
    require_validator()
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    mesh = load_mesh(shared_data("rignet", f"{model}_remesh.obj"))
    session = read_sketch(shared_data("rignet", "sketches", f"{model}.careful.sketch.json"))
    result = rig(mesh, session)
    skel, weights = result.skeleton, result.weights
    pose = _random_pose(skel, np.random.default_rng(int(model)), rigid_bones=True, max_deg=40)
    paths = []
    for i, variant in enumerate(VARIANTS):
        p = tmp_path / f"{model}_{i}.glb"
        _export_variant(p, mesh, skel, weights, result.segmentation, pose, variant)
        paths.append(p)
    for variant, summary in zip(VARIANTS, validate(*paths)):
        assert problems(summary) == [], variant
    m2, s2, w2 = import_glb(paths[0])
    assert np.abs(m2.vertices - mesh.vertices).max() <= 1e-6
    assert np.abs(w2.dense(skel.n_joints) - weights.dense(skel.n_joints)).max() <= 1e-4
    assert s2.kinds == skel.kinds


def test_cli_writes_a_glb_the_validator_accepts(tmp_path):
    """``skeletor-rig MESH --sketch S --out OUT.glb`` on the bundled mannequin."""
    import subprocess
    import sys

    from tests.conftest import RESOURCES, ROOT

    require_validator()
    from skeletor_core.io import write_pose

    def run(out, *extra):
        proc = subprocess.run(
            [sys.executable, "-m", "skeletor_studio.rig_cli", str(RESOURCES / "mannequin.obj"),
             "--sketch", str(RESOURCES / "mannequin.sketch.json"), "--out", str(out), *extra],
            cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr

    outs = [tmp_path / "mannequin.glb", tmp_path / "mannequin_art.glb",
            tmp_path / "mannequin_anim.glb"]
    run(outs[0])
    mesh, skel, weights = import_glb(outs[0])
    assert mesh.n_vertices == load_mesh_detailed(RESOURCES / "mannequin.obj").mesh.n_vertices
    run(outs[1], "--articulation-only", "--part-colours")
    # drag the first end joint sideways, export that pose as an animation
    end = skel.kinds.index("end")
    write_pose(tmp_path / "p.pose.json", [(end, skel.positions[end] + [0.3, 0.0, 0.2])])
    run(outs[2], "--pose", str(tmp_path / "p.pose.json"), "--animate", "--articulation-only")
    for summary in validate(*outs):
        assert problems(summary) == []
    assert import_glb(outs[1]).skeleton.n_joints < skel.n_joints
    animated = import_glb(outs[2])
    assert animated.pose is not None and not animated.pose.is_identity
