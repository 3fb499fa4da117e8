"""Mesh segmentation by multiple-region growing (thesis ch. 5).

Contract used by the pipeline and the app:

* ``segment(mesh, reference_bones, params=None) -> Segmentation``: one part
  per reference bone, part ``i`` grown from bone ``i``; the metric is
  ``params.segmentation.metric`` (Eq. 5.4.6 by default, or Eq. 5.4.2).
* ``find_boundaries(mesh, face_labels) -> tuple[Boundary]`` (6.2.2).
"""
