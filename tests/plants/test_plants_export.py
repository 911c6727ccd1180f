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
            assert np.abs(mb.color_texture - ma.color_texture).max() < 0.02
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
