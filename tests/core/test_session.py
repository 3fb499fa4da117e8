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
from skeletor_core.types import Segmentation, Skeleton, SketchSession, SkinWeights, Stroke


def same_bones(a, b) -> bool:
    return len(a) == len(b) and all(
        x.points.shape == y.points.shape and np.allclose(x.points, y.points) for x, y in zip(a, b))


@pytest.fixture
def tube_rig(cylinder):
    """A hand-made two-bone rig of the capped tube (y from -1 to 1): a true rig, known weights."""
    mesh = cylinder
    sk = Skeleton(positions=[[0, -1, 0], [0, 0, 0], [0, 1, 0]], parents=[-1, 0, 1],
                  kinds=("end", "boundary", "end"), parts=[0, 0, 1])
    upper = mesh.vertices[:, 1] >= 0
    j = np.where(upper, 2, 1)
    weights = SkinWeights(joints=np.column_stack([j, np.zeros((len(j), 3), int)]),
                          weights=np.column_stack([np.ones(len(j)), np.zeros((len(j), 3))]),
                          nearest=j)
    labels = (mesh.face_centroids[:, 1] >= 0).astype(int)
    seg = Segmentation(labels, 2)
    return RigResult(mesh=mesh, session=SketchSession(), segmentation=seg, skeleton=sk,
                     weights=weights)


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
