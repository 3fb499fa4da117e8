"""Skin mapping and blend weights (thesis 6.2.4, Eq. 6.2.2).

Contract used by the pipeline and the app:

* ``skin(mesh, segmentation, skeleton, params=None) -> SkinWeights``.
"""

from .weights import part_nodes, segment_joint, skin

__all__ = ["part_nodes", "segment_joint", "skin"]
