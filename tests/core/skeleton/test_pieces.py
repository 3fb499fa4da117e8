"""Limbs modelled as separate pieces of the mesh rig as they would on one piece."""

from __future__ import annotations

import dataclasses

import numpy as np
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
