"""Posing: drags, linear blend skinning, Laplacian correction (thesis 2.6, 6.2.4, 7.1).

Contract used by the pipeline, the CLI and the app:

* ``drag(skeleton, pose, joint, target) -> Pose`` (``spec/pose-format.md``).
* ``pose_from_drags(skeleton, drags) -> Pose``.
* ``joint_transforms(skeleton, pose) -> (J, 3, 4)``; ``posed_joints(skeleton, pose) -> (J, 3)``.
* ``linear_blend_skinning(vertices, skeleton, weights, pose) -> (V, 3)``.
* ``LaplacianDeformer``: factor when a bone is selected, solve per frame.
* ``dual_quaternion_skinning(vertices, skeleton, weights, pose) -> (V, 3)``.
* ``deform_mesh(mesh, skeleton, weights, pose, method="laplacian"|"lbs"|"dqs") -> (V, 3)``.

Also: ``check.check_deformation`` (the deformation check), ``select_bone`` (root, tip, dynamic and fixed joints of 7.1),
``reset_bone``, ``reset_pose``, and the quality measures of
:mod:`skeletor_core.deform.intersections` (self-intersecting triangle pairs,
enclosed volume, edge-length change).
"""

from .intersections import (
    count_self_intersections,
    edge_length_change,
    enclosed_volume,
    self_intersecting_pairs,
)
from .dqs import dual_quaternion_skinning
from .laplacian import METHODS, LaplacianDeformer, deform_mesh
from .lbs import linear_blend_skinning
from .pose import (
    BoneSelection,
    drag,
    joint_transforms,
    pose_from_drags,
    posed_joints,
    reset_bone,
    reset_pose,
    select_bone,
)

__all__ = [
    "METHODS",
    "BoneSelection",
    "LaplacianDeformer",
    "count_self_intersections",
    "deform_mesh",
    "drag",
    "dual_quaternion_skinning",
    "edge_length_change",
    "enclosed_volume",
    "joint_transforms",
    "linear_blend_skinning",
    "pose_from_drags",
    "posed_joints",
    "reset_bone",
    "reset_pose",
    "select_bone",
    "self_intersecting_pairs",
]
