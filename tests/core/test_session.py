"""The headless editing session: strokes, bones, undo/redo, rigs, pose."""

from __future__ import annotations

import os

import numpy as np
import pytest

from skeletor_core.errors import SkeletorError
from skeletor_core.params import Params, with_value
from skeletor_core.pipeline import RigResult
from skeletor_core.session import Session
from tests.shapes import camera_looking_at, stroke_along
from skeletor_core.sketch import analyse_sketch
from skeletor_core.types import SketchSession, Stroke


def same_bones(a, b) -> bool:
    return len(a) == len(b) and all(
        x.points.shape == y.points.shape and np.allclose(x.points, y.points) for x, y in zip(a, b))


def tube_stroke(a=(0, -0.8, 0), b=(0, 0.8, 0), direction=(0, 0, -1)):
    cam = camera_looking_at((0, 0, 0), direction=direction, distance=5.0, parallel_scale=1.5)
    return stroke_along(cam, [a, b], n=30)


def test_strokes_give_the_same_bones_as_the_pipeline(mannequin, mannequin_session):
    s = Session(mannequin)
    for stroke in mannequin_session.strokes:
        s.add_stroke(stroke)
    ref = analyse_sketch(mannequin, mannequin_session.strokes)
    assert s.hit == ref.hit
    assert same_bones(s.sketched_bones, ref.sketched_bones)
    assert [b.stroke for b in s.sketched_bones] == [b.stroke for b in ref.sketched_bones]
    assert same_bones(s.reference_bones, ref.reference_bones)
    # every sketched bone maps to the reference bone that merged it
    cluster = s.cluster_of()
    assert set(cluster) == {(b.stroke, b.piece) for b in s.sketched_bones}


def test_undo_redo_of_stroke_edits(cylinder):
    s = Session(cylinder)
    assert not s.can_undo and s.undo_label is None and not s.undo()
    strokes = [tube_stroke(), tube_stroke((0, 0.1, 0), (0, 0.9, 0)),
               tube_stroke((0, -0.9, 0), (0, -0.1, 0))]
    for st in strokes:
        assert s.add_stroke(st)
    assert s.n_strokes == 3 and s.undo_label == "Add stroke 3"
    assert s.undo() and s.n_strokes == 2
    assert s.redo_label == "Add stroke 3"
    assert s.redo() and s.strokes[2] is strokes[2]
    s.delete_stroke(0)
    assert s.strokes == (strokes[1], strokes[2])
    assert [b.stroke for b in s.sketched_bones] == sorted(b.stroke for b in s.sketched_bones)
    assert {b.stroke for b in s.sketched_bones} == {0, 1}
    s.clear_strokes()
    assert s.n_strokes == 0 and s.reference_bones == []
    assert s.undo() and s.strokes == (strokes[1], strokes[2])
    assert s.undo() and s.strokes == tuple(strokes)
    # a new edit after undo drops the redo branch
    s.undo()
    s.add_stroke(strokes[0])
    assert not s.can_redo and s.n_strokes == 3


def test_deleting_a_stroke_reclusters_like_the_pipeline(mannequin, mannequin_session):
    strokes = mannequin_session.strokes[:5]
    s = Session(mannequin, strokes=strokes)
    s.delete_stroke(2)
    left = strokes[:2] + strokes[3:]
    ref = analyse_sketch(mannequin, left)
    assert same_bones(s.sketched_bones, ref.sketched_bones)
    assert [b.stroke for b in s.sketched_bones] == [b.stroke for b in ref.sketched_bones]
    assert same_bones(s.reference_bones, ref.reference_bones)


def test_modified_follows_the_saved_strokes(cylinder, tmp_path):
    st = tube_stroke()
    s = Session(cylinder, strokes=[st])
    assert not s.modified
    s.add_stroke(tube_stroke((0, 0, 0), (0, 0.9, 0)))
    assert s.modified
    s.undo()
    assert not s.modified
    s.redo()
    s.mark_saved()
    assert not s.modified
    s.clear_strokes()
    assert s.modified


def test_a_missed_stroke_is_kept_and_undoable(cylinder):
    s = Session(cylinder)
    cam = camera_looking_at((0, 0, 0), distance=5.0, parallel_scale=1.5)
    assert s.add_stroke(Stroke(cam, [[5.0, 5.0], [20.0, 8.0], [40.0, 9.0]])) == []
    assert s.hit == (False,) and s.n_strokes == 1 and s.reference_bones == []
    assert s.undo() and s.n_strokes == 0


def test_session_file_names_the_mesh_relative_to_it(cylinder, tmp_path):
    s = Session(cylinder, strokes=[tube_stroke()])
    mesh_path = tmp_path / "meshes" / "tube.obj"
    out = s.sketch_session(tmp_path / "sessions" / "t.sketch.json", mesh_path=str(mesh_path))
    assert out.mesh == os.path.join("..", "meshes", "tube.obj")
    assert out.strokes == s.strokes
    assert os.path.isabs(s.sketch_session(None, str(mesh_path)).mesh)


def test_params_reproject_and_outdate_the_rig(cylinder, tube_rig):
    s = Session(cylinder, strokes=[tube_stroke()])
    assert s.set_rig(tube_rig, s.rig_key())
    assert s.rig is tube_rig and s.rig_is_current
    before = s.sketched_bones
    loose = with_value(Params(), "projection", "max_screen_step", 40.0)
    s.set_params(loose)
    assert s.params is loose
    assert not s.rig_is_current and s.rig is tube_rig  # shown until rebuilt
    after = s.sketched_bones
    assert after[0] is not before[0]  # re-projected with the new resampling
    s.set_params(Params())
    assert same_bones(s.sketched_bones, before)
    # posing parameters leave the rig current and the bones as they were
    kept = s.sketched_bones
    s.set_params(with_value(Params(), "deform", "laplacian", "uniform"))
    assert s.rig_is_current and s.sketched_bones[0] is kept[0]


def test_undo_brings_back_the_rig_of_the_earlier_strokes(cylinder, tube_rig):
    s = Session(cylinder, strokes=[tube_stroke()])
    key1 = s.rig_key()
    assert s.set_rig(tube_rig, key1)
    s.add_stroke(tube_stroke((0, 0.1, 0), (0, 0.9, 0)))
    assert not s.rig_is_current and s.rig is tube_rig
    other = RigResult(**tube_rig.__dict__)
    assert not s.set_rig(other, key1)  # a late result for older strokes is kept, not shown
    s.undo()
    assert s.rig_is_current and s.rig is other
    s.clear_strokes()
    assert s.rig is None  # no strokes, no rig


def test_pose_drag_undo_and_resets(cylinder, tube_rig):
    s = Session(cylinder, strokes=[tube_stroke()])
    s.set_rig(tube_rig, s.rig_key())
    assert s.pose.is_identity and not s.is_posed
    assert s.drag_joint_of(2) == 2
    s.begin_drag(2)
    assert s.dragging == 2
    s.drag_to([1.0, 0.0, 0.0])   # turn the upper bone to +x about joint 1
    np.testing.assert_allclose(s.posed_joints()[2], [1.0, 0.0, 0.0], atol=1e-9)
    assert s.end_drag() and s.is_posed and s.undo_label == "Pose joint_2"
    s.undo()
    assert not s.is_posed
    s.redo()
    np.testing.assert_allclose(s.posed_joints()[2], [1.0, 0.0, 0.0], atol=1e-9)
    assert s.reset_bone(2) and not s.is_posed
    s.undo()
    assert s.reset_pose() and not s.is_posed
    assert not s.reset_pose()
    # a click without a move records nothing
    s.begin_drag(2)
    assert not s.end_drag()
    with pytest.raises((SkeletorError, ValueError)):
        s.begin_drag(0)  # a root has no bone ending at it


def test_pose_needs_a_rig(cylinder):
    s = Session(cylinder)
    assert s.pose is None
    with pytest.raises(SkeletorError, match="no rig"):
        s.begin_drag(1)


def test_input_validation(cylinder):
    with pytest.raises(TypeError, match="mesh must be"):
        Session("mesh.obj")
    s = Session(cylinder)
    with pytest.raises(TypeError, match="stroke must be"):
        s.add_stroke([[1, 2], [3, 4]])
    with pytest.raises(IndexError, match="index must be in"):
        s.delete_stroke(0)
    with pytest.raises(TypeError, match="params must be"):
        s.set_params({"clustering": {}})


# ---------------------------------------------------------------------------- events
def recorder(session) -> list:
    """The event types the session emits, in order."""
    log = []
    session.events.connect(lambda event: log.append(event.type))
    return log


def test_emitters_connect_block_and_report_a_broken_callback():
    from skeletor_core.events import EmitterGroup

    model = object()
    events = EmitterGroup(model, ("a_changed", "b_changed"))
    got = []
    cb = events.a_changed.connect(lambda e: got.append((e.type, e.source)))
    events.a_changed.connect(cb)           # once only
    events.a_changed()
    assert got == [("a_changed", model)]
    with events.blocked():
        events.a_changed()
    with events.a_changed.blocked():
        events.a_changed()
    assert len(got) == 1
    events.a_changed.disconnect(cb)
    events.a_changed()
    assert len(got) == 1

    def broken(_event):
        raise RuntimeError("view bug")

    events.connect(broken)
    events.b_changed.connect(lambda e: got.append(e.type))
    with pytest.raises(RuntimeError, match="view bug"):
        events.b_changed()
    assert got[-1] == "b_changed"          # the callback after the broken one still ran
    with pytest.raises(ValueError, match="event name"):
        EmitterGroup(model, ("connect",))
    with pytest.raises(TypeError, match="callable"):
        events.a_changed.connect("not a function")


def test_stroke_edits_and_undo_emit_strokes_and_history(cylinder):
    s = Session(cylinder)
    log = recorder(s)
    s.add_stroke(tube_stroke())
    assert log == ["strokes_changed", "history_changed"]
    log.clear()
    s.undo()
    assert log == ["strokes_changed", "history_changed"]
    log.clear()
    assert not s.undo() and log == []      # nothing to undo: nothing changed
    s.redo()
    s.mark_saved()
    assert log == ["strokes_changed", "history_changed", "history_changed"]
    log.clear()
    s.set_params(Params())                 # the same parameters: no change
    s.clear_strokes()
    assert log == ["strokes_changed", "history_changed"]


def test_parameters_emit_what_they_change(cylinder, tube_rig):
    s = Session(cylinder, strokes=[tube_stroke()])
    assert s.set_rig(tube_rig, s.rig_key())
    log = recorder(s)
    s.set_params(with_value(Params(), "projection", "max_screen_step", 40.0))
    # new sketched bones, and the rig shown is now out of date
    assert log == ["params_changed", "strokes_changed", "rig_changed"]
    log.clear()
    s.set_params(with_value(s.params, "deform", "laplacian", "uniform"))
    assert log == ["params_changed"]       # at rest, posing parameters move nothing


def test_a_build_and_a_drag_emit_rig_and_pose(cylinder, tube_rig):
    s = Session(cylinder, strokes=[tube_stroke()])
    log = recorder(s)
    assert s.set_rig(tube_rig, s.rig_key())
    assert log == ["rig_changed", "pose_changed"]   # a new rig, in its rest pose
    log.clear()
    s.begin_drag(2)
    assert log == []                        # a press moves nothing yet
    s.drag_to([1.0, 0.0, 0.0])
    s.drag_to([0.8, 0.6, 0.0])
    assert log == ["pose_changed", "pose_changed"]
    log.clear()
    assert s.end_drag()
    # the pose shown stays (it is now an undo step); the guard checks its correction
    assert log == ["history_changed", "pose_changed"]
    log.clear()
    s.set_deformation("lbs")
    assert log == ["deformation_changed", "pose_changed"]
    log.clear()
    s.set_params(with_value(s.params, "deform", "constraint_weight", 2.0))
    assert log == ["params_changed", "pose_changed"]   # the posed mesh is made again
    log.clear()
    s.undo()
    assert log == ["history_changed", "pose_changed"]
    log.clear()
    s.begin_drag(2)
    s.drag_to([1.0, 0.0, 0.0])
    s.cancel_drag()
    assert log == ["pose_changed", "pose_changed"]
    log.clear()
    s.add_stroke(tube_stroke((0, 0.1, 0), (0, 0.9, 0)))
    assert log == ["strokes_changed", "history_changed", "rig_changed"]   # out of date


def test_a_broken_listener_neither_undoes_the_edit_nor_silences_the_others(cylinder):
    s = Session(cylinder)
    seen = []

    def broken(_event):
        raise RuntimeError("view bug")

    s.events.strokes_changed.connect(broken)
    s.events.history_changed.connect(lambda e: seen.append(e.type))
    with pytest.raises(RuntimeError, match="view bug"):
        s.add_stroke(tube_stroke())
    assert s.n_strokes == 1 and seen == ["history_changed"]


def test_the_session_owns_the_posed_mesh(cylinder, tube_rig):
    from skeletor_core.deform import LaplacianDeformer, linear_blend_skinning

    s = Session(cylinder, strokes=[tube_stroke()])
    assert s.posed_vertices() is None and s.posed_joints() is None
    prebuilt = LaplacianDeformer(cylinder, tube_rig.skeleton, tube_rig.weights)
    assert s.set_rig(tube_rig, s.rig_key(), deformer=prebuilt,
                     deform_params=Params().deform)
    assert s.deformer() is prebuilt        # made in the build thread, kept by the session
    assert s.posed_vertices() is None      # rest
    np.testing.assert_array_equal(s.posed_joints(), tube_rig.skeleton.positions)
    s.begin_drag(2)
    s.drag_to([0.7, 0.7, 0.0])
    s.end_drag()
    lap = s.posed_vertices()
    assert s.posed_vertices() is lap and not lap.flags.writeable   # deformed once a pose
    np.testing.assert_allclose(lap, prebuilt.deform(s.pose), atol=1e-12)
    s.set_deformation("lbs")
    lbs = s.posed_vertices()
    np.testing.assert_allclose(lbs, linear_blend_skinning(cylinder.vertices, tube_rig.skeleton,
                                                          tube_rig.weights, s.pose), atol=1e-12)
    assert np.abs(lbs - lap).max() > 1e-4  # the correction does something
    s.set_params(with_value(s.params, "deform", "laplacian", "uniform"))
    assert s.deformer() is not prebuilt    # other posing parameters: another solver
    with pytest.raises(ValueError, match="deformation must be one of"):
        s.set_deformation("dqs-typo")
    # a solver made with other posing parameters than the session's is not used
    s2 = Session(cylinder, strokes=[tube_stroke()])
    s2.set_rig(tube_rig, s2.rig_key(), deformer=prebuilt,
               deform_params=with_value(Params(), "deform", "roi_rings", 5).deform)
    assert s2.deformer() is not prebuilt
    with pytest.raises(TypeError, match="deform_params"):
        s2.set_rig(tube_rig, s2.rig_key(), deformer=prebuilt)


def test_the_pipeline_goes_on_from_the_session_analysis(mannequin, mannequin_session,
                                                        monkeypatch):
    from skeletor_core import pipeline, sketch

    s = Session(mannequin, strokes=mannequin_session.strokes[:4])
    analysis = s.analysis
    assert s.analysis is analysis          # kept until the strokes or parameters change
    ref = analyse_sketch(mannequin, s.strokes)
    assert analysis.hit == ref.hit
    assert same_bones(analysis.sketched_bones, ref.sketched_bones)
    assert same_bones(analysis.reference_bones, ref.reference_bones)

    def no_second_run(*_args, **_kwargs):
        raise AssertionError("the sketch stage ran again")

    monkeypatch.setattr(sketch, "analyse_sketch", no_second_run)
    result = pipeline.rig(mannequin, s.sketch_session(), until="segmentation",
                          analysis=analysis)
    assert result.analysis is analysis and result.segmentation.count == len(ref.reference_bones)
    with pytest.raises(ValueError, match="analysis is of 4 strokes but the session has 3"):
        pipeline.rig(mannequin, SketchSession(s.strokes[:3]), analysis=analysis)
    with pytest.raises(TypeError, match="analysis must be a SketchAnalysis"):
        pipeline.rig(mannequin, s.sketch_session(), analysis=ref.reference_bones)


def _tip_dragged(arm) -> Session:
    """A session posing ``arm`` (a tube rig of tests/core/deform/conftest.py) with the
    Laplacian correction, its tip grabbed for a drag."""
    from skeletor_core.types import Segmentation, SketchSession

    labels = (arm.mesh.face_centroids[:, 1] >= 0).astype(int)
    rig = RigResult(mesh=arm.mesh, session=SketchSession(), segmentation=Segmentation(
        labels, 2), skeleton=arm.skeleton, weights=arm.weights)
    s = Session(arm.mesh, strokes=[tube_stroke()])
    assert s.set_rig(rig, s.rig_key())
    s.set_deformation("laplacian")
    s.begin_drag(arm.tip)
    return s


def test_a_drags_frames_show_the_solve_its_pauses_and_end_the_push():
    # while the mouse drags, the correction is shown as the deformer's drag_frame (no
    # contact step, no pair count); a pause shows the guarded, pushed deform until the
    # next move; the drag's end keeps it
    from tests.core.deform.conftest import bend_target
    from tests.core.deform.conftest import tube_rig as thick_tube

    arm = thick_tube(radius=0.3, blend=0.2)
    s = _tip_dragged(arm)
    s.drag_to(bend_target(arm, 135.0))
    pose = s.pose
    d = s.deformer()
    shown = s.posed_vertices()
    np.testing.assert_array_equal(shown, d.drag_frame(pose))
    pushed = d.deform(pose)
    assert np.abs(shown - pushed).max() > 1e-2 * arm.mesh.scale
    seen = []
    s.events.pose_changed.connect(lambda event: seen.append(s.posed_vertices()))
    assert s.settle_drag() and len(seen) == 1
    np.testing.assert_array_equal(seen[0], pushed)
    assert not s.settle_drag() and len(seen) == 1       # settled already
    s.drag_to(bend_target(arm, 134.0))
    np.testing.assert_array_equal(seen[-1], d.drag_frame(s.pose))
    s.drag_to(bend_target(arm, 135.0))
    pose = s.pose
    assert s.settle_drag()
    paused = s.posed_vertices()
    np.testing.assert_array_equal(paused, pushed)
    assert s.end_drag()
    assert s.posed_vertices() is paused                 # the release keeps the pause's
    assert not s.settle_drag()                          # no drag


def test_a_paused_drag_shows_what_its_release_will():
    # issue 13: the guard must stand between the user and a correction whose limb lags.
    # A limb about as long as it is thick: the free solve lags its rigid turn by 0.13 of
    # its travel (test_correction.py), the guard shows the held limb instead.  A pause
    # showed the unguarded solve, and the release then jumped to the guarded pose; it now
    # shows the guarded pose, and the release keeps it.
    from tests import shapes
    from tests.core.deform.conftest import bend_target
    from tests.core.deform.conftest import tube_rig as thick_tube

    arm = thick_tube(length=0.8, radius=0.3, blend=0.05,
                     mesh=shapes.cylinder(0.8, 0.3, sections=32))
    s = _tip_dragged(arm)
    s.drag_to(bend_target(arm, 90.0))
    pose = s.pose
    d = s.deformer()
    guarded = d.deform(pose)
    assert d.last_result != "correction"               # the guard stepped in
    assert np.abs(d.deform(pose, guard=False) - guarded).max() > 1e-2 * arm.mesh.scale
    assert s.settle_drag()
    paused = s.posed_vertices()
    np.testing.assert_array_equal(paused, guarded)
    assert s.end_drag()
    assert s.posed_vertices() is paused


def test_dqs_poses_the_mesh_and_the_guard_waits_for_the_end_of_a_drag(cylinder, tube_rig):
    from skeletor_core.deform import dual_quaternion_skinning

    s = Session(cylinder, strokes=[tube_stroke()])
    assert s.set_rig(tube_rig, s.rig_key())
    s.set_deformation("dqs")
    s.begin_drag(2)
    s.drag_to([0.8, 0.6, 0.0])
    pose = s.pose
    x = s.posed_vertices()
    np.testing.assert_array_equal(x, dual_quaternion_skinning(cylinder.vertices,
                                                              tube_rig.skeleton,
                                                              tube_rig.weights, pose))
    assert np.abs(x - cylinder.vertices).max() > 0.1
    s.set_deformation("laplacian")
    # while dragging: the correction as solved; after the drag: what its guard shows
    np.testing.assert_array_equal(s.posed_vertices(), s.deformer().deform(pose, guard=False))
    assert s.end_drag()
    np.testing.assert_array_equal(s.posed_vertices(), s.deformer().deform(pose))
    with pytest.raises(ValueError, match="deformation must be one of"):
        s.set_deformation("spline")


def _long_and_short(cylinder):
    """A session with a long stroke up the cylinder, a short stroke, and ``build()`` that
    rigs the session's strokes (as the app does) and returns the joint names."""
    from skeletor_core.pipeline import rig

    cam = camera_looking_at((0, 0, 0), parallel_scale=1.2)
    long = stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)])
    short = stroke_along(cam, [(0, -0.9, 0), (0, 0.0, 0)])
    s = Session(cylinder, strokes=(long,))

    def build():
        s.set_rig(rig(cylinder, s.sketch_session(), params=s.params), s.rig_key())
        return s.rig.skeleton.names

    return s, short, build


def test_a_name_given_again_after_its_joint_went_moves_and_undo_still_works(cylinder):
    """Found by fuzzing: rename a joint "paw", change the strokes so that joint is gone,
    give "paw" to another joint: both renames were kept, so undo raised "joint names must
    be unique" from inside the session, and the saved session no longer built."""
    s, short, build = _long_and_short(cylinder)

    before = build()
    s.rename_joint(len(before) - 2, "paw")
    s.replace_strokes((short,))
    after = build()
    gone = before[len(before) - 2]
    assert gone not in after  # the renamed joint is not made by the short stroke
    s.rename_joint(1, "paw")
    assert s.joint_names == {after[1]: "paw"}
    assert s.undo()
    names = s.rig.skeleton.names  # the long stroke's rig: "paw" is on the joint named last
    assert names.count("paw") == 1 and names[1] == "paw" and gone in names
    build()  # and the session builds again, as the file the app saves would


def test_undo_back_to_a_joint_whose_automatic_name_the_user_gave_keeps_the_users(cylinder):
    """Found by fuzzing: after a short stroke, rename a joint to an automatic name that only
    the long stroke's rig has, then undo back to the long stroke: two joints had one name,
    and ``Session`` raised from inside the undo.  The user's name wins; the automatic one
    takes ``.auto``."""
    s, short, build = _long_and_short(cylinder)

    long_names = build()
    s.replace_strokes((short,))
    short_names = build()
    only_long = next(n for n in long_names if n not in short_names)
    s.rename_joint(1, only_long)
    assert s.undo()
    names = s.rig.skeleton.names
    assert len(set(names)) == len(names)
    side = only_long[-2:] if only_long.endswith((".L", ".R")) else ""
    auto = f"{only_long[:len(only_long) - len(side)]}.auto{side}"  # no chain position
    assert only_long in names and auto in names
    assert build().count(only_long) == 1  # and the session builds again
