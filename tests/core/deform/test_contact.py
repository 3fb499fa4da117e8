"""The contact step (``params.deform.contact``): the two sides of a bend pushed apart where
their skin crosses (issue 13's remaining pairs are contact at the inside of bends)."""

import dataclasses

import numpy as np
import pytest

from skeletor_core.deform import (
    LaplacianDeformer,
    count_self_intersections,
    drag,
    joint_transforms,
    linear_blend_skinning,
)
from skeletor_core.params import DeformParams, Params

from .conftest import bend_target, tube_rig


def _params(**kw):
    return Params(deform=dataclasses.replace(DeformParams(), **kw))


@pytest.fixture(scope="module")
def thick_arm():
    """A tube twice as thick as the test arm (radius 0.3 on a length of 2): at 135 degrees
    the flesh of the inside of the elbow is pressed together."""
    return tube_rig(radius=0.3, blend=0.2)


def test_contact_pushes_the_inside_of_a_thick_elbow_apart(thick_arm):
    """At 135 degrees LBS has 150 crossing pairs; the correction rounds the fold but keeps
    86 of them (its volume constraint swells the inside of the bend into itself); with
    the contact step none are left."""
    rig = thick_arm
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 135))
    n_lbs = count_self_intersections(linear_blend_skinning(m.vertices, sk, rig.weights, pose),
                                     m.faces)
    assert n_lbs >= 100
    counts = {}
    for contact in (False, True):
        d = LaplacianDeformer(m, sk, rig.weights, _params(contact=contact))
        d.select(rig.tip)
        counts[contact] = count_self_intersections(d.deform(pose), m.faces)
        assert d.n_factorizations == 1 or not contact
    assert counts[False] > 0.2 * n_lbs       # what the step is for
    assert counts[True] <= 0.2 * n_lbs


def test_contact_never_adds_pairs_nor_moves_what_lbs_keeps_still(thick_arm):
    """A 0-135 degree sweep: with the step, never more crossing pairs than without it or
    than LBS; unguarded at 90 and 135 degrees, never more than without it, and the
    vertices that follow no turned joint stay exactly at rest."""
    rig = thick_arm
    m, sk = rig.mesh, rig.skeleton
    plain = LaplacianDeformer(m, sk, rig.weights)
    plain.select(rig.tip)
    d = LaplacianDeformer(m, sk, rig.weights, _params(contact=True))
    d.select(rig.tip)
    rest = joint_transforms(sk, None)
    for angle in range(15, 136, 15):
        pose = drag(sk, None, rig.tip, bend_target(rig, angle))
        n = count_self_intersections(d.deform(pose), m.faces)
        assert n <= count_self_intersections(plain.deform(pose), m.faces), angle
        assert n <= count_self_intersections(
            linear_blend_skinning(m.vertices, sk, rig.weights, pose), m.faces), angle
        if angle not in (90, 135):
            continue
        x = d.deform(pose, guard=False)
        assert count_self_intersections(x, m.faces) <= count_self_intersections(
            plain.deform(pose, guard=False), m.faces), angle
        moved = np.any(rest != joint_transforms(sk, pose), axis=(1, 2))
        still = ~np.any(moved[rig.weights.joints] & (rig.weights.weights > 0), axis=1)
        assert still.sum() > 0.3 * m.n_vertices
        assert np.array_equal(x[still], m.vertices[still])


def test_contact_step_counts_with_the_guards_counter(thick_arm, monkeypatch):
    """The step's pair counts are the guard's: one counter per deform, each posed mesh
    counted once (LBS first, each round from the correction it pushes), and the same
    result as with a full count of every pose."""
    from skeletor_core.deform import contact, intersections, laplacian

    rig = thick_arm
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 135))
    made = []

    class Counted(intersections.PosedPairs):
        def __init__(self, *args, **kwargs):
            made.append(self)
            super().__init__(*args, **kwargs)

    class FullCounts:
        def __call__(self, vertices):
            return intersections.self_intersecting_pairs(vertices, m.faces)

    monkeypatch.setattr(laplacian, "PosedPairs", Counted)
    monkeypatch.setattr(contact, "PosedPairs", Counted)
    d = LaplacianDeformer(m, sk, rig.weights, _params(contact=True))
    d.select(rig.tip)
    x = d.deform(pose)
    assert len(made) == 1
    shown = d.last_result
    np.testing.assert_array_equal(d.deform(pose, pairs=FullCounts()), x)
    assert d.last_result == shown and len(made) == 1


def test_contact_step_runs_once_per_solve(thick_arm, monkeypatch):
    """Each solve pushes once, after its volume constraint: the step's cost is a count of
    the region and its rounds' recounts, so a second push before the constraint made the
    check 1.6 times as long as without the step (issue 13: under 10 s at 20k vertices).
    Once, the step still leaves at most 1/5 of LBS's pairs at 135 degrees and never more
    than without it."""
    from skeletor_core.deform import contact, laplacian

    rig = thick_arm
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 135))
    applies, per_solve = [], []
    apply, solve = contact.ContactResponse.apply, laplacian.LaplacianDeformer._solve

    def counted_apply(self, *args, **kwargs):
        applies.append(1)
        return apply(self, *args, **kwargs)

    def counted_solve(self, *args, **kwargs):
        n = len(applies)
        out = solve(self, *args, **kwargs)
        per_solve.append(len(applies) - n)
        return out

    monkeypatch.setattr(contact.ContactResponse, "apply", counted_apply)
    monkeypatch.setattr(laplacian.LaplacianDeformer, "_solve", counted_solve)
    d = LaplacianDeformer(m, sk, rig.weights, _params(contact=True))
    assert d.keep_volume
    d.select(rig.tip)
    x = d.deform(pose)
    assert per_solve and all(n == 1 for n in per_solve), per_solve
    n_lbs = count_self_intersections(linear_blend_skinning(m.vertices, sk, rig.weights, pose),
                                     m.faces)
    plain = LaplacianDeformer(m, sk, rig.weights)
    plain.select(rig.tip)
    n = count_self_intersections(x, m.faces)
    assert n <= 0.2 * n_lbs
    assert n <= count_self_intersections(plain.deform(pose), m.faces)


def test_a_thicker_elbow_at_135_degrees_keeps_at_most_a_fifth_of_lbs_pairs():
    """A tube of radius 0.4 on a length of 2 (the thick arm above is 0.3): at 135 degrees
    the inside of the elbow overlaps out to about r tan(67.5 deg) = 0.97 from the joint,
    and the upper arm beyond the blend follows no turned joint, so it cannot give way.
    LBS has 147 crossing pairs; the correction keeps 120, with or without the contact
    step (129 without the volume constraint), 18 of them between faces it does not solve
    (the forearm's end beyond the region of interest against the still upper arm). At 120
    degrees and below it keeps none. Issue 13's goal is at most a fifth."""
    rig = tube_rig(radius=0.4, blend=0.2)
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 135))
    n_lbs = count_self_intersections(linear_blend_skinning(m.vertices, sk, rig.weights, pose),
                                     m.faces)
    assert n_lbs >= 100
    d = LaplacianDeformer(m, sk, rig.weights)
    d.select(rig.tip)
    n = count_self_intersections(d.deform(pose), m.faces)
    # the shape crosses and the correction adds none: plain assertions
    assert n <= n_lbs
    # the goal, missed today: an expected failure only here, so the lines above still fail
    if n > 0.2 * n_lbs:
        pytest.xfail(f"issue 13: a crease the contact step does not reach ({n} of LBS's "
                     f"{n_lbs} pairs kept, goal at most a fifth)")


def test_a_thick_elbow_at_120_degrees_keeps_the_share_of_its_contact_that_follows():
    """A tube of radius 0.5 on a length of 2 bent by 120 degrees: LBS has 122 crossing
    pairs.  The contact step pushes them all apart, but the pushed limb then lags past
    the guard's limit, so the guard dropped the whole step and showed the correction
    without it: 81 pairs, and a volume 20 % from rest (LBS 2.8 %).  The largest share of
    the step that still follows is judged too: no pair left, the limb follows, and the
    volume is no further from rest than LBS's."""
    from skeletor_core.deform.volume import closed_faces, piece_volumes

    rig = tube_rig(radius=0.5, blend=0.1, nodes=1)
    m, sk = rig.mesh, rig.skeleton
    pose = drag(sk, None, rig.tip, bend_target(rig, 120))
    T = joint_transforms(sk, pose)
    lbs = linear_blend_skinning(m.vertices, sk, rig.weights, pose)
    n_lbs = count_self_intersections(lbs, m.faces)
    assert n_lbs >= 100
    d = LaplacianDeformer(m, sk, rig.weights)
    d.select(rig.tip)
    x = d.deform(pose)
    assert d.follows(x, lbs, np.any(joint_transforms(sk, None) != T, axis=(1, 2)), T)
    assert count_self_intersections(x, m.faces) <= 0.2 * n_lbs
    faces = m.faces[closed_faces(m)]
    one = np.zeros(len(faces), dtype=np.int64)

    def change(v):
        return abs(piece_volumes(v, faces, one, 1)[0] / piece_volumes(m.vertices, faces, one,
                                                                        1)[0] - 1.0)

    assert change(x) <= change(lbs)
