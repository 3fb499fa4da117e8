"""The tree a user poses: no neighbour hangs from a limb's tip (issue 12, trees)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skeletor_core.geometry.surface import depth

from .synthetic import above, stubby_limb_rig

BODY, LEG, TIP = 0.4, 0.25, 0.95


def _stubby_leg_rig(turn=None, scale: float = 1.0):
    """A stubby hind leg's build (1347's): a thick, short leg (r 0.25) out to (0.95, 0, 0).
    It reaches fewer than four of its own radii from the body's centre, but leaves the
    body: its end lies two of its radii beyond the body's depth."""
    return stubby_limb_rig(LEG, TIP, body=BODY, box_x=1.4, turn=turn, scale=scale)


def test_the_stubby_leg_is_a_short_limb_in_its_own_radii():
    # the shape is the case: under four of the leg's own radii from the centre (the old
    # reach rule's), yet more than one of them beyond the body's depth there
    _, mesh = _stubby_leg_rig()
    own = float(depth(mesh, np.array([0.5 * TIP, 0.0, 0.0])))
    centre = float(depth(mesh, np.zeros(3)))
    assert 4 * own > TIP
    assert TIP - centre > 1.0 * own


# (limb radius, tip, grid's reach in x): an elephant's arm (r 0.15, eight of its own radii
# but three of the body's from its root) and 1347's hind leg (under four of its own radii)
LIMBS = {"elephant arm": (0.15, 1.3, 1.6), "stubby leg": (LEG, TIP, 1.4)}


@pytest.mark.parametrize("limb", list(LIMBS))
@pytest.mark.parametrize("turned", [False, True])
def test_a_stubby_limb_does_not_carry_the_body_at_its_tip(limb, turned):
    # the limb touches the body's upper and lower parts at its root, where the strokes
    # start: the upper part hangs from a joint in the body, not from a junction out by
    # the limb's tip, and the tip hangs from the limb's root by one limb; the same on the
    # model turned and scaled
    radius, tip_x, box_x = LIMBS[limb]
    turn = Rotation.from_rotvec([0.9, -1.7, 0.4]).as_matrix() if turned else None
    sk, _ = stubby_limb_rig(radius, tip_x, body=BODY, box_x=box_x, turn=turn,
                            scale=3.0 if turned else 1.0)
    ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
    up = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [0, 0.9, 0]))
    tip = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [tip_x, 0, 0]))
    path, j = [], int(sk.parents[up])
    while j >= 0:
        path.append(j)
        j = int(sk.parents[j])
    # no joint the upper part hangs from lies out along the limb, past the body's side
    assert max(float(sk.positions[k, 0]) for k in path) < BODY
    hub = above(sk, tip)
    while sk.kinds[hub] == "joint":
        hub = above(sk, hub)
    assert np.linalg.norm(sk.positions[hub]) < BODY


def test_a_limb_stroked_past_its_silhouette_keeps_its_own_radius():
    # an elephant's arm (r 0.15) stroked from the body's centre, the stroke bowing out of the
    # skin in its middle (drawn over the silhouette): the arm's own radius is that of the
    # stroke's points inside it, not the depth at the stroke's middle (which lies outside,
    # 0.83 from the skin), so its root's two boundary joints still read as one place with the
    # arm reaching out of the body
    from types import SimpleNamespace

    from skeletor_core.geometry.polylines import arc_lengths, point_at_arc_length
    from skeletor_core.geometry.surface import points_inside
    from skeletor_core.params import SkeletonParams
    from skeletor_core.skeleton.part_bones import ends_at_one_place
    from skeletor_core.skeleton.state import State
    from skeletor_core.types import Mesh
    from tests import shapes

    caps = [((0, 0, 0), (1.2, 0, 0), 0.15), ((0, 0, 0), (0, 0.7, 0), BODY),
            ((0, 0, 0), (0, -0.8, 0), BODY)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, blend=0.03),
                                   [[-0.6, -1.4, -0.6], [1.6, 1.3, 1.2]], 0.04)
    mesh = Mesh(mesh.vertices, mesh.faces)
    corners = [[0, 0, 0], [0.4, 0, 0], [0.6, 0, 1.1], [0.8, 0, 0], [1.2, 0, 0]]
    stroke = np.vstack([np.linspace(a, b, 12, endpoint=False)
                        for a, b in itertools.pairwise(corners)] + [corners[-1:]])
    middle = point_at_arc_length(stroke, 0.5 * float(arc_lengths(stroke)[-1]))
    assert not points_inside(mesh, middle[None])[0]
    inside = stroke[points_inside(mesh, stroke)]
    assert float(np.median(depth(mesh, inside))) == pytest.approx(0.15, abs=0.02)
    state = State()
    root = [state.add_joint(np.array([0.15, y, 0.0]), "boundary", 0) for y in (0.06, -0.06)]
    # the body's depth at the root (0.29) plus one arm radius is well short of the tip,
    # the depth at the stroke's middle is not
    assert 0.29 + 0.15 < 1.05 < 0.29 + float(depth(mesh, middle))
    assert ends_at_one_place(mesh, state, root, np.array([1.2, 0.0, 0.0]),
                             SimpleNamespace(points=stroke), SkeletonParams())


def test_a_big_head_stroked_to_its_centre_does_not_carry_the_body():
    # a head as thick as the chest (r 0.3 on a body of r 0.4) stroked from the chest's
    # middle, where the other strokes start, to the head's centre (0.6, 0, 0): its end
    # lies within the chest's depth of its root (reach - r is half the head's radius, no
    # limb by the reach rule) but deep inside the mesh, 0.7 of the chest's depth from the
    # skin, not at a surface as a palm's end: the upper body hangs from a joint in the
    # chest, not from a junction at the head's centre; the same turned and scaled
    for turn, scale in ((None, 1.0), (Rotation.from_euler("xyz", [20, -35, 50],
                                                          degrees=True).as_matrix(), 3.0)):
        sk, mesh = stubby_limb_rig(0.3, 0.6, body=BODY, box_x=1.4, turn=turn, scale=scale)
        if turn is None:
            # the shape is the case: no limb by the reach, deep by its end
            own = float(depth(mesh, np.array([0.3, 0.0, 0.0])))
            centre = float(depth(mesh, np.zeros(3)))
            assert 0.6 - centre < 1.0 * own
            assert float(depth(mesh, np.array([0.6, 0.0, 0.0]))) > 0.5 * centre
        ends = [j for j in range(sk.n_joints) if sk.kinds[j] == "end"]
        up = min(ends, key=lambda j: np.linalg.norm(sk.positions[j] - [0, 0.9, 0]))
        path, j = [], int(sk.parents[up])
        while j >= 0:
            path.append(j)
            j = int(sk.parents[j])
        assert max(float(sk.positions[k, 0]) for k in path) < BODY


def test_a_big_heads_stroke_reads_deep_on_any_tessellation(monkeypatch):
    # 17364 messy's head (the real case of the rule above): its end's depth is measured to
    # the surface, not to the nearest vertex, so a finer tessellation of the same surface
    # (each face cut in four) reads the same and the head is a limb from its ends on both
    # (by the nearest vertex it read 0.400 and 0.371, either side of 0.4)
    import trimesh

    from skeletor_core.io import load_mesh, read_sketch
    from skeletor_core.pipeline import rig
    from skeletor_core.skeleton import part_bones as pb
    from skeletor_core.types import Mesh
    from tests.conftest import shared_data

    mesh = load_mesh(shared_data("rignet", "17364_remesh.obj"))
    session = read_sketch(shared_data("rignet", "sketches", "17364.messy.sketch.json"))
    head = np.array([0.011, 0.554, -0.02])
    seen = []
    plain = pb.ends_at_one_place

    def record(mesh, state, joints, free, ref_bone, sp):
        out = plain(mesh, state, joints, free, ref_bone, sp)
        if np.linalg.norm(np.asarray(free) - head) < 0.02:
            seen.append(out)
        return out

    monkeypatch.setattr(pb, "ends_at_one_place", record)
    finer = Mesh(*trimesh.remesh.subdivide(mesh.vertices, mesh.faces))
    for m in (mesh, finer):
        seen.clear()
        rig(m, session, until="skeleton")
        assert seen == [True]
