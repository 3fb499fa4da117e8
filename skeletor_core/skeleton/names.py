"""Names a person reads and a retargeting tool maps (``spec/report-format.md``, ``name``).

Where the skeleton has a biped's structure (a spine with a head, two arms and
two legs), its joints take the VRM 1.0 humanoid bone names (``hips``,
``spine``, ``chest``, ``neck``, ``head``, ``leftUpperArm``... ``rightFoot``)
and the tree is re-rooted at the hips, as every humanoid rig is.  Other
joints get structural names (``tail``, ``front_leg.001.L``) with ``.L`` /
``.R`` suffixes where the symmetry plane pairs them, the way Blender's
mirror tools expect.  Left is the character's left for the declared
:class:`~skeletor_core.types.Orientation` (``up x front``).  Bone nodes are
named after the joint at the head of their bone (``spine.node1``).

The exported armature adds a joint per branch of the root and of each
junction, at its hub (:mod:`skeletor_core.skeleton.armature`); it is named
after the hub and the branch's first joint, joined by ``-``, which no name
here holds (``hips-spine``, ``hips-leftUpperLeg``, ``chest-leftShoulder``,
``root-arm.L``): a humanoid name stays on the joint a retargeting tool
expects, and the branch joints are the intermediates VRM allows between
``hips`` and ``spine`` or ``chest`` and a shoulder.

The names depend only on the skeleton, the orientation and the plane, so a
rebuild of the same session gives the same names.  Detection and naming work
on the articulation joints (every kind but ``node``); lengths are measured
along the bones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Params
from ..types import Orientation, Skeleton, SkinWeights
from .rooting import join_roots, promote_branch_starts, promote_part_entries, reroot

__all__ = ["Biped", "find_biped", "name_joints", "animator_skeleton", "branch_joint_name",
           "HUMANOID_BONES"]

#: The VRM 1.0 humanoid bones this module assigns (the required ones and the usual extras).
HUMANOID_BONES = (
    "hips", "spine", "chest", "upperChest", "neck", "head",
    "leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
    "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "leftToes",
    "rightUpperLeg", "rightLowerLeg", "rightFoot", "rightToes",
)


@dataclass(frozen=True)
class Biped:
    """Where a biped's parts are in a skeleton (articulation joint indices).

    ``spine`` runs from the hips (first) to the head's tip (last); each limb
    runs from the joint after its attachment on the spine to its tip.
    """

    hips: int
    spine: tuple
    left_arm: tuple
    right_arm: tuple
    left_leg: tuple
    right_leg: tuple
    chest: int


class _Tree:
    """The articulation tree of a skeleton: neighbours and lengths along the bones."""

    def __init__(self, skeleton: Skeleton):
        self.sk = skeleton
        n = skeleton.n_joints
        self.art = np.array([k != "node" or skeleton.parents[j] < 0
                             for j, k in enumerate(skeleton.kinds)])
        seg = np.zeros(n)
        has = skeleton.parents >= 0
        seg[has] = np.linalg.norm(skeleton.positions[has] -
                                  skeleton.positions[skeleton.parents[has]], axis=1)
        self.depth = np.zeros(n)  # length along the bones from the root
        up = np.full(n, -1, dtype=np.int64)  # nearest articulation ancestor
        for j in range(n):
            p = int(skeleton.parents[j])
            if p >= 0:
                self.depth[j] = self.depth[p] + seg[j]
                up[j] = p if self.art[p] else up[p]
        self.up = up
        self.nbrs = {int(j): [] for j in np.flatnonzero(self.art)}
        for j in self.nbrs:
            if up[j] >= 0:
                self.nbrs[j].append(int(up[j]))
                self.nbrs[int(up[j])].append(j)

    def leaves(self) -> list:
        return [j for j, nb in self.nbrs.items() if len(nb) == 1]

    def path(self, a: int, b: int) -> list:
        """Articulation joints from ``a`` to ``b`` (both included)."""
        prev = {a: None}
        queue = [a]
        for u in queue:
            if u == b:
                break
            for v in self.nbrs[u]:
                if v not in prev:
                    prev[v] = u
                    queue.append(v)
        out = [b]
        while out[-1] != a:
            out.append(prev[out[-1]])
        return out[::-1]

    def length(self, path: list) -> np.ndarray:
        """Cumulative length along the bones of an articulation path."""
        d = self.depth[np.asarray(path)]
        steps = np.abs(np.diff(d))
        return np.concatenate([[0.0], np.cumsum(steps)])


def _lateral(positions: np.ndarray, orientation: Orientation, plane, centre) -> np.ndarray:
    """Signed distance toward the character's left: from the plane, or from ``centre``."""
    left = orientation.left_vector
    if plane is not None:
        n = np.asarray(plane.normal, dtype=np.float64)
        if abs(n @ left) >= np.cos(np.radians(35.0)):
            sign = 1.0 if n @ left > 0 else -1.0
            return sign * np.asarray(plane.signed_distance(positions))
    return (positions - centre) @ left


def find_biped(skeleton: Skeleton, orientation: Orientation | None = None, plane=None,
               params: Params | None = None) -> Biped | None:
    """The biped structure of a skeleton, or ``None`` when it has none.

    Feet: of the low tips (near the lowest, along up), the two farthest apart
    sideways.  Hips: the joint on the path between the feet where most other
    tips hang.  Head: among those, the tip highest and nearest the midline.
    Arms: on each side, the longest chain that hangs from the spine above the
    hips.  Every part must be where a standing biped has it: feet well below
    the hips, arms of some length on both sides.
    """
    orientation = orientation or Orientation()
    sp = (params or Params()).naming
    tree = _Tree(skeleton)
    leaves = tree.leaves()
    if len(leaves) < 5:
        return None
    pos = skeleton.positions
    up, left = orientation.up_vector, orientation.left_vector
    h = pos @ up
    extent = float(np.ptp(pos @ np.stack([up, left, orientation.front_vector]).T, axis=0).max())
    if extent <= 0:
        return None
    by_height = sorted(leaves, key=lambda j: (h[j], j))
    low = [j for j in by_height if h[j] <= h[by_height[0]] + sp.foot_height_band * extent]
    if len(low) < 2:
        return None
    # of the low tips, the two farthest apart sideways (a tip at the crotch, between the
    # feet and as low, is no foot)
    side = pos[low] @ left
    f1, f2 = (low[int(np.argmin(side))], low[int(np.argmax(side))])
    if abs((pos[f2] - pos[f1]) @ left) < sp.min_lateral * extent:
        return None
    lat = _lateral(pos, orientation, plane, 0.5 * (pos[f1] + pos[f2]))
    if lat[f1] * lat[f2] >= 0:
        return None
    feet = tuple(sorted((f1, f2), key=lambda j: -lat[j]))  # left foot first
    between = tree.path(feet[0], feet[1])
    on_path = set(between)
    attach = {}
    for leaf in leaves:
        if leaf in feet:
            continue
        for v in tree.path(leaf, feet[0]):
            if v in on_path:
                attach[leaf] = v
                break
    if not attach:
        return None
    counts = {}
    for v in attach.values():
        counts[v] = counts.get(v, 0) + 1
    hips = max(counts, key=lambda v: (counts[v], -abs(between.index(v) - len(between) / 2), -v))
    upper = [leaf for leaf, v in attach.items() if v == hips]
    if len(upper) < 3 or h[hips] < max(h[f1], h[f2]) + sp.min_leg_height * extent:
        return None
    head = max(upper, key=lambda j: (h[j] - 2.0 * abs(lat[j]), -j))
    spine = tree.path(hips, head)
    rise = pos[head] - pos[hips]
    if len(spine) < 2 or rise @ up < np.cos(np.radians(sp.max_spine_tilt_deg)) * \
            np.linalg.norm(rise):
        return None  # a spine that runs along the ground is a quadruped's
    index_on_spine = {v: k for k, v in enumerate(spine)}
    arms = {1: [], -1: []}
    for leaf in upper:
        if leaf == head:
            continue
        chain = tree.path(leaf, head)
        at = next((v for v in chain if v in index_on_spine), None)
        if at is None or index_on_spine[at] == 0:
            continue
        limb = tree.path(at, leaf)[1:]
        length = float(tree.length([at] + limb)[-1])
        side = 1 if lat[leaf] > 0 else -1
        arms[side].append((length, index_on_spine[at], leaf, tuple(limb)))
    if not arms[1] or not arms[-1]:
        return None
    left_arm = max(arms[1])
    right_arm = max(arms[-1])
    if min(left_arm[0], right_arm[0]) < sp.min_arm_length * extent:
        return None
    foot_level = max(h[f1], h[f2])
    if min(h[left_arm[2]], h[right_arm[2]]) < foot_level + sp.min_hand_height * extent:
        return None  # "arms" that reach the ground are front legs
    chest = spine[max(left_arm[1], right_arm[1])]
    legs = []
    for foot in feet:
        chain = tree.path(hips, foot)[1:]
        legs.append(tuple(chain))
    if any(len(leg) < 1 for leg in legs):
        return None
    limbs = [set(left_arm[3]), set(right_arm[3]), set(legs[0]), set(legs[1])]
    if sum(len(x) for x in limbs) != len(set().union(*limbs)) or \
            set().union(*limbs) & set(spine):
        return None  # limbs that share joints: a tangled skeleton, not a biped's
    return Biped(hips=int(hips), spine=tuple(int(v) for v in spine),
                 left_arm=left_arm[3], right_arm=right_arm[3], left_leg=legs[0],
                 right_leg=legs[1], chest=int(chest))


def _give(names: list, j: int, name: str) -> None:
    """Name joint ``j`` unless it has a name or the name is taken (a tangled skeleton)."""
    if names[j] is None and name not in names:
        names[j] = name


def _limb_names(tree: _Tree, base: int, chain: tuple, names: list, side: str, kind: str,
                sp) -> None:
    """Humanoid names along an arm or a leg.

    ``chain`` runs from the joint after ``base`` (the chest or the hips) to
    the tip.  The upper arm (leg) starts where the chain enters the limb's
    own part (the boundary joint of the segmentation), or else just before
    the elbow (knee); the elbow (knee) is the joint after it nearest its
    usual place along the limb, measured from ``base``; the wrist (ankle) the
    joint nearest its place farther out, else the tip.  An arm's first joint
    before the upper arm is the shoulder (the clavicle), a leg's the pelvis.
    """
    if kind == "arm":
        upper, lower, end, before = "UpperArm", "LowerArm", "Hand", f"{side}Shoulder"
        mid, far = sp.elbow_fraction, sp.wrist_fraction
    else:
        upper, lower, end = "UpperLeg", "LowerLeg", "Foot"
        before = f"pelvis.{'L' if side == 'left' else 'R'}"
        mid, far = sp.knee_fraction, sp.ankle_fraction
    chain = list(chain)
    s = tree.length([base] + chain)[1:]
    t = s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(chain))
    tol = sp.limb_fraction_tolerance
    parts = tree.sk.parts
    # the bone into chain[k] lies in parts[chain[k]]; the limb's part begins where the bones
    # leave the part of the chest (hips), parts[base]
    if parts[chain[0]] != parts[base]:
        entry = 0
    else:
        entry = next((k for k in range(len(chain) - 1) if parts[chain[k + 1]] != parts[base]),
                     None)
    first = 1 if entry is None else entry + 1
    inner = [k for k in range(first, len(chain) - 1) if abs(t[k] - mid) <= tol]
    if not inner:  # no elbow or knee: one bone from the upper joint to the tip
        u = 0 if entry is None else entry
        _give(names, chain[u], f"{side}{upper}")
        if len(chain) > u + 1:
            _give(names, chain[-1], f"{side}{end}")
        e = None
    else:
        e = min(inner, key=lambda k: (abs(t[k] - mid), k))
        u = e - 1 if entry is None else entry
        _give(names, chain[e], f"{side}{lower}")
        _give(names, chain[u], f"{side}{upper}")
        for k in range(u + 1, e):
            _give(names, chain[k], f"{side}{upper}.{k - u:03d}")
        after = [k for k in range(e + 1, len(chain)) if abs(t[k] - far) <= tol]
        w = min(after, key=lambda k: (abs(t[k] - far), -k)) if after else len(chain) - 1
        _give(names, chain[w], f"{side}{end}")
        for k in range(e + 1, w):
            _give(names, chain[k], f"{side}{lower}.{k - e:03d}")
        if kind == "leg" and w + 1 < len(chain) - 1:
            _give(names, chain[w + 1], f"{side}Toes")
    for k in range(u):  # between the chest (hips) and the upper limb
        _give(names, chain[k], before if k == 0 else f"{_split_side(before)[0]}.{k:03d}" + \
            _split_side(before)[1])


def _humanoid_names(tree: _Tree, biped: Biped, names: list, sp) -> None:
    spine = list(biped.spine)
    _give(names, biped.hips, "hips")
    c = spine.index(biped.chest)
    torso = spine[1:c + 1]
    labels = {1: ["spine"], 2: ["spine", "chest"], 3: ["spine", "chest", "upperChest"]}
    if len(torso) <= 3:
        for v, label in zip(torso, labels[len(torso)]):
            _give(names, v, label)
    else:
        _give(names, torso[0], "spine")
        for k, v in enumerate(torso[1:-2], start=1):
            _give(names, v, f"spine.{k:03d}")
        _give(names, torso[-2], "chest")
        _give(names, torso[-1], "upperChest")
    neck = spine[c + 1:]
    if len(neck) == 1 or len(neck) == 2:
        _give(names, neck[0], "head")
    elif len(neck) >= 3:
        _give(names, neck[0], "neck")
        for k, v in enumerate(neck[1:-2], start=1):
            _give(names, v, f"neck.{k:03d}")
        _give(names, neck[-2], "head")
    for chain, side, kind in ((biped.left_arm, "left", "arm"), (biped.right_arm, "right", "arm"),
                              (biped.left_leg, "left", "leg"), (biped.right_leg, "right", "leg")):
        _limb_names(tree, int(tree.up[chain[0]]), chain, names, side, kind, sp)


def _structural_names(tree: _Tree, orientation: Orientation, plane, names: list, sp) -> None:
    """Names for the articulation joints still without one, chain by chain."""
    sk = tree.sk
    pos = sk.positions
    up, front = orientation.up_vector, orientation.front_vector
    extent = float(np.ptp(pos, axis=0).max()) or 1.0
    root = int(sk.roots[0])
    lat = _lateral(pos, orientation, plane, pos[root])
    h = pos @ up
    # chains: from a junction (or the root) down to the next junction or tip
    chains = []
    for start in sorted(tree.nbrs):
        if start != root and len(tree.nbrs[start]) == 2:
            continue
        for nb in tree.nbrs[start]:
            if tree.up[nb] != start:
                continue
            chain = [nb]
            while len(tree.nbrs[chain[-1]]) == 2:
                nxt = [v for v in tree.nbrs[chain[-1]] if tree.up[v] == chain[-1]]
                chain.append(nxt[0])
            chains.append((start, chain))
    if names[root] is None:
        names[root] = "root"
    tol = sp.midline_tolerance * extent
    leg_ends = [c[-1] for _, c in chains if not tree.nbrs[c[-1]][1:] and
                h[c[-1]] <= h.min() + sp.foot_height_band * extent]
    mid_front = float(np.mean(pos[leg_ends] @ front)) if leg_ends else 0.0
    groups = {}
    for start, chain in chains:
        todo = [j for j in chain if names[j] is None]
        if len(todo) < len(chain):
            continue  # a humanoid limb: what it leaves unnamed follows its named joints
        end = chain[-1]
        leaf = len(tree.nbrs[end]) == 1
        d = pos[end] - pos[start]
        central = abs(lat[end]) <= tol and abs(lat[chain[0]]) <= tol
        named_parent = names[start] if names[start] not in (None, "root") else None
        if named_parent is not None and not central:
            base = named_parent
        elif central:
            if not leaf:
                base = "spine"
            elif d @ front < -0.3 * np.linalg.norm(d):
                base = "tail"
            elif d @ up < -0.5 * np.linalg.norm(d):
                base = "limb"
            else:
                base = "head" if named_parent is None else named_parent
        elif leaf and h[end] <= h.min() + sp.foot_height_band * extent:
            base = "leg"
            if len(leg_ends) > 2:
                base = "front_leg" if pos[end] @ front > mid_front else "hind_leg"
        else:
            base = "arm" if leaf else "limb"
        side = "" if central else ("L" if lat[end] > 0 else "R")
        groups.setdefault((base, side), []).append((start, chain, todo))
    def mirror(p):
        """(n, 3) points mirrored to the other side."""
        if plane is not None:
            return np.asarray(plane.reflect(p))
        return p - 2.0 * ((p - pos[root]) @ orientation.left_vector)[:, None] * \
            orientation.left_vector

    # pair left and right chains by the mirror image of their tips
    pairs = {}
    for (base, side), items in groups.items():
        if side != "L" or (base, "R") not in groups:
            continue
        right = list(groups[(base, "R")])
        for _start, chain, _todo in items:
            if not right:
                break
            mirrored = mirror(pos[chain[-1]][None])[0]
            k = int(np.argmin([np.linalg.norm(pos[c[-1]] - mirrored) for _, c, _ in right]))
            if np.linalg.norm(pos[right[k][1][-1]] - mirrored) <= sp.mirror_tolerance * extent:
                pairs[chain[0]] = right.pop(k)[1][0]
    counters = {}
    for (base, side), items in sorted(groups.items()):
        items = sorted(items, key=lambda it: (-(pos[it[1][-1]] @ front), -h[it[1][-1]],
                                              it[1][0]))
        for _start, chain, _todo in items:
            paired = chain[0] in pairs
            if side == "R" and chain[0] in pairs.values():
                continue  # named with its left partner
            key = (base, "LR" if paired else "")
            counters[key] = counters.get(key, 0) + 1
            label = base if counters[key] == 1 else f"{base}{counters[key]}"
            _chain_names(names, chain, label, "L" if paired else "")
            if paired:
                partner = next(c for _, c, _ in groups[(base, "R")] if c[0] == pairs[chain[0]])
                _partner_names(names, pos, chain, partner, mirror,
                               sp.mirror_tolerance * extent)


def _partner_names(names: list, pos: np.ndarray, left: list, right: list, mirror,
                   gap: float) -> None:
    """Name the right chain of a .L / .R pair after its left partner, joint by joint.

    The joints are matched in order by the mirror images of the left ones (the
    cheapest monotone alignment, a joint left out costing ``gap``), not by index: a
    chain with one joint more (a hip stub) would pair a thigh with its partner's hip.
    A right joint with no partner is named after the matched joint before it (or the
    chain's first name), with ``.extra``.
    """
    left = [j for j in left if names[j] is not None and names[j].endswith(".L")]
    right = [j for j in right if names[j] is None]
    if not right:
        return
    cost = (np.linalg.norm(mirror(pos[left])[:, None] - pos[right][None], axis=2)
            if left else np.zeros((0, len(right))))
    m, n = cost.shape
    best = np.zeros((m + 1, n + 1))
    best[:, 0] = gap * np.arange(m + 1)
    best[0, :] = gap * np.arange(n + 1)
    for i in range(1, m + 1):
        for k in range(1, n + 1):
            best[i, k] = min(best[i - 1, k - 1] + cost[i - 1, k - 1],
                             best[i - 1, k] + gap, best[i, k - 1] + gap)
    partner = {}
    i, k = m, n
    while i > 0 and k > 0:
        if best[i, k] == best[i - 1, k - 1] + cost[i - 1, k - 1]:
            partner[right[k - 1]] = left[i - 1]
            i, k = i - 1, k - 1
        elif best[i, k] == best[i - 1, k] + gap:
            i -= 1
        else:
            k -= 1
    stem = names[left[0]][:-2] if left else "limb"
    extras = 0
    for j in right:
        if j in partner:
            names[j] = names[partner[j]][:-2] + ".R"
            stem = names[partner[j]][:-2]
        else:
            extras += 1
            names[j] = f"{stem}.extra{'' if extras == 1 else extras}.R"


def _chain_names(names: list, chain: list, label: str, side: str) -> None:
    suffix = f".{side}" if side else ""
    k = 0
    for j in chain:
        if names[j] is not None:
            continue
        names[j] = f"{label}{suffix}" if k == 0 else f"{label}.{k:03d}{suffix}"
        k += 1


def name_joints(skeleton: Skeleton, orientation: Orientation | None = None, plane=None,
                biped: Biped | None = None, params: Params | None = None) -> tuple:
    """A unique, readable name for every joint and node (see the module notes)."""
    orientation = orientation or Orientation()
    sp = (params or Params()).naming
    tree = _Tree(skeleton)
    names: list = [None] * skeleton.n_joints
    if biped is not None:
        _humanoid_names(tree, biped, names, sp)
    _structural_names(tree, orientation, plane, names, sp)
    _extra_names(tree, orientation, plane, names, sp)
    counts = {}
    for j in range(skeleton.n_joints):  # nodes: after the joint at the head of their bone
        if not tree.art[j]:
            head = names[tree.up[j]]
            counts[head] = counts.get(head, 0) + 1
            names[j] = f"{head}.node{counts[head]}"
    return _unique(names)


def _extra_names(tree: _Tree, orientation: Orientation, plane, names: list, sp) -> None:
    """Names for articulation joints left over inside named limbs (fingers, ears, extras).

    A run that continues a named joint alone counts on from it (``spine.001``,
    ``spine.002``); runs that branch off a named joint are numbered
    (``leftHand_1``, ``leftHand_2``), each along its length; a tip is the
    ``_end`` of what leads to it.  The side suffix follows the named joint,
    or the side of the branch when it leaves the midline.
    """
    sk = tree.sk
    pos = sk.positions
    extent = float(np.ptp(pos, axis=0).max()) or 1.0
    lat = _lateral(pos, orientation, plane, pos[int(sk.roots[0])])
    front, up = orientation.front_vector, orientation.up_vector
    kids = {j: [c for c in nb if tree.up[c] == j] for j, nb in tree.nbrs.items()}
    taken = {n for n in names if n is not None}
    for p in sorted(tree.nbrs):  # parents come first
        if names[p] is None:
            continue
        todo = sorted((c for c in kids[p] if names[c] is None),
                      key=lambda c: (-(pos[c] @ front), -(pos[c] @ up), c))
        stem, side = _split_side(names[p])
        numbers = {}
        for c in todo:
            branch_side = side
            if not side and not stem.startswith(("left", "right")) and \
                    abs(lat[c]) > sp.midline_tolerance * extent:
                branch_side = ".L" if lat[c] > 0 else ".R"
            b = numbers[branch_side] = numbers.get(branch_side, 0) + 1  # mirrored: same number
            run = [c]
            while len(kids[run[-1]]) == 1 and names[kids[run[-1]][0]] is None:
                run.append(kids[run[-1]][0])
            if len(run) == 1 and not kids[c]:
                branch_side = side  # a tip is the end of the bone before it
            labels = None
            if len(kids[p]) == 1:  # a continuation: count on from the named joint
                base, dot, number = stem.rpartition(".")
                start = int(number) if dot and number.isdigit() else 0
                label = base if dot and number.isdigit() else stem
                labels = [f"{label}.{start + 1 + k:03d}{branch_side}" for k in range(len(run))]
                if taken.intersection(labels):
                    labels = None
            while labels is None or taken.intersection(labels):
                label = f"{stem}_{b}"
                labels = [f"{label}{branch_side}"] + [f"{label}.{k:03d}{branch_side}"
                                                      for k in range(1, len(run))]
                b += 1
            labels = [n[:-len(branch_side)] if branch_side else n for n in labels]
            for k, (j, name) in enumerate(zip(run, labels)):
                tip = len(kids[j]) == 0 and k == len(run) - 1
                if tip:
                    name = f"{names[run[k - 1]] if k else names[p]}"
                    name = _split_side(name)[0] + "_end"
                names[j] = name + branch_side
                taken.add(names[j])


def branch_joint_name(root: str, first: str, taken) -> str:
    """The name of the armature joint that turns a hub's branch toward joint ``first``.

    The hub is the root or a junction, named ``root``.

    ``root-first`` keeps ``first``'s side suffix at the end (Blender's mirror
    tools read it there); a name in ``taken`` (a user's rename) gets a number.
    """
    stem, side = _split_side(first)
    name, k = f"{root}-{stem}{side}", 1
    while name in taken:
        name = f"{root}-{stem}.{k:03d}{side}"
        k += 1
    return name


def _split_side(name: str) -> tuple:
    """``("arm.001", ".L")`` for ``"arm.001.L"``; ``(name, "")`` without a side suffix."""
    if name.endswith((".L", ".R")):
        return name[:-2], name[-2:]
    return name, ""


def _unique(names: list) -> tuple:
    seen, out = set(), []
    for name in names:
        candidate, k = name, 1
        stem, side = _split_side(name)
        while candidate in seen:
            candidate = f"{stem}.{k:03d}{side}"
            k += 1
        seen.add(candidate)
        out.append(candidate)
    return tuple(out)


def animator_skeleton(skeleton: Skeleton, weights: SkinWeights | None,
                      orientation: Orientation | None = None, plane=None,
                      renames: dict | None = None, params: Params | None = None,
                      segmentation=None, mesh=None):
    """One tree, a joint at every part entry, rooted at a biped's hips, named.

    Parameters
    ----------
    skeleton : Skeleton
    weights : SkinWeights or None
        Re-keyed with the tree (every vertex follows the same piece of bone).
    orientation : Orientation, optional
        Up and front of the character (glTF's by default).
    plane : object with ``normal``, ``signed_distance`` and ``reflect``, optional
        The mesh's left-right symmetry plane, which pairs ``.L`` and ``.R``.
    renames : dict, optional
        ``{automatic name: user's name}``, applied last; the names must stay unique.
    segmentation : Segmentation, optional
        Its boundaries place the joint of a limb that starts at a junction.
    mesh : Mesh, optional
        Where given, a pivot that repeats its one child's place is dropped
        (:func:`.assembly.one_pivot_per_place`, ``skeleton.pivot_merge_radii``).

    Returns
    -------
    skeleton : Skeleton
    weights : SkinWeights or None
    biped : Biped or None
        Indices into the returned skeleton.
    index_of : (J,) int64
        For each joint of the input, its index in the returned skeleton (two
        joints of touching trees become one).
    """
    skeleton, weights, index_of = join_roots(skeleton, weights)
    skeleton = promote_part_entries(skeleton, segmentation)
    biped = find_biped(skeleton, orientation, plane, params)
    if biped is not None and skeleton.parents[biped.hips] >= 0:
        skeleton, weights, turned = reroot(skeleton, weights, biped.hips)
        rank = np.empty(len(turned), dtype=np.int64)
        rank[turned] = np.arange(len(turned))
        index_of = rank[index_of]
    params = params or Params()
    skeleton = promote_branch_starts(skeleton, params.naming.spine_joint_fraction)
    if mesh is not None:
        from .assembly import one_pivot_per_place

        skeleton, weights, merged = one_pivot_per_place(mesh, skeleton, weights,
                                                        params.skeleton.pivot_merge_radii)
        index_of = merged[index_of]
    biped = find_biped(skeleton, orientation, plane, params)
    names = name_joints(skeleton, orientation, plane, biped, params)
    if renames:
        names = apply_renames(names, renames)
    skeleton = Skeleton(skeleton.positions, skeleton.parents, skeleton.kinds, skeleton.parts,
                        names)
    return skeleton, weights, biped, index_of


def apply_renames(names: tuple, renames: dict) -> tuple:
    """``names`` with the user's renames applied.

    A user's name wins over an automatic one: a joint whose automatic name is one
    the user gave another joint (the strokes changed, or an undo brought a joint
    back) takes ``name.auto`` (``.auto2``, ...; before a side suffix), no chain
    position a retargeting tool would read, so a session the app saved always
    replays.  Two joints the user gave one name
    are refused.

    Raises
    ------
    ValueError
        A new name is empty, or the user gave two joints the same name.
    """
    out = list(names)
    index = {n: k for k, n in enumerate(names)}
    given = set()
    for old, new in renames.items():
        new = str(new).strip()
        if old not in index:
            continue  # the joint is gone (the strokes changed); the rename lapses
        if not new:
            raise ValueError(f"joint {old!r}: a name cannot be empty")
        out[index[old]] = new
        given.add(index[old])
    mine = [out[k] for k in sorted(given)]
    if len(set(mine)) != len(mine):
        dup = sorted({n for n in mine if mine.count(n) > 1})
        raise ValueError(f"joint names must be unique; {', '.join(map(repr, dup))} repeats")
    taken = set(out)
    for k, n in enumerate(out):
        if k not in given and n in mine:
            stem, side = _split_side(n)
            c, name = 1, f"{stem}.auto{side}"
            while name in taken:
                c += 1
                name = f"{stem}.auto{c}{side}"
            out[k] = name
            taken.add(name)
    return tuple(out)
