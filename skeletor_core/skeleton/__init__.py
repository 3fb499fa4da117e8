"""Skeleton extraction (thesis ch. 6): level-set diagrams, junctions, smoothing, assembly.

Contract used by the pipeline and the app:

* ``extract_skeleton(mesh, segmentation, reference_bones, params=None, strokes=None) -> Skeleton``
  (``strokes``: the session's strokes, whose screen bends place joints inside a part).
* ``apply_edits(mesh, skeleton, edits, params=None) -> (Skeleton, outcomes)``: the
  session's joint edits (taps, moves, removals) on the built skeleton.
* ``metrics.smoothness_error(skeleton) -> (per_bone, mean)``: E_smo, Eq. 6.4.1.
* ``metrics.skin_mapping_error(mesh, skeleton, weights) -> (per_joint, mean)``:
  E_ori, Eq. 6.4.2-6.4.4.

The modules, in the order of the method: :mod:`.extract` (the entry),
:mod:`.part_types`, :mod:`.part_bones` (with :mod:`.levelsets` and
:mod:`.junctions`), :mod:`.smoothing`, :mod:`.splitting`, :mod:`.assembly`;
:mod:`.state` holds the skeleton under construction; :mod:`.edits` applies the
user's joint edits to the built skeleton.
"""

from .assembly import joint_names
from .edits import EditOutcome, apply_edits
from .extract import extract_skeleton
from .part_types import part_homes

__all__ = ["EditOutcome", "apply_edits", "extract_skeleton", "joint_names", "part_homes"]
