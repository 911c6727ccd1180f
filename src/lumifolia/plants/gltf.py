"""glTF 2.0 / GLB import: geometry through trimesh, materials through pygltflib.

trimesh gives the triangles in scene space (node transforms applied) but drops
what we need from the materials (alphaCutoff, doubleSided, extensions), so the
material table is read with pygltflib and matched to trimesh's geometry by
material name (trimesh keeps glTF material names), falling back to order.

Conversion (docs/plants.md): baseColorFactor × baseColorTexture (sRGB → linear;
the factor's alpha multiplies the texture alpha); roughnessFactor ρ → Schlick
r = ρ⁴; KHR_materials_specular: f0 = ((ior-1)/(ior+1))² × mean(specularColorFactor)
× specularFactor (the spec's dielectric F0; ior from KHR_materials_ior, default
1.5), specular_color = specularColorFactor; KHR_materials_transmission and
KHR_materials_diffuse_transmission → translucency strength (and colour);
normalTexture is read with its y flipped (glTF: +y up the image; ours: +v down).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.materials import Material, f0_from_ior, roughness_from_gltf
from lumifolia.plants.mesh import make_part, warn
from lumifolia.plants.model import PlantModel


def check_container(path: Path) -> None:
    """Catch truncated or foreign files before trimesh sees them (clear messages)."""
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 12 or data[:4] != b"glTF":
            raise InputFileError(path, "not a GLB file (no 'glTF' header)")
        _, length = struct.unpack("<II", data[4:12])
        if len(data) < length:
            raise InputFileError(path, f"truncated GLB: header says {length} bytes, file has "
                                       f"{len(data)}")
        return
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(path, f"not valid glTF JSON ({exc}); truncated file?") from None
    for i, buf in enumerate(doc.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None or uri.startswith("data:"):
            continue
        bp = path.parent / uri
        if not bp.is_file():
            raise InputFileError(path, f"buffer {i} file {uri} not found")
        if bp.stat().st_size < int(buf.get("byteLength", 0)):
            raise InputFileError(bp, f"truncated buffer: glTF says {buf['byteLength']} bytes, "
                                     f"file has {bp.stat().st_size}")


def _image_bytes(gltf, index: int, path: Path) -> tuple[bytes | None, str]:
    img = gltf.images[index]
    if img.uri:
        if img.uri.startswith("data:"):
            return base64.b64decode(img.uri.split(",", 1)[1]), "embedded"
        p = path.parent / img.uri
        return (p.read_bytes() if p.is_file() else None), str(p)
    if img.bufferView is not None:
        bv = gltf.bufferViews[img.bufferView]
        blob = gltf.binary_blob()
        return blob[bv.byteOffset or 0:(bv.byteOffset or 0) + bv.byteLength], f"{path}#image{index}"
    return None, f"image {index}"


def _load_image(gltf, tex_info, path: Path, *, srgb: bool, max_size: int):
    from lumifolia.plants.textures import decode_texture

    tex = gltf.textures[tex_info.index]
    if tex.source is None:
        return None, "texture without image"
    data, name = _image_bytes(gltf, tex.source, path)
    if data is None:
        return None, name
    return decode_texture(data, name, srgb=srgb, max_size=max_size), name


def _material(gltf, index: int | None, path: Path, max_size: int) -> Material:
    if index is None:
        m = Material(name="default")
        m.provenance["source"] = "gltf default material"
        return m
    gm = gltf.materials[index]
    m = Material(name=gm.name or f"material_{index}")
    prov = m.provenance
    prov["source"] = "gltf"
    pbr = gm.pbrMetallicRoughness
    if pbr is not None:
        f = pbr.baseColorFactor or [1.0, 1.0, 1.0, 1.0]
        m.base_color = np.asarray(f[:3], np.float32)
        prov["base_color"] = "file"
        if pbr.roughnessFactor is not None:
            m.schlick.roughness = roughness_from_gltf(pbr.roughnessFactor)
            prov["roughness"] = "file"
            prov["gltf_roughnessFactor"] = pbr.roughnessFactor
        if pbr.baseColorTexture is not None:
            tex, name = _load_image(gltf, pbr.baseColorTexture, path, srgb=True,
                                    max_size=max_size)
            if tex is None:
                warn(f"{path}: colour texture {name} of material {m.name!r} is missing; "
                     "using a plain colour")
                prov["color_texture"] = f"missing: {name}"
            else:
                if len(f) == 4 and f[3] != 1.0 and tex.shape[-1] == 4:
                    tex[..., 3] *= f[3]
                m.color_texture = tex
                m.texture_files.append(name)
                prov["color_texture"] = "file"
    if gm.normalTexture is not None:
        tex, name = _load_image(gltf, gm.normalTexture, path, srgb=False, max_size=max_size)
        if tex is None:
            warn(f"{path}: normal map {name} of material {m.name!r} is missing; ignored")
        else:
            from lumifolia.plants.normalmap import decode_normal_map

            n = decode_normal_map(tex[..., :3])
            scale = gm.normalTexture.scale if gm.normalTexture.scale is not None else 1.0
            n[..., 0] *= scale
            n[..., 1] *= -scale
            n /= np.linalg.norm(n, axis=-1, keepdims=True)
            m.normal_texture = n.astype(np.float32)
            m.texture_files.append(name)
            prov["normal_texture"] = "file"
    m.alpha_mode = gm.alphaMode or "OPAQUE"
    m.alpha_cutoff = float(gm.alphaCutoff) if gm.alphaCutoff is not None else 0.5
    m.double_sided = bool(gm.doubleSided)
    prov["alpha_mode"] = "file"
    prov["double_sided"] = "file"
    ext = gm.extensions or {}
    ior = float(ext.get("KHR_materials_ior", {}).get("ior", 1.5))
    spec = ext.get("KHR_materials_specular")
    if spec is not None:
        color = np.asarray(spec.get("specularColorFactor", [1.0, 1.0, 1.0]), np.float32)
        factor = float(spec.get("specularFactor", 1.0))
        m.schlick.f0 = float(min(f0_from_ior(ior) * float(color.mean()), 1.0) * factor)
        m.specular_color = color
        prov["f0"] = "file (KHR_materials_specular)"
        if "specularTexture" in spec or "specularColorTexture" in spec:
            prov["specular_texture"] = "present, not used (f0 from factors)"
    elif "KHR_materials_ior" in ext:
        m.schlick.f0 = f0_from_ior(ior)
        prov["f0"] = "file (KHR_materials_ior)"
    trans = ext.get("KHR_materials_transmission")
    if trans is not None:
        m.translucency = float(trans.get("transmissionFactor", 0.0))
        m.translucency_color = np.clip(m.base_color, 0, 1).astype(np.float32)
        prov["translucency"] = "file (KHR_materials_transmission, as diffuse)"
    dtr = ext.get("KHR_materials_diffuse_transmission")
    if dtr is not None:
        m.translucency = float(dtr.get("diffuseTransmissionFactor", 0.0))
        m.translucency_color = np.asarray(dtr.get("diffuseTransmissionColorFactor", [1, 1, 1]),
                                          np.float32)
        prov["translucency"] = "file (KHR_materials_diffuse_transmission)"
    if pbr is not None and (pbr.metallicFactor or 0.0) > 0.0:
        prov["metallic_ignored"] = pbr.metallicFactor
    lf = gm.extras.get("lumifolia") if isinstance(gm.extras, dict) else None
    if isinstance(lf, dict):  # written by lumifolia's exporter: exact round trip
        try:
            if lf.get("kind") in ("bark", "leaf", "other"):
                m.kind = lf["kind"]
                prov["kind"] = "species"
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
            warn(f"{path}: material {m.name!r}: unreadable lumifolia extras; ignored")
    return m


def load_gltf(path: str | Path, *, max_texture_size: int = 1024) -> PlantModel:
    """Read a .gltf/.glb into a PlantModel with raw materials (kinds decided later)."""
    import pygltflib
    import trimesh

    path = Path(path)
    check_container(path)
    try:
        gltf = pygltflib.GLTF2().load(str(path))
    except Exception as exc:
        raise InputFileError(path, f"cannot parse glTF ({exc})") from None
    try:
        import logging

        lg = logging.getLogger("trimesh")
        old = lg.level
        lg.setLevel(logging.ERROR)  # trimesh logs missing images; we warn ourselves
        try:
            scene = trimesh.load(str(path), force="scene", process=False)
        finally:
            lg.setLevel(old)
    except Exception as exc:
        raise InputFileError(path, f"cannot read glTF geometry ({type(exc).__name__}: {exc})") \
            from None
    mats = {}
    by_name = {(gm.name or f"material_{i}"): i for i, gm in enumerate(gltf.materials or [])}
    parts = []
    node_rank = {(n.name or ""): i for i, n in enumerate(gltf.nodes or [])}
    nodes = sorted(scene.graph.nodes_geometry, key=lambda n: (node_rank.get(n, 1 << 30), n))
    for k, node in enumerate(nodes):
        matrix, geom_name = scene.graph[node]
        g = scene.geometry[geom_name]
        if not isinstance(g, trimesh.Trimesh) or len(g.faces) == 0:
            continue
        tm_mat = getattr(g.visual, "material", None)
        mname = getattr(tm_mat, "name", None)
        midx = by_name.get(mname)
        if midx is None and gltf.materials:
            midx = min(k, len(gltf.materials) - 1)
        if midx not in mats:
            mats[midx] = _material(gltf, midx, path, max_texture_size)
        M = np.asarray(matrix, np.float64)
        pos = np.asarray(g.vertices, np.float64) @ M[:3, :3].T + M[:3, 3]
        # the file's NORMALs when present (trimesh keeps them), else trimesh computes them
        nrm = np.asarray(g.vertex_normals, np.float64) @ np.linalg.inv(M[:3, :3])
        uv = getattr(g.visual, "uv", None)
        if uv is not None:
            uv = np.asarray(uv, np.float64).copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # trimesh flips glTF v on load; undo (ours = glTF's)
        faces = np.asarray(g.faces, np.int64)
        if np.linalg.det(M[:3, :3]) < 0:
            faces = faces[:, ::-1]
        parts.append(make_part(mats[midx], pos, faces, nrm, uv, source=path))
    if not parts:
        raise InputFileError(path, "no triangles in the glTF scene")
    return PlantModel(name=path.stem if path.stem != "scene" else path.parent.name, parts=parts,
                      source=path, meta={"format": "gltf"})
