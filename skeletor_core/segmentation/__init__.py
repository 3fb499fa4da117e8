"""Mesh segmentation by multiple-region growing (thesis ch. 5).

Contract used by the pipeline and the app:

* ``segment(mesh, reference_bones, params=None) -> Segmentation``: one part
  per reference bone, part ``i`` grown from bone ``i``; the metric is
  ``params.segmentation.metric`` (Eq. 5.4.6 by default, or Eq. 5.4.2).
* ``find_boundaries(mesh, face_labels) -> tuple[Boundary]`` (6.2.2).

Modules: :mod:`.metric` (the static terms, vectorised), :mod:`.growing` (the
priority-queue growth and the boundary-angle term), :mod:`.segment` (seeds,
metrics, seedless components, connected parts), :mod:`.boundaries`.

Readings of the thesis where it is ambiguous (each documented where it is
implemented):

* The integrals over the path ``Gamma`` of Eq. 5.4.6 are taken over one step,
  from the region's triangle to the candidate, as the thesis' own discrete
  form Eq. 5.4.2 does; nothing is accumulated from the seeds (footnote 11),
  so the growth is a flooding in which concave folds (C) are barriers
  (:func:`.segment.metric_costs`).
* ``f1`` (Eq. 5.4.4) measures the angle between the normal and the line *from
  the face to* the nearest point of the bone: -1 (cheap) on a limb around its
  bone, 0 or more for body faces beside a limb's bone
  (:func:`.metric.orientation_term`).
* ``f2`` (Eq. 5.4.5) uses half the region's interior angle at the vertex the
  candidate changes, so that spikes are expensive and filled notches cheap
  (:func:`.growing.boundary_angle_cost`).
* Distances are divided by the mesh's bounding-box diagonal (scale-free).
* Each reference bone's end stretches (10% of its length) are left out of
  ``D_B``, ``f1`` and the seeds: a freehand stroke's ends over- or
  undershoot, and a bone drawn past a joint claims the neighbour's faces
  while one stopping short still floods to its end
  (:func:`.segment.trim_bone_ends`; not in the thesis, ``bone_end_margin = 0``
  restores it).
* A boundary where three parts meet is an open chain closed by its chord
  (:mod:`.boundaries`).
"""

from .boundaries import find_boundaries
from .segment import segment

__all__ = ["segment", "find_boundaries"]
