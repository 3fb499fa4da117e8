"""Joint edits (sketch-format "Stroke kinds"): taps, moves and removals on the built rig."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skeletor_core.geometry.surface import points_inside
from skeletor_core.io import read_sketch, write_sketch
from skeletor_core.pipeline import rig
from skeletor_core.skeleton import apply_edits
from skeletor_core.types import SketchSession, Stroke
from tests import shapes

RADIUS = 0.2


@pytest.fixture(scope="module")
def tube():
    return shapes.cylinder(2.0, RADIUS)


def front():
    return shapes.camera_looking_at([0, 0, 0])


def pixel(cam, point):
    return cam.project(np.asarray(point, float)[None])[0]


def articulations(sk):
    return [j for j in range(sk.n_joints) if sk.kinds[j] != "node"]


def stroked_once(tube):
    return shapes.stroke_along(front(), [[0, -1.1, 0], [0, 1.1, 0]], n=50)


def test_a_straight_tube_tapped_at_its_middle_has_a_joint_there_and_two_bones(tube):
    cam = front()
    session = SketchSession((stroked_once(tube), Stroke(cam, pixel(cam, [0, 0, 0]), "joint")))
    result = rig(tube, session)
    sk = result.skeleton
    (edit,) = result.edits
    assert edit.applied and edit.stroke == 1 and edit.kind == "joint"
    assert sk.kinds[edit.joint] == "joint"
    assert np.linalg.norm(sk.positions[edit.joint]) < 0.1 * RADIUS
    assert len(sk.bones()) == 2
    # the skin follows the edited skeleton: the joint's two bones carry the two halves
    top = result.weights.joints[np.argmax(tube.vertices[:, 1]), 0]
    bottom = result.weights.joints[np.argmin(tube.vertices[:, 1]), 0]
    assert sk.bone_root(top) != sk.bone_root(bottom)
    # a second tap next to it changes nothing, and says so
    again = rig(tube, SketchSession(session.strokes + (
        Stroke(cam, pixel(cam, [0, 0.05, 0]), "joint"),)))
    assert not again.edits[1].applied and "already there" in again.edits[1].note
    assert again.skeleton.n_joints == sk.n_joints


def test_a_tap_nowhere_near_the_skeleton_is_reported_not_an_error(tube):
    cam = front()
    result = rig(tube, SketchSession((stroked_once(tube),
                                      Stroke(cam, pixel(cam, [0.9, 0, 0]), "joint"))))
    (edit,) = result.edits
    assert not edit.applied and edit.joint is None and "nowhere near" in edit.note
    assert len(result.skeleton.bones()) == 1


def test_a_tap_reaches_a_bone_where_any_stretch_of_it_is_within_reach():
    # a thin neck on a thick body's dome, one bone up both.  The tap, just above the dome
    # beside the neck, misses the mesh: its ray passes nearest the bone beside the neck,
    # 1.7 of the thin neck's radii away, but within reach of it lower down, inside the
    # dome.  Only the bone's nearest segment was asked, so it was "nowhere near"
    from dataclasses import replace

    from skeletor_core.params import Params
    from skeletor_core.types import Skeleton

    caps = [((0, -1, 0), (0, 0, 0), 0.3), ((0, 0, 0), (0, 1, 0), 0.05)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-0.4, -1.4, -0.4], [0.4, 1.15, 0.4]], 0.04)
    ys = np.linspace(-1.0, 0.95, 40)
    pos = np.stack([np.zeros(40), ys, np.zeros(40)], axis=1)
    sk = Skeleton(pos, np.arange(-1, 39), ("end",) + ("node",) * 38 + ("end",), np.zeros(40))
    cam = front()
    tap = [(1, Stroke(cam, pixel(cam, [0.12, 0.3, 0]), "joint"))]
    out_sk, (out,) = apply_edits(mesh, sk, tap)
    assert out.applied, out.note
    joint = out_sk.positions[out.joint]
    assert out_sk.kinds[out.joint] == "joint" and np.allclose(joint[[0, 2]], 0.0)
    assert 0.1 < joint[1] < 0.3
    # the reach still decides: nowhere within one radius of the bone, nothing
    p = Params()
    near = replace(p, skeleton=replace(p.skeleton, edit_reach_radii=1.0))
    _, (out,) = apply_edits(mesh, sk, tap, near)
    assert not out.applied and "nowhere near" in out.note


def test_a_move_puts_the_joint_on_the_target_ray_inside_the_mesh(tube):
    cam = front()
    built = rig(tube, SketchSession((stroked_once(tube),
                                     Stroke(cam, pixel(cam, [0, 0, 0]), "joint"))),
                until="skeleton")
    j = built.edits[0].joint
    old = built.skeleton.positions.copy()
    # seen from above and in front: the release's ray, at the joint's depth, lies outside
    # the tube; the joint goes to the ray's stretch inside it
    view = shapes.camera_looking_at([0, 0, 0], direction=(0, -1, -1))
    target = np.array([0.0, 0.3, -0.3])
    assert not points_inside(tube, target[None])[0]
    move = Stroke(view, np.vstack([pixel(view, [0, 0, 0]), pixel(view, target)]), "move")
    sk, (out,) = apply_edits(tube, built.skeleton, [(2, move)])
    assert out.applied and out.joint == j and out.note == ""
    p = sk.positions[j]
    o, d = view.rays(move.points[1:])
    assert np.linalg.norm(np.cross(p - o[0], d[0])) < 1e-9
    assert points_inside(tube, p[None])[0]
    assert p[1] > 0.4
    # the nodes of its bones follow, less toward their far ends
    parent, child = sk.parents[j], sk.children[j][0]
    assert sk.positions[parent][1] > old[parent][1] and sk.positions[child][1] > old[child][1]
    ends = [k for k in articulations(sk) if sk.kinds[k] == "end"]
    assert np.allclose(sk.positions[ends], old[ends])
    # a release off the mesh: the joint stops inside, and the report says why
    miss = Stroke(cam, np.vstack([pixel(cam, [0, 0, 0]), pixel(cam, [0.6, 0, 0])]), "move")
    sk, (out,) = apply_edits(tube, built.skeleton, [(2, miss)])
    assert out.applied and "misses" in out.note
    assert points_inside(tube, sk.positions[j][None])[0]


def test_removing_a_joint_merges_its_bones_and_a_junction_is_refused(t_case):
    from skeletor_core.skeleton import extract_skeleton

    from skeletor_core.params import Params, with_value

    t, seg, bones = t_case
    # the T's arms are as long as an arm (5.7 radii): without the elbows their proportions
    # give them (inner_limb_max_radii), so that the tap below makes a joint
    sk = extract_skeleton(t, seg, bones, with_value(Params(), "skeleton",
                                                    "inner_limb_max_radii", 0.0))
    cam = shapes.camera_looking_at([0, -0.3, 0], parallel_scale=1.2)
    junctions = [j for j in articulations(sk) if sk.kinds[j] == "junction"]
    assert len(junctions) == 1
    # the junction cannot go: the report says why
    remove = Stroke(cam, pixel(cam, sk.positions[junctions[0]]), "remove")
    same, (out,) = apply_edits(t, sk, [(3, remove)])
    assert not out.applied and out.joint is None and "junction" in out.note
    assert same.kinds == sk.kinds
    # a tapped joint on an arm goes, and its two bones are one again
    tap = Stroke(cam, pixel(cam, [0.6, 0, 0]), "joint")
    tapped, (made,) = apply_edits(t, sk, [(3, tap)])
    assert made.applied and len(tapped.bones()) == len(sk.bones()) + 1
    remove = Stroke(cam, pixel(cam, tapped.positions[made.joint]), "remove")
    merged, (gone,) = apply_edits(t, tapped, [(4, remove)])
    assert gone.applied and gone.joint == made.joint and merged.kinds[gone.joint] == "node"
    assert len(merged.bones()) == len(sk.bones())
    # nor can a free end
    end = next(j for j in articulations(sk) if sk.kinds[j] == "end")
    _, (out,) = apply_edits(t, sk, [(3, Stroke(cam, pixel(cam, sk.positions[end]), "remove"))])
    assert not out.applied and "free end" in out.note


def test_edits_are_saved_and_replayed_by_the_rigger(tube, tmp_path):
    from skeletor_core.cli import main

    cam = front()
    strokes = (stroked_once(tube), Stroke(cam, pixel(cam, [0, -0.4, 0]), "joint"),
               Stroke(cam, pixel(cam, [0, 0.4, 0]), "joint"),
               Stroke(cam, np.vstack([pixel(cam, [0, 0.4, 0]), pixel(cam, [0.1, 0.5, 0])]),
                      "move"),
               Stroke(cam, pixel(cam, [0, -0.4, 0]), "remove"))
    path = tmp_path / "edits.sketch.json"
    write_sketch(path, SketchSession(strokes))
    data = json.loads(path.read_text())
    assert [s.get("kind") for s in data["strokes"]] == [None, "joint", "joint", "move", "remove"]
    session = read_sketch(path)
    assert [s.kind for s in session.strokes] == ["bone", "joint", "joint", "move", "remove"]
    expected = rig(tube, session)
    mesh_path = tmp_path / "tube.obj"
    tube.trimesh().export(mesh_path)
    report = tmp_path / "r.json"
    assert main([str(mesh_path), "--sketch", str(path), "--report", str(report)]) == 0
    r = json.loads(report.read_text())
    assert [e["kind"] for e in r["edits"]] == ["joint", "joint", "move", "remove"]
    assert [e["stroke"] for e in r["edits"]] == [1, 2, 3, 4]
    assert all(e["applied"] for e in r["edits"])
    assert np.allclose([j["position"] for j in r["joints"]], expected.skeleton.positions,
                       atol=1e-5)
    assert [j["kind"] for j in r["joints"]] == list(expected.skeleton.kinds)
    assert [e["joint"] for e in r["edits"]] == [e.joint for e in expected.edits]


def test_edit_strokes_make_no_bone_and_keep_their_point_count():
    cam = front()
    with pytest.raises(ValueError, match="exactly 1 point"):
        Stroke(cam, [[1.0, 2.0], [3.0, 4.0]], "joint")
    with pytest.raises(ValueError, match="exactly 2 points"):
        Stroke(cam, [[1.0, 2.0]], "move")
    with pytest.raises(ValueError, match="kind"):
        Stroke(cam, [[1.0, 2.0]], "tap")
    from skeletor_core.sketch import project_stroke

    tube = shapes.cylinder(2.0, RADIUS)
    move = Stroke(cam, np.vstack([pixel(cam, [0, -0.5, 0]), pixel(cam, [0, 0.5, 0])]), "move")
    assert project_stroke(tube, move) == []


def test_the_reader_checks_kinds_and_point_counts(tmp_path):
    from skeletor_core.errors import SketchFormatError

    cam = front().to_dict()
    for stroke, message in (({"kind": "tap", "points": [[1, 2]]}, "field 'kind'"),
                            ({"kind": "move", "points": [[1, 2]]}, "exactly 2 points"),
                            ({"kind": "joint", "points": [[1, 2], [3, 4]]}, "exactly 1 point")):
        path = tmp_path / "bad.sketch.json"
        path.write_text(json.dumps({"format": "skeletor-sketch/1",
                                    "strokes": [dict(stroke, camera=cam)]}))
        with pytest.raises(SketchFormatError, match=message):
            read_sketch(path)


def test_removing_a_root_between_two_bones_rehangs_the_tree(tube):
    from skeletor_core.types import Skeleton

    cam = front()
    pos = np.array([[0, 0, 0], [0, 0.4, 0], [0, 0.9, 0], [0, -0.4, 0], [0, -0.9, 0]], float)
    sk = Skeleton(pos, [-1, 0, 1, 0, 3], ("boundary", "node", "end", "node", "end"),
                  [0, 0, 0, 1, 1])
    out_sk, (out,) = apply_edits(tube, sk, [(1, Stroke(cam, pixel(cam, [0, 0, 0]), "remove"))])
    assert out.applied and np.allclose(out_sk.positions[out.joint], [0, 0, 0])
    assert out_sk.kinds[out.joint] == "node" and len(out_sk.bones()) == 1
    assert np.all(out_sk.parents < np.arange(out_sk.n_joints))
    assert out_sk.kinds[int(out_sk.roots[0])] == "end"


def test_a_tap_means_the_limb_its_ray_enters_not_one_it_passes_in_front():
    # an arm held forward and down in front of a thick body: the tap's ray passes just
    # beside the arm (within reach of its bone, nearer the eye) and enters the body
    torso, arm = 0.25, 0.08
    caps = [((0, -1, 0), (0, 1, 0), torso), ((0.3, 0.5, 0), (0.3, 0.0, 0.9), arm)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.03),
                                   [[-0.5, -1.4, -0.4], [0.6, 1.4, 1.1]], 0.03)
    cam = front()
    side = shapes.camera_looking_at([0.3, 0.25, 0.45], direction=(-1, 0, 0))
    strokes = (shapes.stroke_along(cam, [[0, -1.1, 0], [0, 1.1, 0]], n=50),
               shapes.stroke_along(side, [[0.3, 0.5, 0.0], [0.3, 0.0, 0.95]], n=30))
    tap = Stroke(cam, pixel(cam, [0.2, 0.1, 0.3]), "joint")
    result = rig(mesh, SketchSession(strokes + (tap,)), until="skeleton")
    (edit,) = result.edits
    assert edit.applied
    joint = result.skeleton.positions[edit.joint]
    assert np.linalg.norm(joint[[0, 2]]) < 0.5 * torso and abs(joint[1] - 0.1) < 0.5 * torso


def test_a_tap_on_a_limb_replaces_the_joints_its_proportions_gave_it(t_case):
    from skeletor_core.skeleton import extract_skeleton

    # the T's arms are as long as an arm: the mesh alone puts an elbow halfway along each
    # (inner_limb_max_radii).  A tap on the +x arm says where its joint is instead, in
    # the app (the tap after the build) as in a replay (the tap in the session)
    t, seg, bones = t_case
    sk = extract_skeleton(t, seg, bones)
    elbows = [j for j in articulations(sk) if sk.kinds[j] == "joint"
              and sk.positions[j][0] > 0.3]
    assert len(elbows) == 1 and abs(sk.positions[elbows[0]][0] - 0.69) < 0.05
    cam = shapes.camera_looking_at([0, -0.3, 0], parallel_scale=1.2)
    tap = Stroke(cam, pixel(cam, [0.45, 0, 0]), "joint")
    tapped, (made,) = apply_edits(t, sk, [(4, tap)])
    assert made.applied
    on_arm = [j for j in articulations(tapped) if tapped.kinds[j] == "joint"
              and tapped.positions[j][0] > 0.3]
    assert on_arm == [made.joint]
    assert np.linalg.norm(tapped.positions[made.joint] - [0.45, 0, 0]) < 0.1 * 0.15
    # the other arms keep theirs, and the removed elbow is a node of the arm's bone
    assert sum(tapped.kinds[j] == "joint" for j in articulations(tapped)) == \
        sum(sk.kinds[j] == "joint" for j in articulations(sk))
    gone = np.flatnonzero(np.linalg.norm(tapped.positions - sk.positions[elbows[0]], axis=1)
                          < 1e-9)
    assert len(gone) == 1 and tapped.kinds[gone[0]] == "node"


def _bent_arm(forearm: float = 1.0):
    """A limb bent by 40 degrees and stroked once: (mesh, skeleton, its elbow from the
    stroke's bend, the forearm's direction, the tube's radius)."""
    from skeletor_core.skeleton import extract_skeleton
    from tests.core.skeleton.synthetic import reference_bones_for, segmentation_from_labels

    radius = 0.15
    mesh = shapes.bent_tube(1.0, forearm, 40.0, radius=radius)
    labels = np.zeros(mesh.n_faces, dtype=np.int64)
    d2 = np.array([np.sin(np.radians(40)), np.cos(np.radians(40)), 0.0])
    stroke = np.vstack([np.linspace([0, -1.1, 0], [0, 0, 0], 12),
                        np.linspace([0, 0, 0], (forearm + 0.1) * d2, 12)[1:]])
    sk = extract_skeleton(mesh, segmentation_from_labels(mesh, labels),
                          reference_bones_for(mesh, labels, [stroke]))
    (elbow,) = [j for j in articulations(sk) if sk.kinds[j] == "joint"]
    return mesh, sk, elbow, d2, radius


def test_a_tap_beside_a_bends_joint_replaces_it():
    # a limb bent by 40 degrees and stroked once gets its elbow from the stroke's bend; a
    # tap 1.5 radii up the arm from it marks the same elbow: one joint, the tap's
    from skeletor_core.params import Params, with_value

    mesh, sk, elbow, _, radius = _bent_arm()
    assert np.linalg.norm(sk.positions[elbow]) < radius
    cam = front()
    tap = Stroke(cam, pixel(cam, [0, -1.5 * radius, 0]), "joint")
    edited, (made,) = apply_edits(mesh, sk, [(1, tap)])
    assert made.applied
    assert [j for j in articulations(edited) if edited.kinds[j] == "joint"] == [made.joint]
    assert np.linalg.norm(edited.positions[made.joint] - [0, -1.5 * radius, 0]) < 0.1 * radius
    assert len(edited.bones()) == 2
    # with the replacement off, the bend's joint stays beside the tap's
    kept, _ = apply_edits(mesh, sk, [(1, tap)], with_value(Params(), "skeleton",
                                                          "tap_bend_radii", 0.0))
    assert sum(kept.kinds[j] == "joint" for j in articulations(kept)) == 2


def _arm_joints(sk):
    """The +x arm's articulation joints of the T, by x."""
    return sorted(round(float(sk.positions[j, 0]), 2) for j in articulations(sk)
                  if sk.positions[j, 0] > 0.25 and abs(sk.positions[j, 1]) < 0.2)


@pytest.mark.parametrize("first", ["move", "remove"])
def test_a_later_tap_keeps_a_guessed_joint_the_user_moved_or_removed(t_case, first):
    from skeletor_core.skeleton import extract_skeleton

    # the +x arm's elbow at 0.69 is the mesh's guess; once the user moved (or removed) it,
    # it is theirs: a tap on the same arm afterwards adds a joint and undoes nothing
    t, seg, bones = t_case
    sk = extract_skeleton(t, seg, bones)
    assert _arm_joints(sk) == [0.26, 0.69, 1.13]
    cam = shapes.camera_looking_at([0, -0.3, 0], parallel_scale=1.2)
    edit = (Stroke(cam, np.vstack([pixel(cam, [0.69, 0, 0]), pixel(cam, [0.85, 0, 0])]), "move")
            if first == "move" else Stroke(cam, pixel(cam, [0.69, 0, 0]), "remove"))
    tap = Stroke(cam, pixel(cam, [0.45, 0, 0]), "joint")
    edited, outcomes = apply_edits(t, sk, [(4, edit), (5, tap)])
    assert [o.applied for o in outcomes] == [True, True]
    assert _arm_joints(edited) == ([0.26, 0.45, 0.85, 1.13] if first == "move"
                                   else [0.26, 0.45, 1.13])
    # one edit at a time (as mirror mode applies them) gives the same rig
    once, _ = apply_edits(t, sk, [(4, edit)])
    twice, _ = apply_edits(t, once, [(5, tap)])
    assert np.allclose(twice.positions, edited.positions) and twice.kinds == edited.kinds


def test_a_tap_leaves_a_bends_joint_the_user_moved():
    # the 40-degree tube's elbow comes from the stroke's bend; dragged half a radius up the
    # forearm it is the user's: a tap on the upper arm 1.3 radii away adds a joint beside it
    mesh, sk, elbow, d2, radius = _bent_arm()
    e = sk.positions[elbow]
    cam = front()
    move = Stroke(cam, np.vstack([pixel(cam, e), pixel(cam, e + 0.5 * radius * d2)]), "move")
    tap = Stroke(cam, pixel(cam, [0, -0.9 * radius, 0]), "joint")
    moved, _ = apply_edits(mesh, sk, [(1, move)])
    edited, outcomes = apply_edits(mesh, sk, [(1, move), (2, tap)])
    assert [o.applied for o in outcomes] == [True, True]
    joints = [j for j in articulations(edited) if edited.kinds[j] == "joint"]
    assert len(joints) == 2
    (kept,) = [j for j in articulations(moved) if moved.kinds[j] == "joint"]
    assert np.min(np.linalg.norm(edited.positions[joints] - moved.positions[kept], axis=1)) < 1e-9


def test_a_tap_within_a_radius_of_a_bends_joint_puts_the_elbow_where_tapped():
    # the 40-degree tube's elbow comes from the stroke's bend, a guess of the method; a
    # tap 0.6 radii up the arm from it says where the elbow is.  It was refused as "already
    # there" and the guess stayed: the user's tap was lost.  The elbow is the tap's now
    mesh, sk, elbow, _, radius = _bent_arm()
    e = sk.positions[elbow]
    cam = front()
    at = np.array([0.0, -0.6 * radius, 0.0])
    assert 0.4 * radius < np.linalg.norm(at - e) < 0.8 * radius
    edited, (made,) = apply_edits(mesh, sk, [(1, Stroke(cam, pixel(cam, at), "joint"))])
    assert made.applied and made.note == ""
    assert [j for j in articulations(edited) if edited.kinds[j] == "joint"] == [made.joint]
    assert np.linalg.norm(edited.positions[made.joint] - at) < 0.1 * radius
    assert len(edited.bones()) == 2


def test_a_tap_on_a_bends_joint_makes_it_the_users():
    # the 40-degree tube's elbow comes from the stroke's bend; a tap on it places the
    # elbow there, the user's: a second tap 1.5 radii up the arm adds a joint beside it
    # and does not take the elbow away
    mesh, sk, elbow, _, radius = _bent_arm()
    e = sk.positions[elbow]
    cam = front()
    on_it = Stroke(cam, pixel(cam, e), "joint")
    beside = Stroke(cam, pixel(cam, [0, -1.5 * radius, 0]), "joint")
    edited, outcomes = apply_edits(mesh, sk, [(1, on_it), (2, beside)])
    assert [o.applied for o in outcomes] == [True, True]
    joints = [j for j in articulations(edited) if edited.kinds[j] == "joint"]
    assert len(joints) == 2
    assert np.min(np.linalg.norm(edited.positions[joints] - e, axis=1)) < 0.1 * radius
    # a tap on a joint the user already has (the first tap's own) only says it is there
    _, (_, _, third) = apply_edits(mesh, sk, [(1, on_it), (2, beside), (3, beside)])
    assert not third.applied and "already there" in third.note
    assert "kept" not in third.note
    assert len(edited.bones()) == 3
    # one edit at a time (as mirror mode applies them) gives the same rig
    once, _ = apply_edits(mesh, sk, [(1, on_it)])
    twice, _ = apply_edits(mesh, once, [(2, beside)])
    assert np.allclose(twice.positions, edited.positions) and twice.kinds == edited.kinds


def _two_legs():
    """Two upright legs joined at the top, the right one half a unit nearer a front view
    and 0.35 to the side, and a skeleton down both (one bone each, the bar between)."""
    from skeletor_core.types import Skeleton

    r = 0.15
    a_top, b_top = np.array([0.0, 0.5, 0.0]), np.array([0.35, 0.5, 0.5])
    caps = [((0, -1, 0), a_top, r), ((0.35, -1, 0.5), b_top, r), (a_top, b_top, r)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.0),
                                   [[-0.3, -1.3, -0.3], [0.65, 0.8, 0.8]], 0.03)
    path = np.vstack([np.linspace([0, -1, 0], a_top, 16), np.linspace(a_top, b_top, 6)[1:],
                      np.linspace(b_top, [0.35, -1, 0.5], 16)[1:]])
    kinds = ["node"] * len(path)
    kinds[0] = kinds[-1] = "end"
    kinds[15] = kinds[20] = "boundary"
    sk = Skeleton(path, np.arange(-1, len(path) - 1), tuple(kinds), np.zeros(len(path)))
    return mesh, sk, r


def test_a_tap_a_pixel_off_a_limbs_silhouette_means_that_limb():
    # seen from the front, the tap is a pixel or two right of the back leg's flank and
    # misses the mesh; the front leg, 8 pixels farther right, is within reach of its ray
    # too.  A miss meant "the bone nearest the eye", the front leg: the joint went there.
    # The nearest ray that hits shows the back leg: the user meant it
    from skeletor_core.geometry.surface import surface_hits

    mesh, sk, r = _two_legs()
    cam = front()
    y = -0.4
    xs = np.arange(0.1, 0.2, 0.001)
    o, d = cam.rays(cam.project(np.stack([xs, np.full_like(xs, y), np.zeros_like(xs)], 1))[0])
    hit = np.zeros(len(xs), bool)
    hit[np.unique(surface_hits(mesh, o, d)[0])] = True
    edge = xs[np.argmin(hit)]  # the back leg's silhouette
    px = pixel(cam, [edge, y, 0.0]) + [1.5, 0.0]
    tap = Stroke(cam, px, "joint")
    assert len(surface_hits(mesh, *cam.rays(tap.points))[0]) == 0
    edited, (made,) = apply_edits(mesh, sk, [(1, tap)])
    assert made.applied, made.note
    p = edited.positions[made.joint]
    assert np.linalg.norm(p[[0, 2]]) < 1e-6 and abs(p[1] - y) < 0.2 * r  # on the back leg
    # with no pixel of tolerance, the miss means the bone nearest the eye: the front leg
    from skeletor_core.params import Params, with_value

    off, (made,) = apply_edits(mesh, sk, [(1, tap)],
                               with_value(Params(), "skeleton", "tap_miss_pixels", 0.0))
    assert made.applied and edited.n_joints == off.n_joints
    assert abs(off.positions[made.joint][0] - 0.35) < 1e-6


def test_a_refused_tap_leaves_the_bends_joint():
    # a short forearm (0.2 long, radius 0.15) bent by 40 degrees and stroked once: its elbow
    # is the stroke bend's guess.  A tap on the forearm within one radius of the hand's end
    # is refused ("already there"); it must leave the rig as it is, elbow included (it made
    # the elbow a node before the refusal, so the rig lost a bone while saying it did nothing)
    mesh, sk, _, d2, _ = _bent_arm(forearm=0.2)
    cam = front()
    edited, (made,) = apply_edits(mesh, sk, [(1, Stroke(cam, pixel(cam, 0.2 * d2), "joint"))])
    assert not made.applied and "already there" in made.note
    assert edited.kinds == sk.kinds
    assert np.allclose(edited.positions, sk.positions)
