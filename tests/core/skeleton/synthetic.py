"""Synthetic segmentations for the skeleton and skinning tests.

Faces of generated shapes are labelled by geometric rules, and the boundary
loops are computed here from the labels, so that these tests do not depend on
the segmentation stage.
"""

from __future__ import annotations

import numpy as np

from skeletor_core.types import Boundary, Mesh, ReferenceBone, Segmentation


def _chain_loops(edges: np.ndarray) -> list:
    """Order undirected edges (E, 2) into vertex loops (or open paths)."""
    from collections import defaultdict

    adj = defaultdict(list)
    for k, (a, b) in enumerate(edges):
        adj[a].append((b, k))
        adj[b].append((a, k))
    used = np.zeros(len(edges), bool)
    loops = []
    # start open paths at odd-degree vertices first, then closed loops
    starts = [v for v in adj if len(adj[v]) % 2 == 1] + list(adj)
    for s in starts:
        while any(not used[k] for _, k in adj[s]):
            path = [s]
            v = s
            while True:
                nxt = [(w, k) for w, k in adj[v] if not used[k]]
                if not nxt:
                    break
                w, k = nxt[0]
                used[k] = True
                if w == s:
                    break
                path.append(w)
                v = w
            loops.append(np.array(path, dtype=np.int64))
    return loops


def _boundary(mesh: Mesh, kind: str, parts, loop: np.ndarray) -> Boundary:
    pts = mesh.vertices[loop]
    nxt = np.roll(pts, -1, axis=0)
    seg = np.linalg.norm(nxt - pts, axis=1)
    mid = 0.5 * (pts + nxt)
    centre = (mid * seg[:, None]).sum(axis=0) / max(seg.sum(), 1e-300)
    return Boundary(kind, tuple(parts), loop, centre, float(seg.sum()))


def boundaries_from_labels(mesh: Mesh, labels: np.ndarray) -> tuple:
    """Segment and open-end boundary loops of a face labelling."""
    labels = np.asarray(labels, dtype=np.int64)
    f = mesh.faces
    nb = mesh.face_neighbors
    out = []
    rows = np.repeat(np.arange(len(f)), 3)
    k = np.tile(np.arange(3), len(f))
    e = np.stack([f[rows, k], f[rows, (k + 1) % 3]], axis=1)
    other = nb.ravel()
    # segment edges: once per face pair
    seg = (other >= 0) & (labels[rows] != labels[np.maximum(other, 0)]) & (rows < other)
    pa = np.minimum(labels[rows[seg]], labels[other[seg]])
    pb = np.maximum(labels[rows[seg]], labels[other[seg]])
    es = e[seg]
    for a, b in sorted(set(zip(pa.tolist(), pb.tolist()))):
        sel = (pa == a) & (pb == b)
        for loop in _chain_loops(es[sel]):
            if len(loop) >= 3:
                out.append(_boundary(mesh, "segment", (a, b), loop))
    # open edges
    op = other < 0
    for p in np.unique(labels[rows[op]]):
        sel = op & (labels[rows] == p)
        for loop in _chain_loops(e[sel]):
            if len(loop) >= 3:
                out.append(_boundary(mesh, "open", (int(p), -1), loop))
    return tuple(out)


def segmentation_from_labels(mesh: Mesh, labels) -> Segmentation:
    labels = np.asarray(labels, dtype=np.int64)
    return Segmentation(labels, int(labels.max()) + 1, boundaries_from_labels(mesh, labels))


def reference_bones_for(mesh: Mesh, labels, polylines) -> list:
    """One reference bone per part: the given polyline, seeded with the part's faces."""
    labels = np.asarray(labels, dtype=np.int64)
    return [ReferenceBone(np.asarray(pl, float), np.flatnonzero(labels == i), (i,), ((i, 0),))
            for i, pl in enumerate(polylines)]


def label_by_nearest_polyline(mesh: Mesh, polylines) -> np.ndarray:
    """Label each face by the nearest polyline (a stand-in segmentation)."""
    from skeletor_core.skeleton.geometry import polyline_distances

    c = mesh.face_centroids
    d = np.stack([polyline_distances(np.asarray(pl, float), c) for pl in polylines], axis=1)
    return np.argmin(d, axis=1)
