"""Projection of strokes into the mesh (thesis 4.2.1-4.2.2, footnote 4)."""

import numpy as np
import pytest

from skeletor_core.geometry.polylines import resample
from skeletor_core.geometry.surface import surface_hits
from skeletor_core.params import Params, ProjectionParams
from skeletor_core.sketch import project_stroke
from skeletor_core.sketch.projection import (
    body_before_sheet,
    continuing_pairs,
    depth_breaks,
    end_on_tip,
    first_two_layers,
    flap_ends,
    gradual_from_suitable,
    hit_runs,
    main_surface,
    merged_tip,
    middle_ends,
    mirror_midline,
    mirror_straddle,
    project_screen_points,
    slope_breaks,
    suitable_distance,
)
from skeletor_core.symmetry import find_symmetry_plane
from skeletor_core.types import Camera, Stroke
from tests import shapes


def side_camera(**kw):
    return shapes.camera_looking_at((0.0, 0.0, 0.0), direction=(0, 0, -1), **kw)


def distance_to_y_axis(points):
    return np.hypot(points[:, 0], points[:, 2])


def test_straight_stroke_over_side_on_cylinder_lies_on_axis(cylinder):
    stroke = shapes.stroke_along(side_camera(), [(0, -0.9, 0), (0, 0.9, 0)], n=40)
    bones = project_stroke(cylinder, stroke)
    assert len(bones) == 1
    bone = bones[0]
    assert distance_to_y_axis(bone.points).max() < 0.02 * 0.2
    # it spans the stroke, and every point knows the cylinder's diameter
    assert bone.points[0, 1] == pytest.approx(-0.9, abs=0.01)
    assert bone.points[-1, 1] == pytest.approx(0.9, abs=0.01)
    assert np.allclose(bone.layer_distance, 0.4, rtol=0.02)



def test_rays_through_an_open_sheet_inside_the_body_do_not_vote():
    """17364's chest stroked from the front: its first rays meet a collar behind the skin.

    Those rays' first two layers are the skin and the sheet, a fifth of the stroke
    and far thinner than the body.  The body's distances are all above the run's
    mean, so the vote (at most the mean) elected the sheet's, and Figure 4-4
    re-placed every ray of the body into its front skin (z = 0.175).  A ray that
    crosses a piece an odd number of times crosses an open surface and does not
    vote: the body's rays keep their middles, on the axis.  (Two closed pieces that
    touch, one layer where they meet, stay even: the chest-onto-a-wing test below.)
    """
    mesh = shapes.cylinder_with_inner_sheet()
    stroke = shapes.stroke_along(side_camera(), [(0, -0.9, 0), (0, 0.9, 0)], n=40)
    pts = np.vstack([b.points for b in project_stroke(mesh, stroke)])
    body = pts[pts[:, 1] > -0.5]
    assert len(body) > 20
    assert np.abs(body[:, 2]).max() < 0.02 * 0.2
    assert pts[:, 1].max() == pytest.approx(0.9, abs=0.01)


def test_seed_triangles_are_the_front_and_back_faces_hit(cylinder):
    stroke = shapes.stroke_along(side_camera(), [(0, -0.5, 0), (0, 0.5, 0)], n=20)
    bone = project_stroke(cylinder, stroke)[0]
    centroids = cylinder.face_centroids[bone.seed_faces]
    assert np.all(np.abs(centroids[:, 1]) < 0.6)
    # both layers: faces in front (z > 0) and behind (z < 0)
    assert (centroids[:, 2] > 0.1).any() and (centroids[:, 2] < -0.1).any()
    assert np.array_equal(bone.seed_faces, np.unique(bone.seed_faces))


def test_perspective_camera_lies_on_axis(cylinder):
    cam = side_camera(parallel=False, distance=5.0, view_angle=30.0)
    stroke = shapes.stroke_along(cam, [(0, -0.9, 0), (0, 0.9, 0)], n=40)
    bones = project_stroke(cylinder, stroke)
    assert len(bones) == 1
    assert distance_to_y_axis(bones[0].points).max() < 0.02 * 0.2
    assert bones[0].points[-1, 1] - bones[0].points[0, 1] == pytest.approx(1.8, abs=0.02)


def test_perspective_and_orthographic_rays_follow_the_spec():
    cam = side_camera(parallel=False, distance=4.0, view_angle=40.0, window_size=(800, 600))
    o, d = cam.rays([[400.0, 300.0], [800.0, 0.0]])
    assert np.allclose(o, cam.position)
    assert np.allclose(d[0], [0, 0, -1])
    t = np.tan(np.radians(20.0))
    want = np.array([1.0 * t * 800 / 600, t, -1.0])
    assert np.allclose(d[1], want / np.linalg.norm(want))


def test_stroke_half_off_the_mesh_keeps_its_on_mesh_half(cylinder):
    stroke = shapes.stroke_along(side_camera(), [(0, 0.0, 0), (0, 2.0, 0)], n=40)
    bones = project_stroke(cylinder, stroke)
    assert len(bones) == 1
    y = bones[0].points[:, 1]
    assert y.min() == pytest.approx(0.0, abs=0.01)
    assert 1.1 <= y.max() <= 1.2  # the round cap ends at y = 1.2
    assert distance_to_y_axis(bones[0].points).max() < 0.01


def test_stroke_is_split_where_its_rays_miss(two_fingers):
    mesh, fingers = two_fingers
    cam = shapes.camera_looking_at((0, 0.5, 0), parallel_scale=1.0)
    y = fingers[0][0][1] + 0.5
    stroke = shapes.stroke_along(cam, [(-0.3, y, 0.0), (0.3, y, 0.0)], n=60)
    bones = project_stroke(mesh, stroke)  # one piece of mesh: the short miss is not bridged
    assert len(bones) == 2
    assert [b.piece for b in bones] == [0, 1]
    for bone, (a, _) in zip(bones, fingers):
        assert np.all(np.abs(bone.points[:, 0] - a[0]) < 0.09)


def test_stroke_onto_a_separate_limb_is_one_bone_across_a_short_miss():
    """9000's thighs: a limb modelled as its own piece a little behind the body.

    The stroke from the body onto the limb misses the mesh for a few rays
    between them; it stays one bone there, and is split across a long miss.
    """
    from skeletor_core.types import Mesh

    def two_pieces(gap):
        # round ends: the body ends at x = 0, the limb starts at x = gap
        body = shapes.tube([[-0.8, 0.0, 0.0], [-0.15, 0.0, 0.0]], 0.15)
        limb = shapes.tube([[gap + 0.08, 0.0, -0.05], [gap + 0.8, 0.0, -0.05]], 0.08)
        return Mesh(np.vstack([body.vertices, limb.vertices]),
                    np.vstack([body.faces, limb.faces + body.n_vertices]))

    cam = shapes.camera_looking_at((0.2, 0.0, 0.0), parallel_scale=1.2)  # looks along -z
    for gap, pieces in ((0.06, 1), (0.6, 2)):
        stroke = shapes.stroke_along(cam, [(-0.6, 0.0, 0.0), (gap + 0.6, 0.0, 0.0)], n=60)
        bones = project_stroke(two_pieces(gap), stroke)
        assert len(bones) == pieces, gap
        pts = np.vstack([b.points for b in bones])
        assert pts[:, 0].min() < -0.5 and pts[:, 0].max() > gap + 0.5
    thesis = Params(projection=ProjectionParams(max_bridged_miss=0))
    stroke = shapes.stroke_along(cam, [(-0.6, 0.0, 0.0), (0.66, 0.0, 0.0)], n=60)
    assert len(project_stroke(two_pieces(0.06), stroke, thesis)) == 2


def test_one_point_stroke_gives_no_bone(cylinder):
    assert project_stroke(cylinder, Stroke(side_camera(), [[400.0, 300.0]])) == []


def test_repeated_point_stroke_gives_no_bone(cylinder):
    assert project_stroke(cylinder, Stroke(side_camera(), [[400.0, 300.0]] * 5)) == []


def test_stroke_that_misses_gives_no_bone(cylinder):
    stroke = Stroke(side_camera(), [[10.0, 10.0], [60.0, 20.0], [90.0, 40.0]])
    assert project_stroke(cylinder, stroke) == []


def test_camera_looking_away_gives_no_bone(cylinder):
    cam = Camera(position=(0, 0, 10), focal_point=(0, 0, 20), view_up=(0, 1, 0))
    assert project_stroke(cylinder, Stroke(cam, [[300.0, 300.0], [500.0, 300.0]])) == []


def test_limb_in_front_of_body_is_replaced_from_front_layer():
    """Figure 4-3: where the arm lies over the body, the second layer is the body's back."""
    caps = [((-0.8, 0.3, 0.3), (0.8, 0.3, 0.3), 0.1), ((0, -0.5, 0), (0, 0.5, 0), 0.25)]
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.02),
                                   [[-1.0, -0.8, -0.4], [1.0, 0.8, 0.5]], 0.025)
    cam = shapes.camera_looking_at((0, 0, 0))
    stroke = shapes.stroke_along(cam, [(-0.7, 0.3, 0.3), (0.7, 0.3, 0.3)], n=50)
    runs = project_screen_points(mesh, cam, stroke.points)
    assert len(runs) == 1
    run = runs[0]
    over_body = np.abs(run.points[:, 0]) < 0.15
    assert run.replaced[over_body].all() and not run.replaced[np.abs(run.points[:, 0]) > 0.4].any()
    assert run.suitable_distance == pytest.approx(0.2, rel=0.1)
    assert np.all(np.abs(run.points[:, 2] - 0.3) < 0.04)
    assert np.all(run.back_faces[run.replaced] == -1)
    # without the vote the middle of the first two layers sinks into the body
    naive = ProjectionParams(distance_tolerance=1e9)
    sunk = np.vstack([r.points for r in project_screen_points(mesh, cam, stroke.points, naive)])
    assert np.min(sunk[np.abs(sunk[:, 0]) < 0.15, 2]) < 0.15


def test_suitable_distance_vote():
    ds = np.array([0.2, 0.21, 0.19, 0.2, 0.8, 0.82, 0.2])
    assert suitable_distance(ds, 0.2) in (0.2, 0.21, 0.19)
    assert suitable_distance([0.5], 0.2) == 0.5
    assert np.isnan(suitable_distance([], 0.2))
    # the vote is relative: scaling every distance scales the answer
    assert suitable_distance(ds * 7.0, 0.2) == pytest.approx(7.0 * suitable_distance(ds, 0.2))


def test_first_two_layers_merge_coincident_hits():
    ray = np.array([0, 0, 0, 0, 2])
    dist = np.array([1.0, 1.0 + 1e-9, 2.0, 3.0, 5.0])
    face = np.array([10, 11, 12, 13, 14])
    t, f = first_two_layers(3, ray, dist, face, tolerance=1e-6)
    assert np.allclose(t[0], [1.0, 2.0]) and list(f[0]) == [10, 12]
    assert np.isnan(t[1]).all() and list(f[1]) == [-1, -1]
    assert t[2, 0] == 5.0 and np.isnan(t[2, 1])


def test_surface_hits_are_sorted_along_each_ray(two_fingers):
    mesh, fingers = two_fingers
    y = fingers[0][0][1] + 0.4
    o = np.array([[-2.0, y, 0.0], [-2.0, y, 0.01], [-2.0, 5.0, 0.0]])
    d = np.tile([1.0, 0.0, 0.0], (3, 1))
    ray, dist, _ = surface_hits(mesh, o, d)
    assert set(ray.tolist()) == {0, 1}
    for r in (0, 1):
        assert np.all(np.diff(dist[ray == r]) >= 0)
        assert (ray == r).sum() == 4  # in and out of both fingers


def test_surface_hits_checks_shapes(cylinder):
    with pytest.raises(ValueError, match="origins and directions"):
        surface_hits(cylinder, np.zeros((2, 3)), np.ones((3, 3)))


def test_runs_and_breaks():
    hit = np.array([1, 1, 1, 0, 1, 1, 1, 1, 0, 1], bool)
    assert hit_runs(hit, 2) == [(0, 3), (4, 8)]
    breaks = np.zeros(9, bool)
    breaks[5] = True
    assert hit_runs(hit, 2, breaks) == [(0, 3), (4, 6), (6, 8)]
    assert hit_runs(np.zeros(4, bool)) == []
    t = np.array([[1.0, 2.0], [1.5, 2.5], [3.0, 4.0], [3.1, np.nan]])
    assert depth_breaks(t).tolist() == [False, True, False]
    pts = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0.5]], float)
    dirs = np.tile([0.0, 0.0, 1.0], (3, 1))
    assert slope_breaks(pts, dirs, 10.0).tolist() == [False, True]


def test_stroke_stays_on_its_part_behind_an_occluder():
    """A thin rod crossing in front of a tube: the stroke along the tube stays on it."""
    from skeletor_core.sketch.projection import behind_occluders
    from skeletor_core.types import Mesh

    body = shapes.tube([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 0.2)
    rod = shapes.tube([[0.0, -0.6, 0.6], [0.0, 0.6, 0.6]], 0.06)
    mesh = Mesh(np.vstack([body.vertices, rod.vertices]),
                np.vstack([body.faces, rod.faces + body.n_vertices]))
    assert mesh.n_components == 2
    cam = shapes.camera_looking_at((0, 0, 0))  # looks along -z, the rod in front
    stroke = shapes.stroke_along(cam, [(-0.7, 0.0, 0.0), (0.7, 0.0, 0.0)], n=60)
    runs = project_screen_points(mesh, cam, stroke.points)
    assert len(runs) == 1
    assert np.all(np.abs(runs[0].points[:, 2]) < 0.03)
    assert len(runs[0].points) == len(resample(stroke.points, 3.0))
    # a stroke along the rod (the part in front) is not pushed behind it
    rod = shapes.stroke_along(cam, [(0.0, -0.5, 0.6), (0.0, 0.5, 0.6)], n=60)
    runs = project_screen_points(mesh, cam, rod.points)
    assert np.all(np.abs(np.vstack([r.points for r in runs])[:, 2] - 0.6) < 0.03)
    # the choice of layer pairs on its own: the middle rays' first pair lies in front
    layers = np.array([[1.0, 2.0, np.nan, np.nan], [1.0, 2.0, np.nan, np.nan],
                       [0.2, 0.4, 1.0, 2.0], [0.2, 0.4, 1.0, 2.0],
                       [1.0, 2.0, np.nan, np.nan], [1.0, 2.0, np.nan, np.nan],
                       [1.0, 2.0, np.nan, np.nan]])
    assert behind_occluders(layers).tolist() == [0, 0, 1, 1, 0, 0, 0]
    # a stroke that steps onto a part behind keeps its first layers there
    behind = layers.copy()
    behind[2:4, :2] = [3.0, 4.0]
    assert behind_occluders(behind).tolist() == [0] * 7


def test_stroke_along_a_body_is_not_drawn_up_a_flap_split_off_its_front():
    """8184's dress: the body's front splits off a flap that ends while the stroke goes on.

    Where the flap is free, the first two layers are the flap's; the bar's axis
    lies behind it and goes on past the flap's end.  The front-layer rule put
    the stroke's end on the flap (0.2 off the axis); the stroke now stays on
    the bar and reaches its drawn end.
    """
    mesh = shapes.bar_with_flap(flap_to=0.55, flap_rise=1.0)
    cam = shapes.camera_looking_at((0.5, 0.0, 0.0), parallel_scale=0.6)  # looks along -z
    stroke = shapes.stroke_along(cam, [(0.02, 0.0, 0.0), (0.98, 0.0, 0.0)], n=40)
    for layer_pairs, ok in (("behind_occluders", False), ("continuous", True)):
        runs = project_screen_points(mesh, cam, stroke.points,
                                     ProjectionParams(layer_pairs=layer_pairs))
        pts = np.vstack([r.points for r in runs])
        on_bar = np.linalg.norm(pts[:, 1:], axis=1).max() < 0.02
        assert (on_bar and pts[:, 0].max() > 0.95) == ok, layer_pairs


def test_stroke_up_a_head_from_under_its_chin_starts_on_its_path_not_in_the_chin():
    """8184's head stroke starts under the chin, which overhangs the neck.

    The first rays' two layers are the chin's thin edge; the neck the rest of
    the stroke runs through goes on behind it, past a gap.  The middle of the
    chin's layers put the stroke's start 0.06 in front of its next point (and
    the head bone's end joint there: 8184 careful J2J 1.94 against a floor of
    1.24).  Those rays now take the span from the chin's front to the neck's
    back, and the stroke runs on without a step in depth.
    """
    mesh = shapes.head_over_neck(resolution=0.015)
    cam = shapes.camera_looking_at((0.0, 0.45, 0.0), parallel_scale=0.6)  # looks along -z
    stroke = shapes.stroke_along(cam, [(0.0, 0.255, 0.0), (0.0, 0.68, 0.0)], n=40)
    for on in (False, True):
        runs = project_screen_points(mesh, cam, stroke.points, ProjectionParams(flap_ends=on))
        assert len(runs) == 1
        z = runs[0].points[:, 2]
        assert (np.abs(np.diff(z)).max() < 0.015) == on
        assert (z[0] < -0.07) == on  # behind the chin's middle (z = 0), toward the neck
        if not on:
            assert abs(z[0]) < 0.01


def test_a_limb_merged_with_a_part_behind_it_up_to_its_tip_keeps_its_own_depth():
    """11814's fins seen at a slant: each ray through their root runs through both.

    The near limb is free, and thin, only at the stroke's tip; the vote of
    4.2.2 elected the merged rays' depth, so their middles drifted back past
    the near limb's skin (up to 0.2 behind its axis here), and the fin's
    reference bone ran between the two fins.  They now lie on the line from
    the stroke's start in the ball to the tip's middle, and take the tip's
    thickness; drawn either way round.
    """
    mesh = shapes.limbs_merged_at_root(resolution=0.02)
    tip = np.array([0.9, -0.7, 0.0])
    cam = shapes.camera_looking_at((0.3, -0.3, 0.0), parallel_scale=0.8)
    for path in ([(0.0, 0.0, 0.0), tip], [tip, (0.0, 0.0, 0.0)]):
        stroke = shapes.stroke_along(cam, path, n=40)
        for behind, on_limb in ((0.0, False), (2.0, True)):
            runs = project_screen_points(mesh, cam, stroke.points,
                                         ProjectionParams(merged_tip_behind=behind))
            assert len(runs) == 1
            pts, d = runs[0].points, runs[0].layer_distance
            along = pts[:, :2] @ tip[:2] / (tip[:2] @ tip[:2])
            merged = (along > 0.3) & (along < 0.75)
            assert merged.sum() >= 10
            assert (np.abs(pts[merged, 2]).max() < 0.02) == on_limb, (path[0], behind)
            assert (d[merged].max() < 0.18) == on_limb
            # the ball's middle, where the stroke starts or ends, stays
            assert np.abs(pts[np.argmin(along), 2]) < 0.01
    # the rule on its own: the tip meets the limb (0.1), a gap and a part 0.3 thick,
    # and the merged ray beside it spans both
    ds = np.array([0.6, 0.55, 0.5, 0.45, 0.42, 0.42, 0.1, 0.1, 0.1])
    t1 = np.ones(9)
    t2 = t1 + ds
    layers = np.full((9, 4), np.nan)
    layers[:, 0], layers[:, 1] = t1, t2
    layers[6:, 2:] = [1.12, 1.42]
    t_mid = 0.5 * (t1 + t2)
    depth, d_tip = merged_tip(ds, t1, t2, t_mid, layers, np.zeros(9, np.int64), 0.45,
                              np.zeros(9, bool), 0.2, 2, 2.0)
    assert d_tip == 0.1 and np.isnan(depth[[0, 6, 7, 8]]).all()
    # the line from the first ray's middle (1.3) to the tip's (1.05), clamped into
    # the spans
    assert np.allclose(depth[1:6], 1.3 - 0.25 * np.arange(1, 6) / 6)
    for change in ("sliver", "sleeve", "no merge", "off"):
        lay, behind = layers.copy(), 2.0
        if change == "sliver":  # a fold of skin behind the tip, thinner than it
            lay[6:, 2:] = [1.38, 1.42]
        elif change == "sleeve":  # a sleeve (the tip) over the limb the stroke follows
            lay[6:, 2:] = [1.27, 1.42]
        elif change == "no merge":  # the merged ray's back is not the part's
            lay[6:, 2:] = [1.2, 1.6]
        else:
            behind = 0.0
        assert np.isnan(merged_tip(ds, t1, t2, t_mid, lay, np.zeros(9, np.int64), 0.45,
                                   np.zeros(9, bool), 0.2, 2, behind)[0]).all(), change


def test_a_stroke_from_inside_a_body_out_along_a_limb_keeps_the_bodys_middle():
    """8184's arms stroked from the hips: the torso's rays lie in its middle.

    The vote of 4.2.2 elects the arm's thickness and Figure 4-4 re-placed
    the torso's rays from their front layer, into the torso's front skin
    (z 0.24 here against a middle of 0): the arm's bone started in front of
    the body.  The arm leaves the torso's side in the middle of its depth,
    its span inside the torso's with the front and the back stepping in
    alike, so the torso's rays keep their middles.  An arm flush with the
    torso's front (Figure 4-4's limb in front of a merged body) is still
    re-placed.
    """
    cam = shapes.camera_looking_at((0.5, 0.5, 0.0), parallel_scale=1.0)
    for arm_z, kept in ((0.0, True), (0.015, False)):
        mesh = shapes.torso_with_thin_arm(arm_z=arm_z)
        stroke = shapes.stroke_along(cam, [(0.0, 0.3, arm_z), (0.15, 0.95, arm_z),
                                           (1.15, 0.95, arm_z)], n=60)
        for balance in (0.0, 0.6):
            runs = project_screen_points(mesh, cam, stroke.points,
                                         ProjectionParams(middle_end_balance=balance))
            assert len(runs) == 1
            pts, rep = runs[0].points, runs[0].replaced
            torso = pts[:, 0] < 0.1
            assert torso.sum() >= 20
            middle = bool(balance) and kept
            assert (np.abs(pts[torso, 2]).max() < 0.02) == middle, (arm_z, balance)
            assert rep[torso].all() != middle
            if not middle:  # the front skin, plus half the arm's thickness
                assert pts[torso, 2].min() > 0.15
            # the torso's back seeds nothing: only the arm's own rays do
            assert (runs[0].back_faces[torso] == -1).all()
            assert np.abs(pts[pts[:, 0] > 0.4, 2] - arm_z).max() < 0.01
    # the rule on its own: at the block's edge the front steps in by 0.02 and the back
    # by 0.03 (a limb from the body's middle), or by nothing and 0.05 (Figure 4-4)
    t1 = np.array([1.0, 1.0, 1.0, 1.02, 1.02, 1.02, 1.02])
    t2 = np.array([1.6, 1.6, 1.17, 1.14, 1.14, 1.14, 1.14])
    rep = np.array([True, True, True, False, False, False, False])
    thick = ProjectionParams().middle_end_thickness
    assert (middle_ends(t1, t2, rep, 0.6, thick) == rep).all()
    assert (middle_ends(t1[::-1], t2[::-1], rep[::-1], 0.6, thick) == rep[::-1]).all()
    assert not middle_ends(t1, t2, rep, 0.0).any()
    t1[3:] = 1.0
    assert not middle_ends(t1, t2, rep, 0.6).any()
    t1[3:], t2[3:] = 1.03, 1.17  # a far limb: its back continues the block's
    assert not middle_ends(t1, t2, rep, 0.6).any()
    assert not middle_ends(t1, t2, np.ones(7, bool), 0.6).any()  # no edge
    # a part tapering toward one end (9000's upper leg from the crotch): its span grows
    # by steps small and alike; the vote elects the thin end and re-places most of the
    # run, which is the part the stroke follows, not a body before a limb
    t1, t2 = 1.0 - 0.01 * np.arange(7.0), 1.02 + 0.01 * np.arange(7.0)
    rep = np.arange(7) >= 3
    assert not middle_ends(t1, t2, rep, 0.6).any()
    assert (middle_ends(t1, t2, np.arange(7) >= 4, 0.6) == (np.arange(7) >= 4)).all()
    # ... and its thick end is under twice its thin end: no body far thicker than the limb
    assert not middle_ends(t1, t2, np.arange(7) >= 4, 0.6, thick).any()


def test_an_arm_stroked_from_the_shoulder_lies_on_its_axis_with_middle_ends_on():
    """The usual arm stroke, from the torso's edge out to the wrist, is left alone.

    :func:`middle_ends` was made for arms stroked from the hips; a user
    mostly starts at the shoulder, just inside the torso's side wall
    (``x = 0.25``).  Over the arm every point lies within half the arm's
    radius of its axis, with the rule on exactly as with it off.  The
    torso's rim before the wall is re-placed by Figure 4-4 either way.  The
    arm's front skin, where a point pushed out by a wrong depth would land,
    lies a whole radius off the axis: the bound would catch it.
    """
    radius = 0.06
    mesh = shapes.torso_with_thin_arm(arm_radius=radius)
    cam = shapes.camera_looking_at((0.5, 0.5, 0.0), parallel_scale=1.0)
    stroke = shapes.stroke_along(cam, [(0.22, 0.95, 0.0), (1.1, 0.95, 0.0)], n=40)

    def radii(pts):  # distance from the arm's axis (y = 0.95, z = 0), in its radii
        return np.hypot(pts[:, 1] - 0.95, pts[:, 2]) / radius

    on, off = (project_screen_points(mesh, cam, stroke.points,
                                     ProjectionParams(middle_end_balance=b))
               for b in (ProjectionParams().middle_end_balance, 0.0))
    assert len(on) == len(off) == 1
    pts = on[0].points
    np.testing.assert_array_equal(pts, off[0].points)
    arm = pts[:, 0] >= 0.25
    assert arm.sum() >= 100 and not on[0].replaced[arm].any()
    assert radii(pts[arm]).max() < 0.5, radii(pts[arm]).max()
    skin = pts[arm] + 0.5 * on[0].layer_distance[arm, None] * np.array([0.0, 0.0, 1.0])
    assert radii(skin).min() > 0.9


def test_flap_ends_takes_an_overhang_that_closes_toward_the_end_only():
    body = [[0.0, 1.0, np.nan, np.nan]] * 5
    pair = np.zeros(7, dtype=np.int64)
    # the overhang's edge thins outward (0.3, 0.2) in front of the body's back (1.0)
    chin = np.array(body + [[0.0, 0.3, 0.5, 1.0], [0.0, 0.2, 0.6, 1.0]])
    assert flap_ends(chin, pair, 1.0, 0.2).tolist() == [1] * 5 + [3, 3]
    assert flap_ends(chin[::-1], pair, 1.0, 0.2).tolist() == [3, 3] + [1] * 5
    # a limb leaving the body it lay on keeps its thickness: it keeps its pair
    fin = np.array(body + [[0.0, 0.3, 0.35, 1.0], [0.0, 0.3, 0.5, 1.0]])
    assert flap_ends(fin, pair, 1.0, 0.2).tolist() == [1] * 7
    # one ray is no edge; nor a layer behind that does not continue the body's back
    assert flap_ends(chin[1:6], pair[:5], 1.0, 0.2).tolist() == [1] * 5
    off = chin.copy()
    off[5:, 3] = 0.7
    assert flap_ends(off, pair, 1.0, 0.2).tolist() == [1] * 7
    # the vote's own distance is no end stretch, and a thin part over as many rays as a
    # jump in depth is worth is the part drawn
    assert flap_ends(chin, pair, 0.3, 0.2).tolist() == [1] * 7
    assert flap_ends(chin, pair, 1.0, 0.2, 3.0).tolist() == [1] * 5 + [3, 3]
    assert flap_ends(chin, pair, 1.0, 0.2, 2.0).tolist() == [1] * 7


def test_stroke_along_a_midline_part_seen_from_the_side_stays_on_its_mirror_plane():
    """11814's fish seen from the side: the jaws are a thin minority of the stroke's rays.

    The at-most-mean vote lets the two prongs' thin layer distance win, and
    4.2.2 then re-placed every ray through the bar from its front layer, onto
    one side of the bar (z = 0.06).  Those rays' two layers mirror each other
    across the mesh's plane z = 0, and they are most of the stroke's: they
    keep their midpoints, on the plane.
    """
    mesh = shapes.forked_bar(fork_at=0.7)
    cam = shapes.camera_looking_at((0.5, 0.0, 0.0), parallel_scale=0.6)  # looks along -z
    stroke = shapes.stroke_along(cam, [(0.02, 0.0, 0.0), (0.97, 0.0, 0.0)], n=40)
    # off; on; on, but asking for every ray mirrored (the prongs' are not): a run
    # mostly off the midline, as a leg's seen from the side, is re-placed as before
    for tol, fraction, on_plane in ((0.0, 0.7, False), (0.2, 0.7, True), (0.2, 1.0, False)):
        params = Params(projection=ProjectionParams(mirror_midline_tolerance=tol,
                                                    mirror_midline_fraction=fraction))
        pts = np.vstack([b.points for b in project_stroke(mesh, stroke, params)])
        bar = pts[pts[:, 0] < 0.6]
        assert len(bar) > 10
        assert (np.abs(bar[:, 2]).max() < 0.01) == on_plane, (tol, fraction)
        if not on_plane:
            assert np.all(bar[:, 2] > 0.04)  # the old answer: on the near side
    # the rule itself: a span and its mirror image; a span on one side of the plane
    plane = find_symmetry_plane(mesh)
    front = np.array([[0.3, 0.0, 0.1], [0.8, 0.0, 0.095], [0.3, 0.0, np.nan]])
    back = np.array([[0.3, 0.0, -0.1], [0.8, 0.0, 0.025], [0.3, 0.0, -0.1]])
    assert mirror_midline(front, back, plane, 0.2).tolist() == [True, False, False]



def test_stroke_along_a_midline_part_past_where_it_forks_ends_on_its_mirror_plane():
    """11814's head seen from the side splits into two lobes, one each side of the plane.

    Past the bar's end the rays meet one prong's two layers, a gap on the plane
    and the other prong's: the first two layers are the near prong alone, and
    the stroke's end went onto it (z = 0.06), off the plane, so the head's end
    joint sat in one lobe.  The run along the midline ends where the bar does,
    on the plane.
    """
    mesh = shapes.forked_bar(fork_at=0.7)
    cam = shapes.camera_looking_at((0.5, 0.0, 0.0), parallel_scale=0.6)  # looks along -z
    for end in (0.97, 0.9):
        stroke = shapes.stroke_along(cam, [(0.02, 0.0, 0.0), (end, 0.0, 0.0)], n=40)
        pts = np.vstack([b.points for b in project_stroke(mesh, stroke)])
        assert np.abs(pts[:, 2]).max() < 0.01, end
        # the bar's cap ends at x = 0.85; the prongs go on to x = 1
        assert 0.8 < pts[:, 0].max() < 0.86, end
    # the rule itself: a front layer and the exit behind that is its mirror image
    plane = find_symmetry_plane(mesh)
    origins = np.array([[0.9, 0.0, 1.0]] * 3)
    directions = np.array([[0.0, 0.0, -1.0]] * 3)
    nan = np.nan
    layers = 1.0 - np.array([[0.095, 0.025, -0.025, -0.095],      # two prongs: exit 3
                             [0.095, 0.025, -0.025, -0.06],       # not mirrored
                             [0.095, -0.095, nan, nan]])         # one body: none
    pair = np.zeros(3, dtype=np.int64)
    assert mirror_straddle(layers, pair, origins, directions, plane, 0.2).tolist() == [3, -1, -1]



def test_stroke_along_a_midline_part_over_its_eyes_reaches_its_end():
    """A shell inside the part is no fork: review26's eyes in a head.

    Over the eyes the rays straddle (the skin's far side mirrors its front), as
    past a fork; but the plane between them is inside the head, so the run's end
    there is kept, on the plane, and the stroke reaches where the user stopped
    (it was cut back to the eye's far edge, 0.671 and 0.789).
    """
    cam = shapes.camera_looking_at((0.45, 0.0, 0.0), parallel_scale=0.6)  # looks along -z
    for eye_x in (0.7, 0.82):
        mesh = shapes.head_with_eyes(eye_x=eye_x)
        stroke = shapes.stroke_along(cam, [(0.02, 0.0, 0.0), (eye_x, 0.0, 0.0)], n=40)
        pts = np.vstack([b.points for b in project_stroke(mesh, stroke)])
        assert np.abs(pts[:, 2]).max() < 0.01, eye_x
        assert pts[:, 0].max() == pytest.approx(eye_x, abs=0.01), eye_x


def test_stroke_through_a_body_onto_a_fin_seen_end_on_takes_the_fins_depth():
    """11814's pectoral fins drawn seen from the tail: the rays run along the fish.

    Only the fin's tip is free of the body; the other rays' middles lay
    anywhere along the body's length (z from -0.14 to 0.12 here, the fin at
    0.1).  They now take the tip's depth, clamped into their spans.
    """
    mesh = shapes.wedge_with_fin(fin_depth=0.1, resolution=0.02)
    cam = shapes.camera_looking_at((0.0, 0.0, 0.0), direction=(0, 0, 1), parallel_scale=0.6)
    stroke = shapes.stroke_along(cam, [(-0.28, 0.0, 0.0), (0.38, 0.0, 0.0)], n=40)
    for depth, on_fin in ((0.0, False), (2.0, True)):
        runs = project_screen_points(mesh, cam, stroke.points,
                                     ProjectionParams(end_on_tip_depth=depth))
        pts = np.vstack([r.points for r in runs])
        assert pts[:, 0].min() < -0.25 and pts[:, 0].max() > 0.35
        assert (np.abs(pts[:, 2] - 0.1).max() < 0.01) == on_fin, depth
    # the rays moved to the fin's depth take its thickness (0.06), not the body's
    # length, for the clustering's "inside the same limb" (4.4)
    for r in runs:
        assert r.layer_distance.max() < 0.08
    # the rule on its own: a thin tip after a jump, its middle 4 of its thicknesses
    # behind the others' front layer, inside their spans
    ds = np.array([0.6, 0.58, 0.56, 0.54, 0.52, 0.5, 0.1, 0.1, 0.1])
    t1 = np.array([1.0] * 6 + [1.35] * 3)
    t, d = end_on_tip(ds, t1, t1 + ds, 0.5, np.zeros(9, bool), 0.2, 2, 2.0, 0.5)
    assert np.allclose(t[:6], 1.4) and np.isnan(t[6:]).all() and d == 0.1
    # a limb in front of a merged body (Figure 4-4): its middle half its thickness
    # behind the front, as re-placement would put the others: left alone
    t1[6:] = 1.0
    assert np.isnan(end_on_tip(ds, t1, t1 + ds, 0.5, np.zeros(9, bool), 0.2, 2, 2.0,
                               0.5)[0]).all()
    # a thin sheet grazed behind a limb's end: its depth is outside the others' spans
    ds[:6], t1[6:] = 0.2, 1.3
    assert np.isnan(end_on_tip(ds, t1, t1 + ds, 0.25, np.zeros(9, bool), 0.2, 2, 2.0,
                               0.5)[0]).all()


def test_stroke_from_a_chest_onto_a_wing_behind_it_starts_inside_the_chest():
    """9000's wings drawn from the chest: the chest's rays keep their middles.

    The wing is a sheet behind the body; the vote picks its thickness (0.03),
    and 4.2.2 re-placed the chest's rays from their front layer, into the
    chest's front skin (z 0.285 at the stroke's start here, the middle being
    0.135): the stroke's first piece dived from there onto the wing.  A round
    limb behind the body (a far leg whose root hides behind a chest) keeps
    the re-placement.
    """
    cam = side_camera(parallel_scale=0.6)
    stroke = shapes.stroke_along(cam, [(0.0, 0.0, 0.5), (0.65, 0.0, 0.5)], n=40)
    for round_limb in (False, True):
        mesh = shapes.body_before_sheet(round_limb=round_limb)
        for flat, inside in ((0.0, False), (5.0, not round_limb)):
            runs = project_screen_points(mesh, cam, stroke.points,
                                         ProjectionParams(sheet_flatness=flat))
            assert len(runs) == 1
            pts, rep = runs[0].points, runs[0].replaced
            chest = pts[:, 0] < 0.08
            assert chest.sum() >= 8 and pts[0, 0] < 0.01
            # the middle between the chest's front (0.3 - 2 x) and the part's back
            middle = 0.5 * (0.3 - 2.0 * pts[chest, 0] - 0.03)
            assert (np.abs(pts[chest, 2] - middle).max() < 0.02) == inside, (round_limb, flat)
            assert rep[chest].all() != inside
            assert np.abs(pts[pts[:, 0] > 0.25, 2] + 0.015).max() < 0.01
    # 9000's chest seam: the stroke's first ray meets a sliver of skin over the body's
    # front first (its two layers 0.006 apart); it joins the body's rays, its span
    # closed by the layer that continues theirs, instead of starting the stroke 0.15
    # before them
    mesh = shapes.ridge_with_seam(seam_to=0.003)
    for flat in (0.0, 5.0):
        runs = project_screen_points(mesh, cam, stroke.points,
                                     ProjectionParams(sheet_flatness=flat))
        pts = np.vstack([r.points for r in runs])
        assert pts[0, 0] < 0.002 and runs[0].layer_distance[0] > 0 and len(runs) == 1
        if flat:
            assert abs(pts[0, 2] - 0.153) < 0.01 and runs[0].layer_distance[0] > 0.3
            assert np.abs(np.diff(pts[:, 2])).max() < 0.025
        else:
            assert pts[0, 2] > 0.3
    # the lead is its own parameter: 0 lets no ray join (nor a block start past the
    # seam), and min_points (the shortest run kept) does not widen it
    for kw, joined in ((dict(sheet_lead_rays=0), False), (dict(min_points=10), True)):
        runs = project_screen_points(mesh, cam, stroke.points,
                                     ProjectionParams(sheet_flatness=5.0, **kw))
        assert (abs(runs[0].points[0, 2] - 0.153) < 0.01) == joined, kw
    # the rule on its own: the end block's fronts lie before the rest, their backs not
    # behind it (a body in front of the part), or the other way (Figure 4-4: a limb in
    # front of a merged body)
    t1 = np.array([0.0, 0.01, 0.02, 0.3, 0.3, 0.3, 0.3])
    t2 = np.array([0.33, 0.33, 0.33, 0.33, 0.33, 0.33, 0.33])
    rep = np.array([True] * 3 + [False] * 4)
    assert (body_before_sheet(t1, t2, rep) == rep).all()
    # the block must be the smaller share of the run: the part is what the stroke follows
    assert not body_before_sheet(t1, t2, np.array([True] * 4 + [False] * 3)).any()
    t1[:] = 0.0
    t2[:4] = 0.6
    assert not body_before_sheet(t1, np.where(rep, 0.6, 0.03), rep).any()
    # a block that starts further in than max_lead, or a wholly re-placed run
    rep2 = np.array([False] * 3 + [True] * 2 + [False] * 3)
    t1, t2 = np.where(rep2, 0.0, 0.3), np.full(8, 0.33)
    assert not body_before_sheet(t1, t2, rep2, max_lead=2).any()
    assert body_before_sheet(t1, t2, rep2, max_lead=3)[rep2].all()
    assert not body_before_sheet(t1, t2, np.ones(8, bool)).any()


def test_continuing_pairs_looks_behind_occluders_and_flaps_only():
    nan = np.nan
    body, front = [1.0, 2.0, nan, nan], [0.2, 0.4, 1.0, 2.0]
    # an occluder in front of the middle rays: two jumps spared
    layers = np.array([body] * 3 + [front] * 2 + [body] * 5)
    assert continuing_pairs(layers, 3.0).tolist() == [0, 0, 0, 1, 1, 0, 0, 0, 0, 0]
    # a flap split off the front of a merged span and ending: one jump spared
    merged, flap = [0.2, 2.0, nan, nan], [0.2, 0.5, 1.0, 2.0]
    layers = np.array([merged] * 6 + [flap] * 2 + [body] * 2)
    assert continuing_pairs(layers, 3.0).tolist() == [0] * 6 + [1, 1] + [0] * 2
    # the same part in front drawn over for longer than a jump's cost is the part drawn
    layers = np.array([merged] * 2 + [flap] * 6 + [body] * 2)
    assert continuing_pairs(layers, 3.0).tolist() == [0] * 10
    # a single ray grazing an inner sheet stays on its front pair
    layers = np.array([body] * 4 + [[1.0, 1.01, 1.02, 2.0]] + [[1.03, 2.0, nan, nan]] * 4)
    assert continuing_pairs(layers, 3.0).tolist() == [0] * 9
    # misses split the stroke: each side is chosen on its own
    layers = np.array([front] * 3 + [[nan] * 4] + [body] * 3)
    assert continuing_pairs(layers, 3.0).tolist() == [0] * 7


def _path_cost(path, lo, hi, valid, bc):
    """What :func:`continuing_pairs` minimises over a path of pairs: 1 a hidden ray (its
    pair not the first, and 1e-9 a pair further back), ``bc`` a jump between neighbours
    whose spans do not overlap, nothing across a miss."""
    total = 0.0
    for i, c in enumerate(path):
        if c == 0 and not valid[i, 0]:  # a miss: its (empty) first pair
            continue
        total += (c > 0) + 1e-9 * c if valid[i, c] else np.inf
        if i and valid[i - 1, 0] and valid[i, 0]:
            b = path[i - 1]
            total += bc if (lo[i, c] > hi[i - 1, b] or lo[i - 1, b] > hi[i, c]) else 0.0
    return total


def test_continuing_pairs_is_the_cheapest_path(rng):
    """On small random strokes the pairs chosen cost what the cheapest of all paths costs."""
    import itertools

    for _ in range(150):
        n, m = int(rng.integers(2, 7)), int(rng.integers(2, 4))
        layers = np.sort(rng.random((n, 2 * m)) * 3, axis=1)
        layers[rng.random((n, 2 * m)) < 0.15] = np.nan
        layers[:, 0] = np.where(rng.random(n) < 0.1, np.nan, layers[:, 0])
        bc = float(rng.choice([0.5, 1.5, 4.0]))
        lo, hi = layers[:, 0::2], np.where(np.isnan(layers[:, 1::2]), np.inf, layers[:, 1::2])
        valid = ~np.isnan(lo)
        best = min(_path_cost(p, lo, hi, valid, bc)
                   for p in itertools.product(range(m), repeat=n))
        got = continuing_pairs(layers, bc, min_points=1)
        assert _path_cost(got.tolist(), lo, hi, valid, bc) == pytest.approx(best, abs=1e-12)


@pytest.fixture(scope="module")
def arm_before_body():
    """A thin arm (radius 0.08, along x, x in [0.1, 1]) in front of a body (radius 0.25).

    The arm joins the body by a strut away from the line y = 0 (so the mesh is one piece).
    """
    caps = [((0.1, 0.0, 0.5), (1.0, 0.0, 0.5), 0.08), ((0.0, -0.6, 0.0), (0.0, 0.6, 0.0), 0.25),
            ((1.0, 0.0, 0.5), (1.0, -0.45, 0.5), 0.05), ((1.0, -0.45, 0.5), (0.1, -0.45, 0.0), 0.05)]
    return shapes.implicit_surface(shapes.capsules_sdf(caps, 0.0),
                                   [[-0.4, -0.9, -0.4], [1.2, 0.9, 0.7]], 0.02)


def test_stroke_overshooting_onto_a_part_behind_keeps_only_its_own_part(arm_before_body):
    mesh = arm_before_body
    cam = shapes.camera_looking_at((0.4, 0.0, 0.0))
    # along the arm and on past its end (x = 0.02) over the body behind
    stroke = shapes.stroke_along(cam, [(0.95, 0.0, 0.5), (-0.2, 0.0, 0.5)], n=60)
    bones = project_stroke(mesh, stroke)
    assert len(bones) == 1
    pts = bones[0].points
    assert np.all(np.abs(pts[:, 2] - 0.5) < 0.05) and pts[:, 0].min() > 0.0
    # no seed on the body
    assert np.all(mesh.face_centroids[bones[0].seed_faces][:, 2] > 0.35)
    # with "split" the overshoot becomes a bone of its own, inside the body
    split = Params(projection=ProjectionParams(surface_jumps="split"))
    bones = project_stroke(mesh, stroke, split)
    assert len(bones) == 2 and np.all(np.abs(bones[1].points[:, 2]) < 0.05)


def test_stroke_from_a_head_onto_an_ear_card_in_front_keeps_the_ear():
    """9000's ears: cards in front of the head, the stroke drawn from the head onto one.

    The head piece of the stroke holds more rays, so the largest-piece rule
    kept it and dropped the ear the user drew.  The last piece lies nearer
    the eye, over the head, and holds over 0.3 as many rays: it is the bone now.
    """
    caps = [((0.0, 0.0, 0.0), (0.9, 0.0, 0.0), 0.1),  # the head
            ((0.55, 0.0, 0.25), (0.85, 0.0, 0.25), 0.03),  # the ear, in front of it
            ((0.55, 0.0, 0.05), (0.55, 0.0, 0.25), 0.03)]  # its root
    mesh = shapes.implicit_surface(shapes.capsules_sdf(caps, 0.0),
                                   [[-0.15, -0.15, -0.15], [1.05, 0.15, 0.35]], 0.02,
                                   smooth_iterations=0)
    cam = shapes.camera_looking_at((0.45, 0.0, 0.0), parallel_scale=0.6)  # looks along -z
    path = [(0.05, 0.0, 0.0), (0.83, 0.0, 0.0)]
    # drawn from the head onto the ear, and from the ear's tip onto the head
    for drawn in (path, path[::-1]):
        stroke = shapes.stroke_along(cam, drawn, n=40)
        for fraction, on_ear in ((0.0, False), (0.3, True)):
            runs = project_screen_points(mesh, cam, stroke.points,
                                         ProjectionParams(end_in_front_fraction=fraction))
            pts = np.vstack([r.points for r in runs])
            if on_ear:
                assert pts[:, 0].min() > 0.5 and pts[:, 0].max() > 0.8
                assert np.all(np.abs(pts[pts[:, 0] > 0.6, 2] - 0.25) < 0.01)
            else:
                assert pts[:, 0].max() < 0.55 and np.all(np.abs(pts[:, 2]) < 0.01)
    # an overshoot onto a part behind is still dropped (see the test below, and
    # test_stroke_overshooting_onto_a_part_behind_keeps_only_its_own_part)
    n = 20
    t = np.column_stack([np.full(n, 5.0), np.full(n, 6.0)])
    t[14:] = [9.0, 9.5]
    directions = np.tile([0.0, 0.0, -1.0], (n, 1))
    front = np.column_stack([np.arange(n) * 0.01, np.zeros(n), -t[:, 0]])
    over = np.zeros(n, dtype=bool)
    head, ear = [True] * 14 + [False] * 6, [False] * 14 + [True] * 6
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == head
    # an end piece in front of the main one, lying over more of the mesh: kept
    t[14:] = [1.0, 1.5]
    front = np.column_stack([np.arange(n) * 0.01, np.zeros(n), -t[:, 0]])
    over[14:] = True
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == ear
    assert main_surface(t, front, directions, 10.0, 0.0, 1, over).tolist() == head
    # ... but not one that sticks out past the main part's end (an overshoot onto a
    # part in front: the armadillo's head stroke run on onto its ear)
    over[14:] = False
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == head
    # the same rays in the other order: the first piece is judged the same way
    over[14:] = True
    rev = slice(None, None, -1)
    assert main_surface(t[rev], front[rev], directions, 10.0, 0.3, 1,
                        over[rev]).tolist() == ear[::-1]
    over[14:] = False
    assert main_surface(t[rev], front[rev], directions, 10.0, 0.3, 1,
                        over[rev]).tolist() == head[::-1]
    # seen from behind, the stroke from the head (in front, over the ear) onto the ear:
    # the head is no card on the ear (it is the thicker), the ear is kept
    t[:6], t[6:] = [1.0, 2.0], [5.0, 5.1]
    front = np.column_stack([np.arange(n) * 0.01, np.zeros(n), -t[:, 0]])
    over[:] = False
    over[:6] = True
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == (
        [False] * 6 + [True] * 14)
    t[:6] = [1.0, 1.05]  # a card it would be
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == (
        [True] * 6 + [False] * 14)
    # a grazing ray of the main piece with no second layer is no evidence: the card
    # is still judged thinner, drawn either way
    t[10, 1] = np.nan
    assert main_surface(t, front, directions, 10.0, 0.3, 1, over).tolist() == (
        [True] * 6 + [False] * 14)
    assert main_surface(t[rev], front[rev], directions, 10.0, 0.3, 1,
                        over[rev]).tolist() == ([True] * 6 + [False] * 14)[::-1]


def test_main_surface_keeps_a_stroke_crossing_behind_an_occluder():
    # rays 0-9 and 14-19 on one surface (depth 5), rays 10-13 on an occluder in front
    n = 20
    t = np.column_stack([np.full(n, 5.0), np.full(n, 6.0)])
    t[10:14] = [1.0, 1.5]
    directions = np.tile([0.0, 0.0, -1.0], (n, 1))
    front = np.column_stack([np.arange(n) * 0.01, np.zeros(n), -t[:, 0]])
    keep = main_surface(t, front, directions, 10.0)
    assert keep.tolist() == [True] * 10 + [False] * 4 + [True] * 6
    # an overshoot onto a part behind the end of the stroke
    t[10:14] = [5.0, 6.0]
    t[16:] = [9.0, 9.5]
    front = np.column_stack([np.arange(n) * 0.01, np.zeros(n), -t[:, 0]])
    assert main_surface(t, front, directions, 10.0).tolist() == [True] * 16 + [False] * 4


def test_suitable_distance_is_not_the_body_behind_a_limb():
    # an arm lying over a torso for a third of its stroke: the torso's long distances
    # are the tighter cluster, but they are the ones the back layer ran on through
    arm = np.tile([0.012, 0.02, 0.03], 6)  # a thin limb's distances vary more, relatively
    torso = np.linspace(0.69, 0.71, 10)
    ds = np.concatenate([torso, arm])
    assert suitable_distance(ds, 0.2, at_most_mean=False) > 0.6
    assert suitable_distance(ds, 0.2) < 0.04


def test_only_points_past_a_jump_of_the_layer_distance_are_replaced():
    taper = np.linspace(0.3, 0.07, 66)  # a leg thickening toward the hip
    d_s = suitable_distance(taper, 0.2)
    assert gradual_from_suitable(taper, d_s, 0.2).all()
    jump = np.concatenate([np.full(10, 0.7), np.linspace(0.02, 0.03, 18)])
    ok = gradual_from_suitable(jump, suitable_distance(jump, 0.2), 0.2)
    assert ok.tolist() == [False] * 10 + [True] * 18
    assert not gradual_from_suitable([0.1, np.nan, 0.1], 0.1, 0.2)[1]


def test_a_long_stroke_sampled_inside_the_screen_box_is_not_bridged_off_the_mesh():
    # down one cylinder, far off the mesh and back down another: with few rays the
    # stroke is sampled only inside the mesh's screen box, and the trip off the mesh
    # between the two runs must not read as a short miss
    import dataclasses

    from skeletor_core.types import Mesh

    a = shapes.cylinder(2.0, 0.2, centre=(-0.6, 0, 0))
    b = shapes.cylinder(2.0, 0.2, centre=(0.6, 0, 0))
    mesh = Mesh(np.vstack([a.vertices, b.vertices]),
                np.vstack([a.faces, b.faces + a.n_vertices]))
    cam = shapes.camera_looking_at((0, 0, 0), parallel_scale=3.0)
    path = np.array([[-0.6, -0.8, 0], [-0.6, 0.8, 0], [-0.6, 15, 0], [0.6, 15, 0],
                     [0.6, 0.8, 0], [0.6, -0.8, 0]])
    screen = cam.project(path)[0]
    for rays in (20000, 40):
        params = dataclasses.replace(ProjectionParams(), max_stroke_rays=rays,
                                     min_run_fraction=0.01)
        runs = project_screen_points(mesh, cam, screen, params)
        assert len(runs) == 2, rays
