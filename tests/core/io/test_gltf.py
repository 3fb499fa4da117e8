"""Rigged glTF export and import (issue 11): the model as it came, an animator's skeleton.

Files are checked two independent ways: the Khronos validator reads every
file (zero errors and zero warnings), and a small viewer written here from
the glTF spec with pygltflib (node TRS, animation sampling, ``G_j @ IBM_j``
skinning) computes what Blender or three.js would show.
"""

from __future__ import annotations

import base64
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from skeletor_core.errors import GltfError
from skeletor_core.io import load_mesh_detailed, read_sketch
from skeletor_core.io.gltf_export import export_rig
from skeletor_core.io.gltf_import import dominant_joints, import_glb
from skeletor_core.skeleton.armature import build_armature
from skeletor_core.types import Pose, Segmentation, Skeleton, SkinWeights
from tests import shapes
from tests.conftest import RESOURCES, ROOT, shared_data
from tests.gltf_validator import problems, require_validator, validate

# --------------------------------------------------------------------------- a generated rig


def _t_skeleton() -> Skeleton:
    """A junction at the origin with three arms (-x, +x, -y), with nodes and a boundary."""
    pos = [
        (0, 0, 0),                                            # 0 junction (root)
        (-1 / 3, 0, 0), (-2 / 3, 0, 0), (-1.0, 0.02, 0),      # 1, 2 nodes, 3 end
        (0.25, 0, 0), (0.5, 0.01, 0), (0.75, 0, 0), (1.0, 0, 0),  # 4 node, 5 boundary, 6, 7 end
        (0, -0.5, 0), (0, -1.0, 0),                           # 8 node, 9 end
    ]
    parents = [-1, 0, 1, 2, 0, 4, 5, 6, 0, 8]
    # each limb with a joint of its own one node out of the junction, as the pipeline has it
    kinds = ("junction", "boundary", "node", "end", "boundary", "boundary", "node", "end",
             "boundary", "end")
    parts = [0, 1, 1, 1, 2, 2, 3, 3, 4, 4]
    names = ("hub", "arm.L.n1", "arm.L.n2", "arm_end.L", "arm.R.n1", "elbow.R", "arm.R.n2",
             "arm_end.R", "leg.n1", "leg_end")
    return Skeleton(np.array(pos, float), parents, kinds, parts, names)


def _segment_weights(vertices: np.ndarray, skel: Skeleton) -> SkinWeights:
    """Each vertex on the segment nearest to it, blended toward the previous one near its start."""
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
    J = np.zeros((len(vertices), 4), np.int64)
    W = np.zeros((len(vertices), 4))
    J[:, 0] = joint
    blend = np.clip(tv / 0.4 + 0.5, 0.5, 1.0)
    W[:, 0] = blend
    J[:, 1] = np.maximum(prev, 0)
    W[:, 1] = 1.0 - blend
    return SkinWeights(J, W, joint)


@pytest.fixture(scope="module")
def t_rig(t_shape):
    skel = _t_skeleton()
    weights = _segment_weights(t_shape.vertices, skel)
    labels = np.max(skel.parts[weights.nearest][t_shape.faces], axis=1)
    return t_shape, skel, weights, Segmentation(labels, int(skel.parts.max()) + 1)


def _bone_pose(skel: Skeleton, degrees: float = 40.0, seed: int = 3) -> Pose:
    """Drag every limb joint (not the junction's own stubs) by about ``degrees``."""
    from skeletor_core.deform.pose import drag_pivot, pose_from_drags

    rng = np.random.default_rng(seed)
    drags = []
    for j in range(skel.n_joints):
        if skel.kinds[j] == "node" or skel.parents[j] < 0:
            continue
        pivot = drag_pivot(skel, j)
        if skel.kinds[pivot] == "junction":
            continue
        d = skel.positions[j] - skel.positions[pivot]
        turn = Rotation.from_rotvec(rng.normal(size=3) * np.radians(degrees) / 1.7).as_matrix()
        drags.append((j, skel.positions[pivot] + turn @ d))
    return pose_from_drags(skel, drags)


# --------------------------------------------------------------------------- a glTF viewer


class Viewer:
    """What a glTF viewer computes from a file, written from the spec over pygltflib."""

    def __init__(self, path):
        import pygltflib

        self.g = pygltflib.GLTF2().load(str(path))
        self.blob = self.g.binary_blob()
        if self.blob is None:  # .gltf with a .bin beside it
            self.blob = (path.parent / self.g.buffers[0].uri).read_bytes()

    def accessor(self, i):
        acc = self.g.accessors[i]
        view = self.g.bufferViews[acc.bufferView]
        dtype = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[
            acc.componentType]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
        arr = np.frombuffer(self.blob, dtype, acc.count * width,
                            view.byteOffset + (acc.byteOffset or 0))
        return arr.reshape(acc.count, width)

    @property
    def primitives(self):
        return self.g.meshes[0].primitives

    def locals(self, time=None, turn=None, drop_translations=False):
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
                    if ch.target.path == "translation" and not drop_translations:
                        t = np.array([np.interp(tt, times, values[:, k]) for k in range(3)])
                    elif ch.target.path == "rotation":
                        q = Slerp(times, Rotation.from_quat(values))([tt]).as_quat()[0]
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(q).as_matrix()
            if turn is not None and i in turn:
                m[:3, :3] = m[:3, :3] @ turn[i]
            m[:3, 3] = t
            out.append(m)
        return out

    def world(self, **kw):
        local = self.locals(**kw)
        parent = {c: i for i, n in enumerate(self.g.nodes) for c in (n.children or [])}
        world = {}

        def get(i):
            if i not in world:
                world[i] = get(parent[i]) @ local[i] if i in parent else local[i]
            return world[i]

        return np.array([get(i) for i in range(len(self.g.nodes))])

    def ibm(self):
        skin = self.g.skins[0]
        return self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)

    def attribute(self, name):
        return np.concatenate([self.accessor(getattr(p.attributes, name)).astype(float)
                               for p in self.primitives])

    def skinned(self, **kw):
        skin = self.g.skins[0]
        joint_mats = self.world(**kw)[skin.joints] @ self.ibm().astype(float)
        v = self.attribute("POSITION")
        j = self.attribute("JOINTS_0").astype(int)
        w = self.attribute("WEIGHTS_0")
        m = np.einsum("vk,vkab->vab", w, joint_mats[j])
        return np.einsum("vab,vb->va", m[:, :3, :3], v) + m[:, :3, 3]

    def end_time(self):
        s = self.g.animations[0].samplers[0]
        return float(self.accessor(s.input).max())


def _check_valid(*paths):
    require_validator()
    for report in validate(*paths):
        assert problems(report) == [], report


# --------------------------------------------------------------------------- the skeleton


def test_validator_accepts_every_variant(t_rig, tmp_path):
    mesh, skel, weights, seg = t_rig
    pose = _bone_pose(skel)
    variants = [dict(), dict(part_colours=True), dict(keep_nodes=True), dict(pose=pose),
                dict(pose=pose, animate=True), dict(pose=pose, animate=True, keep_nodes=True,
                                                    part_colours=True)]
    paths = []
    for k, kw in enumerate(variants):
        paths.append(tmp_path / f"v{k}.glb")
        export_rig(paths[-1], mesh, skel, weights, segmentation=seg, **kw)
    paths.append(tmp_path / "v.gltf")
    export_rig(paths[-1], mesh, skel, weights, segmentation=seg, pose=pose, animate=True)
    assert (tmp_path / "v.bin").exists()
    _check_valid(*paths)


def test_validator_rejects_weights_scaled_by_0_7(t_rig, tmp_path):
    """The validator check is real: bad weights in a file we wrote are reported."""
    mesh, skel, weights, _ = t_rig
    good = tmp_path / "good.glb"
    export_rig(good, mesh, skel, weights)
    raw = bytearray(good.read_bytes())
    v = Viewer(good)
    acc = v.g.accessors[v.primitives[0].attributes.WEIGHTS_0]
    view = v.g.bufferViews[acc.bufferView]
    json_len = int.from_bytes(raw[12:16], "little")
    start = 12 + 8 + json_len + 8 + view.byteOffset
    w = np.frombuffer(raw[start:start + view.byteLength], np.float32) * np.float32(0.7)
    raw[start:start + view.byteLength] = w.tobytes()
    bad = tmp_path / "bad.glb"
    bad.write_bytes(bytes(raw))
    require_validator()
    assert any(m["code"] == "ACCESSOR_WEIGHTS_NON_NORMALIZED"
               for m in validate(bad)[0]["messages"])


def test_default_skeleton_is_the_articulations_with_one_root_and_bones_along_y(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    path = tmp_path / "rig.glb"
    export_rig(path, mesh, skel, weights)
    v = Viewer(path)
    skin = v.g.skins[0]
    names = [v.g.nodes[j].name for j in skin.joints]
    # the root, a joint per branch of the root (at the root), the root's tip (where its
    # +Y ends, for Blender to point it at), then the articulations
    assert names == ["hub", "hub-arm.L.n1", "hub-arm.R.n1", "hub-leg.n1", "hub_end",
                     "arm.L.n1", "arm_end.L", "arm.R.n1", "elbow.R", "arm_end.R", "leg.n1",
                     "leg_end"]
    roots = [j for j in skin.joints if not any(j in (n.children or []) for n in v.g.nodes)]
    assert roots == [skin.skeleton] and skin.skeleton in skin.joints
    world = v.world()
    assert np.abs(world[skin.joints] @ v.ibm() - np.eye(4)).max() < 1e-5  # full bind matrices
    branches = v.g.nodes[skin.skeleton].children
    assert [v.g.nodes[b].name for b in branches] == names[1:5]
    assert np.abs(world[branches[:3], :3, 3] - world[skin.skeleton, :3, 3]).max() < 1e-6
    for k, j in enumerate(skin.joints):
        kids = v.g.nodes[j].children or []
        if j == skin.skeleton:  # the still root points at its tip
            kids = kids[3:]
        if not kids:
            continue
        y = world[j][:3, 1]
        best = max(np.dot(y, world[c][:3, 3] - world[j][:3, 3]) /
                   np.linalg.norm(world[c][:3, 3] - world[j][:3, 3]) for c in kids)
        assert np.degrees(np.arccos(min(best, 1.0))) < 1.0, names[k]
    kept = tmp_path / "nodes.glb"
    export_rig(kept, mesh, skel, weights, keep_nodes=True)
    assert len(Viewer(kept).g.skins[0].joints) == skel.n_joints + len(branches)


def test_rotating_a_joint_moves_only_its_bone_and_what_hangs_below(t_rig, tmp_path):
    """Head binding: turning a joint never swings the part behind it (read from the file)."""
    mesh, skel, weights, _ = t_rig
    path = tmp_path / "rig.glb"
    export_rig(path, mesh, skel, weights)
    v = Viewer(path)
    rest = v.skinned()
    world = v.world()
    skin = v.g.skins[0]
    radius = 0.15
    for j in skin.joints:
        if not v.g.nodes[j].children:
            continue
        head = world[j][:3, 3]
        y = world[j][:3, 1]
        axis = np.cross(y, [0, 0, 1.0]) if abs(y[2]) < 0.9 else np.cross(y, [1.0, 0, 0])
        turn = Rotation.from_rotvec(np.radians(45) * axis / np.linalg.norm(axis)).as_matrix()
        moved = np.linalg.norm(v.skinned(turn={j: turn}) - rest, axis=1)
        behind = (rest - head) @ y < -radius
        parent_of = {c: i for i, n in enumerate(v.g.nodes) for c in (n.children or [])}
        if j in parent_of:  # the root has nothing behind it
            assert behind.any()
            assert moved[behind].max() < 1e-5, v.g.nodes[j].name
        ahead = (rest - head) @ y > radius
        assert np.median(moved[ahead]) > 0.05


def test_turning_any_limb_joint_of_a_built_rig_moves_nothing_a_radius_behind(tmp_path):
    """The bundled mannequin rigged from its session, read back from the file: a 45-degree
    turn of each joint with one child bone moves no vertex more than the joint's local radius
    behind it along its bone (a hip's flank, an elbow's upper arm stay)."""
    from scipy.spatial import cKDTree

    import skeletor_core

    result = skeletor_core.rig(RESOURCES / "mannequin.obj", RESOURCES / "mannequin.sketch.json")
    path = tmp_path / "mannequin.glb"
    result.export(path)
    v = Viewer(path)
    rest = v.skinned()
    world = v.world()
    tree = cKDTree(rest)
    checked = 0
    for j in v.g.skins[0].joints:
        kids = v.g.nodes[j].children or []
        if len(kids) != 1:
            continue
        head, y = world[j][:3, 3], world[j][:3, 1]
        radius = tree.query(head)[0]
        turn = Rotation.from_rotvec(np.radians(45) * world[j][:3, 0]).as_matrix()
        moved = np.linalg.norm(v.skinned(turn={j: turn}) - rest, axis=1)
        far = (rest - head) @ y < -radius
        assert moved[far].max(initial=0.0) < 1e-5, (v.g.nodes[j].name, moved[far].max())
        checked += 1
    # the shoulders, elbows, hips, knees, spine, neck... (17 joints; the upper arms have no
    # joint of their own: their strokes' wobble is no joint, skeleton.chain_meet_radii)
    assert checked >= 10


def test_animation_is_rotations_and_shows_the_pose(t_rig, tmp_path):
    from skeletor_core.deform.lbs import linear_blend_skinning

    mesh, skel, weights, _ = t_rig
    pose = _bone_pose(skel)
    path = tmp_path / "anim.glb"
    export_rig(path, mesh, skel, weights, pose=pose, animate=True)
    v = Viewer(path)
    kinds = {ch.target.path for ch in v.g.animations[0].channels}
    moved_nodes = [ch.target.node for ch in v.g.animations[0].channels
                   if ch.target.path == "translation"]
    assert kinds <= {"rotation", "translation"}
    assert set(moved_nodes) <= {v.g.skins[0].skeleton}  # the root's only
    want = linear_blend_skinning(mesh.vertices, skel, weights, pose)
    got = v.skinned(time=v.end_time(), drop_translations=True)
    assert np.abs(got - want).max() < 1e-4
    assert np.abs(v.skinned() - mesh.vertices).max() < 1e-5  # rest at time 0 / no animation


def test_a_pose_is_baked_as_the_new_rest(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    pose = _bone_pose(skel)
    given = mesh.vertices + 0.01
    path = tmp_path / "baked.glb"
    export_rig(path, mesh, skel, weights, pose=pose, posed_vertices=given)
    v = Viewer(path)
    assert not v.g.animations
    np.testing.assert_allclose(v.skinned(), given, atol=2e-6)
    world = v.world()
    for j in v.g.skins[0].joints:  # rest frames along the posed bones
        kids = v.g.nodes[j].children or []
        if len(kids) == 1:
            d = world[kids[0]][:3, 3] - world[j][:3, 3]
            assert np.dot(world[j][:3, 1], d / np.linalg.norm(d)) > np.cos(np.radians(1))


def test_round_trip_gives_the_mesh_skeleton_and_deformation_back(t_rig, tmp_path):
    from skeletor_core.deform.lbs import linear_blend_skinning

    mesh, skel, weights, seg = t_rig
    pose = _bone_pose(skel)
    path = tmp_path / "anim.glb"
    export_rig(path, mesh, skel, weights, segmentation=seg, pose=pose, animate=True)
    back = import_glb(path)
    assert back.ours
    np.testing.assert_allclose(back.mesh.vertices, mesh.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.mesh.faces, mesh.faces)
    art = build_armature(skel)
    # the branch joints and the root's tip are folded back: the report's joints come back
    ours = ~art.is_added
    assert back.skeleton.names[:ours.sum()] == tuple(np.array(art.names)[ours])
    np.testing.assert_allclose(back.skeleton.positions[:ours.sum()], art.heads[ours],
                               atol=1e-6)
    want = linear_blend_skinning(mesh.vertices, skel, weights, pose)
    got = linear_blend_skinning(back.mesh.vertices, back.skeleton, back.weights, back.pose)
    assert np.abs(got - want).max() < 1e-4
    assert np.mean(back.segmentation.face_labels == seg.face_labels) > 0.99


def _y_skeleton() -> Skeleton:
    """The T shape rooted at its leg's end: a junction at the origin that is not the root,
    with two child chains (-x with an elbow, +x)."""
    pos = [(0, -1.0, 0), (0, -0.5, 0), (0, 0, 0),                 # 0 end (root), 1 node, 2 hub
           (-0.25, 0, 0), (-0.5, 0, 0), (-1.0, 0.01, 0),          # 3 node, 4 elbow, 5 end
           (0.5, 0, 0), (1.0, 0, 0)]                              # 6 node, 7 end
    kinds = ("end", "node", "junction", "node", "boundary", "end", "node", "end")
    names = ("leg_end", "leg.n1", "hub", "arm.L.n1", "elbow.L", "arm_end.L", "arm.R.n1",
             "arm_end.R")
    return Skeleton(np.array(pos, float), [-1, 0, 1, 2, 3, 4, 2, 6], kinds,
                    [0, 0, 0, 1, 1, 1, 2, 2], names)


@pytest.mark.parametrize("dragged", [("arm_end.R",), ("elbow.L",), ("hub", "arm_end.R"),
                                     ("arm_end.R", "elbow.L", "arm_end.L")])
def test_dragging_a_child_of_a_junction_that_is_not_the_root_exports_exactly(
        t_shape, tmp_path, dragged):
    """A drag turns the bone ending at the dragged joint about its pivot, and what hangs
    below it (spec/pose-format.md): about a junction, one of its child chains and not the
    other.  The junction's joint used to own the first segments of both chains and to turn
    them together, so the file showed the other arm bent too (0.5 to 1.2 off our LBS, a
    fifth to two fifths of the shape's size, for turns of 20 to 40 degrees).  Each of the
    junction's child chains now has a joint of its own at the junction, as the root's
    branches do: the file's last frame is our LBS to float32 rounding, and our own import
    gives the skeleton and the pose back."""
    from skeletor_core.deform.lbs import linear_blend_skinning
    from skeletor_core.deform.pose import drag_pivot, pose_from_drags, posed_joints

    skel = _y_skeleton()
    weights = _segment_weights(t_shape.vertices, skel)
    drags = []
    for k, name in enumerate(dragged):
        j = skel.names.index(name)
        now = posed_joints(skel, pose_from_drags(skel, drags))
        pivot = now[drag_pivot(skel, j)]
        axis = np.cross(now[j] - pivot, [0.3, 0.4, 1.0])
        turn = Rotation.from_rotvec(np.radians(40.0 - 10 * k) * axis / np.linalg.norm(axis))
        drags.append((name, pivot + turn.apply(now[j] - pivot)))
    pose = pose_from_drags(skel, drags)
    path = tmp_path / "junction.glb"
    export_rig(path, t_shape, skel, weights, pose=pose, animate=True)
    v = Viewer(path)
    want = linear_blend_skinning(t_shape.vertices, skel, weights, pose)
    assert np.abs(want - t_shape.vertices).max() > 0.3  # the pose is no small one
    got = v.skinned(time=v.end_time())
    assert np.abs(got - want).max() < 1e-6
    names = [v.g.nodes[j].name for j in v.g.skins[0].joints]
    assert "hub-elbow.L" in names and "hub-arm_end.R" in names
    back = import_glb(path)
    art = np.array([k != "node" for k in skel.kinds])
    assert back.skeleton.names == tuple(np.array(skel.names)[art])
    np.testing.assert_allclose(back.skeleton.positions, skel.positions[art], atol=1e-6)
    assert back.skeleton.parents.tolist() == [-1, 0, 1, 2, 1]
    again = linear_blend_skinning(back.mesh.vertices, back.skeleton, back.weights, back.pose)
    assert np.abs(again - want).max() < 1e-5


def test_import_rejects_files_that_are_not_rigged(tmp_path, cylinder):
    with pytest.raises(GltfError, match="no such file"):
        import_glb(tmp_path / "missing.glb")
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(GltfError, match="garbage.glb"):
        import_glb(garbage)
    plain = shapes.write_two_material_gltf(cylinder, tmp_path / "plain.glb")
    with pytest.raises(GltfError, match="no skin"):
        import_glb(plain)


def test_dominant_joint_sums_each_joints_weight_over_the_face():
    w = SkinWeights(np.array([[1, 2, 0, 0], [2, 0, 0, 0], [1, 0, 0, 0]]),
                    np.array([[0.6, 0.4, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]), np.zeros(3, int))
    assert dominant_joints(np.array([[0, 1, 2]]), w, 3).tolist() == [1]  # 1.6 against 1.4


def test_export_refuses_what_it_cannot_write(t_rig, tmp_path):
    mesh, skel, weights, _ = t_rig
    with pytest.raises(ValueError, match=r"\.glb or \.gltf, not \.obj"):
        export_rig(tmp_path / "x.obj", mesh, skel, weights)
    short = SkinWeights(weights.joints[:-1], weights.weights[:-1], weights.nearest[:-1])
    with pytest.raises(ValueError, match="weights"):
        export_rig(tmp_path / "x.glb", mesh, skel, short)
    with pytest.raises(ValueError, match="animate"):
        export_rig(tmp_path / "x.glb", mesh, skel, weights, animate=True)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the look


def _rig_for(loaded, axis_points, view=(0.0, 0.0, -1.0)):
    """A rig of a loaded model from strokes along ``axis_points`` (one stroke per polyline)."""
    from skeletor_core.pipeline import rig
    from skeletor_core.types import SketchSession

    mesh = loaded.mesh
    centre = mesh.bounds.mean(axis=0)
    cam = shapes.camera_looking_at(centre, direction=view, parallel_scale=0.7 * mesh.scale,
                                   distance=3 * mesh.scale)
    session = SketchSession(tuple(shapes.stroke_along(cam, p) for p in axis_points))
    return rig(loaded, session)


def _image_bytes_of(v: Viewer, i: int) -> bytes:
    im = v.g.images[i]
    view = v.g.bufferViews[im.bufferView]
    return v.blob[view.byteOffset:view.byteOffset + view.byteLength]


def _check_round_trip(path, loaded, want_images):
    """TEXCOORD_0 everywhere, the file's vertex and material counts, its image bytes, seams."""
    _check_valid(path)
    v = Viewer(path)
    assert all(p.attributes.TEXCOORD_0 is not None for p in v.primitives)
    assert sum(v.accessor(p.attributes.POSITION).shape[0] for p in v.primitives) == \
        loaded.scene.n_vertices
    assert len(v.g.materials) == len(loaded.scene.materials)
    assert [_image_bytes_of(v, i) for i in range(len(v.g.images))] == want_images
    # vertices at one place (a seam) have one set of weights
    pos = v.attribute("POSITION")
    joints, weights = v.attribute("JOINTS_0"), v.attribute("WEIGHTS_0")
    _, first, inverse = np.unique(pos, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    assert len(first) < len(pos)  # there are seams
    np.testing.assert_array_equal(joints, joints[first][inverse])
    np.testing.assert_array_equal(weights, weights[first][inverse])
    normals = v.attribute("NORMAL")
    assert np.abs(np.linalg.norm(normals, axis=1) - 1).max() < 1e-5


@pytest.mark.shared_data
def test_textured_gltf_survives_the_round_trip(tmp_path):
    fox_path = shared_data("textured", "Fox.gltf")
    loaded = load_mesh_detailed(fox_path)
    lo, hi = loaded.mesh.bounds
    y = lo[1] + 0.6 * (hi[1] - lo[1])
    spine = [[0.0, y, lo[2] + 0.25 * (hi[2] - lo[2])], [0.0, y, lo[2] + 0.75 * (hi[2] - lo[2])]]
    result = _rig_for(loaded, [spine], view=(-1.0, 0.0, 0.0))
    path = tmp_path / "fox.glb"
    summary = result.export(path)
    src = json.loads(fox_path.read_text())
    png = base64.b64decode(src["images"][0]["uri"].split(",", 1)[1])
    _check_round_trip(path, loaded, [png])
    assert summary.vertices == 1988 and summary.materials == 1 and summary.images == 1
    v = Viewer(path)
    assert v.g.materials[0].name == "Fox_Mat"
    np.testing.assert_allclose(v.attribute("TEXCOORD_0"),
                               loaded.scene.primitives[0].uvs[0], atol=1e-7)
    np.testing.assert_allclose(v.attribute("NORMAL"), loaded.scene.primitives[0].normals,
                               atol=1e-6)


def test_textured_obj_with_two_materials_survives_the_round_trip(mannequin, tmp_path):
    obj = shapes.write_textured_obj(mannequin, tmp_path, "mq")
    loaded = load_mesh_detailed(obj)
    assert len(loaded.scene.materials) == 2
    spine = [[0.0, 0.95, 0.0], [0.0, 1.45, 0.0]]
    legs = [[[0.1, 0.85, 0.0], [0.12, 0.12, 0.0]], [[-0.1, 0.85, 0.0], [-0.12, 0.12, 0.0]]]
    result = _rig_for(loaded, [spine, *legs])
    path = tmp_path / "mq.glb"
    result.export(path)
    _check_round_trip(path, loaded, [(tmp_path / "mq.png").read_bytes()])
    v = Viewer(path)
    assert sorted(m.name for m in v.g.materials) == ["cloth", "skin"]
    assert len(v.primitives) == 2 and {p.material for p in v.primitives} == {0, 1}


def test_two_material_gltf_keeps_both_materials_as_primitives(mannequin, tmp_path):
    src = shapes.write_two_material_gltf(mannequin, tmp_path / "two.glb")
    loaded = load_mesh_detailed(src)
    result = _rig_for(loaded, [[[0.0, 0.95, 0.0], [0.0, 1.45, 0.0]]])
    path = tmp_path / "two_rigged.glb"
    result.export(path)
    _check_valid(path)
    v = Viewer(path)
    assert [m.name for m in v.g.materials] == ["skin", "cloth"]
    assert [p.material for p in v.primitives] == [0, 1]
    assert v.primitives[0].attributes.TEXCOORD_0 is not None
    assert v.primitives[1].attributes.TEXCOORD_0 is None


# --------------------------------------------------------------------------- the command line


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "skeletor_studio.rig_cli", *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, timeout=300)


def test_cli_bakes_the_same_deformation_into_out_as_into_posed(tmp_path):
    pose = tmp_path / "p.pose.json"
    pose.write_text(json.dumps({"format": "skeletor-pose/1", "drags": [
        {"joint": "leftLowerArm", "target": [0.5, 1.5, 0.3]},
        {"joint": "rightLowerLeg", "target": [-0.1, 0.6, 0.5]}]}))
    out = _cli(RESOURCES / "mannequin.obj", "--sketch", RESOURCES / "mannequin.sketch.json",
               "--pose", pose, "--posed", tmp_path / "posed.obj", "--out", tmp_path / "p.glb",
               "--report", tmp_path / "r.json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    posed = load_mesh_detailed(tmp_path / "posed.obj").mesh.vertices
    v = Viewer(tmp_path / "p.glb")
    assert np.abs(v.skinned() - posed).max() < 1e-5
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["export"]["joints"] == len(v.g.skins[0].joints)
    bad = _cli(RESOURCES / "mannequin.obj", "--sketch", RESOURCES / "mannequin.sketch.json",
               "--out", tmp_path / "x.obj", cwd=tmp_path)
    assert bad.returncode == 2 and "x.obj" in bad.stderr and len(bad.stderr.splitlines()) == 1
    assert not (tmp_path / "x.obj").exists()


def test_z_up_source_comes_out_standing(mannequin, tmp_path):
    """A Z-up file (front -Y) exported with --up +Z --front -Y stands up in glTF's frame."""
    from skeletor_core.io import save_mesh, write_sketch
    from skeletor_core.types import SketchSession

    to_z_up = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # y -> z, z -> -y
    lying = mannequin.__class__(mannequin.vertices @ to_z_up.T, mannequin.faces)
    save_mesh(tmp_path / "zup.obj", lying)
    sess = read_sketch(RESOURCES / "mannequin.sketch.json")
    turned = []
    for s in sess.strokes:
        c = s.camera
        cam = c.__class__(position=to_z_up @ c.position, focal_point=to_z_up @ c.focal_point,
                          view_up=to_z_up @ c.view_up, parallel_projection=c.parallel_projection,
                          parallel_scale=c.parallel_scale, window_size=c.window_size)
        turned.append(s.__class__(cam, s.points))
    write_sketch(tmp_path / "zup.sketch.json", SketchSession(tuple(turned)))
    out = _cli(tmp_path / "zup.obj", "--sketch", tmp_path / "zup.sketch.json", "--up", "+Z",
               "--front", "-Y", "--out", tmp_path / "zup.glb", "--report", tmp_path / "r.json",
               cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    v = Viewer(tmp_path / "zup.glb")
    np.testing.assert_allclose(v.skinned(), mannequin.vertices, atol=1e-5)
    names = [j["name"] for j in json.loads((tmp_path / "r.json").read_text())["joints"]]
    assert "leftUpperArm" in names and "hips" in names


def test_cli_writes_gltf_with_its_buffer(tmp_path):
    out = _cli(RESOURCES / "mannequin.obj", "--sketch", RESOURCES / "mannequin.sketch.json",
               "--out", tmp_path / "rig.gltf", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.bin", "rig.gltf"]
    _check_valid(tmp_path / "rig.gltf")
    assert skel_names(tmp_path / "rig.gltf")[0] == "hips"


def skel_names(path):
    v = Viewer(path)
    return [v.g.nodes[j].name for j in v.g.skins[0].joints]


def test_version_flags():
    for module in ("skeletor_studio.rig_cli", "skeletor_studio.main"):
        out = subprocess.run([sys.executable, "-m", module, "--version"], capture_output=True,
                             text=True, timeout=60, cwd=ROOT)
        assert out.returncode == 0 and out.stdout.split()[1][0].isdigit()
