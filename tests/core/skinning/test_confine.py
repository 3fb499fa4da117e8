"""Confining each joint's influence to what lies in front of it (skinning/confine.py)."""

from __future__ import annotations

import numpy as np

from skeletor_core.deform import drag, joint_transforms
from skeletor_core.deform.lbs import apply_blended, blend_transforms, weight_matrix
from skeletor_core.deform.pose import select_bone
from skeletor_core.params import Params, with_value
from skeletor_core.pipeline import rig
from skeletor_core.skeleton.armature import armature_matrices, armature_weights, build_armature
from skeletor_core.skinning.confine import confine_to_joints
from skeletor_core.types import Orientation, SketchSession
from tests import shapes


def _stump_hand(params=None, orientation=None, raw=True):
    """``shapes.palm_on_forearm`` cut 0.07 below the wrist (a scanned hand's stump),
    stroked as the shared hand's careful session is: the forearm, the metacarpals
    fanning out from the wrist (so the root junction sits at the wrist) and the
    fingers.  With ``raw`` the weights before the confinement step."""
    mesh = shapes.palm_on_forearm(forearm_from=-0.52, resolution=0.02)
    cam = shapes.camera_looking_at((0.0, -0.15, 0.0), parallel_scale=1.2)
    knuckles = [(x, 0.18, 0.0) for x in (-0.15, 0.0, 0.15)]
    lines = ([[(0.0, -0.47, 0.0), (0.0, -0.43, 0.0)]]
             + [[(0.0, -0.43, 0.0), k] for k in knuckles]
             + [[k, (k[0], 0.7, 0.0)] for k in knuckles])
    session = SketchSession(tuple(shapes.stroke_along(cam, ln, n=30) for ln in lines))
    # the weights before the confinement step, to confine them both ways below
    params = params or Params()
    if raw:
        params = with_value(params, "skinning", "confine_radii", 0.0)
    res = rig(mesh, session, params, orientation=orientation)
    return mesh, res.skeleton, res.weights


def test_turning_the_forearm_leaves_a_hand_rooted_at_the_wrist_still():
    """Bending the forearm of a hand whose root junction is at the wrist moves nothing
    of the palm beyond a local radius behind the wrist, and the stump follows the bend.

    Confinement holds back every joint's bones behind that joint onto the bone into it;
    the root has no bone into it and was left out.  So the palm's vertices kept the
    forearm loop's blend, which the segmentation lays on the parent (palm) side over
    1.5 loop radii: here palm vertices twice the local radius behind the wrist moved by
    0.14, and the limb (the vertices with at least half their weight on the forearm, as
    in ``benchmarks/deform_quality.py``) missed the rigid turn by 0.07 of its travel
    (0.04 now).  The shared hand's careful rig (its palm junction at the wrist since
    ea20038) failed the benchmark's bend of the forearm by 0.12 (issue 13's goal:
    0.1).  Now each branch of the root is held back behind the root along its first
    bone, onto the root's own frame.
    """
    mesh, sk, raw = _stump_hand()
    root = int(np.flatnonzero(sk.parents < 0)[0])
    assert sk.kinds[root] == "junction" and abs(sk.positions[root, 1] + 0.43) < 0.04
    # the forearm's first articulation below the root, and the bone's direction
    tip = next(j for j in range(sk.n_joints) if sk.kinds[j] != "node"
               and sk.parents[j] >= 0 and sk.bone_root(j) == root
               and sk.positions[j, 1] < sk.positions[root, 1])
    sel = select_bone(sk, tip)
    axis = sk.positions[tip] - sk.positions[root]
    axis /= np.linalg.norm(axis)
    radius = float(np.min(np.linalg.norm(mesh.vertices - sk.positions[root], axis=1)))
    # (a margin: the rule measures along the branch a local radius out, not the stub)
    behind = (mesh.vertices - sk.positions[root]) @ axis < -1.25 * radius
    d = sk.positions[tip] - sk.positions[root]
    bent = np.array([d[0], -d[2], d[1]])  # 90 degrees about x
    pose = drag(sk, None, tip, sk.positions[root] + bent)
    T = joint_transforms(sk, pose)
    dyn = np.zeros(sk.n_joints)
    dyn[sel.dynamic] = 1.0

    def bend(params):
        w = confine_to_joints(mesh, sk, raw, params)
        W = weight_matrix(w, sk.n_joints)
        x = apply_blended(mesh.vertices, blend_transforms(W, T))
        limb = np.asarray(W @ dyn).ravel() >= 0.5   # as benchmarks/deform_quality.py
        rest = mesh.vertices[limb]
        rigid = rest @ T[sel.first, :, :3].T + T[sel.first, :, 3]
        miss = (np.linalg.norm(x[limb] - rigid, axis=1).mean()
                / np.linalg.norm(rigid - rest, axis=1).mean())
        moved = np.linalg.norm(x - mesh.vertices, axis=1)
        return miss, moved

    miss, moved = bend(Params())
    assert miss < 0.05, miss
    assert behind.sum() > 0.5 * mesh.n_vertices
    assert np.all(moved[behind] == 0.0), moved[behind].max()
    # the root left out, as before: the palm turns with the forearm
    old_miss, old_moved = bend(with_value(Params(), "skinning", "confine_root", False))
    assert old_miss > 1.5 * miss, (old_miss, miss)
    assert old_moved[behind].max() > radius, old_moved[behind].max()


def _exported(x, sk, w, pose, orientation):
    """The vertices as an exported rig skins them: each armature joint's matrix."""
    arm = build_armature(sk, orientation)
    aw = armature_weights(arm, w)
    m = armature_matrices(arm, sk, pose) @ np.linalg.inv(arm.rest_matrices)
    xh = np.c_[x, np.ones(len(x))]
    return sum(aw.weights[:, c:c + 1] * np.einsum("vij,vj->vi", m[aw.joints[:, c], :3], xh)
               for c in range(aw.joints.shape[1]))


def test_a_hand_held_up_along_its_forearm_stays_still_when_the_forearm_bends():
    """Every branch of the root is held back, the root's main branch too, and the export
    shows it as our skinning does: its root joint stays still whichever branch turns.

    With up along the forearm (a raised arm) the forearm is the root's main branch (the
    one the root's own frame points along).  The exported root joint used to follow it,
    so the confinement left it out, and the palm turned with the forearm: rigged
    through the pipeline with up = -Y, the palm's vertices more than a local radius
    behind the wrist moved by up to 0.14 at a 90-degree bend.  Now they stay exactly
    still, with either up, and the exported armature's skinning agrees with ours.
    """
    for orientation in (Orientation(), Orientation(up="-Y")):
        mesh, sk, w = _stump_hand(orientation=orientation, raw=False)
        root = int(sk.roots[0])
        tip = next(j for j in range(sk.n_joints) if sk.kinds[j] != "node"
                   and sk.parents[j] >= 0 and sk.bone_root(j) == root
                   and sk.positions[j, 1] < sk.positions[root, 1])
        d = sk.positions[tip] - sk.positions[root]
        axis = d / np.linalg.norm(d)
        radius = float(np.min(np.linalg.norm(mesh.vertices - sk.positions[root], axis=1)))
        behind = (mesh.vertices - sk.positions[root]) @ axis < -1.25 * radius
        assert behind.sum() > 0.5 * mesh.n_vertices
        pose = drag(sk, None, tip, sk.positions[root] + np.array([d[0], -d[2], d[1]]))
        ours = apply_blended(mesh.vertices, blend_transforms(weight_matrix(w, sk.n_joints),
                                                             joint_transforms(sk, pose)))
        moved = np.linalg.norm(ours - mesh.vertices, axis=1)
        assert moved[behind].max() == 0.0, (orientation, moved[behind].max())
        assert moved[~behind].max() > radius  # the forearm turned
        gap = np.linalg.norm(_exported(mesh.vertices, sk, w, pose, orientation) - ours,
                             axis=1)
        assert gap.max() < 1e-9, (orientation, gap.max())
