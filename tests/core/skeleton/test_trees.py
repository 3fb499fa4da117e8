"""The tree a user poses: no neighbour hangs from a limb's tip (issue 12, trees)."""

from __future__ import annotations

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
