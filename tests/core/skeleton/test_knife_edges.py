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
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.polylines import arc_position, points_between
from skeletor_core.skeleton.smoothing import trim_to_joints
from skeletor_core.skeleton.splitting import collapse_short_bones
from skeletor_core.skeleton.state import Bone, State
from skeletor_core.symmetry import find_symmetry_plane
from skeletor_core.types import Mesh
from tests import shapes
from tests.conftest import shared_data

from .synthetic import turned_session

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


def test_two_bones_of_one_length_collapse_in_the_same_order_in_every_frame():
    """Two parts' bones between the same two joints, of one length in exact arithmetic
    (one straight, one through a node on the line): the shorter-first order they are
    collapsed in, and so which part still has a bone to spare, is the same in every frame
    (2982 careful: a part kept a short bone in one frame only, 0.39 % of its size)."""
    mesh = shapes.cylinder(length=4.0, radius=1.0)
    a, b, c, d = (np.array(p) for p in ([0, 0, 0], [0, 0.1, 0], [0, 0.25, 0], [0, 1.2, 0]))
    outcomes = set()
    for turn, f in FRAMES:
        m = Mesh(f * mesh.vertices @ turn.T, mesh.faces)
        st = State()
        ja = st.add_joint(f * turn @ a, "boundary", 0)
        jb = st.add_joint(f * turn @ b, "junction", 1)
        jc = st.add_joint(f * turn @ c, "boundary", 0)
        jd = st.add_joint(f * turn @ d, "end", 1)
        mid = f * turn @ (0.37 * a + 0.63 * b)
        st.bones += [Bone(0, ja, jb, mid[None]), Bone(1, ja, jb, np.zeros((0, 3))),
                     Bone(0, jb, jc, np.zeros((0, 3))), Bone(1, jb, jd, np.zeros((0, 3)))]
        collapse_short_bones(m, st, 0.5)
        outcomes.add(tuple(sorted((bn.part, st.joints[bn.head].kind, st.joints[bn.tail].kind)
                                  for bn in st.bones)))
    assert len(outcomes) == 1, outcomes


@pytest.mark.parametrize("seed", [8, 29])
def test_the_least_distance_point_of_polylines_turns_with_them(seed):
    """Weiszfeld's iteration stands on a polyline (a distance of zero, floored): the
    floor was a fraction of the points' extent along the file's axes, so the point it
    settled on moved with the turn (by 6e-4 and 9e-4 of a unit here; a junction of 9000
    quick by 1.2e-5 of the model's size).  Now the points' reach from their centroid."""
    from skeletor_core.skeleton.junctions import junction_point

    rng = np.random.default_rng(seed)
    pls = [np.cumsum(rng.normal(size=(rng.integers(3, 8), 3)) * 0.3, axis=0)
           + rng.normal(size=3) * 0.2 for _ in range(3)]
    x0 = junction_point(pls, 50)
    for turn, f in FRAMES[:20]:
        x = junction_point([f * p @ turn.T for p in pls], 50) @ turn / f
        assert np.abs(x - x0).max() < 1e-7, (turn, f)


def test_the_symmetry_plane_of_a_turned_model_is_its_plane_turned():
    """A figure with one arm raised (nearly, not exactly, symmetric): the plane found on
    a turned and moved copy is the plane of the untouched one, turned and moved, to 1e-9.
    The search's directions and occupancy grid were the file's: 9000 and 1347's planes
    moved by up to 1 degree with the turn, and mirror_paired_ends moved their end joints
    by 0.16 % of the size."""
    mesh = shapes.figure(arm_raise_deg=25.0)
    base = find_symmetry_plane(mesh)
    assert base is not None
    for turn, _ in FRAMES[:6]:
        shift = np.array([0.3, -1.1, 2.0])
        turned = Mesh(mesh.vertices @ turn.T + shift, mesh.faces)
        # the world box diagonal, Mesh.scale, changes with a turn (a separate matter):
        # the tolerances are the untouched model's here
        turned.__dict__["scale"] = mesh.scale
        plane = find_symmetry_plane(turned)
        n = plane.normal @ turn
        assert abs(abs(n @ base.normal) - 1.0) < 1e-9
        offset = ((plane.point - shift) @ turn - base.point) @ base.normal
        assert abs(offset) < 1e-9 * mesh.scale


@pytest.mark.shared_data
@pytest.mark.parametrize("model, style", [("11814", "careful"), ("2982", "careful"),
                                          ("9000", "quick"), ("1347", "careful")])
def test_a_shared_session_rigs_alike_scaled_and_turned(model, style):
    """The skeleton of a shared session, scaled by 3 and turned (the cameras with the
    model), is the untouched one's to 1e-6 of the model's size, joint for joint.

    On the turn, Mesh.scale is pinned to the untouched model's (the world box diagonal
    changes by a few % with a turn: a known cause of its own, issue 12)."""
    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig

    folder = shared_data("rignet")
    mesh = load_mesh(folder / f"{model}_remesh.obj")
    session = read_sketch(folder / "sketches" / f"{model}.{style}.sketch.json")
    size = mesh.scale
    base = rig(mesh, session, until="skeleton").skeleton.positions
    turn = Rotation.random(random_state=12).as_matrix()
    for rot, f in ((np.eye(3), 3.0), (turn, 1.0)):
        moved = Mesh(f * mesh.vertices @ rot.T, mesh.faces)
        if f == 1.0:
            moved.__dict__["scale"] = size
        got = rig(moved, turned_session(session, rot, f), until="skeleton").skeleton
        pos = got.positions @ rot / f
        assert len(pos) == len(base), (f, len(base), len(pos))
        off = max(cKDTree(pos).query(base)[0].max(), cKDTree(base).query(pos)[0].max())
        assert off <= 1e-6 * size, (f, off / size)

