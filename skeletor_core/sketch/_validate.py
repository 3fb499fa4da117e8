"""Input checks of the sketch stage: messages name the parameter and what is wrong."""

from __future__ import annotations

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


def check_params(params) -> None:
    """Validate the projection, smoothing, topology and clustering groups of ``params``
    (:func:`skeletor_core.params.check_params`: the ranges live beside the values)."""
    from ..params import check_params as check

    check(params, groups=("projection", "smoothing", "topology", "clustering"))
