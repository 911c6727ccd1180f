"""Generate the bad-input corpus (issue 16): small hostile files and the CLI calls that use them.

    python scripts/make_bad_inputs.py FOLDER [--json]

writes, into FOLDER, a few valid small inputs (a sky, an OBJ + MTL plant, a glTF and a GLB
plant with a texture, a species file, a scene with a CSV table and a GeoTIFF terrain) and,
for every loader, broken variants of them: missing, empty, truncated, wrong type, NaN/Inf,
huge headers and counts, hostile paths (``../``, absolute, URL); plus bad values of the CLI's
numeric options. ``FOLDER/cases.json`` lists the cases: each has the CLI arguments, what the
CLI must do (``ok``, ``error``: exit 2 with one line on stderr, ``warn``: exit 0 with a
warning line) and the words that line must hold (the file or option it is about).

Nothing big is written (the whole corpus is well under 1 MB): "huge" cases are small files
whose headers or fields *claim* a huge size. tests/hardening/test_corpus.py runs it.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

SECRET = "LUMIFOLIA-SECRET-OUTSIDE-THE-MODEL-FOLDER"


@dataclass
class Case:
    name: str  # unique id: "<loader>/<case class>"
    argv: list[str]  # arguments of `lumifolia`
    expect: str  # "ok" | "error" | "warn"
    mention: list[str] = field(default_factory=list)  # the stderr line must hold each
    area: str = ""  # the area that owns the loader (for xfail reasons)
    env: dict[str, str] = field(default_factory=dict)  # extra environment of the call
    out: str = ""  # a file the call must not leave behind (or must write, for "ok")
    absent: str = ""  # bytes that must not appear in ``out`` (confinement)


# --- tiny valid inputs ------------------------------------------------------------------------


def _png(path: Path, rgba: np.ndarray, text: str = "") -> None:
    """A PNG written with zlib + struct (no imaging library needed for 8×8 pixels)."""
    h, w, _ = rgba.shape
    raw = b"".join(b"\0" + rgba[r].astype(np.uint8).tobytes() for r in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    body = chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
    if text:
        body += chunk(b"tEXt", b"Comment\0" + text.encode())
    body += chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)


def _leaf_png(path: Path, text: str = "") -> None:
    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[..., 1] = 140
    rgba[2:6, 2:6, 3] = 255  # an opaque square leaf in a transparent border
    _png(path, rgba, text)


def _tree_mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A small plant: a square trunk (bark) and four leaf quads. Positions, uvs, faces, part."""
    pos, uv, faces, part = [], [], [], []

    def quad(corners, kind):
        base = len(pos)
        pos.extend(corners)
        uv.extend([(0, 0), (1, 0), (1, 1), (0, 1)])
        faces.extend([(base, base + 1, base + 2), (base, base + 2, base + 3)])
        part.extend([kind, kind])

    r = 0.05
    for (x0, z0), (x1, z1) in [
        ((-r, -r), (r, -r)),
        ((r, -r), (r, r)),
        ((r, r), (-r, r)),
        ((-r, r), (-r, -r)),
    ]:
        quad([(x0, 0, z0), (x1, 0, z1), (x1, 1.5, z1), (x0, 1.5, z0)], 0)
    for k in range(4):
        a = k * np.pi / 2
        c, s = np.cos(a), np.sin(a)
        quad(
            [
                (0.0, 1.2, 0.0),
                (0.6 * c, 1.3, 0.6 * s),
                (0.6 * c - 0.3 * s, 1.6, 0.6 * s + 0.3 * c),
                (-0.3 * s, 1.5, 0.3 * c),
            ],
            1,
        )
    return (
        np.array(pos, np.float32),
        np.array(uv, np.float32),
        np.array(faces, np.uint32),
        np.array(part),
    )


def _write_obj(
    folder: Path, name: str = "tree", mtllib: str = "tree.mtl", texture: str = "leaf.png"
) -> Path:
    pos, uv, faces, part = _tree_mesh()
    lines = [f"mtllib {mtllib}", "o tree"]
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in pos]
    lines += [f"vt {u:.3f} {v:.3f}" for u, v in uv]
    for kind, mat in ((0, "Bark"), (1, "Leaves")):
        lines.append(f"usemtl {mat}")
        for f, k in zip(faces, part, strict=True):
            if k == kind:
                lines.append("f " + " ".join(f"{i + 1}/{i + 1}" for i in f))
    obj = folder / f"{name}.obj"
    obj.write_text("\n".join(lines) + "\n")
    return obj


def _write_mtl(folder: Path, name: str = "tree.mtl", texture: str = "leaf.png") -> Path:
    mtl = folder / name
    mtl.write_text(
        f"newmtl Bark\nKd 0.3 0.2 0.1\n\nnewmtl Leaves\nKd 0.1 0.5 0.1\nmap_Kd {texture}\n"
    )
    return mtl


def _gltf_parts(
    image_uri: str | None = "leaf.png",
    count_override: int | None = None,
    index_override: int | None = None,
    nan: bool = False,
) -> tuple[dict, bytes]:
    pos, uv, faces, _ = _tree_mesh()
    if nan:
        pos = pos.copy()
        pos[3] = np.nan
    idx = faces.astype(np.uint32).ravel().copy()
    if index_override is not None:
        idx[5] = index_override
    blobs = [pos.tobytes(), uv.tobytes(), idx.tobytes()]
    offsets = np.cumsum([0] + [len(b) for b in blobs[:-1]]).tolist()
    binary = b"".join(blobs)
    n_v = count_override if count_override is not None else len(pos)
    doc = {
        "asset": {"version": "2.0", "generator": "lumifolia make_bad_inputs"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [
            {
                "primitives": [
                    {"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}
                ]
            }
        ],
        "materials": [
            {
                "name": "Leaves",
                "alphaMode": "MASK",
                "alphaCutoff": 0.5,
                "doubleSided": True,
                "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0},
            }
        ],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": offsets[i], "byteLength": len(b)}
            for i, b in enumerate(blobs)
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": n_v,
                "type": "VEC3",
                "min": np.nan_to_num(pos).min(axis=0).tolist(),
                "max": np.nan_to_num(pos).max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": 5126, "count": len(uv), "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
        ],
    }
    if image_uri is not None:
        doc["images"] = [{"uri": image_uri}]
        doc["textures"] = [{"source": 0}]
        doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    return doc, binary


def _write_gltf(path: Path, bin_uri: str | None = None, **kw) -> Path:
    doc, binary = _gltf_parts(**kw)
    bin_name = bin_uri or (path.stem + ".bin")
    if bin_uri is None:
        (path.parent / bin_name).write_bytes(binary)
    doc["buffers"][0]["uri"] = bin_name
    path.write_text(json.dumps(doc, indent=1))
    return path


def _write_glb(path: Path, **kw) -> Path:
    doc, binary = _gltf_parts(**kw)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = (
        struct.pack("<I4s", len(js), b"JSON")
        + js
        + struct.pack("<I4s", len(binary), b"BIN\0")
        + binary
    )
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)
    return path


def _write_sky(path: Path, width: int = 64) -> Path:
    from lumifolia.sky import write_hdr

    h = width // 2
    v = (np.arange(h) + 0.5) / h
    img = np.empty((h, width, 3), np.float32)
    img[...] = (0.2 + 0.8 * np.cos(np.pi * v / 2))[:, None, None] * np.array([0.5, 0.7, 1.0])
    img[h // 4, width // 2] = [4e4, 4e4, 3.8e4]  # a one-pixel sun
    return write_hdr(path, img)


def _write_tif(path: Path, data: np.ndarray) -> Path:
    import rasterio
    from rasterio.transform import from_origin

    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=data.shape[0],
        width=data.shape[1],
        count=1,
        dtype="float32",
        crs="EPSG:32632",
        transform=from_origin(465000.0, 5482000.0, 5.0, 5.0),
    ) as ds:
        ds.write(data.astype(np.float32), 1)
    return path


def _truncate(src: Path, dst: Path, frac: float = 0.5) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: max(1, int(len(data) * frac))])
    return dst


SCENE = """\
[scene]
name = "corpus"

[sky]
uniform = [1.0, 1.0, 1.0]
sun = {{ direction = [0.3, 0.8, -0.5], irradiance = [3.0, 3.0, 3.0] }}

[terrain]
{terrain}

[species.grass]
procedural = "grass"
{species_extra}
[instances]
{instances}

[cameras.main]
eye = [0.0, 6.0]
eye_height = 1.7
target = [0.0, 0.5, 0.0]
"""
FLAT = "flat = { size = 20.0, spacing = 2.0, albedo = 0.2 }"
TABLE = 'table = "plants.csv"'
CSV = (
    "species,x,z,rotation,scale\n"
    "grass,0.0,0.0,0.0,1.0\ngrass,1.0,1.5,90.0,1.1\ngrass,-2.0,1.0,45.0,0.9\n"
)


def _scene(
    path: Path, terrain: str = FLAT, instances: str = TABLE, species_extra: str = ""
) -> Path:
    path.write_text(SCENE.format(terrain=terrain, instances=instances, species_extra=species_extra))
    return path


# --- the corpus -------------------------------------------------------------------------------


def make_corpus(root: str | Path) -> list[Case]:
    """Write the corpus into ``root`` (created) and return its cases (also in cases.json)."""
    root = Path(root).resolve()
    root.mkdir(parents=True, exist_ok=True)
    cases: list[Case] = []

    def add(name, argv, expect="error", mention=(), area="", **kw):
        cases.append(
            Case(name, [str(a) for a in argv], expect, [str(m) for m in mention], area, **kw)
        )

    # shared pieces
    (root / "outside").mkdir(exist_ok=True)
    secret = root / "outside" / "secret.png"
    _leaf_png(secret, text=SECRET)
    (root / "notes.txt").write_text("this is a text file, not an image or a model\n")
    (root / "empty.bin").write_bytes(b"")
    (root / "a_folder").mkdir(exist_ok=True)
    (root / "out").mkdir(exist_ok=True)
    (root / "blocker").write_text("a file where a folder is expected\n")
    url = "http://example.invalid/x"
    host = "example.invalid"  # what an error names (a Path prints "http:/", not "http://")

    # --- skies (sky info) ------------------------------------------------------------------
    sky = root / "sky"
    sky.mkdir(exist_ok=True)
    good = _write_sky(sky / "good.hdr")
    from lumifolia.sky import write_hdr

    exr = sky / "good.exr"
    write_hdr(exr, np.full((32, 64, 3), 0.5, np.float32))
    add("sky/valid hdr", ["sky", "info", good, "--json"], "ok", area="sky")
    add("sky/valid exr", ["sky", "info", exr, "--json"], "ok", area="sky")
    add(
        "sky/missing",
        ["sky", "info", sky / "nope.hdr", "--json"],
        mention=[sky / "nope.hdr", "not found"],
        area="sky",
    )
    (sky / "empty.hdr").write_bytes(b"")
    add(
        "sky/empty",
        ["sky", "info", sky / "empty.hdr"],
        mention=[sky / "empty.hdr", "empty"],
        area="sky",
    )
    add(
        "sky/folder",
        ["sky", "info", root / "a_folder"],
        mention=[root / "a_folder", "folder"],
        area="sky",
    )
    _truncate(good, sky / "cut.hdr", 0.6)
    add(
        "sky/truncated hdr", ["sky", "info", sky / "cut.hdr"], mention=[sky / "cut.hdr"], area="sky"
    )
    _truncate(exr, sky / "cut.exr", 0.5)
    add(
        "sky/truncated exr", ["sky", "info", sky / "cut.exr"], mention=[sky / "cut.exr"], area="sky"
    )
    _truncate(exr, sky / "head.exr", 0.05)
    add(
        "sky/exr header cut",
        ["sky", "info", sky / "head.exr"],
        mention=[sky / "head.exr"],
        area="sky",
    )
    (sky / "text.hdr").write_text("#?RADIANCE but not really\n")
    add("sky/wrong type", ["sky", "info", sky / "text.hdr"], mention=[sky / "text.hdr"], area="sky")
    _leaf_png(sky / "ldr.png")
    add("sky/png", ["sky", "info", sky / "ldr.png"], mention=[sky / "ldr.png", "PNG"], area="sky")
    (sky / "huge.hdr").write_bytes(
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 16000 +X 32000\n" + b"\x02\x02\x7d\x00" * 64
    )
    add(
        "sky/huge header",
        ["sky", "info", sky / "huge.hdr"],
        mention=[sky / "huge.hdr", "LUMIFOLIA_MAX_SKY_PIXELS"],
        area="sky",
    )
    (sky / "long.hdr").write_bytes(b"#?RADIANCE\n" + b"# comment line\n" * 6000)
    add(
        "sky/endless header",
        ["sky", "info", sky / "long.hdr"],
        mention=[sky / "long.hdr", "header"],
        area="sky",
    )
    (sky / "cv.hdr").write_bytes(good.read_bytes())
    add(
        "sky/over OpenCV's limit",
        ["sky", "info", sky / "cv.hdr"],
        mention=[sky / "cv.hdr", "OpenCV"],
        area="sky",
        env={"OPENCV_IO_MAX_IMAGE_PIXELS": "1000"},
    )
    write_hdr(sky / "square.exr", np.ones((32, 32, 3), np.float32))
    add(
        "sky/not 2:1",
        ["sky", "info", sky / "square.exr"],
        mention=[sky / "square.exr", "2:1"],
        area="sky",
    )
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": np.full((32, 64, 3), np.nan, np.float32)}) as f:
        f.write(str(sky / "nan.exr"))
    add(
        "sky/all NaN",
        ["sky", "info", sky / "nan.exr"],
        mention=[sky / "nan.exr", "NaN"],
        area="sky",
    )
    few = np.full((32, 64, 3), 0.5, np.float32)
    few[3, 4] = np.inf
    with OpenEXR.File(header, {"RGB": few}) as f:
        f.write(str(sky / "few_inf.exr"))
    add(
        "sky/one Inf pixel",
        ["sky", "info", sky / "few_inf.exr", "--json"],
        "warn",
        mention=[sky / "few_inf.exr", "repaired"],
        area="sky",
    )
    add("sky/url", ["sky", "info", url + ".hdr"], mention=[host], area="sky")
    add(
        "sky/make width huge",
        [
            "sky",
            "make",
            "--width",
            "100000",
            "--sun-elevation",
            "30",
            "--out",
            root / "out" / "s.exr",
        ],
        mention=["--width"],
        area="sky-model",
        out=str(root / "out" / "s.exr"),
    )
    for v in ("nan", "0", "-4"):
        add(
            f"sky/make width {v}",
            ["sky", "make", "--width", v, "--sun-elevation", "30", "--out", root / "out" / "s.exr"],
            mention=["--width"],
            area="sky-model",
            out=str(root / "out" / "s.exr"),
        )
    add(
        "sky/make elevation nan",
        ["sky", "make", "--sun-elevation", "nan", "--out", root / "out" / "s.exr"],
        mention=["--sun-elevation"],
        area="sky-model",
        out=str(root / "out" / "s.exr"),
    )
    add(
        "sky/make out is a folder",
        ["sky", "make", "--sun-elevation", "30", "--width", "64", "--out", root / "a_folder"],
        mention=[root / "a_folder"],
        area="sky-model",
    )
    add(
        "sky/make out under a file",
        [
            "sky",
            "make",
            "--sun-elevation",
            "30",
            "--width",
            "64",
            "--out",
            root / "blocker" / "s.exr",
        ],
        mention=[root / "blocker"],
        area="sky-model",
    )
    for v in ("nan", "0", "100"):
        add(
            f"sky/info order {v}",
            ["sky", "info", good, "--order", v],
            mention=["--order"],
            area="sky-model",
        )

    # --- OBJ / MTL (plant info) ---------------------------------------------------------------
    objd = root / "obj"
    objd.mkdir(exist_ok=True)
    _leaf_png(objd / "leaf.png")
    _write_mtl(objd)
    obj = _write_obj(objd)
    add("obj/valid", ["plant", "info", obj, "--json"], "ok", area="plants")
    add(
        "obj/missing",
        ["plant", "info", objd / "nope.obj"],
        mention=[objd / "nope.obj"],
        area="plants",
    )
    (objd / "empty.obj").write_bytes(b"")
    add(
        "obj/empty",
        ["plant", "info", objd / "empty.obj"],
        mention=[objd / "empty.obj"],
        area="plants",
    )
    text = obj.read_text()
    cut = text[: text.rindex("f ") + 6]  # the last face cut in the middle of its indices
    (objd / "cut.obj").write_text(cut)
    add(
        "obj/truncated mid-face",
        ["plant", "info", objd / "cut.obj", "--json"],
        "warn",
        mention=[objd / "cut.obj", "line"],
        area="plants",
    )
    (objd / "binary.obj").write_bytes(bytes(range(256)) * 8)
    add(
        "obj/wrong type",
        ["plant", "info", objd / "binary.obj"],
        mention=[objd / "binary.obj"],
        area="plants",
    )
    (objd / "nan.obj").write_text(text.replace("v 0.0500 0.0000", "v nan 0.0000", 1))
    add(
        "obj/NaN vertex",
        ["plant", "info", objd / "nan.obj"],
        mention=[objd / "nan.obj"],
        area="plants",
    )
    (objd / "inf.obj").write_text(text.replace("v 0.0500 0.0000", "v inf 0.0000", 1))
    add(
        "obj/Inf vertex",
        ["plant", "info", objd / "inf.obj"],
        mention=[objd / "inf.obj"],
        area="plants",
    )
    (objd / "index.obj").write_text(text + "f 1 2 99999999\n")
    add(
        "obj/index past the vertices",
        ["plant", "info", objd / "index.obj"],
        mention=[objd / "index.obj"],
        area="plants",
    )
    (objd / "degenerate.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    add(
        "obj/all faces degenerate",
        ["plant", "info", objd / "degenerate.obj"],
        mention=[objd / "degenerate.obj"],
        area="plants",
    )
    for label, ref in (
        ("../", "../outside/secret.mtl"),
        ("absolute", str(root / "outside" / "secret.mtl")),
        ("url", url + ".mtl"),
    ):
        (root / "outside" / "secret.mtl").write_text("newmtl Leaves\nKd 0 1 0\n")
        name = f"mtllib_{label.strip('./') or 'up'}"
        _write_obj(objd, name=name, mtllib=ref)
        add(
            f"obj/mtllib {label}",
            ["plant", "info", objd / f"{name}.obj"],
            mention=[objd / f"{name}.obj"],
            area="plants",
        )
    for label, ref in (
        ("../", "../outside/secret.png"),
        ("absolute", str(secret)),
        ("url", url + ".png"),
    ):
        sub = objd / f"map_{label.strip('./') or 'up'}"
        sub.mkdir(exist_ok=True)
        _write_mtl(sub, texture=ref)
        o = _write_obj(sub)
        add(
            f"obj/map_Kd {label}",
            ["plant", "export", o, "--out", root / "out" / "m.glb"],
            mention=[{"absolute": "secret.png", "url": host}.get(label, ref)],
            area="plants",
            out=str(root / "out" / "m.glb"),
            absent=SECRET,
        )

    # --- glTF / GLB -----------------------------------------------------------------------------
    gd = root / "gltf"
    gd.mkdir(exist_ok=True)
    _leaf_png(gd / "leaf.png")
    gltf = _write_gltf(gd / "plant.gltf")
    glb = _write_glb(gd / "plant.glb", image_uri=None)
    add("gltf/valid gltf", ["plant", "info", gltf, "--json"], "ok", area="plants")
    add("gltf/valid glb", ["plant", "info", glb, "--json"], "ok", area="plants")
    add(
        "gltf/missing", ["plant", "info", gd / "nope.glb"], mention=[gd / "nope.glb"], area="plants"
    )
    (gd / "empty.glb").write_bytes(b"")
    add(
        "gltf/empty", ["plant", "info", gd / "empty.glb"], mention=[gd / "empty.glb"], area="plants"
    )
    _truncate(glb, gd / "cut.glb", 0.5)
    add(
        "gltf/truncated glb",
        ["plant", "info", gd / "cut.glb"],
        mention=[gd / "cut.glb"],
        area="plants",
    )
    (gd / "cut.gltf").write_text(gltf.read_text()[:300])
    add(
        "gltf/truncated json",
        ["plant", "info", gd / "cut.gltf"],
        mention=[gd / "cut.gltf"],
        area="plants",
    )
    (gd / "notgltf.gltf").write_text('{"hello": "world"}')
    add(
        "gltf/wrong type",
        ["plant", "info", gd / "notgltf.gltf"],
        mention=[gd / "notgltf.gltf"],
        area="plants",
    )
    _write_glb(gd / "index.glb", image_uri=None, index_override=10_000)
    add(
        "gltf/index past the vertices",
        ["plant", "info", gd / "index.glb"],
        mention=[gd / "index.glb"],
        area="plants",
    )
    _write_glb(gd / "count.glb", image_uri=None, count_override=10**12)
    add(
        "gltf/huge accessor count",
        ["plant", "info", gd / "count.glb"],
        mention=[gd / "count.glb"],
        area="plants",
    )
    _write_glb(gd / "nan.glb", image_uri=None, nan=True)
    add(
        "gltf/NaN positions",
        ["plant", "info", gd / "nan.glb"],
        mention=[gd / "nan.glb"],
        area="plants",
    )
    for label, ref in (
        ("../", "../outside/secret.png"),
        ("absolute", str(secret)),
        ("url", url + ".png"),
    ):
        name = f"image_{label.strip('./') or 'up'}"
        p = _write_gltf(gd / f"{name}.gltf", image_uri=ref)
        add(
            f"gltf/image uri {label}",
            ["plant", "export", p, "--out", root / "out" / "g.glb"],
            mention=[p, ref],
            area="plants",
            out=str(root / "out" / "g.glb"),
            absent=SECRET,
        )
    doc, binary = _gltf_parts(image_uri=None)
    (root / "outside" / "stolen.bin").write_bytes(binary)
    for label, ref in (
        ("../", "../outside/stolen.bin"),
        ("absolute", str(root / "outside" / "stolen.bin")),
        ("url", url + ".bin"),
    ):
        name = f"buffer_{label.strip('./') or 'up'}"
        p = _write_gltf(gd / f"{name}.gltf", bin_uri=ref, image_uri=None)
        add(
            f"gltf/buffer uri {label}",
            ["plant", "info", p],
            mention=[p, ref if label != "url" else host],
            area="plants",
        )

    # --- species files ----------------------------------------------------------------------------
    sd = root / "species"
    sd.mkdir(exist_ok=True)
    _leaf_png(sd / "leaf.png")
    _write_mtl(sd)
    _write_obj(sd)
    sp = sd / "tree.toml"
    base_species = (
        'name = "corpus_tree"\nkind = "tree"\nmodel = "tree.obj"\nup_axis = "y"\nscale = 1.0\n\n'
        '[materials.Leaves]\nkind = "leaf"\ncolor_texture = "leaf.png"\nalpha_mode = "MASK"\n'
    )
    sp.write_text(base_species)
    add("species/valid", ["plant", "info", sp, "--json"], "ok", area="plants")
    add(
        "species/missing",
        ["plant", "info", sd / "nope.toml"],
        mention=[sd / "nope.toml"],
        area="plants",
    )
    (sd / "empty.toml").write_text("")
    add(
        "species/empty",
        ["plant", "info", sd / "empty.toml"],
        mention=[sd / "empty.toml"],
        area="plants",
    )
    (sd / "cut.toml").write_text(base_species[:40])
    add(
        "species/truncated",
        ["plant", "info", sd / "cut.toml"],
        mention=[sd / "cut.toml"],
        area="plants",
    )
    (sd / "binary.toml").write_bytes(b"\xff\xfe\x00\x01" * 50)
    add(
        "species/wrong type",
        ["plant", "info", sd / "binary.toml"],
        mention=[sd / "binary.toml"],
        area="plants",
    )
    (sd / "nan.toml").write_text(base_species.replace("scale = 1.0", "scale = nan"))
    add(
        "species/NaN scale",
        ["plant", "info", sd / "nan.toml"],
        mention=[sd / "nan.toml", "scale"],
        area="plants",
    )
    (sd / "inf.toml").write_text(base_species.replace("scale = 1.0", "scale = inf"))
    add(
        "species/Inf scale",
        ["plant", "info", sd / "inf.toml"],
        mention=[sd / "inf.toml", "scale"],
        area="plants",
    )
    (sd / "blades.toml").write_text(
        'name = "lawn"\nkind = "grass"\nspecies = "grass"\n\n[params]\nblades = 1e8\n'
    )
    add(
        "species/huge blade count",
        ["plant", "info", sd / "blades.toml"],
        mention=[sd / "blades.toml", "blades"],
        area="plants",
    )
    (sd / "model_missing.toml").write_text(base_species.replace('"tree.obj"', '"gone.obj"'))
    add(
        "species/model missing",
        ["plant", "info", sd / "model_missing.toml"],
        mention=["gone.obj"],
        area="plants",
    )
    (sd / "texture_missing.toml").write_text(base_species.replace('"leaf.png"', '"gone.png"'))
    add(
        "species/texture missing",
        ["plant", "info", sd / "texture_missing.toml"],
        mention=["gone.png"],
        area="plants",
    )
    (sd / "url.toml").write_text(base_species.replace('"tree.obj"', f'"{url}.obj"'))
    add("species/model url", ["plant", "info", sd / "url.toml"], mention=[host], area="plants")
    # species files may point anywhere on purpose (docs/limits.md): an absolute model path loads
    (sd / "absolute.toml").write_text(
        base_species.replace('"tree.obj"', json.dumps(str(sd / "tree.obj")))
    )
    add(
        "species/absolute model path",
        ["plant", "info", sd / "absolute.toml", "--json"],
        "ok",
        area="plants",
    )

    # --- scenes, tables, terrain (scene info) ---------------------------------------------------
    sc = root / "scene"
    sc.mkdir(exist_ok=True)
    (sc / "plants.csv").write_text(CSV)
    scene = _scene(sc / "scene.toml")
    add("scene/valid", ["scene", "info", scene, "--json"], "ok", area="scene")
    add(
        "scene/missing",
        ["scene", "info", sc / "nope.toml"],
        mention=[sc / "nope.toml"],
        area="scene",
    )
    (sc / "empty.toml").write_text("")
    add(
        "scene/empty",
        ["scene", "info", sc / "empty.toml"],
        mention=[sc / "empty.toml"],
        area="scene",
    )
    (sc / "cut.toml").write_text(scene.read_text()[:150])
    add(
        "scene/truncated",
        ["scene", "info", sc / "cut.toml"],
        mention=[sc / "cut.toml"],
        area="scene",
    )
    (sc / "binary.toml").write_bytes(bytes(range(256)))
    add(
        "scene/wrong type",
        ["scene", "info", sc / "binary.toml"],
        mention=[sc / "binary.toml"],
        area="scene",
    )
    _scene(sc / "nan.toml", terrain="flat = { size = nan, spacing = 2.0, albedo = 0.2 }")
    add(
        "scene/NaN size",
        ["scene", "info", sc / "nan.toml"],
        mention=[sc / "nan.toml", "size"],
        area="scene",
    )
    _scene(sc / "inf.toml", terrain="flat = { size = 20.0, spacing = inf, albedo = 0.2 }")
    add(
        "scene/Inf spacing",
        ["scene", "info", sc / "inf.toml"],
        mention=[sc / "inf.toml", "spacing"],
        area="scene",
    )
    _scene(sc / "fine.toml", terrain="flat = { size = 400.0, spacing = 0.05, albedo = 0.2 }")
    add(
        "scene/terrain too fine",
        ["scene", "info", sc / "fine.toml"],
        mention=[sc / "fine.toml", "terrain vertices"],
        area="scene",
    )
    _scene(
        sc / "count.toml",
        instances='[[instances.generate]]\nspecies = "grass"\ncount = 1e9\nspacing = 0.01\n',
    )
    add(
        "scene/count 1e9",
        ["scene", "info", sc / "count.toml"],
        mention=[sc / "count.toml", "count"],
        area="scene",
    )
    _scene(sc / "devzero.toml", instances='table = "/dev/zero"')
    add(
        "scene/table /dev/zero",
        ["scene", "info", sc / "devzero.toml"],
        mention=["/dev/zero"],
        area="scene",
    )
    _scene(sc / "table_missing.toml", instances='table = "gone.csv"')
    add(
        "scene/table missing",
        ["scene", "info", sc / "table_missing.toml"],
        mention=["gone.csv"],
        area="scene",
    )
    _scene(sc / "blades.toml", species_extra="params = { blades = 1e8 }\n")
    add(
        "scene/huge blade count",
        ["scene", "info", sc / "blades.toml"],
        mention=["blades"],
        area="scene",
    )
    _scene(sc / "url.toml", instances=f'table = "{url}.csv"')
    add("scene/table url", ["scene", "info", sc / "url.toml"], mention=[host], area="scene")
    # CSV tables
    for label, body in (
        ("extra field", CSV + "grass,1.0,2.0,0.0,1.0,surprise\n"),
        ("unknown column", CSV.replace("scale", "colour")),
        ("NaN x", CSV + "grass,nan,2.0,0.0,1.0\n"),
        ("Inf z", CSV + "grass,1.0,inf,0.0,1.0\n"),
        ("truncated row", CSV + "grass,1.0\n"),
        ("not a number", CSV + "grass,far,2.0,0.0,1.0\n"),
        ("unknown species", CSV + "oak,1.0,2.0,0.0,1.0\n"),
        ("binary", "species,x,z\n" + "\x00\x01\x02" * 40 + "\n"),
        ("empty", ""),
    ):
        key = label.replace(" ", "_")
        (sc / f"{key}.csv").write_text(body)
        p = _scene(sc / f"table_{key}.toml", instances=f'table = "{key}.csv"')
        add(f"csv/{label}", ["scene", "info", p], mention=[sc / f"{key}.csv"], area="scene")
    (sc / "many.csv").write_text("species,x,z\n" + "grass,0.0,0.0\n" * 50)
    p = _scene(sc / "table_many.toml", instances='table = "many.csv"')
    add(
        "csv/rows over the limit",
        ["scene", "info", p],
        mention=[sc / "many.csv", "LUMIFOLIA_MAX_TABLE_ROWS"],
        area="scene",
        env={"LUMIFOLIA_MAX_TABLE_ROWS": "10"},
    )
    # terrain
    dem = np.linspace(100.0, 120.0, 32 * 32, dtype=np.float32).reshape(32, 32)
    _write_tif(sc / "dem.tif", dem)
    p = _scene(sc / "terrain_ok.toml", terrain='file = "dem.tif"', instances="")
    add("terrain/valid", ["scene", "info", p, "--json"], "ok", area="scene")
    for label, make in (
        ("missing", None),
        ("empty", lambda q: q.write_bytes(b"")),
        ("truncated", lambda q: _truncate(sc / "dem.tif", q, 0.4)),
        ("wrong type", lambda q: q.write_text("not a tiff\n")),
        ("all NaN", lambda q: _write_tif(q, np.full((32, 32), np.nan))),
        ("Inf heights", lambda q: _write_tif(q, np.where(np.eye(32) > 0, np.inf, dem))),
    ):
        key = label.replace(" ", "_")
        q = sc / f"dem_{key}.tif"
        if make is not None:
            make(q)
        p = _scene(sc / f"terrain_{key}.toml", terrain=f'file = "dem_{key}.tif"', instances="")
        add(f"terrain/{label}", ["scene", "info", p], mention=[q], area="scene")
    p = _scene(sc / "terrain_big.toml", terrain='file = "dem.tif"', instances="")
    add(
        "terrain/vertices over the limit",
        ["scene", "info", p],
        mention=["LUMIFOLIA_MAX_TERRAIN_VERTICES"],
        area="scene",
        env={"LUMIFOLIA_MAX_TERRAIN_VERTICES": "100"},
    )
    p = _scene(sc / "terrain_url.toml", terrain=f'file = "{url}.tif"', instances="")
    add("terrain/url", ["scene", "info", p], mention=[host], area="scene")

    # --- numeric CLI options ---------------------------------------------------------------
    for opt, values, area in (
        ("--samples", ("nan", "inf", "-1", "0", "1e8"), "transfer"),
        ("--order", ("nan", "0", "-2", "50"), "transfer"),
        ("--bounces", ("nan", "-1", "1e6"), "transfer"),
        ("--seed", ("nan", "-1", "2.5"), "transfer"),
    ):
        for v in values:
            add(
                f"option/prt {opt} {v}",
                ["prt", "grass", opt, v, "--no-progress", "--json"],
                mention=[opt],
                area=area,
            )
    add(
        "option/prt cache folder is a file",
        [
            "prt",
            "grass",
            "--samples",
            "64",
            "--order",
            "3",
            "--cache-dir",
            root / "blocker",
            "--no-progress",
        ],
        mention=[root / "blocker"],
        area="transfer",
    )
    for opt, values in (
        ("--width", ("nan", "0", "-5", "100000", "2.5")),
        ("--height", ("nan", "0", "100000")),
        ("--ev", ("nan", "inf")),
        ("--msaa", ("nan", "0", "1000")),
    ):
        for v in values:
            argv = [
                "render",
                "--out",
                root / "out" / "r.png",
                "--width",
                "16",
                "--height",
                "12",
                opt,
                v,
            ]
            add(
                f"option/render {opt} {v}",
                argv,
                mention=[opt],
                area="render",
                out=str(root / "out" / "r.png"),
            )
    add(
        "option/render out is a folder",
        ["render", scene, "--out", root / "a_folder", "--width", "16", "--height", "12"],
        mention=[root / "a_folder"],
        area="render",
    )
    add(
        "option/render out under a file",
        ["render", scene, "--out", root / "blocker" / "r.png", "--width", "16", "--height", "12"],
        mention=[root / "blocker"],
        area="render",
    )
    for opt, values in (
        ("--directions", ("nan", "0", "-3", "1e8")),
        ("--order", ("nan", "0", "50")),
        ("--threshold", ("nan", "-1")),
    ):
        for v in values:
            add(
                f"option/scene stats {opt} {v}",
                ["scene", "stats", scene, opt, v, "--json"],
                mention=[opt],
                area="scene",
            )
    for opt, values in (("--lod", ("nan", "-1", "1000")), ("--scale", ("nan", "0", "-1", "inf"))):
        for v in values:
            add(
                f"option/plant info {opt} {v}",
                ["plant", "info", "grass", opt, v],
                mention=[opt],
                area="plants",
            )

    # bake / compare / lod: bad scenes, caches and numbers refused before long work
    add(
        "bake/scene missing",
        ["bake", sc / "nope.toml", "--json"],
        mention=[sc / "nope.toml"],
        area="bake",
    )
    add(
        "bake/scene NaN size",
        ["bake", sc / "nan.toml", "--json"],
        mention=[sc / "nan.toml"],
        area="bake",
    )
    add(
        "bake/cache folder is a file",
        ["bake", scene, "--quality", "draft", "--cache-dir", root / "blocker", "--json"],
        mention=[root / "blocker"],
        area="bake",
    )
    for opt, values in (
        ("--spp", ("nan", "0", "-1", "1e12")),
        ("--width", ("nan", "0", "100000")),
        ("--max-depth", ("nan", "-1")),
    ):
        for v in values:
            add(
                f"option/compare {opt} {v}",
                ["compare", scene, opt, v, "--out-dir", root / "out" / "cmp", "--json"],
                mention=[opt],
                area="reference",
            )
    add(
        "option/compare out-dir under a file",
        [
            "compare",
            scene,
            "--width",
            "16",
            "--height",
            "12",
            "--spp",
            "4",
            "--out-dir",
            root / "blocker" / "cmp",
            "--json",
        ],
        mention=[root / "blocker"],
        area="reference",
    )
    for v in ("nan", "0", "-8", "100000"):
        add(
            f"option/lod check --size {v}",
            ["lod", "check", "grass", "--size", v, "--json"],
            mention=["--size"],
            area="lod",
        )

    manifest = root / "cases.json"
    manifest.write_text(json.dumps([asdict(c) for c in cases], indent=1))
    names = [c.name for c in cases]
    assert len(names) == len(set(names)), "case names must be unique"
    return cases


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="where to write the corpus (created)")
    parser.add_argument("--json", action="store_true", help="print the cases as one JSON object")
    args = parser.parse_args(argv)
    cases = make_corpus(args.folder)
    if args.json:
        print(json.dumps({"folder": str(Path(args.folder).resolve()), "cases": len(cases)}))
    else:
        size = sum(p.stat().st_size for p in Path(args.folder).rglob("*") if p.is_file())
        print(f"{len(cases)} cases, {size / 1024:.0f} KiB in {args.folder}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
