"""Posing: drags, linear blend skinning, Laplacian correction (thesis 2.6, 6.2.4, 7.1).

Contract used by the pipeline, the CLI and the app:

* ``drag(skeleton, pose, joint, target) -> Pose`` (``spec/pose-format.md``).
* ``pose_from_drags(skeleton, drags) -> Pose``.
* ``joint_transforms(skeleton, pose) -> (J, 3, 4)``; ``posed_joints(skeleton, pose) -> (J, 3)``.
* ``linear_blend_skinning(vertices, skeleton, weights, pose) -> (V, 3)``.
* ``LaplacianDeformer``: factor when a bone is selected, solve per frame.
* ``deform_mesh(mesh, skeleton, weights, pose, method="laplacian", params=None) -> (V, 3)``.
"""
