"""Wavefront OBJ + MTL import.

Our own reader rather than trimesh's: trimesh 5.2 drops the leaf UVs of the
Quaternius trees with ``maintain_order=True`` and merges vertices without it,
and we want per-line error messages for truncated files. Polygons are fanned
into triangles (the Quaternius trees' quads and 10-gons give exactly 2314 /
2088 / 664 triangles). Every distinct (v, vt, vn) corner of a material becomes
one vertex. OBJ's v runs up the image; ours runs down (glTF), so v → 1 - v.

MTL: ``Kd`` is the base colour only when there is no ``map_Kd`` (a texture is
the albedo; Blender writes Kd = 0.64 for textured materials). ``map_Kd``,
``map_d`` (alpha), ``map_Bump``/``bump``/``norm`` (tangent-space normal map) are read.
``Ns``/``Ks`` are exporter defaults in practice (Blender writes Ns 96.08,
Ks 0.5 everywhere) and are ignored: the Schlick parameters are guessed per kind.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.materials import Material
from lumifolia.plants.materials_io import bind_color_texture
from lumifolia.plants.mesh import make_part, warn
from lumifolia.plants.model import PlantModel


def _floats(parts: list[str], n: int, path: Path, lineno: int, what: str) -> list[float]:
    if len(parts) < n:
        raise InputFileError(path, f"line {lineno}: {what} needs {n} numbers, got {len(parts)} "
                                   "(truncated file?)")
    try:
        return [float(x) for x in parts[:n]]
    except ValueError:
        raise InputFileError(path, f"line {lineno}: bad number in {what}: {' '.join(parts)!r}") \
            from None


def parse_mtl(path: Path, *, max_texture_size: int) -> dict[str, Material]:
    mats: dict[str, Material] = {}
    cur: Material | None = None
    base = path.parent
    text = path.read_text(encoding="utf-8", errors="replace")
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        args = rest.split()
        k = key.lower()
        if k == "newmtl":
            cur = Material(name=rest.strip() or f"material_{len(mats)}")
            cur.provenance["source"] = "mtl"
            mats[cur.name] = cur
        elif cur is None:
            continue
        elif k == "kd":
            cur.base_color = np.array(_floats(args, 3, path, lineno, "Kd"), np.float32)
            cur.provenance["base_color"] = "file"
        elif k in ("d", "tr"):
            v = _floats(args, 1, path, lineno, key)[0]
            cur.provenance["mtl_opacity"] = v if k == "d" else 1.0 - v
        elif k in ("ns", "ks", "ni"):
            cur.provenance[f"mtl_{key}"] = rest.strip()
        elif k == "map_kd":
            bind_color_texture(cur, base / _map_file(args), max_size=max_texture_size,
                               required=False, where=path)
            cur.provenance["color_file"] = str(base / _map_file(args))
        elif k == "map_d":
            cur.provenance["alpha_file"] = str(base / _map_file(args))
        elif k in ("map_bump", "bump", "norm"):
            cur.provenance["normal_file"] = str(base / _map_file(args))
    for m in mats.values():
        _finish_maps(m, path, max_texture_size)
    return mats


def _map_file(args: list[str]) -> str:
    """The file name of a map statement (after options like ``-bm 1.0``)."""
    out: list[str] = []
    i = 0
    while i < len(args):
        if args[i].startswith("-") and not out:
            i += 2 if args[i] not in ("-o", "-s", "-t") else 4
            continue
        out.append(args[i])
        i += 1
    return " ".join(out)


def _finish_maps(m: Material, where: Path, max_size: int) -> None:
    from lumifolia.plants.normalmap import decode_normal_map
    from lumifolia.plants.textures import load_texture

    af = m.provenance.get("alpha_file")
    if af:
        if Path(af).is_file():
            a = load_texture(af, srgb=False, max_size=max_size)
            if m.color_texture is not None and a.shape[:2] == m.color_texture.shape[:2]:
                rgb = m.color_texture[..., :3]
                m.color_texture = np.concatenate([rgb, a[..., :1]], axis=2)
                m.alpha_mode = "MASK"
        else:
            warn(f"{where}: alpha map {af} of material {m.name!r} is missing; ignored")
    nf = m.provenance.get("normal_file")
    if nf:
        if Path(nf).is_file():
            m.normal_texture = decode_normal_map(load_texture(nf, srgb=False, max_size=max_size))
            # OBJ/OpenGL normal maps: green = +v up the image; ours: +v down → flip y
            m.normal_texture[..., 1] *= -1.0
            m.texture_files.append(nf)
        else:
            warn(f"{where}: normal map {nf} of material {m.name!r} is missing; ignored")
    if m.color_texture is not None:
        m.base_color = np.ones(3, np.float32)
        if m.color_texture.shape[-1] == 4 and float(m.color_texture[..., 3].min()) < 0.5:
            m.alpha_mode = "MASK"


def load_obj(path: str | Path, *, max_texture_size: int = 1024) -> PlantModel:
    """Read an OBJ (+ MTL) into a PlantModel with raw materials (kinds decided later)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputFileError(path, f"cannot read ({exc.strerror})") from None
    v: list[list[float]] = []
    vt: list[list[float]] = []
    vn: list[list[float]] = []
    groups: dict[str, list[tuple[int, int, int]]] = {}
    order: list[str] = []
    mtllibs: list[str] = []
    current = "default"
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line[0] == "#":
            continue
        key, _, rest = line.partition(" ")
        if key == "v":
            v.append(_floats(rest.split(), 3, path, lineno, "vertex"))
        elif key == "vt":
            parts = rest.split()
            vt.append(_floats(parts + ["0"] if len(parts) == 1 else parts, 2, path, lineno, "vt"))
        elif key == "vn":
            vn.append(_floats(rest.split(), 3, path, lineno, "normal"))
        elif key == "f":
            corners = rest.split()
            if len(corners) < 3:
                raise InputFileError(path, f"line {lineno}: face with {len(corners)} corners "
                                           "(truncated file?)")
            idx = [_corner(c, len(v), len(vt), len(vn), path, lineno) for c in corners]
            if current not in groups:
                groups[current] = []
                order.append(current)
            g = groups[current]
            for i in range(1, len(idx) - 1):  # fan
                g.extend((idx[0], idx[i], idx[i + 1]))
        elif key == "usemtl":
            current = rest.strip() or "default"
        elif key == "mtllib":
            mtllibs.append(rest.strip())
    if not groups:
        raise InputFileError(path, "no faces (empty or truncated OBJ)")
    materials: dict[str, Material] = {}
    for lib in mtllibs:
        mp = path.parent / lib
        if mp.is_file():
            materials.update(parse_mtl(mp, max_texture_size=max_texture_size))
        else:
            warn(f"{path}: material library {lib} not found; using default materials")
    V = np.asarray(v, np.float64).reshape(-1, 3)
    VT = np.asarray(vt, np.float64).reshape(-1, 2)
    VN = np.asarray(vn, np.float64).reshape(-1, 3)
    parts = []
    for name in order:
        corners = np.asarray(groups[name], np.int64)  # (3F, 3) of (v, vt, vn), -1 = absent
        uniq, inverse = np.unique(corners, axis=0, return_inverse=True)
        faces = inverse.reshape(-1, 3)
        pos = V[uniq[:, 0]]
        has_uv = uniq[:, 1] >= 0
        if has_uv.all():
            uv = VT[uniq[:, 1]].copy()
            uv[:, 1] = 1.0 - uv[:, 1]
        elif has_uv.any():
            warn(f"{path}: material {name!r}: {int((~has_uv).sum())} corners lack texture "
                 "coordinates; set to (0, 0)")
            uv = np.where(has_uv[:, None], VT[np.maximum(uniq[:, 1], 0)], 0.0)
            uv[:, 1] = np.where(has_uv, 1.0 - uv[:, 1], 0.0)
        else:
            uv = None
        nrm = VN[uniq[:, 2]] if (uniq[:, 2] >= 0).all() else None
        mat = materials.get(name)
        if mat is None:
            mat = Material(name=name)
            materials[name] = mat
        parts.append(make_part(mat, pos, faces, nrm, uv, source=path, position_ids=uniq[:, 0]))
    return PlantModel(name=path.stem, parts=parts, source=path, meta={"format": "obj"})


def _corner(c: str, nv: int, nt: int, nn: int, path: Path, lineno: int) -> tuple[int, int, int]:
    fields = c.split("/")
    out = []
    for k, count in enumerate((nv, nt, nn)):
        s = fields[k] if k < len(fields) else ""
        if s == "":
            if k == 0:
                raise InputFileError(path, f"line {lineno}: face corner {c!r} has no vertex index")
            out.append(-1)
            continue
        try:
            i = int(s)
        except ValueError:
            raise InputFileError(path, f"line {lineno}: bad face index {c!r}") from None
        j = i - 1 if i > 0 else count + i
        if i == 0 or not (0 <= j < count):
            what = ("vertex", "texture coordinate", "normal")[k]
            raise InputFileError(path, f"line {lineno}: face refers to {what} {i} but only {count}"
                                       " are defined (truncated or corrupt file?)")
        out.append(j)
    return out[0], out[1], out[2]
