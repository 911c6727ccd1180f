"""glTF 2.0 conformance (issue 15 item 1): files built here after the spec's own cases."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.cli import main
from lumifolia.errors import InputFileError
from lumifolia.plants import PlantWarning, load_plant

from .gltf_build import (
    BYTE,
    FLOAT,
    QUAD_IDX,
    QUAD_POS,
    QUAD_UV,
    UBYTE,
    USHORT,
    GltfBuilder,
    half_alpha_rgba,
)


def _quad(b: GltfBuilder, **kw):
    return b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV, **kw)


def _load(path, **kw):
    # leaf_split "none": these quads would otherwise be found to be leaves (test_plants_leafsplit)
    return load_plant(path, recenter=False, normal_maps=False, leaf_split="none", **kw)


def _textured(tmp_path, info_extra=None, uv1=None, name="m.glb", **mat):
    b = GltfBuilder()
    tex = b.image(half_alpha_rgba())
    info = {"index": tex, **(info_extra or {})}
    mi = b.material(name="Leaf", pbrMetallicRoughness={"baseColorTexture": info}, **mat)
    b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV, uv1=uv1, material=mi)
    return b.write_glb(tmp_path / name)


# --- alpha ---------------------------------------------------------------------------------


def test_alpha_modes(tmp_path):
    m = (
        _load(
            _textured(
                tmp_path, alphaMode="MASK", alphaCutoff=0.3, doubleSided=True, name="mask.glb"
            )
        )
        .parts[0]
        .material
    )
    assert (m.alpha_mode, m.alpha_cutoff, m.double_sided) == ("MASK", 0.3, True)
    assert (m.color_texture[..., 3] >= 0.3).mean() == 0.5
    m = _load(_textured(tmp_path, alphaMode="MASK", name="d.glb")).parts[0].material
    assert m.alpha_cutoff == 0.5  # the spec's default cutoff
    m = _load(_textured(tmp_path, alphaMode="BLEND", name="b.glb")).parts[0].material
    assert (m.alpha_mode, m.alpha_cutoff) == ("MASK", 0.5)
    m = _load(_textured(tmp_path, name="o.glb")).parts[0].material  # OPAQUE is the default
    assert m.alpha_mode == "OPAQUE" and m.color_texture.shape[-1] == 3


# --- UV sets and KHR_texture_transform -----------------------------------------------------


def test_texture_transform_spec_example(tmp_path):
    """The extension's own example: offset [0, 1], rotation π/2, scale 0.5 uses "only the lower
    left quadrant of the source image, rotated clockwise 90°"."""
    tt = {"KHR_texture_transform": {"offset": [0, 1], "rotation": np.pi / 2, "scale": [0.5, 0.5]}}
    part = _load(_textured(tmp_path, {"extensions": tt})).parts[0]
    src = {tuple(u): None for u in QUAD_UV.tolist()}
    want = {(0, 0): (0, 1), (1, 0): (0, 0.5), (1, 1): (0.5, 0.5), (0, 1): (0.5, 1)}
    # vertices keep their order: compare corner by corner
    for uv_in, uv_out in zip(src, part.uvs):
        np.testing.assert_allclose(uv_out, want[tuple(int(x) for x in uv_in)], atol=1e-6)
    assert part.uvs[:, 0].max() <= 0.5 + 1e-6 and part.uvs[:, 1].min() >= 0.5 - 1e-6
    assert "KHR_texture_transform" in part.material.provenance["texture_transform"]


def test_texture_transform_flip_t_and_texcoord_override(tmp_path):
    """The second spec example (offset [0, 1], scale [1, −1]: v → 1 − v), on TEXCOORD_1 chosen by
    the extension's texCoord over the textureInfo's."""
    uv1 = np.array([[0.1, 0.2], [0.9, 0.2], [0.9, 0.7], [0.1, 0.7]], np.float32)
    tt = {"KHR_texture_transform": {"offset": [0, 1], "scale": [1, -1], "texCoord": 1}}
    part = _load(_textured(tmp_path, {"texCoord": 0, "extensions": tt}, uv1=uv1)).parts[0]
    np.testing.assert_allclose(part.uvs, np.column_stack([uv1[:, 0], 1 - uv1[:, 1]]), atol=1e-6)


def test_second_uv_set(tmp_path):
    uv1 = QUAD_UV * 0.25 + 0.5
    part = _load(_textured(tmp_path, {"texCoord": 1}, uv1=uv1)).parts[0]
    np.testing.assert_allclose(part.uvs, uv1, atol=1e-6)
    assert part.material.provenance["texcoord"] == "TEXCOORD_1"


# --- accessors -----------------------------------------------------------------------------


def test_sparse_accessor(tmp_path):
    """Sparse substitution on a bufferView (vertex 2 lifted) and on zeros (no bufferView)."""
    b = GltfBuilder()
    _quad(b)
    acc = b.doc["accessors"][0]
    idx = b.view(np.array([2], "<u2").tobytes())
    val = b.view(np.array([[1, 3, 0]], "<f4").tobytes())
    acc["sparse"] = {
        "count": 1,
        "indices": {"bufferView": idx, "componentType": USHORT},
        "values": {"bufferView": val},
    }
    m = _load(b.write_gltf(tmp_path / "sparse.gltf"))
    np.testing.assert_allclose(m.bounds, [[0, 0, 0], [1, 3, 0]])
    # a triangle of zeros with two vertices set sparsely: area 0.5 × 2 × 1
    b = GltfBuilder()
    b.mesh(np.zeros((3, 3)), None)
    acc = b.doc["accessors"][0]
    del acc["bufferView"]
    idx = b.view(np.array([1, 2], "u1").tobytes())
    val = b.view(np.array([[2, 0, 0], [0, 1, 0]], "<f4").tobytes())
    acc["sparse"] = {
        "count": 2,
        "indices": {"bufferView": idx, "componentType": UBYTE},
        "values": {"bufferView": val},
    }
    with pytest.warns(PlantWarning, match="no UVs"):
        m = _load(b.write_gltf(tmp_path / "zeros.gltf", data_uri=True))
    p = m.parts[0]
    area = 0.5 * np.linalg.norm(
        np.cross(p.positions[1] - p.positions[0], p.positions[2] - p.positions[0])
    )
    assert area == pytest.approx(1.0)


def test_normalized_integer_accessors(tmp_path):
    """UNSIGNED_BYTE UVs / 255, BYTE normals / 127 with −128 clamped to −1 (spec §3.11)."""
    b = GltfBuilder()
    uv = np.array([[0, 255], [255, 255], [255, 0], [0, 0]], np.uint8)
    nrm = np.array([[0, 0, 127], [0, 0, 127], [0, 0, 127], [0, 0, 127]], np.int8)
    b.mesh(QUAD_POS, QUAD_IDX)
    prim = b.doc["meshes"][0]["primitives"][0]
    prim["attributes"]["TEXCOORD_0"] = b.accessor(uv, UBYTE, normalized=True)
    prim["attributes"]["NORMAL"] = b.accessor(nrm, BYTE, normalized=True)
    part = _load(b.write_glb(tmp_path / "n.glb")).parts[0]
    np.testing.assert_allclose(part.uvs, QUAD_UV, atol=1e-7)
    np.testing.assert_allclose(part.normals, np.tile([0, 0, 1], (4, 1)), atol=1e-6)
    from lumifolia.plants.gltf_data import read_accessor, read_container

    b2 = GltfBuilder()
    b2.accessor(np.array([[-128], [-127], [0], [127]], np.int8), BYTE, normalized=True)
    g = read_container(b2.write_glb(tmp_path / "a.glb"))
    np.testing.assert_allclose(read_accessor(g, 0, "test")[:, 0], [-1, -1, 0, 1])


def test_interleaved_strided_accessors(tmp_path):
    """POSITION and TEXCOORD_0 interleaved in one bufferView with byteStride 20."""
    b = GltfBuilder()
    inter = np.zeros((4, 5), "<f4")
    inter[:, :3] = QUAD_POS
    inter[:, 3:] = QUAD_UV
    view = b.view(inter.tobytes(), stride=20)
    b.doc["accessors"] += [
        {"bufferView": view, "byteOffset": 0, "componentType": FLOAT, "count": 4, "type": "VEC3"},
        {"bufferView": view, "byteOffset": 12, "componentType": FLOAT, "count": 4, "type": "VEC2"},
    ]
    b.doc["accessors"].append(
        {
            "bufferView": b.view(QUAD_IDX.astype("<u2").tobytes()),
            "componentType": USHORT,
            "count": 6,
            "type": "SCALAR",
        }
    )
    b.doc["meshes"].append(
        {"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}
    )
    b.doc["nodes"].append({"mesh": 0})
    b.doc["scenes"][0]["nodes"].append(0)
    part = _load(b.write_glb(tmp_path / "i.glb")).parts[0]
    np.testing.assert_allclose(part.positions, QUAD_POS)
    np.testing.assert_allclose(part.uvs, QUAD_UV)


def test_strips_fans_and_node_transforms(tmp_path):
    """Mode 5 (strip) and 6 (fan) give the same unit square, wound the same way; a TRS node
    (translation, 90° about y, scale 2) moves, turns and scales it."""
    b = GltfBuilder()
    b.mesh(QUAD_POS[[0, 1, 3, 2]], None, uv0=QUAD_UV[[0, 1, 3, 2]], mode=5)
    b.mesh(
        QUAD_POS,
        None,
        uv0=QUAD_UV,
        mode=6,
        translation=[5, 0, 0],
        rotation=[0, np.sin(np.pi / 4), 0, np.cos(np.pi / 4)],
        scale=[2, 2, 2],
    )
    m = _load(b.write_glb(tmp_path / "sf.glb"))
    strip, fan = m.parts
    for p, area, normal in ((strip, 1.0, [0, 0, 1]), (fan, 4.0, [1, 0, 0])):
        e1 = p.positions[p.faces[:, 1]] - p.positions[p.faces[:, 0]]
        e2 = p.positions[p.faces[:, 2]] - p.positions[p.faces[:, 0]]
        cr = np.cross(e1, e2)
        assert 0.5 * np.linalg.norm(cr, axis=1).sum() == pytest.approx(area)
        np.testing.assert_allclose(
            cr / np.linalg.norm(cr, axis=1, keepdims=True), np.tile(normal, (2, 1)), atol=1e-6
        )
    np.testing.assert_allclose(fan.positions.min(axis=0), [5, 0, -2], atol=1e-6)


# --- images --------------------------------------------------------------------------------


@pytest.mark.parametrize("embed", ["bufferView", "data", "file"])
def test_embedded_and_external_images(tmp_path, embed):
    b = GltfBuilder()
    tex = b.image(half_alpha_rgba(), embed=embed, uri="textures/leaf map.png", folder=tmp_path)
    if embed == "file":  # URIs are percent-encoded
        b.doc["images"][0]["uri"] = "textures/leaf%20map.png"
    mi = b.material(
        name="m", alphaMode="MASK", pbrMetallicRoughness={"baseColorTexture": {"index": tex}}
    )
    _quad(b, material=mi)
    m = _load(b.write_gltf(tmp_path / "img.gltf")).parts[0].material
    assert m.color_texture.shape == (16, 16, 4)
    assert (m.color_texture[:, :8, 3] == 1).all() and (m.color_texture[:, 8:, 3] == 0).all()


# --- materials -----------------------------------------------------------------------------


def test_khr_material_extensions_mapping(tmp_path):
    b = GltfBuilder()
    mats = [
        b.material(
            name="dt",
            pbrMetallicRoughness={"baseColorFactor": [0.2, 0.4, 0.1, 1], "roughnessFactor": 0.5},
            extensions={
                "KHR_materials_diffuse_transmission": {
                    "diffuseTransmissionFactor": 0.25,
                    "diffuseTransmissionColorFactor": [0.5, 0.8, 0.2],
                }
            },
        ),
        b.material(
            name="vol",
            pbrMetallicRoughness={"baseColorFactor": [0.5, 0.5, 0.5, 1]},
            extensions={
                "KHR_materials_transmission": {"transmissionFactor": 0.5},
                "KHR_materials_volume": {
                    "thicknessFactor": 0.002,
                    "attenuationDistance": 0.001,
                    "attenuationColor": [0.5, 1.0, 0.8],
                },
            },
        ),
        b.material(
            name="glow",
            emissiveFactor=[1, 0.5, 0],
            extensions={
                "KHR_materials_emissive_strength": {"emissiveStrength": 4},
                "KHR_materials_ior": {"ior": 1.4},
                "KHR_materials_specular": {
                    "specularFactor": 0.5,
                    "specularColorFactor": [1, 1, 0.4],
                },
            },
        ),
    ]
    for i, mi in enumerate(mats):
        b.mesh(QUAD_POS + [2 * i, 0, 0], QUAD_IDX, uv0=QUAD_UV, material=mi)
    dt, vol, glow = (p.material for p in _load(b.write_glb(tmp_path / "k.glb")).parts)
    # the diffuse lobe is shared: reflectance (1 − t) × base, transmittance t × colour
    np.testing.assert_allclose(dt.base_color, np.array([0.2, 0.4, 0.1]) * 0.75, rtol=1e-6)
    np.testing.assert_allclose(dt.transmittance, np.array([0.5, 0.8, 0.2]) * 0.25, rtol=1e-6)
    assert dt.schlick.roughness == pytest.approx(0.5**4)
    assert (dt.base_color + dt.transmittance <= 1).all()  # energy conserved
    # Beer–Lambert: colour × attenuation^(thickness / distance) = base × att²
    np.testing.assert_allclose(vol.translucency_color, 0.5 * np.array([0.25, 1.0, 0.64]), rtol=1e-6)
    assert vol.translucency == 0.5
    f0 = ((1.4 - 1) / 2.4) ** 2
    assert glow.schlick.f0 == pytest.approx(np.mean([f0, f0, 0.4 * f0]) * 0.5)
    assert "[4.0, 2.0, 0.0]" in glow.provenance["emissive"]


# --- bad accessors -------------------------------------------------------------------------


def _bad(tmp_path, patch, name):
    b = GltfBuilder()
    _quad(b)
    patch(b.doc)
    return b.write_glb(tmp_path / name)


@pytest.mark.parametrize(
    "patch,match",
    [
        (
            lambda d: d["accessors"][0].update(count=400),
            r"accessor 0 \(mesh 0 primitive 0 POSITION\):"
            r" 400 elements × stride 12 .* but bufferView 0 has 48",
        ),
        (
            lambda d: d["accessors"][2].update(componentType=5124),
            r"accessor 2 .*unknown "
            r"componentType 5124",
        ),
        (lambda d: d["accessors"][0].update(type="VEC7"), r"accessor 0 .*unknown type 'VEC7'"),
        (lambda d: d["bufferViews"][0].update(byteLength=10**6), r"bufferView 0 .*lies outside"),
        (lambda d: d["meshes"][0]["primitives"][0].update(indices=42), r"refers to accessor 42"),
        (lambda d: d["bufferViews"][0].update(byteStride=4), r"byteStride 4 is less than"),
    ],
)
def test_bad_accessors_name_file_and_accessor(tmp_path, capsys, patch, match):
    p = _bad(tmp_path, patch, "bad.glb")
    with pytest.raises(InputFileError, match=match) as e:
        _load(p)
    assert str(e.value).startswith(str(p))
    assert main(["plant", "info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.glb" in err and "Traceback" not in err


def test_index_past_the_vertex_count(tmp_path):
    b = GltfBuilder()
    b.mesh(QUAD_POS, np.array([0, 1, 2, 0, 2, 9]), uv0=QUAD_UV)
    with pytest.raises(
        InputFileError,
        match=r"accessor 2 \(mesh 0 primitive 0 indices\): index 9 "
        r"is past the vertex count 4",
    ):
        _load(b.write_glb(tmp_path / "i.glb"))


def test_nan_positions(tmp_path):
    b = GltfBuilder()
    pos = QUAD_POS.copy()
    pos[1, 0] = np.nan
    b.mesh(pos, QUAD_IDX, uv0=QUAD_UV)
    with pytest.raises(InputFileError, match=r"nan.glb: accessor 0 .*NaN/Inf"):
        _load(b.write_glb(tmp_path / "nan.glb"))
