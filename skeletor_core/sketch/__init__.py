"""Sketch analysis (thesis ch. 4): strokes -> sketched bones -> reference bones.

Contract used by the pipeline and the app:

* ``project_stroke(mesh, stroke, params=None, stroke_index=0) -> list[SketchedBone]``:
  projection (4.2.1-4.2.2), smoothing (4.2.3) and Douglas-Peucker split (4.3)
  of one stroke; an empty list when every ray misses.
* ``cluster_bones(mesh, sketched_bones, params=None) -> list[ReferenceBone]`` (4.4).
* ``analyse_sketch(mesh, strokes, params=None) -> SketchAnalysis`` with
  ``sketched_bones``, ``reference_bones`` and ``hit`` (one bool per stroke).
"""
