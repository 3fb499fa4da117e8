"""glTF 2.0 containers: read a ``.glb`` / ``.gltf`` into its JSON and bytes, write them back.

The rest of :mod:`skeletor_core.io` works on the plain JSON document (a
``dict`` following the glTF 2.0 schema) so that materials, samplers and
extensions of a source file can be carried over as they are.  This module
only knows the container: the GLB chunks, buffers given as data URIs or
files, and typed accessor arrays.  Every size a file claims is checked
against the bytes it really has before anything is allocated.
"""

from __future__ import annotations

import base64
import json
import os
import struct
import urllib.parse

import numpy as np

from ..errors import GltfError
from .files import is_index, is_regular_file, short_repr

__all__ = ["GltfDocument", "read_gltf", "write_gltf", "BufferBuilder", "COMPONENT_DTYPE",
           "TYPE_SIZE"]

_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
#: glTF component types and the numpy types they are read as.
COMPONENT_DTYPE = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                   5125: np.uint32, 5126: np.float32}
_COMPONENT_OF = {np.dtype(v): k for k, v in COMPONENT_DTYPE.items()}
#: Number of components of each accessor type.
TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class GltfDocument:
    """The JSON of a glTF file and its buffers, with typed reads.

    Parameters
    ----------
    json : dict
        The glTF JSON document.
    buffers : list of bytes
        The data of each entry of ``json["buffers"]``, in order.
    name : str
        The file's name, for messages.
    base : str
        The folder relative URIs are resolved against.
    """

    def __init__(self, doc: dict, buffers: list, name: str, base: str):
        self.json = doc
        self.buffers = buffers
        self.name = name
        self.base = base

    def list(self, key: str) -> list:
        """A top-level array of the document (empty when absent)."""
        value = self.json.get(key, [])
        if not isinstance(value, list):
            raise GltfError(f"{self.name}: '{key}' must be a list")
        return value

    def item(self, key: str, index, what: str | None = None) -> dict:
        """``json[key][index]``, checked."""
        items = self.list(key)
        if not is_index(index, len(items)) \
                or not isinstance(items[index], dict):
            raise GltfError(f"{self.name}: {what or key} {index!r} does not exist")
        return items[index]

    def view_bytes(self, index) -> bytes:
        """The bytes of a buffer view."""
        view = self.item("bufferViews", index, "buffer view")
        buf = view.get("buffer")
        if not is_index(buf, len(self.buffers)):
            raise GltfError(f"{self.name}: buffer view {index} refers to missing buffer {buf!r}")
        data = self.buffers[buf]
        start, length = _int(view.get("byteOffset", 0)), _int(view.get("byteLength"))
        if start is None or length is None or start < 0 or length < 0 \
                or start + length > len(data):
            raise GltfError(f"{self.name}: buffer view {index} lies outside its buffer")
        return data[start:start + length]

    def accessor(self, index) -> np.ndarray:
        """An accessor as an ``(count, components)`` array.

        Floats come as float64, integers as int64; normalised integers are
        scaled to 0..1 (or -1..1), as glTF defines them.
        """
        acc = self.item("accessors", index, "accessor")
        component, kind = acc.get("componentType"), acc.get("type")
        dtype = COMPONENT_DTYPE.get(component) if _int(component) is not None else None
        width = TYPE_SIZE.get(kind) if isinstance(kind, str) else None
        count = _int(acc.get("count"))
        if dtype is None or width is None or count is None or count < 0:
            raise GltfError(f"{self.name}: accessor {index} has an unknown type or count")
        dtype = np.dtype(dtype).newbyteorder("<")
        if acc.get("sparse") is not None:
            raise GltfError(f"{self.name}: accessor {index} is sparse, which is not supported")
        if acc.get("bufferView") is None:
            # all zeros (glTF: the sparse substitutes' base): the count is only a claim, so it
            # is held to the data the file has, whose elements take at least a byte each
            held = sum(len(b) for b in self.buffers)
            if count > held:
                raise GltfError(f"{self.name}: accessor {index} has no buffer view but claims "
                                f"{count} elements, more than the file's {held} bytes of "
                                "data hold")
            arr = np.zeros((count, width), dtype=dtype)
        else:
            view = self.item("bufferViews", acc["bufferView"], "buffer view")
            data = self.view_bytes(acc["bufferView"])
            offset = _int(acc.get("byteOffset", 0))
            element = dtype.itemsize * width
            if acc["type"].startswith("MAT") and dtype.itemsize < 4:
                raise GltfError(f"{self.name}: accessor {index}: padded matrix columns are "
                                "not supported")
            stride = _int(view.get("byteStride")) or element
            if offset is None or offset < 0 or stride < element:
                raise GltfError(f"{self.name}: accessor {index} has a bad offset or stride")
            end = offset + stride * (count - 1) + element if count else offset
            if end > len(data):
                raise GltfError(f"{self.name}: accessor {index} reads past the end of its "
                                "buffer view")
            if count == 0:
                arr = np.zeros((0, width), dtype=dtype)
            else:
                raw = np.lib.stride_tricks.as_strided(
                    np.frombuffer(data, dtype=np.uint8, count=end - offset, offset=offset),
                    shape=(count, element), strides=(stride, 1))
                arr = np.ascontiguousarray(raw).view(dtype).reshape(count, width)
        if acc.get("normalized") and dtype.kind in "ui":
            return np.maximum(arr.astype(np.float64) / np.iinfo(dtype).max, -1.0)
        return arr.astype(np.float64) if dtype.kind == "f" else arr.astype(np.int64)

    def image_bytes(self, index) -> tuple[bytes, str]:
        """The encoded bytes of an image and its MIME type, exactly as the file holds them."""
        image = self.item("images", index, "image")
        mime = image.get("mimeType") if isinstance(image.get("mimeType"), str) else None
        if image.get("bufferView") is not None:
            data = self.view_bytes(image["bufferView"])
        elif isinstance(image.get("uri"), str):
            data, uri_mime = _read_uri(image["uri"], self.base, self.name, f"image {index}")
            mime = mime or uri_mime
        else:
            raise GltfError(f"{self.name}: image {index} has neither a buffer view nor a URI")
        return data, mime or _sniff_mime(data)


def _int(value):
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _sniff_mime(data: bytes) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return "application/octet-stream"


def _read_uri(uri: str, base: str, name: str, what: str) -> tuple[bytes, str | None]:
    """The bytes a URI names: a base64 data URI or a file relative to ``base``."""
    if uri.startswith("data:"):
        head, sep, payload = uri.partition(",")
        if not sep or ";base64" not in head:
            raise GltfError(f"{name}: {what} has a data URI that is not base64")
        try:
            return base64.b64decode(payload, validate=False), head[5:].split(";")[0] or None
        except ValueError as exc:
            raise GltfError(f"{name}: {what} has a bad data URI ({exc})") from None
    shown = short_repr(uri)
    if "://" in uri:
        raise GltfError(f"{name}: {what} refers to {shown}, which is not a local file")
    path = os.path.join(base, urllib.parse.unquote(uri))
    if os.path.exists(path) and not is_regular_file(path):
        raise GltfError(f"{name}: {what} refers to {shown}, which is not a regular file (a "
                        "folder, a pipe or a device)")
    try:
        with open(path, "rb") as fh:
            return fh.read(), None
    except OSError as exc:
        raise GltfError(f"{name}: cannot read {what} from {shown} ({exc.strerror or exc})") \
            from None
    except ValueError:  # a NUL in the name: no file has it
        raise GltfError(f"{name}: {what} refers to {shown}, which is no file name (it holds "
                        "a NUL character)") from None


def read_gltf(path) -> GltfDocument:
    """Read a ``.glb`` or ``.gltf`` file and every buffer it uses.

    Raises
    ------
    GltfError
        The file is missing or is not glTF 2.0, or a buffer is missing or
        shorter than the file says.  The message names the file.
    """
    path = os.fspath(path)
    name = os.path.basename(path) or path
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise GltfError(f"{name}: cannot read the file ({exc.strerror or exc})") from None
    blob = None
    if raw[:4] == struct.pack("<I", _GLB_MAGIC):
        doc, blob = _split_glb(raw, name)
    else:
        try:
            doc = _strict_json(raw.decode("utf-8-sig"), name)
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise GltfError(f"{name}: not a glTF file (neither GLB nor JSON: "
                            f"{type(exc).__name__})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict) or \
            not str(doc["asset"].get("version", "")).startswith("2"):
        raise GltfError(f"{name}: not a glTF 2.0 file (asset.version is not 2.x)")
    base = os.path.dirname(os.path.abspath(path))
    buffers = []
    specs = doc.get("buffers", [])
    if not isinstance(specs, list):
        raise GltfError(f"{name}: 'buffers' must be a list")
    for i, spec in enumerate(specs):
        if not isinstance(spec, dict):
            raise GltfError(f"{name}: buffer {i} is not an object")
        length = _int(spec.get("byteLength"))
        if spec.get("uri") is None:
            if i != 0 or blob is None:
                raise GltfError(f"{name}: buffer {i} has no data")
            data = blob
        elif isinstance(spec["uri"], str):
            data, _ = _read_uri(spec["uri"], base, name, f"buffer {i}")
        else:
            raise GltfError(f"{name}: buffer {i} has a bad URI")
        if length is None or length < 0 or len(data) < length:
            raise GltfError(f"{name}: buffer {i} holds {len(data)} bytes but the file says "
                            f"{spec.get('byteLength')!r}")
        buffers.append(data[:length])
    return GltfDocument(doc, buffers, name, base)


def _strict_json(text: str, name: str):
    """JSON as glTF has it: ``NaN`` and ``Infinity``, which Python's parser takes, are no
    JSON, and a value of them carried into the export would make it unwritable."""
    def refuse(token):
        raise GltfError(f"{name}: the JSON holds {token}, which is not a JSON number")

    return json.loads(text, parse_constant=refuse)


def _split_glb(raw: bytes, name: str):
    if len(raw) < 20:
        raise GltfError(f"{name}: the GLB file is truncated")
    _, version, length = struct.unpack_from("<III", raw, 0)
    if version != 2:
        raise GltfError(f"{name}: GLB version {version}, not 2")
    if length > len(raw):
        raise GltfError(f"{name}: the GLB file is truncated ({len(raw)} of {length} bytes)")
    pos, doc, blob = 12, None, None
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", raw, pos)
        chunk = raw[pos + 8:pos + 8 + size]
        if len(chunk) < size:
            raise GltfError(f"{name}: a GLB chunk runs past the end of the file")
        if kind == _JSON_CHUNK and doc is None:
            try:
                doc = _strict_json(chunk.decode("utf-8"), name)
            except (UnicodeDecodeError, ValueError, RecursionError) as exc:
                raise GltfError(f"{name}: the GLB's JSON chunk is not JSON "
                                f"({type(exc).__name__})") from None
        elif kind == _BIN_CHUNK and blob is None:
            blob = bytes(chunk)
        pos += 8 + size + (-size % 4)
    if doc is None:
        raise GltfError(f"{name}: the GLB file has no JSON chunk")
    return doc, blob


class BufferBuilder:
    """One binary buffer assembled from typed arrays, for :func:`write_gltf`.

    Each :meth:`accessor` call appends a 4-byte aligned buffer view to
    ``doc["bufferViews"]`` and an accessor to ``doc["accessors"]``.
    """

    def __init__(self, doc: dict):
        self.doc = doc
        self.data = bytearray()
        doc.setdefault("bufferViews", [])
        doc.setdefault("accessors", [])

    def view(self, raw: bytes, target: int | None = None) -> int:
        offset = len(self.data)
        self.data += raw
        self.data += b"\x00" * (-len(self.data) % 4)
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None,
                 bounds: bool = False, normalized: bool = False) -> int:
        array = np.ascontiguousarray(array)
        component = _COMPONENT_OF[array.dtype]
        acc = {"bufferView": self.view(array.tobytes(), target), "componentType": component,
               "count": int(len(array)), "type": kind}
        if normalized:
            acc["normalized"] = True
        if bounds and len(array):
            flat = array.reshape(len(array), -1)
            cast = float if array.dtype.kind == "f" else int
            acc["min"] = [cast(x) for x in flat.min(axis=0)]
            acc["max"] = [cast(x) for x in flat.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1


def write_gltf(path, doc: dict, data: bytes) -> list[str]:
    """Write ``doc`` with its one buffer ``data`` as ``.glb`` or as ``.gltf`` + ``.bin``.

    The kind follows the extension of ``path``.  Each file is written to a
    temporary name in the same folder and renamed, so a failed write leaves
    nothing behind.  Returns the paths written.
    """
    from .atomic import atomic_write, staged

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    doc = dict(doc)
    if ext == ".glb":
        doc["buffers"] = [{"byteLength": len(data)}] if data else []
        text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
        text += b" " * (-len(text) % 4)
        body = bytes(data) + b"\x00" * (-len(data) % 4)
        chunks = struct.pack("<II", len(text), _JSON_CHUNK) + text
        if data:
            chunks += struct.pack("<II", len(body), _BIN_CHUNK) + body
        blob = struct.pack("<III", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks
        with atomic_write(path, "wb") as fh:
            fh.write(blob)
        return [path]
    if ext != ".gltf":
        raise ValueError(f"{os.path.basename(path)}: the glTF writer writes .glb or .gltf, "
                         f"not {ext or '(no extension)'}")
    bin_path = os.path.splitext(path)[0] + ".bin"
    doc["buffers"] = [{"byteLength": len(data),
                       "uri": urllib.parse.quote(os.path.basename(bin_path))}] if data else []
    text = json.dumps(doc, indent=1, allow_nan=False)
    with staged():  # both files or neither
        if data:
            with atomic_write(bin_path, "wb") as fh:
                fh.write(bytes(data))
        with atomic_write(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    return [bin_path, path] if data else [path]
