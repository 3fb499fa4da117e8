"""What the correction must never do (issue 13): move what LBS keeps still, leave a limb
behind, or show more self-intersections than LBS."""

import numpy as np
import pytest

from tests import shapes
from skeletor_core.deform import (
    LaplacianDeformer,
    count_self_intersections,
    deform_mesh,
    drag,
    joint_transforms,
    linear_blend_skinning,
    reset_bone,
)
from skeletor_core.deform.lbs import weight_matrix
from skeletor_core.types import Pose, Skeleton

from .conftest import bend_target, chain_weights


def _still(weights, T):
    """Vertices whose weights involve no joint with a transform other than the rest one."""
    rest = joint_transforms_rest(len(T))
    moved = np.any(rest != T, axis=(1, 2))
    return ~np.any(moved[weights.joints] & (weights.weights > 0), axis=1)


def joint_transforms_rest(n):
    out = np.zeros((n, 3, 4))
    out[:, :, :3] = np.eye(3)
    return out


@pytest.mark.parametrize("angle", [45.0, 90.0, 135.0])
def test_vertices_that_follow_no_moved_joint_do_not_move_at_all(arm, angle):
    """Exactly zero, not small: before, the region of interest also freed the fixed
    side of the joint, and the solve moved it (up to 70 % of a model's size on the
    shared rigs)."""
    m, sk = arm.mesh, arm.skeleton
    d = LaplacianDeformer(m, sk, arm.weights)
    d.select(arm.tip)
    pose = drag(sk, None, arm.tip, bend_target(arm, angle))
    x = d.deform(pose, guard=False)
    still = _still(arm.weights, joint_transforms(sk, pose))
    assert 0.3 * m.n_vertices < still.sum() < 0.7 * m.n_vertices
    assert len(d.roi) > 100 and np.array_equal(x[still], m.vertices[still])
    # the correction did work on the moving side
    lbs = linear_blend_skinning(m.vertices, sk, arm.weights, pose)
    assert np.abs(x[~still] - lbs[~still]).max() > 0.01


def _two_bone_tube():
    """A tube along x: the left half (x < 0) follows joints 1, 2 of the branching skeleton,
    the right half joints 3..5 (the same chain shape)."""
    from skeletor_core.types import SkinWeights

    mesh = shapes.tube([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 0.12, sections=24, ring_step=0.03)
    x_axis = mesh.vertices[:, 0]
    w = chain_weights(np.abs(x_axis), np.array([0.0, 0.5, 1.0]), 0.1)
    joints = w.joints.copy()
    right = x_axis > 0
    joints[right] = np.where(joints[right] == 1, 3, np.where(joints[right] == 2, 4, joints[right]))
    return mesh, SkinWeights(joints, w.weights, joints[:, 0])


def test_a_joint_back_at_rest_keeps_its_vertices_exactly_still(branching_skeleton):
    """Two bones factored together; one goes back to rest: its side is exactly at rest."""
    sk = branching_skeleton
    mesh, w = _two_bone_tube()
    d = LaplacianDeformer(mesh, sk, w)
    pose = drag(sk, None, 2, [-0.5, 0.5, 0.0])
    pose = drag(sk, pose, 5, [0.75, 0.25, 0.0])
    d.prepare(pose)
    back = reset_bone(sk, pose, 2)  # the left bone at rest again
    x = d.deform(back, guard=False)
    still = _still(w, joint_transforms(sk, back))
    assert still.sum() > 0.3 * mesh.n_vertices
    assert np.array_equal(x[still], mesh.vertices[still])


def test_a_drag_back_to_rest_gives_its_vertices_no_correction(branching_skeleton):
    """The same in a drag's own solve (drag_correction): the left bone, selected with the
    right one turned, dragged back to rest."""
    sk = branching_skeleton
    mesh, w = _two_bone_tube()
    d = LaplacianDeformer(mesh, sk, w)
    pose = drag(sk, None, 2, [-0.5, 0.5, 0.0])
    pose = drag(sk, pose, 5, [0.75, 0.25, 0.0])
    d.select(2, pose)
    back = reset_bone(sk, pose, 2)
    rows, values = d.drag_correction(back)
    got = np.zeros_like(mesh.vertices)
    got[rows] = values
    still = _still(w, joint_transforms(sk, back))
    assert still[rows].sum() > 0.2 * len(rows)
    assert np.all(got[still] == 0)
    want = d.deform(back, guard=False) - d.lbs(back)
    assert np.abs(got - want).max() <= 1e-12 * mesh.scale


@pytest.mark.parametrize("caps", ["flat", "none"])
def test_a_coarse_limb_end_on_a_seam_follows_its_bone(caps):
    """A limb end one ring long with hard weights: every vertex of it sits on the seam,
    so the region swallowed it and nothing held it; it stayed near rest (it missed the
    rigid turn by 0.6 to 0.7 of the distance it should move)."""
    mesh = shapes.tube([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], 0.15, sections=8, ring_step=0.1,
                       caps=caps)
    ys = np.array([-1.0, 0.0, 0.95, 1.0])
    sk = Skeleton(np.stack([np.zeros(4), ys, np.zeros(4)], 1), np.arange(4) - 1,
                  ("end", "boundary", "boundary", "end"), np.zeros(4, dtype=np.int64))
    w = chain_weights(mesh.vertices[:, 1], ys, 0.0)
    d = LaplacianDeformer(mesh, sk, w)
    d.select(3)
    pose = drag(sk, None, 3, sk.positions[2] + [1.0, 0.0, 0.0])
    x = d.deform(pose, guard=False)
    T = joint_transforms(sk, pose)
    end = w.joints[:, 0] == 3
    rigid = mesh.vertices[end] @ T[3, :, :3].T + T[3, :, 3]
    moved = np.linalg.norm(rigid - mesh.vertices[end], axis=1).mean()
    assert np.linalg.norm(x[end] - rigid, axis=1).mean() <= 0.1 * moved


def test_bent_tube_sweep_never_has_more_pairs_than_lbs(arm):
    """0 to 135 degrees in steps of 15: never more intersecting pairs than LBS, and at
    90 and 135 degrees at most a fifth of LBS's."""
    m, sk = arm.mesh, arm.skeleton
    d = LaplacianDeformer(m, sk, arm.weights)
    d.select(arm.tip)
    for angle in range(0, 136, 15):
        pose = drag(sk, None, arm.tip, bend_target(arm, angle)) if angle else None
        n_lap = count_self_intersections(d.deform(pose), m.faces)
        n_lbs = count_self_intersections(linear_blend_skinning(m.vertices, sk, arm.weights,
                                                               pose), m.faces)
        assert n_lap <= n_lbs, angle
    for angle in (90.0, 135.0):
        pose = drag(sk, None, arm.tip, bend_target(arm, angle))
        n_lbs = count_self_intersections(linear_blend_skinning(m.vertices, sk, arm.weights,
                                                               pose), m.faces)
        assert n_lbs >= 40
        assert count_self_intersections(d.deform(pose), m.faces) <= 0.2 * n_lbs
        assert d.n_factorizations == 1


def test_the_guard_shows_lbs_instead_of_a_correction_that_leaves_the_skeleton(arm):
    m, sk = arm.mesh, arm.skeleton
    d = LaplacianDeformer(m, sk, arm.weights)
    d.select(arm.tip)
    pose = drag(sk, None, arm.tip, bend_target(arm, 90))
    x = d.deform(pose)
    assert d.last_result == "correction"
    lbs = d.lbs(pose)
    T = joint_transforms(sk, pose)
    turned = np.any(joint_transforms_rest(len(T)) != T, axis=(1, 2))
    # a correction that swings the region away, or that crosses itself, is not shown
    away = x.copy()
    away[d.roi] += 0.5
    assert np.array_equal(d._guarded(away, None, lbs, turned, T), lbs)
    assert d.last_result == "lbs"
    folded = lbs.copy()
    folded[d.roi] = lbs[d.roi][::-1]
    assert count_self_intersections(folded, m.faces) > count_self_intersections(lbs, m.faces)
    assert np.array_equal(d._guarded(folded, None, lbs, turned, T), lbs)
    assert np.array_equal(d._guarded(x, None, lbs, turned, T), x)
    assert d.last_result == "correction"
    # the pairs counted by the caller (the deformation check, once per posed mesh) lead
    # the guard to the same choice
    from skeletor_core.deform import self_intersecting_pairs

    seen = []

    def pairs(v):
        seen.append(v)
        return self_intersecting_pairs(v, m.faces)

    assert np.array_equal(d.deform(pose, pairs=pairs), x)
    assert d.last_result == "correction" and len(seen) >= 2
    # deform_mesh shows what the guard lets through
    assert np.array_equal(deform_mesh(m, sk, arm.weights, pose), x)
    assert np.array_equal(deform_mesh(m, sk, arm.weights, Pose.identity(sk.n_joints)),
                          m.vertices)


def test_the_guard_judges_the_limb_against_its_rigid_turn(arm):
    """A correction within guard_follow of LBS can still miss the bone's rigid turn by
    more than that (by LBS's own miss on top): the guard showed it, and the benchmark
    counted a failed bend.  It now measures the limb against the rigid turn."""
    m, sk = arm.mesh, arm.skeleton
    d = LaplacianDeformer(m, sk, arm.weights)
    d.select(arm.tip)
    pose = drag(sk, None, arm.tip, bend_target(arm, 90))
    T = joint_transforms(sk, pose)
    turned = np.any(joint_transforms_rest(len(T)) != T, axis=(1, 2))
    lbs = d.lbs(pose)
    W = weight_matrix(arm.weights, sk.n_joints)
    limb = np.asarray(W[:, np.flatnonzero(turned)].sum(axis=1)).ravel() >= 0.5
    rest = m.vertices[limb]
    rigid = rest @ T[arm.tip, :, :3].T + T[arm.tip, :, 3]
    travel = np.linalg.norm(rigid - rest, axis=1).mean()

    def miss(v):
        return np.linalg.norm(v[limb] - rigid, axis=1).mean() / travel

    m_lbs = miss(lbs)
    assert 0.0 < m_lbs < 0.05
    # LBS's error on the limb, grown by just under 0.1 of the travel: within 0.1 of LBS,
    # farther than 0.1 from the rigid turn
    bad = lbs.copy()
    bad[limb] = rigid + (1.0 + (0.1 - m_lbs / 2) / m_lbs) * (lbs[limb] - rigid)
    assert np.linalg.norm(bad - lbs, axis=1).sum() <= 0.1 * travel * limb.sum()
    assert miss(bad) > 0.1
    assert not d.follows(bad, lbs, turned, T)
    assert np.array_equal(d._guarded(bad, None, lbs, turned, T), lbs)
    # the correction as solved follows
    assert d.follows(d.deform(pose, guard=False), lbs, turned, T)


def _short_thick_limb():
    """A limb about as long as it is thick, bent at its middle (weights blending +-0.05)."""
    from .conftest import tube_rig

    return tube_rig(length=0.8, radius=0.3, blend=0.05,
                    mesh=shapes.cylinder(0.8, 0.3, sections=32))


def _limb_miss(rig, T):
    """The limb's miss of the rigid turn of the tip's bone (the guard's and benchmark's)."""
    turned = np.any(joint_transforms_rest(len(T)) != T, axis=(1, 2))
    W = weight_matrix(rig.weights, rig.skeleton.n_joints)
    limb = np.asarray(W[:, np.flatnonzero(turned)].sum(axis=1)).ravel() >= 0.5
    rest = rig.mesh.vertices[limb]
    rigid = rest @ T[rig.tip, :, :3].T + T[rig.tip, :, 3]
    travel = np.linalg.norm(rigid - rest, axis=1).mean()
    return turned, lambda v: np.linalg.norm(v[limb] - rigid, axis=1).mean() / travel


@pytest.mark.parametrize("angle", [90.0, 135.0])
def test_a_short_thick_limb_is_held_to_its_rigid_turn_not_left_to_lbs(angle):
    """A limb about as long as it is thick lies mostly inside the region of interest; the
    solve spreads the bend over it, so the whole limb lags its rigid turn (0.13 of its
    travel, inside and outside of the bend alike) and the guard showed LBS (on the shared
    pipeline rigs, 254 of 604 bends, half of the correction's pairs gain).  The guard now
    solves again with the limb's near-rigid vertices held and shows that, or a blend of it
    with the free solve: it follows, and still has fewer pairs than LBS."""
    import dataclasses

    from skeletor_core.params import Params

    rig = _short_thick_limb()
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, angle))
    T = joint_transforms(sk, pose)
    turned, miss = _limb_miss(rig, T)
    lbs = linear_blend_skinning(m.vertices, sk, rig.weights, pose)
    assert miss(lbs) < 0.05
    # without the held solve the guard can only show LBS
    p = Params()
    never = dataclasses.replace(p, deform=dataclasses.replace(p.deform, limb_hold=0.0))
    d = LaplacianDeformer(m, sk, rig.weights, never)
    d.select(rig.tip)
    assert np.array_equal(d.deform(pose), lbs) and d.last_result == "lbs"
    # the hold alone: the contact step (on by default, test_contact.py) would push the
    # held limb at the guard's edge past it, and the guard would show it unpushed
    no_contact = dataclasses.replace(p, deform=dataclasses.replace(p.deform, contact=False))
    d = LaplacianDeformer(m, sk, rig.weights, no_contact)
    d.select(rig.tip)
    free = d.deform(pose, guard=False)
    assert miss(free) > 0.12 and not d.follows(free, lbs, turned, T)
    x = d.deform(pose)
    assert d.last_result in ("held", "blend")
    assert miss(x) <= 0.1 and d.follows(x, lbs, turned, T)
    assert count_self_intersections(x, m.faces) < count_self_intersections(lbs, m.faces)
    still = _still(rig.weights, T)
    assert still.sum() > 0.3 * m.n_vertices and np.array_equal(x[still], m.vertices[still])
    # the held factor is made once for the selection, not per frame
    n = d.n_factorizations
    d.deform(pose)
    assert d.n_factorizations == n == 2


def test_the_guard_blends_the_free_and_held_solves_as_far_as_the_limb_follows():
    """Holding the whole near-rigid limb is stiffer than following needs: at 90 degrees the
    held solve of the short thick limb keeps 0.8 of LBS's pairs (75 of 96), where the free
    solve, which lags by 0.14, has none.  Between them, ``held + s (free - held)`` at the
    largest ``s`` that still follows keeps the limb within the guard's 0.1 and has 0.6 of
    LBS's pairs (58); on the shared pipeline rigs the blend takes the correction's pairs
    from 0.71 to 0.59 of LBS's."""
    rig = _short_thick_limb()
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 90.0))
    T = joint_transforms(sk, pose)
    _, miss = _limb_miss(rig, T)
    lbs = linear_blend_skinning(m.vertices, sk, rig.weights, pose)
    from skeletor_core.cli import parse_settings

    # the blend alone: it stops at the guard's edge, past which the contact step (on by
    # default, test_contact.py) would push it, and the guard would show it unpushed
    d = LaplacianDeformer(m, sk, rig.weights, parse_settings(["deform.contact=false"]))
    d.select(rig.tip)
    x = d.deform(pose)
    assert d.last_result == "blend"
    # as far toward the free solve as the guard allows (bisection to 1/1024 of the way)
    assert 0.09 < miss(x) <= 0.1
    assert count_self_intersections(x, m.faces) <= 0.7 * count_self_intersections(lbs, m.faces)
    still = _still(rig.weights, T)
    assert np.array_equal(x[still], m.vertices[still])


def test_the_guard_counts_only_the_pairs_a_bend_makes():
    """A model's own intersections (a button through the sleeve) are no credit: a
    correction that parts them and makes as many new ones elsewhere has more new pairs
    than LBS (on the shared artist rigs the blend did this once, 663 new pairs against
    LBS's 647 while parting 32 of the model's own), and the guard shows LBS."""
    from skeletor_core.types import Mesh

    from .conftest import tube_rig

    tube = shapes.cylinder(2.0, 0.15, sections=32)
    # a small closed box through the tube's wall, on the moving side near the elbow
    box = shapes.cylinder(0.06, 0.05, axis=(1.0, 0.0, 0.0), centre=(0.15, 0.3, 0.0),
                          sections=8, caps="flat")
    n = tube.n_vertices
    mesh = Mesh(np.vstack([tube.vertices, box.vertices]),
                np.vstack([tube.faces, box.faces + n]))
    rig = tube_rig(mesh=mesh)
    sk = rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 20.0))
    T = joint_transforms(sk, pose)
    turned = np.any(joint_transforms_rest(len(T)) != T, axis=(1, 2))
    d = LaplacianDeformer(mesh, sk, rig.weights)
    d.select(rig.tip)
    lbs = d.lbs(pose)
    # the same pose with the box pushed through the tube's opposite wall
    x = lbs.copy()
    axis = T[rig.tip, :, :3] @ np.array([1.0, 0.0, 0.0])
    x[n:] -= 0.31 * axis
    own = count_self_intersections(mesh.vertices, mesh.faces)
    n_lbs, n_x = (count_self_intersections(v, mesh.faces) for v in (lbs, x))
    assert own > 10 and n_lbs == own           # LBS keeps the box where it was
    assert 0 < n_x <= n_lbs                    # no more pairs in all ...
    assert d.follows(x, lbs, turned, T)
    assert np.array_equal(d._guarded(x, None, lbs, turned, T), lbs)   # ... but all new
    assert d.last_result == "lbs"


def _pinned_slab_rig():
    """The arm with a thin closed slab beside its forearm (a flat arm sheet, as on 9000),
    all of it on the forearm's joint but one vertex on the upper arm's, as where a sheet
    touches a piece that stays (9000's arm sheets share a vertex with its leg sheet)."""
    from skeletor_core.types import Mesh, SkinWeights

    from .conftest import tube_rig

    arm = shapes.cylinder(2.0, 0.15, sections=32)
    slab = shapes.flat_tube(length=0.8, width=0.1, thickness=0.01, twist_deg=0.0, rings=9,
                            sections=8)
    sv = slab.vertices + [0.3, 0.5, 0.0]
    n = arm.n_vertices
    mesh = Mesh(np.vstack([arm.vertices, sv]), np.vstack([arm.faces, slab.faces + n]))
    rig = tube_rig(mesh=mesh)
    joints, weights = rig.weights.joints.copy(), rig.weights.weights.copy()
    forearm, upper = rig.elbow + 1, rig.elbow
    joints[n:], weights[n:] = 0, 0.0
    joints[n:, 0], weights[n:, 0] = forearm, 1.0
    joints[n + int(np.argmin(sv[:, 1])), 0] = upper          # its lower cap's centre
    rig.weights = SkinWeights(joints, weights, joints[:, 0].copy())
    return rig, slab.faces + n


@pytest.mark.parametrize("angle", [45.0, 90.0, 135.0])
def test_the_guard_shows_no_correction_that_swells_or_squashes_a_closed_piece(angle):
    # the solve without the volume constraint spreads the pinned vertex's pull over the
    # coarse slab and squashes it flat (-34 %, -64 %, -82 % of its volume against LBS's
    # -6 %, -11 %, -13 %): the guard keeps each closed piece within guard_volume of LBS
    from skeletor_core.cli import parse_settings
    from skeletor_core.deform.volume import piece_volumes

    rig, slab = _pinned_slab_rig()
    params = parse_settings(["deform.preserve_volume=false"])
    d = LaplacianDeformer(rig.mesh, rig.skeleton, rig.weights, params)
    d.select(rig.tip)
    pose = drag(rig.skeleton, None, rig.tip, bend_target(rig, angle))
    x = d.deform(pose)
    shown = d.last_result
    lbs, free = d.lbs(pose), d.deform(pose, guard=False)
    v0 = piece_volumes(rig.mesh.vertices, slab)[0]

    def change(v):
        return abs(piece_volumes(v, slab)[0] / v0 - 1.0)

    assert change(free) > change(lbs) + 0.2                 # the solve squashes the slab
    assert change(x) <= change(lbs) + params.deform.guard_volume + 1e-9
    # "uncontacted": a blend or held solve, shown without the contact step's push
    assert shown in ("blend", "held", "lbs", "uncontacted")
    # what LBS keeps still stays exactly still
    far = np.asarray(weight_matrix(rig.weights, rig.skeleton.n_joints)[:, rig.elbow + 1:]
                     .sum(axis=1)).ravel() == 0
    assert np.array_equal(x[far], rig.mesh.vertices[far])


def test_a_drags_moving_frames_pass_the_guards_cheap_tests():
    """Issue 13 (review28's finding 12): the frames shown while the mouse moves had no
    guard, and in half the benchmark's bends their limb lagged.  The short thick limb's
    free solve lags its rigid turn by more than 0.1 of its travel at every angle of a
    drag; each moving frame now shows LBS plus the largest share of that correction
    whose limb follows (drag_guard), the guard's own follow test, without the pairs."""
    rig = _short_thick_limb()
    m, sk = rig.mesh, rig.skeleton
    d = LaplacianDeformer(m, sk, rig.weights)
    d.select(rig.tip)
    still = None
    for angle in (30.0, 60.0, 90.0, 135.0):
        pose = drag(sk, None, rig.tip, bend_target(rig, angle))
        T = joint_transforms(sk, pose)
        turned, miss = _limb_miss(rig, T)
        lbs = linear_blend_skinning(m.vertices, sk, rig.weights, pose)
        rows, values = d.drag_correction(pose)
        solved = lbs.copy()
        solved[rows] += values
        assert miss(solved) > 0.1 and not d.follows(solved, lbs, turned, T)
        frame = d.drag_frame(pose)
        assert d.last_result == "blend"
        assert miss(frame) <= 0.1 and d.follows(frame, lbs, turned, T)
        # a share of the solve: as far towards it as the test lets (to 1/1024)
        share = (frame[rows] - lbs[rows]).ravel() @ values.ravel() / (values ** 2).sum()
        assert 0.3 < share < 1
        np.testing.assert_allclose(frame - lbs, share * (solved - lbs), atol=1e-12)
        assert not d.follows(lbs + (share + 2.0 ** -9) * (solved - lbs), lbs, turned, T)
        still = _still(rig.weights, T)
        np.testing.assert_array_equal(frame[still], m.vertices[still])
    assert still.sum() > 0.3 * m.n_vertices and d.n_factorizations == 1


def test_a_drags_moving_frame_does_not_swell_a_closed_piece_more_than_the_guard_lets():
    """The volume part of the guard, in the moving frame: with guard_volume at 1e-3 the
    short thick limb's correction may change the tube's volume by at most LBS's change
    plus a thousandth; the frame is cut to the share that keeps it (the volume a cubic
    in the share, from the faces the correction moves), where the follow test alone
    lets two thirds of it through."""
    from skeletor_core.cli import parse_settings
    from skeletor_core.deform.volume import piece_volumes

    rig = _short_thick_limb()
    m, sk = rig.mesh, rig.skeleton
    tight = LaplacianDeformer(m, sk, rig.weights, parse_settings(["deform.guard_volume=0.001"]))
    loose = LaplacianDeformer(m, sk, rig.weights)
    tight.select(rig.tip)
    loose.select(rig.tip)
    pose = drag(sk, None, rig.tip, bend_target(rig, 90.0))
    lbs = linear_blend_skinning(m.vertices, sk, rig.weights, pose)
    v0 = piece_volumes(m.vertices, m.faces)[0]

    def change(x):
        return abs(piece_volumes(x, m.faces)[0] / v0 - 1.0)

    frame, follows_only = tight.drag_frame(pose), loose.drag_frame(pose)
    assert change(follows_only) > change(lbs) + 0.002
    assert change(frame) <= change(lbs) + 0.001
    assert tight.last_result == "blend" and np.abs(frame - lbs).max() > 1e-3 * m.scale
