"""Real data (issue 12): a user who taps the inner joints gets them.

The shared ``taps`` sessions are quick strokes (one per limb chain) plus a tap
where a careful user would have started a new stroke.  Recall as the
benchmark counts it (``benchmarks/rig_quality.py``: predicted and artist
joints matched one to one, a pair counting when closer than the artist
joint's local radius) must reach 0.8 on every model.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from tests.conftest import RIGGED_NAMES, RIGNET_IDS, ROOT, shared_data

_spec = importlib.util.spec_from_file_location("rig_quality",
                                               ROOT / "benchmarks" / "rig_quality.py")
rq = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rq)

# below 0.8 today (issue 12's report gives the figures and why).  What the taps ask
# for is there; the misses are elsewhere: quick strokes that end 1.0-1.9 artist radii
# from the artist's end joints (mirrored ends, paired_ends, even out the other sides'
# over- and undershoots), and taps within one local radius of a joint already there in
# a thick body, or below the feet where their rays miss the mesh (elephant).  11814's
# head stroke no longer hooks onto one of the head's two lobes (projection's
# mirror_straddle): it passes
SHORT = {"elephant"}


@pytest.mark.shared_data
@pytest.mark.parametrize("name", [pytest.param(
    n, marks=pytest.mark.xfail(n in SHORT, strict=True, reason="issue 12: recall below 0.8"))
    for n in RIGNET_IDS + RIGGED_NAMES])
def test_every_taps_session_finds_its_inner_joints(name):
    from skeletor_core.pipeline import rig

    mesh, session, joints, bones = _taps_case(name)
    assert any(s.kind == "joint" for s in session.strokes)
    result = rig(mesh, session, until="skeleton")
    assert len(result.edits) == len(session.edits)
    sk = result.skeleton
    art = np.array([j for j in range(sk.n_joints) if sk.kinds[j] != "node"])
    child = np.flatnonzero(sk.parents >= 0)
    side = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    m = rq.compare(sk.positions[art], np.stack([sk.parents[child], child], 1), sk.positions,
                   joints, bones, rq.local_radius(mesh, joints, bones), side)
    assert m["recall"] >= 0.8, m


def test_an_artist_joint_on_the_skin_is_matched_within_its_limbs_radius():
    # 9000's two knees lie on the mesh's surface: each ray's first hit was the face under
    # the joint, so their local radius was 4e-5 of the side and no joint could match them
    from tests import shapes

    tube = shapes.cylinder(2.0, 0.2)
    joints = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.2, 0.5, 0.0]])
    joints[2] *= 0.2 / np.linalg.norm(tube.vertices[:, [0, 2]], axis=1).max()
    bones = np.array([[0, 1], [0, 2]])
    radius = rq.local_radius(tube, joints, bones)
    assert abs(radius[1] - 0.2) < 0.01
    # the rays that enter the tube cross it: the limb's size, not the skin's zero
    assert 0.1 < radius[2] < 0.4, radius


def test_the_radius_of_a_joint_on_the_skin_does_not_hang_on_a_ray_grazing_it():
    # a joint just under a face of the tube (half the SELF_HIT distance), its bone along
    # the tube: an oblique ray meets that face a little past SELF_HIT, and counting that
    # hit, or not, moved the joint's radius with SELF_HIT.  On the skin is the joint's
    # property: the faces that near it are dropped, the radius is half the chords
    from tests import shapes

    tube = shapes.cylinder(2.0, 0.2)
    side = float(np.max(tube.bounds[1] - tube.bounds[0]))
    tri = tube.vertices[tube.faces]
    centre = tri.mean(axis=1)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.sign(np.einsum("ij,ij->i", normal, centre * [1, 0, 1]))[:, None]
    angle = np.degrees(np.arctan2(normal[:, 2], normal[:, 0]))
    # a side face at y 0.5 whose normal lies between two of the rays (45 degrees apart)
    side_face = (np.abs(normal[:, 1]) < 1e-6) & (np.abs(centre[:, 1] - 0.5) < 0.1)
    f = np.flatnonzero(side_face)[np.argmin(np.abs((angle[side_face] % 45.0) - 22.5))]
    skin = centre[f] - 0.5 * rq.SELF_HIT * side * normal[f]
    joints = np.array([skin - [0.0, 0.5, 0.0], skin])
    bones = np.array([[0, 1]])
    radii = []
    for self_hit in (1e-4, 3e-4, 1e-3):
        saved, rq.SELF_HIT = rq.SELF_HIT, self_hit
        try:
            radii.append(rq.local_radius(tube, joints, bones)[1])
        finally:
            rq.SELF_HIT = saved
    assert np.allclose(radii, radii[0]), radii
    # half the chords through a point on the skin of a tube of radius 0.2
    assert 0.1 < radii[0] < 0.2, radii


@pytest.mark.shared_data
def test_taps_made_after_the_build_give_the_rig_of_the_replay():
    # the app taps a built rig (rig(base=...)); skeletor-rig replays the saved session.
    # The wolf's limbs get joints from their proportions where its taps are
    import dataclasses

    from skeletor_core.pipeline import rig

    mesh, session, _, _ = _taps_case("wolf")
    drawn = dataclasses.replace(session, strokes=tuple(s for s in session.strokes
                                                       if not s.is_edit))
    app = rig(mesh, session, until="skeleton", base=rig(mesh, drawn, until="skeleton"))
    replay = rig(mesh, session, until="skeleton")
    assert app.skeleton.kinds == replay.skeleton.kinds
    assert np.array_equal(app.skeleton.parents, replay.skeleton.parents)
    assert np.allclose(app.skeleton.positions, replay.skeleton.positions)


def _taps_case(name):
    """The mesh, taps session and artist rig (joints, bones) of a shared model."""
    from skeletor_core.io import load_mesh, read_sketch

    if name in RIGNET_IDS:
        mesh_path = shared_data("rignet", f"{name}_remesh.obj")
        joints, bones = rq.load_rignet_rig(shared_data("rignet", f"{name}_ori_rig.txt"))
        sketch = shared_data("rignet", "sketches", f"{name}.taps.sketch.json")
    else:
        mesh_path = shared_data("rigged", f"{name}.obj")
        joints, bones = rq.load_tgf(shared_data("rigged", f"{name}.tgf"))
        sketch = shared_data("rigged", "sketches", f"{name}.taps.sketch.json")
    return load_mesh(mesh_path), read_sketch(sketch), joints, bones
