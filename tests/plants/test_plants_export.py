"""glTF export → import round trip, checked with our loader, trimesh and pygltflib."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import trimesh

from lumifolia.plants import build_species, load_plant
from lumifolia.plants.export import export_gltf


def _roundtrip(model, tmp_path):
    out = export_gltf(model, tmp_path / f"{model.name}.glb")
    back = load_plant(out, recenter=False)
    assert back.n_triangles == model.n_triangles
    np.testing.assert_allclose(back.bounds, model.bounds, atol=1e-5)
    assert [p.material.name for p in back.parts] == [p.material.name for p in model.parts]
    for a, b in zip(model.parts, back.parts):
        ma, mb = a.material, b.material
        assert (ma.kind, ma.alpha_mode, ma.double_sided) == (
            mb.kind,
            mb.alpha_mode,
            mb.double_sided,
        )
        assert mb.alpha_cutoff == pytest.approx(ma.alpha_cutoff)
        assert mb.schlick.roughness == pytest.approx(ma.schlick.roughness, abs=1e-6)
        assert mb.schlick.f0 == pytest.approx(ma.schlick.f0, abs=1e-6)
        assert mb.translucency == pytest.approx(ma.translucency, abs=1e-6)
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-6)
        np.testing.assert_allclose(a.uvs, b.uvs, atol=1e-6)
        np.testing.assert_allclose(a.normals, b.normals, atol=1e-4)
        if ma.color_texture is not None:  # 8-bit sRGB quantisation only
            assert mb.color_texture.shape == ma.color_texture.shape
            # the visible texels (cut-out ones may clip in baseColor = ρ / (1 − t), unseen)
            vis = (
                ma.color_texture[..., 3] >= ma.alpha_cutoff
                if ma.color_texture.shape[-1] == 4 and ma.alpha_mode == "MASK"
                else np.ones(ma.color_texture.shape[:2], bool)
            )
            assert np.abs(mb.color_texture - ma.color_texture)[vis].max() < 0.02
            np.testing.assert_allclose(mb.mean_albedo, ma.mean_albedo, rtol=0.01, atol=2e-3)
    # other tools: trimesh and pygltflib see the same file
    scene = trimesh.load(out, force="scene")
    assert sum(len(g.faces) for g in scene.geometry.values()) == model.n_triangles
    g = pygltflib.GLTF2().load(str(out))
    by = {m.name: m for m in g.materials}
    for p in model.parts:
        gm = by[p.material.name]
        assert gm.doubleSided == p.material.double_sided
        assert gm.alphaMode == p.material.alpha_mode
        if gm.alphaMode == "MASK":
            assert gm.alphaCutoff == pytest.approx(p.material.alpha_cutoff)
        assert "KHR_materials_specular" in gm.extensions
    return out


def test_export_is_spec_exact_for_other_viewers(tmp_path):
    """KHR_materials_diffuse_transmission: a viewer shows (1 − t)·baseColor reflected and t·c
    transmitted; those must be our reflectance and transmittance (energy as we have it)."""
    from lumifolia.plants.gltf_data import read_container

    m = build_species("grass", seed=1)
    out = export_gltf(m, tmp_path / "g.glb")
    mat = m.parts[0].material
    doc = read_container(out).doc["materials"][0]
    dt = doc["extensions"]["KHR_materials_diffuse_transmission"]
    t, c = dt["diffuseTransmissionFactor"], np.array(dt["diffuseTransmissionColorFactor"])
    np.testing.assert_allclose(t * c, mat.transmittance, rtol=1e-6)
    assert c.max() == pytest.approx(1.0)
    # the texture a viewer reads, × (1 − t), is our reflectance on the visible texels
    g = pygltflib.GLTF2().load(str(out))
    from lumifolia.plants.textures import decode_texture

    img = g.images[0]
    bv = g.bufferViews[img.bufferView]
    png = g.binary_blob()[bv.byteOffset or 0 : (bv.byteOffset or 0) + bv.byteLength]
    seen = decode_texture(png, "x", max_size=4096)
    vis = mat.color_texture[..., 3] >= 0.5
    np.testing.assert_allclose(
        (1 - t) * seen[..., :3][vis], mat.color_texture[..., :3][vis], atol=0.01
    )
    # and our importer (without our extras) reads back the same reflectance and transmittance
    g.materials[0].extras = {}
    bare = tmp_path / "bare.glb"
    g.save_binary(str(bare))
    back = load_plant(bare, recenter=False).parts[0].material
    np.testing.assert_allclose(back.mean_albedo, mat.mean_albedo, rtol=0.02, atol=2e-3)
    np.testing.assert_allclose(back.transmittance, mat.transmittance, rtol=1e-5)


def test_roundtrip_procedural(tmp_path):
    _roundtrip(build_species("shrub", seed=1), tmp_path)


def test_roundtrip_beech(tmp_path, data_root):
    with pytest.warns(UserWarning):
        model = load_plant(data_root / "plants/euro_beech/scene.gltf")
    out = _roundtrip(model, tmp_path)
    g = pygltflib.GLTF2().load(str(out))
    leaf = [m for m in g.materials if m.name == "Euro_Beech_Leaf"][0]
    assert leaf.alphaCutoff == pytest.approx(0.302)
    assert leaf.extensions["KHR_materials_diffuse_transmission"]["diffuseTransmissionFactor"] > 0


def test_roundtrip_quaternius(tmp_path, data_root):
    _roundtrip(load_plant("quaternius_birch_1", data_root=data_root), tmp_path)


def test_export_needs_glb(tmp_path):
    from lumifolia.errors import LumifoliaError

    with pytest.raises(LumifoliaError, match=".glb"):
        export_gltf(build_species("grass"), tmp_path / "x.obj")
