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

import dataclasses

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..checks import check_mesh, check_pose, check_skeleton, check_weights
from ..params import Params, check_value
from ..types import Mesh, Pose, Skeleton, SkinWeights
from .arap import RotationRefinement
from .contact import ContactResponse
from .lbs import apply_blended, blend_transforms, drag_columns, drag_motion, weight_matrix
from .operators import ComponentGlue, edge_graph, laplacian_matrix, vertex_adjacency
from .pose import BoneSelection, joint_transforms, select_bone, transform_classes
from .roi import RegionFinder, canonical_labels, is_coarser_or_equal, refine_labels
from .rotations import DragRotations, blended_rotations, rotate_vectors, smooth_rotation_weights
from .intersections import PosedPairs, self_intersecting_pairs
from .solvers import factorize
from .volume import det3, closed_faces, piece_volumes, volume_restoration

__all__ = ["METHODS", "LaplacianDeformer", "deform_mesh"]

#: the deformers of :func:`deform_mesh` (and ``skeletor-rig --deform``)
METHODS = ("laplacian", "lbs", "dqs")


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
        self.guard = bool(p.guard)
        if not 0 < p.guard_follow <= 1:
            raise ValueError(f"params.deform.guard_follow must be in (0, 1], got {p.guard_follow}")
        self.guard_follow = float(p.guard_follow)
        if not 0 < p.guard_volume <= 10:
            raise ValueError(f"params.deform.guard_volume must be in (0, 10], got {p.guard_volume}")
        self.guard_volume = float(p.guard_volume)
        if not 0 <= p.limb_hold <= 1:
            raise ValueError(f"params.deform.limb_hold must be in [0, 1], got {p.limb_hold}")
        self.limb_hold = float(p.limb_hold)
        if not 0 < p.volume_step_cap <= 100:
            raise ValueError(f"params.deform.volume_step_cap must be in (0, 100], "
                             f"got {p.volume_step_cap}")
        self.volume_step_cap = float(p.volume_step_cap)
        specs = {f.name: f for f in dataclasses.fields(p)}
        # the volume constraint's steps, squeeze smoothing and power, checked in their ranges
        self._volume_shape = tuple(check_value("deform", specs[n], getattr(p, n)) for n in
                                   ("volume_steps", "squeeze_smoothing", "squeeze_power"))
        # the contact step: on, offset (edge lengths), depth (local radii), over, most
        # pushed, rounds
        self._contact_spec = tuple(check_value("deform", specs[n], getattr(p, n)) for n in
                                   ("contact", "contact_offset", "contact_depth",
                                    "contact_over", "contact_max_pushed", "contact_rounds"))
        #: what the last :meth:`deform` showed: "correction", "held" (the guard solved again
        #: with the limb held, see ``params.deform.limb_hold``), "blend" (of the held solve
        #: with the free one, or of LBS with the held one, or in a drag's moving frame of
        #: LBS with the free one, :meth:`drag_guard`), "lbs" (the guard fell back to
        #: LBS), "plain" (the guard dropped the volume constraint) or "uncontacted" (it
        #: dropped the contact step, ``params.deform.contact``; "blend" when it kept the
        #: largest share of the step that follows)
        self.last_result = "lbs"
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
        self._drag_start = None  # (transforms, dynamic joints) when the selection was made
        self._drag_base = None   # (that drag start, its LBS, drag_columns' rows and D)
        self._set_empty()

    # -- factoring -------------------------------------------------------------
    def _set_empty(self):
        self.roi = np.zeros(0, dtype=np.int64)
        self.anchors = np.zeros(0, dtype=np.int64)
        self._idx = np.zeros(0, dtype=np.int64)
        self._cols = np.zeros(0, dtype=np.int64)
        self._factor = None
        self._volume = None
        self._rigidity = None
        self._drag_solve = None
        self._drag_volume_rows = None
        self._drag_guard_cache = None  # what a drag's frames reuse for drag_guard
        self._held_system = None  # (L_SS, anchor mask, weight on the moving joints)
        self._held = None         # its factor, made when first needed
        self._rest_keys = None    # the rest mesh's own pairs the guard leaves out
        self._contact = None      # the contact step of this factor, made when first needed
        self._still_now = None    # the solved vertices the last pose keeps still
        self._pairs_now = None    # the pair counter of the last pose's guard
        self._pieces = None       # the closed pieces the solve moves, made when first needed

    def _classes(self, transforms) -> np.ndarray:
        return transform_classes(transforms, self._scale)

    def _factorize(self, labels, moving) -> None:
        """Factor the system of the region where joints of different classes meet.

        ``moving`` (J,) bool marks the joints that may move while this factor
        is used; a vertex that follows none of them is never solved, so that
        it keeps its LBS (rest) position exactly.
        """
        labels = canonical_labels(np.asarray(labels)[:, None])
        self._labels = labels
        self._moving = np.asarray(moving, dtype=bool).copy()
        fixed = np.asarray(self._W @ self._moving.astype(np.float64)).ravel() <= 0
        region = self._regions.find(labels, fixed)
        if region is None:
            self._set_empty()
            return
        idx = region.support
        solved = ~region.fixed[idx]
        cols = idx[solved]
        L_S = self._L[idx]
        self._rot_index = np.arange(len(idx))
        glue = self._glue.rows(idx)
        if glue is not None:
            rows, owner = glue
            L_S = sparse.vstack([L_S, rows]).tocsr()
            self._rot_index = np.concatenate([self._rot_index, owner])
        L_SS = L_S[:, cols]
        cmask = region.constrained[cols].astype(np.float64)
        M = (L_SS.T @ L_SS + sparse.diags(self.omega ** 2 * cmask)).tocsc()
        self._factor = factorize(M, self.solver)
        self.n_factorizations += 1
        self._drag_solve = None
        # the held system (made when first needed): the limb's near-rigid vertices of the
        # region are anchors too
        on = np.asarray(self._W[cols] @ self._moving.astype(np.float64)).ravel()
        self._held_system = (L_SS, cmask, on) if self.limb_hold > 0 else None
        self._held = None
        self._rest_keys = None
        self._contact = None
        self._pieces = None
        self.backend = self._factor.backend
        self._idx = idx
        self._cols = cols
        self._W_cols = self._W[cols]
        in_cols = np.zeros(self.mesh.n_vertices, dtype=bool)
        in_cols[cols] = True
        self._guard_faces = in_cols[self.mesh.faces].any(axis=1)
        self.roi = region.free
        self.anchors = region.anchors
        self._L_S = L_S.tocsr()
        self._L_SS_T = L_SS.T.tocsr()
        self._delta = self._L_S @ self.mesh.vertices  # rest differential coordinates
        self._wj = self.weights.joints[idx]
        self._ww = self.weights.weights[idx]
        if self.rotation_weights == "smooth":
            self._wj, self._ww = smooth_rotation_weights(self._W, idx, solved, self._L_S,
                                                         self._L_SS_T, self._factor)
        self._volume = volume_restoration(
            self.mesh, self.skeleton, self.weights, labels, self._adj, idx,
            solved, self.volume_step_cap, *self._volume_shape) if self.keep_volume else None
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
        T = joint_transforms(self.skeleton, pose)
        labels = self._classes(T)
        dynamic = np.zeros(self.skeleton.n_joints, dtype=np.int64)
        dynamic[sel.dynamic] = 1
        self._factorize(refine_labels(labels, dynamic), (dynamic > 0) | _turned(T))
        self.selection = sel
        self._drag_start = (T, np.asarray(sel.dynamic))
        return sel

    def prepare(self, pose: Pose) -> None:
        """Factor for the joints ``pose`` turns apart, with no bone selected."""
        pose = check_pose(pose, self.skeleton.n_joints)
        self.selection = None
        self._drag_start = None
        T = joint_transforms(self.skeleton, pose)
        self._factorize(self._classes(T), _turned(T))

    # -- per frame ---------------------------------------------------------------
    def lbs(self, pose: Pose | None = None, transforms: np.ndarray | None = None) -> np.ndarray:
        """Plain LBS of the whole mesh, (V, 3) float64."""
        if transforms is None:
            transforms = joint_transforms(self.skeleton, check_pose(pose, self.skeleton.n_joints))
        return apply_blended(self.mesh.vertices, blend_transforms(self._W, transforms))

    @property
    def guard_faces(self) -> np.ndarray:
        """(F,) bool: the faces the current factor can move, whose pairs the guard counts."""
        faces = getattr(self, "_guard_faces", None)
        return np.zeros(self.mesh.n_faces, dtype=bool) if faces is None or not len(
            self._cols) else faces

    def deform(self, pose: Pose | None, guard: bool | None = None,
               pairs=None) -> np.ndarray:
        """The posed mesh: LBS, then the Laplacian correction of the ROI.

        Only solves with the current factor; factors again (and counts it)
        only when ``pose`` turns apart joints the current factor does not
        cover, e.g. a first call without :meth:`select`.

        Parameters
        ----------
        pose : Pose or None
            ``None``: the rest pose.
        guard : bool, optional
            Check the correction before returning it (default
            ``params.deform.guard``): one that moves the region farther from
            LBS than ``guard_follow`` of the distance the moving vertices
            travel (the limb would not follow the skeleton), or that has more
            new self-intersecting triangle pairs near the region than LBS
            (pairs the rest mesh has are not counted), or that changes the
            volume of a closed piece it moves by more than LBS does plus
            ``guard_volume`` of the piece's rest volume, is replaced by LBS; a
            volume constraint that adds pairs to the plain correction is
            dropped, if the plain one follows.  A correction whose limb lags is
            first solved again with the limb's near-rigid vertices held
            (``params.deform.limb_hold``), and the blend of the two at the
            largest share of the free solve that follows is judged the same
            way, then the held solve alone (or, when that lags too, LBS plus
            the largest share of the held correction that follows).
            :attr:`last_result` tells which.
        pairs : callable, optional
            ``pairs(vertices) -> (P, 2)``: the guard's self-intersecting pairs
            of a posed mesh, at least those with a face in :attr:`guard_faces`
            (the deformation check counts them once for its own figures too).

        Returns
        -------
        vertices : (V, 3) float64
            In the mesh's vertex order.
        """
        return self._deform(pose, guard, pairs, keep_lbs=False)[0]

    def deform_and_lbs(self, pose: Pose | None, guard: bool | None = None,
                       pairs=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`deform` and the plain LBS it started from, both (V, 3) float64 (new
        arrays): the correction is their difference, with no second blend."""
        return self._deform(pose, guard, pairs, keep_lbs=True)

    def _deform(self, pose, guard, pairs, keep_lbs: bool):
        pose = check_pose(pose, self.skeleton.n_joints)
        guard = self.guard if guard is None else bool(guard)
        T = joint_transforms(self.skeleton, pose)
        labels = self._classes(T)
        turned = _turned(T)
        if self._labels is None:
            self._factorize(labels, turned)
        elif not is_coarser_or_equal(labels, self._labels):
            self._factorize(refine_labels(labels, self._labels), turned | self._moving)
        x = self.lbs(transforms=T)
        self.last_result = "lbs"
        if len(self._cols) == 0:
            return x, (x.copy() if keep_lbs else None)
        lbs_all = x.copy() if guard or keep_lbs else None
        delta = self._delta
        q = None
        if self.rotate:
            q = blended_rotations(self._wj, self._ww, T[:, :, :3])
        if self.rotate:
            delta = rotate_vectors(q[self._rot_index], delta)
        base = self._L_S @ x
        lbs = x[self._cols]
        still = self._still(turned)
        self._still_now = still
        if guard and pairs is None:
            # one count of each posed mesh serves the guard and the contact step: LBS in
            # full first, each later one from the counted pose it differs from least
            pairs = PosedPairs(self.mesh.faces, self._guard_faces)
        if guard:
            pairs(lbs_all)
        self._pairs_now = pairs
        x, alts = self._solve(self._factor, x, lbs, base, delta, q, T, still, guard)
        self.last_result = "correction"
        if not guard:
            self._pairs_now = None
            return x, lbs_all
        if self._held_system is None or not turned.any():
            x = self._guarded(x, alts, lbs_all, turned, T, pairs)
        else:
            x = self._guarded_blend(x, alts, lbs_all, lbs, base, delta, q, T, still, turned,
                                    pairs)
        self._pairs_now = None    # its poses are this call's
        if x is lbs_all and keep_lbs:
            x = lbs_all.copy()
        return x, lbs_all

    def _guarded_blend(self, free, alts, lbs_all, lbs, base, delta, q, T, still, turned,
                       pairs):
        """The guard with the held solve: the free correction if it passes, else the
        blend ``held + s (free - held)`` at the largest ``s`` that follows (``lbs + s
        (held - lbs)`` when the held solve does not follow either), else the held solve,
        else LBS (:attr:`last_result` "correction", "blend", "held", "lbs")."""
        test = self._guard_test(lbs_all, turned, T)
        if pairs is None:
            pairs = PosedPairs(self.mesh.faces, self._guard_faces)
        free_ok = test(free)
        if free_ok:
            x = self._guarded(free, alts, lbs_all, turned, T, pairs, test=test)
            if x is not lbs_all:
                return x
        held, held_alts = self._solve(self._held_factor(), lbs_all.copy(), lbs, base, delta,
                                      q, T, still, True)
        tried = []
        if test(held):
            if not free_ok:
                tried.append(self._blend(held, free, held_alts, alts, test))
            tried.append((held, held_alts, "held"))
        else:
            tried.append(self._blend(lbs_all, held, [], held_alts, test))
        for x, x_alts, shown in tried:
            if x is None:
                continue
            x = self._guarded(x, x_alts, lbs_all, turned, T, pairs, shown, test=test)
            if x is not lbs_all:
                return x
        self.last_result = "lbs"
        return lbs_all

    def _blend(self, start, towards, start_alts, towards_alts, test):
        """(x, alts, "blend") at the largest ``s`` < 1 for which ``x = start + s (towards -
        start)`` passes ``test`` (the alternatives of the same name blended alike, from
        ``start`` where it has none), or (None, None, None) when only ``start`` passes."""
        s = _largest_following(start, towards, test, self._cols)
        if not 0 < s < 1:
            return None, None, None
        cols = self._cols

        def mix(a, b):
            out = a.copy()
            out[cols] += s * (b[cols] - a[cols])
            return out

        mine = {name: a for a, name in start_alts}
        alts = [(mix(mine.get(name, start), b), name) for b, name in towards_alts]
        x = mix(start, towards)
        contact = self._contact_step()
        if contact is not None:
            # a blend of two solves whose skin was pushed apart may cross again
            before = x.copy()
            if contact.apply(x, self._factor, self._still_now, self._rest_pairs(),
                             self._pairs_now):
                alts.append((before, "uncontacted"))
        return x, alts, "blend"

    def _solve(self, factor, x, lbs, base, delta, q, T, still, guard):
        """``x`` (LBS in, overwritten) with the correction of ``factor`` on the solved
        vertices, and what the guard may show instead: ``[(x, name)]``, the correction
        without the volume constraint ("plain"), when it has one, and without the
        contact step ("uncontacted", ``params.deform.contact``, which runs once, after
        the volume constraint)."""
        x[self._cols] = lbs + factor.solve(self._L_SS_T @ (delta - base))
        if self._rigidity is not None:
            # local-global (ARAP) refinement: fit each support vertex's rotation to its
            # one-ring in the solution, rebuild the targets with it, solve again with
            # the same factor
            qk = q if self.rotate else np.tile([0.0, 0.0, 0.0, 1.0], (len(self._idx), 1))
            for _ in range(self.rotation_iterations):
                qk = self._rigidity.local_rotations(x, qk)
                targets = self._rigidity.targets(qk, self._rot_index, self._delta)
                x[self._cols] = lbs + factor.solve(self._L_SS_T @ (targets - base))
        # a vertex that follows only joints at rest in this pose stays exactly at rest,
        # also where the factor let it move (a joint that was moving is back at rest)
        if still.any():
            x[self._cols[still]] = lbs[still]
        alts = []
        if guard and self._volume is not None:
            alts.append((x.copy(), "plain"))
        if self._volume is not None:
            self._volume.restore(x, self._cols, factor, T)
            if still.any():
                x[self._cols[still]] = lbs[still]
        contact = self._contact_step()
        if contact is not None:
            # once, after the volume constraint (each apply is a count of the region and
            # its rounds' recounts: pushing before the constraint too cost 1.6 times the
            # check without the step, against 1.3; docs/deform.md)
            before = x.copy() if guard else None
            if contact.apply(x, factor, still, self._rest_pairs(), self._pairs_now) and guard:
                alts.append((before, "uncontacted"))
        return x, alts

    def _contact_step(self):
        """The contact step of the current factor (``params.deform.contact``), or None."""
        on, offset, depth, over, most, rounds = self._contact_spec
        if not on or not len(self._cols):
            return None
        if self._contact is not None:
            return self._contact
        rest, cols = self.mesh.vertices, self._cols
        # the local radius: the solved vertices' median distance to the skeleton's joints
        radius = float(np.median(cKDTree(self.skeleton.positions).query(rest[cols])[0]))
        e = self.mesh.edges
        solved = np.zeros(len(rest), dtype=bool)
        solved[cols] = True
        e = e[solved[e[:, 0]] & solved[e[:, 1]]]
        edge = float(np.median(np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1))) \
            if len(e) else 0.0
        self._contact = ContactResponse(self.mesh.faces, cols, self.mesh.n_vertices,
                                        self._guard_faces, offset * edge,
                                        depth * max(radius, 1e-12 * self._scale), over,
                                        rounds, most)
        return self._contact

    def _still(self, turned: np.ndarray) -> np.ndarray:
        """(U,) bool: the solved vertices that follow only joints at rest (not ``turned``)."""
        return np.asarray(self._W_cols @ turned.astype(np.float64)).ravel() <= 0

    def _rest_pairs(self) -> np.ndarray:
        """Keys (i * F + j) of the rest mesh's own self-intersecting pairs with a face in
        :attr:`guard_faces` (counted once per region, when the guard first needs them)."""
        if self._rest_keys is None:
            p = self_intersecting_pairs(self.mesh.vertices, self.mesh.faces,
                                        among=self._guard_faces)
            self._rest_keys = _pair_keys(p, self.mesh.n_faces)
        return self._rest_keys

    def _held_factor(self):
        """The factor with the region's vertices of at least ``limb_hold`` weight on the
        moving joints held as anchors (made once per region, when first needed)."""
        if self._held is not None:
            return self._held
        L_SS, cmask, on = self._held_system
        held = np.maximum(cmask, (on >= self.limb_hold - 1e-12).astype(np.float64))
        M = (L_SS.T @ L_SS + sparse.diags(self.omega ** 2 * held)).tocsc()
        self._held = factorize(M, self.solver)
        self.n_factorizations += 1
        return self._held

    def drag_correction(self, pose: Pose | None, transforms: np.ndarray | None = None,
                        lbs: np.ndarray | None = None):
        """The unguarded correction of a frame of the selected bone's drag, on the solved
        vertices only, or None when the frame is no drag of the selection (or needs more
        than the solve: rotation iterations).

        A drag's LBS is one small product per vertex
        (:func:`~skeletor_core.deform.lbs.drag_columns`), so the LBS part of the
        right-hand side, ``L_SS^T L_S x``, is one (U, 7) @ (7, 3) product, its (U, 7)
        factor made once per drag: the frame blends no LBS and makes no sparse product
        with it; the rotations of the coordinates are blended as the drag turns them
        (:class:`~skeletor_core.deform.rotations.DragRotations`).  With
        ``preserve_volume`` the volume constraint is applied as :meth:`deform` does,
        on the LBS of only the vertices it reads.

        Parameters
        ----------
        pose : Pose or None
        transforms : (J, 3, 4) float64, optional
            :func:`~skeletor_core.deform.pose.joint_transforms` of ``pose``, when known.
        lbs : (V, 3) float64, optional
            LBS in this pose, when known (the volume constraint reads it).

        Returns
        -------
        rows : (U,) int64
            The solved vertices (sorted).
        values : (U, 3) float64
            ``deform(pose, guard=False) - lbs(pose)`` at ``rows`` without the contact
            step (to rounding; zero everywhere else).
        """
        if self._drag_start is None or self._rigidity is not None:
            return None
        T = transforms if transforms is not None else joint_transforms(
            self.skeleton, check_pose(pose, self.skeleton.n_joints))
        T0, dynamic = self._drag_start
        M = drag_motion(T, T0, dynamic, self._scale)
        if M is None or not is_coarser_or_equal(self._classes(T), self._labels):
            return None
        self.last_result = "lbs"
        if len(self._cols) == 0:
            return self._cols, np.zeros((0, 3))
        if self._drag_solve is None:
            self._drag_solve = (self._drag_lbs_rhs(T0, dynamic),
                                DragRotations(self._wj, self._ww, T0[:, :, :3], dynamic))
        lbs_rhs, rotations = self._drag_solve
        delta = self._delta
        if self.rotate:
            turn = T[dynamic[0], :, :3] @ T0[dynamic[0], :, :3].T
            q = rotations(T[:, :, :3], turn)
            delta = rotate_vectors(q[self._rot_index], delta)
        values = self._factor.solve(self._L_SS_T @ delta - lbs_rhs @ M.T)
        # as deform: what follows only joints at rest in this pose keeps its LBS
        still = self._still(_turned(T))
        values[still] = 0.0
        if self._volume is not None:
            values = self._drag_volume(values, T, still, lbs)
        self.last_result = "correction"
        return self._cols, values

    def drag_frame(self, pose: Pose | None) -> np.ndarray:
        """A frame shown while the selected bone is dragged: LBS plus
        :meth:`drag_correction`, (V, 3) float64 (a new array).

        The correction as solved, with its volume constraint, and with the guard's
        tests that count no pairs (``params.deform.guard``): a frame whose limb would
        lag its rigid turn, or that would swell a closed piece, shows LBS plus the
        largest share of the correction that passes (:meth:`drag_guard`).  No contact
        step (``params.deform.contact``) and no pair count: they run where the
        correction is shown for good (the guarded :meth:`deform` of a pause or of the
        drag's end replaces the frame).  A pose that is no drag of the selection takes
        ``deform(pose, guard=False)``, through the same tests.
        """
        pose = check_pose(pose, self.skeleton.n_joints)
        T = joint_transforms(self.skeleton, pose)
        x = self._drag_lbs(T)
        fast = None if x is None else self.drag_correction(pose, T, x)
        if fast is None:
            solved = self.deform(pose, guard=False)
            if not self.guard or len(self._cols) == 0:
                return solved
            x = self.lbs(transforms=T)
            fast = (self._cols, solved[self._cols] - x[self._cols])
            values = self.drag_guard(fast[1], T, x)
            if values is fast[1]:
                return solved
            x[self._cols] += values
            return x
        rows, values = fast
        if self.guard and len(rows):
            values = self.drag_guard(values, T, x)
        x[rows] += values
        return x

    def drag_guard(self, values, transforms, lbs) -> np.ndarray:
        """The share of a moving frame's correction that passes the guard's cheap tests.

        ``values`` (U, 3) is the correction on the solved vertices, ``lbs`` (V, 3) LBS
        under ``transforms``.  The tests are those of :meth:`deform`'s guard that count
        no pairs: the limb follows its rigid turn (:meth:`follows`) and no closed piece
        the solve moves changes its volume by more than LBS does plus
        ``guard_volume``.  A correction that fails is shown as ``s * values``, LBS plus
        the largest share ``s`` (to ``2**-10``) that passes (the limb's miss is convex
        in ``s`` and LBS passes); :attr:`last_result` is "correction" (``s = 1``),
        "blend" or "lbs" (``s = 0``).

        Each test is a sum over the vertices and faces that blend joints (made once
        per drag): a limb vertex with all its weight on its heaviest joint is at its
        rigid turn in LBS, and the faces of a piece whose vertices all follow one joint
        alone add ``S + t . (R n)`` to its volume under that joint's rigid ``[R | t]``
        (``S`` and ``n`` of their rest positions).
        """
        g = self._drag_guard_setup(_turned(transforms))
        if g is None:
            self.last_result = "lbs"
            return np.zeros_like(values)
        T = np.asarray(transforms)

        def rigid_of(part):
            # each part of the limb is sorted by heaviest joint: one small product a joint
            rest, runs = g[part]
            out = np.empty_like(rest)
            for k, lo, hi in runs:
                np.matmul(rest[lo:hi], T[k, :, :3].T, out=out[lo:hi])
                out[lo:hi] += T[k, :, 3]
            return out

        def norms(v):
            return np.sqrt((v * v).sum(axis=1))

        a = lbs[g["limb"][g["in_cols"]]] - rigid_of("rest_in")
        b = values[g["at_cols"]]
        a_lbs = float(norms(a).sum())
        # the limb's miss under LBS plus s * values is (rest + |a + s b|) / travel, at most
        # LBS's own (a pass) when |a + s b| <= |a|; the rest and the travel are counted
        # only for a frame that lags more than that
        found = {}

        def limit():
            if "limit" not in found:
                travel = float(norms(rigid_of("rest_all") - g["rest_all"][0]).sum())
                rest = float(norms(lbs[g["limb"][g["blended"]]] - rigid_of("rest_out")).sum())
                found["limit"] = (rest, -np.inf if travel <= 0 else max(
                    self.guard_follow * travel, rest + a_lbs))
            return found["limit"]

        if g["v0"] is not None:
            # six times each piece's volume change from LBS under s * values, a cubic in
            # s, from the faces with a solved vertex
            v6 = 6.0 * g["v0"]
            p = lbs[g["c_faces"]]
            q = np.zeros_like(p)
            inside = g["c_at"] >= 0
            q[inside] = values[g["c_at"][inside]]
            p0, p1, p2, q0, q1, q2 = p[:, 0], p[:, 1], p[:, 2], q[:, 0], q[:, 1], q[:, 2]
            c_piece = g["c_piece"]
            coef = [np.bincount(c_piece, w, minlength=len(v6)) for w in (
                det3(q0, p1, p2) + det3(p0, q1, p2) + det3(p0, p1, q2),
                det3(p0, q1, q2) + det3(q0, p1, q2) + det3(q0, q1, p2),
                det3(q0, q1, q2))]

        def v_lbs():
            # six times each piece's LBS volume: the blended faces, the rigid groups and
            # the rest part made once
            if "v" not in found:
                t = lbs[g["faces"]]
                v = g["const"] + np.bincount(g["piece"], det3(t[:, 0], t[:, 1], t[:, 2]),
                                             minlength=len(v6))
                gk = g["group_joint"]
                if len(gk):
                    turn = np.einsum("gij,gj->gi", T[gk, :, :3], g["group_n"])
                    v = v + np.bincount(g["group_piece"], g["group_s"] + np.einsum(
                        "gi,gi->g", T[gk, :, 3], turn), minlength=len(v6))
                found["v"] = v
            return found["v"]

        def passes(s):
            far = float(norms(a + s * b).sum())
            if far > a_lbs:
                rest, most = limit()
                if rest + far > most:
                    return False
            if g["v0"] is None:
                return True
            c1, c2, c3 = coef
            dv = s * (c1 + s * (c2 + s * c3))
            # |V/v0 - 1| <= |V_lbs/v0 - 1| + guard_volume holds when the change is at most
            # guard_volume of the rest volume; LBS's volume is counted only past that
            if np.all(np.abs(dv) <= self.guard_volume * np.abs(v6)):
                return True
            v = v_lbs()
            return bool(np.all(np.abs((v + dv) / v6 - 1.0)
                               <= np.abs(v / v6 - 1.0) + self.guard_volume))

        share = _largest_passing(passes)
        if share == 1.0:
            self.last_result = "correction"
            return values
        self.last_result = "blend" if share > 0 else "lbs"
        return share * values

    def _drag_guard_setup(self, turned):
        """What :meth:`drag_guard` reuses while the factor and the turned joints stay the
        same (a drag's frames), or None when no vertex has half its weight on turned
        joints."""
        key = (self._factor, turned.tobytes())
        cached = self._drag_guard_cache
        if cached is not None and cached[0][0] is key[0] and cached[0][1] == key[1]:
            return cached[1]
        rest = self.mesh.vertices
        wj, ww = self.weights.joints, self.weights.weights
        limb, heaviest = self._limb(turned)
        setup = None
        if len(limb):
            order = np.argsort(heaviest, kind="stable")
            limb, heaviest = limb[order], heaviest[order]

            def part(rows):
                # the rest positions of a part of the limb and its runs of one joint
                h = heaviest[rows]
                cut = np.flatnonzero(np.diff(h)) + 1
                lo = np.concatenate([[0], cut]).astype(np.int64)
                hi = np.concatenate([cut, [len(h)]]).astype(np.int64)
                return rest[limb[rows]], [(int(h[i]), int(i), int(j)) for i, j in
                                          zip(lo, hi)] if len(h) else []

            # a vertex that follows one joint alone: its LBS is that joint's rigid motion
            alone = np.count_nonzero(ww > 0, axis=1) == 1
            one = wj[np.arange(len(wj)), np.argmax(ww, axis=1)]
            at = np.full(self.mesh.n_vertices, -1, dtype=np.int64)
            at[self._cols] = np.arange(len(self._cols))
            in_cols = at[limb] >= 0
            inside = np.flatnonzero(in_cols)
            blended = np.flatnonzero(~in_cols & ~alone[limb])
            setup = {"limb": limb, "in_cols": inside, "at_cols": at[limb[in_cols]],
                     "blended": blended, "rest_in": part(inside), "rest_out": part(blended),
                     "rest_all": part(np.arange(len(limb))), "v0": None}
            pieces = self._closed_pieces()
            if pieces is not None:
                faces, piece, v0 = pieces
                # the faces with a vertex that can move (weight on a turned joint, or
                # solved) that do not follow one joint alone, counted each frame; those
                # that do, by joint and piece; the others keep their rest part
                moves = np.asarray(self._W @ turned.astype(np.float64)).ravel() > 0
                moves[self._cols] = True
                var = moves[faces].any(axis=1)
                fj = one[faces]
                rigid = alone[faces].all(axis=1) & (fj[:, 0] == fj[:, 1]) & \
                    (fj[:, 0] == fj[:, 2]) & var
                t = rest[faces[~var]]
                const = np.bincount(piece[~var], det3(t[:, 0], t[:, 1], t[:, 2]),
                                    minlength=len(v0))
                t = rest[faces[rigid]]
                group, inverse = np.unique(np.stack([fj[rigid, 0], piece[rigid]], axis=1),
                                           axis=0, return_inverse=True)
                inverse = inverse.ravel()
                n = (np.cross(t[:, 0], t[:, 1]) + np.cross(t[:, 1], t[:, 2])
                     + np.cross(t[:, 2], t[:, 0]))
                touched = (at[faces] >= 0).any(axis=1)
                blend = var & ~rigid
                setup.update(
                    v0=v0, const=const, faces=faces[blend], piece=piece[blend],
                    group_joint=group[:, 0], group_piece=group[:, 1],
                    group_s=np.bincount(inverse, det3(t[:, 0], t[:, 1], t[:, 2]),
                                        minlength=len(group)),
                    group_n=np.stack([np.bincount(inverse, n[:, i], minlength=len(group))
                                      for i in range(3)], axis=1),
                    c_faces=faces[touched], c_at=at[faces[touched]],
                    c_piece=piece[touched])
        self._drag_guard_cache = (key, setup)
        return setup

    def _drag_lbs(self, T) -> np.ndarray | None:
        """LBS under ``T`` from the drag's start (a new array), or None when ``T`` is no
        drag of the selection: only the vertices with weight on the dynamic joints move,
        each by one small product (:func:`~skeletor_core.deform.lbs.drag_columns`); equal
        to :meth:`lbs` to rounding."""
        start = self._drag_start
        M = None if start is None else drag_motion(T, start[0], start[1], self._scale)
        if M is None:
            return None
        if self._drag_base is None or self._drag_base[0] is not start:
            base = self.lbs(transforms=start[0])
            rows, D = drag_columns(self.mesh.vertices, self._W, start[0], start[1], base)
            self._drag_base = (start, base, rows, D)
        _, base, rows, D = self._drag_base
        x = base.copy()
        x[rows] = D @ M.T
        return x

    def _drag_volume(self, values, T, still, lbs=None) -> np.ndarray:
        """``values`` with the volume constraint of :meth:`_solve`: LBS (``lbs`` when
        given) is blended only on the vertices the constraint reads (the solved ones and
        those of its faces)."""
        if self._drag_volume_rows is None or self._drag_volume_rows[0] is not self._factor:
            rows = np.union1d(self._volume.vertices, self._cols)
            self._drag_volume_rows = (self._factor, rows, self._W[rows],
                                      np.zeros((self.mesh.n_vertices, 3)))
        _, rows, W, x = self._drag_volume_rows
        x[rows] = apply_blended(self.mesh.vertices[rows], blend_transforms(W, T)) \
            if lbs is None else lbs[rows]
        lbs = x[self._cols]
        x[self._cols] = lbs + values
        self._volume.restore(x, self._cols, self._factor, T)
        values = x[self._cols] - lbs
        values[still] = 0.0
        return values

    def _drag_lbs_rhs(self, T0, dynamic) -> np.ndarray:
        """(U, 7): ``L_SS^T L_S D`` for the drag's ``D`` on the vertices the rows touch."""
        touched = np.unique(self._L_S.indices)
        v, W = self.mesh.vertices[touched], self._W[touched]
        base = apply_blended(v, blend_transforms(W, T0))
        rows, D = drag_columns(v, W, T0, dynamic, base)
        full = np.zeros((len(touched), 7))
        full[:, 4:] = base
        full[rows] = D
        return np.ascontiguousarray(self._L_SS_T @ (self._L_S[:, touched] @ full))

    def follows(self, x, lbs, turned, transforms) -> bool:
        """Whether ``x`` follows the skeleton (the guard's first test).

        The limb is the vertices with at least half their weight on the turned
        joints (the quality benchmark's limb); each should turn rigidly with
        its heaviest turned joint.  ``x`` follows when the limb's mean distance
        from that rigid turn, over the mean distance the turn moves it (the
        benchmark's ``miss``), is at most ``guard_follow``, or at most LBS's
        own where LBS misses by more.  (Comparing with LBS instead of the
        rigid turn let a correction through that missed by LBS's miss plus
        ``guard_follow``.)

        Parameters
        ----------
        x, lbs : (V, 3) float64
            The correction and LBS in this pose.
        turned : (J,) bool
            The joints whose transform is not the identity.
        transforms : (J, 3, 4) float64
        """
        return self._follow_test(lbs, turned, transforms)(x)

    def _limb(self, turned) -> tuple[np.ndarray, np.ndarray]:
        """The guard's limb under the ``turned`` (J,) joints: the vertices with at least
        half their weight on them (the quality benchmark's limb), (L,) int64, and the
        heaviest turned joint of each, (L,) int64, whose rigid turn it should follow."""
        wj, ww = self.weights.joints, self.weights.weights
        on = np.where(turned[wj], ww, 0.0)          # (V, K) weight on turned joints
        limb = np.flatnonzero(on.sum(axis=1) >= 0.5)
        return limb, wj[limb, np.argmax(on[limb], axis=1)]

    def _follow_test(self, lbs, turned, transforms):
        """``test(x) -> bool``: :meth:`follows` for this pose, its limb found once."""
        rest = self.mesh.vertices
        limb, heaviest = self._limb(turned)
        if len(limb) == 0:
            return lambda x: False
        T = np.asarray(transforms)[heaviest]
        r = rest[limb]
        rigid = np.einsum("nij,nj->ni", T[:, :, :3], r) + T[:, :, 3]
        travel = float(np.linalg.norm(rigid - r, axis=1).sum())
        if travel <= 0:
            return lambda x: False
        miss_lbs = float(np.linalg.norm(lbs[limb] - rigid, axis=1).sum()) / travel
        limit = max(self.guard_follow, miss_lbs)

        def test(x):
            return float(np.linalg.norm(x[limb] - rigid, axis=1).sum()) / travel <= limit

        return test

    def _guard_test(self, lbs, turned, transforms):
        """``test(x) -> bool``: :meth:`follows` for this pose, and no closed piece the
        solve moves changes its volume by more than LBS's change plus ``guard_volume``
        of its rest volume (a closed sheet the region reaches but does not hold swells,
        issue 13's volume goal: the correction must not show a worse volume than LBS)."""
        follows = self._follow_test(lbs, turned, transforms)
        if self._closed_pieces() is None:
            return follows
        change = self._volume_change
        limit = change(lbs) + self.guard_volume

        def test(x):
            return follows(x) and bool(np.all(change(x) <= limit))

        return test

    def _closed_pieces(self):
        """(faces (F', 3), piece (F',), rest volume (P,)) of the closed pieces with a
        solved vertex (made once per factor), or None when there is none."""
        if self._pieces is None:
            mesh = self.mesh
            closed = closed_faces(mesh)
            in_cols = np.zeros(mesh.n_vertices, dtype=bool)
            in_cols[self._cols] = True
            comp = mesh.face_components[closed]
            touched = np.unique(comp[in_cols[mesh.faces[closed]].any(axis=1)])
            keep = np.isin(comp, touched)
            faces = mesh.faces[closed[keep]]
            piece = np.searchsorted(touched, comp[keep])
            v0 = piece_volumes(mesh.vertices, faces, piece, len(touched))
            ok = np.abs(v0) > 0
            keep = ok[piece]
            self._pieces = (faces[keep], np.cumsum(ok)[piece[keep]] - 1, v0[ok]) \
                if ok.any() else ()
        return self._pieces or None

    def _guarded(self, x, alts, lbs, turned, transforms, pairs=None, shown="correction",
                 test=None):
        """``x`` (what :attr:`last_result` calls ``shown``), or what the guard of
        :meth:`deform` shows instead."""
        self.last_result = shown
        if test is None:
            test = self._guard_test(lbs, turned, transforms)
        partial = None
        if not test(x):
            # the contact step may push a limb at the edge of the test past it: then the
            # same correction without it is judged instead
            before = [a for a, name in alts or () if name == "uncontacted"]
            if not before or not test(before[0]):
                self.last_result = "lbs"
                return lbs
            contacted, x = x, before[0]
            alts = [(a, name) for a, name in alts if name != "uncontacted"]
            self.last_result = "uncontacted"
            # and the largest share of the step that still follows (the limb's miss is
            # convex along it), a candidate below
            share = _largest_following(x, contacted, test, self._cols)
            if 0 < share < 1:
                partial = x.copy()
                partial[self._cols] += share * (contacted[self._cols] - x[self._cols])
        among = self._guard_faces
        if pairs is None:
            # LBS is counted first; the correction then only where it moved a face
            pairs = PosedPairs(self.mesh.faces, among)

        rest = self._rest_pairs()

        def count(v):
            p = pairs(v)
            p = p[among[p[:, 0]] | among[p[:, 1]]]
            # only the pairs the bend made: a correction that parts the model's own
            # (clothes, eyes) may not make as many new ones
            return int(np.count_nonzero(~np.isin(_pair_keys(p, len(among)), rest)))

        n_lbs = count(lbs)
        n_x = count(x)
        for alt, name in alts or ():
            if n_x == 0:
                break
            if not test(alt):
                continue
            n_alt = count(alt)
            if n_alt < n_x:
                x, n_x = alt, n_alt
                self.last_result = name
        if n_x > n_lbs:
            self.last_result = "lbs"
            x, n_x = lbs, n_lbs
        # the share of the contact step that follows ("blend"), shown only when it has
        # fewer pairs than what the guard chose and no closed piece's volume further from
        # rest than there and in LBS (issue 13: the volume no worse than LBS's; a share of
        # the push can flatten a piece the volume constraint had filled)
        if partial is not None and n_x > 0 and test(partial):
            n_partial = count(partial)
            if n_partial < n_x and self._volume_no_worse(partial, x, lbs):
                x, n_x = partial, n_partial
                self.last_result = "blend"
        return x

    def _volume_no_worse(self, x, than, lbs) -> bool:
        """Whether no closed piece the solve moves has its volume further from rest in
        ``x`` than in both ``than`` and ``lbs``."""
        if self._closed_pieces() is None:
            return True
        change = self._volume_change
        return bool(np.all(change(x) <= np.maximum(change(than), change(lbs))))

    def _volume_change(self, x) -> np.ndarray:
        """(P,) |V / V_rest - 1| of each closed piece of :meth:`_closed_pieces` in ``x``."""
        faces, piece, v0 = self._closed_pieces()
        return np.abs(piece_volumes(x, faces, piece, len(v0)) / v0 - 1.0)


def _pair_keys(pairs, n_faces) -> np.ndarray:
    return pairs[:, 0] * n_faces + pairs[:, 1]


def _largest_following(start, towards, test, cols, steps: int = 10) -> float:
    """The largest ``s`` in [0, 1] (to ``2**-steps``) for which ``start + s (towards -
    start)``, changed on ``cols`` only, passes ``test``; 0 when only ``start`` does.

    The limb's miss is a sum of distances, convex in ``s``, so the passing ``s`` form
    one interval from 0 and bisection finds its end.
    """
    x = start.copy()

    def at(s):
        x[cols] = start[cols] + s * (towards[cols] - start[cols])
        return test(x)

    return _largest_passing(at, steps)


def _largest_passing(passes, steps: int = 10) -> float:
    """The largest ``s`` in [0, 1] (to ``2**-steps``) with ``passes(s)``, for a test whose
    passing ``s`` form one interval from 0: 1.0 exactly when ``passes(1.0)``, else by
    bisection (0.0 when no tried ``s`` passes)."""
    if passes(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if passes(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _turned(transforms) -> np.ndarray:
    """(J,) bool: the joints whose transform is not exactly the rest one ``[I | 0]``."""
    T = np.asarray(transforms)
    return np.any(T[:, :, :3] != np.eye(3), axis=(1, 2)) | np.any(T[:, :, 3] != 0, axis=1)


def deform_mesh(mesh: Mesh, skeleton: Skeleton, weights: SkinWeights, pose: Pose | None,
                method: str = "laplacian", params: Params | None = None) -> np.ndarray:
    """Pose a mesh once: plain LBS, dual quaternion skinning, or LBS with the correction.

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton
    weights : SkinWeights
    pose : Pose or None
        ``None``: the rest pose.
    method : {"laplacian", "lbs", "dqs"}
    params : Params, optional

    Returns
    -------
    vertices : (V, 3) float64
        In the mesh's vertex order (the rig report's).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    check_mesh(mesh)
    if method == "lbs":
        from .lbs import linear_blend_skinning

        return linear_blend_skinning(mesh.vertices, skeleton, weights, pose)
    if method == "dqs":
        from .dqs import dual_quaternion_skinning

        return dual_quaternion_skinning(mesh.vertices, skeleton, weights, pose)
    return LaplacianDeformer(mesh, skeleton, weights, params).deform(pose)
