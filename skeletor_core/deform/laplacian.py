"""Laplacian correction of linear blend skinning (thesis 2.6.2, Eq. 2.6.5-2.6.7, and 7.1).

LBS is fast and rigid away from the joints but folds the skin where the
weights blend transforms that have turned apart (Figure 7-4).  The thesis
keeps the LBS result as positional constraints and lets a region of interest
around the affected joints be rebuilt from its differential coordinates by
least squares (Eq. 2.6.7)::

    | L        |       | delta    |
    | w I_m  0 |  x  = | w C_1:m  |

The steps, one module each: the operators (:mod:`.operators`), the region
and its anchors (:mod:`.roi`), the rotated coordinates (:mod:`.rotations`),
their optional local-global refinement (:mod:`.arap`) and volume restoration
(:mod:`.volume`).  The normal matrix ``L^T L + w^2 S^T S`` depends on the
region only, so it is factored when a bone is selected and each frame solves
three right-hand sides.  The unknown is the correction to LBS, so the rest
pose (and any rigid motion) returns LBS itself.  Design notes and the
measurements behind the defaults: ``docs/deform.md``.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from ..checks import check_mesh, check_pose, check_skeleton, check_weights
from ..params import Params
from ..types import Mesh, Pose, Skeleton, SkinWeights
from .arap import RotationRefinement
from .lbs import apply_blended, blend_transforms, weight_matrix
from .operators import ComponentGlue, edge_graph, laplacian_matrix, vertex_adjacency
from .pose import BoneSelection, joint_transforms, select_bone, transform_classes
from .roi import RegionFinder, canonical_labels, is_coarser_or_equal, refine_labels
from .rotations import blended_rotations, rotate_vectors, smooth_rotation_weights
from .solvers import factorize
from .volume import volume_restoration

__all__ = ["LaplacianDeformer", "deform_mesh"]


class LaplacianDeformer:
    """LBS with the Laplacian correction: factor once per selected bone, solve per frame.

    Parameters
    ----------
    mesh : Mesh
        The rest mesh.
    skeleton : Skeleton
    weights : SkinWeights
        One row per mesh vertex.
    params : Params, optional
        ``params.deform`` gives the Laplacian kind, the constraint weight
        ``w``, the ROI rings, whether coordinates are rotated and the solver.
    solver : str, optional
        Overrides ``params.deform.solver``.

    Attributes
    ----------
    n_factorizations : int
        How many times a system was factored (a drag of the selected bone
        through any number of angles factors once, at :meth:`select`).
    selection : BoneSelection or None
        The selected bone.
    roi : (R,) int64
        The free vertices of the current factor.
    anchors : (A,) int64
        The constrained vertices of the current factor.
    backend : str or None
        The solver backend of the current factor.

    Examples
    --------
    >>> deformer = LaplacianDeformer(mesh, skeleton, weights)      # doctest: +SKIP
    >>> deformer.select(tip)                                       # doctest: +SKIP
    >>> for target in mouse_targets:                               # doctest: +SKIP
    ...     pose = drag(skeleton, pose0, tip, target)
    ...     vertices = deformer.deform(pose)                       # solve only
    """

    def __init__(self, mesh: Mesh, skeleton: Skeleton, weights: SkinWeights,
                 params: Params | None = None, solver: str | None = None):
        check_mesh(mesh)
        check_skeleton(skeleton)
        check_weights(weights, mesh.n_vertices, skeleton.n_joints)
        params = params or Params()
        p = params.deform
        if p.laplacian not in ("uniform", "cotangent"):
            raise ValueError(f"params.deform.laplacian must be 'uniform' or 'cotangent', "
                             f"got {p.laplacian!r}")
        if not p.constraint_weight > 0:
            raise ValueError(f"params.deform.constraint_weight must be > 0, "
                             f"got {p.constraint_weight}")
        if p.roi_rings < 0:
            raise ValueError(f"params.deform.roi_rings must be >= 0, got {p.roi_rings}")
        if p.rotation_weights not in ("smooth", "skin"):
            raise ValueError(f"params.deform.rotation_weights must be 'smooth' or 'skin', "
                             f"got {p.rotation_weights!r}")
        if p.roi_extent < 0:
            raise ValueError(f"params.deform.roi_extent must be >= 0, got {p.roi_extent}")
        if p.rotation_iterations < 0:
            raise ValueError(f"params.deform.rotation_iterations must be >= 0, "
                             f"got {p.rotation_iterations}")
        self.mesh = mesh
        self.skeleton = skeleton
        self.weights = weights
        self.kind = p.laplacian
        self.omega = float(p.constraint_weight)
        self.rotate = bool(p.rotate_coordinates)
        self.rotation_weights = p.rotation_weights
        self.keep_volume = bool(p.preserve_volume)
        self.rotation_iterations = int(p.rotation_iterations)
        self.solver = solver or p.solver
        self._scale = mesh.scale if mesh.scale > 0 else 1.0
        self._W = weight_matrix(weights, skeleton.n_joints)
        self._adj = vertex_adjacency(mesh.n_vertices, mesh.faces)
        self._L = laplacian_matrix(mesh, self.kind)
        self._edge_graph = edge_graph(mesh)
        self._regions = RegionFinder(mesh.vertices, skeleton, self._W, self._adj,
                                     self._edge_graph, p.roi_extent, p.roi_rings,
                                     p.blend_tolerance)
        self._glue = ComponentGlue(mesh)
        self.n_factorizations = 0
        self.selection: BoneSelection | None = None
        self.backend = None
        self._labels = None
        self._set_empty()

    # -- factoring -------------------------------------------------------------
    def _set_empty(self):
        self.roi = np.zeros(0, dtype=np.int64)
        self.anchors = np.zeros(0, dtype=np.int64)
        self._idx = np.zeros(0, dtype=np.int64)
        self._factor = None
        self._volume = None
        self._rigidity = None

    def _classes(self, transforms) -> np.ndarray:
        return transform_classes(transforms, self._scale)

    def _factorize(self, labels) -> None:
        labels = canonical_labels(np.asarray(labels)[:, None])
        self._labels = labels
        region = self._regions.find(labels)
        if region is None:
            self._set_empty()
            return
        idx, constrained = region.support, region.constrained
        L_S = self._L[idx]
        self._rot_index = np.arange(len(idx))
        glue = self._glue.rows(idx)
        if glue is not None:
            rows, owner = glue
            L_S = sparse.vstack([L_S, rows]).tocsr()
            self._rot_index = np.concatenate([self._rot_index, owner])
        L_SS = L_S[:, idx]
        cmask = constrained[idx].astype(np.float64)
        M = (L_SS.T @ L_SS + sparse.diags(self.omega ** 2 * cmask)).tocsc()
        self._factor = factorize(M, self.solver)
        self.n_factorizations += 1
        self.backend = self._factor.backend
        self._idx = idx
        self.roi = region.free
        self.anchors = region.anchors
        self._L_S = L_S.tocsr()
        self._L_SS_T = L_SS.T.tocsr()
        self._delta = self._L_S @ self.mesh.vertices  # rest differential coordinates
        if self.rotation_weights == "smooth":
            self._wj, self._ww = smooth_rotation_weights(self._W, idx, self._L_S,
                                                         self._L_SS_T, self._factor)
        else:
            self._wj = self.weights.joints[idx]
            self._ww = self.weights.weights[idx]
        self._volume = volume_restoration(
            self.mesh, self.skeleton, self.weights, labels, self._adj, self._edge_graph, idx,
            region.mixed, constrained) if self.keep_volume else None
        self._rigidity = RotationRefinement(self._L, self.mesh.vertices, idx) \
            if self.rotation_iterations else None

    def mixed(self, labels) -> np.ndarray:
        """(V,) bool: the vertices that blend joints of different classes ``labels``."""
        return self._regions.mixed(labels)

    def select(self, joint: int, pose: Pose | None = None) -> BoneSelection:
        """Select the bone ending at ``joint`` and factor its region of interest.

        The ROI covers the vertices that blend the bone's dynamic joints with
        the fixed ones, and also those that already blend joints ``pose`` has
        turned apart, so that earlier drags keep their correction while this
        bone is dragged.

        Parameters
        ----------
        joint : int
            The tip joint to drag (see :func:`~skeletor_core.deform.pose.select_bone`).
        pose : Pose, optional
            The current pose (rest when omitted).

        Returns
        -------
        BoneSelection
        """
        sel = select_bone(self.skeleton, joint)
        pose = check_pose(pose, self.skeleton.n_joints)
        labels = self._classes(joint_transforms(self.skeleton, pose))
        dynamic = np.zeros(self.skeleton.n_joints, dtype=np.int64)
        dynamic[sel.dynamic] = 1
        self._factorize(refine_labels(labels, dynamic))
        self.selection = sel
        return sel

    def prepare(self, pose: Pose) -> None:
        """Factor for the joints ``pose`` turns apart, with no bone selected."""
        pose = check_pose(pose, self.skeleton.n_joints)
        self.selection = None
        self._factorize(self._classes(joint_transforms(self.skeleton, pose)))

    # -- per frame ---------------------------------------------------------------
    def lbs(self, pose: Pose | None = None, transforms: np.ndarray | None = None) -> np.ndarray:
        """Plain LBS of the whole mesh, (V, 3) float64."""
        if transforms is None:
            transforms = joint_transforms(self.skeleton, check_pose(pose, self.skeleton.n_joints))
        return apply_blended(self.mesh.vertices, blend_transforms(self._W, transforms))

    def deform(self, pose: Pose | None) -> np.ndarray:
        """The posed mesh: LBS, then the Laplacian correction of the ROI.

        Only solves with the current factor; factors again (and counts it)
        only when ``pose`` turns apart joints the current factor does not
        cover, e.g. a first call without :meth:`select`.

        Parameters
        ----------
        pose : Pose or None
            ``None``: the rest pose.

        Returns
        -------
        vertices : (V, 3) float64
            In the mesh's vertex order.
        """
        pose = check_pose(pose, self.skeleton.n_joints)
        T = joint_transforms(self.skeleton, pose)
        labels = self._classes(T)
        if self._labels is None:
            self._factorize(labels)
        elif not is_coarser_or_equal(labels, self._labels):
            self._factorize(refine_labels(labels, self._labels))
        x = self.lbs(transforms=T)
        if len(self._idx) == 0:
            return x
        delta = self._delta
        q = None
        if self.rotate or self._volume is not None:
            q = blended_rotations(self._wj, self._ww, T[:, :, :3])
        if self.rotate:
            delta = rotate_vectors(q[self._rot_index], delta)
        base = self._L_S @ x
        lbs = x[self._idx]
        x[self._idx] = lbs + self._factor.solve(self._L_SS_T @ (delta - base))
        if self._rigidity is not None:
            # local-global (ARAP) refinement: fit each support vertex's rotation to its
            # one-ring in the solution, rebuild the targets with it, solve again with
            # the same factor
            qk = q if self.rotate else np.tile([0.0, 0.0, 0.0, 1.0], (len(self._idx), 1))
            for _ in range(self.rotation_iterations):
                qk = self._rigidity.local_rotations(x, qk)
                delta = self._rigidity.targets(qk, self._rot_index, self._delta)
                x[self._idx] = lbs + self._factor.solve(self._L_SS_T @ (delta - base))
        if self._volume is not None:
            self._volume.restore(x, q, T)
        return x


def deform_mesh(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, pose: Pose | None,
                method: str = "laplacian", params: Params | None = None) -> np.ndarray:
    """Pose a mesh once: plain LBS or LBS with the Laplacian correction.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    pose : Pose or None
        ``None``: the rest pose.
    method : {"laplacian", "lbs"}
    params : Params, optional

    Returns
    -------
    vertices : (V, 3) float64
        In the mesh's vertex order (the rig report's).
    """
    if method == "lbs":
        from .lbs import linear_blend_skinning

        return linear_blend_skinning(mesh.vertices, skeleton, weights, pose)
    if method == "laplacian":
        return LaplacianDeformer(mesh, skeleton, weights, params).deform(pose)
    raise ValueError(f"method must be 'laplacian' or 'lbs', got {method!r}")
