"""Loading meshes: OBJ, PLY, STL, OFF (through trimesh) and GLB/glTF.

The loader keeps the file's coordinates and every connected component, and
cleans what would break the pipeline: polygons are triangulated, exactly
duplicated vertices merged (so seams of UVs and normals close), degenerate and
duplicated faces and unreferenced vertices dropped.  The file's own vertices,
with their normals, UVs, colours and materials, stay in
:attr:`LoadedMesh.scene` (:mod:`skeletor_core.io.scene`) for the export, each
mapped to the welded vertex it became.  What the loader changed is recorded in
:attr:`LoadedMesh.notes` (shown to the user).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from ..errors import MeshLoadError, OutputError
from ..types import Mesh
from .atomic import atomic_write
from .files import check_input

#: Extensions the loader accepts, lower case.
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Extensions :func:`save_mesh` writes, lower case.
SAVE_EXTENSIONS = (".obj", ".ply", ".stl", ".off")


@dataclass(frozen=True, eq=False)
class LoadedMesh:
    """A mesh and what the loader did to the file's data.

    Attributes
    ----------
    mesh : Mesh
        The welded, cleaned mesh the pipeline works on.
    source_vertex : (V,) int64
        For each mesh vertex, the index of the first file vertex it came from
        (file vertices are those of :attr:`scene`, its primitives concatenated).
    notes : tuple of str
        Plain-language remarks: faces dropped, vertices merged, holes, components.
    scene : Scene or None
        The model as the file has it: primitives, normals, UVs, colours, materials.
    vertex_map : (N,) int64 or None
        For each file vertex, the mesh vertex it became (a vertex that the
        cleaning dropped maps to the nearest mesh vertex).
    """

    mesh: Mesh
    source_vertex: np.ndarray
    notes: tuple
    scene: object = None
    vertex_map: np.ndarray | None = None


def load_mesh(path) -> Mesh:
    """Load a triangle mesh from ``path``; see :func:`load_mesh_detailed`."""
    return load_mesh_detailed(path).mesh


def load_mesh_detailed(path) -> LoadedMesh:
    """Load a mesh file and clean it for the pipeline.

    Parameters
    ----------
    path : str or os.PathLike
        An OBJ, PLY, STL, OFF, GLB or glTF file.

    Returns
    -------
    LoadedMesh

    Raises
    ------
    MeshLoadError
        The file is missing, unreadable, empty, a point cloud, has no faces,
        or has NaN or infinite coordinates.  The message names the file.
    """
    path = os.fspath(path)
    name = os.path.basename(path) or path
    size = check_input(path, MeshLoadError, "mesh file")
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise MeshLoadError(
            f"{name}: unsupported mesh format {ext or '(no extension)'}; "
            f"use one of {', '.join(MESH_EXTENSIONS)}"
        )
    if size == 0:
        raise MeshLoadError(f"{name}: the file is empty")
    if ext == ".obj":
        _check_obj_indices(path, name)
    from .scene import read_scene

    scene, notes = read_scene(path, name, ext)
    loaded = clean_mesh(scene.positions(), scene.faces(), path=path)
    return LoadedMesh(mesh=loaded.mesh, source_vertex=loaded.source_vertex,
                      notes=tuple(notes) + loaded.notes, scene=scene,
                      vertex_map=loaded.vertex_map)


#: Bytes that end a vertex reference of an OBJ face line.
_OBJ_SEPARATORS = np.zeros(256, dtype=bool)
_OBJ_SEPARATORS[list(b" \t/\r\n")] = True


def _obj_zero_index_line(data: bytes, chunk: int = 1 << 24) -> int | None:
    """The first line of OBJ text whose face refers to vertex 0, or None.

    OBJ numbers vertices from 1 (negative: from the end), so a 0 is no vertex;
    readers turn it into -1, the last vertex, silently.  Vectorised over
    chunks of the bytes: a lone ``0`` (signed or not) between separators, on a
    line that starts with ``f``.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    n, sep = len(buf), _OBJ_SEPARATORS
    last_newline = -1
    for start in range(0, n, chunk):
        a = buf[start:start + chunk]
        newlines = start + np.flatnonzero(a == 10)
        z = start + np.flatnonzero(a == 48)
        z = z[sep[buf[np.minimum(z + 1, n - 1)]] | (z + 1 >= n)]
        if len(z):
            before = buf[z - 1]
            signed = ((before == 43) | (before == 45)) & sep[buf[np.maximum(z - 2, 0)]]
            z = z[(sep[before] & (before != 10) & (before != 13)) | signed]
        if len(z):
            starts = np.concatenate([[last_newline], newlines])
            line_start = starts[np.searchsorted(starts, z) - 1] + 1
            face = (buf[line_start] == ord("f")) & np.isin(buf[np.minimum(line_start + 1, n - 1)],
                                                            (32, 9))
            for p, ls in zip(z[face], line_start[face]):
                if b"#" not in data[ls:p]:  # not in a comment
                    return int(np.count_nonzero(buf[:p] == 10)) + 1
        if len(newlines):
            last_newline = int(newlines[-1])
    return None


_OBJ_VERTEX = re.compile(rb"^[ \t]*v[ \t]", re.M)
_OBJ_FACE = re.compile(rb"^[ \t]*f[ \t]([^\n#]*)", re.M)


def obj_index_out_of_range(data: bytes) -> str | None:
    """Where an OBJ face refers to a vertex the file does not have, in words, or None.

    ``"line 6: a face refers to vertex 9, but the file has 4 vertices"``.  A
    positive index counts from 1 over all the file's vertices, a negative one
    back from the last (as the reader takes them).  A line-by-line scan, for
    the message of a file the reader refused (not on the way of a good file).
    """
    n_vertices = len(_OBJ_VERTEX.findall(data))
    line, at = 1, 0
    for m in _OBJ_FACE.finditer(data):
        for token in m.group(1).split():
            head = token.split(b"/", 1)[0]
            try:
                k = int(head)
            except ValueError:
                continue
            if k > n_vertices or -k > n_vertices:
                line += data.count(b"\n", at, m.start())
                return (f"line {line}: a face refers to vertex {k}, but the file has "
                        f"{n_vertices} vertices")
    return None


def _check_obj_indices(path: str, name: str) -> None:
    """Refuse an OBJ face that refers to vertex 0 (readers would wrap it to the last)."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise MeshLoadError(f"{name}: cannot read the file ({exc.strerror or exc})") from None
    line = _obj_zero_index_line(data)
    if line is not None:
        raise MeshLoadError(f"{name}: line {line}: a face refers to vertex 0, but OBJ "
                            "numbers vertices from 1")


def _check_size(used: np.ndarray, name: str) -> None:
    """Refuse coordinates too large or a model too small to compute with, saying so
    (``params.InputParams.max_coordinate`` and ``min_extent``)."""
    from ..params import INPUT

    big = float(np.abs(used).max())
    if big > INPUT.max_coordinate:
        raise MeshLoadError(f"{name}: coordinates reach {big:.3g}, beyond the "
                            f"{INPUT.max_coordinate:g} the rigger computes with (lengths and "
                            "areas overflow, and glTF stores 32-bit floats); scale the model "
                            "down")
    extent = float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))
    if 0 < extent < INPUT.min_extent:
        raise MeshLoadError(f"{name}: the model is only {extent:.3g} across, below the "
                            f"{INPUT.min_extent:g} the rigger computes with; scale the model up")


def _referenced(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The vertices some face refers to, ascending: ``np.unique(faces)``, by a mask (np.unique
    hashes or sorts every corner, over a second on a million-face scan)."""
    used = np.zeros(n_vertices, dtype=bool)
    used[faces.ravel()] = True
    return np.flatnonzero(used)


def clean_mesh(vertices, faces, path: str | None = None) -> LoadedMesh:
    """Clean raw arrays into a :class:`Mesh` the pipeline can use.

    Parameters
    ----------
    vertices : (N, 3) float
    faces : (M, 3) int
    path : str, optional
        Named in error messages and kept on the mesh.
    """
    name = os.path.basename(path) if path else "mesh"
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshLoadError(f"{name}: vertices must have shape (N, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshLoadError(f"{name}: faces must be triangles, shape (M, 3), got {faces.shape}")
    if len(vertices) == 0:
        raise MeshLoadError(f"{name}: the mesh has no vertices")
    if len(faces) == 0:
        raise MeshLoadError(f"{name}: the mesh has no faces (a point cloud?)")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshLoadError(
            f"{name}: {int(bad.sum())} vertices have NaN or infinite coordinates "
            f"(first: vertex {first})"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        worst = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise MeshLoadError(
            f"{name}: faces refer to vertex {worst} but there are only "
            f"{len(vertices)} vertices"
        )
    _check_size(vertices[_referenced(faces, len(vertices))], name)
    notes = []

    # merge exact duplicates, keeping the order of first occurrence
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    merged_vertices = vertices[first[order]]
    merged_source = first[order]
    faces = rank[inverse[faces]]
    n_merged = len(vertices) - len(merged_vertices)
    if n_merged:
        notes.append(f"merged {n_merged} duplicate vertices")
    vertex_map = rank[inverse]

    # degenerate faces: repeated index or (numerically) zero area
    tri = merged_vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # an unused far vertex sets no scale
    used = merged_vertices[_referenced(faces, len(merged_vertices))]
    diag = float(np.linalg.norm(np.ptp(used, axis=0))) or 1.0
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    degenerate = repeated | (area2 <= 1e-14 * diag * diag)
    if degenerate.any():
        notes.append(f"dropped {int(degenerate.sum())} degenerate faces")
        faces = faces[~degenerate]
    if len(faces) == 0:
        raise MeshLoadError(f"{name}: every face is degenerate (zero area); nothing to rig")

    # duplicated faces (same three vertices in any order), keep the first (a stable
    # lexsort of the sorted triples: np.unique over rows takes seconds on a scan)
    triples = np.sort(faces, axis=1)
    order = np.lexsort((triples[:, 2], triples[:, 1], triples[:, 0]))
    ranked = triples[order]
    keep = order[np.r_[True, np.any(ranked[1:] != ranked[:-1], axis=1)]]
    if len(keep) < len(faces):
        notes.append(f"dropped {len(faces) - len(keep)} duplicate faces")
        faces = faces[np.sort(keep)]

    # unreferenced vertices
    used = np.zeros(len(merged_vertices), bool)
    used[faces.ravel()] = True
    if not used.all():
        notes.append(f"dropped {int((~used).sum())} vertices used by no face")
        remap = np.cumsum(used) - 1
        faces = remap[faces]
        dropped = ~used[vertex_map]
        vertex_map = remap[vertex_map]
        merged_vertices = merged_vertices[used]
        merged_source = merged_source[used]
        if dropped.any():
            from scipy.spatial import cKDTree

            vertex_map[dropped] = cKDTree(merged_vertices).query(vertices[dropped])[1]

    mesh = Mesh(merged_vertices, faces, path=path)
    if mesh.n_components > 1:
        notes.append(f"{mesh.n_components} separate pieces (connected components)")
    n_holes = _count_loops(mesh.boundary_edges)
    if n_holes:
        notes.append(f"{n_holes} holes (open boundary loops)")
    return LoadedMesh(mesh=mesh, source_vertex=merged_source.astype(np.int64), notes=tuple(notes),
                      vertex_map=vertex_map.astype(np.int64))


def _count_loops(edges: np.ndarray) -> int:
    """Number of connected chains of boundary edges."""
    if len(edges) == 0:
        return 0
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    verts, inv = np.unique(edges.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 2)
    g = coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])), shape=(len(verts), len(verts)))
    return int(connected_components(g, directed=False)[0])


def save_mesh(path, mesh: Mesh, vertices=None) -> None:
    """Write ``mesh`` (optionally with other vertex positions) as OBJ, PLY, STL or OFF.

    Vertices are written in the mesh's order, so a posed mesh written here
    lines up with the rig report's mesh vertex for vertex.  The file is
    written atomically (:mod:`.atomic`): a failed write leaves no file.
    """
    path = os.fspath(path)
    verts = mesh.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
    if verts.shape != mesh.vertices.shape:
        raise ValueError(f"vertices must have shape {mesh.vertices.shape}, got {verts.shape}")
    ext = os.path.splitext(path)[1].lower()
    if ext not in SAVE_EXTENSIONS:
        raise OutputError(f"{path}: a mesh is written as {', '.join(SAVE_EXTENSIONS)}; "
                          f"give the file one of those extensions")
    if ext == ".obj":
        # write by hand: trimesh's exporter may reorder or merge vertices
        with atomic_write(path, encoding="ascii") as fh:
            fh.write("# written by skeletor-rig\n")
            np.savetxt(fh, verts, fmt="v %.9g %.9g %.9g")
            np.savetxt(fh, mesh.faces + 1, fmt="f %d %d %d")
        return
    if ext == ".off":
        # by hand too: trimesh writes ten decimals, which rounds a model a micron across
        with atomic_write(path, encoding="ascii") as fh:
            fh.write(f"OFF\n{len(verts)} {len(mesh.faces)} 0\n")
            np.savetxt(fh, verts, fmt="%.9g %.9g %.9g")
            np.savetxt(fh, mesh.faces, fmt="3 %d %d %d")
        return
    import trimesh

    data = trimesh.Trimesh(vertices=verts, faces=mesh.faces, process=False).export(
        file_type=ext[1:])
    with atomic_write(path, "wb") as fh:
        fh.write(data.encode("ascii") if isinstance(data, str) else data)
