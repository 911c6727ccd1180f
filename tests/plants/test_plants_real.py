"""Every real model in ../shared/data/plants loads with the right triangles and materials."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lumifolia.plants import PlantWarning, load_plant

from .plant_checks import assert_well_formed

QUATERNIUS = {
    # species file: (total, {material: (kind, triangles, texture file)})
    "quaternius_birch_1": (
        2314,
        {
            "Birch_Bark": ("bark", 1210, "Birch_Bark.png"),
            "Birch_Leaves": ("leaf", 1104, "Birch_Leaves_Green.png"),
        },
    ),
    "quaternius_tree_3": (
        2088,
        {"Bark": ("bark", 1392, "Tree_Bark.jpg"), "Tree_Leaves": ("leaf", 696, "Tree_Leaves.png")},
    ),
    "quaternius_pine_1": (
        664,
        {"Bark": ("bark", 148, "Tree_Bark.jpg"), "Pine_Leaves": ("leaf", 516, "Pine_Leaves.png")},
    ),
}


@pytest.mark.parametrize("name", sorted(QUATERNIUS))
def test_quaternius_species_files(name, data_root):
    total, mats = QUATERNIUS[name]
    model = load_plant(name, data_root=data_root)
    assert model.n_triangles == total
    got = {p.material.name: p for p in model.parts}
    assert set(got) == set(mats)
    for mname, (kind, tris, tex) in mats.items():
        p = got[mname]
        m = p.material
        assert m.kind == kind and p.n_triangles == tris
        assert any(f.endswith(tex) for f in m.texture_files)
        assert m.color_texture is not None and m.color_texture.dtype == np.float32
        assert m.normal_texture is not None  # generated from colour (paper §3.1)
        if kind == "leaf":
            assert m.color_texture.shape[2] == 4
            assert m.alpha_mode == "MASK" and m.alpha_cutoff == 0.5 and m.double_sided
            assert 0 < m.translucency <= 1
            # energy: reflectance + transmittance ≤ 0.95 in every channel
            assert (m.mean_albedo + m.transmittance <= 0.95 + 1e-6).all()
        else:
            assert m.alpha_mode == "OPAQUE" and m.translucency == 0
    assert_well_formed(model)
    # trunk base at the origin: lowest point at y = 0, bark foot centred on x = z = 0
    b = model.bounds
    assert abs(b[0, 1]) < 1e-6 and b[1, 1] > 5.0
    bark = got[[k for k, v in mats.items() if v[0] == "bark"][0]].positions
    foot = bark[bark[:, 1] < 0.02 * b[1, 1]]
    assert np.abs(foot[:, [0, 2]].mean(axis=0)).max() < 1e-4


def test_quaternius_obj_without_species_file(data_root):
    """The OBJ alone loads too (no textures bound), with the same triangle counts."""
    model = load_plant(data_root / "plants/quaternius/OBJ/Tree_3.obj")
    assert model.n_triangles == 2088
    kinds = {p.material.name: p.material.kind for p in model.parts}
    assert kinds == {"Bark": "bark", "Tree_Leaves": "leaf"}  # from the names


def test_sRGB_texture_converted_to_linear(data_root):
    from PIL import Image

    model = load_plant("quaternius_pine_1", data_root=data_root)
    leaf = [p.material for p in model.parts if p.material.kind == "leaf"][0]
    raw = (
        np.asarray(Image.open(data_root / "plants/quaternius/Textures/Pine_Leaves.png"), np.float32)
        / 255.0
    )
    c = raw[..., :3]
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(leaf.color_texture[..., :3], lin, atol=1e-6)
    np.testing.assert_allclose(leaf.color_texture[..., 3], raw[..., 3], atol=1e-6)


def test_euro_beech(data_root):
    path = data_root / "plants/euro_beech/scene.gltf"
    with pytest.warns(PlantWarning, match="Bark_baseColor.png.*missing"):
        model = load_plant(path)
    assert model.n_triangles == 21048
    got = {p.material.name: p for p in model.parts}
    assert set(got) == {"Euro_Beech_Bark", "Euro_Beech_Leaf"}
    leaf, bark = got["Euro_Beech_Leaf"].material, got["Euro_Beech_Bark"].material
    assert got["Euro_Beech_Leaf"].n_triangles == 7456
    assert got["Euro_Beech_Bark"].n_triangles == 13592
    assert leaf.kind == "leaf" and bark.kind == "bark"
    assert leaf.alpha_mode == "MASK" and leaf.alpha_cutoff == pytest.approx(0.302)
    assert leaf.double_sided and bark.double_sided
    # KHR_materials_specular: specularFactor 0 → f0 = 0 (the file's choice), colour white
    assert leaf.schlick.f0 == 0.0 and np.allclose(leaf.specular_color, 1.0)
    # roughnessFactor 0.6 → Schlick r = 0.6⁴
    assert leaf.schlick.roughness == pytest.approx(0.6**4)
    # missing bark texture → plain bark colour, no texture, model still complete
    assert bark.color_texture is None
    assert bark.base_color[0] > bark.base_color[2] and bark.base_color.max() < 0.3
    assert leaf.color_texture.shape == (1024, 1024, 4)
    assert_well_formed(model)
    b = model.bounds
    assert abs(b[0, 1]) < 1e-6 and 15.0 < b[1, 1] < 18.0  # a 16.9 m beech, y up


def test_beech_species_file_warns_and_loads(data_root):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        model = load_plant("euro_beech", data_root=data_root)
    assert model.n_triangles == 21048
    assert any(issubclass(w.category, PlantWarning) for w in rec)


def test_z_up_and_scale(data_root):
    """up_axis='z' rotates (x, y, z) → (x, z, -y); scale multiplies every coordinate."""
    path = data_root / "plants/quaternius/OBJ/Pine_1.obj"
    ref = load_plant(path, recenter=False)
    z = load_plant(path, up_axis="z", scale=0.5, recenter=False)
    for a, b in zip(ref.parts, z.parts):
        expect = np.stack([a.positions[:, 0], a.positions[:, 2], -a.positions[:, 1]], 1) * 0.5
        np.testing.assert_allclose(b.positions, expect, atol=1e-5)
        np.testing.assert_allclose(
            b.normals, np.stack([a.normals[:, 0], a.normals[:, 2], -a.normals[:, 1]], 1), atol=1e-5
        )
