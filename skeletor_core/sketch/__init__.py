"""Sketch analysis (thesis ch. 4): strokes -> sketched bones -> reference bones.

Contract used by the pipeline and the app:

* ``project_stroke(mesh, stroke, params=None, stroke_index=0) -> list[SketchedBone]``:
  projection (4.2.1-4.2.2), smoothing (4.2.3) and Douglas-Peucker split (4.3)
  of one stroke; an empty list when every ray misses.
* ``cluster_bones(mesh, sketched_bones, params=None) -> list[ReferenceBone]`` (4.4).
* ``analyse_sketch(mesh, strokes, params=None) -> SketchAnalysis`` with
  ``sketched_bones``, ``reference_bones`` and ``hit`` (one bool per stroke).

The app calls :func:`project_stroke` once per new stroke and
:func:`cluster_bones` on all sketched bones after every stroke; the pipeline
calls :func:`analyse_sketch`, which does both for a whole session.

Modules: :mod:`.projection` (rays, layers, the suitable-distance vote),
:mod:`.clustering` (4.4-4.5); the 4.2.3 smoothing and the 4.3
Douglas-Peucker split, which the skeleton stage uses too, are polyline tools
of :mod:`skeletor_core.geometry.polylines`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polylines import douglas_peucker_split, smooth_polyline
from ..params import Params
from ..types import Mesh, SketchedBone, Stroke
from ._validate import check_mesh, check_params, check_stroke
from .clustering import cluster_bones
from .projection import project_screen_points

__all__ = ["SketchAnalysis", "project_stroke", "cluster_bones", "analyse_sketch",
           "prepare_mesh"]


@dataclass(frozen=True, eq=False)
class SketchAnalysis:
    """The result of sketch analysis for a whole session.

    Attributes
    ----------
    sketched_bones : tuple of SketchedBone
        Every piece of every stroke, in stroke order then piece order.
    reference_bones : tuple of ReferenceBone
        The merged groups (4.4); reference bone ``i`` seeds mesh part ``i``.
    hit : tuple of bool
        One per stroke: whether it gave at least one sketched bone.
    """

    sketched_bones: tuple
    reference_bones: tuple
    hit: tuple

    def __post_init__(self):
        object.__setattr__(self, "sketched_bones", tuple(self.sketched_bones))
        object.__setattr__(self, "reference_bones", tuple(self.reference_bones))
        object.__setattr__(self, "hit", tuple(bool(h) for h in self.hit))


def prepare_mesh(mesh: Mesh) -> None:
    """Build what the sketch stage needs per mesh, so the first stroke is as fast as the rest.

    The ray engine's acceleration structure (Embree's BVH), the face
    adjacency, face centroids and the cross-section arrays of the clustering
    are otherwise built on first use.  The app may call this in a worker
    right after loading a mesh; calling it is never required.
    """
    from .clustering import _mesh_cache

    check_mesh(mesh)
    from ..geometry.rays import ray_engine

    engine = ray_engine(mesh)
    c = mesh.face_centroids[:1]
    engine.intersects_id(c + 1.0, -np.ones_like(c), multiple_hits=False)
    mesh.face_neighbors  # noqa: B018 - cached property
    _mesh_cache(mesh)


def project_stroke(mesh: Mesh, stroke: Stroke, params: Params | None = None,
                   stroke_index: int = 0) -> list:
    """Turn one screen stroke into sketched bones (4.2-4.3).

    The stroke is projected into the mesh (:func:`.projection.project_screen_points`:
    one run per stretch of rays that hit), each run is smoothed
    (:func:`~skeletor_core.geometry.polylines.smooth_polyline`, epsilon in units of the mesh
    scale) and split where it bends by Douglas-Peucker
    (:func:`~skeletor_core.geometry.polylines.douglas_peucker_split`).

    Parameters
    ----------
    mesh : Mesh
    stroke : Stroke
    params : Params, optional
        Thesis defaults when omitted.
    stroke_index : int
        Recorded in each :class:`SketchedBone` (its index in the session).

    Returns
    -------
    list of SketchedBone
        In drawing order, ``piece`` numbered from 0; empty when the stroke has
        a single point, misses the mesh (both normal user actions) or is a
        joint edit (``stroke.kind`` other than ``"bone"``: it draws no bone).
    """
    check_mesh(mesh)
    check_stroke(stroke)
    params = params or Params()
    check_params(params)
    if isinstance(stroke_index, bool) or int(stroke_index) != stroke_index or stroke_index < 0:
        raise ValueError(f"stroke_index must be a non-negative integer, got {stroke_index!r}")
    return _project_stroke(mesh, stroke, params, stroke_index)


def _project_stroke(mesh: Mesh, stroke: Stroke, params: Params, stroke_index: int) -> list:
    """:func:`project_stroke` of checked inputs."""
    if stroke.is_edit:
        return []
    sm, tp, pr = params.smoothing, params.topology, params.projection
    plane = None
    if pr.mirror_midline_tolerance > 0:
        from ..symmetry import find_symmetry_plane

        plane = find_symmetry_plane(mesh, params)  # cached on the mesh
    bones = []
    for run in project_screen_points(mesh, stroke.camera, stroke.points, pr, plane=plane):
        pts = smooth_polyline(run.points, sm.angle_deg, sm.step, sm.distance * mesh.scale,
                              sm.max_iterations)
        # a piece is held to the same minimum size as a run of the stroke
        min_size = max(2, pr.min_points, int(np.ceil(pr.min_run_fraction * run.stroke_points)))
        for a, b in douglas_peucker_split(pts, tp.split_angle_deg, tp.min_piece_fraction):
            piece = pts[a:b + 1]
            if len(piece) < min_size or not np.any(piece != piece[0]):
                continue
            bones.append(SketchedBone(points=piece, layer_distance=run.layer_distance[a:b + 1],
                                      seed_faces=run.seed_faces(a, b + 1),
                                      stroke=int(stroke_index), piece=len(bones)))
    return bones


def analyse_sketch(mesh: Mesh, strokes, params: Params | None = None) -> SketchAnalysis:
    """Sketch analysis of a whole session: every stroke projected, then all clustered.

    Parameters
    ----------
    mesh : Mesh
    strokes : sequence of Stroke
        In drawing order; may be empty.
    params : Params, optional

    Returns
    -------
    SketchAnalysis
    """
    check_mesh(mesh)
    params = params or Params()
    check_params(params)
    strokes = tuple(strokes)
    for i, s in enumerate(strokes):
        check_stroke(s, f"strokes[{i}]")
    sketched, hit = [], []
    for i, s in enumerate(strokes):
        bones = _project_stroke(mesh, s, params, i)  # checked above, once
        hit.append(bool(bones))
        sketched.extend(bones)
    reference = cluster_bones(mesh, sketched, params) if sketched else []
    return SketchAnalysis(sketched_bones=tuple(sketched), reference_bones=tuple(reference),
                          hit=tuple(hit))
