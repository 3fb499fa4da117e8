"""Input checks of the sketch stage: messages name the parameter and what is wrong."""

from __future__ import annotations

import math

from ..types import Mesh, Stroke


def check_mesh(mesh) -> None:
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a skeletor_core.types.Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0:
        raise ValueError("mesh must have at least one face")


def check_stroke(stroke, name: str = "stroke") -> None:
    if not isinstance(stroke, Stroke):
        raise TypeError(f"{name} must be a skeletor_core.types.Stroke, got "
                        f"{type(stroke).__name__}")


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _range(value, name: str, lo=None, hi=None, lo_open=False, hi_open=False,
           integer=False) -> None:
    v = _number(value, name)
    if integer and int(v) != v:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    bad = ((lo is not None and (v <= lo if lo_open else v < lo))
           or (hi is not None and (v >= hi if hi_open else v > hi)))
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise ValueError(f"{name} must be in {left}{'-inf' if lo is None else lo}, "
                         f"{'inf' if hi is None else hi}{right}, got {value!r}")


def check_params(params) -> None:
    """Validate the projection, smoothing, topology and clustering groups of ``params``."""
    from ..params import Params

    if not isinstance(params, Params):
        raise TypeError(f"params must be a skeletor_core.params.Params, got "
                        f"{type(params).__name__}")
    pr, sm, tp, cl = params.projection, params.smoothing, params.topology, params.clustering
    _range(pr.distance_tolerance, "params.projection.distance_tolerance", 0, None, lo_open=True)
    _range(pr.max_screen_step, "params.projection.max_screen_step", 0, None, lo_open=True)
    _range(pr.min_points, "params.projection.min_points", 2, None, integer=True)
    _range(pr.min_run_fraction, "params.projection.min_run_fraction", 0, 1, hi_open=True)
    _range(pr.max_depth_slope, "params.projection.max_depth_slope", 0, None, lo_open=True)
    _range(pr.coincident_hits, "params.projection.coincident_hits", 0, None)
    if pr.surface_jumps not in ("drop", "split"):
        raise ValueError(f"params.projection.surface_jumps must be 'drop' or 'split', got "
                         f"{pr.surface_jumps!r}")
    _range(sm.angle_deg, "params.smoothing.angle_deg", 0, 180, lo_open=True)
    _range(sm.step, "params.smoothing.step", 0, 1, lo_open=True)
    _range(sm.distance, "params.smoothing.distance", 0, None)
    _range(sm.max_iterations, "params.smoothing.max_iterations", 0, None, integer=True)
    _range(tp.split_angle_deg, "params.topology.split_angle_deg", 0, 180, lo_open=True)
    _range(tp.min_piece_fraction, "params.topology.min_piece_fraction", 0, 0.5, hi_open=True)
    _range(cl.max_angle_deg, "params.clustering.max_angle_deg", 0, 90)
    _range(cl.overlap_fraction, "params.clustering.overlap_fraction", 0, 1, lo_open=True)
    _range(cl.locality_stations, "params.clustering.locality_stations", 1, None, integer=True)
    if cl.overlap_rule not in ("either", "both", "contained"):
        raise ValueError(f"params.clustering.overlap_rule must be 'either', 'both' or "
                         f"'contained', got {cl.overlap_rule!r}")
    _range(cl.plane_band, "params.clustering.plane_band", 0, None)
    _range(cl.overlap_longer_fraction, "params.clustering.overlap_longer_fraction", 0, 1)
    _range(cl.same_limb_factor, "params.clustering.same_limb_factor", 0, None)
    _range(cl.same_limb_quantile, "params.clustering.same_limb_quantile", 0, 1)
