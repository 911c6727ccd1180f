"""glTF 2.0 containers, buffers, accessors and images, read to the spec with clear errors.

Our own reader of the binary side (rather than trimesh's): trimesh drops sparse accessors,
second UV sets and texture transforms, and turns a bad accessor into an empty AssertionError
or an IndexError. Here every accessor is checked before it is read — componentType and type
known, its bufferView and buffer present, ``byteOffset + stride × (count − 1) + element size``
inside the view and the view inside the buffer, sparse indices in range — and a failure is an
InputFileError naming the file and the accessor. The JSON is parsed with the standard library
(the format is JSON; the GLB container is a 12-byte header and two chunks).

Buffers and images named by URI must lie in the model's folder (lumifolia.plants.confine).
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.plants.confine import resolve_reference

COMPONENT = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: normalized integers → float (glTF 2.0 §3.11: c / max, signed clamped at −1)
NORM_DIV = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


@dataclass
class GltfFile:
    path: Path
    doc: dict
    buffers: list[bytes]
    allowed_roots: tuple = ()

    def fail(self, problem: str) -> InputFileError:
        return InputFileError(self.path, problem)

    def item(self, kind: str, index, what: str) -> dict:
        """``doc[kind][index]`` or an error naming who referred to it."""
        items = self.doc.get(kind) or []
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.fail(
                f"{what} refers to {kind[:-1]} {index!r}, but the file has {len(items)} {kind}"
            )
        obj = items[index]
        if not isinstance(obj, dict):
            raise self.fail(f"{kind}[{index}] is not an object")
        return obj


def read_container(path: Path, allowed_roots=()) -> GltfFile:
    """Parse a .gltf or .glb and load its buffers (confined, sizes checked)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(path, f"cannot read ({exc.strerror})") from None
    bin_chunk = None
    if data[:4] == b"glTF" or path.suffix.lower() == ".glb":
        if len(data) < 12 or data[:4] != b"glTF":
            raise InputFileError(path, "not a GLB file (no 'glTF' header)")
        version, length = struct.unpack("<II", data[4:12])
        if version != 2:
            raise InputFileError(path, f"GLB version {version}; only glTF 2.0 is read")
        if len(data) < length:
            raise InputFileError(
                path, f"truncated GLB: header says {length} bytes, file has {len(data)}"
            )
        chunks = []
        off = 12
        while off + 8 <= length:
            clen, ctype = struct.unpack("<II", data[off : off + 8])
            if off + 8 + clen > length:
                raise InputFileError(path, f"truncated GLB: chunk at byte {off} runs past the end")
            chunks.append((ctype, data[off + 8 : off + 8 + clen]))
            off += 8 + clen
        if not chunks or chunks[0][0] != 0x4E4F534A:  # "JSON"
            raise InputFileError(path, "GLB without a JSON chunk first")
        text = chunks[0][1]
        bin_chunk = next((c for t, c in chunks[1:] if t == 0x004E4942), None)  # "BIN\0"
    else:
        text = data
    try:
        doc = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(path, f"not valid glTF JSON ({exc}); truncated file?") from None
    if not isinstance(doc, dict):
        raise InputFileError(path, "not a glTF document (the JSON is not an object)")
    version = str((doc.get("asset") or {}).get("version", "2.0"))
    if not version.startswith("2"):
        raise InputFileError(path, f"glTF version {version}; only glTF 2.0 is read")
    g = GltfFile(path, doc, [], tuple(allowed_roots))
    for i, buf in enumerate(doc.get("buffers") or []):
        g.buffers.append(_buffer(g, i, buf, bin_chunk))
    return g


def _data_uri(g: GltfFile, uri: str, what: str) -> bytes:
    head, _, payload = uri.partition(",")
    try:
        if head.endswith(";base64"):
            return base64.b64decode(payload, validate=True)
        from urllib.parse import unquote_to_bytes

        return unquote_to_bytes(payload)
    except (binascii.Error, ValueError):
        raise g.fail(f"{what}: bad data: URI") from None


def _buffer(g: GltfFile, i: int, buf: dict, bin_chunk: bytes | None) -> bytes:
    what = f"buffer {i}"
    try:
        need = int(buf.get("byteLength", 0))
    except (TypeError, ValueError):
        raise g.fail(f"{what}: byteLength is not a number") from None
    uri = buf.get("uri")
    if uri is None:
        if bin_chunk is None:
            raise g.fail(f"{what} has no uri and the file has no binary chunk")
        data = bin_chunk
    elif uri.startswith("data:"):
        data = _data_uri(g, uri, what)
    else:
        bp = resolve_reference(g.path, uri, g.allowed_roots, what=f"{what} file", url_encoded=True)
        if not bp.is_file():
            raise g.fail(f"{what} file {uri} not found")
        size = bp.stat().st_size
        if size < need:
            raise InputFileError(bp, f"truncated buffer: glTF says {need} bytes, file has {size}")
        data = bp.read_bytes()
    if len(data) < need:
        raise g.fail(f"truncated {what}: glTF says {need} bytes, found {len(data)}")
    return data


def buffer_view(g: GltfFile, index, what: str) -> tuple[bytes, int, int, int | None]:
    """(buffer bytes, byteOffset, byteLength, byteStride) of a bufferView, bounds checked."""
    bv = g.item("bufferViews", index, what)
    buf_i = bv.get("buffer")
    if not isinstance(buf_i, int) or not 0 <= buf_i < len(g.buffers):
        raise g.fail(
            f"bufferView {index} refers to buffer {buf_i!r}, but the file has {len(g.buffers)}"
        )
    buf = g.buffers[buf_i]
    off, length = int(bv.get("byteOffset", 0)), int(bv.get("byteLength", -1))
    stride = bv.get("byteStride")
    if off < 0 or length < 0 or off + length > len(buf):
        raise g.fail(
            f"bufferView {index} (bytes {off}..{off + length}) lies outside buffer "
            f"{buf_i} ({len(buf)} bytes)"
        )
    return buf, off, length, (int(stride) if stride is not None else None)


def _strided(
    g: GltfFile, what: str, view_index, byte_offset: int, count: int, dtype, ncomp: int
) -> np.ndarray:
    buf, off, length, stride = buffer_view(g, view_index, what)
    item = np.dtype(dtype).itemsize * ncomp
    stride = stride or item
    if stride < item:
        raise g.fail(f"{what}: byteStride {stride} is less than its element size {item}")
    need = byte_offset + stride * (count - 1) + item if count else 0
    if byte_offset < 0 or need > length:
        raise g.fail(
            f"{what}: {count} elements × stride {stride} from byte {byte_offset} need "
            f"{need} bytes, but bufferView {view_index} has {length}"
        )
    if count == 0:
        return np.zeros((0, ncomp), dtype)
    raw = np.frombuffer(buf, np.uint8, count=need - byte_offset, offset=off + byte_offset)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder("<")).reshape(count, ncomp)


def read_accessor(g: GltfFile, index, what: str) -> np.ndarray:
    """An accessor as a (count, ncomp) array: float64 for floats and normalized integers,
    int64 for the other integers; sparse substitutions applied."""
    name = f"accessor {index} ({what})"
    acc = g.item("accessors", index, what)
    ct = acc.get("componentType")
    if ct not in COMPONENT:
        raise g.fail(f"{name}: unknown componentType {ct!r} (known: {sorted(COMPONENT)})")
    typ = acc.get("type")
    if typ not in NCOMP:
        raise g.fail(f"{name}: unknown type {typ!r}")
    count = acc.get("count")
    if not isinstance(count, int) or count < 0:
        raise g.fail(f"{name}: count must be a whole number ≥ 0, got {count!r}")
    n = NCOMP[typ]
    dtype = COMPONENT[ct]
    if acc.get("bufferView") is not None:
        out = _strided(g, name, acc["bufferView"], int(acc.get("byteOffset", 0)), count, dtype, n)
    else:  # no bufferView: zeros (then usually sparse)
        out = np.zeros((count, n), dtype)
    out = out.copy()
    sparse = acc.get("sparse")
    if sparse is not None:
        out = _apply_sparse(g, name, sparse, out, dtype, n)
    if acc.get("normalized"):
        if ct not in NORM_DIV:
            raise g.fail(f"{name}: normalized is only for byte and short components")
        return np.maximum(out.astype(np.float64) / NORM_DIV[ct], -1.0)
    if ct == 5126:
        return out.astype(np.float64)
    return out.astype(np.int64)


def _apply_sparse(g: GltfFile, name: str, sparse: dict, out: np.ndarray, dtype, n: int):
    k = sparse.get("count")
    if not isinstance(k, int) or k < 1:
        raise g.fail(f"{name}: sparse.count must be ≥ 1, got {k!r}")
    ind = sparse.get("indices") or {}
    ict = ind.get("componentType")
    if ict not in (5121, 5123, 5125):
        raise g.fail(f"{name}: sparse indices componentType {ict!r} (must be 5121/5123/5125)")
    idx = _strided(
        g,
        f"{name} sparse indices",
        ind.get("bufferView"),
        int(ind.get("byteOffset", 0)),
        k,
        COMPONENT[ict],
        1,
    )[:, 0].astype(np.int64)
    if idx.size and (idx.max() >= out.shape[0]):
        raise g.fail(f"{name}: sparse index {int(idx.max())} is past its count {out.shape[0]}")
    if np.any(np.diff(idx) <= 0):
        raise g.fail(f"{name}: sparse indices must strictly increase")
    val = sparse.get("values") or {}
    vals = _strided(
        g,
        f"{name} sparse values",
        val.get("bufferView"),
        int(val.get("byteOffset", 0)),
        k,
        dtype,
        n,
    )
    out[idx] = vals
    return out


def image_bytes(g: GltfFile, index: int, what: str) -> tuple[bytes | None, str]:
    """The encoded image of ``images[index]`` and a name for messages; None when an external
    file is missing (the caller warns and goes on)."""
    img = g.item("images", index, what)
    uri = img.get("uri")
    if uri:
        if uri.startswith("data:"):
            return _data_uri(g, uri, f"image {index}"), f"{g.path}#image{index}"
        p = resolve_reference(
            g.path, uri, g.allowed_roots, what=f"image {index} file", url_encoded=True
        )
        return (p.read_bytes() if p.is_file() else None), str(p)
    if img.get("bufferView") is not None:
        buf, off, length, _ = buffer_view(g, img["bufferView"], f"image {index}")
        return bytes(buf[off : off + length]), f"{g.path}#image{index}"
    raise g.fail(f"image {index} has neither uri nor bufferView")
