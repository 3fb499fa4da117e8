"""The rigged glTF export as its consumers see it: Blender and three.js (issue 11).

    python benchmarks/gltf_consumers.py [--three DIR] [--blender EXE] [--keep DIR]
                                        [--all-bones] [--strict] [MODEL ...]

    # three.js is a consumer to check, not a dependency: install it outside the repository
    npm install --prefix /tmp/threejs three
    python benchmarks/gltf_consumers.py --three /tmp/threejs --all-bones

MODEL is any of ``mannequin fox textured_obj biped quadruped`` (all by
default): the bundled mannequin; the shared textured Fox, rigged from a
spine stroke and a front-leg stroke; the mannequin as a textured OBJ+MTL
with two materials (``tests/shapes.py``); the shared RigNet biped 9000 and
the rigged wolf, from their careful sketch sessions.  Each model is rigged
and exported through the public API (``skeletor_core.rig(...).export``)
twice: at rest, and with an animation of two drags named by joint (a limb
joint turned 30 degrees about its pivot, then its child 45 degrees); and
with two animations of the skeleton's root's branches, each turned 30
degrees about the root: its main branch (the one the root's own frame points
along) and, in the other file, every other branch.  A drag turns one branch
about the root and leaves the root's own frame still, so an export whose
root joint followed one branch shows the others' first bones wrong.  A
third animation drags each child chain of each junction that is not the
root, 30 degrees about the junction: each drag turns that chain alone.

Each consumer then loads the files as a user would:

* **Blender** (``--blender EXE``, default ``blender`` on the PATH; Debian's
  3.4 needs ``python3-numpy``) imports them headless with the importer's
  default options, through ``tools/blender_check.py``;
* **three.js** (``--three DIR``, a folder holding ``node_modules/three``;
  default: the ``SKELETOR_THREE`` environment variable) parses them with
  ``GLTFLoader.parse`` in node, through ``tools/three_check.mjs``, with
  ``createImageBitmap`` stubbed to read an image's size from its header.

A consumer that is not installed is skipped with a message.  The table has
a column per model and, per consumer: bones, root(s), names kept as
written (three.js strips ``.`` from node names), bones too short to point
(Blender ignores a child nearer than 4 mm), the angle between each bone and
the direction to its child joint (Blender: its head -> tail; three.js: the
joint's +Y) over chain bones (one child) and over branching bones (where
Blender points at the children's centroid), the root's bone as Blender draws
it (off its rest +Y, and its length against its farthest child's distance), the bones' distance from the
rig's joints, the mesh at rest against the model in glTF's frame (+Y up:
Blender's +Z after its importer's conversion), vertex, material (textured),
image (decoded) and UV layer counts, a 45-degree turn of one limb joint about
its own X axis (vertices moved more than 1e-5; those behind the joint's head
along its bone, and more than its local radius behind; the consumer against
the rig's own skinning of the same turn), with ``--all-bones`` the worst limb
bone of every bone turned in turn, and the animated file's last frame
against the rig's own linear blend skinning of the pose
(:func:`skeletor_core.deform.lbs.linear_blend_skinning`), and so the two
root-branch animations.  Sizes are
fractions of the model's bounding-box diagonal.

Under each table: what the importers logged, and what fails.  EXPORT FAILS
when a consumer shows something else than the rig or breaks a convention
(not one root, a chain bone more than 1 degree off its limb, Blender's root bone
more than 1 degree off its rest +Y or longer than its farthest child, a mesh, joint,
turn or pose more than 1e-4 of the model's size away, a texture that does
not show, names that collide, an importer warning or error): exit code 1.
"rig fails" when the consumer shows the rig faithfully and the rig itself
breaks the standard (a bone too short to point; a turned joint that moves
vertices more than its local radius behind it): exit code 1 with
``--strict`` only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skeletor_core.deform.lbs import linear_blend_skinning  # noqa: E402
from skeletor_core.deform.pose import drag_pivot  # noqa: E402
from skeletor_core.errors import MeshLoadError, SketchFormatError  # noqa: E402
from skeletor_core.geometry.surface import depth  # noqa: E402
from skeletor_core.io import load_mesh, load_mesh_detailed  # noqa: E402
from skeletor_core.pipeline import rig  # noqa: E402
from skeletor_core.skeleton.armature import armature_weights, build_armature  # noqa: E402
from tests.conftest import RESOURCES, SHARED_DATA  # noqa: E402

#: A vertex "moves" when it moves more than this (the file's float32 precision, about).
MOVE_TOL = 1e-5
#: A bone is "along its limb" within this many degrees.
ANGLE_TOL_DEG = 1.0
#: A vertex more than a joint's local radius behind it may move this much when the joint
#: turns 45 degrees, as a fraction of the model's size (issue 11: it stays where it is).
FAR_SHIFT_TOL = 1e-4
#: A bone shorter than this fraction of the model's size has no direction (zero length).
ZERO_LENGTH = 1e-6
#: Blender's glTF importer ignores a child joint nearer than this (its MIN_BONE_LENGTH, in
#: the file's units) when it points a bone.
BLENDER_MIN_BONE = 0.004
#: Mesh and pose errors are checked against this fraction of the model's size.
SIZE_TOL = 1e-4


@dataclass
class Case:
    """One model rigged and exported, and what the rig itself says the files hold."""

    name: str
    rest_path: Path
    anim_path: Path
    turn: str
    result: object
    rest: np.ndarray          # (F, 3) the file's vertices in glTF's frame
    posed: np.ndarray         # (F, 3) LBS of the animation's pose, glTF's frame
    root_anims: dict          # "root_main" / "root_side" / "junction" -> (path, (F, 3) LBS
                              # of its pose, drags)
    joints: dict              # name -> (3,) head, glTF's frame
    tails: dict               # name -> (3,) tail
    radius: dict              # name -> the local radius of the bone
    nearest: np.ndarray       # (F,) the armature bone nearest each file vertex
    skin: tuple               # (F, 4) armature joints and weights of each file vertex
    subtree: dict             # name -> (K,) bool, the bone and those below it
    children: dict            # name -> how many child joints
    branch_joints: set        # the branch joints of the root and junctions, at their hub
    size: float
    source: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- the models


def _session_strokes(loaded, polylines, view):
    """A sketch session of strokes along 3D polylines, seen along ``view``."""
    from skeletor_core.types import SketchSession
    from tests import shapes

    mesh = loaded.mesh
    cam = shapes.camera_looking_at(mesh.bounds.mean(axis=0), direction=view,
                                   parallel_scale=0.7 * mesh.scale, distance=3 * mesh.scale)
    return SketchSession(tuple(shapes.stroke_along(cam, p) for p in polylines))


def _fox(folder):
    path = SHARED_DATA / "textured" / "Fox.gltf"
    loaded = load_mesh_detailed(path)
    lo, hi = loaded.mesh.bounds
    y = lo[1] + 0.6 * (hi[1] - lo[1])
    spine = [[0.0, y, lo[2] + 0.25 * (hi[2] - lo[2])], [0.0, y, lo[2] + 0.75 * (hi[2] - lo[2])]]
    # the front left leg (the fox faces +Z, its left is +X), seen from its left side
    legs = loaded.mesh.vertices[(loaded.mesh.vertices[:, 1] < 0.35 * hi[1])
                                & (loaded.mesh.vertices[:, 0] > 0)
                                & (loaded.mesh.vertices[:, 2] > 0)]
    x, z = legs[:, 0].mean(), legs[:, 2].mean()
    leg = [[x, 0.45 * hi[1], z], [x, 0.03 * hi[1], z]]
    return loaded, _session_strokes(loaded, [spine, leg], view=(-1.0, 0.0, 0.0))


def _textured_obj(folder):
    from skeletor_core.io import read_sketch
    from tests import shapes

    obj = shapes.write_textured_obj(load_mesh(RESOURCES / "mannequin.obj"), folder, "mq_textured")
    return load_mesh_detailed(obj), read_sketch(RESOURCES / "mannequin.sketch.json")


def _files(mesh, sketch):
    def make(folder):
        from skeletor_core.io import read_sketch

        return load_mesh_detailed(mesh), read_sketch(sketch)
    return make


#: name -> (what it is, how to load it, the joints to turn, first that exists)
MODELS = {
    "mannequin": ("the bundled mannequin",
                  _files(RESOURCES / "mannequin.obj", RESOURCES / "mannequin.sketch.json"),
                  ("leftLowerArm",)),
    "fox": ("textured glTF Fox, 2 strokes", _fox, ("leftUpperArm", "leg")),
    "textured_obj": ("mannequin as OBJ+MTL, 2 materials", _textured_obj, ("leftLowerArm",)),
    "biped": ("RigNet 9000 (biped)",
              _files(SHARED_DATA / "rignet" / "9000_remesh.obj",
                     SHARED_DATA / "rignet" / "sketches" / "9000.careful.sketch.json"),
              ("leftLowerArm",)),
    "quadruped": ("rigged wolf (quadruped)",
                  _files(SHARED_DATA / "rigged" / "wolf.obj",
                         SHARED_DATA / "rigged" / "sketches" / "wolf.careful.sketch.json"),
                  ("front_leg.001.L", "leftLowerLeg")),
}


def _turned(point, pivot, axis, degrees):
    from scipy.spatial.transform import Rotation

    turn = Rotation.from_rotvec(np.radians(degrees) * axis / np.linalg.norm(axis)).as_matrix()
    return (pivot + turn @ (point - pivot)).tolist()


def _swing_axis(bone, orientation):
    """A turn axis across ``bone`` that swings it toward the front (or up, for a bone along it)."""
    axis = np.cross(bone, orientation.front_vector)
    if np.linalg.norm(axis) < 0.2 * np.linalg.norm(bone):
        axis = np.cross(bone, orientation.up_vector)
    return axis


def build_case(name, folder) -> Case:
    """Rig a model, export it at rest and animated, and what its files should show."""
    _, make, prefer = MODELS[name]
    loaded, session = make(folder)
    result = rig(loaded, session)
    skel, orientation = result.skeleton, result.orientation
    arm = build_armature(skel, orientation)
    names = list(arm.names)
    # a preferred joint to turn, if the rig has it with a child below it
    turn = next((n for n in prefer if n in names and len(arm.children(names.index(n)))),
                None)
    if turn is None:  # a joint in a limb, deepest first: a parent and one child
        level = np.zeros(arm.n_joints, int)
        for k in range(1, arm.n_joints):
            level[k] = level[arm.parents[k]] + 1
        turn = max((k for k in range(1, arm.n_joints) if len(arm.children(k)) == 1),
                   key=lambda k: level[k], default=None)
        if turn is None:
            raise ValueError(f"{name}: the rig has no joint with a parent and a child to turn")
        turn = names[turn]
    k = names.index(turn)
    c = int(arm.children(k)[0])
    while arm.kinds[c] == "branch":  # a junction's branch joint: the joint it leads to
        c = int(arm.children(c)[0])
    child = names[c]
    j_turn, j_child = skel.names.index(turn), skel.names.index(child)
    pivot = skel.positions[drag_pivot(skel, j_turn)]
    elbow, hand = skel.positions[j_turn], skel.positions[j_child]
    drags = [(turn, _turned(elbow, pivot, _swing_axis(elbow - pivot, orientation), 30.0))]
    # the child about the turned joint (where the first drag took it): an elbow bend
    moved_hand = np.array(_turned(hand, pivot, _swing_axis(elbow - pivot, orientation), 30.0))
    moved_elbow = np.array(drags[0][1])
    drags.append((child, _turned(moved_hand, moved_elbow,
                                 _swing_axis(moved_hand - moved_elbow, orientation), 45.0)))

    rest_path, anim_path = folder / f"{name}.glb", folder / f"{name}.anim.glb"
    summary = result.export(rest_path)
    result.export(anim_path, pose=drags, animate=True)
    pose = result.pose(drags)

    g = orientation.to_gltf()
    src = result.source
    vmap = src.vertex_map
    file_rest = np.concatenate([p.positions for p in src.scene.primitives]) @ g.T
    posed = linear_blend_skinning(result.mesh.vertices, skel, result.weights, pose)[vmap] @ g.T
    root_anims = {}
    more = {f"root_{k}": v for k, v in root_branch_drags(skel, arm, orientation).items()}
    junction = junction_child_drags(result)
    if junction:
        more["junction"] = junction
    for label, branch_drags in more.items():
        path = folder / f"{name}.{label}.glb"
        result.export(path, pose=branch_drags, animate=True)
        lbs = linear_blend_skinning(result.mesh.vertices, skel, result.weights,
                                    result.pose(branch_drags))
        root_anims[label] = (path, lbs[vmap] @ g.T, branch_drags)
    heads, tails = arm.heads @ g.T, arm.tails @ g.T
    skin = armature_weights(arm, result.weights)
    dist = segment_distances(file_rest, heads, tails)
    # a joint's local radius: its distance to the surface, as the skinning stage measures it
    radius = dict(zip(names, depth(result.mesh, arm.heads).tolist()))
    subtree = {}
    for b in range(arm.n_joints):
        below = np.zeros(arm.n_joints, bool)
        below[b] = True
        for k in range(b + 1, arm.n_joints):  # parents come first
            below[k] = below[arm.parents[k]] if arm.parents[k] >= 0 else False
        subtree[names[b]] = below
    n_uv = [len(p.uvs) for p in src.scene.primitives]
    return Case(name=name, rest_path=rest_path, anim_path=anim_path, turn=turn, result=result,
                rest=file_rest, posed=posed, root_anims=root_anims,
                joints=dict(zip(names, heads)),
                tails=dict(zip(names, tails)), radius=radius,
                nearest=np.argmin(dist, axis=1), skin=(skin.joints[vmap], skin.weights[vmap]),
                subtree=subtree, children={n: len(arm.children(k)) for k, n in enumerate(names)},
                branch_joints={n for n, k in zip(names, arm.kinds) if k == "branch"},
                size=float(result.mesh.scale),
                source={"vertices": int(src.scene.n_vertices),
                        "materials": len(src.scene.materials), "images": len(src.scene.images),
                        "uv_layers": max(n_uv, default=0), "joints": len(names),
                        "exported_materials": summary.materials, "drags": drags})


def root_branch_drags(skel, arm, orientation) -> dict:
    """``{"main": drags, "side": drags}``: each branch of the skeleton's root turned 30
    degrees about the root, by a drag of its first articulation joint; "main" is the
    branch the root's own frame points along, "side" all the others (none for a root
    with one branch)."""
    root = int(skel.roots[0])
    main_tip = arm.tails[0]
    out = {"main": [], "side": []}
    tips = []
    for c in skel.children[root]:
        tip = int(c)
        while skel.kinds[tip] == "node" and len(skel.children[tip]) == 1:
            tip = int(skel.children[tip][0])
        tips.append(tip)
    if not tips:
        return {}
    main = min(tips, key=lambda t: np.linalg.norm(skel.positions[t] - main_tip))
    pivot = skel.positions[root]
    for tip in tips:
        d = skel.positions[tip] - pivot
        out["main" if tip == main else "side"].append(
            (skel.names[tip], _turned(skel.positions[tip], pivot, _swing_axis(d, orientation),
                                      30.0)))
    return {k: v for k, v in out.items() if v}


def junction_child_drags(result) -> list:
    """Drags of every child chain of every junction that is not the root, each turned 30
    degrees about its junction (where the drags before it took it), by a drag of the
    chain's first articulation joint: each turns that chain alone, so an export whose
    junction joint owned the first bones of all its chains shows the others turned too."""
    from skeletor_core.deform.pose import posed_joints

    skel, orientation = result.skeleton, result.orientation
    drags = []
    for j in range(skel.n_joints):
        if skel.parents[j] < 0 or skel.kinds[j] == "node" or len(skel.children[j]) < 2:
            continue
        for c in skel.children[j]:
            tip = int(c)
            while skel.kinds[tip] == "node" and len(skel.children[tip]) == 1:
                tip = int(skel.children[tip][0])
            now = posed_joints(skel, result.pose(drags)) if drags else skel.positions
            d = now[tip] - now[j]
            if np.linalg.norm(d) <= 1e-9 * result.mesh.scale:
                continue
            drags.append((skel.names[tip], _turned(now[tip], now[j],
                                                   _swing_axis(d, orientation), 30.0)))
    return drags


# --------------------------------------------------------------------------- measures


def segment_distances(points, heads, tails):
    """(N, K): the distance of each point from each bone's segment head -> tail."""
    d = tails - heads
    t = np.einsum("nkc,kc->nk", points[:, None] - heads, d) / np.maximum((d * d).sum(1), 1e-30)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(points[:, None] - heads - t[..., None] * d, axis=2)


def bone_angles(heads, directions, parents, names, min_length: float,
                branching: bool = False):
    """Degrees between each bone's direction and the direction to its nearest-aligned child.

    Over the bones with one child (a chain), or with ``branching`` those with
    several (a junction: hips, chest), where only one child can be pointed at.
    A child closer than ``min_length`` (a zero-length bone) gives no direction.
    """
    out = []
    for i, n in enumerate(names):
        kids = [k for k, p in enumerate(parents) if p == n]
        kids = [k for k in kids if np.linalg.norm(heads[k] - heads[i]) > min_length]
        if not kids or (len(kids) > 1) != branching:
            continue
        d = directions[i] / np.linalg.norm(directions[i])
        best = 180.0
        for k in kids:
            c = heads[k] - heads[i]
            cos = np.clip(d @ c / np.linalg.norm(c), -1.0, 1.0)
            best = min(best, float(np.degrees(np.arccos(cos))))
        out.append(best)
    return np.array(out)


def short_bones(heads, directions, parents, names, min_length: float) -> list:
    """``parent->child (length, angle)`` for each child joint within ``min_length`` of its
    parent: how far the parent's bone points from the child, where that is defined."""
    index = {n: i for i, n in enumerate(names)}
    out = []
    for i, (n, p) in enumerate(zip(names, parents)):
        if p is None:
            continue
        c = heads[i] - heads[index[p]]
        if np.linalg.norm(c) > min_length:
            continue
        d = directions[index[p]]
        length = np.linalg.norm(c)
        if length <= ZERO_LENGTH * np.linalg.norm(np.ptp(heads, axis=0)):
            out.append(f"{p}->{n} (0 long)")
            continue
        cos = np.clip(d @ c / (np.linalg.norm(d) * length), -1.0, 1.0)
        out.append(f"{p}->{n} ({length:.2g} long, {np.degrees(np.arccos(cos)):.0f} deg off)")
    return out


def rig_turn(case: Case, name: str, axis) -> np.ndarray:
    """(F, 3): the file's vertices under the rig's own weights, joint ``name`` turned 45
    degrees about ``axis`` (glTF's frame) through its head, as glTF's skinning computes."""
    from scipy.spatial.transform import Rotation

    head = case.joints[name]
    turn = Rotation.from_rotvec(np.radians(45.0) * np.asarray(axis) / np.linalg.norm(axis))
    joints, weights = case.skin
    share = (weights * case.subtree[name][joints]).sum(axis=1)
    return case.rest + share[:, None] * (turn.apply(case.rest - head) + head - case.rest)


def turn_stats(case: Case, name: str, rest, turned, axis=None) -> dict:
    """Vertices that a 45-degree turn of joint ``name`` moves, and those behind its head;
    with the turn's ``axis``, how far the consumer is from the rig's own skinning."""
    head, tail = case.joints[name], case.tails[name]
    d = (tail - head) / np.linalg.norm(tail - head)
    shift = np.linalg.norm(turned - rest, axis=1)
    moved = shift > MOVE_TOL
    along = (case.rest - head) @ d
    # behind the head, and not nearer a bone that hangs below it (the chest's arms)
    behind = (along < 0) & ~case.subtree[name][case.nearest]
    far = behind & (along < -case.radius[name])
    out = {"moved": int(moved.sum()), "behind": int((moved & behind).sum()),
           "far_behind": int((moved & far).sum()),
           "behind_max": float(shift[behind].max(initial=0.0)) / case.size,
           "far_max": float(shift[far].max(initial=0.0)) / case.size}
    if axis is not None:
        out["rig_err"] = float(np.abs(turned - rig_turn(case, name, axis)).max()) / case.size
    return out


def worst_turn(case: Case, arrays: dict, rest, axes) -> dict | None:
    """The worst limb bone (one child, so "behind" is defined) of an all-bones sweep: the
    largest shift of a vertex more than a local radius behind; how far from the rig."""
    worst, rig_err = None, 0.0
    for key, turned in arrays.items():
        name = key[5:]
        if not key.startswith("turn:") or name not in case.radius:
            continue
        if case.children[name] != 1:
            continue
        s = turn_stats(case, name, rest, turned, axes[name])
        s["bone"] = name
        rig_err = max(rig_err, s["rig_err"])
        if worst is None or s["far_max"] > worst["far_max"]:
            worst = s
    if worst is not None:
        worst["rig_err_all"] = rig_err
    return worst


def match(points, reference):
    """For each point, the nearest reference point: (index, distance)."""
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(reference).query(points)
    return idx, dist


def root_bone(case: Case, names, parents, heads, tails) -> dict:
    """How Blender draws the root's bone: degrees off the root's rest +Y (its main
    branch), and its length over the farthest child's distance."""
    root = next(iter(case.joints))
    if root not in names:
        return {}
    i = names.index(root)
    d = tails[i] - heads[i]
    rest = case.tails[root] - case.joints[root]
    cos = d @ rest / max(np.linalg.norm(d) * np.linalg.norm(rest), 1e-300)
    far = max((np.linalg.norm(heads[k] - heads[i]) for k, p in enumerate(parents)
               if p == root), default=0.0)
    return {"root_deg": float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))),
            "root_length": float(np.linalg.norm(d) / far) if far > 0 else float("inf")}


def _angle_stats(chain, branch) -> dict:
    return {"angle_max": float(chain.max(initial=0.0)),
            "angle_median": float(np.median(chain)) if len(chain) else 0.0,
            "n_chain": len(chain), "branch_max": float(branch.max(initial=0.0)),
            "n_branch": len(branch)}


# --------------------------------------------------------------------------- Blender


def _blender_env():
    # Blender embeds the system Python: keep this interpreter's folder and packages away
    here = os.path.dirname(sys.executable)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p and p != here)
    return env


def _run_blender(exe, path, npz, extra):
    proc = subprocess.run([exe, "-b", "--factory-startup", "--python",
                           str(ROOT / "tools" / "blender_check.py"), "--", str(path), str(npz),
                           *extra], capture_output=True, text=True, timeout=900, check=False,
                          env=_blender_env())
    line = [x for x in proc.stdout.splitlines() if x.startswith("BLENDER_CHECK ")]
    if not line:
        raise RuntimeError(f"Blender failed on {path.name}: {proc.stdout[-1500:]}"
                           f"{proc.stderr[-1500:]}")
    noise = ("BLENDER_CHECK", "Blender quit", "Read prefs", "Data are loaded",
             "glTF import finished", "Blender 3.", "Blender 4.")
    said = [x.strip() for x in (proc.stdout + "\n" + proc.stderr).splitlines()
            if re.search(r"warn|error|fail|traceback", x, re.IGNORECASE)
            and not x.startswith(noise)]
    return json.loads(line[0].split(" ", 1)[1]), dict(np.load(npz)), said


def check_blender(case: Case, exe: str, all_bones: bool) -> dict:
    """Import the rest and the animated file in Blender; what it shows, in glTF's frame."""
    def to_gltf(b):  # Blender's importer turns glTF's +Y up into its +Z up
        return np.c_[b[:, 0], b[:, 2], -b[:, 1]]

    extra = ["--turn", case.turn] + (["--all-bones"] if all_bones else [])
    info, arr, said = _run_blender(exe, case.rest_path, case.rest_path.with_suffix(".blend.npz"),
                                   extra)
    out = {"said": said}
    if not info.get("armatures"):
        out["error"] = "no armature"
        return out
    names, parents = info["bones"], info["bone_parents"]
    heads, tails = to_gltf(arr["heads"]), to_gltf(arr["tails"])
    # the importer ignores a child nearer than its MIN_BONE_LENGTH: the bone then takes its
    # parent's turn (pick_bone_rotation), wherever that points
    angles = bone_angles(heads, tails - heads, parents, names, BLENDER_MIN_BONE)
    branch = bone_angles(heads, tails - heads, parents, names, BLENDER_MIN_BONE,
                         branching=True)
    rest = to_gltf(arr["rest"])
    _, dist = match(rest, case.rest)
    height = arr["rest"][:, 2].max() - arr["rest"][:, 2].min()
    want_height = case.rest[:, 1].max() - case.rest[:, 1].min()
    # the vertices in the file's order, for the turn statistics
    order, _ = match(case.rest, rest)
    out.update(
        bones=len(names), names=names, roots=info["roots"],
        names_kept=sum(n in case.joints for n in names),
        **_angle_stats(angles, branch),
        short=short_bones(heads, tails - heads, parents, names, BLENDER_MIN_BONE),
        joint_err=max(float(np.linalg.norm(heads[i] - case.joints[n]))
                      for i, n in enumerate(names) if n in case.joints) / case.size,
        mesh_err=float(dist.max()) / case.size, z_height=float(height),
        height_ratio=float(height / want_height), vertices=info["vertices"],
        materials=len(info["materials"]),
        textured=sum(m["textured"] for m in info["materials"]),
        images=len(info["images"]),
        images_decoded=sum(s["size"][0] > 0 for s in info["images"]),
        uv_layers=max(info["uv_layers"], default=0),
        vertex_groups=max(info["vertex_groups"], default=0))
    out.update(root_bone(case, names, parents, heads, tails))
    axes = dict(zip(names, to_gltf(arr["x_axes"])))
    key = "turn:" + case.turn
    if key in arr:
        out["turn"] = turn_stats(case, case.turn, rest[order], to_gltf(arr[key])[order],
                                 axes[case.turn])
    if all_bones:
        out["worst"] = worst_turn(case, {k: to_gltf(v)[order] for k, v in arr.items()
                                         if k.startswith("turn:")}, rest[order], axes)
    info_a, arr_a, said_a = _run_blender(exe, case.anim_path,
                                         case.anim_path.with_suffix(".blend.npz"), ["--end"])
    out["said"] += said_a
    if "end" in arr_a:
        rest_a = to_gltf(arr_a["rest"])
        idx_a, _ = match(rest_a, case.rest)
        out["anim_err"] = float(np.abs(to_gltf(arr_a["end"]) - case.posed[idx_a]).max()
                                ) / case.size
        out["end_frame"] = info_a.get("end_frame")
        out["actions"] = info_a["actions"]
    for label, (path, lbs, _) in case.root_anims.items():
        _, arr_r, said_r = _run_blender(exe, path, path.with_suffix(".blend.npz"),
                                        ["--end"])
        out["said"] += said_r
        if "end" in arr_r:
            idx_r, _ = match(to_gltf(arr_r["rest"]), case.rest)
            out[f"{label}_err"] = float(np.abs(to_gltf(arr_r["end"]) - lbs[idx_r]).max()
                                        ) / case.size
    return out


# --------------------------------------------------------------------------- three.js


def three_name(name: str) -> str:
    """The name three.js gives a node (``PropertyBinding.sanitizeNodeName``)."""
    return re.sub(r"[\[\]\.:/]", "", re.sub(r"\s", "_", name))


def _run_three(three_dir, path, out, extra):
    proc = subprocess.run(["node", str(ROOT / "tools" / "three_check.mjs"), str(three_dir),
                           str(path), str(out), *extra], capture_output=True, text=True,
                          timeout=900, check=False)
    if proc.returncode != 0 or not Path(str(out) + ".json").exists():
        raise RuntimeError(f"three.js failed on {path.name}: {proc.stderr[-1500:]}")
    info = json.loads(Path(str(out) + ".json").read_text())
    blob = np.fromfile(str(out) + ".bin", dtype=np.float32)
    arrays = {a["name"]: blob[a["offset"] // 4: a["offset"] // 4 + 3 * a["count"]]
              .reshape(-1, 3).astype(np.float64) for a in info["arrays"]}
    return info, arrays


def check_three(case: Case, three_dir, all_bones: bool) -> dict:
    """Parse the rest and the animated file with GLTFLoader; what three.js computes."""
    mapped = {three_name(n): n for n in case.joints}
    extra = ["--turn", three_name(case.turn)] + (["--all-bones"] if all_bones else [])
    info, arr = _run_three(three_dir, case.rest_path, case.rest_path.with_suffix(".three"),
                           extra)
    out = {"said": list(info["logged"])}
    if not info["skinned_meshes"]:
        out["error"] = "no SkinnedMesh"
        return out
    names, parents = info["bones"], info["bone_parents"]
    world = np.array(info["bone_world"], float)
    y = np.array(info["bone_y"], float)
    position = arr["position"]
    out.update(
        skinned_meshes=info["skinned_meshes"], skeletons=info["skeletons"], bones=len(names),
        names=names, roots=[mapped.get(r, r) for r in info["roots"]],
        names_kept=sum(n in case.joints for n in names),
        names_mapped=sum(n in mapped for n in names),
        **_angle_stats(bone_angles(world, y, parents, names, ZERO_LENGTH * case.size),
                       bone_angles(world, y, parents, names, ZERO_LENGTH * case.size,
                                   branching=True)),
        short=short_bones(world, y, parents, names, ZERO_LENGTH * case.size),
        names_unique=len(set(names)) == len(names),
        joint_err=max(float(np.linalg.norm(world[i] - case.joints[mapped[n]]))
                      for i, n in enumerate(names) if n in mapped) / case.size,
        position_err=float(np.abs(position - case.rest).max()) / case.size
        if position.shape == case.rest.shape else float("nan"),
        rest_err=float(np.abs(arr["rest"] - position).max()) / case.size,
        materials=len(info["materials"]),
        textured=sum(m["map"] and (m["map_size"] or [0])[0] > 0 for m in info["materials"]),
        images=sum(m["map"] for m in info["materials"]),
        images_decoded=sum(m["map"] and (m["map_size"] or [0])[0] > 0
                           for m in info["materials"]),
        uv_layers=int(all(info["uvs"])), vertices=info["vertices"])
    axes = {mapped.get(n, n): np.array(x, float) for n, x in zip(names, info["bone_x"])}
    key = "turn:" + three_name(case.turn)
    same_order = position.shape == case.rest.shape
    if key in arr and same_order:
        out["turn"] = turn_stats(case, case.turn, arr["rest"], arr[key], axes[case.turn])
    if all_bones and same_order:
        out["worst"] = worst_turn(case, {"turn:" + mapped.get(k[5:], k[5:]): v
                                         for k, v in arr.items() if k.startswith("turn:")},
                                  arr["rest"], axes)
    info_a, arr_a = _run_three(three_dir, case.anim_path, case.anim_path.with_suffix(".three"),
                               ["--end"])
    out["said"] += info_a["logged"]
    if "end" in arr_a and arr_a["end"].shape == case.posed.shape:
        out["anim_err"] = float(np.abs(arr_a["end"] - case.posed).max()) / case.size
        out["tracks"] = info_a["animations"][0]["tracks"] if info_a["animations"] else 0
    for label, (path, lbs, _) in case.root_anims.items():
        info_r, arr_r = _run_three(three_dir, path, path.with_suffix(".three"), ["--end"])
        out["said"] += info_r["logged"]
        if "end" in arr_r and arr_r["end"].shape == lbs.shape:
            out[f"{label}_err"] = float(np.abs(arr_r["end"] - lbs).max()) / case.size
    return out


# --------------------------------------------------------------------------- the table


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2e}" if (v and (abs(v) < 1e-2 or abs(v) >= 1e4)) else f"{v:.3g}"
    return str(v)


ROWS = [
    ("bones", lambda c, r: r.get("bones")),
    ("root(s)", lambda c, r: ",".join(r.get("roots", [])) or "-"),
    ("names kept as written", lambda c, r: f"{r.get('names_kept')}/{c.source['joints']}"),
    ("names unique as loaded", lambda c, r: r.get("names_unique", len(set(r.get("names", [])))
                                                  == len(r.get("names", [])))),
    ("short bones (Blender < 4 mm, three 0)", lambda c, r: len(real_short(c, r))),
    ("  branch joints (at their hub's head)", lambda c, r: len(r.get("short", []))
     - len(real_short(c, r))),
    ("chain bones (1 child)", lambda c, r: r.get("n_chain")),
    ("  bone vs child, max deg", lambda c, r: r.get("angle_max")),
    ("  bone vs child, median deg", lambda c, r: r.get("angle_median")),
    ("branching bones", lambda c, r: r.get("n_branch")),
    ("  bone vs nearest child, max deg", lambda c, r: r.get("branch_max")),
    ("root bone vs its rest +Y, deg (B)", lambda c, r: r.get("root_deg")),
    ("  its length / farthest child's (B)", lambda c, r: r.get("root_length")),
    ("joint position err / size", lambda c, r: r.get("joint_err")),
    ("rest mesh vs model (B) / POSITION (3)", lambda c, r: r.get("mesh_err", r.get("rest_err"))),
    ("height (Blender Z) / model's", lambda c, r: r.get("height_ratio")),
    ("vertices / file's", lambda c, r: f"{sum(r['vertices'])} / {c.source['vertices']}"
                                        if "vertices" in r else None),
    ("materials (textured) / source", lambda c, r: f"{r.get('materials')} ({r.get('textured')})"
                                                   f" / {c.source['materials']}"),
    ("images (decoded) / source", lambda c, r: f"{r.get('images')} "
                                               f"({r.get('images_decoded')}) / "
                                               f"{c.source['images']}"),
    ("UV layers / source", lambda c, r: f"{r.get('uv_layers')} / {c.source['uv_layers']}"),
    ("turned joint", lambda c, r: c.turn),
    ("  vertices moved", lambda c, r: r.get("turn", {}).get("moved")),
    ("  moved behind head", lambda c, r: r.get("turn", {}).get("behind")),
    ("  max shift behind / size", lambda c, r: r.get("turn", {}).get("behind_max")),
    ("  moved > radius behind", lambda c, r: r.get("turn", {}).get("far_behind")),
    ("  max shift there / size", lambda c, r: r.get("turn", {}).get("far_max")),
    ("  vs the rig's own skinning / size", lambda c, r: r.get("turn", {}).get("rig_err")),
    ("worst limb bone (all bones)", lambda c, r: (r.get("worst") or {}).get("bone")),
    ("  moved behind / > radius", lambda c, r: None if not r.get("worst") else
     f"{r['worst']['behind']} / {r['worst']['far_behind']}"),
    ("  max shift > radius / size", lambda c, r: (r.get("worst") or {}).get("far_max")),
    ("  all bones vs the rig / size", lambda c, r: (r.get("worst") or {}).get("rig_err_all")),
    ("anim last frame vs LBS / size", lambda c, r: r.get("anim_err")),
    ("root's main branch dragged", lambda c, r: ",".join(
        j for j, _ in c.root_anims.get("root_main", (0, 0, []))[2]) or "-"),
    ("  last frame vs LBS / size", lambda c, r: r.get("root_main_err")),
    ("root's side branches dragged", lambda c, r: len(c.root_anims.get("root_side",
                                                                      (0, 0, []))[2])),
    ("  last frame vs LBS / size", lambda c, r: r.get("root_side_err")),
    ("non-root junctions' chains dragged", lambda c, r: len(c.root_anims.get("junction",
                                                                            (0, 0, []))[2])),
    ("  last frame vs LBS / size", lambda c, r: r.get("junction_err")),
    ("warnings + errors", lambda c, r: len(r.get("said", []))),
]


def real_short(case: Case, r: dict) -> list:
    """The short bones of ``r`` but the branch joints (at their hub by design)."""
    exempt = case.branch_joints | {three_name(n) for n in case.branch_joints}
    return [x for x in r.get("short", []) if x.split("->", 1)[1].split(" (")[0] not in exempt]


def failures(case: Case, r: dict) -> tuple[list, list]:
    """What fails: ``(export, rig)``.  Export: the consumer shows something else than the
    rig, or breaks a convention.  Rig: the consumer shows the rig faithfully, and the rig
    itself (skeleton or weights) breaks the standard."""
    if "error" in r:
        return [r["error"]], []
    export, rig_side = [], []
    if len(r.get("roots", [])) != 1:
        export.append(f"roots {r.get('roots')}")
    if not r.get("names_unique", True):
        export.append("names collide as loaded")
    if r.get("angle_max", 0) > ANGLE_TOL_DEG:
        export.append(f"a bone {r['angle_max']:.1f} deg off its limb")
    if r.get("root_deg", 0) > ANGLE_TOL_DEG or r.get("root_length", 0) > 1.0 + 1e-6:
        export.append(f"the root's bone is drawn {r['root_deg']:.1f} deg off its rest +Y, "
                      f"{r['root_length']:.2g} x its farthest child")
    for key in ("joint_err", "mesh_err", "rest_err", "anim_err", "position_err",
                "root_main_err", "root_side_err", "junction_err"):
        if key in r and not r[key] <= SIZE_TOL:
            export.append(f"{key} {r[key]:.2e}")
    for t in (r.get("turn"), r.get("worst")):
        if t and max(t.get("rig_err", 0.0), t.get("rig_err_all", 0.0)) > SIZE_TOL:
            export.append(f"a turn of {t.get('bone', case.turn)} is not the rig's skinning")
    if r.get("textured", 0) < min(case.source["images"], case.source["materials"]):
        export.append("a texture does not show")
    if r.get("said"):
        export.append(f"{len(r['said'])} warnings/errors")
    if real_short(case, r):
        rig_side.append(f"bones too short to point: {', '.join(real_short(case, r))}")
    worst = r.get("worst")
    if worst and worst["bone"] == case.turn:
        worst = None
    for t in (r.get("turn"), worst):
        if t and t["far_max"] > FAR_SHIFT_TOL:
            rig_side.append(f"turning {t.get('bone', case.turn)} moves vertices more than a "
                            f"local radius behind it by {t['far_max']:.1e} of the model's size")
    return export, rig_side


def print_table(consumer: str, cases, results) -> tuple[int, int]:
    """Print one consumer's table; how many models fail on the export's and the rig's side."""
    width = 36
    cols = [c.name for c in cases]
    head = f"{consumer:<{width}}" + "".join(f"{n:>16}" for n in cols)
    print(head)
    print("-" * len(head))
    for label, get in ROWS:
        cells = []
        for c in cases:
            r = results.get(c.name)
            cells.append("skipped" if r is None else _fmt(get(c, r)))
        print(f"{label:<{width}}" + "".join(f"{x:>16}" for x in cells))
    n_export = n_rig = 0
    for c in cases:
        r = results.get(c.name)
        if r is None:
            continue
        for line in r.get("said", []):
            print(f"  {c.name}: {line}")
        if real_short(c, r):
            print(f"  {c.name}: short bones: " + ", ".join(real_short(c, r)))
        if len(r.get("short", [])) > len(real_short(c, r)):
            print(f"  {c.name}: (the branch joints of the root and of each junction sit at "
                  "its head by design: a drag turns one branch about it)")
        export, rig_side = failures(c, r)
        n_export += bool(export)
        n_rig += bool(rig_side)
        if export:
            print(f"  {c.name} EXPORT FAILS: " + "; ".join(export))
        if rig_side:
            print(f"  {c.name} rig fails (shown faithfully): " + "; ".join(rig_side))
    print()
    return n_export, n_rig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", metavar="MODEL",
                    help=f"any of {' '.join(MODELS)} (all by default)")
    ap.add_argument("--three", default=os.environ.get("SKELETOR_THREE"),
                    help="a folder holding node_modules/three")
    ap.add_argument("--blender", default="blender", help="the Blender executable")
    ap.add_argument("--keep", help="write the exports here instead of a temporary folder")
    ap.add_argument("--all-bones", action="store_true",
                    help="also turn every bone in turn and report the worst")
    ap.add_argument("--strict", action="store_true",
                    help="exit 1 when the rig fails the standard too, not only the export")
    args = ap.parse_args(argv)
    unknown = [m for m in args.models if m not in MODELS]
    if unknown:
        ap.error(f"unknown model {unknown[0]!r}: choose from {', '.join(MODELS)}")
    args.models = args.models or list(MODELS)

    blender = shutil.which(args.blender)
    three = None
    if args.three and (Path(args.three) / "node_modules" / "three").is_dir() \
            and shutil.which("node"):
        three = Path(args.three)
    if blender is None:
        print(f"Blender: skipped ({args.blender!r} is not installed or not on the PATH)")
    if three is None:
        print("three.js: skipped (pass --three DIR, a folder where `npm install three` ran, "
              "and have node on the PATH)")
    out_dir = Path(args.keep or tempfile.mkdtemp(prefix="gltf_consumers_"))
    out_dir.mkdir(parents=True, exist_ok=True)

    cases = []
    for name in args.models:
        try:
            cases.append(build_case(name, out_dir))
        except (FileNotFoundError, MeshLoadError, SketchFormatError) as exc:
            print(f"{name}: skipped ({exc}; the shared data is looked for in {SHARED_DATA})")
    print()
    for c in cases:
        print(f"{c.name}: {MODELS[c.name][0]}, {c.source['vertices']} file vertices, "
              f"{c.source['joints']} joints: {' '.join(c.joints)}")
    print()
    n_export = n_rig = 0
    for title, ready, check in (("Blender (default import)", blender, check_blender),
                                ("three.js (GLTFLoader)", three, check_three)):
        if ready is None:
            continue
        results = {c.name: check(c, ready, args.all_bones) for c in cases}
        e, r = print_table(title, cases, results)
        n_export, n_rig = n_export + e, n_rig + r
    for c in cases:
        print(f"{c.name} drags: " + "; ".join(f"{j} -> ({t[0]:.3g}, {t[1]:.3g}, {t[2]:.3g})"
                                              for j, t in c.source["drags"]))
        for label, (_, _, drags) in c.root_anims.items():
            print(f"{c.name} {label.replace('_', ' ')} drags: " + "; ".join(
                f"{j} -> ({t[0]:.3g}, {t[1]:.3g}, {t[2]:.3g})" for j, t in drags))
    print(f"files in {out_dir}")
    return 1 if n_export or (n_rig and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
