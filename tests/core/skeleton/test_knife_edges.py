"""A rig does not hang on a rounding or on the file's axes: turned or scaled, a model
gets the same joints (issue 12, robustness).

Each cause found was a comparison of numbers equal in exact arithmetic, which a turn or
a scale of the model (and of the cameras with it) rounded to either side, or a choice
made along the file's axes.  Each is tested where it lives, on many turns and scales;
the shared sessions where they moved a joint by up to 2.2 % of the model's size are
checked whole.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.polylines import arc_position, points_between
from skeletor_core.skeleton.smoothing import trim_to_joints
from skeletor_core.skeleton.state import Bone, State

#: Turns and scales: 40 random turns, each with a scale of 0.37, 1 or 3.
FRAMES = [(Rotation.random(random_state=s).as_matrix(), (0.37, 1.0, 3.0)[s % 3])
          for s in range(40)]


def test_a_joint_at_a_chains_end_node_keeps_that_node_in_every_frame():
    """The tail joint stands square over a chain's last node (its foot there, t = 1 in
    exact arithmetic): the chain keeps both nodes whatever the turn and scale.

    11814 careful lost such a node under a scale of 3 and under every turn: its foot came
    out at t = 0.9999999999999999 and the node was dropped, and the bone got an extra
    joint 2.2 % of the model's size away.
    """
    nodes = np.array([[0.0, 0.0, 0.0], [0.31, 0.07, 0.0]])
    head = nodes[0] - 0.2 * (nodes[1] - nodes[0]) / np.linalg.norm(nodes[1] - nodes[0])
    across = np.cross(nodes[1] - nodes[0], [0.0, 0.0, 1.0])
    tail = nodes[1] + 0.13 * across / np.linalg.norm(across)
    kept = set()
    for turn, f in FRAMES:
        st = State()
        h = st.add_joint(f * turn @ head, "boundary", 0)
        t = st.add_joint(f * turn @ tail, "end", 0)
        st.bones.append(Bone(0, h, t, f * nodes @ turn.T))
        trim_to_joints(st)
        kept.add(len(st.bones[0].nodes))
    assert kept == {2}, kept


def test_a_joint_by_a_chains_end_node_trims_alike_moved_by_a_rounding():
    """Head and tail joints whose feet are a chain's end nodes, each moved by 1e-12
    along the chain either way: the chain keeps the same nodes (it kept one node fewer
    for every joint moved inward, on main)."""
    nodes = np.array([[0.0, 0.0, 0.0], [0.3, 0.1, 0.0], [0.6, 0.1, 0.1], [0.9, 0.0, 0.1]])
    first, last = nodes[1] - nodes[0], nodes[-1] - nodes[-2]
    kept = set()
    for eps in (-1e-12, 0.0, 1e-12):
        st = State()
        h = st.add_joint(nodes[0] + np.cross(first, [0, 0, 1]) + eps * first, "boundary", 0)
        t = st.add_joint(nodes[-1] + np.cross(last, [0, 0, 1]) - eps * last, "end", 0)
        st.bones.append(Bone(0, h, t, nodes.copy()))
        trim_to_joints(st)
        kept.add(len(st.bones[0].nodes))
    assert kept == {4}, kept


def test_the_points_between_two_of_a_polylines_own_vertices_do_not_hang_on_a_rounding():
    """A junction at a drawn bone's vertex: the vertices strictly between it and another
    are the same in every frame (2.2 %, then 0.31 % of 11814's size under a turn)."""
    rng = np.random.default_rng(3)
    poly = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    got = set()
    for turn, f in FRAMES:
        p = f * poly @ turn.T
        s0, s1 = arc_position(p, p[3]), arc_position(p, p[8])
        got.add(len(points_between(p, s0, s1)))
    assert got == {4}, got
