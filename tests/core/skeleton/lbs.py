"""A tiny linear blend skinning with the Pose convention of skeletor_core.types, for tests.

``T_j = T_parent(j) o Rot(R_j about the rest position of parent(j))`` (a root
turns about itself); a vertex moves by ``sum_j w_j T_j``.
"""

from __future__ import annotations

import numpy as np


def joint_transforms(skeleton, rotations):
    n = skeleton.n_joints
    out = np.zeros((n, 3, 4))
    pos = skeleton.positions
    for j in range(n):
        p = skeleton.parents[j]
        pivot = pos[p] if p >= 0 else pos[j]
        r = rotations[j]
        local = np.hstack([r, (pivot - r @ pivot)[:, None]])
        if p >= 0:
            a, t = out[p][:, :3], out[p][:, 3]
            out[j] = np.hstack([a @ local[:, :3], (a @ local[:, 3] + t)[:, None]])
        else:
            out[j] = local
    return out


def lbs(vertices, skeleton, weights, rotations):
    t = joint_transforms(skeleton, rotations)
    moved = np.einsum("jab,vb->vja", t[:, :, :3], vertices) + t[:, :, 3][None]
    sel = moved[np.arange(len(vertices))[:, None], weights.joints]  # (V, 4, 3)
    return np.einsum("vk,vka->va", weights.weights, sel)


def rotation(axis, angle_deg):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    th = np.radians(angle_deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k
