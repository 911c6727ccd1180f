"""Material rules and conversions (guesses documented in docs/plants.md)."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest

from lumifolia.materials import (
    MAX_REFLECT_PLUS_TRANSMIT,
    classify_kind,
    guess_translucency,
    roughness_from_gltf,
    roughness_from_phong,
)
from lumifolia.plants import build_species, load_plant
from lumifolia.plants.export import export_gltf


def test_classify_kind_rules():
    assert classify_kind("Birch_Leaves") == "leaf"
    assert classify_kind("Pine_Needles") == "leaf"
    assert classify_kind("Tree_Bark") == "bark"
    assert classify_kind("trunk_wood") == "bark"
    assert classify_kind("Material.001") == "other"
    assert classify_kind("Material.002", alpha_mode="MASK") == "leaf"
    tex = np.ones((8, 8, 4), np.float32)
    tex[:4, :, 3] = 0.0  # half cut out
    assert classify_kind("Material.003", color_texture=tex) == "leaf"
    assert classify_kind("Material.003", color_texture=np.ones((8, 8, 4), np.float32)) == "other"


def test_roughness_mappings():
    # Schlick Z(t) = r / (1 + r t² - t²)² is GGX with alpha² = r; glTF alpha = ρ²
    assert roughness_from_gltf(0.6) == pytest.approx(0.1296)
    assert roughness_from_gltf(1.0) == 1.0 and roughness_from_gltf(0.0) == 0.0
    assert roughness_from_phong(0.0) == 1.0
    assert roughness_from_phong(98.0) == pytest.approx(0.02)


@pytest.mark.parametrize("albedo", [[0.06, 0.13, 0.03], [0.5, 0.8, 0.3], [0.9, 0.9, 0.9]])
def test_translucency_guess_conserves_energy(albedo):
    color, s = guess_translucency(np.array(albedo, np.float32))
    assert 0 <= s <= 1
    assert (np.array(albedo) + color * s <= MAX_REFLECT_PLUS_TRANSMIT + 1e-6).all()
    assert color[1] >= color[2]  # transmitted light of a green leaf stays green


def test_dark_leaf_keeps_full_strength():
    color, s = guess_translucency(np.array([0.06, 0.13, 0.03], np.float32))
    assert s == pytest.approx(0.8)
    np.testing.assert_allclose(color, [0.063, 0.143, 0.021], atol=1e-6)


@pytest.fixture(scope="module")
def plain_glb(tmp_path_factory):
    """A grass GLB without lumifolia extras, to be patched per test."""
    d = tmp_path_factory.mktemp("m")
    out = export_gltf(build_species("grass"), d / "g.glb")
    g = pygltflib.GLTF2().load(str(out))
    for m in g.materials:
        m.extras = {}
        m.extensions = {}
        m.name = "Material.7"  # no kind word in the name
    g.extensionsUsed = []
    return g, d


def _patched(plain_glb, name, **fields):
    g, d = plain_glb
    g2 = pygltflib.GLTF2.load_from_bytes(b"".join(g.save_to_bytes()))
    for m in g2.materials:
        for k, v in fields.items():
            setattr(m, k, v)
    p = d / f"{name}.glb"
    g2.save_binary(str(p))
    return load_plant(p).parts[0].material


def test_blend_becomes_mask_at_half(plain_glb):
    m = _patched(plain_glb, "blend", alphaMode="BLEND", alphaCutoff=None)
    assert m.alpha_mode == "MASK" and m.alpha_cutoff == 0.5
    assert m.kind == "leaf" and m.double_sided  # alpha → leaf; leaves are two-sided


def test_opaque_ignores_the_texture_alpha(plain_glb):
    """glTF 2.0 §3.9.4: with alphaMode OPAQUE "the alpha value is ignored" — the cut-out
    texture is drawn solid, so the rules have no alpha to call it a leaf by."""
    m = _patched(plain_glb, "opaque", alphaMode="OPAQUE", doubleSided=False)
    assert m.alpha_mode == "OPAQUE" and m.color_texture.shape[-1] == 3
    assert m.kind == "other" and not m.double_sided
    m = _patched(plain_glb, "mask", alphaMode="MASK", alphaCutoff=0.25, doubleSided=False)
    assert m.alpha_mode == "MASK" and m.alpha_cutoff == 0.25 and m.color_texture.shape[-1] == 4
    assert m.kind == "leaf" and m.double_sided  # alpha → leaf; leaves are two-sided


def test_khr_extensions(plain_glb):
    m = _patched(
        plain_glb,
        "spec",
        extensions={
            "KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.8, 0.6]},
            "KHR_materials_diffuse_transmission": {
                "diffuseTransmissionFactor": 0.3,
                "diffuseTransmissionColorFactor": [0.5, 0.6, 0.1],
            },
        },
    )
    assert m.schlick.f0 == pytest.approx(0.04 * 0.8 * 0.5)
    np.testing.assert_allclose(m.specular_color, [1, 0.8, 0.6])
    assert m.translucency == pytest.approx(0.3)
    np.testing.assert_allclose(m.translucency_color, [0.5, 0.6, 0.1])
    m = _patched(
        plain_glb,
        "trans",
        extensions={
            "KHR_materials_transmission": {"transmissionFactor": 0.4},
            "KHR_materials_ior": {"ior": 1.33},
        },
    )
    assert m.translucency == pytest.approx(0.4)
    assert m.schlick.f0 == pytest.approx(((1.33 - 1) / 2.33) ** 2)
