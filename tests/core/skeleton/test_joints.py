"""Joint placement at segment boundaries (6.2.2): where the two parts' bones meet."""

from __future__ import annotations

import numpy as np

from tests import shapes
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.skeleton.part_types import boundary_centre

from .synthetic import reference_bones_for, segmentation_from_labels


def _split_tube(mesh, y_cut):
    labels = (mesh.face_centroids[:, 1] > y_cut).astype(np.int64)
    return labels, segmentation_from_labels(mesh, labels)


def test_bones_meeting_end_to_end_put_the_joint_between_their_ends(cylinder):
    # the cut lies at y = -0.3, the two strokes meet (each overshooting a little) at 0.1
    labels, seg = _split_tube(cylinder, -0.3)
    bones = [[[0, -1.2, 0], [0, 0.12, 0]], [[0, 0.08, 0], [0, 1.2, 0]]]
    (b,) = [b for b in seg.boundaries if b.kind == "segment"]
    joint = boundary_centre(cylinder, b, bones)
    assert np.allclose(joint, [0, 0.1, 0], atol=1e-9)
    sk = extract_skeleton(cylinder, seg, reference_bones_for(cylinder, labels, bones))
    (j,) = [j for j in range(sk.n_joints) if sk.kinds[j] == "boundary"]
    assert np.allclose(sk.positions[j], [0, 0.1, 0], atol=1e-9)
    # the bones run straight through it: no node doubles back past the joint
    for chain in sk.bones():
        y = sk.positions[chain, 1]
        assert np.all(np.diff(y) > 0) or np.all(np.diff(y) < 0)


def test_bones_far_apart_keep_the_joint_on_the_cut(cylinder):
    # strokes that end far from each other and from the cut (farther than the loop's
    # radius plus the tube's) say nothing about the joint: it is where a bone crosses
    # the cut
    _, seg = _split_tube(cylinder, -0.3)
    bones = [[[0, -1.2, 0], [0, -0.75, 0]], [[0, 0.15, 0], [0, 1.2, 0]]]
    (b,) = [b for b in seg.boundaries if b.kind == "segment"]
    joint = boundary_centre(cylinder, b, bones)
    assert abs(joint[1] + 0.3) < 0.05 and np.linalg.norm(joint[[0, 2]]) < 0.02


def test_a_limb_on_the_side_of_a_body_joins_it_at_the_limb_root(t_shape):
    # the T's right arm stroked from x = 0.12 outward, the stem's stroke running past it:
    # the joint is the arm stroke's root, not the middle of the cut
    c = t_shape.face_centroids
    labels = (c[:, 0] > 0.3).astype(np.int64)
    seg = segmentation_from_labels(t_shape, labels)
    bones = [[[-1.15, 0, 0], [0.2, 0, 0]], [[0.12, 0, 0], [1.15, 0, 0]]]
    segs = [b for b in seg.boundaries if b.kind == "segment"]
    assert len(segs) == 1
    joint = boundary_centre(t_shape, segs[0], bones)
    # the two bones overlap; their nearest ends are 0.08 apart, inside the tube's radius
    assert np.allclose(joint, [0.16, 0, 0], atol=1e-9)


def test_a_limb_stroked_from_the_torso_skin_gets_its_root_joint_inside():
    # a torso (radius 0.3) with two arms (0.1) and a head: the right arm's stroke starts
    # on the chest's front skin (z = 0.26), as a stroke whose first ray grazed the chest
    # does (2982's and the wolf's legs); its root joint is inside the body, in the arm's
    # section there, not on the skin where the stroke started
    from skeletor_core.geometry.surface import depth

    from .synthetic import label_by_nearest_polyline

    caps = [((0, -0.6, 0), (0, 0.6, 0), 0.3), ((0, 0.3, 0), (1.2, 0.3, 0), 0.1),
            ((0, 0.3, 0), (-1.2, 0.3, 0), 0.1), ((0, 0.6, 0), (0, 1.1, 0), 0.12)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-1.4, -1.0, -0.45], [1.4, 1.35, 0.45]], 0.04)
    lines = [np.array(line, dtype=np.float64) for line in (
        [[0, -0.8, 0], [0, 0.7, 0]], [[0.12, 0.3, 0.26], [0.35, 0.3, 0.0], [1.25, 0.3, 0]],
        [[-0.2, 0.3, 0], [-1.25, 0.3, 0]], [[0, 0.75, 0], [0, 1.2, 0]])]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    bnd = [j for j in range(sk.n_joints) if sk.kinds[j] == "boundary"]
    # the right arm's root: the boundary joint nearest where its stroke starts
    root = min(bnd, key=lambda j: np.linalg.norm(sk.positions[j] - lines[1][0]))
    p = sk.positions[root]
    assert depth(mesh, p[None])[0] > 0.1  # the stroke's start lies 0.02 deep
    assert abs(p[0]) < 0.3 and abs(p[1] - 0.3) < 0.1  # still at the arm's root
    # the left arm, stroked from inside, keeps its stroke's root
    left = min(bnd, key=lambda j: np.linalg.norm(sk.positions[j] - lines[2][0]))
    assert np.allclose(sk.positions[left], lines[2][0], atol=1e-9)


def test_a_limb_root_moved_in_from_the_skin_stops_at_the_body_bone():
    # the same torso, its bone drawn in front of the section centres (z = 0.2), the arm
    # stroked from the chest's skin near the middle (x = 0.05): the section across the
    # arm there runs through the whole chest, its centre past the torso's bone, on the
    # other arm's side; the root moves in from the skin no farther than the torso's bone
    from skeletor_core.geometry.polylines import polyline_distances
    from skeletor_core.geometry.surface import depth

    from .synthetic import label_by_nearest_polyline

    caps = [((0, -0.6, 0), (0, 0.6, 0), 0.3), ((0, 0.3, 0), (1.2, 0.3, 0), 0.1),
            ((0, 0.3, 0), (-1.2, 0.3, 0), 0.1), ((0, 0.6, 0), (0, 1.1, 0), 0.12)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-1.4, -1.0, -0.45], [1.4, 1.35, 0.45]], 0.04)
    lines = [np.array(line, dtype=np.float64) for line in (
        [[0, -0.8, 0.2], [0, 0.7, 0.2]], [[0.05, 0.3, 0.28], [0.35, 0.3, 0.0], [1.25, 0.3, 0]],
        [[-0.2, 0.3, 0], [-1.25, 0.3, 0]], [[0, 0.75, 0], [0, 1.2, 0]])]
    labels = label_by_nearest_polyline(mesh, lines)
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, lines))
    bnd = [j for j in range(sk.n_joints) if sk.kinds[j] == "boundary"]
    start = lines[1][0]
    p = sk.positions[min(bnd, key=lambda j: np.linalg.norm(sk.positions[j] - start))]
    assert depth(mesh, p[None])[0] > 2 * depth(mesh, start[None])[0]  # in from the skin
    reach = polyline_distances(lines[0], start[None])[0]  # 0.094
    assert np.linalg.norm(p - start) <= reach + 1e-9  # the section's centre lies 0.137 off



def test_a_stroke_bent_at_an_elbow_gives_a_joint_there():
    # a limb bent by 40 degrees (140 between its halves), stroked once along its axis:
    # too gentle for the 100 degrees of 4.3, but the stroke bends there
    import dataclasses

    from skeletor_core.params import Params

    mesh = shapes.bent_tube(1.0, 1.0, 40.0, radius=0.15)
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    d2 = np.array([np.sin(np.radians(40)), np.cos(np.radians(40)), 0.0])
    stroke = np.vstack([np.linspace([0, -1.1, 0], [0, 0, 0], 12),
                        np.linspace([0, 0, 0], 1.1 * d2, 12)[1:]])
    bones = reference_bones_for(mesh, labels, [stroke])
    seg = segmentation_from_labels(mesh, labels)
    sk = extract_skeleton(mesh, seg, bones)
    inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]
    assert len(inner) == 1
    assert np.linalg.norm(sk.positions[inner[0]]) < 0.15
    assert len(sk.bones()) == 2
    # only the skeleton bone's own bends (the thesis' 100 degrees): no joint
    p = Params()
    p = dataclasses.replace(p, skeleton=dataclasses.replace(p.skeleton, dp_stroke_angle_deg=0.0))
    sk = extract_skeleton(mesh, seg, bones, p)
    assert [sk.kinds[j] for j in range(sk.n_joints) if sk.kinds[j] != "node"] == ["end", "end"]


def test_a_straight_stroke_gives_no_inner_joint(cylinder):
    labels = np.zeros(cylinder.n_faces, dtype=np.int64)
    rng = np.random.default_rng(3)
    # a wobbly but straight stroke along the tube
    y = np.linspace(-1.15, 1.15, 40)
    stroke = np.stack([0.01 * rng.standard_normal(40), y, 0.01 * rng.standard_normal(40)], 1)
    sk = extract_skeleton(cylinder, segmentation_from_labels(cylinder, labels),
                          reference_bones_for(cylinder, labels, [stroke]))
    assert sorted(sk.kinds[j] for j in range(sk.n_joints) if sk.kinds[j] != "node") == [
        "end", "end"]


def test_a_node_beyond_its_joints_is_dropped_and_a_gentle_bend_kept():
    from skeletor_core.skeleton.splitting import drop_folds
    from skeletor_core.skeleton.state import Bone, State

    state = State()
    h = state.add_joint([0.0, 0.0, 0.0], "boundary", 0)
    t = state.add_joint([1.0, 0.0, 0.0], "end", 0)
    # a node past the tail (the bone runs out and back) and a gentle bend of 20 degrees
    folded = np.array([[0.3, 0.0, 0.0], [1.2, 0.05, 0.0]])
    gentle = np.array([[0.5, 0.5 * np.tan(np.radians(10)), 0.0]])
    state.bones = [Bone(0, h, t, folded.copy()), Bone(0, h, t, gentle.copy())]
    drop_folds(state, 100.0)
    assert np.allclose(state.bones[0].nodes, folded[:1])
    assert np.allclose(state.bones[1].nodes, gentle)


def test_a_bone_shorter_than_the_limb_is_thick_is_collapsed(cylinder):
    from skeletor_core.skeleton.splitting import collapse_short_bones
    from skeletor_core.skeleton.state import Bone, State

    def state_with(kind_b):
        state = State()
        lo = state.add_joint([0.0, -1.0, 0.0], "end", 0)
        a = state.add_joint([0.0, 0.0, 0.0], "boundary", 0)
        b = state.add_joint([0.0, 0.05, 0.0], kind_b, 1)
        hi = state.add_joint([0.0, 1.0, 0.0], "end", 1)
        state.bones = [Bone(0, lo, a, np.zeros((0, 3))), Bone(0, a, b, np.zeros((0, 3))),
                       Bone(1, b, hi, np.zeros((0, 3)))]
        return state, (lo, a, b, hi)

    # two boundary joints 0.05 apart in a tube of radius 0.2: one joint halfway
    state, (lo, a, b, hi) = state_with("boundary")
    collapse_short_bones(cylinder, state, 1.0)
    assert len(state.bones) == 2
    joints = {j for bone in state.bones for j in (bone.head, bone.tail)}
    assert joints == {lo, a, hi}
    assert np.allclose(state.joints[a].position, [0, 0.025, 0])
    # a junction there is kept where it is
    state, (lo, a, b, hi) = state_with("junction")
    collapse_short_bones(cylinder, state, 1.0)
    assert {j for bone in state.bones for j in (bone.head, bone.tail)} == {lo, b, hi}
    assert np.allclose(state.joints[b].position, [0, 0.05, 0])
    # an end joint next to a boundary joint stays: the user ended a stroke there
    state, (lo, a, b, hi) = state_with("end")
    state.bones = state.bones[:2]
    collapse_short_bones(cylinder, state, 1.0)
    assert len(state.bones) == 2


def _stroked_once(mesh, path, jitter=0.0, n=60, seed=1, parallel_scale=1.5):
    """One part, one stroke drawn over ``path`` from the front (-z view)."""
    from skeletor_core.types import ReferenceBone

    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    cam = shapes.camera_looking_at([0, 0, 0], direction=(0, 0, -1),
                                   parallel_scale=parallel_scale)
    stroke = shapes.stroke_along(cam, path, n=n, jitter=jitter, seed=seed)
    # the reference bone: the stroke's rays through the tube's axis (z = 0)
    o, d = cam.rays(stroke.points)
    pts = o + ((0.0 - o[:, 2]) / d[:, 2])[:, None] * d
    bone = ReferenceBone(pts, np.arange(mesh.n_faces), (0,), ((0, 0),))
    return segmentation_from_labels(mesh, labels), [bone], [stroke]


def test_the_screen_stroke_bending_at_an_elbow_gives_a_joint_there():
    # a limb bent by 20 degrees: no joint from the skeleton bone (100 degrees of 4.3),
    # one where the stroke drawn over it bends
    mesh = shapes.bent_tube(1.0, 1.0, 20.0, radius=0.15)
    d2 = np.array([np.sin(np.radians(20)), np.cos(np.radians(20)), 0.0])
    path = np.vstack([[0, -1.1, 0], [0, 0, 0], 1.1 * d2])
    seg, bones, strokes = _stroked_once(mesh, path, jitter=0.5)
    sk = extract_skeleton(mesh, seg, bones, strokes=strokes)
    inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]
    assert len(inner) == 1
    assert np.linalg.norm(sk.positions[inner[0]]) < 0.15


def test_a_straight_screen_stroke_gives_no_inner_joint(cylinder):
    seg, bones, strokes = _stroked_once(cylinder, [[0, -1.15, 0], [0, 1.15, 0]], jitter=0.5)
    sk = extract_skeleton(cylinder, seg, bones, strokes=strokes)
    assert sorted(sk.kinds[j] for j in range(sk.n_joints) if sk.kinds[j] != "node") == [
        "end", "end"]


def test_the_wobble_of_a_short_shaky_stroke_gives_no_inner_joint(cylinder):
    """15930's head stroke: 14 points over 50 pixels, zigzagging by 2.

    Douglas-Peucker at 170 degrees found three "bends" in it, each a fraction
    of the stroke's own zigzag off its chord, and one became a joint 4 % off.
    A 20-degree elbow drawn as short but steadier keeps its joint.
    """
    from skeletor_core.params import Params, with_value
    from skeletor_core.skeleton.splitting import bend_offsets, stroke_jitter

    # the zigzag's rule off, and the mesh's (a weak bend over a straight centreline) too
    no_min = with_value(Params(), "skeleton", "stroke_bend_min_jitter", 0.0)
    every = with_value(no_min, "skeleton", "stroke_bend_centre_turn_deg", 0.0)

    def inner(mesh, path, jitter, seed, params=None):
        seg, bones, strokes = _stroked_once(mesh, path, jitter, n=14, seed=seed,
                                            parallel_scale=8.0)
        sk = extract_skeleton(mesh, seg, bones, params, strokes=strokes)
        return [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]

    straight = [[0, -1.15, 0], [0, 1.15, 0]]
    for seed in (2, 5):
        assert len(inner(cylinder, straight, 2.0, seed, every)) >= 2
        assert inner(cylinder, straight, 2.0, seed) == []
        assert inner(cylinder, straight, 2.0, seed, no_min) == []
    mesh = shapes.bent_tube(1.0, 1.0, 20.0, radius=0.15)
    d2 = np.array([np.sin(np.radians(20)), np.cos(np.radians(20)), 0.0])
    for seed in (0, 1, 2):
        assert len(inner(mesh, np.vstack([[0, -1.1, 0], [0, 0, 0], 1.1 * d2]), 0.5, seed)) == 1
    # the measures: a cut's distance from its neighbours' chord, and the zigzag
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0], [4.0, 0.0]])
    assert np.allclose(bend_offsets(line, [1, 2]), [1.0, np.sqrt(0.4)])
    assert np.isclose(stroke_jitter(line), 2.0)
    assert stroke_jitter(np.linspace([0, 0], [5, 5], 9)) < 1e-12
    assert stroke_jitter(line[:2]) == 0.0


def _zigzag_stroked(mesh, path, zigzag, n=31):
    """One part, one stroke over ``path`` from the front (100 pixels a unit), each
    point pushed ``zigzag`` pixels to alternate sides of it: a shaky hand whose
    wobble (:func:`stroke_jitter`) is four times that."""
    from skeletor_core.geometry.polylines import arc_lengths, point_at_arc_length
    from skeletor_core.types import ReferenceBone, Stroke

    cam = shapes.camera_looking_at([0, 0, 0], direction=(0, 0, -1), parallel_scale=3.0)
    path = np.asarray(path, dtype=np.float64)
    pix, _ = cam.project(point_at_arc_length(path, np.linspace(0, arc_lengths(path)[-1], n)))
    t = np.gradient(pix, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    side = np.where(np.arange(n) % 2, 1.0, -1.0)[:, None]
    stroke = Stroke(cam, pix + zigzag * side * np.column_stack([-t[:, 1], t[:, 0]]))
    o, d = cam.rays(stroke.points)
    pts = o + ((0.0 - o[:, 2]) / d[:, 2])[:, None] * d
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    return (segmentation_from_labels(mesh, labels),
            [ReferenceBone(pts, np.arange(mesh.n_faces), (0,), ((0, 0),))], [stroke])


def test_a_weak_stroke_bend_over_a_straight_limb_is_no_joint():
    """A messy hand bows its stroke over a straight limb: a bend of 12-15 degrees,
    only two or three times the stroke's own zigzag off its chord.  Only the
    stroke bends there; the limb's level-set centreline runs straight, and no
    joint comes of it.  A limb bent as much, stroked the same, keeps its joint
    (its centreline turns there, within half a radius of the stroke's bend: read at
    the bend's point alone it is lost), and so does an L.  With the mesh's say off
    (stroke_bend_centre_turn_deg 0) the straight limb gets the wobble's joint.
    """
    from skeletor_core.geometry.polylines import douglas_peucker_split
    from skeletor_core.params import Params, with_value
    from skeletor_core.skeleton.splitting import bend_offsets, stroke_jitter

    r = 0.15
    off = with_value(Params(), "skeleton", "stroke_bend_centre_turn_deg", 0.0)
    at_point = with_value(Params(), "skeleton", "stroke_bend_turn_reach_radii", 0.0)
    sp = Params().skeleton

    def inner(mesh, path, params=None):
        seg, bones, strokes = _zigzag_stroked(mesh, path, 1.25)
        pts = strokes[0].points
        cuts = [a for a, _ in douglas_peucker_split(
            np.column_stack([pts, np.zeros(len(pts))]), sp.dp_stroke_angle_deg,
            Params().topology.min_piece_fraction)[1:]]
        ratio = bend_offsets(pts, cuts) / stroke_jitter(pts, cuts)
        sk = extract_skeleton(mesh, seg, bones, params, strokes=strokes)
        return [sk.positions[j] for j in range(sk.n_joints)
                if sk.kinds[j] not in ("node", "end")], ratio

    for turn in (12.0, 15.0):
        d = 0.55 * np.tan(np.radians(turn / 2))  # a V across the axis, within the limb
        bow = [[d, -1.1, 0], [-d, 0, 0], [d, 1.1, 0]]
        joints, ratio = inner(shapes.cylinder(2.3, r), bow)
        # one weak bend: past stroke_bend_min_jitter, within stroke_bend_strong_jitter
        assert len(ratio) == 1
        assert sp.stroke_bend_min_jitter < ratio[0] <= sp.stroke_bend_strong_jitter
        assert joints == [], turn
        assert len(inner(shapes.cylinder(2.3, r), bow, off)[0]) == 1
        th = np.radians(turn)
        bent = np.vstack([[0, -1.1, 0], [0, 0, 0], 1.1 * np.array([np.sin(th), np.cos(th), 0])])
        joints, ratio = inner(shapes.bent_tube(1.0, 1.0, turn, radius=r), bent)
        assert len(ratio) == 1 and ratio[0] <= sp.stroke_bend_strong_jitter
        assert len(joints) == 1 and np.linalg.norm(joints[0]) < r, turn
        # read at the bend's point alone (stroke_bend_turn_reach_radii 0) the shaky
        # stroke's bend lies off the tube's corner, where its centreline runs straight
        assert inner(shapes.bent_tube(1.0, 1.0, turn, radius=r), bent, at_point)[0] == []
    joints, _ = inner(shapes.bent_tube(1.0, 1.0, 90.0, radius=r),
                      shapes.bent_path(1.1, 1.1, 90.0, 1.5 * r))
    assert len(joints) == 1 and np.linalg.norm(joints[0]) < 1.5 * r


def test_a_sparse_noiseless_stroke_keeps_its_bends():
    """A fast flick records a few points: the wobble leaves out the bends' own turns.

    With the turn counted, a 3-point L's one second difference is twice its
    elbow's offset, and 4-5 point strokes lose bends too.
    """
    from skeletor_core.pipeline import rig
    from skeletor_core.skeleton.splitting import stroke_jitter
    from skeletor_core.types import SketchSession

    mesh = shapes.bent_tube(1.0, 1.0, 20.0, radius=0.15)
    d2 = np.array([np.sin(np.radians(20)), np.cos(np.radians(20)), 0.0])
    seg, bones, strokes = _stroked_once(mesh, np.vstack([[0, -1.1, 0], [0, 0, 0], 1.1 * d2]),
                                        jitter=0.0, n=3)
    sk = extract_skeleton(mesh, seg, bones, strokes=strokes)
    inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]
    assert len(inner) == 1 and np.linalg.norm(sk.positions[inner[0]]) < 0.15
    # a straight tube stroked with a kink: bends at y 0 and y 0.5
    tube = shapes.cylinder(2.0, 0.15)
    cam = shapes.camera_looking_at([0, 0, 0])
    for n in (4, 5):
        st = shapes.stroke_along(cam, [[0, -1.05, 0], [0, 0, 0], [0.2, 0.5, 0], [0, 1.05, 0]],
                                 n=n, seed=5)
        sk = rig(tube, SketchSession((st,)), until="skeleton").skeleton
        inner = [j for j in range(sk.n_joints) if sk.kinds[j] not in ("node", "end")]
        assert len(inner) == 2, n
    # the measure: an L's one turn is its bend, no wobble
    for k in (1, 2, 3):  # an L of two 100-pixel arms, k segments each
        a = np.linspace(0, 100, k + 1)
        ell = np.vstack([np.column_stack([np.zeros(k), a[:-1]]),
                         np.column_stack([a, np.full(k + 1, 100.0)])])
        assert stroke_jitter(ell, [k]) < 1e-9


def test_a_part_grown_beside_its_stroke_gets_the_drawn_bone(cylinder):
    # the upper half of the tube's +x side is a part of its own (a patch, not a tube
    # around its stroke), stroked along the tube's axis: its level sets trace the patch
    import dataclasses

    from skeletor_core.params import Params

    c = cylinder.face_centroids
    labels = ((c[:, 1] > 0) & (c[:, 0] > 0)).astype(np.int64)
    seg = segmentation_from_labels(cylinder, labels)
    bones = reference_bones_for(cylinder, labels, [np.linspace([0, -1.0, 0], [0, 0, 0], 20),
                                                   np.linspace([0, 0, 0], [0, 1.0, 0], 20)])

    def off_axis(params=None):
        sk = extract_skeleton(cylinder, seg, bones, params)
        own = [j for j in range(sk.n_joints) if sk.parts[j] == 1 and sk.kinds[j] == "node"]
        assert own
        return np.linalg.norm(sk.positions[own][:, [0, 2]], axis=1).max()

    assert off_axis() < 0.01
    p = Params()
    p = dataclasses.replace(p, skeleton=dataclasses.replace(p.skeleton, bone_follow_radii=0.0))
    assert off_axis(p) > 0.04


def test_a_junction_bone_straying_from_its_line_becomes_straight(cylinder):
    from skeletor_core.skeleton.smoothing import follow_drawn_bone
    from skeletor_core.skeleton.state import Bone, State

    state = State()
    a = state.add_joint([0.0, -0.8, 0.0], "boundary", 0)
    j = state.add_joint([0.0, 0.0, 0.0], "junction", 0)
    state.part_kind[0] = 3
    stray = np.array([[0.12, -0.6, 0.0], [0.14, -0.4, 0.0], [0.12, -0.2, 0.0]])
    close = np.array([[0.01, -0.6, 0.0], [0.0, -0.4, 0.0], [-0.01, -0.2, 0.0]])
    state.bones = [Bone(0, a, j, stray.copy()), Bone(0, a, j, close.copy())]
    follow_drawn_bone(cylinder, state, [], 1.0)
    assert len(state.bones[0].nodes) == 0
    assert np.allclose(state.bones[1].nodes, close)


def test_a_patch_loop_on_a_side_puts_its_joint_at_the_stroke_end_not_the_surface():
    # a small patch grown on a long tube's side: its loop's centre lies at the surface,
    # no cut across a limb, and the patch's stroke ends far from it: the joint is that
    # stroke's end on the tube's bone
    tube = shapes.cylinder(4.0, 0.2)
    c = tube.face_centroids
    labels = ((c[:, 0] > 0.15) & (np.abs(c[:, 1]) < 0.2)).astype(np.int64)
    seg = segmentation_from_labels(tube, labels)
    (b,) = [b for b in seg.boundaries if b.kind == "segment"]
    assert np.linalg.norm(b.centre[[0, 2]]) > 0.15  # the loop's centre: at the surface
    bones = [[[0, -1.8, 0], [0, 1.8, 0]], [[0, 1.0, 0], [0.12, 1.0, 0]]]
    joint = boundary_centre(tube, b, bones)
    assert np.allclose(joint, [0, 1.0, 0])


def test_a_bone_that_cuts_a_corner_of_the_drawn_bone_runs_along_it():
    """An L tube, its drawn bone on the axis as a smooth arc or with a hand's sharp
    corner: a bone whose nodes cut the bend by more than a radius follows the drawn
    bone, densely sampled segments and all (nodes moved each to its nearest point
    pile up on the two runs and leave one segment across the corner), its joints where
    they were; a bone none of whose joints the drawn bone passes keeps its nodes; so
    does every bone with the rule off."""
    from skeletor_core.geometry.polylines import polyline_distances, resample
    from skeletor_core.params import Params
    from skeletor_core.skeleton.smoothing import nodes_on_drawn_path
    from skeletor_core.skeleton.state import Bone, State
    from skeletor_core.types import ReferenceBone

    r = 0.15
    sp = Params().skeleton
    follow = (sp.path_follow_radii, sp.path_follow_tolerance_radii)
    tube = shapes.bent_tube(1.0, 1.0, 90.0, radius=r)
    arc = shapes.bent_path(1.0, 1.0, 90.0, 1.5 * r)
    corner = np.array([[0, -1.0, 0], [0, -0.5, 0], [0.02, 0.0, 0], [0.5, 0.02, 0], [1.0, 0, 0]])
    # a chord across the bend's inside, between points of the axis on either run
    a, b = np.array([0.0, -0.6, 0.0]), np.array([0.6, 0.0, 0.0])
    cut = a + np.linspace(0, 1, 9)[1:-1, None] * (b - a)

    def state(head, tail):
        s = State()
        h, t = s.add_joint(head, "end", 0), s.add_joint(tail, "end", 0)
        s.part_kind[0] = 0
        s.bones = [Bone(0, h, t, cut.copy())]
        return s

    def bone_off(axis, s):
        bone = np.vstack([s.joints[0].position, s.bones[0].nodes, s.joints[1].position])
        return polyline_distances(axis, resample(bone, 0.01 * r)).max()

    for axis in (arc, corner):
        ref = [ReferenceBone(axis, np.zeros(1, np.int64), strokes=(0,))]
        assert bone_off(axis, state(a, b)) > 1.5 * r
        s = state(a, b)
        nodes_on_drawn_path(tube, s, ref, *follow)
        assert bone_off(axis, s) < 0.15 * r
        assert np.allclose(s.joints[0].position, a) and np.allclose(s.joints[1].position, b)
        # neither joint on the drawn bone: the strokes did not place this bone there
        off = np.array([0.08, 0.0, 0.0])
        s = state(a + off, b + off[[1, 0, 2]])
        nodes_on_drawn_path(tube, s, ref, *follow)
        assert np.array_equal(s.bones[0].nodes, cut)
        s = state(a, b)
        nodes_on_drawn_path(tube, s, ref, 0.0, follow[1])
        assert np.array_equal(s.bones[0].nodes, cut)


def test_an_inner_joint_found_on_a_bone_off_the_limbs_axis_moves_onto_it():
    """A straight tube (r 0.15) whose bone runs 0.4 r beside its axis (a bone that
    followed its stroke): an elbow found on it moves across to the axis, at the same
    height along the limb; a joint that is no inner joint stays, and so does the elbow
    with the rule off."""
    from skeletor_core.params import Params
    from skeletor_core.skeleton.smoothing import inner_joints_centred
    from skeletor_core.skeleton.state import Bone, State

    r = 0.15
    tube = shapes.cylinder(2.0, r)
    side = np.array([0.4 * r, 0.0, 0.0])
    line = np.array([[0.0, -0.9, 0.0], [0.0, 0.9, 0.0]]) + side
    radii, fold = Params().skeleton.centre_across_radii, Params().skeleton.dp_split_angle_deg

    def state():
        s = State()
        a, k, t = (s.add_joint(line[0], "end", 0), s.add_joint(side + [0, 0.3, 0], "joint", 0),
                   s.add_joint(line[1], "end", 0))
        s.part_kind[0] = 1
        s.bones = [Bone(0, a, k, np.zeros((0, 3))), Bone(0, k, t, np.zeros((0, 3)))]
        s.inner = [(k, line)]
        return s

    s = state()
    inner_joints_centred(tube, s, radii, fold)
    elbow = s.joints[1].position
    assert np.linalg.norm(elbow[[0, 2]]) < 0.1 * r
    assert abs(elbow[1] - 0.3) < 0.1 * r
    assert np.allclose(s.joints[0].position, line[0])
    s = state()
    inner_joints_centred(tube, s, 0.0, fold)
    assert np.allclose(s.joints[1].position, side + [0, 0.3, 0])
