"""The exported armature (skeleton/armature.py) skins as our own LBS does, root included."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skeletor_core.deform import drag
from skeletor_core.deform.lbs import linear_blend_skinning
from skeletor_core.skeleton.armature import (BRANCH_KIND, ROOT_TIP_KIND, armature_matrices,
                                             armature_weights, build_armature)
from skeletor_core.types import Orientation
from tests.core.skinning.test_confine import _exported, _stump_hand


def test_dragging_any_branch_of_the_root_skins_the_export_as_our_lbs():
    """A drag turns one branch of the root about the root, and the root's own frame stays
    still (spec/pose-format.md).  The export's root joint used to own the first segments
    of every branch and to follow the main one, so a hand rooted at the wrist (forearm
    and three metacarpals) was off our LBS by 0.014 to 0.21 of its size when a branch
    turned 30 degrees.  Now the root joint stays still and each branch has its own joint at the
    root: the two agree to rounding, for each branch, with up along the fingers (the
    forearm a side branch) and along the forearm (its main branch)."""
    on_root = []
    for orientation in (Orientation(), Orientation(up="-Y")):
        mesh, sk, w = _stump_hand(orientation=orientation, raw=False)
        root = int(sk.roots[0])
        assert len(sk.children[root]) >= 3
        size = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
        arm = build_armature(sk, orientation)
        # one still root, then a joint per branch of the root, at the root
        assert arm.parents[0] == -1 and (arm.parents[1:] >= 0).all()
        branches = np.flatnonzero(arm.is_branch)
        assert (arm.parents[branches] == 0).all()
        assert len(branches) == len(sk.children[root])
        assert [arm.kinds[k] for k in arm.children(0)] == [BRANCH_KIND] * len(branches) + [
            ROOT_TIP_KIND]
        assert np.abs(arm.heads[branches] - sk.positions[root]).max() == 0.0
        assert len(set(arm.names)) == arm.n_joints and not set(arm.names[1:len(branches) + 1]
                                                               ) & set(sk.names)
        held = armature_weights(arm, w)
        on_root.append(held.weights[held.joints == 0].sum())  # the palm held on the root
        for c in sk.children[root]:
            tip = int(c)
            while sk.kinds[tip] == "node":
                tip = int(sk.children[tip][0])
            d = sk.positions[tip] - sk.positions[root]
            axis = np.cross(d, orientation.front_vector)
            turn = Rotation.from_rotvec(np.radians(30.0) * axis / np.linalg.norm(axis))
            pose = drag(sk, None, tip, sk.positions[root] + turn.apply(d))
            ours = linear_blend_skinning(mesh.vertices, sk, w, pose)
            theirs = _exported(mesh.vertices, sk, w, pose, orientation)
            gap = np.linalg.norm(theirs - ours, axis=1).max() / size
            assert gap < 1e-9, (orientation.up, sk.names[tip], gap)
            assert np.abs(armature_matrices(arm, sk, pose)[0] - arm.rest_matrices[0]).max() \
                < 1e-12
    assert max(on_root) > 1.0, on_root
