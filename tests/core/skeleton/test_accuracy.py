"""The skeleton follows the strokes where they say where a joint is, centred in the mesh."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.polylines import arc_position, point_at_arc_length, polyline_distances
from skeletor_core.params import Params, with_value
from skeletor_core.pipeline import rig
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.types import Mesh, SketchSession
from tests import shapes

from .synthetic import (above, label_by_nearest_polyline, reference_bones_for,
                        segmentation_from_labels)

RADIUS = 0.15


def test_an_l_tube_stroked_in_two_has_its_joint_on_the_bend_axis():
    tube = shapes.bent_tube(1.0, 1.0, 90.0, radius=RADIUS)
    cam = shapes.camera_looking_at([0, 0, 0])
    # the two strokes meet at the corner of the L, off the tube's axis (inside the bend)
    strokes = (shapes.stroke_along(cam, [[0, -1.05, 0], [0, 0, 0]], n=40, jitter=0.3, seed=2),
               shapes.stroke_along(cam, [[0, 0, 0], [1.05, 0, 0]], n=40, jitter=0.3, seed=3))
    sk = rig(tube, SketchSession(strokes), until="skeleton").skeleton
    inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]
    assert len(inner) == 1
    # the bend's axis point: the middle of the axis' arc (bend radius 1.5 r, the
    # straight runs' extensions meeting at the origin)
    bend = 1.5 * RADIUS * (1 - np.sqrt(0.5))
    axis_point = np.array([bend, -bend, 0.0])
    assert np.linalg.norm(sk.positions[inner[0]] - axis_point) < 0.1 * RADIUS


def test_an_arm_leaving_a_torso_at_an_angle_keeps_its_shoulder_on_the_arm():
    """Strokes up the chest to the shoulder and out along the arm meet at an angle.

    The section across their bisector is the torso's, and its centre lies up
    in the torso's top: the shoulder joint went there, 0.13 off the arm's
    axis (the arm's radius is 0.1; the elephant's shoulders went 10 units down
    into its chest, 8184's pelvis to the back of its dress).  A meeting point
    already inside moves at most a local radius, unless the centre is much
    deeper: it stays on the arm, at the torso's side.
    """
    mesh = shapes.torso_with_arm()
    cam = shapes.camera_looking_at((0.5, 0.5, 0.0), parallel_scale=1.0)
    strokes = (shapes.stroke_along(cam, [(0.0, 0.1, 0.0), (0.3, 0.95, 0.0)], n=30),
               shapes.stroke_along(cam, [(0.3, 0.95, 0.0), (1.2, 0.95, 0.0)], n=30))
    for shift, on_arm in ((1000.0, False), (1.0, True)):
        params = with_value(Params(), "skeleton", "meeting_centre_max_shift", shift)
        sk = rig(mesh, SketchSession(strokes), params, until="skeleton").skeleton
        inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")
                 and sk.positions[j, 0] < 0.5]
        assert len(inner) == 1
        p = sk.positions[inner[0]]
        assert (np.hypot(p[1] - 0.95, p[2]) < 0.03 and abs(p[0] - 0.3) < 0.05) == on_arm, p


def _palm_session(palm_lines):
    cam = shapes.camera_looking_at((0.0, -0.15, 0.0), parallel_scale=1.2)
    knuckles = [(x, 0.18, 0.0) for x in (-0.15, 0.0, 0.15)]
    lines = ([[(0, -0.95, 0), (0, -0.43, 0)]] + palm_lines
             + [[k, (k[0], 0.7, 0.0)] for k in knuckles])
    return SketchSession(tuple(shapes.stroke_along(cam, ln, n=30) for ln in lines))


def test_a_palm_stroked_from_the_wrist_to_each_knuckle_has_its_junction_at_the_wrist():
    """Three palm strokes start at the wrist, one to each knuckle, and merge into one
    reference bone: the user drew the metacarpals from the wrist.

    Without the fan rule the palm's junction went to the first knuckle
    (-0.15, 0.18), the drawn bone's end nearest the knuckles' junction, and
    the other fingers' bones ran across the knuckles to it (the shared hand's
    junction sat mid-palm, 21 % of the model from any artist joint).
    """
    mesh = shapes.palm_on_forearm()
    session = _palm_session([[(0, -0.43, 0), (x, 0.18, 0)] for x in (-0.15, 0.0, 0.15)])
    for fan, at_wrist in ((0, False), (3, True)):
        params = with_value(Params(), "skeleton", "junction_fan_strokes", fan)
        res = rig(mesh, session, params, until="skeleton")
        assert [len(rb.strokes) for rb in res.analysis.reference_bones].count(3) == 1
        sk = res.skeleton
        junctions = [j for j in range(sk.n_joints) if sk.kinds[j] == "junction"]
        assert len(junctions) == 1
        p = sk.positions[junctions[0]]
        assert (np.linalg.norm(p - (0.0, -0.43, 0.0)) < 0.04) == at_wrist, p
        if at_wrist:
            # each knuckle's joint hangs from the junction by a bone of its own
            for x in (-0.15, 0.0, 0.15):
                k = int(np.argmin(np.linalg.norm(sk.positions - (x, 0.18, 0.0), axis=1)))
                assert sk.kinds[k] == "boundary"
                assert np.linalg.norm(sk.positions[k] - (x, 0.18, 0.0)) < 0.02
                assert sk.bone_root(k) == junctions[0]


def test_a_fan_needs_its_strokes_to_start_together_at_one_end_only():
    """Three strokes over one line (a bone drawn three times) gather at both ends of
    their reference bone: no fan; too few strokes, or the rule off: none either."""
    from skeletor_core.skeleton.junctions import fan_end
    from skeletor_core.types import ReferenceBone

    mesh = shapes.palm_on_forearm()
    sp = Params().skeleton
    ref = np.array([(0.0, -0.43, 0.0), (0.0, -0.1, 0.0), (0.0, 0.18, 0.0)])
    rb = ReferenceBone(ref, np.zeros(1, np.int64), strokes=(1, 2, 3))
    fan = _palm_session([[(0, -0.43, 0), (x, 0.18, 0)] for x in (-0.15, 0.0, 0.15)]).strokes
    same = _palm_session([[(0, -0.43, 0), (0.0, 0.18, 0)]] * 3).strokes
    assert np.allclose(fan_end(mesh, rb, fan, sp), ref[0])
    assert fan_end(mesh, rb, same, sp) is None
    # drawn from the wrist three times, one stopping short: no fan either
    short = _palm_session([[(0, -0.43, 0), (0.0, y, 0)] for y in (0.18, 0.18, -0.1)]).strokes
    assert fan_end(mesh, rb, short, sp) is None
    assert fan_end(mesh, ReferenceBone(ref, np.zeros(1, np.int64), strokes=(1, 2)), fan,
                   sp) is None
    off = with_value(Params(), "skeleton", "junction_fan_strokes", 0).skeleton
    assert fan_end(mesh, rb, fan, off) is None


def test_a_torso_stroked_three_times_one_stopping_short_is_no_fan():
    """Three torso strokes start at the pelvis, one stops at the chest: a bone drawn
    over several times ends along it, not apart like a palm's knuckles.

    Taken for a fan, the torso was one group with its junction at the pelvis:
    the spine was gone and the neck and both shoulders hung from the pelvis.
    """
    cam = shapes.camera_looking_at((0.0, 0.9, 0.0), direction=(0, 0, -1), distance=5.0,
                                   parallel_scale=1.1, window_size=(800, 600))
    d = np.array([np.sin(np.pi / 4), -np.cos(np.pi / 4), 0.0])
    lines = [[(0.0, 0.9, 0.0), (0.0, top, 0.0)] for top in (1.42, 1.42, 1.2)]
    lines += [[(0.0, 1.48, 0.0), (0.0, 1.74, 0.0)]]
    for s in (1, -1):
        lines += [[(0.22 * s, 1.34, 0.0), tuple(np.array([0.2 * s, 1.36, 0]) + 0.6 * d * [s, 1, 1])],
                  [(0.09 * s, 0.86, 0.0), (0.11 * s, 0.06, 0.0)]]
    session = SketchSession(tuple(shapes.stroke_along(cam, ln, n=30, jitter=0.7, seed=k)
                                  for k, ln in enumerate(lines)))
    res = rig(shapes.figure(), session, until="skeleton")
    assert max(len(rb.strokes) for rb in res.analysis.reference_bones) == 3
    sk = res.skeleton
    heights = sorted(round(float(sk.positions[j, 1]), 2) for j in range(sk.n_joints)
                     if sk.kinds[j] == "junction")
    assert len(heights) == 2 and abs(heights[0] - 0.9) < 0.05 and abs(heights[1] - 1.45) < 0.05


def test_every_limb_has_its_own_first_joint_where_it_leaves_a_junction(mannequin,
                                                                         mannequin_session):
    sk = rig(mannequin, mannequin_session, until="skeleton").skeleton
    checked = 0
    for j in range(sk.n_joints):
        p = sk.parents[j]
        if p < 0 or sk.parts[j] == sk.parts[p]:
            continue
        # the first segment of a part other than its parent's: it leaves an articulation
        # joint that only its own part's bones leave (no junction of the parent part)
        head = sk.bone_root(j) if sk.kinds[p] == "node" else p
        assert sk.kinds[head] != "node"
        leaving = {int(sk.parts[c]) for c in sk.children[head]}
        assert leaving == {int(sk.parts[j])}, (j, head, leaving)
        checked += 1
    assert checked >= 8


def _one_stroke_rig(mesh, length, params=None):
    cam = shapes.camera_looking_at([0, 0, 0])
    half = 0.5 * length + 0.05
    stroke = shapes.stroke_along(cam, [[0, -half, 0], [0, half, 0]], n=60, jitter=0.3, seed=4)
    sk = rig(mesh, SketchSession((stroke,)), params, until="skeleton").skeleton
    return sk, [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]


def test_a_limb_stroked_in_one_go_gets_its_joint_where_it_narrows():
    # an elbow's waist at the middle of a straight tube, stroked end to end in one go
    tube = shapes.grooved_tube(2.0, 0.2, groove_at=0.5, depth=0.4, width=0.1)
    sk, inner = _one_stroke_rig(tube, 2.0)
    assert len(inner) == 1
    assert np.linalg.norm(sk.positions[inner[0]]) < 0.25 * 0.2


def test_a_shallow_waist_is_a_joint_only_where_a_limb_bends():
    # a 23 % waist (inner_narrowing asks 26 %) halfway along a limb stroked in one go is
    # its elbow (17364's and 15930's tapering arms narrow that little there); the same
    # waist at 0.8 of the limb, where no elbow or knee is, is none (2982's hocks).  The
    # tube is on no torso and 10 radii long (over inner_limb_max_radii): unlike the
    # proportions joint, the shallow waist counts on any bone inner_joints looks at
    tube = shapes.grooved_tube(2.0, 0.2, groove_at=0.5, depth=0.23, width=0.1)
    sk, inner = _one_stroke_rig(tube, 2.0)
    assert len(inner) == 1
    assert np.linalg.norm(sk.positions[inner[0]]) < 0.25 * 0.2
    _, inner = _one_stroke_rig(shapes.grooved_tube(2.0, 0.2, groove_at=0.8, depth=0.23,
                                                   width=0.1), 2.0)
    assert inner == []


def _thigh_knee_calf(knee_at: float = 1.0, calf: float = 0.027):
    """A leg 2 long along ``+y``: a thigh (r 0.2) narrowing to a knee (r 0.138) ``knee_at``
    along it, a calf ``calf`` thicker than the knee 0.35 past it, then the knee's radius
    again."""
    def radius(s):
        x = np.clip((s - (knee_at - 0.25)) / 0.25, 0.0, 1.0)
        return (0.138 + 0.062 * (1.0 - (3.0 * x ** 2 - 2.0 * x ** 3))
                + calf * np.exp(-0.5 * ((s - knee_at - 0.35) / 0.15) ** 2))

    return shapes.tube([[0, -1.0, 0], [0, 1.0, 0]], radius, ring_step=0.02)


def test_a_knee_between_a_thick_thigh_and_a_slim_calf_is_a_joint():
    """A knee's waist lies 30 % below the thigh but only about 16 % below the calf
    (17364's legs: 33-35 % and 15-17 %), under inner_limb_narrowing's 20 % on both
    sides.  Halfway along a limb stroked in one go it is the knee
    (inner_knee_narrowing); the same waist at 0.8 of the limb is none, and so is a
    thigh giving way to a calf no thicker than the knee (no waist: both sides must
    rise)."""
    sk, inner = _one_stroke_rig(_thigh_knee_calf(), 2.0)
    assert len(inner) == 1
    assert np.linalg.norm(sk.positions[inner[0]]) < 0.25 * 0.138
    assert _one_stroke_rig(_thigh_knee_calf(knee_at=1.6), 2.0)[1] == []
    assert _one_stroke_rig(_thigh_knee_calf(calf=0.0), 2.0)[1] == []
    off = with_value(Params(), "skeleton", "inner_knee_narrowing", 0.0)
    assert _one_stroke_rig(_thigh_knee_calf(), 2.0, off)[1] == []


def test_a_knee_above_a_short_calf_is_a_joint():
    """The same thigh and knee, with a short calf (its widest 0.1 below the knee) and
    an ankle narrower than the knee (r 0.11) a window's reach below it (17364 messy's
    left leg): the knee is not the least within the window, the ankle is.  Measured up
    to where the profile first falls below it again, it still lies 30 % below the thigh
    and 16 % below the calf, and is the knee; the ankle's step is a joint as well."""
    def radius(s):
        x = np.clip((s - 0.75) / 0.25, 0.0, 1.0)
        y = np.clip((s - 1.16) / 0.14, 0.0, 1.0)
        return (0.138 + 0.062 * (1.0 - (3.0 * x ** 2 - 2.0 * x ** 3))
                + 0.03 * np.exp(-0.5 * ((s - 1.1) / 0.05) ** 2)
                - 0.028 * (3.0 * y ** 2 - 2.0 * y ** 3))

    leg = shapes.tube([[0, -1.0, 0], [0, 1.0, 0]], radius, ring_step=0.02)
    sk, inner = _one_stroke_rig(leg, 2.0)
    y = sorted(sk.positions[inner, 1])
    assert len(y) == 2
    assert abs(y[0]) < 0.25 * 0.138  # the knee
    assert 0.2 < y[1] < 0.4  # the ankle's step


def test_a_limb_stroked_in_one_go_hangs_from_an_end_not_from_its_elbow():
    # without a junction the root is the centre-most articulation joint; the waist's
    # joint is the most central, but a rig rooted at an elbow moves the body with it
    tube = shapes.grooved_tube(2.0, 0.2, groove_at=0.5, depth=0.4, width=0.1)
    sk, inner = _one_stroke_rig(tube, 2.0)
    assert len(inner) == 1
    (root,) = sk.roots
    assert root != inner[0]
    assert sk.kinds[root] == "end"


def test_a_limb_stroked_in_one_go_gets_its_joint_where_a_thick_part_ends():
    # a palm giving way to a finger: thick for y < 0, thin beyond, stroked in one go
    def radius(s):
        return 0.15 + 0.15 / (1 + np.exp((s - 1.0) / 0.04))

    tube = shapes.tube([[0, -1.0, 0], [0, 1.0, 0]], radius, ring_step=0.02)
    sk, inner = _one_stroke_rig(tube, 2.0)
    assert len(inner) == 1
    # where the narrowing ends (y = 0.12: the radius within 5 % of the thin part's)
    assert abs(sk.positions[inner[0]][1] - 0.12) < 0.5 * 0.15


def test_a_straight_uniform_limb_stroked_in_one_go_gets_no_inner_joint():
    _, inner = _one_stroke_rig(shapes.cylinder(2.0, 0.2), 2.0)
    assert inner == []


def _torso_with_arms_rig(arm_to: float, arm_radius: float, params=None, shoulder=None):
    """A torso (r 0.2, y from -1 to 0.6) with a head on top and two straight arms of
    uniform radius along +-x at y = 0.3, each stroked in one go from the torso's side;
    ``shoulder`` (x, r): each arm thicker, radius r, up to x."""
    caps = [((0, -1, 0), (0, 0.6, 0), 0.2), ((0, 0.6, 0), (0, 1.1, 0), 0.14)]
    for side in (1, -1):
        caps.append(((0, 0.3, 0), (side * arm_to, 0.3, 0), arm_radius))
        if shoulder is not None:
            caps.append(((0, 0.3, 0), (side * shoulder[0], 0.3, 0), shoulder[1]))
    m = arm_to + arm_radius + 0.1
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-m, -1.4, -0.4], [m, 1.4, 0.4]], 0.025)
    tip = arm_to + 0.5 * arm_radius
    lines = [[[0, -1.15, 0], [0, 0.7, 0]], [[0, 0.7, 0], [0, 1.2, 0]],
             [[0.25, 0.3, 0], [tip, 0.3, 0]], [[-0.25, 0.3, 0], [-tip, 0.3, 0]]]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines), params)
    arm_joints = [[j for j in range(sk.n_joints) if sk.kinds[j] == "joint" and sk.parts[j] == p]
                  for p in (2, 3)]
    return sk, arm_joints, tip


def test_an_arm_stroked_in_one_go_without_a_waist_gets_its_elbow_halfway():
    # a uniform arm 6 radii long on a torso: no waist, no step, no bend; an arm or a
    # leg that long bends near its middle (17364's and 8330's tapering limbs)
    from skeletor_core.params import Params, with_value

    sk, arm_joints, tip = _torso_with_arms_rig(0.8, 0.13)
    for side, joints in zip((1, -1), arm_joints):
        assert len(joints) == 1
        # halfway from the arm's root joint (x = 0.25) to its tip, within a radius
        assert abs(sk.positions[joints[0], 0] - side * 0.5 * (0.25 + tip)) < 0.13
        assert abs(sk.positions[joints[0], 1] - 0.3) < 0.1 * 0.13
    off = with_value(Params(), "skeleton", "inner_limb_max_radii", 0.0)
    assert _torso_with_arms_rig(0.8, 0.13, off)[1] == [[], []]


@pytest.mark.parametrize("arm_to, shoulder_to", [(0.95, 0.3), (0.8, 0.4)])
def test_a_thick_shoulder_near_the_root_does_not_stand_in_for_the_elbow(arm_to, shoulder_to):
    # a shoulder thicker than the arm (r 0.16 to x = 0.3, the arm r 0.1 to 0.95): the
    # mesh's step where it ends lies about a third of the way along the arm and is then
    # dropped as the root's own joint; it does not count as a joint near the middle.
    # On a shorter arm (to 0.8, 6 radii long; the shoulder to 0.4) the step lies within
    # inner_limb_tolerance of the middle, yet as near the root as inner_step_clearance_radii
    # drops: it stood in for the elbow, then went, and the arm had no joint (17364's
    # legs: a thigh's step by the hip, 0.43 of the leg down, and no knee)
    sk, arm_joints, tip = _torso_with_arms_rig(arm_to, 0.1, shoulder=(shoulder_to, 0.16))
    for side, joints in zip((1, -1), arm_joints):
        assert len(joints) == 1
        assert abs(sk.positions[joints[0], 0] - side * 0.5 * (0.25 + tip)) < 0.1


def test_a_long_thin_limb_gets_no_elbow_from_proportions():
    # 12 radii long: a tail, a trunk or a finger, not an arm; no joint where nothing says so
    _, arm_joints, _ = _torso_with_arms_rig(1.2, 0.08)
    assert arm_joints == [[], []]


def test_a_part_stroked_past_where_its_neighbours_attach_keeps_its_tip():
    # a body stroked from the waist up to the head, with an arm attached just past the
    # stroke's middle and one below it (15930's head part): the head's tip is free
    caps = [((0, -1, 0), (0, 1, 0), RADIUS), ((0, 0.45, 0), (-1, 0.45, 0), 0.1),
            ((0, 0.1, 0), (1, 0.1, 0), 0.1)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-1.3, -1.3, -0.3], [1.3, 1.3, 0.3]], 0.025)
    lines = [[[0, -0.95, 0], [0, -0.2, 0]], [[0, -0.2, 0], [0, 0.95, 0]],
             [[-0.05, 0.45, 0], [-0.95, 0.45, 0]], [[0.05, 0.1, 0], [0.95, 0.1, 0]]]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    body_ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end" and sk.parts[j] == 1]
    assert len(body_ends) == 1
    assert np.linalg.norm(sk.positions[body_ends[0]] - [0, 0.95, 0]) < 0.1 * RADIUS
    assert len(sk.children[body_ends[0]]) == 0


def test_a_body_stroked_from_end_to_end_past_both_arms_keeps_both_its_tips():
    # a body stroked in one go from the pelvis to the head, both arms leaving it between
    # (8184's quick torso): neither boundary covers an end of the stroke, so both ends
    # are free; before, only the one farther from the arms was, and the head was lost
    caps = [((0, -1, 0), (0, 1, 0), RADIUS), ((0, 0.2, 0), (-1, 0.2, 0), 0.1),
            ((0, 0.2, 0), (1, 0.2, 0), 0.1)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-1.3, -1.3, -0.3], [1.3, 1.3, 0.3]], 0.025)
    lines = [[[0, -0.95, 0], [0, 0.95, 0]], [[-0.05, 0.2, 0], [-0.95, 0.2, 0]],
             [[0.05, 0.2, 0], [0.95, 0.2, 0]]]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    body_ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end" and sk.parts[j] == 0]
    assert len(body_ends) == 2
    tips = sorted(sk.positions[body_ends].tolist(), key=lambda q: q[1])
    for tip, y in zip(tips, (-0.95, 0.95)):
        assert np.linalg.norm(np.array(tip) - [0, y, 0]) < 0.1 * RADIUS, tip


def test_a_leg_stroked_on_along_its_foot_ends_where_the_stroke_ends():
    # a leg hanging on a flat foot, stroked down the leg and on along the sole (the
    # elephant's feet): the stroke's end lies inside the foot but near its sole, so it is
    # shallow; the leg's level-set chain stops at the ankle, 1.5 of its radii away.  Where
    # the stroke goes on that far beyond the chain, the user drew the foot: its end joint
    caps = [((0, 1.4, 0), (0, 1.6, 0), 0.35), ((0, 1.2, 0), (0, 0.1, 0), RADIUS),
            ((-0.05, 0.0, -0.05), (0.05, 0.0, 0.25), 0.08)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.05),
                                   [[-0.6, -0.3, -0.6], [0.6, 2.1, 0.6]], 0.02)
    lines = [[[0, 1.3, 0], [0, 1.7, 0]],
             [[0, 1.15, 0], [0, 0.1, 0], [0, -0.03, 0.1], [0, -0.04, 0.26]]]
    labels = label_by_nearest_polyline(mesh, lines)
    seg = segmentation_from_labels(mesh, labels)
    bones = reference_bones_for(mesh, labels, lines)
    for beyond, on_foot in ((1.5, True), (100.0, False)):
        params = with_value(Params(), "skeleton", "stroke_end_beyond_radii", beyond)
        sk = extract_skeleton(mesh, seg, bones, params)
        ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end" and sk.parts[j] == 1]
        assert len(ends) == 1
        gap = np.linalg.norm(sk.positions[ends[0]] - lines[1][-1])
        assert (gap < 0.05) == on_foot, sk.positions[ends[0]]


def _inner_joints(mesh, strokes, **skeleton_values):
    """The skeleton of ``strokes`` on ``mesh`` and its joints that are neither nodes nor
    ends, with the given ``skeleton`` parameters set (a value of None keeps the default)."""
    params = Params()
    for name, value in skeleton_values.items():
        if value is not None:
            params = with_value(params, "skeleton", name, value)
    sk = rig(mesh, SketchSession(strokes), params, until="skeleton").skeleton
    return sk, [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]


def _kinked_tube_rig(two_strokes: bool, chain_meet_radii: float | None = None):
    """A straight tube (r 0.15, y from -1 to 1) stroked with an 18-degree kink of the hand
    at y = 0.5: as two strokes meeting end to end at y = 0 (a stroke per bone), or in one."""
    tube = shapes.cylinder(2.0, RADIUS)
    cam = shapes.camera_looking_at([0, 0, 0])
    kinked = [[0, 0, 0], [0.08, 0.5, 0], [0, 1.05, 0]]
    if two_strokes:
        strokes = (shapes.stroke_along(cam, [[0, -1.05, 0], [0, 0, 0]], n=30, seed=5),
                   shapes.stroke_along(cam, kinked, n=30, seed=6))
    else:
        strokes = (shapes.stroke_along(cam, [[0, -1.05, 0]] + kinked, n=60, seed=5),)
    return _inner_joints(tube, strokes, chain_meet_radii=chain_meet_radii)


def test_a_stroke_per_bone_puts_no_joint_at_a_kink_of_the_hand():
    # strokes meeting end to end: the user starts a new stroke at each joint, so the
    # kink inside the second stroke is no joint; the one joint is where they meet
    sk, inner = _kinked_tube_rig(two_strokes=True)
    assert len(inner) == 1
    assert abs(sk.positions[inner[0], 1]) < RADIUS
    # the rule is what removes it: without it the kink is a joint as well
    _, before = _kinked_tube_rig(two_strokes=True, chain_meet_radii=0.0)
    assert len(before) == 2


def test_a_limb_chain_stroked_in_one_go_keeps_the_joint_at_its_bend():
    # the same kink in one stroke along the whole limb is where the chain bends
    sk, inner = _kinked_tube_rig(two_strokes=False)
    assert len(inner) == 1
    assert abs(sk.positions[inner[0], 1] - 0.5) < RADIUS


def _off_axis_bend_rig(offset: float, centre_radii: float | None = None):
    """A tube bent by 70 degrees (r 0.15, bend radius r: the level sets cut its corner)
    stroked once, the stroke's two straight runs ``offset`` to the side of the axis
    (positive: toward the inside of the bend); its inner joints, the axis, and the
    axis' arc position of the stroke's corner."""
    angle = np.radians(70.0)
    tube = shapes.bent_tube(1.0, 1.0, 70.0, radius=RADIUS, bend_radius=RADIUS)
    axis = shapes.bent_path(1.0, 1.0, 70.0, RADIUS)
    cam = shapes.camera_looking_at([0, 0, 0])
    side_a = np.array([1.0, 0.0, 0.0])
    side_b = np.array([np.cos(angle), -np.sin(angle), 0.0])
    corner = offset * (side_a + side_b) / (1.0 + side_a @ side_b)  # on both runs' offsets
    drawn = [[0.0, -1.0, 0.0] + offset * side_a, corner,
             np.array([np.sin(angle), np.cos(angle), 0.0]) + offset * side_b]
    # 61 points: the corner is one of them
    stroke = shapes.stroke_along(cam, drawn, n=61, seed=5)
    sk, inner = _inner_joints(tube, (stroke,), centre_across_radii=centre_radii)
    return sk, inner, axis, arc_position(axis, corner)


def _turn(a, b, c) -> float:
    """The turn of the polyline a, b, c at b, in degrees."""
    u, w = b - a, c - b
    return float(np.degrees(np.arccos(np.clip(u @ w / (np.linalg.norm(u) * np.linalg.norm(w)),
                                              -1.0, 1.0))))


def test_a_bend_stroked_off_the_axis_puts_its_joint_there_along_centred_across():
    # the stroke says where along the limb it bends, the mesh where across it: the
    # joint is at the corner's arc position and on the tube's axis, whichever side of
    # the axis the hand drew, 0.4 r off it
    for offset in (0.4 * RADIUS, -0.4 * RADIUS):
        sk, inner, axis, at = _off_axis_bend_rig(offset)
        assert len(inner) == 1
        q = sk.positions[inner[0]]
        assert abs(arc_position(axis, q) - at) < 0.1 * RADIUS, (offset, q)
        assert polyline_distances(axis, q[None])[0] < 0.1 * RADIUS, (offset, q)
        # and its bone moves with it: the points beside it lie before and after it
        # along the limb, and the bone turns there no more than the axis does between
        # them (no spike where the joint left its nodes, none folding back past it)
        before = sk.positions[sk.parents[inner[0]]]
        after = sk.positions[np.flatnonzero(sk.parents == inner[0])[0]]
        s0, s1 = arc_position(axis, before), arc_position(axis, after)
        assert min(s0, s1) < arc_position(axis, q) < max(s0, s1), (offset, s0, s1)
        a0, a1 = point_at_arc_length(axis, [s0, s1])
        axis_turn = _turn(a0, point_at_arc_length(axis, arc_position(axis, q)), a1)
        assert _turn(before, q, after) < axis_turn + 15.0, (offset, _turn(before, q, after))
    # the rule is what centres it: the level-set bone's point nearest the drawn bend
    # lies inside the corner
    sk, inner, axis, _ = _off_axis_bend_rig(0.4 * RADIUS, centre_radii=0.0)
    assert len(inner) == 1
    assert polyline_distances(axis, sk.positions[inner][:1])[0] > 0.2 * RADIUS


def _drawn_twice_rig(shifts, merge_radii: float | None = None):
    """A tube bent by 40 degrees at the origin (r 0.15), drawn over twice in one go, each
    stroke bending ``shifts[i]`` along +y from the bend's corner."""
    angle = 40.0
    tube = shapes.bent_tube(1.0, 1.0, angle, radius=RADIUS)
    cam = shapes.camera_looking_at([0, 0, 0])
    out = np.array([np.sin(np.radians(angle)), np.cos(np.radians(angle)), 0.0])
    strokes = tuple(shapes.stroke_along(cam, [[0, -1.05, 0], [0, s, 0], [0, s, 0] + (1.05 - s) * out],
                                        n=60, seed=5 + i) for i, s in enumerate(shifts))
    return _inner_joints(tube, strokes, stroke_bend_merge_radii=merge_radii)


def test_a_limb_drawn_over_twice_gets_one_elbow_between_its_two_bends():
    # the two strokes bend a third of a radius before and after the corner: one elbow,
    # between them, where a single stroke bending at the corner puts it
    sk, inner = _drawn_twice_rig((0.05, -0.05))
    assert len(inner) == 1
    assert abs(sk.positions[inner[0], 1]) < 0.15 * RADIUS
    one, [j] = _drawn_twice_rig((0.0,))
    assert np.linalg.norm(sk.positions[inner[0]] - one.positions[j]) < 0.15 * RADIUS
    # the rule is what moves it: without it the elbow is the first bend along the bone
    sk, inner = _drawn_twice_rig((0.05, -0.05), merge_radii=0.0)
    assert len(inner) == 1
    assert abs(sk.positions[inner[0], 1]) > 0.3 * RADIUS


def _side_by_side_rig(params=None, turn=None, scale: float = 1.0):
    """A star (r 0.12) whose lower arm forks: the long arm to (1.6, 0, 0), stroked from
    the centre, touches the two short arms at its root, a 2-end part whose ends' bones
    (built as a multiple-end part's) run side by side to a junction by its tip.  With
    ``turn`` (3, 3) and ``scale``, the model and its bones are turned and scaled, and the
    skeleton's positions are brought back.  Returns the skeleton and r."""
    r = 0.12
    caps = [((0, 0, 0), (1.6, 0, 0), r), ((0, 0, 0), (0, 0.7, 0), r),
            ((0, 0, 0), (0, -0.8, 0), r), ((0, -0.8, 0), (0.45, -1.2, 0), 0.8 * r),
            ((0, -0.8, 0), (-0.45, -1.2, 0), 0.8 * r)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-0.7, -1.5, -0.3], [1.9, 1.0, 0.3]], 0.03)
    lines = [np.array(line, dtype=np.float64) for line in (
        [[0, 0, 0], [1.6, 0, 0]], [[0, 0.35, 0], [0, 0.7, 0]], [[0, -0.3, 0], [0, -0.8, 0]],
        [[0.1, -0.9, 0], [0.45, -1.2, 0]], [[-0.1, -0.9, 0], [-0.45, -1.2, 0]])]
    turn = np.eye(3) if turn is None else np.asarray(turn, dtype=np.float64)
    mesh = Mesh(scale * mesh.vertices @ turn.T, mesh.faces)
    lines = [scale * line @ turn.T for line in lines]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines), params)
    return dataclasses.replace(sk, positions=sk.positions @ turn / scale), r


def test_a_limb_with_its_ends_side_by_side_at_its_root_does_not_root_the_rig_at_its_tip():
    # the long arm is the largest part, but the rig hangs from the fork at the lower arm's
    # end
    sk, r = _side_by_side_rig()
    assert np.linalg.norm(sk.positions[sk.roots[0]] - [0, -0.8, 0]) < r


def test_a_neighbour_at_a_limbs_root_does_not_hang_from_its_tip():
    # turning the long arm must not swing the upper short arm beside its root: no joint
    # between the root and that arm's end lies out along the long arm
    sk, r = _side_by_side_rig()
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
    up = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [0, 0.7, 0]))
    a, b = sk.positions[int(sk.roots[0])], sk.positions[up]
    path, j = [], int(sk.parents[up])
    while j >= 0:
        path.append(j)
        j = int(sk.parents[j])
    assert float(polyline_distances(np.array([a, b]), sk.positions[path]).max()) < 2 * r


@pytest.mark.parametrize("turned", [False, True])
def test_a_limb_whose_ends_lie_at_its_root_is_one_joint_there(turned):
    # the long arm's two boundary joints lie at the centre, where the three strokes
    # start: they are one joint, with no other articulation there, and the long arm's
    # one bone runs from it to its end; the same on the model turned and scaled
    turn = Rotation.from_rotvec([0.9, -1.7, 0.4]).as_matrix() if turned else None
    sk, r = _side_by_side_rig(turn=turn, scale=3.0 if turned else 1.0)
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
    tip = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [1.6, 0, 0]))
    hub = above(sk, tip)
    assert np.linalg.norm(sk.positions[hub]) < 0.5 * r
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node"]
    assert [j for j in art if np.linalg.norm(sk.positions[j]) < 2 * r] == [hub]
    if turned:
        return
    # the rule is what does it: built as a multiple-end part, the arm's end hangs from a
    # junction by its tip
    sk, r = _side_by_side_rig(with_value(Params(), "skeleton", "ends_at_one_place_radii", 0.0))
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
    tip = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [1.6, 0, 0]))
    assert np.linalg.norm(sk.positions[above(sk, tip)]) > 1.0


def _star_rig(long_tip: float = 1.4, **values):
    """A star of three tubes meeting at the origin (r 0.15), each stroked out from there:
    the long one (to x = ``long_tip``) as two strokes meeting end to end at x = 0.7 (a
    stroke per bone), the two short ones (0.7 long) in one each.  ``values`` are
    skeleton parameters."""
    from skeletor_core.params import Params, with_value

    out = np.array([[-0.5, 0.8, 0.0], [-0.5, -0.8, 0.0]])
    out /= np.linalg.norm(out, axis=1)[:, None]
    mesh = shapes.star(np.vstack([[long_tip, 0.0, 0.0], 0.7 * out]), radius=RADIUS)
    cam = shapes.camera_looking_at([0.3, 0, 0])
    strokes = (shapes.stroke_along(cam, [[0, 0, 0], [0.7, 0, 0]], n=30, jitter=0.3, seed=0),
               shapes.stroke_along(cam, [[0.7, 0, 0], [long_tip + 0.1, 0, 0]], n=30,
                                   jitter=0.3, seed=1),
               shapes.stroke_along(cam, [[0, 0, 0], 0.77 * out[0]], n=30, jitter=0.3, seed=2),
               shapes.stroke_along(cam, [[0, 0, 0], 0.77 * out[1]], n=30, jitter=0.3, seed=3))
    params = Params()
    for name, value in values.items():
        params = with_value(params, "skeleton", name, value)
    sk = rig(mesh, SketchSession(strokes), params, until="skeleton").skeleton
    return sk, [j for j in range(sk.n_joints) if sk.kinds[j] == "junction"], mesh


def test_a_junction_goes_where_strokes_drawn_bone_by_bone_meet():
    # the bones of the short part's two boundaries run on together down it, so their
    # least-distance point slides toward its tip; the strokes start where the limbs meet
    sk, junctions, _ = _star_rig()
    assert len(junctions) == 1
    assert np.linalg.norm(sk.positions[junctions[0]]) < 0.5 * RADIUS
    # the rule is what moves it: without it the junction lies down the short part
    sk, junctions, _ = _star_rig(junction_stroke_end_radii=0.0)
    assert np.linalg.norm(sk.positions[junctions[0]]) > RADIUS


def test_a_junction_goes_where_strokes_meet_past_a_thick_limbs_short_bone():
    # the long arm's second bone is short (2.3 radii), so its own far end lies within
    # chain_meet_radii of the knee: the strokes still meet end to end there, each
    # other's nearest, every other stroke's end far off; the junction goes to the centre
    sk, junctions, _ = _star_rig(long_tip=0.95)
    assert len(junctions) == 1
    assert np.linalg.norm(sk.positions[junctions[0]]) < 0.5 * RADIUS
    # "no third end within chain_meet_radii" (junction_meet_ratio 0) sees no such
    # meeting, and the junction stays down a short part
    sk, junctions, _ = _star_rig(long_tip=0.95, junction_meet_ratio=0.0)
    assert np.linalg.norm(sk.positions[junctions[0]]) > RADIUS


def test_a_junction_stays_where_no_other_stroke_ends_at_its_strokes_end():
    # a drawn bone from the star's centre along its long arm, its junction part-way down:
    # it goes to the bone's start only when a neighbour's stroke ends there too (the
    # strokes meet); where the others end halfway out, nothing says the limbs attach there
    from skeletor_core.skeleton.junctions import stroke_end_near

    ref = np.array([[0.0, 0.0, 0.0], [0.35, 0.0, 0.0], [0.7, 0.0, 0.0]])
    mesh = _star_rig()[2]

    class _Loop:  # a boundary loop round the drawn bone's start
        centre = np.zeros(3)
        perimeter = 2 * np.pi * RADIUS

    point = np.array([0.3, 0.0, 0.0])
    far = np.array([[0.5, 0.4, 0.0], [0.5, -0.4, 0.0]])
    near = np.array([[0.02, 0.01, 0.0]])
    assert np.allclose(stroke_end_near(mesh, ref, point, [_Loop], 4.0, 0.0, near, 1.0), 0)
    assert np.allclose(stroke_end_near(mesh, ref, point, [_Loop], 4.0, 0.0, far, 1.0), point)
    # without the meeting test the end is taken wherever the others end
    assert np.allclose(stroke_end_near(mesh, ref, point, [_Loop], 4.0, 0.0, far, 0.0), 0)


def test_limbs_leaving_a_junction_where_strokes_meet_start_there():
    # each limb gets its own first joint (it turns on its own), a fifth of a radius
    # along it: its stroke starts at the junction, not where the segmentation's loop lies
    from skeletor_core.geometry.surface import depth

    sk, junctions, mesh = _star_rig()
    jpos = sk.positions[junctions[0]]
    r = float(depth(mesh, jpos))
    roots = [j for j in range(sk.n_joints)
             if sk.kinds[j] == "boundary" and _articulation_parent(sk, j) == junctions[0]
             and np.linalg.norm(sk.positions[j] - jpos) < 2 * r]
    assert len(roots) == 2
    assert all(np.linalg.norm(sk.positions[j] - jpos) < 0.25 * r for j in roots)
    # the loop's plane puts them farther along
    sk, junctions, _ = _star_rig(meeting_limb_root_radii=100.0)
    jpos = sk.positions[junctions[0]]
    roots = [j for j in range(sk.n_joints)
             if sk.kinds[j] == "boundary" and _articulation_parent(sk, j) == junctions[0]
             and np.linalg.norm(sk.positions[j] - jpos) < 2 * r]
    assert len(roots) == 2
    assert all(np.linalg.norm(sk.positions[j] - jpos) > 0.25 * r for j in roots)


def _articulation_parent(sk, j: int) -> int:
    """The nearest ancestor of joint ``j`` that is not a bone node (-1 at the root)."""
    p = sk.parents[j]
    while p >= 0 and sk.kinds[p] == "node":
        p = sk.parents[p]
    return int(p)


def test_both_parts_of_a_stroke_meeting_are_chained(monkeypatch):
    # without a ratio, ends meet when they are within the deeper end's reach: here a
    # thin end A (depth 0.05) and a thick one C (0.5) 0.45 apart, while a third end B
    # lies nearer A (0.3) but out of either's reach; both A's and C's parts are chained
    import skeletor_core.skeleton.splitting as splitting

    class _Bone:
        def __init__(self, points, stroke):
            self.points, self.strokes = np.array(points, dtype=np.float64), (stroke,)

    bones = [_Bone([[5, 5, 5], [0, 0, 0]], 0), _Bone([[0.3, 0, 0], [5, -5, 5]], 1),
             _Bone([[0, 0.45, 0], [-5, 5, -5]], 2)]
    monkeypatch.setattr(splitting, "depth",
                        lambda mesh, points: np.array([0.05, 0.05, 0.1, 0.1, 0.5, 0.5]))
    assert splitting.chained_parts(None, bones, 1.0) == {0, 2}


def _hand_rig(flat_palm: bool, params=None, hole: float = 0.0):
    """A forearm (r 0.1, y -1.2 to -0.4), a palm (y -0.4 to 0: a flat slab 0.5 wide and
    0.14 thick, or a round capsule of radius 0.14) and one straight finger (r 0.05, y 0
    to 0.8, 16 radii long), the hand stroked in one go from the wrist to the fingertip;
    its inner joints (kind ``joint``, on the hand's part) by height.  ``hole``: the
    radius of a hole in the back of the palm, by the knuckle (faces that near removed)."""
    if flat_palm:
        palm = [((x, -0.35, 0), (x, -0.05, 0), 0.07) for x in np.linspace(-0.18, 0.18, 7)]
    else:
        palm = [((0, -0.35, 0), (0, -0.05, 0), 0.14)]
    caps = [((0, -1.2, 0), (0, -0.4, 0), 0.1), ((0, -0.4, 0), (0, 0.8, 0), 0.05)] + palm
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.02),
                                   [[-0.4, -1.4, -0.3], [0.4, 1.0, 0.3]], 0.02)
    if hole > 0:
        back = np.array([0.0, -0.05, mesh.vertices[:, 2].max()])
        mesh = Mesh(mesh.vertices,
                    mesh.faces[np.linalg.norm(mesh.face_centroids - back, axis=1) > hole])
    lines = [[[0, -1.3, 0], [0, -0.42, 0]], [[0, -0.38, 0], [0, 0.84, 0]]]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines), params)
    inner = [j for j in range(sk.n_joints) if sk.kinds[j] == "joint" and sk.parts[j] == 1]
    return sk, sorted(inner, key=lambda j: sk.positions[j, 1])


def test_a_finger_stroked_in_one_go_past_a_flat_palm_gets_its_two_knuckles():
    # the hand's fingers: a long thin digit leaving a flat palm, no waist at its knuckles;
    # the step where the palm ends is a joint, and the rest gets two more, at
    # inner_digit_near (0.4) and inner_digit_far (0.75) of it from the step
    from skeletor_core.params import Params, with_value

    sk, inner = _hand_rig(flat_palm=True)
    assert len(inner) == 3
    step, near, far = sk.positions[inner, 1]
    assert -0.1 < step < 0.15
    tip = max(sk.positions[j, 1] for j in range(sk.n_joints) if sk.kinds[j] == "end")
    for y, f in ((near, 0.4), (far, 0.75)):
        assert abs(y - (step + f * (tip - step))) < 0.05
    assert np.abs(sk.positions[inner, 0]).max() < 0.1 * 0.05
    off = with_value(Params(), "skeleton", "inner_digit_min_radii", 0.0)
    assert len(_hand_rig(flat_palm=True, params=off)[1]) == 1


def test_a_finger_past_a_palm_with_a_hole_by_its_knuckle_still_gets_its_knuckles():
    """A hole in the back of the palm (0.08 across, where the palm's section is read:
    a scan's gap, a game asset's open seam) lets a few of the section's 48 rays out.
    The palm is read from the rays that hit (flatness_min_hits); with every ray
    required, its flatness was NaN, "not flat", and the finger got no knuckles."""
    sk, inner = _hand_rig(flat_palm=True, hole=0.04)
    assert len(inner) == 3
    # where the whole palm puts them, to a tenth of the finger's radius
    whole, joints = _hand_rig(flat_palm=True)
    assert np.abs(sk.positions[inner] - whole.positions[joints]).max() < 0.1 * 0.05
    off = with_value(Params(), "skeleton", "flatness_min_hits", 1.0)
    assert len(_hand_rig(flat_palm=True, params=off, hole=0.04)[1]) == 1


def test_a_thin_limb_past_a_round_thick_part_gets_no_knuckles():
    # a shin below a round thigh: the step is its knee, and nothing says more joints
    _, inner = _hand_rig(flat_palm=False)
    assert len(inner) == 1


def test_a_limb_stroked_past_its_tip_ends_inside_the_tip_not_on_its_skin():
    # a quick stroke runs off both ends of a tube (r 0.2, its round caps reaching
    # y = +-1.2): the end joints sit half a section radius inside the tips
    # (end_cap_radii), not by the skin where the stroke left the mesh
    from skeletor_core.params import Params, with_value

    cam = shapes.camera_looking_at([0, 0, 0])
    stroke = shapes.stroke_along(cam, [[0, -1.3, 0], [0, 1.3, 0]], n=60, jitter=0.3, seed=4)
    session = SketchSession((stroke,))

    def ends(params=None):
        sk = rig(shapes.cylinder(2.0, 0.2), session, params, until="skeleton").skeleton
        return sorted(abs(sk.positions[j, 1]) for j in range(sk.n_joints)
                      if sk.kinds[j] == "end")

    for y in ends():
        assert abs(y - (1.2 - 0.5 * 0.2)) < 0.1 * 0.2
    off = with_value(Params(), "skeleton", "end_cap_radii", 0.0)
    assert min(ends(off)) > 1.2 - 0.25 * 0.2


def test_a_tapering_limb_stroked_past_its_ends_ends_half_its_tips_radius_inside():
    # a cone-like tube, radius 0.3 at y = -1 down to 0.04 at y = +1, round caps, stroked
    # past both ends: the thick end sits half the thick tip's section radius inside its
    # cap (end_cap_radii), not half the bone's median section (0.17), which is the
    # tip's only on a limb of one thickness
    cam = shapes.camera_looking_at([0, 0, 0])
    stroke = shapes.stroke_along(cam, [[0, -1.4, 0], [0, 1.2, 0]], n=60, jitter=0.3, seed=4)
    mesh = shapes.tube([[0, -1, 0], [0, 1, 0]], lambda s: 0.3 - 0.13 * np.asarray(s))
    sk = rig(mesh, SketchSession((stroke,)), until="skeleton").skeleton
    ends = sorted(sk.positions[j, 1] for j in range(sk.n_joints) if sk.kinds[j] == "end")
    assert len(ends) == 2
    # the thick cap reaches y = -1.3; half a radius in, where the radius is about 0.29
    assert abs(ends[0] - (-1.3 + 0.5 * 0.29)) < 0.1 * 0.3
    # the thin end lies inside its tip (y = 1.04), at most two tip radii from it
    assert 1.04 - 2 * 0.04 < ends[1] < 1.04


class _DrawnBone:
    """The two things :func:`chained_parts` reads of a reference bone."""

    def __init__(self, points, stroke):
        self.points, self.strokes = np.array(points, dtype=np.float64), (stroke,)


def test_a_limb_drawn_twice_back_the_other_way_is_never_chained():
    # one tube stroked twice, the second stroke back from where the first ended: the
    # two meet end to start 0.02 apart and their far ends lie 0.04 apart; whatever the
    # third-end ratio, that is one limb drawn twice, not a knee
    from skeletor_core.params import SkeletonParams
    from skeletor_core.skeleton import splitting

    sp = SkeletonParams()
    mesh = shapes.cylinder(length=2.0, radius=0.2, axis=(1.0, 0.0, 0.0))
    bones = [_DrawnBone([[-0.8, 0, 0], [0.8, 0, 0]], 0),
             _DrawnBone([[0.82, 0, 0], [-0.76, 0, 0]], 1)]
    for ratio in (0.5, 1.0, 3.0, 100.0):
        assert splitting.chained_parts(mesh, bones, 2.5, ratio, sp.junction_twice_ratio,
                                       sp.junction_meet_floor_radii) == set(), ratio
    # a knee: the far ends apart by the two bones' lengths
    bones[1] = _DrawnBone([[0.82, 0, 0], [0.82, 0.9, 0]], 1)
    for ratio in (0.5, 1.0, 3.0):
        assert splitting.chained_parts(mesh, bones, 2.5, ratio, sp.junction_twice_ratio,
                                       sp.junction_meet_floor_radii) == {0, 1}, ratio


def test_a_torso_ending_exactly_at_one_legs_start_beside_the_other_is_a_pelvis():
    # the torso's stroke ends exactly where one leg's starts, the other leg's start
    # 1e-4 away: three ends at one point, not two strokes meeting end to end (the
    # third end's distance against a meeting gap of 0 can never be too near)
    from skeletor_core.params import SkeletonParams
    from skeletor_core.skeleton import splitting

    sp = SkeletonParams()
    mesh = shapes.star(resolution=0.03)
    torso = _DrawnBone([[1.3, 0, 0], [0, 0, 0]], 0)
    legs = [_DrawnBone([[0, 0, 0], [-0.45, 0.7, 0]], 1),
            _DrawnBone([[1e-4, 0, 0], [-0.45, -0.7, 0]], 2)]
    for ratio in (1.0, 3.0):
        assert splitting.chained_parts(mesh, [torso, *legs], 2.5, ratio, sp.junction_twice_ratio,
                                       sp.junction_meet_floor_radii) == set(), ratio
    # the other leg's start 0.5 away (3 radii): the torso and the first leg meet
    legs[1] = _DrawnBone([[0, -0.5, 0], [-0.45, -0.7, 0]], 2)
    assert splitting.chained_parts(mesh, [torso, *legs], 2.5, 3.0, sp.junction_twice_ratio,
                                   sp.junction_meet_floor_radii) == {0, 1}


def test_a_junction_where_strokes_meet_stays_one_when_merged_with_another():
    # two junctions 0.03 apart on a star's hub (radius 0.15): the bone between them is
    # collapsed and one joint is kept; if the dropped one was where the strokes meet,
    # the kept one is now, so its limbs still start there
    from skeletor_core.skeleton.splitting import collapse_short_bones
    from skeletor_core.skeleton.state import Bone, State

    mesh = shapes.star(resolution=0.03)
    state = State()
    hub = state.add_joint([0.0, 0.0, 0.0], "junction", 0)
    meet = state.add_joint([0.03, 0.0, 0.0], "junction", 0)
    tips = [state.add_joint(t, "end", p) for p, t in
            enumerate([[1.3, 0, 0], [-0.45, 0.7, 0], [-0.45, -0.7, 0]])]
    none = np.zeros((0, 3))
    state.bones = [Bone(0, hub, meet, none), Bone(0, meet, tips[0], none),
                   Bone(1, hub, tips[1], none), Bone(2, meet, tips[2], none)]
    state.meeting_junctions = {meet}
    collapse_short_bones(mesh, state, 0.5)
    used = {j for b in state.bones for j in (b.head, b.tail)}
    assert len(state.bones) == 3 and state.meeting_junctions == {hub} and hub in used


def test_an_arm_stroked_from_just_inside_a_flat_torso_gets_no_knuckles():
    """A flat torso (0.32 x 0.12, 0.72 tall) and an arm of radius 0.045, 19 radii long,
    stroked from just inside the torso's side: the torso's step by the arm's root is
    the body it leaves, not a palm, and the arm gets no digit joints (it got two at 0.4
    and 0.75 of it)."""
    caps = [((x, -0.3, 0), (x, 0.3, 0), 0.06) for x in (-0.1, 0.0, 0.1)]
    caps += [((0.1, 0.2, 0), (0.95, 0.2, 0), 0.045)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.02),
                                   [[-0.4, -0.5, -0.3], [1.1, 0.5, 0.3]], 0.02)
    cam = shapes.camera_looking_at((0.3, 0.0, 0.0), parallel_scale=0.8)
    lines = [[(0, -0.4, 0), (0, 0.4, 0)], [(0.1, 0.2, 0), (0.99, 0.2, 0)]]
    session = SketchSession(tuple(shapes.stroke_along(cam, ln, n=30) for ln in lines))
    sk = rig(mesh, session, until="skeleton").skeleton
    on_arm = [j for j in range(sk.n_joints) if sk.kinds[j] == "joint"
              and abs(sk.positions[j, 1] - 0.2) < 0.05 and sk.positions[j, 0] > 0.25]
    assert on_arm == [], sk.positions[on_arm]


def test_a_head_whose_loops_lie_at_its_neck_has_a_free_top_where_its_joints_are_low():
    """A head stroked from deep in the chest, its neighbours' loops up at its neck.

    Measured from the loops' centres, the top is too near and the chest end too
    shallow a way off for either end to be free: the part was taken for a
    2-end part, its bone ran from one arm's joint to the other's and the head
    had none (8330 careful).  Measured from the boundaries' joints, which sit
    down at the chest where the strokes meet, the top is free.  With a joint at
    each end of the drawn bone there is none.
    """
    from types import SimpleNamespace

    from skeletor_core.skeleton.junctions import free_ends
    from skeletor_core.types import ReferenceBone

    mesh = shapes.implicit_surface(shapes.capsules_sdf(
        [((0.0, 0.0, 0.0), (0.0, 0.5, 0.0), 0.3), ((0.0, 0.5, 0.0), (0.0, 1.1, 0.0), 0.1)],
        blend=0.03), [[-0.45, -0.45, -0.45], [0.45, 1.35, 0.45]], 0.03)
    sp = Params().skeleton
    ref = np.array([(0.0, y, 0.0) for y in np.linspace(0.3, 1.05, 16)])
    rb = ReferenceBone(ref, np.zeros(1, np.int64), strokes=(0,))
    loops = [SimpleNamespace(centre=np.array([x, 0.85, 0.0])) for x in (-0.12, 0.12)]
    assert free_ends(mesh, loops, rb, sp) == []
    low = [(-0.03, 0.32, 0.0), (0.03, 0.32, 0.0)]
    free = free_ends(mesh, loops, rb, sp, low)
    assert len(free) == 1 and np.allclose(free[0], ref[-1])
    assert free_ends(mesh, loops, rb, sp, [(0.0, 0.28, 0.0), (0.0, 1.08, 0.0)]) == []


def test_a_hooked_part_reads_its_joints_along_its_drawn_bone():
    """A hook (an upturned U, 1.0 tall, 0.3 wide) stroked end to end in one go.

    Its neighbours' loops lie down both its legs, so from the loops' centres
    neither end is free; its one boundary joint sits at the top of its first
    leg.  The chord of the drawn bone runs across the hook's opening, and along
    it that joint read as at the very start: the start was never free.  Along
    the drawn bone it lies 1.0 from the start, and both ends are free.
    """
    from types import SimpleNamespace

    from skeletor_core.skeleton.junctions import free_ends
    from skeletor_core.types import ReferenceBone

    up = np.linspace(0.0, 1.0, 21)[:, None] * [0.0, 1.0, 0.0]
    turn = np.linspace(np.pi, 0.0, 24)[1:-1, None]
    over = np.hstack([0.15 + 0.15 * np.cos(turn), 1.0 + 0.15 * np.sin(turn), 0 * turn])
    path = np.vstack([up, over, up[::-1] + [0.3, 0.0, 0.0]])
    mesh = shapes.tube(path, 0.05)
    sp = Params().skeleton
    rb = ReferenceBone(path, np.zeros(1, np.int64), strokes=(0,))
    loops = [SimpleNamespace(centre=np.array(c)) for c in ((0.0, 0.1, 0.0), (0.3, 0.1, 0.0))]
    assert free_ends(mesh, loops, rb, sp) == []
    free = free_ends(mesh, loops, rb, sp, [(0.0, 1.0, 0.0)])
    assert len(free) == 2
    assert {tuple(np.round(f, 6)) for f in free} == {tuple(path[0]), tuple(path[-1])}
