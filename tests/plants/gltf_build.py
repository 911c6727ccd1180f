"""Build small glTF 2.0 files in tests, as raw JSON + binary buffers (the spec's own layout)."""

from __future__ import annotations

import base64
import io
import json
import struct
from pathlib import Path

import numpy as np
from PIL import Image

FLOAT, UBYTE, USHORT, UINT, BYTE, SHORT = 5126, 5121, 5123, 5125, 5120, 5122
TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


class GltfBuilder:
    def __init__(self):
        self.doc: dict = {
            "asset": {"version": "2.0"},
            "buffers": [],
            "bufferViews": [],
            "accessors": [],
            "meshes": [],
            "nodes": [],
            "scenes": [{"nodes": []}],
            "scene": 0,
            "materials": [],
            "textures": [],
            "images": [],
        }
        self.blob = bytearray()

    def view(self, data: bytes, stride: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        bv = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            bv["byteStride"] = stride
        self.blob += data
        self.doc["bufferViews"].append(bv)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, a: np.ndarray, ctype: int = FLOAT, normalized: bool = False, **extra) -> int:
        a = np.asarray(a)
        a2 = a.reshape(a.shape[0], -1)
        dt = {FLOAT: "<f4", UBYTE: "u1", USHORT: "<u2", UINT: "<u4", BYTE: "i1", SHORT: "<i2"}
        acc = {
            "bufferView": self.view(a2.astype(dt[ctype]).tobytes()),
            "componentType": ctype,
            "count": int(a2.shape[0]),
            "type": TYPES[a2.shape[1]],
        }
        if normalized:
            acc["normalized"] = True
        if ctype == FLOAT and a2.shape[1] == 3:
            acc["min"] = a2.min(axis=0).tolist()
            acc["max"] = a2.max(axis=0).tolist()
        acc.update(extra)
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def image(
        self,
        rgba: np.ndarray,
        *,
        embed: str = "bufferView",
        uri: str | None = None,
        folder: Path | None = None,
    ) -> int:
        buf = io.BytesIO()
        Image.fromarray(rgba).save(buf, format="PNG")
        png = buf.getvalue()
        if embed == "bufferView":
            img = {"bufferView": self.view(png), "mimeType": "image/png"}
        elif embed == "data":
            img = {"uri": "data:image/png;base64," + base64.b64encode(png).decode()}
        else:  # external file
            (folder / uri).parent.mkdir(parents=True, exist_ok=True)
            (folder / uri).write_bytes(png)
            img = {"uri": uri}
        self.doc["images"].append(img)
        self.doc["textures"].append({"source": len(self.doc["images"]) - 1})
        return len(self.doc["textures"]) - 1

    def material(self, **m) -> int:
        self.doc["materials"].append(m)
        return len(self.doc["materials"]) - 1

    def mesh(
        self,
        positions,
        indices=None,
        *,
        uv0=None,
        uv1=None,
        normals=None,
        material=None,
        mode=None,
        index_type=USHORT,
        matrix=None,
        **node,
    ) -> int:
        attrs = {"POSITION": self.accessor(np.asarray(positions, np.float32))}
        if normals is not None:
            attrs["NORMAL"] = self.accessor(np.asarray(normals, np.float32))
        if uv0 is not None:
            attrs["TEXCOORD_0"] = self.accessor(np.asarray(uv0, np.float32))
        if uv1 is not None:
            attrs["TEXCOORD_1"] = self.accessor(np.asarray(uv1, np.float32))
        prim = {"attributes": attrs}
        if indices is not None:
            prim["indices"] = self.accessor(np.asarray(indices).reshape(-1, 1), index_type)
        if material is not None:
            prim["material"] = material
        if mode is not None:
            prim["mode"] = mode
        self.doc["meshes"].append({"primitives": [prim]})
        n = {"mesh": len(self.doc["meshes"]) - 1, **node}
        if matrix is not None:
            n["matrix"] = list(np.asarray(matrix, float).T.reshape(-1))
        self.doc["nodes"].append(n)
        self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)
        return len(self.doc["meshes"]) - 1

    def write_glb(self, path: Path) -> Path:
        doc = self._finish(uri=None)
        js = json.dumps(doc).encode()
        js += b" " * (-len(js) % 4)
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        total = 12 + 8 + len(js) + 8 + len(blob)
        out = struct.pack("<III", 0x46546C67, 2, total)
        out += struct.pack("<II", len(js), 0x4E4F534A) + js
        out += struct.pack("<II", len(blob), 0x004E4942) + blob
        path.write_bytes(out)
        return path

    def write_gltf(self, path: Path, bin_name: str = "buf.bin", data_uri: bool = False) -> Path:
        if data_uri:
            doc = self._finish(
                uri="data:application/octet-stream;base64,"
                + base64.b64encode(bytes(self.blob)).decode()
            )
        else:
            (path.parent / bin_name).write_bytes(bytes(self.blob))
            doc = self._finish(uri=bin_name)
        path.write_text(json.dumps(doc))
        return path

    def _finish(self, uri):
        doc = json.loads(json.dumps(self.doc))
        buf = {"byteLength": len(self.blob)}
        if uri is not None:
            buf["uri"] = uri
        doc["buffers"] = [buf]
        for k in ("materials", "textures", "images"):
            if not doc[k]:
                del doc[k]
        return doc


QUAD_POS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
QUAD_UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v down the image
QUAD_IDX = np.array([0, 1, 2, 0, 2, 3])


def half_alpha_rgba(n: int = 16) -> np.ndarray:
    """n×n RGBA: green, opaque on the left half (u < 0.5), transparent on the right."""
    a = np.zeros((n, n, 4), np.uint8)
    a[..., 1] = 200
    a[:, : n // 2, 3] = 255
    return a
