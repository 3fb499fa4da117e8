"""Joint edits on a built skeleton: taps, moves and removals (sketch-format "Stroke kinds").

The user fixes what the method decided with the same view-and-mouse input as
the strokes, and the edits are saved in the session so that a replay gives
the same rig.  They apply after the skeleton is built from the bone strokes,
in session order (:func:`apply_edits`); the skin weights then follow the
edited skeleton.  An edit changes a few joints and needs no new segmentation,
so it costs a few ray tests, far less than a build.

* ``joint`` (a tap): an articulation joint (kind ``joint``) where the
  skeleton passes nearest the pixel's ray, splitting the bone there; a tap
  within ``tap_merge_radii`` local radii of an articulation joint leaves the
  rig as it is.  A joint a bend placed (:attr:`.state.BuiltSkeleton.bends`)
  at an end of the tapped bone, within ``tap_bend_radii`` of the tap's point,
  is the method's guess of the articulation the tap places, not a joint the
  user has: it becomes a node first, so the tap's joint replaces it however
  near (a tap within one radius of such a guess puts the joint where the user
  tapped rather than being refused beside it).
* ``move``: the articulation joint nearest the first pixel's ray moves to
  the second pixel's ray, at its depth along the view direction, kept inside
  the mesh; the nodes of its bones follow, less and less toward their other
  ends.
* ``remove``: the articulation joint nearest the pixel's ray becomes a bone
  node, so its two bones are one; a junction (three or more bones) or a free
  end cannot be removed.

A ray reaches the skeleton where it passes within ``edit_reach_radii`` local
radii (the depth inside the mesh) of a bone or a joint; an edit that reaches
nothing is a normal user action, reported as such.

Joints the mesh alone put on a limb bone (its proportions, a waist; listed
in :attr:`.state.BuiltSkeleton.inner`) are guesses where the user said
nothing: when a tap is applied, those still untouched on the bone it chose
(or within ``tap_bend_radii`` of it) become nodes first, and the taps say
where its joints are.  A guess, or a bend's joint, that a move or a removal
acted on, or that a tap found already there, is the user's from then on: a
later tap leaves it alone.  Everything runs in session order from the built
skeleton, so the app (edits after the build) and a replay agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polylines import arc_lengths, segments_ray_closest
from ..geometry.surface import depth, move_inside, points_inside, surface_hits
from ..params import Params
from ..types import Mesh, Skeleton, Stroke
from .assembly import named_skeleton
from .rooting import reroot
from .state import BuiltSkeleton

__all__ = ["EditOutcome", "apply_edits"]


@dataclass(frozen=True)
class EditOutcome:
    """What one edit did (a row of the report's ``edits``).

    Attributes
    ----------
    stroke : int
        The edit's index among the session's strokes.
    kind : str
        ``"joint"``, ``"move"`` or ``"remove"``.
    applied : bool
        Whether it changed the rig.
    joint : int or None
        The joint it made, moved or removed, as an index into the edited
        skeleton (``None`` when it did nothing).
    note : str
        Why it did nothing, or what it could not do as asked, in plain words
        (empty when it did what was asked).
    """

    stroke: int
    kind: str
    applied: bool
    joint: int | None
    note: str = ""

    def to_dict(self) -> dict:
        return {"stroke": self.stroke, "kind": self.kind, "applied": self.applied,
                "joint": self.joint, "note": self.note}


class _Rig:
    """A skeleton being edited: arrays, and a stable id per joint across renumbering."""

    def __init__(self, sk: Skeleton):
        self.pos = np.array(sk.positions, dtype=np.float64)
        self.parents = np.array(sk.parents, dtype=np.int64)
        self.kinds = list(sk.kinds)
        self.parts = np.array(sk.parts, dtype=np.int64)
        self.ids = list(range(sk.n_joints))
        self.next_id = sk.n_joints
        # the joints the method guessed, untouched by the user: id -> (origin, line), the
        # origin "inner" (the mesh's proportions, waists: a tap on the bone replaces them)
        # or "bend" (a tap beside one replaces it); line: the bone an inner one was found on
        self.guessed = {int(j): ("inner", line) for j, line in getattr(sk, "inner", ())}
        self.guessed.update((int(j), ("bend", None)) for j in getattr(sk, "bends", ()))

    def state(self) -> tuple:
        """A copy of everything an edit changes, for :meth:`restore`."""
        return (self.pos.copy(), self.parents.copy(), list(self.kinds), self.parts.copy(),
                list(self.ids), self.next_id, dict(self.guessed))

    def restore(self, state: tuple) -> None:
        """Back to a :meth:`state` (an edit that is refused leaves the rig as it was)."""
        pos, parents, kinds, parts, ids, next_id, guessed = state
        self.pos, self.parents, self.kinds, self.parts = pos, parents, kinds, parts
        self.ids, self.next_id, self.guessed = ids, next_id, guessed

    def guess(self, j: int, origin: str) -> bool:
        """Whether joint ``j`` is an untouched guess of ``origin``, still an articulation."""
        g = self.guessed.get(self.ids[j])
        return g is not None and g[0] == origin and self.kinds[j] == "joint"

    def skeleton(self) -> Skeleton:
        """The edited skeleton, with the guesses left (so one-edit-at-a-time calls go on)."""
        sk = named_skeleton(self.pos, self.parents, self.kinds, self.parts)
        index_of = {i: k for k, i in enumerate(self.ids)}
        left = [(index_of[i], g) for i, g in self.guessed.items()
                if i in index_of and self.kinds[index_of[i]] == "joint"]
        if not left:
            return sk
        return BuiltSkeleton(sk.positions, sk.parents, sk.kinds, sk.parts, sk.names,
                             tuple((k, line) for k, (o, line) in sorted(left) if o == "inner"),
                             tuple(k for k, (o, _) in sorted(left) if o == "bend"))

    def children(self, j: int) -> np.ndarray:
        return np.flatnonzero(self.parents == j)

    def degree(self, j: int) -> int:
        return len(self.children(j)) + int(self.parents[j] >= 0)

    def articulations(self) -> np.ndarray:
        return np.array([j for j, k in enumerate(self.kinds) if k != "node"], dtype=np.int64)

    def chains_at(self, j: int) -> list:
        """The bones that end at ``j``, each as joint indices from ``j`` to the next
        articulation joint (or a leaf or root)."""
        out = []
        nbrs = list(self.children(j)) + ([int(self.parents[j])] if self.parents[j] >= 0 else [])
        for nb in nbrs:
            chain, prev, cur = [j], j, int(nb)
            while True:
                chain.append(cur)
                if self.kinds[cur] != "node":
                    break
                nxt = [int(c) for c in self.children(cur) if c != prev]
                if self.parents[cur] >= 0 and self.parents[cur] != prev:
                    nxt.append(int(self.parents[cur]))
                if len(nxt) != 1:
                    break
                prev, cur = cur, nxt[0]
            out.append(chain)
        return out

    def insert(self, child: int, position) -> int:
        """A new joint on the segment ``parent(child) -> child``, at index ``child``."""
        k = int(child)
        par = int(self.parents[k])
        shifted = np.where(self.parents >= k, self.parents + 1, self.parents)
        self.parents = np.insert(shifted, k, par)
        self.parents[k + 1] = k
        self.pos = np.insert(self.pos, k, np.asarray(position, dtype=np.float64), axis=0)
        self.kinds.insert(k, "joint")
        self.parts = np.insert(self.parts, k, self.parts[k])
        self.ids.insert(k, self.next_id)
        self.next_id += 1
        return k

    def reroot(self, root: int) -> None:
        """Make ``root`` the root of its tree, numbered parents first
        (:func:`.rooting.reroot`: each segment keeps its part)."""
        sk = Skeleton(self.pos, self.parents, tuple(self.kinds), self.parts)
        sk, _, order = reroot(sk, None, int(root))
        self.pos = np.array(sk.positions)
        self.parents = np.array(sk.parents)
        self.kinds = list(sk.kinds)
        self.parts = np.array(sk.parts)
        self.ids = [self.ids[o] for o in order]


def apply_edits(mesh: Mesh, skeleton: Skeleton, edits, params: Params | None = None):
    """Apply joint edits to a skeleton, in order.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
        As built from the bone strokes.
    edits : sequence of (int, Stroke)
        Each edit's index among the session's strokes and the stroke
        (:attr:`SketchSession.edits`); bone strokes are not edits.
    params : Params, optional

    Returns
    -------
    skeleton : Skeleton
        The edited skeleton (``skeleton`` itself when there is no edit).
    outcomes : tuple of EditOutcome
        One per edit, in order; ``joint`` indexes the edited skeleton.
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a Mesh, got {type(mesh).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
    edits = list(edits)
    for k, item in enumerate(edits):
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], Stroke)
                and item[1].is_edit):
            raise TypeError(f"edits[{k}] must be a pair (stroke index, Stroke) of a joint "
                            f"edit, got {item!r:.80}")
    if not edits:
        return skeleton, ()
    sp = (params or Params()).skeleton
    rig = _Rig(skeleton)
    done = []  # (stroke, kind, applied, joint id or None, note)
    for index, stroke in edits:
        if rig.pos.shape[0] == 0:
            done.append((index, stroke.kind, False, None, "the rig has no joints"))
            continue
        apply = {"joint": _tap, "move": _move, "remove": _remove}[stroke.kind]
        applied, joint, note = apply(mesh, rig, stroke, sp)
        if applied and joint is not None and stroke.kind != "joint":
            rig.guessed.pop(rig.ids[joint], None)  # the user's joint from now on
        done.append((int(index), stroke.kind, applied,
                     None if joint is None else rig.ids[joint], note))
    index_of = {i: k for k, i in enumerate(rig.ids)}
    outcomes = tuple(EditOutcome(s, kind, ok, None if jid is None else index_of[jid], note)
                     for s, kind, ok, jid, note in done)
    return rig.skeleton(), outcomes


def _tap(mesh: Mesh, rig: _Rig, stroke: Stroke, sp):
    """A joint where the skeleton passes nearest the tap's ray.

    Of the bones the ray reaches, the one it means passes nearest the middle of the
    ray's first stretch inside the mesh (a tap on an arm in front of the body means
    the arm, a tap on the chest of a body with its arms held forward the spine); a
    ray that misses the mesh means what the nearest ray within ``tap_miss_pixels``
    that hits shows (:func:`_tapped_point`), and one farther from it the bone nearest
    the eye.  The untouched inner
    joints the mesh guessed on that bone, and any within ``tap_bend_radii`` local
    radii of the tap's point, become nodes first, and the bone is chosen again
    without them; then so do the untouched bends' joints at the ends of the chosen
    bone within ``tap_bend_radii``, and only then is a joint within
    ``tap_merge_radii`` "already there": such a refused tap puts those guesses back,
    so it leaves the rig as it is.
    """
    o, d = (x[0] for x in stroke.camera.rays(stroke.points))
    if not np.any(rig.parents >= 0):
        return False, None, "the rig has no bone to put a joint on"
    tapped = _tapped_point(mesh, stroke.camera, stroke.points[0], sp)
    chosen = _tapped_segment(mesh, rig, o, d, tapped, sp)
    if chosen is None:
        return False, None, "the tap's ray passes nowhere near the skeleton"
    # the untouched inner guesses of that bone, and those this near the tap on another
    # bone (a limb built twice side by side): the tap places that articulation, as it
    # does a bend's joint beside it (below)
    point, r, _ = chosen
    before = rig.state()  # a refused tap leaves the rig as it is (sketch-format)
    guesses = set(_inner_guesses(rig, chosen[2])) | {
        rig.ids[x] for x in rig.articulations()
        if rig.guess(int(x), "inner") and rig.degree(int(x)) == 2
        and np.linalg.norm(rig.pos[x] - point) <= sp.tap_bend_radii * r}
    if guesses:
        for jid in sorted(guesses):
            rig.guessed.pop(jid, None)
            _make_node(rig, rig.ids.index(jid))
        chosen = _tapped_segment(mesh, rig, o, d, tapped, sp)
    point, r, c = chosen
    # a bend's joint at an end of the tapped bone, this near, is the method's guess of the
    # articulation the tap places: one elbow, not two joints a radius or so apart, and
    # the user's where they tapped, even on top of the guess (a guess is no joint the
    # user has, so the tap is not one "already there")
    bends = [x for x in _bone_ends(rig, c) if rig.guess(x, "bend") and rig.degree(x) == 2
             and np.linalg.norm(rig.pos[x] - point) <= sp.tap_bend_radii * r]
    if bends:
        for jid in [rig.ids[x] for x in bends]:
            rig.guessed.pop(jid, None)
            _make_node(rig, rig.ids.index(jid))
        point, r, c = _tapped_segment(mesh, rig, o, d, tapped, sp)
    art = rig.articulations()
    gap = np.linalg.norm(rig.pos[art] - point, axis=1)
    near = int(np.argmin(gap))
    if gap[near] <= sp.tap_merge_radii * r:
        # the user tapped where a guess of the method put a joint on another bone: the
        # user's joint from now on, which a later tap beside it leaves alone
        jid = rig.ids[int(art[near])]
        rig.restore(before)  # the guesses made nodes above are joints again
        kept = rig.guessed.pop(jid, None) is not None
        return False, None, (f"joint {int(art[near])} is already there (within "
                             f"{sp.tap_merge_radii:g} local radius)"
                             + (": kept as yours, later taps leave it" if kept else ""))
    for x in (int(rig.parents[c]), c):
        if rig.kinds[x] == "node" and np.linalg.norm(rig.pos[x] - point) <= sp.tap_snap_radii * r:
            rig.kinds[x] = "joint"
            rig.pos[x] = point
            return True, x, ""
    return True, rig.insert(c, point), ""


def _inner_guesses(rig: _Rig, c: int) -> list:
    """Ids of the untouched inner guesses on the limb bone of segment ``parent(c) -> c``:
    the bone as built, walked both ways through nodes and such guesses."""
    out = []
    up = int(rig.parents[c])
    while rig.parents[up] >= 0 and (rig.kinds[up] == "node" or (
            rig.guess(up, "inner") and rig.degree(up) == 2)):
        if rig.kinds[up] != "node":
            out.append(rig.ids[up])
        up = int(rig.parents[up])
    down = c
    while len(rig.children(down)) == 1 and (rig.kinds[down] == "node" or (
            rig.guess(down, "inner") and rig.degree(down) == 2)):
        if rig.kinds[down] != "node":
            out.append(rig.ids[down])
        down = int(rig.children(down)[0])
    return out


def _tapped_point(mesh: Mesh, camera, pixel, sp):
    """The point a tap at ``pixel`` means: the middle of its ray's first stretch inside the
    mesh, as a stroke's point lies midway between its first two hits (4.2.1); or None.

    A ray that misses the mesh, but passes within ``tap_miss_pixels`` of its silhouette
    (a foot's sole tapped a pixel below it), means what the nearest ray that hits shows.
    """
    o, d = (x[0] for x in camera.rays(np.asarray(pixel, dtype=np.float64)[None]))
    point = _inside_on_ray(mesh, o, d, 0.0)
    reach = float(sp.tap_miss_pixels)
    if point is not None or reach <= 0:
        return point
    step = 0.5
    n = int(np.floor(reach / step))
    grid = step * np.arange(-n, n + 1, dtype=np.float64)
    off = np.stack(np.meshgrid(grid, grid, indexing="ij"), axis=-1).reshape(-1, 2)
    length = np.linalg.norm(off, axis=1)
    keep = (length > 0) & (length <= reach)
    off, length = off[keep], length[keep]
    order = np.lexsort((off[:, 1], off[:, 0], length))  # nearest first, ties in a fixed order
    origins, dirs = camera.rays(np.asarray(pixel, dtype=np.float64)[None] + off[order])
    ray, _, _ = surface_hits(mesh, origins, dirs)
    for k in np.unique(ray):  # ascending: the nearest rays that hit first
        point = _inside_on_ray(mesh, origins[k], dirs[k], 0.0)
        if point is not None:
            return point
    return None


def _tapped_segment(mesh: Mesh, rig: _Rig, o, d, tapped, sp):
    """``(point, local radius, child)``: where the tap's ray meets the bone it means, on
    the segment ``parent(child) -> child``; or None when it reaches no bone.  ``tapped``:
    the point the tap means (:func:`_tapped_point`), None when it shows no mesh."""
    child = np.flatnonzero(rig.parents >= 0)
    q, _, dist = segments_ray_closest(rig.pos[rig.parents[child]], rig.pos[child], o, d)
    radius = np.maximum(depth(mesh, q), 1e-12 * mesh.scale)
    # a bone is reached where any of its segments passes within reach of the ray (its
    # nearest segment may lie where the limb is thin, at a tip or a neck, another
    # within reach where it is thick); per bone, the nearest segment of those; of the
    # bones the ray reaches, the nearest to the eye (a tap on an arm in front of the
    # body means the arm)
    best = {}
    within = dist <= sp.edit_reach_radii * radius
    for k, c in enumerate(child):
        if not within[k]:
            continue
        bone = _bone_of(rig, int(c))
        if bone not in best or dist[k] < dist[best[bone]]:
            best[bone] = k
    reached = list(best.values())
    if not reached:
        return None
    if tapped is None:
        k = min(reached, key=lambda i: float((q[i] - o) @ d))
    else:
        # the ray's first inside stretch is what the user tapped, as a stroke's point
        # lies midway between its first two hits (4.2.1): the bone passing nearest it
        k = min(reached, key=lambda i: float(np.linalg.norm(q[i] - tapped)))
    return q[k], float(radius[k]), int(child[k])


def _bone_ends(rig: _Rig, c: int) -> list:
    """The two articulation joints (or a root, a leaf) at the ends of the bone that holds
    the segment ``parent(c) -> c``."""
    up = int(rig.parents[c])
    while rig.kinds[up] == "node" and rig.parents[up] >= 0:
        up = int(rig.parents[up])
    down = c
    while rig.kinds[down] == "node" and len(rig.children(down)) == 1:
        down = int(rig.children(down)[0])
    return [up, down]


def _bone_of(rig: _Rig, j: int) -> int:
    """The articulation joint (or root) a segment's bone starts at, going rootward."""
    p = int(rig.parents[j])
    while p >= 0 and rig.kinds[p] == "node" and rig.parents[p] >= 0:
        p = int(rig.parents[p])
    # the bone is named by its first articulation joint and its first segment's child
    first = j
    while int(rig.parents[first]) != p:
        first = int(rig.parents[first])
    return p * (len(rig.kinds) + 1) + first


def _picked_joint(mesh: Mesh, rig: _Rig, origin, direction, sp):
    """The articulation joint nearest a ray, among those it reaches; or None."""
    art = rig.articulations()
    if len(art) == 0:
        return None
    rel = rig.pos[art] - origin
    along = rel @ direction
    dist = np.linalg.norm(rel - along[:, None] * direction[None], axis=1)
    radius = np.maximum(depth(mesh, rig.pos[art]), 1e-12 * mesh.scale)
    ok = dist <= sp.edit_reach_radii * radius
    if not ok.any():
        return None
    cand = np.flatnonzero(ok)
    return int(art[cand[np.lexsort((along[cand], dist[cand]))[0]]])


def _move(mesh: Mesh, rig: _Rig, stroke: Stroke, sp):
    """The joint nearest the press's ray to the release's ray, at its depth, inside."""
    origins, dirs = stroke.camera.rays(stroke.points)
    j = _picked_joint(mesh, rig, origins[0], dirs[0], sp)
    if j is None:
        return False, None, "no joint near where the move started"
    view = stroke.camera.basis()[0]
    o, d = origins[1], dirs[1]
    old = rig.pos[j].copy()
    # on the release's ray, as deep along the view direction as the joint was
    s = float((old - o) @ view) / float(d @ view)
    target = o + s * d
    note = ""
    if not points_inside(mesh, target[None])[0]:
        on_ray = _inside_on_ray(mesh, o, d, s)
        if on_ray is None:
            # nothing of the mesh under the release: the inside point on the way back
            target = move_inside(mesh, target[None], toward=old[None])[0]
            note = "the release's ray misses the mesh: the joint stops at its surface"
        else:
            target = on_ray
    delta = target - old
    rig.pos[j] = target
    # the nodes of its bones follow, fully next to it and not at all at their far ends
    for chain in rig.chains_at(j):
        if len(chain) < 3:
            continue
        arc = arc_lengths(np.vstack([old[None], rig.pos[chain[1:]]]))
        if arc[-1] <= 0:
            continue
        w = 1.0 - arc[1:-1] / arc[-1]
        rig.pos[chain[1:-1]] += w[:, None] * delta[None]
    return True, j, note


def _inside_on_ray(mesh: Mesh, origin, direction, s: float):
    """The middle of the ray's inside stretch (between an entry and an exit) nearest ``s``."""
    ray, dist, _ = surface_hits(mesh, origin[None], direction[None])
    dist = np.unique(dist[ray == 0])
    if len(dist) < 2:
        return None
    lo, hi = dist[0:-1:2], dist[1::2]
    mid = 0.5 * (lo[:len(hi)] + hi)
    gap = np.where((lo[:len(hi)] <= s) & (s <= hi), 0.0,
                   np.minimum(np.abs(lo[:len(hi)] - s), np.abs(hi - s)))
    return origin + mid[int(np.argmin(gap))] * direction


def _remove(mesh: Mesh, rig: _Rig, stroke: Stroke, sp):
    """The joint nearest the ray becomes a node: its two bones are one."""
    o, d = (x[0] for x in stroke.camera.rays(stroke.points))
    j = _picked_joint(mesh, rig, o, d, sp)
    if j is None:
        return False, None, "no joint near where the removal was made"
    deg = rig.degree(j)
    if deg >= 3:
        return False, None, (f"joint {j} is a junction of {deg} bones: only a joint between "
                             "two bones can be removed")
    if deg <= 1:
        return False, None, (f"joint {j} is a free end: only a joint between two bones can be "
                             "removed")
    jid = rig.ids[j]
    _make_node(rig, j)
    return True, rig.ids.index(jid), ""


def _make_node(rig: _Rig, j: int) -> None:
    """Joint ``j`` (between two bones) becomes a node: its two bones are one."""
    rig.kinds[j] = "node"
    if rig.parents[j] < 0:
        # a root that is no articulation: the tree hangs from the far end of the longer of
        # the two bones it joined (a junction or a boundary joint rather than a free end)
        ends = [c[-1] for c in rig.chains_at(j)]
        ends.sort(key=lambda e: (rig.degree(e) <= 1, -np.linalg.norm(rig.pos[e] - rig.pos[j])))
        rig.reroot(ends[0])
