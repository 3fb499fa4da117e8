"""A tip joint on the skin is placed alike in every orientation (6.2.3, before smoothing)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skeletor_core.params import Params
from skeletor_core.skeleton.smoothing import fix_tips_inside
from skeletor_core.skeleton.state import Bone, Joint, State
from tests import shapes


def _tips_on_skin(mesh, lift: float):
    """A state of short bones, each from a tip on a side face of ``mesh`` (its centroid,
    ``lift`` outside along the face's normal) to the cylinder's axis, nodes between."""
    side = np.flatnonzero(np.abs(mesh.face_normals[:, 1]) < 0.1)[::7][:24]
    state = State()
    for k, f in enumerate(side):
        tip = mesh.face_centroids[f] + lift * mesh.face_normals[f]
        axis = np.array([0.0, tip[1], 0.0])
        state.joints += [Joint(tip, "boundary", k), Joint(axis, "end", k)]
        nodes = tip + np.linspace(0.25, 0.75, 3)[:, None] * (axis - tip)
        state.bones.append(Bone(k, 2 * k, 2 * k + 1, nodes))
    return state


def _placed(mesh, state, transform, on_skin):
    moved = type(mesh)(mesh.vertices @ transform.T, mesh.faces)
    st = State(joints=[Joint(transform @ j.position, j.kind, j.part) for j in state.joints],
               bones=[Bone(b.part, b.head, b.tail, b.nodes @ transform.T) for b in state.bones])
    fix_tips_inside(moved, st, on_skin)
    return np.array([np.linalg.solve(transform, j.position) for j in st.joints])


def test_a_tip_on_the_skin_stays_where_it_is_in_every_orientation():
    """Tips exactly on the skin and 1e-5 of the radius outside it keep their place
    under turns and scales.

    The crossing-parity vote on a point of the surface is decided by rounding: a
    shared model's boundary centre 2e-5 from its skin (17364, taps) moved 6 cm
    toward its bone at rest and stayed turned, and the rig changed by 4.4 % of the
    model's size.
    """
    mesh = shapes.cylinder(length=2.0, radius=0.2, sections=40)
    on_skin = Params().skeleton.tip_on_skin_radii
    turns = [np.eye(3)] + [s * Rotation.random(random_state=k).as_matrix()
                           for k, s in zip(range(7), (1.0, 3.0, 1e-3, 1.0, 250.0, 1.0, 0.5))]
    for lift in (0.0, 2e-6):
        state = _tips_on_skin(mesh, lift)
        start = np.array([j.position for j in state.joints])
        for t in turns:
            placed = _placed(mesh, state, t, on_skin)
            assert np.abs(placed - start).max() < 1e-9, (lift, np.abs(placed - start).max())


def test_a_tip_well_outside_still_moves_inside():
    """A tip a tenth of the radius outside the skin moves toward its bone, inside."""
    mesh = shapes.cylinder(length=2.0, radius=0.2, sections=40)
    state = _tips_on_skin(mesh, 0.02)
    placed = _placed(mesh, state, np.eye(3), Params().skeleton.tip_on_skin_radii)
    r = np.linalg.norm(placed[0::2][:, [0, 2]], axis=1)
    assert np.all(r < 0.2), r.max()
