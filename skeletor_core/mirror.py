"""Mirror mode: the user draws one side, the rig gets both (issue 16).

``spec/sketch-format.md``, "Drawing one side": with ``"mirror": true`` every
stroke also applies mirrored across the mesh's own symmetry plane
(:func:`skeletor_core.symmetry.find_symmetry_plane`), except a stroke that
lies on the plane (a spine, a tail).  Not from the thesis; the steps:

1. :func:`plan_mirror`: each drawn stroke gets its mirror image, a stroke
   like any other: the reflected camera sees the mirrored mesh as the
   original camera sees the mesh, with the screen flipped left to right
   (:func:`mirror_stroke`), so its rays are the reflections of the drawn
   stroke's rays.  A stroke whose every piece is the same bone as its own
   mirror image, by the clustering's own test (4.4), lies on the plane and
   is not doubled; the clustering would merge the two anyway.
2. The method runs on the drawn and mirrored strokes together.  Then the
   rig is made symmetric, building one side and reflecting it
   (:func:`symmetrize_segmentation`, :func:`symmetrize_skeleton`,
   :func:`symmetrize_weights`): a mesh is symmetric only up to its
   triangles, so the two halves of a run differ a little.  The side the user
   drew is the one kept.
3. Joint edits (taps, moves, removals) apply each followed by its mirror
   image, except one that acted on a joint on the plane
   (:meth:`MirrorMode.edits`); the joints are then paired again.

A mesh without a plane is a normal case: the strokes apply as drawn, and
:attr:`MirrorPlan.note` says so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from .geometry.polylines import arc_lengths, point_at_arc_length
from .params import Params
from .symmetry import SymmetryPlane, find_symmetry_plane
from .types import Camera, Mesh, Segmentation, Skeleton, SkinWeights, Stroke

__all__ = ["MirrorPlan", "MirrorMode", "mirror_camera", "mirror_stroke", "mirrored_hits",
           "plan_mirror", "pair_parts", "drawn_parts", "pair_joints", "symmetrize_segmentation",
           "symmetrize_skeleton", "symmetrize_weights", "mirror_error"]

NO_PLANE = "the mesh has no mirror-symmetry plane: the strokes apply as drawn"


# --------------------------------------------------------------------------- strokes


def mirror_camera(camera: Camera, plane: SymmetryPlane) -> Camera:
    """The camera reflected across ``plane``.

    Its screen-right is the mirror image of the original's turned around (a
    reflection reverses handedness), so pixel ``[x, y]`` of the original is
    pixel ``[W - x, y]`` of this one: see :func:`mirror_stroke`.
    """
    return Camera(position=plane.reflect(camera.position)[0],
                  focal_point=plane.reflect(camera.focal_point)[0],
                  view_up=plane.reflect_vectors(camera.view_up)[0],
                  parallel_projection=camera.parallel_projection,
                  parallel_scale=camera.parallel_scale, view_angle=camera.view_angle,
                  window_size=camera.window_size)


def mirror_stroke(stroke: Stroke, plane: SymmetryPlane) -> Stroke:
    """The stroke whose rays are the reflections of ``stroke``'s rays across ``plane``.

    Under the reflected camera, ``nx`` changes sign and ``ny`` does not, in
    both projections (``spec/sketch-format.md``), so each point ``[x, y]``
    becomes ``[W - x, y]``.  A stroke's kind (a joint edit) is kept.
    """
    pts = np.array(stroke.points, dtype=np.float64)
    pts[:, 0] = stroke.camera.window_size[0] - pts[:, 0]
    camera = mirror_camera(stroke.camera, plane)
    kind = getattr(stroke, "kind", None)
    if kind is not None:
        return type(stroke)(camera=camera, points=pts, kind=kind)
    return Stroke(camera=camera, points=pts)


def mirrored_hits(mesh: Mesh, plane: SymmetryPlane, camera: Camera, points) -> np.ndarray:
    """(N, 3) float64: the mirror image of where each pixel's ray first meets the surface.

    NaN where the ray misses.  The app draws a stroke's mirror image live from
    these, projected into the view, while the stroke is being drawn.
    """
    origins, directions = camera.rays(points)
    out = np.full((len(origins), 3), np.nan)
    if not len(origins):
        return out
    from .geometry.rays import ray_engine

    locations, ray, _ = ray_engine(mesh).intersects_location(origins, directions,
                                                             multiple_hits=False)
    if len(ray):
        depth = np.einsum("ij,ij->i", locations - origins[ray], directions[ray])
        order = np.lexsort((depth, ray))
        first = np.ones(len(order), bool)
        first[1:] = ray[order][1:] != ray[order][:-1]
        sel = order[first]
        out[ray[sel]] = plane.reflect(locations[sel])
    return out


@dataclass(frozen=True, eq=False)
class MirrorPlan:
    """Which strokes a mirrored session applies.

    Attributes
    ----------
    plane : SymmetryPlane or None
        None: the mesh has none, and ``strokes`` are the drawn ones.
    strokes : tuple of Stroke
        The drawn strokes in session order, then the mirror images.
    mirror_of : tuple of int
        One per entry of ``strokes``: ``-1`` for a drawn stroke, else the
        index of the drawn stroke it mirrors.
    on_plane : tuple of int
        Drawn strokes that lie on the plane and are not doubled.
    side : int
        +1 or -1: the side of the plane (along its normal) the user drew on.
    note : str
        Plain words for the report and the status bar where something is
        worth saying (no plane), else empty.
    """

    plane: SymmetryPlane | None
    strokes: tuple
    mirror_of: tuple
    on_plane: tuple = ()
    side: int = 1
    note: str = ""

    @property
    def n_drawn(self) -> int:
        return sum(1 for m in self.mirror_of if m < 0)

    def partner(self) -> np.ndarray:
        """(S,) int64: each stroke's mirror image in ``strokes`` (itself when on the plane
        or when it was not doubled)."""
        out = np.arange(len(self.strokes), dtype=np.int64)
        for i, m in enumerate(self.mirror_of):
            if m >= 0:
                out[i], out[m] = m, i
        return out

    def to_dict(self) -> dict:
        """The plan as the rig report's ``mirror`` object."""
        return {"plane": None if self.plane is None else self.plane.to_dict(),
                "note": self.note,
                "mirrored": [{"stroke": i, "mirror_of": m}
                             for i, m in enumerate(self.mirror_of) if m >= 0],
                "on_plane": list(self.on_plane)}


def _lies_on_plane(mesh: Mesh, bones, plane: SymmetryPlane, params: Params) -> bool:
    """Whether every sketched bone of a stroke is the same bone as its mirror image (4.4).

    Remembered on the mesh per bone, plane and clustering parameters: the app
    asks again for every stroke after each edit, and its build once more.
    """
    import hashlib
    from dataclasses import astuple

    from .sketch.clustering import same_group

    memo = mesh.__dict__.setdefault("_on_plane_memo", {})
    if len(memo) > 10_000:
        memo.clear()
    base = (plane.normal.tobytes(), plane.offset, astuple(params.clustering))
    for b in bones:
        key = base + (hashlib.blake2b(b.points.tobytes() + b.layer_distance.tobytes(),
                                      digest_size=16).digest(),)
        same = memo.get(key)
        if same is None:
            same = memo[key] = same_group(mesh, b.points, plane.reflect(b.points),
                                          params.clustering, thickness_p=b.layer_distance,
                                          thickness_q=b.layer_distance)
        if not same:
            return False
    return True


def plan_mirror(mesh: Mesh, strokes, params: Params | None = None, bones=None) -> MirrorPlan:
    """The strokes a mirrored session applies: the drawn ones and their mirror images.

    Parameters
    ----------
    mesh : Mesh
    strokes : sequence of Stroke
        As drawn, in session order.
    params : Params, optional
    bones : sequence of list of SketchedBone, optional
        Each stroke's sketched bones if already projected (the app projects
        each stroke as it is drawn); projected here otherwise.

    Returns
    -------
    MirrorPlan
        Without a plane, the drawn strokes alone and a note saying so.
    """
    from .sketch import project_stroke

    params = params or Params()
    strokes = tuple(strokes)
    plane = find_symmetry_plane(mesh, params)
    if plane is None:
        return MirrorPlan(None, strokes, (-1,) * len(strokes), note=NO_PLANE)
    if bones is None:
        bones = [project_stroke(mesh, s, params, stroke_index=i)
                 if getattr(s, "kind", "bone") == "bone" else []
                 for i, s in enumerate(strokes)]
    mirrored, mirror_of, on_plane = [], [], []
    lean = 0.0
    for i, (s, b) in enumerate(zip(strokes, bones)):
        if getattr(s, "kind", "bone") == "bone":
            if not b:
                continue  # it missed the mesh: so would its mirror image
            if _lies_on_plane(mesh, b, plane, params):
                on_plane.append(i)
                continue
            lean += sum(float(np.sum(plane.signed_distance(x.points))) for x in b)
        mirrored.append(mirror_stroke(s, plane))
        mirror_of.append(i)
    return MirrorPlan(plane, strokes + tuple(mirrored), (-1,) * len(strokes) + tuple(mirror_of),
                      tuple(on_plane), 1 if lean >= 0 else -1)


# --------------------------------------------------------------------------- parts


def pair_parts(plan: MirrorPlan, reference_bones, tolerance: float = np.inf) -> np.ndarray:
    """(P,) int64: the mirror image of each part (itself on the plane), -1 where none.

    Part ``i`` grew from reference bone ``i``; its mirror image is the part
    whose reference bone merged the mirror images of its sketched bones
    (a stroke's mirror image splits into the same pieces where the mesh is
    symmetric): the best match by the Jaccard index of the ``(stroke,
    piece)`` sets, mutual and at least one half.  Parts left over are paired
    with the nearest reflected reference bone (mean distance of its points,
    both ways, mutual and within ``tolerance``).
    """
    from .segmentation.metric import point_polyline_distance

    partner = plan.partner()
    sets = [{(int(a), int(b)) for a, b in rb.members} for rb in reference_bones]
    mirrored = [{(int(partner[a]), b) for a, b in st} for st in sets]
    n = len(sets)
    out = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return out
    score = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            union = len(mirrored[i] | sets[j])
            score[i, j] = len(mirrored[i] & sets[j]) / union if union else 0.0
    best = score.argmax(axis=1)
    for i in range(n):
        j = int(best[i])
        if score[i, j] >= 0.5 and int(best[j]) == i:
            out[i] = j
    left = [i for i in range(n) if out[i] < 0]
    if left and plan.plane is not None:
        dist = np.full((n, n), np.inf)
        for i in left:
            ri = plan.plane.reflect(reference_bones[i].points)
            for j in left:
                pj = reference_bones[j].points
                dist[i, j] = 0.5 * (point_polyline_distance(ri, pj)[0].mean()
                                    + point_polyline_distance(pj, ri)[0].mean())
        for i in left:
            j = int(np.argmin(dist[i]))
            if dist[i, j] <= tolerance and int(np.argmin(dist[j])) == i:
                out[i] = j
    return out


def drawn_parts(plan: MirrorPlan, reference_bones, part_partner) -> set:
    """Of each pair of mirrored parts, the one on the drawn side (its reference bone's
    middle the farther along ``plan.side``): that one is kept, the other rebuilt."""
    partner = np.asarray(part_partner, dtype=np.int64)
    lean = [plan.side * float(np.mean(plan.plane.signed_distance(rb.points)))
            for rb in reference_bones]
    return {i for i, j in enumerate(partner)
            if j >= 0 and j != i and (lean[i], -i) > (lean[j], -j)}


def _face_mirror(mesh: Mesh, plane: SymmetryPlane) -> np.ndarray:
    """(F,) int64: the face nearest to each face's mirrored centroid."""
    tree = cKDTree(mesh.face_centroids)
    return tree.query(plane.reflect(mesh.face_centroids))[1].astype(np.int64)


def symmetrize_segmentation(mesh: Mesh, plane: SymmetryPlane, segmentation: Segmentation,
                            part_partner, side: int = 1) -> Segmentation:
    """The segmentation with the far side's labels mirrored from the drawn side.

    A face on the ``-side`` of the plane takes the mirror image of the label
    of the face at its mirror image; faces of parts without a mirror image
    keep theirs.  Boundaries are found again.  Returns ``segmentation`` itself
    when mirroring would empty a part (a clustering that is not symmetric).
    """
    from .segmentation.boundaries import find_boundaries

    partner = np.asarray(part_partner, dtype=np.int64)
    labels = segmentation.face_labels
    fm = _face_mirror(mesh, plane)
    far = side * plane.signed_distance(mesh.face_centroids) < 0
    src = labels[fm]
    ok = far & (partner[src] >= 0) & (partner[labels] >= 0)
    new = labels.copy()
    new[ok] = partner[src[ok]]
    if np.array_equal(new, labels):
        return segmentation
    if len(np.unique(new)) < len(np.unique(labels)):
        return segmentation
    return Segmentation(new, segmentation.count, find_boundaries(mesh, new))


# --------------------------------------------------------------------------- skeleton


def _incident_parts(sk: Skeleton, j: int) -> frozenset:
    ps = {int(sk.parts[c]) for c in sk.children[j]}
    if sk.parents[j] >= 0:
        ps.add(int(sk.parts[j]))
    return frozenset(ps)


def _pair_articulations(sk: Skeleton, plane: SymmetryPlane, partner: np.ndarray) -> dict:
    """Articulation joint -> its mirror image: the nearest articulation joint to its
    reflection among those meeting the mirror images of its parts (mutual)."""
    art = [j for j in range(sk.n_joints) if sk.is_articulation(j) or sk.parents[j] < 0]
    inc = {j: _incident_parts(sk, j) for j in art}
    refl = plane.reflect(sk.positions) if sk.n_joints else np.zeros((0, 3))
    choice = {}
    for j in art:
        if any(partner[p] < 0 for p in inc[j]):
            continue
        want = frozenset(int(partner[p]) for p in inc[j])
        cands = [k for k in art if inc[k] == want]
        if cands:
            d = np.linalg.norm(sk.positions[cands] - refl[j], axis=1)
            choice[j] = cands[int(np.argmin(d))]
    return {j: k for j, k in choice.items() if choice.get(k) == j}


def symmetrize_skeleton(plane: SymmetryPlane, skeleton: Skeleton, part_partner, source_parts,
                        side: int = 1, on_plane: float = 0.0) -> tuple:
    """The skeleton with its far side rebuilt as the mirror image of its drawn side.

    Every bone (a chain of nodes between articulation joints) is one of:

    * on the drawn side (its part is a drawn-side part, or a part that is its
      own mirror image, such as the torso, and the bone lies on the drawn
      side): kept, and its reflection added, between the mirror images of its
      joints (the joint's partner where it has one, else a new joint);
    * on the far side: dropped, its drawn-side twin's reflection replaces it;
    * its own mirror image (a spine on the plane, a bone across it): made
      symmetric, averaged with its reflection point by point in arc length;
    * of a part without a mirror image, or of a limb whose two sides the
      skeleton stage built from different parts (:func:`_match_sides`): kept
      as built, its joints that have a mirror image moved to it.

    Parameters
    ----------
    plane : SymmetryPlane
    skeleton : Skeleton
    part_partner : (P,) int
        Mirror image of each part (itself on the plane), -1 where none.
    source_parts : collection of int
        Of each pair of mirrored parts, the one the user drew (kept).
    side : int
        +1 or -1: the drawn side of the plane, along its normal.
    on_plane : float
        A joint of a part that is its own mirror image (a torso: not an arm)
        within this distance of the plane is on it, its own mirror image, even
        where the bones meeting there are not mirror images of each other (a
        leg joining the root junction on one side and a boundary beside it on
        the other).

    Returns
    -------
    skeleton : Skeleton
        The same root where it is kept; parents first, as always.
    partner : (J,) int64
        The mirror image of every joint and node, -1 where none.
    unpaired : int
        Articulation joints without a mirror image (on parts without one).
    """
    sk = skeleton
    partner = np.asarray(part_partner, dtype=np.int64)
    source_parts = {int(p) for p in source_parts}
    if sk.n_joints == 0:
        return sk, np.zeros(0, np.int64), 0
    chains = [np.asarray(c, dtype=np.int64) for c in sk.bones()]
    cpart = [int(sk.parts[c[1]]) for c in chains]
    inc = {}
    for c, p in zip(chains, cpart):
        inc.setdefault(int(c[0]), set()).add(p)
        inc.setdefault(int(c[-1]), set()).add(p)
    sd = side * plane.signed_distance(sk.positions)
    pairs = _pair_articulations(sk, plane, partner)

    def selfish(p):
        return partner[p] == p

    joint_side = {}
    for j, ps in inc.items():
        if pairs.get(j) == j or (j not in pairs and any(selfish(p) for p in ps)
                                 and abs(sd[j]) <= on_plane):
            joint_side[j] = 0
            pairs[j] = j
        elif any(p in source_parts for p in ps):
            joint_side[j] = 1
        elif any(partner[p] >= 0 and not selfish(p) for p in ps):
            joint_side[j] = -1
        else:
            joint_side[j] = 1 if sd[j] >= 0 else -1

    # each bone's fate
    kinds_of = []
    for c, p in zip(chains, cpart):
        a, b = int(c[0]), int(c[-1])
        if partner[p] < 0:
            kinds_of.append("keep")
        elif not selfish(p):
            kinds_of.append("drawn" if p in source_parts else "far")
        else:
            sa, sb = joint_side[a], joint_side[b]
            if sa == 0 and sb == 0:
                kinds_of.append("self")
            elif sa * sb < 0:
                kinds_of.append("across" if pairs.get(a) == b else "keep")
            else:
                kinds_of.append("drawn" if sa + sb > 0 else "far")
    kinds_of = _match_sides(chains, cpart, kinds_of, joint_side, partner)

    # joints: old articulation joints keep their index; new mirror images come after
    pos = {j: sk.positions[j].copy() for j in inc}
    kind = {j: sk.kinds[j] for j in inc}
    image = {}
    next_id = [sk.n_joints]

    def mirror_of(j):
        if j in image:
            return image[j]
        k = pairs.get(j)
        if k is None:
            k = next_id[0]
            next_id[0] += 1
            kind[k] = sk.kinds[j]
        image[j] = k
        return k

    edges = []  # (a, b, part, nodes (K, 3), tag for node partners)
    for c, p, what in zip(chains, cpart, kinds_of):
        a, b = int(c[0]), int(c[-1])
        line = sk.positions[c]
        if what == "far":
            continue
        if what in ("keep", "bridge"):
            edges.append((a, b, p, line[1:-1], what))
        elif what == "self":
            sym = 0.5 * (line + plane.reflect(line))
            edges.append((a, b, p, sym[1:-1], ("same", len(edges))))
        elif what == "across":
            # each point against the reflection of the point as far along from the other end
            back = point_at_arc_length(line[::-1], arc_lengths(line))
            sym = 0.5 * (line + plane.reflect(back))
            edges.append((a, b, p, sym[1:-1], ("reversed", len(edges))))
        else:
            ma, mb = mirror_of(a), mirror_of(b)
            edges.append((a, b, p, line[1:-1], ("drawn", len(edges) + 1)))
            edges.append((ma, mb, int(partner[p]), plane.reflect(line[1:-1])
                          if len(line) > 2 else line[1:-1], ("drawn", len(edges) - 1)))
    # positions: a joint on the plane onto it, a mirror image at its drawn twin's reflection
    for j, s in joint_side.items():
        if s == 0:
            pos[j] = 0.5 * (pos[j] + plane.reflect(pos[j])[0])
    for j, k in image.items():
        if k != j and (joint_side.get(j, 1) > 0 or k >= sk.n_joints):
            pos[k] = plane.reflect(sk.positions[j])[0]
    # a bridge hangs from the joint of the reflected limb nearest to where it hung
    held = {j for e in edges if e[4] != "bridge" for j in e[:2]}
    for e, (a, b, p, nodes, tag) in enumerate(edges):
        if tag != "bridge":
            continue
        ends = []
        for j in (a, b):
            if j not in held and joint_side.get(j, 0) < 0:
                near = [k for k in held if joint_side.get(k, -1) != 0]
                j = min(near, key=lambda k: np.linalg.norm(pos[k] - pos[j])) if near else j
            ends.append(j)
        edges[e] = (ends[0], ends[1], p, nodes, None)
    # limbs kept as built: their joints that have a mirror image agree with it all the same
    kept = {j for e in edges if e[4] == "keep" for j in e[:2]}
    images = set(image.values())
    agree = {}
    for j, k in pairs.items():
        if (j != k and j in kept and k in kept and joint_side.get(j, 0) > 0
                and j not in image and k not in images):
            pos[k] = plane.reflect(sk.positions[j])[0]
            agree[j] = k
    edges = [e if e[4] != "keep" else e[:4] + (None,) for e in edges]
    root = int(sk.roots[0]) if len(sk.roots) else 0
    used = {j for e in edges for j in e[:2]}
    if root not in used:
        root = image.get(root, root)
    # rooted on the plane, the tree runs the same way down both sides (what later steps
    # read from the hierarchy, such as where a part begins, then mirrors too)
    centre = [j for j in used if joint_side.get(j, 1) == 0]
    if joint_side.get(root, 1) != 0 and centre:
        root = min(centre, key=lambda j: (kind[j] != "junction",
                                          float(np.linalg.norm(pos[j] - sk.positions[root]))))
    out, joint_index, node_index = _assemble(root, pos, kind, edges, sk.n_joints)
    # mirror images of the new skeleton's joints and nodes
    result = np.full(out.n_joints, -1, dtype=np.int64)
    for j, k in (list(image.items()) + list(agree.items())
                 + [(j, j) for j, s in joint_side.items() if s == 0]):
        if j in joint_index and k in joint_index:
            result[joint_index[j]] = joint_index[k]
            result[joint_index[k]] = joint_index[j]
    for e, (_, _, _, _, tag) in enumerate(edges):
        if tag is None or e not in node_index:
            continue
        how, other = tag
        mine = node_index[e]
        theirs = node_index.get(other if how == "drawn" else e)
        if theirs is None or len(theirs) != len(mine):
            continue
        if how == "reversed":
            theirs = theirs[::-1]
        result[mine] = theirs
    out = _with_guesses(out, sk, plane, joint_index, image)
    art = [j for j in range(out.n_joints) if out.is_articulation(j)]
    return out, result, int(sum(1 for j in art if result[j] < 0))


def _with_guesses(out: Skeleton, sk: Skeleton, plane: SymmetryPlane, joint_index: dict,
                  image: dict) -> Skeleton:
    """``out`` with the joints the method guessed on ``sk`` (its ``inner`` and ``bends``,
    :class:`.skeleton.state.BuiltSkeleton`) where they went, and their mirror images
    (the inner ones with their lines reflected): a tap, or its mirror image, replaces
    them as it would without the mirror (:func:`.skeleton.apply_edits`)."""
    from .skeleton.state import BuiltSkeleton

    inner, bends = {}, set()
    for j, line in getattr(sk, "inner", ()):
        if j in joint_index:
            inner.setdefault(joint_index[j], line)
        k = image.get(j)
        if k is not None and k != j and k in joint_index:
            inner.setdefault(joint_index[k], plane.reflect(np.asarray(line)))
    for j in getattr(sk, "bends", ()):
        for k in (j, image.get(j)):
            if k is not None and k in joint_index:
                bends.add(joint_index[k])
    if not inner and not bends:
        return out
    return BuiltSkeleton(out.positions, out.parents, out.kinds, out.parts, out.names,
                         tuple(sorted(inner.items(), key=lambda x: x[0])), tuple(sorted(bends)))


def _match_sides(chains, cpart, kinds_of, joint_side, partner) -> list:
    """Which far-side limbs give way to the reflection of their drawn-side twins.

    The bones off the plane form limbs (connected through joints off the
    plane).  A far-side limb is dropped, and its drawn-side twin reflected in
    its place, where the twin has bones of the mirror images of its parts and
    hangs from every joint on the plane the far limb hangs from; the limbs
    left over are then matched all together the same way (one side may build
    its parts in other pieces than the other: a part hung from a leg on one
    side, from the body on the other).  A bone of a part on the plane that the
    skeleton stage hung from one side only (a neck from one shoulder) is kept
    as a *bridge* and re-hung from the reflected limb.  Limbs without a twin
    stay as built: a reflection would drop bones or double them.  A piece that
    comes loose is a tree of its own (the pipeline's animator step hangs it
    from the nearest joint).

    Returns each chain's fate: ``drawn``, ``far``, ``keep`` or ``bridge``.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    # limbs: the bones joined through joints off the plane (a bone-joint graph's pieces)
    n = len(chains)
    members = [i for i, k in enumerate(kinds_of) if k in ("drawn", "far", "keep")]
    links = [(i, n + int(j)) for i in members for j in (chains[i][0], chains[i][-1])
             if joint_side.get(int(j), 0) != 0]
    size = n + 1 + max((b - n for _, b in links), default=0)
    a, b = (np.array(x, dtype=np.int64) for x in zip(*links)) if links else (
        np.zeros(0, np.int64), np.zeros(0, np.int64))
    _, label = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(size, size)),
                                    directed=False)
    groups = {}
    for i in members:
        groups.setdefault(int(label[i]), []).append(i)

    def limb(i):
        return partner[cpart[i]] != cpart[i]

    def signature(group):
        what = {kinds_of[i] for i in group}
        if len(what) != 1 or "keep" in what:
            return None
        far = what == {"far"}
        parts = sorted({int(partner[cpart[i]]) if far else cpart[i] for i in group if limb(i)})
        return ("far" if far else "drawn", tuple(parts))

    def hangs_from(group, parts=None):
        """Joints on the plane the limb's bones end at (of parts ``parts`` on the plane
        only, when given: the other bones there are bridges, re-hung)."""
        ends = {int(e) for i in group for e in (chains[i][0], chains[i][-1])
                if parts is None or limb(i) or cpart[i] in parts}
        return {e for e in ends if joint_side.get(e, 0) == 0}

    def self_parts(group):
        return {cpart[i] for i in group if not limb(i)}

    drawn = {}
    for g, group in groups.items():
        sig = signature(group)
        if sig is not None and sig[0] == "drawn" and sig[1]:
            drawn.setdefault(sig[1], []).append(g)
    out = list(kinds_of)
    matched, bridges = set(), []
    for g, group in groups.items():
        sig = signature(group)
        if sig is None or sig[0] != "far":
            continue
        # the twin must hang from every joint on the plane this limb hangs from, or what
        # hangs from the limb there would come loose
        twins = [t for t in drawn.get(sig[1], [])
                 if hangs_from(group, self_parts(groups[t])) <= hangs_from(groups[t])]
        if not twins:
            continue
        twin = twins[0]
        drawn[sig[1]].remove(twin)
        matched.update((g, twin))
        twin_parts = self_parts(groups[twin])
        bridges += [i for i in group if not limb(i) and cpart[i] not in twin_parts]
    # the limbs left over, taken together: one side built from its parts in other pieces
    # than the other (a part hung from a leg on one side, from the body on the other)
    far_left = [i for g, group in groups.items() if g not in matched
                and (signature(group) or ("",))[0] == "far" for i in group]
    drawn_left = [i for g, group in groups.items() if g not in matched
                  and (signature(group) or ("",))[0] == "drawn" for i in group]
    if far_left and drawn_left and signature(far_left)[1] == signature(drawn_left)[1]:
        matched.update(g for g, group in groups.items() if group[0] in set(far_left + drawn_left))
        twin_parts = self_parts(drawn_left)
        bridges += [i for i in far_left if not limb(i) and cpart[i] not in twin_parts]
    for g, group in groups.items():
        if g not in matched:
            for i in group:
                out[i] = "keep"
    for i in bridges:
        out[i] = "bridge"
    return out


def _assemble(root: int, pos: dict, kind: dict, edges: list, n_old: int) -> tuple:
    """A :class:`Skeleton` from articulation joints and the bones between them.

    Breadth first from ``root`` (then from each joint not reached, lowest
    first), so parents come first; a bone to a joint already reached is left
    out (it would close a loop).  Returns the skeleton, the new index of each
    joint id and the new indices of each bone's nodes (by bone position in
    ``edges``).
    """
    from .skeleton import joint_names

    adj = {}
    for e, (a, b, _, _, _) in enumerate(edges):
        if a == b:
            continue
        adj.setdefault(a, []).append((e, b, False))
        adj.setdefault(b, []).append((e, a, True))
    positions, parents, kinds, parts = [], [], [], []
    joint_index, node_index = {}, {}

    def emit(p, parent, k, part):
        positions.append(p)
        parents.append(parent)
        kinds.append(k)
        parts.append(part)
        return len(positions) - 1

    starts = [root] + sorted(j for j in adj if j != root)
    for s in starts:
        if s in joint_index or s not in adj:
            continue
        first = [p for e, _, _ in adj[s] for p in [edges[e][2]]]
        joint_index[s] = emit(pos[s], -1, kind[s], first[0])
        queue = [s]
        while queue:
            u = queue.pop(0)
            for e, v, backwards in adj[u]:
                if v in joint_index or e in node_index:
                    continue
                _, _, part, nodes, _ = edges[e]
                nodes = nodes[::-1] if backwards else nodes
                prev = joint_index[u]
                ids = []
                for q in nodes:
                    prev = emit(q, prev, "node", part)
                    ids.append(prev)
                node_index[e] = ids[::-1] if backwards else ids
                joint_index[v] = emit(pos[v], prev, kind[v], part)
                queue.append(v)
    positions = np.array(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.array(parents, dtype=np.int64)
    parts = np.array(parts, dtype=np.int64)
    # a joint left with one bone is an end, with three or more a junction
    degree = np.zeros(len(positions), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= 0:
            degree[j] += 1
            degree[p] += 1
    kinds = [("end" if d == 1 else "junction") if k == "node" and d != 2 else k
             for k, d in zip(kinds, degree)]
    names = joint_names(positions, parents, tuple(kinds), parts)
    return Skeleton(positions, parents, tuple(kinds), parts, names), joint_index, node_index


# --------------------------------------------------------------------------- weights


def symmetrize_weights(mesh: Mesh, plane: SymmetryPlane, weights: SkinWeights,
                       joint_partner, side: int = 1) -> SkinWeights:
    """Skin weights with the far side's copied from the drawn side, joints mirrored.

    A vertex on the ``-side`` of the plane takes the weights of the vertex
    nearest to its mirror image, each influence moved to the joint's mirror
    image; where one of those joints has none, it keeps its own.
    """
    partner = np.asarray(joint_partner, dtype=np.int64)
    v = mesh.vertices
    far = np.flatnonzero(side * plane.signed_distance(v) < 0)
    if len(far) == 0 or len(partner) == 0:
        return weights
    src = cKDTree(v).query(plane.reflect(v[far]))[1]
    js, ws = weights.joints[src], weights.weights[src]
    mapped = partner[js]
    ok = np.all((mapped >= 0) | (ws == 0), axis=1) & (partner[weights.nearest[src]] >= 0)
    joints, wts, nearest = (np.array(weights.joints), np.array(weights.weights),
                            np.array(weights.nearest))
    rows = far[ok]
    joints[rows] = np.where(ws[ok] > 0, mapped[ok], 0)
    wts[rows] = ws[ok]
    nearest[rows] = partner[weights.nearest[src[ok]]]
    return SkinWeights(joints, wts, nearest)


# --------------------------------------------------------------------------- checks


def mirror_error(plane: SymmetryPlane, skeleton: Skeleton) -> np.ndarray:
    """(A,) float64: each articulation joint reflected, its distance to the nearest
    articulation joint (the issue's mirror error, without using any pairing)."""
    art = [j for j in range(skeleton.n_joints) if skeleton.is_articulation(j)]
    if not art:
        return np.zeros(0)
    p = skeleton.positions[art]
    return cKDTree(p).query(plane.reflect(p))[0]


def pair_joints(plane: SymmetryPlane, positions, tolerance: float, groups=None) -> np.ndarray:
    """(J,) int64: each joint's mirror image, the joint of its group (articulation joints,
    nodes) nearest to its reflection when the two choose each other within ``tolerance``;
    itself on the plane; -1 where none."""
    p = np.asarray(positions, dtype=np.float64)
    out = np.full(len(p), -1, dtype=np.int64)
    groups = np.zeros(len(p), np.int64) if groups is None else np.asarray(groups)
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        dist, near = cKDTree(p[idx]).query(plane.reflect(p[idx]))
        ok = (dist <= tolerance) & (near[near] == np.arange(len(idx)))
        out[idx[ok]] = idx[near[ok]]
    return out


def _agree(plane: SymmetryPlane, skeleton: Skeleton, positions, side: int, tolerance: float):
    """The skeleton at ``positions`` with each joint paired (:func:`pair_joints`) and the far
    one of each pair at the reflection of the drawn one; a joint on its own on the plane."""
    pos = np.array(positions, dtype=np.float64)
    partner = pair_joints(plane, pos, tolerance,
                          [skeleton.is_articulation(j) for j in range(skeleton.n_joints)])
    lean = side * plane.signed_distance(pos) if len(pos) else np.zeros(0)
    for j, k in enumerate(partner):
        if k == j:
            pos[j] = pos[j] - plane.signed_distance(pos[j])[0] * plane.normal
        elif k >= 0 and (lean[j], -j) > (lean[k], -k):
            pos[k] = plane.reflect(pos[j])[0]
    out = Skeleton(pos, skeleton.parents, skeleton.kinds, skeleton.parts, skeleton.names)
    return out, partner


class MirrorMode:
    """Mirror mode through one run of the pipeline: each stage's result made symmetric.

    ``pipeline.rig`` makes one per mirrored session and hands each stage's
    result through it::

        mode = MirrorMode(mesh, session.strokes, params)
        analysis = analyse_sketch(mesh, mode.strokes, params)
        mode.set_reference_bones(analysis.reference_bones)
        segmentation = mode.segmentation(segment(...))
        skeleton = mode.skeleton(extract_skeleton(...))
        weights = mode.weights(skin(...))

    Without a plane every hook hands its input back unchanged.
    """

    def __init__(self, mesh: Mesh, strokes, params: Params | None = None, analysis=None):
        self.mesh = mesh
        self.params = params or Params()
        bones = None
        if analysis is not None:
            bones = [[] for _ in strokes]
            for b in analysis.sketched_bones:
                if b.stroke < len(bones):
                    bones[b.stroke].append(b)
        self.plan = plan_mirror(mesh, strokes, self.params, bones=bones)
        self.part_partner = np.zeros(0, np.int64)
        self.source_parts = set()
        self.joint_partner = np.zeros(0, np.int64)
        self.unpaired_joints = 0
        self.edit_outcomes = ()
        self.built_partner = self.joint_partner  # of the skeleton of the bone strokes
        self.notes = [self.plan.note] if self.plan.note else []

    def for_session(self, strokes, analysis) -> tuple:
        """A copy for a rig that starts again from this one's skeleton of the bone strokes
        with other joint edits (``pipeline.rig(..., base=...)``), and that rig's analysis.

        The copy's plan is of ``strokes`` (the same bone strokes, other edits), so the
        new edits get their mirror images; its joint partners are those of the skeleton
        of the bone strokes, before any edit or reordering.  ``analysis`` (the base's)
        comes back with its strokes numbered as in the new plan.  This one is left as it
        is.
        """
        import copy

        from .sketch import SketchAnalysis

        out = copy.copy(self)
        out.joint_partner = self.built_partner
        out.edit_outcomes = ()
        out.notes = list(self.notes)
        bones = [[] for _ in strokes]
        index = {id(st): i for i, st in enumerate(strokes)}
        for b in analysis.sketched_bones:
            if b.stroke < self.plan.n_drawn:
                bones[index[id(self.plan.strokes[b.stroke])]].append(b)
        out.plan = plan_mirror(self.mesh, strokes, self.params, bones=bones)
        # old stroke number -> new: a drawn stroke by identity, an image by its stroke's
        image = {m: k for k, m in enumerate(out.plan.mirror_of) if m >= 0}
        old = self.plan
        new_of = {}
        for i, m in enumerate(old.mirror_of):
            drawn = index.get(id(old.strokes[i if m < 0 else m]))
            if drawn is not None:
                new_of[i] = drawn if m < 0 else image.get(drawn, -1)
        hit = [False] * len(out.plan.strokes)
        for i, h in enumerate(analysis.hit):
            if new_of.get(i, -1) >= 0:
                hit[new_of[i]] = h
        renumbered = SketchAnalysis(
            sketched_bones=tuple(replace(b, stroke=new_of[b.stroke])
                                 for b in analysis.sketched_bones),
            reference_bones=tuple(replace(r, strokes=tuple(sorted(new_of[x] for x in r.strokes)),
                                          members=tuple((new_of[a], p) for a, p in r.members))
                                  for r in analysis.reference_bones),
            hit=tuple(hit))
        return out, renumbered

    @property
    def plane(self) -> SymmetryPlane | None:
        return self.plan.plane

    def reindex_joints(self, index_of) -> None:
        """Follow a renumbering of the skeleton's joints (``index_of[j]``: the new index of
        old joint ``j``; joints merged into one share it)."""
        if not len(self.joint_partner):
            return
        index_of = np.asarray(index_of, dtype=np.int64)
        old = self.joint_partner
        partner = np.full(int(index_of.max()) + 1, -1, dtype=np.int64)
        paired = old >= 0
        partner[index_of[paired]] = index_of[old[paired]]
        self.joint_partner = partner
        self.edit_outcomes = tuple(
            e if e.joint is None else replace(e, joint=int(index_of[e.joint]))
            for e in self.edit_outcomes)

    def match_kinds(self, skeleton: Skeleton) -> Skeleton:
        """The skeleton with each joint's mirror image of the same kind.

        Steps after the mirroring read the hierarchy (where a part begins, a
        branch's first node) and may make a node an articulation joint on one
        side only, where the tree meets the plane on one side; its mirror image
        is made one too (the positions are already mirror images).
        """
        partner = self.joint_partner
        if self.plane is None or len(partner) != skeleton.n_joints:
            return skeleton
        kinds = list(skeleton.kinds)
        for j, k in enumerate(partner):
            if k >= 0 and kinds[j] != "node" and kinds[k] == "node":
                kinds[k] = kinds[j]
        if kinds == list(skeleton.kinds):
            return skeleton
        return Skeleton(skeleton.positions, skeleton.parents, tuple(kinds), skeleton.parts,
                        skeleton.names)

    def edits(self, mesh: Mesh, skeleton: Skeleton, edits, params: Params | None = None):
        """Apply the session's joint edits and their mirror images, and keep the rig symmetric.

        Each drawn edit is followed by its mirror image (``plan.strokes``), except
        where the edit acted on a joint that is its own mirror image (one on the
        plane, whose mirror image is within its local radius): moving or removing
        it again from the mirrored side would move it back or take another joint.
        A joint on the plane that was moved is kept on the plane.  Afterwards the
        joints are paired with their mirror images again (:func:`pair_joints`)
        and the far side set to the reflection of the drawn side.

        Returns ``(skeleton, outcomes)`` as :func:`skeletor_core.skeleton.apply_edits`,
        the outcomes of the drawn edits only; the mirrored ones go to
        :attr:`edit_outcomes`.
        """
        from .geometry.surface import depth
        from .skeleton import apply_edits

        edits = list(edits)
        plane = self.plane
        if plane is None or not edits:
            out = apply_edits(mesh, skeleton, edits, params)
            self.edit_outcomes = ()
            return out
        image_of = {m: k for k, m in enumerate(self.plan.mirror_of) if m >= 0}
        # pass 1, one edit at a time: which mirror images to apply
        order, on_plane_moves, sk = [], [], skeleton
        for index, stroke in edits:
            before = sk
            sk, (outcome,) = apply_edits(mesh, sk, [(index, stroke)], params)
            order.append((index, stroke))
            k = image_of.get(index)
            if k is None:
                continue
            if outcome.applied and stroke.kind in ("move", "remove"):
                j = outcome.joint
                p = before.positions[j] if stroke.kind == "move" and j < before.n_joints \
                    else sk.positions[j]
                reach = float(depth(mesh, p[None])[0])
                if 2.0 * abs(float(plane.signed_distance(p)[0])) <= reach:
                    if stroke.kind == "move":
                        on_plane_moves.append(len(order) - 1)
                    continue
            if not outcome.applied and stroke.kind != "joint":
                continue  # it reached nothing: nor would its mirror image
            pair = [(k, self.plan.strokes[k])]
            sk, _ = apply_edits(mesh, sk, pair, params)
            order.append(pair[0])
        # pass 2: all at once, so that each outcome names a joint of the final skeleton
        edited, outcomes = apply_edits(mesh, skeleton, order, params)
        pos = np.array(edited.positions)
        for i in on_plane_moves:
            j = outcomes[i].joint
            if j is not None:
                pos[j] = pos[j] - plane.signed_distance(pos[j])[0] * plane.normal
        edited, self.joint_partner = _agree(plane, edited, pos, self.plan.side,
                                            self.params.symmetry.part_match * mesh.scale)
        drawn = {i for i, _ in edits}
        self.edit_outcomes = tuple(o for o in outcomes if o.stroke not in drawn)
        return edited, tuple(o for o in outcomes if o.stroke in drawn)

    @property
    def strokes(self) -> tuple:
        """The drawn strokes, then their mirror images."""
        return self.plan.strokes

    def set_reference_bones(self, reference_bones) -> None:
        if self.plane is None:
            return
        self.part_partner = pair_parts(self.plan, reference_bones,
                                       self.params.symmetry.part_match * self.mesh.scale)
        self.source_parts = drawn_parts(self.plan, reference_bones, self.part_partner)
        lone = int(np.sum(self.part_partner < 0))
        if lone:
            self.notes.append(f"{lone} part(s) without a mirror image are left as built")

    def segmentation(self, segmentation: Segmentation) -> Segmentation:
        if self.plane is None or not len(self.part_partner):
            return segmentation
        return symmetrize_segmentation(self.mesh, self.plane, segmentation, self.part_partner,
                                       self.plan.side)

    def skeleton(self, skeleton: Skeleton) -> Skeleton:
        if self.plane is None or not len(self.part_partner):
            return skeleton
        skeleton, self.joint_partner, self.unpaired_joints = symmetrize_skeleton(
            self.plane, skeleton, self.part_partner, self.source_parts, self.plan.side,
            self.params.symmetry.joint_on_plane * self.mesh.scale)
        self.built_partner = self.joint_partner
        if self.unpaired_joints:
            self.notes.append(f"{self.unpaired_joints} joint(s) without a mirror image are "
                              "left as built")
        return skeleton

    def weights(self, weights: SkinWeights) -> SkinWeights:
        if self.plane is None or not len(self.joint_partner):
            return weights
        return symmetrize_weights(self.mesh, self.plane, weights, self.joint_partner,
                                  self.plan.side)

    def to_dict(self) -> dict:
        """What mirror mode did, as the rig report's ``mirror`` object."""
        out = self.plan.to_dict()
        out["note"] = "; ".join(self.notes)
        out["parts"] = [int(p) for p in self.part_partner]
        out["unpaired_joints"] = int(self.unpaired_joints)
        out["edits"] = [dict(e.to_dict(), mirror_of=int(self.plan.mirror_of[e.stroke]))
                        for e in self.edit_outcomes]
        return out
