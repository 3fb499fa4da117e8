"""The skeleton under construction: joints, bones between them, and what each part is.

Every step of the extraction (:mod:`.extract`) adds to or edits one
:class:`State`; :mod:`.assembly` turns it into a :class:`~skeletor_core.types.Skeleton`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..types import Skeleton


@dataclass
class Joint:
    """An articulation joint: ``kind`` is ``junction``, ``boundary``, ``end`` or ``joint``."""

    position: np.ndarray
    kind: str
    part: int


@dataclass
class Bone:
    """A bone of ``part`` between two joints (indices into :attr:`State.joints`).

    ``nodes`` (m, 3) are its interior points, head to tail.
    """

    part: int
    head: int
    tail: int
    nodes: np.ndarray


@dataclass
class State:
    """Joints and bones so far, and per part its number of ends and its area."""

    joints: list = field(default_factory=list)
    bones: list = field(default_factory=list)
    part_kind: dict = field(default_factory=dict)  # part -> number of ends
    part_area: dict = field(default_factory=dict)
    chained: set = field(default_factory=set)  # parts drawn a stroke per bone
    end_to_end: set = field(default_factory=set)  # parts whose stroke meets another's
    meeting_junctions: set = field(default_factory=set)  # junctions where strokes meet
    drawn_ends: dict = field(default_factory=dict)  # part -> (2, 3) its drawn bone's ends
    fan_ends: dict = field(default_factory=dict)  # part -> (3,) end its strokes fan from
    tips: set = field(default_factory=set)  # junctions by a part's free end, not its ends
    merged: dict = field(default_factory=dict)  # joint -> the joint it became
    inner: list = field(default_factory=list)  # (joint, (m, 3) bone it was found on)
    bends: list = field(default_factory=list)  # joints a bend placed (split_bones)
    drawn_bends: dict = field(default_factory=dict)  # joint -> (bend, (3,) drawn bend point)

    def add_joint(self, position, kind, part) -> int:
        self.joints.append(Joint(np.asarray(position, dtype=np.float64), kind, int(part)))
        return len(self.joints) - 1

    def joint_of(self, joint: int) -> int:
        """The joint ``joint`` became (itself unless merged, :attr:`merged`)."""
        while joint in self.merged:
            joint = self.merged[joint]
        return joint

    def merge_joints(self, joints, position) -> int:
        """Make ``joints`` one joint at ``position``: the first, on every bone; its index."""
        keep = self.joint_of(joints[0])
        self.joints[keep].position = np.asarray(position, dtype=np.float64)
        for j in joints[1:]:
            j = self.joint_of(j)
            if j != keep:
                self.merged[j] = keep
        for b in self.bones:
            b.head, b.tail = self.joint_of(b.head), self.joint_of(b.tail)
        return keep

    def degrees(self) -> np.ndarray:
        """(J,) int64: the number of bones at each joint."""
        degree = np.zeros(len(self.joints), dtype=np.int64)
        for b in self.bones:
            degree[b.head] += 1
            degree[b.tail] += 1
        return degree

    def line(self, bone: Bone) -> np.ndarray:
        """(m + 2, 3): the bone as a polyline, head joint, nodes, tail joint."""
        return np.vstack([self.joints[bone.head].position[None], bone.nodes,
                          self.joints[bone.tail].position[None]])


@dataclass(frozen=True, eq=False)
class BuiltSkeleton(Skeleton):
    """The skeleton of the bone strokes, with where the mesh alone placed joints.

    ``inner`` holds ``(joint, line)`` per joint the mesh's proportions, waists,
    steps or bends put on a limb bone (:func:`.splitting.inner_joints`):
    its index and the (m, 3) bone it was found on.  A tap on that bone says
    where the bone's joints are, so when it is applied the joint edits turn
    those joints back into nodes first (:func:`.edits.apply_edits`), in
    session order: the rig of a session is the same whether its taps come
    with the strokes (a replay) or after the build (the app).  ``bends``
    holds the joints the bone's or the stroke's bends placed
    (:func:`.splitting.split_bones`): a tap next to one replaces it.  A joint
    a move or a removal acted on is no longer a guess.  The joint edits keep
    the guesses left on the skeleton they return, and mirror mode carries
    them, with their mirror images, through :func:`skeletor_core.mirror.symmetrize_skeleton`.
    """

    inner: tuple = ()
    bends: tuple = ()
