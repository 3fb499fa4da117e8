"""The joint a bend of the user's stroke placed, centred on the limb the user drew."""

from __future__ import annotations

import numpy as np

from tests import shapes
from skeletor_core.geometry.polylines import polyline_distances
from skeletor_core.geometry.surface import points_inside
from skeletor_core.params import Params
from skeletor_core.skeleton.smoothing import joints_at_drawn_bends
from skeletor_core.skeleton.state import Bone, State
from skeletor_core.types import ReferenceBone


def _l_tube_state(joint_at):
    """An L tube (radius 0.15, its axis bending round a 1.5-radius arc), its drawn bone on
    the axis, a one-end part's bone from the foot of one run to the tip of the other,
    split at ``joint_at`` by the bend the stroke drew at the arc's apex."""
    r = 0.15
    tube = shapes.bent_tube(1.0, 1.0, 90.0, radius=r)
    axis = shapes.bent_path(1.0, 1.0, 90.0, 1.5 * r)
    apex = axis[len(axis) // 2]
    s = State()
    head = s.add_joint(axis[0], "boundary", 0)
    mid = s.add_joint(joint_at, "joint", 0)
    tail = s.add_joint(axis[-1], "end", 0)
    s.part_kind[0] = 1
    s.bones = [Bone(0, head, mid, np.zeros((0, 3))), Bone(0, mid, tail, np.zeros((0, 3)))]
    s.drawn_bends[mid] = (0, apex.copy())
    ref = [ReferenceBone(axis, np.zeros(1, np.int64), strokes=(0,))]
    return tube, axis, apex, r, s, mid, ref


def test_a_bend_joint_off_the_limb_moves_to_the_centre_at_the_drawn_bend():
    """The smoothing cut the bend's corner: the joint lies 1.5 radii from the drawn bend,
    on the inside of the corner and out of the tube, where no section of the limb has a
    centre.  The drawn bend lies inside the limb: the joint moves to the centre of the
    tube's section there, on the axis at the apex, inside."""
    sp = Params().skeleton
    centre = np.array([0.225, -0.225, 0.0])  # the bend arc's centre, 1.5 r off the axis
    tube, axis, apex, r, s, j, ref = _l_tube_state(centre)
    assert not points_inside(tube, centre[None])[0]
    assert np.linalg.norm(centre - apex) > 1.4 * r
    joints_at_drawn_bends(tube, s, ref, sp.centre_across_radii, sp.dp_split_angle_deg)
    moved = s.joints[j].position
    assert np.linalg.norm(moved - apex) < 0.1 * r
    assert polyline_distances(axis, moved[None])[0] < 0.1 * r
    assert points_inside(tube, moved[None])[0]


def test_a_bend_joint_beside_the_drawn_bend_is_centred_from_where_it_is():
    """A joint half a radius off the axis at the apex, inside the tube: its own section's
    centre is the limb's, found from the joint as before; with the rule off it stays."""
    sp = Params().skeleton
    tube, axis, apex, r, s, j, ref = _l_tube_state(np.zeros(3))
    off = apex + 0.5 * r * np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    s.joints[j].position = off.copy()
    assert points_inside(tube, off[None])[0]
    joints_at_drawn_bends(tube, s, ref, sp.centre_across_radii, sp.dp_split_angle_deg)
    assert polyline_distances(axis, s.joints[j].position[None])[0] < 0.1 * r
    tube, axis, apex, r, s, j, ref = _l_tube_state(np.array([0.225, -0.225, 0.0]))
    joints_at_drawn_bends(tube, s, ref, 0.0, sp.dp_split_angle_deg)
    assert np.allclose(s.joints[j].position, [0.225, -0.225, 0.0])


def _thick_elbow(turn=None, scale=1.0, params=None):
    """A thick tube (radius 0.3) bent by 90 degrees round a tight arc (0.2 radius), stroked
    once along its axis: the built skeleton's elbow joints and the tube's radius, in the
    tube's own frame."""
    from scipy.spatial.transform import Rotation

    from skeletor_core.skeleton import extract_skeleton
    from skeletor_core.types import Mesh
    from tests.core.skeleton.synthetic import reference_bones_for, segmentation_from_labels

    r = 0.3
    mesh = shapes.bent_tube(1.0, 1.0, 90.0, radius=r, bend_radius=0.2 * r)
    stroke = np.vstack([np.linspace([0, -1.1, 0], [0, 0, 0], 12),
                        np.linspace([0, 0, 0], [1.1, 0, 0], 12)[1:]])
    rot = Rotation.from_rotvec(turn).as_matrix() if turn is not None else np.eye(3)
    mesh = Mesh(scale * mesh.vertices @ rot.T, mesh.faces)
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, [scale * stroke @ rot.T]), params)
    elbows = [sk.positions[j] @ rot / scale for j in range(sk.n_joints)
              if sk.kinds[j] == "joint"]
    return elbows, r


def test_a_thick_limbs_bend_joint_is_where_the_stroke_bends():
    """The level sets of a thick tube cut the inside of its corner, and the section at
    the bend's arc position runs obliquely through both runs: centred across there, the
    elbow lay half a radius inside the corner.  The stroke's bend lies on the axis, deeper in
    the tube than the bone's point: the elbow is there, within a tenth of the radius of the
    corner's axis point (at 0.025 from the corner), turned and scaled too."""
    apex = 0.2 * 0.3 * (np.sqrt(2.0) - 1.0) * np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    for turn, scale in ((None, 1.0), ([0.3, -0.5, 0.2], 3.0)):
        elbows, r = _thick_elbow(turn, scale)
        assert len(elbows) == 1
        assert np.linalg.norm(elbows[0] - apex) < 0.1 * r
    # the rule is what puts it there: off, the elbow is centred across, inside the corner
    from skeletor_core.params import with_value

    elbows, r = _thick_elbow(params=with_value(Params(), "skeleton", "drawn_bend_radii", 0.0))
    assert len(elbows) == 1
    assert np.linalg.norm(elbows[0] - apex) > 0.3 * r


def _leg_through_two_loops(turn=None, scale=1.0):
    """A body (a capsule along x, radius 0.22) with a leg (radius 0.11) hanging from its
    middle, bent at a knee 0.8 below; the leg's part takes the body's middle band too, so
    it meets the body's two halves through two loops, one on each side, and a bone from
    each runs down the leg side by side (:func:`.part_bones.multiple_end_bones`).  The
    leg's stroke bends at the knee.  The skeleton's inner joints within half the leg's
    radius of the knee, in the shape's own frame, and the number of trees."""
    from scipy.spatial.transform import Rotation

    from skeletor_core.skeleton import extract_skeleton
    from skeletor_core.types import Mesh
    from tests.core.skeleton.synthetic import reference_bones_for, segmentation_from_labels

    knee, foot = np.array([0.0, -0.8, 0.0]), np.array([0.45, -1.45, 0.0])
    caps = [((-1.0, 0, 0), (1.0, 0, 0), 0.22), ((0, 0, 0), tuple(knee), 0.11),
            (tuple(knee), tuple(foot), 0.11)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-1.35, -1.7, -0.35], [1.35, 0.35, 0.35]], 0.035)
    c = mesh.face_centroids
    labels = np.where((c[:, 1] < -0.15) | (np.abs(c[:, 0]) < 0.3), 2,
                      np.where(c[:, 0] < 0, 0, 1))
    leg = np.vstack([np.linspace([0, 0, 0], knee, 15), np.linspace(knee, foot, 12)[1:]])
    bones = [np.linspace([-0.3, 0, 0], [-1.15, 0, 0], 10),
             np.linspace([0.3, 0, 0], [1.15, 0, 0], 10), leg]
    rot = Rotation.from_rotvec(turn).as_matrix() if turn is not None else np.eye(3)
    mesh = Mesh(scale * mesh.vertices @ rot.T, mesh.faces)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, [scale * b @ rot.T for b in bones]))
    at_knee = [sk.positions[j] @ rot / scale for j in range(sk.n_joints)
               if sk.kinds[j] == "joint"
               and np.linalg.norm(sk.positions[j] @ rot / scale - knee) < 0.5 * 0.11]
    return at_knee, int(np.sum(sk.parents < 0)), knee


def test_one_drawn_bend_over_two_bones_side_by_side_is_one_joint():
    """The knee the stroke drew lies on both side-by-side bones of the leg, and each was
    cut there: two joints 0.02 apart (a fifth of the leg's radius), two pivots that turn
    the same skin.  One stays, on the leg's axis at the knee; the other is a node of its
    bone again, the tree still whole; turned and scaled alike."""
    for turn, scale in ((None, 1.0), ([0.4, -0.3, 0.7], 2.5)):
        at_knee, trees, knee = _leg_through_two_loops(turn, scale)
        assert len(at_knee) == 1
        assert np.linalg.norm(at_knee[0] - knee) < 0.1 * 0.11
        assert trees == 1
