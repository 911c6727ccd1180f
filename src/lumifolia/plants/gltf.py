"""glTF 2.0 / GLB import: the scene's triangles and materials, to the spec.

The binary side (containers, buffers, accessors, images) is read by
:mod:`lumifolia.plants.gltf_data` with checked accessors; this module walks the default
scene's node tree (matrix or TRS), reads each triangle primitive (modes 4, 5, 6) and turns
glTF materials into ours. Conversion (docs/plants.md, "glTF conformance"):

* baseColorFactor × baseColorTexture (sRGB → linear; the factor's alpha multiplies the
  texture alpha); alphaMode OPAQUE ignores the texture's alpha (the spec), MASK keeps it with
  alphaCutoff (default 0.5), BLEND becomes MASK at 0.5 (no sorting of leaves); doubleSided
  as given (leaves are drawn two-sided whatever the file says);
* the UV set a texture samples is its ``texCoord`` (TEXCOORD_n), overridden by
  KHR_texture_transform's ``texCoord``; the transform uv' = offset + R(rotation) · (scale ⊙ uv)
  is applied to the part's UVs at load (one UV set per part: the colour texture's; a normal
  map with another set or transform is dropped with a warning and regenerated from colour);
* roughnessFactor ρ → Schlick r = ρ⁴; metallic is ignored (plants are dielectric);
* KHR_materials_ior: f0 = ((ior − 1)/(ior + 1))²; KHR_materials_specular:
  f0 = min(f0(ior) × specularColorFactor, 1) × specularFactor (mean over RGB), specular colour
  = specularColorFactor;
* KHR_materials_diffuse_transmission (factor t, colour c): the spec mixes the diffuse lobe as
  (1 − t) × reflection + t × transmission, so reflectance = (1 − t) × base colour and
  translucency = t with colour c; KHR_materials_transmission (factor t, thin-walled): likewise
  with the base colour as the transmission colour (light passes; we draw it diffuse);
  KHR_materials_volume: the transmission colour × attenuationColor^(thickness /
  attenuationDistance) (Beer–Lambert through the leaf); KHR_materials_emissive_strength and
  emissive factors are recorded (we draw no emission);
* normalTexture is read with its y flipped (glTF: +y up the image; ours: +v down) and scaled;
* ``extras.lumifolia`` (written by our exporter) restores kinds and parameters exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.limits import check_limit
from lumifolia.materials import Material, f0_from_ior, roughness_from_gltf
from lumifolia.plants.gltf_data import GltfFile, image_bytes, read_accessor, read_container
from lumifolia.plants.mesh import check_some_area, make_part, warn
from lumifolia.plants.model import PlantModel

TRIANGLE_MODES = (4, 5, 6)


# --- textures and UV transforms ----------------------------------------------------------------


def uv_transform(info: dict) -> tuple[int, np.ndarray | None]:
    """(TEXCOORD index, 3×3 UV matrix or None) of a textureInfo, KHR_texture_transform applied.

    uv' = offset + R · (scale ⊙ uv) with R = [[cos θ, sin θ], [−sin θ, cos θ]]: the spec's
    T · R · S, where a positive rotation turns the UVs counter-clockwise as seen in the image
    (v down); its example (offset [0, 1], rotation π/2, scale 0.5) maps the unit square onto
    the lower-left quadrant."""
    tc = int(info.get("texCoord", 0) or 0)
    ext = (info.get("extensions") or {}).get("KHR_texture_transform")
    if not isinstance(ext, dict):
        return tc, None
    if "texCoord" in ext:
        tc = int(ext["texCoord"])
    off = np.asarray(ext.get("offset", [0.0, 0.0]), np.float64)
    rot = float(ext.get("rotation", 0.0))
    sc = np.asarray(ext.get("scale", [1.0, 1.0]), np.float64)
    c, s = np.cos(rot), np.sin(rot)
    T = np.array([[1, 0, off[0]], [0, 1, off[1]], [0, 0, 1.0]])
    R = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])
    S = np.diag([sc[0], sc[1], 1.0])
    return tc, T @ R @ S


def apply_uv_matrix(uv: np.ndarray, M: np.ndarray | None) -> np.ndarray:
    if M is None:
        return uv
    return uv @ M[:2, :2].T + M[:2, 2]


def _load_image(g: GltfFile, info: dict, what: str, *, srgb: bool, max_size: int):
    from lumifolia.plants.textures import decode_texture

    if not isinstance(info, dict) or "index" not in info:
        raise g.fail(f"{what}: textureInfo without an index")
    tex = g.item("textures", info["index"], what)
    src = tex.get("source")
    if src is None:
        exts = tex.get("extensions") or {}
        src = next(
            (
                e.get("source")
                for e in exts.values()
                if isinstance(e, dict) and e.get("source") is not None
            ),
            None,
        )  # KHR_texture_basisu, EXT_webp
        if src is None:
            return None, f"texture {info['index']} (no image)"
    data, name = image_bytes(g, src, f"texture {info['index']}")
    if data is None:
        return None, name
    return decode_texture(data, name, srgb=srgb, max_size=max_size), name


# --- materials ---------------------------------------------------------------------------------


class MaterialInfo:
    """A converted material plus how its parts' UVs are chosen."""

    def __init__(self, material: Material, texcoord: int, uv_matrix: np.ndarray | None):
        self.material = material
        self.texcoord = texcoord
        self.uv_matrix = uv_matrix


def _floats(g, v, n, what) -> np.ndarray:
    a = np.asarray(v, np.float64).reshape(-1)
    if a.size != n or not np.isfinite(a).all():
        raise g.fail(f"{what} must be {n} finite numbers, got {v!r}")
    return a


def convert_material(g: GltfFile, index: int | None, max_size: int) -> MaterialInfo:
    if index is None:
        m = Material(name="default")
        m.provenance["source"] = "gltf default material"
        return MaterialInfo(m, 0, None)
    what = f"material {index}"
    gm = g.item("materials", index, "a primitive")
    m = Material(name=str(gm.get("name") or f"material_{index}"))
    what = f"material {index} ({m.name!r})"
    prov = m.provenance
    prov["source"] = "gltf"
    texcoord, uvm = 0, None
    pbr = gm.get("pbrMetallicRoughness") or {}
    f = _floats(g, pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), 4, f"{what} baseColorFactor")
    m.base_color = f[:3].astype(np.float32)
    prov["base_color"] = "file"
    if pbr.get("roughnessFactor") is not None:
        m.schlick.roughness = roughness_from_gltf(float(pbr["roughnessFactor"]))
        prov["roughness"] = "file"
        prov["gltf_roughnessFactor"] = pbr["roughnessFactor"]
    mode = str(gm.get("alphaMode", "OPAQUE"))
    if mode not in ("OPAQUE", "MASK", "BLEND"):
        raise g.fail(f"{what}: alphaMode {mode!r} (must be OPAQUE, MASK or BLEND)")
    if pbr.get("baseColorTexture") is not None:
        info = pbr["baseColorTexture"]
        texcoord, uvm = uv_transform(info)
        tex, name = _load_image(g, info, what, srgb=True, max_size=max_size)
        if tex is None:
            warn(
                f"{g.path}: colour texture {name} of material {m.name!r} is missing; "
                "using a plain colour"
            )
            prov["color_texture"] = f"missing: {name}"
        else:
            if mode == "OPAQUE" and tex.shape[-1] == 4:
                tex = tex[..., :3].copy()  # the spec: OPAQUE ignores alpha
            elif tex.shape[-1] == 4 and f[3] != 1.0:
                tex[..., 3] *= f[3]
            m.color_texture = tex
            m.texture_files.append(name)
            prov["color_texture"] = "file"
            if uvm is not None:
                prov["texture_transform"] = "KHR_texture_transform (applied to UVs)"
            if texcoord:
                prov["texcoord"] = f"TEXCOORD_{texcoord}"
    if pbr.get("metallicRoughnessTexture") is not None:
        prov["metallic_roughness_texture"] = "present, not used (factors only)"
    nt = gm.get("normalTexture")
    if nt is not None:
        ntc, nuvm = uv_transform(nt)
        same = ntc == texcoord and (
            (nuvm is None and uvm is None)
            or (nuvm is not None and uvm is not None and np.allclose(nuvm, uvm))
        )
        if not same:
            warn(
                f"{g.path}: material {m.name!r}: the normal map uses another UV set or "
                "transform than the colour texture; it is generated from colour instead"
            )
        else:
            tex, name = _load_image(g, nt, what, srgb=False, max_size=max_size)
            if tex is None:
                warn(f"{g.path}: normal map {name} of material {m.name!r} is missing; ignored")
            else:
                from lumifolia.plants.normalmap import decode_normal_map

                n = decode_normal_map(tex[..., :3])
                scale = float(nt.get("scale", 1.0))
                n[..., 0] *= scale
                n[..., 1] *= -scale
                n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
                m.normal_texture = n.astype(np.float32)
                m.texture_files.append(name)
                prov["normal_texture"] = "file"
    m.alpha_mode = mode
    cut = gm.get("alphaCutoff", 0.5)
    m.alpha_cutoff = float(cut) if cut is not None else 0.5
    if not 0.0 <= m.alpha_cutoff <= 1.0:
        raise g.fail(f"{what}: alphaCutoff {cut!r} is not in [0, 1]")
    m.double_sided = bool(gm.get("doubleSided", False))
    prov["alpha_mode"] = "file"
    prov["double_sided"] = "file"
    _extensions(g, gm, m, f, what)
    _lumifolia_extras(g, gm, m)
    return MaterialInfo(m, texcoord, uvm)


def _extensions(g: GltfFile, gm: dict, m: Material, base: np.ndarray, what: str) -> None:
    prov = m.provenance
    ext = gm.get("extensions") or {}
    ior = float((ext.get("KHR_materials_ior") or {}).get("ior", 1.5))
    if not (ior == 0.0 or ior >= 1.0):  # the spec: ior ≥ 1, or 0 (a mirror-like limit)
        raise g.fail(f"{what}: KHR_materials_ior ior {ior} (must be ≥ 1)")
    f0_ior = 1.0 if ior == 0.0 else f0_from_ior(ior)
    spec = ext.get("KHR_materials_specular")
    if spec is not None:
        color = _floats(
            g, spec.get("specularColorFactor", [1.0, 1.0, 1.0]), 3, f"{what} specularColorFactor"
        )
        factor = float(spec.get("specularFactor", 1.0))
        m.schlick.f0 = float(np.mean(np.minimum(f0_ior * color, 1.0)) * factor)
        m.specular_color = color.astype(np.float32)
        prov["f0"] = "file (KHR_materials_specular)"
        if "specularTexture" in spec or "specularColorTexture" in spec:
            prov["specular_texture"] = "present, not used (f0 from factors)"
    elif "KHR_materials_ior" in ext:
        m.schlick.f0 = f0_ior
        prov["f0"] = "file (KHR_materials_ior)"
    transmit = None  # (factor, colour)
    trans = ext.get("KHR_materials_transmission")
    if trans is not None:
        transmit = (
            float(trans.get("transmissionFactor", 0.0)),
            base[:3].copy(),
            "KHR_materials_transmission, drawn diffuse",
        )
    dtr = ext.get("KHR_materials_diffuse_transmission")
    if dtr is not None:
        transmit = (
            float(dtr.get("diffuseTransmissionFactor", 0.0)),
            _floats(
                g,
                dtr.get("diffuseTransmissionColorFactor", [1, 1, 1]),
                3,
                f"{what} diffuseTransmissionColorFactor",
            ),
            "KHR_materials_diffuse_transmission",
        )
    if transmit is not None:
        t, color, src = transmit
        if not 0.0 <= t <= 1.0:
            raise g.fail(f"{what}: {src.split(',')[0]} factor {t} is not in [0, 1]")
        vol = ext.get("KHR_materials_volume")
        if isinstance(vol, dict):
            thick = float(vol.get("thicknessFactor", 0.0))
            dist = float(vol.get("attenuationDistance", np.inf))
            att = _floats(g, vol.get("attenuationColor", [1, 1, 1]), 3, f"{what} attenuationColor")
            if thick > 0 and np.isfinite(dist) and dist > 0:
                color = color * np.clip(att, 0, 1) ** (thick / dist)
                src += " + KHR_materials_volume (Beer–Lambert)"
        m.translucency = t
        m.translucency_color = np.clip(color, 0, 1).astype(np.float32)
        prov["translucency"] = f"file ({src})"
        prov["reflect_scale"] = 1.0 - t  # applied unless lumifolia extras restore ours
    emissive = gm.get("emissiveFactor")
    strength = float(
        (ext.get("KHR_materials_emissive_strength") or {}).get("emissiveStrength", 1.0)
    )
    if emissive is not None and any(float(x) > 0 for x in emissive):
        prov["emissive"] = (
            f"{[float(x) * strength for x in emissive]} (not drawn: lumifolia has no emission)"
        )
    for name in ext:
        if name not in (
            "KHR_materials_ior",
            "KHR_materials_specular",
            "KHR_materials_volume",
            "KHR_materials_transmission",
            "KHR_materials_diffuse_transmission",
            "KHR_materials_emissive_strength",
        ):
            prov[f"extension {name}"] = "not used"


def _lumifolia_extras(g: GltfFile, gm: dict, m: Material) -> None:
    prov = m.provenance
    extras = gm.get("extras")
    lf = extras.get("lumifolia") if isinstance(extras, dict) else None
    if not isinstance(lf, dict):
        s = prov.pop("reflect_scale", None)
        if s is not None and s < 1.0:  # the diffuse lobe is shared with transmission
            m.base_color = (m.base_color * s).astype(np.float32)
            prov["base_color"] = f"file × (1 − transmission) = × {s:g}"
        return
    # our own export: the spec's (1 − t) reflectance split is undone on the texture (or the
    # factor) it was applied to, so a round trip gives back the same arrays
    keep = prov.pop("reflect_scale", None)
    if keep is not None and 0 < keep < 1:
        if m.color_texture is not None:
            m.color_texture[..., :3] *= keep
        else:
            m.base_color = (m.base_color * keep).astype(np.float32)
    try:
        if lf.get("kind") in ("bark", "leaf", "other"):
            m.kind = lf["kind"]
            prov["kind"] = "species"
            prov["kind_reason"] = "lumifolia extras in the file"
        for key in ("roughness", "isotropy", "f0"):
            if key in lf:
                setattr(m.schlick, key, float(lf[key]))
                prov[key] = "file (lumifolia extras)"
        if "translucency" in lf:
            m.translucency = float(lf["translucency"])
            m.translucency_color = np.asarray(lf["translucency_color"], np.float32)
            prov["translucency"] = "file (lumifolia extras)"
        if "specular_color" in lf:
            m.specular_color = np.asarray(lf["specular_color"], np.float32)
    except (TypeError, ValueError, KeyError):
        warn(f"{g.path}: material {m.name!r}: unreadable lumifolia extras; ignored")


# --- scene -------------------------------------------------------------------------------------


def _node_matrix(g: GltfFile, node: dict, i: int) -> np.ndarray:
    if "matrix" in node:
        M = _floats(g, node["matrix"], 16, f"node {i} matrix").reshape(4, 4).T  # column-major
        return M
    t = _floats(g, node.get("translation", [0, 0, 0]), 3, f"node {i} translation")
    q = _floats(g, node.get("rotation", [0, 0, 0, 1]), 4, f"node {i} rotation")
    s = _floats(g, node.get("scale", [1, 1, 1]), 3, f"node {i} scale")
    x, y, z, w = q / max(np.linalg.norm(q), 1e-20)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    M = np.eye(4)
    M[:3, :3] = R * s[None, :]
    M[:3, 3] = t
    return M


def _walk(g: GltfFile):
    """(node index, world matrix) of every node with a mesh in the default scene, depth first
    in the file's order (all root nodes when there is no scene)."""
    nodes = g.doc.get("nodes") or []
    scenes = g.doc.get("scenes") or []
    if scenes:
        si = g.doc.get("scene", 0)
        roots = list(g.item("scenes", si, "the default scene").get("nodes") or [])
    else:
        children = {c for n in nodes if isinstance(n, dict) for c in (n.get("children") or [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    stack = [(r, np.eye(4), 0) for r in reversed(roots)]
    seen = 0
    while stack:
        i, parent, depth = stack.pop()
        node = g.item("nodes", i, "the scene tree")
        seen += 1
        if depth > 64 or seen > 10 * max(len(nodes), 1):
            raise g.fail("the node tree has a cycle or is nested deeper than 64")
        M = parent @ _node_matrix(g, node, i)
        if node.get("mesh") is not None:
            yield i, M
        for c in reversed(node.get("children") or []):
            stack.append((c, M, depth + 1))


def _triangles(g: GltfFile, prim: dict, n_vertices: int, what: str) -> np.ndarray:
    mode = prim.get("mode", 4)
    if "indices" in prim:
        acc = g.item("accessors", prim["indices"], what)
        check_limit("triangles", int(acc.get("count", 0) or 0) / 3, f"{g.path} ({what})")
        idx = read_accessor(g, prim["indices"], f"{what} indices")
        if idx.dtype.kind == "f" or idx.shape[1] != 1:
            raise g.fail(f"accessor {prim['indices']} ({what} indices) must be integer scalars")
        idx = idx[:, 0]
        if idx.size and (idx.min() < 0 or idx.max() >= n_vertices):
            raise g.fail(
                f"accessor {prim['indices']} ({what} indices): index {int(idx.max())} "
                f"is past the vertex count {n_vertices}"
            )
    else:
        idx = np.arange(n_vertices, dtype=np.int64)
    if mode == 4:
        return idx[: idx.size // 3 * 3].reshape(-1, 3)
    if idx.size < 3:
        return np.zeros((0, 3), np.int64)
    k = np.arange(idx.size - 2)
    if mode == 5:  # strip: {v_i, v_{i+1+i%2}, v_{i+2-i%2}} (the spec's winding)
        return np.stack([idx[k], idx[k + 1 + k % 2], idx[k + 2 - k % 2]], 1)
    return np.stack([idx[k + 1], idx[k + 2], np.full(k.size, idx[0])], 1)  # fan


def load_gltf(path: str | Path, *, max_texture_size: int = 1024, allowed_roots=()) -> PlantModel:
    """Read a .gltf/.glb into a PlantModel with raw materials (kinds decided later)."""
    path = Path(path)
    try:
        return _load(read_container(path, allowed_roots), path, max_texture_size)
    except (TypeError, ValueError, KeyError, AttributeError, IndexError, OverflowError) as exc:
        # a JSON value of the wrong type somewhere the checks above don't look (a string for
        # an index, an object for a list): still the file's fault, said with the file's name
        raise InputFileError(path, f"malformed glTF ({type(exc).__name__}: {exc})") from None


def _load(g: GltfFile, path: Path, max_texture_size: int) -> PlantModel:
    mats: dict[int | None, MaterialInfo] = {}
    parts = []
    skipped = 0
    total = 0
    for ni, M in _walk(g):
        node = g.doc["nodes"][ni]
        mesh = g.item("meshes", node["mesh"], f"node {ni}")
        for pi, prim in enumerate(mesh.get("primitives") or []):
            what = f"mesh {node['mesh']} primitive {pi}"
            if prim.get("mode", 4) not in TRIANGLE_MODES:
                skipped += 1
                continue
            attrs = prim.get("attributes") or {}
            if "POSITION" not in attrs:
                raise g.fail(f"{what} has no POSITION")
            if prim.get("extensions", {}).get("KHR_draco_mesh_compression") is not None:
                raise g.fail(
                    f"{what} is Draco-compressed (not supported; export without compression)"
                )
            pos = read_accessor(g, attrs["POSITION"], f"{what} POSITION")
            if pos.shape[1] != 3:
                raise g.fail(f"accessor {attrs['POSITION']} ({what} POSITION) must be VEC3")
            if not np.isfinite(pos).all():
                raise g.fail(f"accessor {attrs['POSITION']} ({what} POSITION): NaN/Inf coordinates")
            faces = _triangles(g, prim, pos.shape[0], what)
            total += faces.shape[0]
            check_limit("triangles", total, str(path))
            mi = prim.get("material")
            if mi not in mats:
                mats[mi] = convert_material(g, mi, max_texture_size)
            info = mats[mi]
            nrm = None
            if "NORMAL" in attrs:
                nrm = read_accessor(g, attrs["NORMAL"], f"{what} NORMAL")
                if nrm.shape != pos.shape:
                    raise g.fail(
                        f"accessor {attrs['NORMAL']} ({what} NORMAL): {nrm.shape[0]} "
                        f"normals for {pos.shape[0]} positions"
                    )
                nrm = nrm @ np.linalg.inv(M[:3, :3])  # inverse transpose, as rows
            uv = None
            key = f"TEXCOORD_{info.texcoord}"
            if key in attrs:
                uv = read_accessor(g, attrs[key], f"{what} {key}")
                if uv.shape != (pos.shape[0], 2):
                    raise g.fail(
                        f"accessor {attrs[key]} ({what} {key}): shape {uv.shape}, "
                        f"expected ({pos.shape[0]}, 2)"
                    )
                uv = apply_uv_matrix(uv, info.uv_matrix)
            elif info.texcoord and info.material.color_texture is not None:
                warn(f"{path}: {what}: the colour texture samples {key}, which it lacks")
            p = pos @ M[:3, :3].T + M[:3, 3]
            if np.linalg.det(M[:3, :3]) < 0:
                faces = faces[:, ::-1]
            part = make_part(info.material, p, faces, nrm, uv, source=path)
            if part.n_triangles:
                parts.append(part)
    if skipped:
        warn(f"{path}: {skipped} primitives of points or lines skipped (plants are triangles)")
    if not parts:
        raise InputFileError(path, "no triangles in the glTF scene (empty, or all degenerate)")
    check_some_area(path, parts, total)
    name = path.stem if path.stem != "scene" else path.parent.name
    return PlantModel(name=name, parts=parts, source=path, meta={"format": "gltf"})
