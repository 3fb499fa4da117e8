"""Ray casting that works at any unit: the mesh is cast against at a unit size.

trimesh's ray engines (Embree through ``embreex``, or its own) mix the
mesh's units with absolute tolerances: a triangle whose cross product is
below 1e-12 has no normal and every hit on it is dropped, so a model in
metres scaled to microns (bounding box 2e-6) gets no hit at all, while the
same model in millimetres does.  :func:`ray_engine` casts against a copy of
the mesh scaled by the power of two that brings its bounding-box diagonal
near 1, maps the ray origins the same way and the hit locations back.  A
power of two scales floating-point numbers exactly, and trimesh moves and
scales every mesh to the same box before Embree's float32 anyway, so the
engine sees the very numbers it saw at the mesh's own unit: a model rigs
bit for bit as before at the units that worked, and alike at the others.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NormalisedRays", "ray_engine"]


class NormalisedRays:
    """The ray engine of ``mesh``, with trimesh's ``intersects_*`` signatures.

    Parameters
    ----------
    mesh : skeletor_core.types.Mesh
    """

    def __init__(self, mesh):
        import trimesh

        scale = float(mesh.scale)
        #: the power of two the mesh is scaled by (exact: no rounding anywhere)
        self.factor = 2.0 ** -round(np.log2(scale)) if np.isfinite(scale) and scale > 0 else 1.0
        unit = trimesh.Trimesh(vertices=mesh.vertices * self.factor,
                               faces=np.array(mesh.faces), process=False)
        self.engine = unit.ray

    def _in(self, origins):
        return np.asarray(origins, dtype=np.float64).reshape(-1, 3) * self.factor

    def _out(self, locations):
        return np.asarray(locations, dtype=np.float64).reshape(-1, 3) / self.factor

    def intersects_id(self, ray_origins, ray_directions, multiple_hits: bool = True,
                      max_hits: int = 100, return_locations: bool = False):
        """``(index_tri, index_ray[, locations])`` as trimesh returns them."""
        out = self.engine.intersects_id(self._in(ray_origins), ray_directions,
                                        multiple_hits=multiple_hits, max_hits=max_hits,
                                        return_locations=return_locations)
        if return_locations:
            tri, ray, loc = out
            return tri, ray, self._out(loc)
        return out

    def intersects_location(self, ray_origins, ray_directions, multiple_hits: bool = True):
        """``(locations, index_ray, index_tri)`` as trimesh returns them."""
        loc, ray, tri = self.engine.intersects_location(self._in(ray_origins), ray_directions,
                                                        multiple_hits=multiple_hits)
        return self._out(loc), ray, tri

    def intersects_first(self, ray_origins, ray_directions):
        """(n,) int: the first face each ray meets, -1 where it misses."""
        return self.engine.intersects_first(self._in(ray_origins), ray_directions)

    def intersects_any(self, ray_origins, ray_directions):
        """(n,) bool: whether each ray meets the mesh."""
        return self.engine.intersects_any(self._in(ray_origins), ray_directions)


def ray_engine(mesh) -> NormalisedRays:
    """The mesh's :class:`NormalisedRays`, built once and kept on the mesh."""
    engine = mesh.__dict__.get("_normalised_rays")
    if engine is None:
        engine = NormalisedRays(mesh)
        mesh.__dict__["_normalised_rays"] = engine
    return engine
