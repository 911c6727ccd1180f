"""glTF 2.0 export (GLB or .gltf) that other tools open.

Geometry, normals, UVs and PBR materials are written by trimesh; pygltflib then
sets what trimesh may not carry (alphaMode/alphaCutoff/doubleSided, checked
again), adds KHR_materials_specular (f0 and specular colour) and
KHR_materials_diffuse_transmission (leaf translucency, spec-exact: see
:func:`transmission_split`), and stores the full
lumifolia material in ``material.extras.lumifolia`` so that a re-import gives
the same kinds and Schlick parameters. Colour textures are written as sRGB
PNGs; normal maps with y flipped to glTF's convention (+y up the image).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_write_bytes
from lumifolia.errors import LumifoliaError
from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel
from lumifolia.plants.normalmap import encode_normal_map
from lumifolia.plants.textures import to_srgb8

DIELECTRIC_F0 = 0.04  # glTF's f0 for ior 1.5


def material_extras(m: Material) -> dict:
    return {
        "kind": m.kind,
        "roughness": float(m.schlick.roughness),
        "isotropy": float(m.schlick.isotropy),
        "f0": float(m.schlick.f0),
        "translucency": float(m.translucency),
        "translucency_color": [float(x) for x in m.translucency_color],
        "specular_color": [float(x) for x in m.specular_color],
    }


def transmission_split(m: Material) -> tuple[float, np.ndarray, float]:
    """KHR_materials_diffuse_transmission factor t, colour c and the reflectance scale 1 − t
    for our (reflectance ρ, transmittance T): the extension mixes the diffuse lobe as
    (1 − t)·baseColor + t·c, so baseColor = ρ / (1 − t) and t·c = T; t = max(T) is the
    smallest t with c ≤ 1, which keeps baseColor as low as it can be (≤ 1 while ρ + T ≤ 1;
    brighter texels clip, in practice only the invisible cut-out ones)."""
    T = np.clip(np.asarray(m.translucency_color, np.float64) * float(m.translucency), 0, 1)
    t = float(min(T.max(), 0.999))
    if t <= 0:
        return 0.0, np.zeros(3), 1.0
    return t, T / t, 1.0 - t


def _pbr(m: Material):
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    kw = {}
    _, _, keep = transmission_split(m)
    bc = np.clip(np.asarray(m.base_color, np.float64), 0.0, None)
    if m.color_texture is not None:
        tex = np.array(m.color_texture, np.float32)
        tex[..., :3] /= keep  # baseColor = ρ / (1 − t): the spec's reflectance is ρ again
        kw["baseColorTexture"] = Image.fromarray(
            to_srgb8(tex), "RGBA" if tex.shape[-1] == 4 else "RGB"
        )
    else:
        bc = bc / keep
    if m.normal_texture is not None:
        n = np.array(m.normal_texture, np.float32)
        n[..., 1] *= -1.0
        kw["normalTexture"] = Image.fromarray(encode_normal_map(n), "RGB")
    bc = np.clip(bc, 0.0, 1.0)
    return PBRMaterial(
        name=m.name,
        baseColorFactor=[float(bc[0]), float(bc[1]), float(bc[2]), 1.0],
        metallicFactor=0.0,
        roughnessFactor=float(np.clip(m.schlick.roughness, 0.0, 1.0) ** 0.25),
        alphaMode=m.alpha_mode,
        alphaCutoff=float(m.alpha_cutoff) if m.alpha_mode == "MASK" else None,
        doubleSided=bool(m.double_sided),
        **kw,
    )


def export_gltf_bytes(model: PlantModel) -> bytes:
    """The model as GLB bytes."""
    import pygltflib
    import trimesh
    from trimesh.visual import TextureVisuals

    scene = trimesh.Scene()
    mats: dict[int, object] = {}
    order: list[Material] = []
    for i, p in enumerate(model.parts):
        m = p.material
        if id(m) not in mats:
            mats[id(m)] = _pbr(m)
            order.append(m)
        uv = p.uvs.astype(np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # trimesh keeps OBJ-style v and flips it when writing glTF
        mesh = trimesh.Trimesh(
            vertices=p.positions,
            faces=p.faces,
            vertex_normals=p.normals,
            process=False,
            visual=TextureVisuals(uv=uv, material=mats[id(m)]),
        )
        scene.add_geometry(mesh, geom_name=f"{i:03d}_{m.name}", node_name=f"{i:03d}_{m.name}")
    glb = scene.export(file_type="glb", include_normals=True)
    g = pygltflib.GLTF2.load_from_bytes(glb)
    by_name = {m.name: m for m in order}
    used = set(g.extensionsUsed or [])
    for gm in g.materials or []:
        m = by_name.get(gm.name)
        if m is None:
            continue
        gm.alphaMode = m.alpha_mode
        gm.alphaCutoff = float(m.alpha_cutoff) if m.alpha_mode == "MASK" else None
        gm.doubleSided = bool(m.double_sided)
        ext = dict(gm.extensions or {})
        ratio = float(m.schlick.f0) / DIELECTRIC_F0
        ext["KHR_materials_specular"] = {
            "specularFactor": float(min(ratio, 1.0)),
            "specularColorFactor": [float(c) * max(ratio, 1.0) for c in m.specular_color],
        }
        used.add("KHR_materials_specular")
        t, c, _ = transmission_split(m)
        if t > 0:
            ext["KHR_materials_diffuse_transmission"] = {
                "diffuseTransmissionFactor": t,
                "diffuseTransmissionColorFactor": [float(x) for x in c],
            }
            used.add("KHR_materials_diffuse_transmission")
        gm.extensions = ext
        extras = dict(gm.extras or {})
        extras["lumifolia"] = material_extras(m)
        gm.extras = extras
    g.extensionsUsed = sorted(used)
    g.asset.generator = "lumifolia (trimesh + pygltflib)"
    g.extras = {"lumifolia": {"name": model.name}}
    return b"".join(g.save_to_bytes())


def export_gltf(model: PlantModel, out: str | Path) -> Path:
    """Write ``model`` to ``out`` (.glb; .gltf gets the same content as GLB-embedded JSON is
    not supported, so use .glb), atomically."""
    out = Path(out)
    if out.suffix.lower() != ".glb":
        raise LumifoliaError(f"{out}: export writes binary glTF; use a .glb file name")
    atomic_write_bytes(out, export_gltf_bytes(model))
    return out
