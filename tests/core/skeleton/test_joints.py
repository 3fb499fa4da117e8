"""Joint placement at segment boundaries (6.2.2): where the two parts' bones meet."""

from __future__ import annotations

import numpy as np

from skeletor_core import shapes
from skeletor_core.skeleton import extract_skeleton
from skeletor_core.skeleton.extract import boundary_centre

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
    labels, seg = _split_tube(cylinder, -0.3)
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

