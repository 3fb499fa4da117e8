"""Shared geometry below the stages: polylines, mesh geodesics, points against a surface.

* :mod:`.polylines`: arc length, closest points, sub-polylines, resampling,
  the 4.2.3 smoothing and the 4.3 Douglas-Peucker split.
* :mod:`.geodesics`: a part's edge graph and multi-source Dijkstra distances.
* :mod:`.surface`: inside tests, depth (local radius), first ray hits.
* :mod:`.rays`: the mesh's ray engine, in normalised coordinates (any unit).
* :mod:`.laplacian`: the cotangent Laplacian and lumped vertex areas.
* :mod:`.arrays`: small array helpers (``np.unique`` by one sort).

No stage is imported from here: every stage may import this package.
"""
