"""Wavefront OBJ + MTL import.

Our own reader rather than trimesh's: trimesh 5.2 drops the leaf UVs of the
Quaternius trees with ``maintain_order=True`` and merges vertices without it,
and we want per-line messages for truncated files and confined file references.
Polygons are fanned into triangles (the Quaternius trees' quads and 10-gons give
exactly 2314 / 2088 / 664 triangles). Every distinct (v, vt, vn) corner of a
material becomes one vertex. OBJ's v runs up the image; ours runs down (glTF), so
v → 1 - v.

MTL (docs/plants.md, "OBJ/MTL conformance"): ``Kd`` is the base colour only when there is
no ``map_Kd`` (a texture is the albedo; Blender writes Kd = 0.64 for textured materials).
``map_Kd``, ``map_d`` (opacity: the image's alpha channel when it has one — Blender names the
RGBA colour texture in both — else its value, i.e. luminance), ``map_Bump``/``bump``/``norm``
(tangent-space normal map) are read; options on map statements (``-s``, ``-o``, ``-bm``,
``-clamp``, ``-blendu`` …) are skipped, the file name is the rest of the line (spaces allowed).
``d`` (opacity) and ``Tr`` (= 1 − d; ``d`` wins when both are given) multiply the alpha.
``Ns``/``Ks`` are exporter defaults in practice (Blender writes Ns 96.08, Ks 0.5 everywhere)
and are ignored: the Schlick parameters are guessed per kind.

A file cut off (no line break after its last line) warns, naming the file and the line; a
last line that does not parse is dropped and the rest loads. Files named by ``mtllib`` and
``map_*`` must lie in the model's folder (lumifolia.plants.confine).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.limits import check_limit
from lumifolia.materials import Material
from lumifolia.plants.confine import resolve_reference
from lumifolia.plants.materials_io import bind_color_texture
from lumifolia.plants.mesh import check_some_area, make_part, warn
from lumifolia.plants.model import PlantModel

#: Map-statement options and how many numbers follow each (MTL spec; -o/-s/-t take 1–3).
MAP_OPTIONS = {
    "-blendu": 1,
    "-blendv": 1,
    "-bm": 1,
    "-boost": 1,
    "-cc": 1,
    "-clamp": 1,
    "-imfchan": 1,
    "-mm": 2,
    "-texres": 1,
    "-type": 1,
    "-o": 3,
    "-s": 3,
    "-t": 3,
}


def _floats(parts: list[str], n: int, path: Path, lineno: int, what: str) -> list[float]:
    if len(parts) < n:
        raise InputFileError(
            path, f"line {lineno}: {what} needs {n} numbers, got {len(parts)} (truncated file?)"
        )
    try:
        return [float(x) for x in parts[:n]]
    except ValueError:
        raise InputFileError(
            path, f"line {lineno}: bad number in {what}: {' '.join(parts)!r}"
        ) from None


def _lines(path: Path, text: str):
    """(line number, stripped line, is_last_and_cut) for every non-empty, non-comment line.

    The last line is "cut" when the file does not end in a line break: a truncated download
    or copy. It is warned about here; the caller drops it if it does not parse."""
    lines = text.splitlines()
    cut = bool(text) and not text.endswith(("\n", "\r"))
    last = len(lines)
    if cut:
        warn(
            f"{path}: line {last}: the file ends without a line break (truncated file?); "
            "loaded what is complete"
        )
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if line and line[0] != "#":
            yield lineno, line, cut and lineno == last


def _problem(exc: InputFileError) -> str:
    p = exc.problem
    return p.split(": ", 1)[1] if p.startswith("line ") and ": " in p else p


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputFileError(path, f"cannot read ({exc.strerror})") from None


def parse_mtl(path: Path, *, max_texture_size: int, allowed_roots=()) -> dict[str, Material]:
    mats: dict[str, Material] = {}
    cur: Material | None = None
    opacity: dict[str, tuple[str, float]] = {}
    for lineno, line, cut in _lines(path, _read_text(path)):
        try:
            cur = _mtl_line(path, lineno, line, cur, mats, opacity, max_texture_size, allowed_roots)
        except InputFileError as exc:
            if not cut or "outside the model's folder" in str(exc) or "URL" in str(exc):
                raise
            warn(f"{path}: line {lineno} is cut off ({_problem(exc)}); ignored")
    for m in mats.values():
        if m.name in opacity:
            m.provenance["mtl_opacity"] = opacity[m.name][1]
            m.provenance["mtl_opacity_from"] = opacity[m.name][0]
        _finish_maps(m, path, max_texture_size)
    return mats


def _mtl_line(path, lineno, line, cur, mats, opacity, max_texture_size, allowed_roots):
    key, _, rest = line.partition(" ")
    args = rest.split()
    k = key.lower()
    if k == "newmtl":
        cur = Material(name=rest.strip() or f"material_{len(mats)}")
        cur.provenance["source"] = "mtl"
        mats[cur.name] = cur
        return cur
    if cur is None:
        return cur
    if k == "kd":
        cur.base_color = np.array(_floats(args, 3, path, lineno, "Kd"), np.float32)
        cur.provenance["base_color"] = "file"
    elif k in ("d", "tr"):
        v = _floats(args[-1:] if args else [], 1, path, lineno, key)[0]  # "d -halo 0.5"
        if not 0.0 <= v <= 1.0:
            raise InputFileError(path, f"line {lineno}: {key} must be in [0, 1], got {v}")
        d = v if k == "d" else 1.0 - v
        if k == "d" or opacity.get(cur.name, ("tr",))[0] != "d":  # d wins over Tr
            opacity[cur.name] = (k, d)
    elif k in ("ns", "ks", "ni"):
        cur.provenance[f"mtl_{key}"] = rest.strip()
    elif k in ("map_kd", "map_d", "map_bump", "bump", "norm"):
        name = map_file(args)
        if not name:
            raise InputFileError(path, f"line {lineno}: {key} names no file")
        f = resolve_reference(path, name, allowed_roots, what=f"line {lineno}: {key} file")
        if k == "map_kd":
            bind_color_texture(cur, f, max_size=max_texture_size, required=False, where=path)
            cur.provenance["color_file"] = str(f)
        elif k == "map_d":
            cur.provenance["alpha_file"] = str(f)
        else:
            cur.provenance["normal_file"] = str(f)
    return cur


def map_file(args: list[str]) -> str:
    """The file name of a map statement: what follows the options (``-bm 1.0``, ``-s 1 1 1``,
    ``-clamp on`` …), spaces kept (Blender writes names with spaces as they are)."""
    i = 0
    while i < len(args) and args[i].lower() in MAP_OPTIONS:
        n = MAP_OPTIONS[args[i].lower()]
        i += 1
        if n == 3:  # -o/-s/-t u [v [w]]: as many numbers as follow, up to 3
            j = 0
            while j < 3 and i < len(args) - 1 and _is_number(args[i]):
                i += 1
                j += 1
        else:
            i += n
    return " ".join(args[i:])


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _resample(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-texel resampling of a map to another map's size (alpha beside colour)."""
    h, w = a.shape[:2]
    rows = np.minimum((np.arange(shape[0]) + 0.5) * h / shape[0], h - 1).astype(np.int64)
    cols = np.minimum((np.arange(shape[1]) + 0.5) * w / shape[1], w - 1).astype(np.int64)
    return a[rows][:, cols]


def alpha_from_map(a: np.ndarray) -> np.ndarray:
    """An MTL ``map_d`` image as opacity: its alpha channel when it has one (an RGBA colour
    texture named as the alpha map too), else its value (Rec. 709 luminance)."""
    if a.shape[-1] == 4:
        return a[..., 3]
    return a[..., :3] @ np.array([0.2126, 0.7152, 0.0722], np.float32)


def _finish_maps(m: Material, where: Path, max_size: int) -> None:
    from lumifolia.plants.normalmap import decode_normal_map
    from lumifolia.plants.textures import load_texture

    prov = m.provenance
    af = prov.get("alpha_file")
    if af:
        if Path(af).is_file():
            amap = load_texture(af, srgb=False, max_size=max_size)
            alpha = alpha_from_map(amap)
            prov["alpha_channel"] = "alpha" if amap.shape[-1] == 4 else "value"
            if m.color_texture is None:  # a plain colour with a cut-out
                shape = alpha.shape[:2]
                rgb = np.broadcast_to(np.asarray(m.base_color, np.float32), shape + (3,))
                m.base_color = np.ones(3, np.float32)
            else:
                shape = m.color_texture.shape[:2]
                rgb = m.color_texture[..., :3]
                if alpha.shape[:2] != shape:
                    alpha = _resample(alpha, shape)
            m.color_texture = np.concatenate([rgb, alpha[..., None]], axis=2).astype(np.float32)
            if af not in m.texture_files:
                m.texture_files.append(af)
            m.alpha_mode = "MASK"
            prov["alpha_mode"] = "file (map_d)"
        else:
            warn(f"{where}: alpha map {af} of material {m.name!r} is missing; ignored")
    d = prov.get("mtl_opacity")
    if d is not None and d < 1.0:
        if m.color_texture is not None:
            tex = m.color_texture
            if tex.shape[-1] == 3:
                tex = np.concatenate([tex, np.ones(tex.shape[:2] + (1,), np.float32)], axis=2)
            tex = tex.copy()
            tex[..., 3] *= d
            m.color_texture = tex
            m.alpha_mode = "MASK"
            prov["alpha_mode"] = f"file ({prov.get('mtl_opacity_from', 'd')} = {d:g} × alpha)"
        else:
            warn(
                f"{where}: material {m.name!r}: uniform opacity d = {d:g} without a texture "
                "is ignored (cut-outs need an alpha map)"
            )
    nf = prov.get("normal_file")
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


def _mtllib_names(path: Path, rest: str) -> list[str]:
    """``mtllib a.mtl b.mtl`` names several files; Blender writes one name with spaces."""
    whole = rest.strip()
    if (path.parent / whole).is_file() or " " not in whole:
        return [whole]
    return whole.split()


def load_obj(path: str | Path, *, max_texture_size: int = 1024, allowed_roots=()) -> PlantModel:
    """Read an OBJ (+ MTL) into a PlantModel with raw materials (kinds decided later)."""
    path = Path(path)
    text = _read_text(path)
    # an upper bound on the faces before any list grows (each face gives ≥ 1 triangle)
    check_limit("triangles", text.count("\nf ") + text.startswith("f "), str(path))
    v: list[list[float]] = []
    vt: list[list[float]] = []
    vn: list[list[float]] = []
    groups: dict[str, list[tuple[int, int, int]]] = {}
    order: list[str] = []
    mtllibs: list[str] = []
    current = ["default"]
    n_tri = 0
    for lineno, line, cut in _lines(path, text):
        try:
            n_tri += _obj_line(path, lineno, line, v, vt, vn, groups, order, mtllibs, current, cut)
        except InputFileError as exc:
            if not cut:
                raise
            warn(f"{path}: line {lineno} is cut off ({_problem(exc)}); ignored")
    check_limit("triangles", n_tri, str(path))
    if not groups:
        raise InputFileError(path, "no faces (empty or truncated OBJ)")
    materials: dict[str, Material] = {}
    for lib in mtllibs:
        mp = resolve_reference(path, lib, allowed_roots, what="mtllib")
        if mp.is_file():
            materials.update(
                parse_mtl(
                    mp,
                    max_texture_size=max_texture_size,
                    allowed_roots=(path.parent, *allowed_roots),
                )
            )
        else:
            warn(f"{path}: material library {lib} not found; using default materials")
    V = np.asarray(v, np.float64).reshape(-1, 3)
    VT = np.asarray(vt, np.float64).reshape(-1, 2)
    VN = np.asarray(vn, np.float64).reshape(-1, 3)
    if not np.isfinite(V).all():
        bad = int((~np.isfinite(V).all(axis=1)).sum())
        raise InputFileError(path, f"{bad} vertices have NaN/Inf coordinates")
    parts = []
    n_faces = 0
    for name in order:
        corners = np.asarray(groups[name], np.int64)  # (3F, 3) of (v, vt, vn), -1 = absent
        n_faces += corners.shape[0] // 3
        uniq, inverse = np.unique(corners, axis=0, return_inverse=True)
        faces = inverse.reshape(-1, 3)
        pos = V[uniq[:, 0]]
        has_uv = uniq[:, 1] >= 0
        miss = None
        if has_uv.all():
            uv = VT[uniq[:, 1]].copy()
            uv[:, 1] = 1.0 - uv[:, 1]
        elif has_uv.any():
            warn(
                f"{path}: material {name!r}: {int((~has_uv).sum())} corners lack texture "
                "coordinates; a planar projection stands in"
            )
            from lumifolia.plants.geometry import planar_uvs

            uv = np.where(has_uv[:, None], VT[np.maximum(uniq[:, 1], 0)], 0.0)
            uv[:, 1] = np.where(has_uv, 1.0 - uv[:, 1], 0.0)
            uv = np.where(has_uv[:, None], uv, planar_uvs(pos))
            miss = ~has_uv
        else:
            uv = None
        nrm = VN[uniq[:, 2]] if (uniq[:, 2] >= 0).all() else None
        mat = materials.get(name)
        if mat is None:
            mat = Material(name=name)
            materials[name] = mat
        part = make_part(
            mat, pos, faces, nrm, uv, source=path, position_ids=uniq[:, 0], uv_missing=miss
        )
        if part.n_triangles:
            parts.append(part)
    if not parts:
        raise InputFileError(
            path, f"all {n_faces} triangles are degenerate (a corner repeated): nothing to draw"
        )
    check_some_area(path, parts, n_faces)
    return PlantModel(name=path.stem, parts=parts, source=path, meta={"format": "obj"})


def _obj_line(path, lineno, line, v, vt, vn, groups, order, mtllibs, current, cut) -> int:
    """One OBJ statement; returns the number of triangles it added."""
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
            raise InputFileError(
                path, f"line {lineno}: face with {len(corners)} corners (truncated file?)"
            )
        idx = [_corner(c, len(v), len(vt), len(vn), path, lineno) for c in corners]
        shape = {tuple(i >= 0 for i in c) for c in idx}
        if len(shape) > 1 and cut:  # "f 1/1/1 2/2/2 3/3" at the end: a corner cut short
            raise InputFileError(
                path,
                f"line {lineno}: face corners {rest!r} differ in form (truncated or corrupt file?)",
            )
        name = current[0]
        if name not in groups:
            groups[name] = []
            order.append(name)
        g = groups[name]
        for i in range(1, len(idx) - 1):  # fan
            g.extend((idx[0], idx[i], idx[i + 1]))
        return len(idx) - 2
    elif key == "usemtl":
        current[0] = rest.strip() or "default"
    elif key == "mtllib":
        mtllibs.extend(_mtllib_names(path, rest))
    return 0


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
            raise InputFileError(
                path,
                f"line {lineno}: face refers to {what} {i} but only {count}"
                " are defined (truncated or corrupt file?)",
            )
        out.append(j)
    return out[0], out[1], out[2]
