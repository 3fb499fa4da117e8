"""A reference bone's seed faces that lie on another bone's part are left out (cluster_bones)."""

from dataclasses import replace

import numpy as np

from skeletor_core.params import Params
from skeletor_core.sketch import cluster_bones
from skeletor_core.sketch.clustering import foreign_seeds
from skeletor_core.types import SketchedBone
from tests import shapes

R = 0.2


def l_body():
    """One connected surface: a body up the y axis, a limb off its top toward +z (to the
    camera of a front view), as a T-posed arm is to a side view."""
    return shapes.tube([[0, -1.2, 0], [0, 0.6, 0], [0, 0.6, 1.4]], R)


def ring(mesh, axis_point, along, half):
    """The faces of the tube's wall within ``half`` of ``axis_point`` along ``along``."""
    c = mesh.face_centroids
    t = (c - axis_point) @ np.asarray(along, float)
    off = c - axis_point - np.outer(t, along)
    return np.flatnonzero((np.abs(t) < half) & (np.linalg.norm(off, axis=1) < 1.5 * R))


def bones(mesh):
    body = np.stack([np.zeros(30), np.linspace(-1.0, 0.4, 30), np.zeros(30)], axis=1)
    limb = np.stack([np.zeros(20), np.full(20, 0.6), np.linspace(0.3, 1.3, 20)], axis=1)
    own = ring(mesh, np.array([0, -0.3, 0]), (0, 1, 0), 0.6)
    # a ray that ran along the limb: its layers were the limb's far end and the body's back
    cap = np.flatnonzero(mesh.face_centroids[:, 2] > 1.45)
    behind = ring(mesh, np.array([0, 0.3, 0]), (0, 1, 0), 0.1)
    a = SketchedBone(body, np.full(30, 2 * R), np.unique(np.r_[own, cap, behind]), stroke=0)
    b = SketchedBone(limb, np.full(20, 2 * R), ring(mesh, np.array([0, 0.6, 0.8]),
                                                     (0, 0, 1), 0.4), stroke=1)
    return a, b, own, cap, behind


def test_seeds_far_from_their_bone_and_near_another_are_dropped():
    mesh = l_body()
    assert mesh.n_components == 1
    a, b, own, cap, behind = bones(mesh)
    assert len(cap) and len(own) and len(behind)
    ref = cluster_bones(mesh, [a, b])
    assert [r.strokes for r in ref] == [(0,), (1,)]
    kept = set(ref[0].seed_faces.tolist())
    assert not kept & set(cap.tolist())  # the limb's end: 1.2 off the body's bone, 4 R deep
    assert set(own.tolist()) <= kept  # its own wall
    assert set(behind.tolist()) <= kept  # near the limb's root, but on its own bone's skin
    assert np.array_equal(ref[1].seed_faces, b.seed_faces)
    # off: every seed kept
    p = Params()
    off = replace(p, clustering=replace(p.clustering, foreign_seed_depths=0.0))
    assert np.array_equal(cluster_bones(mesh, [a, b], off)[0].seed_faces, a.seed_faces)


def test_a_bone_whose_seeds_are_all_foreign_keeps_them_and_scale_does_not_matter():
    mesh = l_body()
    a, b, _own, cap, _behind = bones(mesh)
    lone = SketchedBone(a.points, np.full(30, 2 * R), cap, stroke=0)
    ref = cluster_bones(mesh, [lone, b])
    assert np.array_equal(ref[0].seed_faces, cap)
    assert foreign_seeds(mesh, ref, 2.5, 3.0)[0].all()
    # the same bones on the mesh scaled x7: the same faces are foreign
    from skeletor_core.types import Mesh

    big = Mesh(mesh.vertices * 7.0, mesh.faces)
    a7 = SketchedBone(a.points * 7.0, a.layer_distance * 7.0, a.seed_faces, stroke=0)
    b7 = SketchedBone(b.points * 7.0, b.layer_distance * 7.0, b.seed_faces, stroke=1)
    assert np.array_equal(cluster_bones(big, [a7, b7])[0].seed_faces,
                          cluster_bones(mesh, [a, b])[0].seed_faces)
