"""Mesh segmentation by multiple-region growing (thesis ch. 5).

Contract used by the pipeline and the app:

* ``segment(mesh, reference_bones, params=None) -> Segmentation``: one part
  per reference bone, part ``i`` grown from bone ``i``; the metric is
  ``params.segmentation.metric`` (Eq. 5.4.6 by default, or Eq. 5.4.2).
* ``find_boundaries(mesh, face_labels) -> tuple[Boundary]`` (6.2.2).

Modules: :mod:`.metric` (the static terms, vectorised), :mod:`.growing` (the
priority-queue growth and the boundary-angle term), :mod:`.segment` (seeds,
metrics, seedless components, connected parts), :mod:`.boundaries`.
"""

from .boundaries import find_boundaries
from .segment import segment

__all__ = ["segment", "find_boundaries"]
