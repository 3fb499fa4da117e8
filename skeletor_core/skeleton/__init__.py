"""Skeleton extraction (thesis ch. 6): level-set diagrams, junctions, smoothing, assembly.

Contract used by the pipeline and the app:

* ``extract_skeleton(mesh, segmentation, reference_bones, params=None) -> Skeleton``.
* ``metrics.smoothness_error(skeleton) -> (per_bone, mean)``: E_smo, Eq. 6.4.1.
* ``metrics.skin_mapping_error(mesh, skeleton, weights) -> (per_joint, mean)``:
  E_ori, Eq. 6.4.2-6.4.4.
"""

from .extract import extract_skeleton, joint_names, part_homes

__all__ = ["extract_skeleton", "joint_names", "part_homes"]
