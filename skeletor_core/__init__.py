"""Skeletor core: from a mesh and a few 2D strokes to a segmented, rigged, posable mesh.

The method is Q. Zheng, *Sketching-based Skeleton Extraction* (PhD thesis,
Durham University, 2011).  The package is headless: it never imports Qt,
pyvista or VTK (a test enforces it), so it runs in scripts, on servers and in
the app's worker thread alike.

Stages, each a subpackage of free functions over the types in
:mod:`skeletor_core.types`:

* :mod:`~skeletor_core.sketch` (ch. 4): strokes -> sketched bones -> reference bones
* :mod:`~skeletor_core.segmentation` (ch. 5): reference bones -> mesh parts
* :mod:`~skeletor_core.skeleton` (ch. 6): parts -> joints and bones
* :mod:`~skeletor_core.skinning` (6.2.4): skin mapping and blend weights
* :mod:`~skeletor_core.deform` (2.6, 7.1): posing, LBS and Laplacian correction
* :mod:`~skeletor_core.io`: meshes, sketch sessions, poses, reports, glTF
"""

from .errors import SkeletorError
from .params import Params
from .pipeline import RigResult, rig
from .types import (Boundary, Camera, Mesh, Orientation, Pose, ReferenceBone, Segmentation,
                    SketchedBone, SketchSession, Skeleton, SkinWeights, Stroke)

__version__ = "0.1.0"

__all__ = [
    "rig", "RigResult", "SkeletorError", "Params", "Boundary", "Camera", "Mesh", "Orientation",
    "Pose", "ReferenceBone", "Segmentation", "SketchedBone", "SketchSession", "Skeleton",
    "SkinWeights", "Stroke",
]
