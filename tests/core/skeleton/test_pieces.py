"""Limbs modelled as separate pieces of the mesh rig as they would on one piece."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.pipeline import rig
from skeletor_core.types import Mesh, SketchSession
from tests import shapes

KNEE, ANKLE = (0.11, 0.55, -0.02), (0.12, 0.1, -0.02)


def _session() -> SketchSession:
    """A spine, and each leg in two strokes, hip to knee and knee to ankle."""
    cam = shapes.camera_looking_at((0.0, 0.9, 0.0), parallel_scale=1.1)
    lines = [[(0.0, 0.95, 0.0), (0.0, 1.55, 0.0)]]
    for s in (-1.0, 1.0):
        knee = (KNEE[0] * s, KNEE[1], 0.0)
        lines += [[(0.0, 0.95, 0.0), knee], [knee, (ANKLE[0] * s, ANKLE[1], 0.0)]]
    return SketchSession(tuple(shapes.stroke_along(cam, ln, n=30) for ln in lines))


def _up_chain(sk, j) -> list:
    """Articulation joints from ``j`` up to the root."""
    out = [j]
    p = sk.parents[j]
    while p >= 0:
        if sk.kinds[p] != "node":
            out.append(int(p))
        p = sk.parents[p]
    return out


def _leg_chains(sk, turn, scale) -> dict:
    art = np.array([j for j in range(sk.n_joints) if sk.kinds[j] != "node"])
    pos = sk.positions @ turn / scale  # back in the model's own frame (turn: (3, 3))
    chains = {}
    for s in (-1.0, 1.0):
        ankle = np.array([ANKLE[0] * s, ANKLE[1], ANKLE[2]])
        foot = int(art[np.argmin(np.linalg.norm(pos[art] - ankle, axis=1))])
        chains[s] = [pos[j] for j in _up_chain(sk, foot)]
    return chains


def test_legs_on_a_piece_of_their_own_chain_at_the_knees_on_both_sides():
    """Strokes hip to knee and knee to ankle, the legs a piece of their own.

    Each piece got a tree of its own, and the legs' piece, to be one tree,
    joined the left thigh to the right one through the crotch, a loop far
    from where any bone meets another: the left knee hung from the root, its
    thigh without a joint of its own (9000 careful, whose leg sheets are one
    piece behind its body).  Now each knee is the joint where its two strokes
    meet, it hangs from its thigh's own joint below the root, and both sides
    agree, also on the model turned and scaled.
    """
    mesh = shapes.body_over_legs_piece()
    assert mesh.n_components == 2
    session = _session()
    turn = Rotation.random(random_state=3).as_matrix()
    turned = dataclasses.replace(session, strokes=tuple(
        dataclasses.replace(st, camera=dataclasses.replace(
            st.camera, position=2.0 * (turn @ st.camera.position),
            focal_point=2.0 * (turn @ st.camera.focal_point), view_up=turn @ st.camera.view_up,
            parallel_scale=2.0 * st.camera.parallel_scale)) for st in session.strokes))
    cases = [(rig(mesh, session, until="skeleton").skeleton, np.eye(3), 1.0),
             (rig(Mesh(2.0 * mesh.vertices @ turn.T, mesh.faces), turned,
                  until="skeleton").skeleton, turn, 2.0)]
    for sk, t, scale in cases:
        assert len(sk.roots) == 1
        chains = _leg_chains(sk, t, scale)
        for s, chain in chains.items():
            knee = np.array([KNEE[0] * s, KNEE[1], KNEE[2]])
            foot, at_knee, thigh = chain[0], chain[1], chain[2]
            assert np.linalg.norm(foot[:2] - [ANKLE[0] * s, ANKLE[1]]) < 0.05, (s, foot)
            # the lower leg hangs from the knee where the two strokes meet ...
            assert np.linalg.norm(at_knee - knee) < 0.05, (s, at_knee)
            # ... and the knee from a joint of its thigh, not from the root
            assert len(chain) >= 4, (s, np.round(chain, 3))
            assert thigh[1] > knee[1] + 0.2 and thigh[0] * s > -0.03, (s, thigh)
        left, right = chains[1.0], chains[-1.0]
        assert len(left) == len(right), (np.round(left, 3), np.round(right, 3))
        for a, b in zip(left[:2], right[:2]):  # foot and knee: mirror images
            assert np.linalg.norm(a - b * [-1, 1, 1]) < 0.03, (a, b)


def test_9000s_legs_each_hang_from_their_own_upper_leg():
    """9000 careful: each leg stroked hip to knee and knee to foot, the body one piece and
    the two leg sheets another, its strokes nearly mirror images.  The right upper leg's
    stroke lives on the sheets, the left one's on the body; the sheets' tree joined the
    left lower leg to the right upper leg through the loop where the sheets touch at the
    top (far from both bones), so the left lower leg hung from the hips, its knee
    nowhere.  Both knees now sit where their strokes meet, each hangs from its upper
    leg's own first joint, and that from the root."""
    from skeletor_core.io import read_sketch

    from ...conftest import shared_data

    mesh = shared_data("rignet", "9000_remesh.obj")
    session = read_sketch(shared_data("rignet", "sketches", "9000.careful.sketch.json"))
    res = rig(str(mesh), session, until="skeleton")
    sk = res.skeleton
    art = [j for j in range(sk.n_joints) if sk.kinds[j] != "node"]
    chains = []
    for knee in ((-0.12, 0.375), (0.12, 0.37)):  # where the two legs' strokes meet
        at = min(art, key=lambda j: np.hypot(*(sk.positions[j, :2] - knee)))
        assert np.hypot(*(sk.positions[at, :2] - knee)) < 0.01, sk.positions[at]
        chain = _up_chain(sk, at)
        assert len(chain) == 3, np.round(sk.positions[chain], 3)  # knee, upper leg, root
        assert abs(sk.positions[chain[1], 0]) < 0.02  # the upper leg starts at the hips
        below = [j for j in art if _up_chain(sk, j)[1:2] == [at]]
        assert below and all(sk.positions[j, 1] < knee[1] - 0.05 for j in below)
        chains.append(chain)
    assert chains[0][-1] == chains[1][-1]


def _arm_joints(mesh) -> dict:
    """x of each arm's inner joints (kind ``joint``), per side, on the torso-with-arms."""
    _, session = shapes.torso_with_arms_session()
    sk = rig(mesh, session, until="skeleton").skeleton
    out = {-1.0: [], 1.0: []}
    for j in range(sk.n_joints):
        x = float(sk.positions[j, 0])
        if sk.kinds[j] == "joint" and abs(x) > 0.15:
            out[float(np.sign(x))].append(x)
    return {s: sorted(v, key=abs) for s, v in out.items()}


@pytest.mark.parametrize("pieces", ["arms", "segments"])
def test_an_arm_made_of_pieces_gets_the_joints_of_an_arm_of_one_piece(pieces):
    """Each arm a piece of its own sunk into the torso (or upper arm and
    forearm two pieces), stroked in one go from the torso's top to the hand.

    The section profile along the arm's bone read the arm piece's own
    surface inside the torso, where the solid is the torso's (no step where
    the torso gives way to the arm); a point inside two overlapping pieces
    read as outside (even crossings), so the segments' elbow went; the arm
    strokes' ends lay between the torso's skin and the arm piece's surface
    inside it; and the two arms' strokes, starting at one place, met each
    other and not the torso.  An arm of its own piece got no inner joint at
    all (review 25).  Taken as the union of the pieces' solids, the arm gets
    the shoulder, elbow and wrist joints of the same shape made as one
    surface.
    """
    one = _arm_joints(shapes.torso_with_arms("one"))
    made = _arm_joints(shapes.torso_with_arms(pieces))
    for s in (-1.0, 1.0):
        assert len(one[s]) == 3
        assert len(made[s]) == 3, made
        # within half an arm radius of the one piece's joints
        assert np.allclose(made[s], one[s], atol=0.045), (made, one)
        elbow = min(made[s], key=lambda x: abs(abs(x) - shapes.ARM_ELBOW_X))
        assert abs(abs(elbow) - shapes.ARM_ELBOW_X) < 0.045


def test_a_ring_sunk_into_the_arm_costs_no_joint():
    """A cuff, bracelet or elbow pad modelled as a thin ring round the arm.

    The ring's inner side lies inside the arm, and the section rays stopped
    on it: a false waist at the ring, which took the place of the elbow's or
    the wrist's joint (review 25, finding 1).  Inside the arm the ring's
    surface is no skin, and the arm keeps the joints it has without it.
    """
    bare = _arm_joints(shapes.torso_with_arms("one"))
    for ring_x in (0.5, 0.75, 1.1):
        ringed = _arm_joints(shapes.torso_with_arms("one", ring_x=ring_x))
        for s in (-1.0, 1.0):
            assert len(ringed[s]) == len(bare[s]), (ring_x, ringed)
            assert np.allclose(ringed[s], bare[s], atol=0.03), (ring_x, ringed)
