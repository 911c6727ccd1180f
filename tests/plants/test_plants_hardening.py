"""Plant-side hardening (issue 16): confined file references, limits before allocating."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from lumifolia.cli import main
from lumifolia.errors import InputFileError
from lumifolia.limits import LimitError
from lumifolia.plants import build_species, load_plant

from .gltf_build import QUAD_IDX, QUAD_POS, QUAD_UV, GltfBuilder, half_alpha_rgba

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
FACE = "f 1/1 2/2 3/3 4/4\n"


def _one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, err
    return err


@pytest.fixture
def outside(tmp_path):
    """A model folder and a secret file beside it (outside the model's folder)."""
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    Image.fromarray(half_alpha_rgba()).save(tmp_path / "secret.png")
    return model_dir


@pytest.mark.parametrize(
    "ref",
    [
        "../secret.png",
        "ABS",
        "sub/../../secret.png",
        "http://example.com/leaf.png",
        "file:///etc/passwd",
    ],
)
def test_mtl_references_are_confined(outside, capsys, ref):
    ref = str(outside.parent / "secret.png") if ref == "ABS" else ref
    (outside / "m.mtl").write_text(f"newmtl Leaves\nmap_Kd {ref}\n")
    obj = outside / "m.obj"
    obj.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    with pytest.raises(InputFileError, match="outside the model's folder|is a URL") as e:
        load_plant(obj)
    assert str(e.value).startswith(str(outside / "m.mtl")) and ref in str(e.value)
    _one_line_error(capsys, ["plant", "info", str(obj)], "m.mtl", ref)


def test_mtllib_is_confined_and_allowed_roots_opens_it(outside):
    (outside.parent / "shared.mtl").write_text("newmtl Leaves\nmap_Kd secret.png\n")
    obj = outside / "m.obj"
    obj.write_text("mtllib ../shared.mtl\nusemtl Leaves\n" + QUAD + FACE)
    with pytest.raises(InputFileError, match=r"mtllib '../shared.mtl' lies outside"):
        load_plant(obj)
    # the user names the folder: allowed
    m = load_plant(obj, allowed_roots=[outside.parent])
    assert m.parts[0].material.color_texture.shape == (16, 16, 4)
    # the same through a species file key (relative to the species file's folder)
    t = outside / "s.toml"
    t.write_text('model = "m.obj"\nallowed_roots = [".."]\n')
    assert load_plant(t).parts[0].material.color_texture is not None


def test_inside_references_with_dotdot_are_fine(outside):
    (outside / "tex").mkdir()
    Image.fromarray(half_alpha_rgba()).save(outside / "tex" / "leaf.png")
    (outside / "m.mtl").write_text("newmtl Leaves\nmap_Kd tex/../tex/leaf.png\n")
    obj = outside / "m.obj"
    obj.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    assert load_plant(obj).parts[0].material.color_texture is not None


@pytest.mark.parametrize("where", ["image", "buffer"])
def test_gltf_uris_are_confined_and_export_embeds_nothing(outside, capsys, where):
    b = GltfBuilder()
    tex = b.image(half_alpha_rgba(), embed="file", uri="leaf.png", folder=outside)
    mi = b.material(
        name="Leaf", alphaMode="MASK", pbrMetallicRoughness={"baseColorTexture": {"index": tex}}
    )
    b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV, material=mi)
    if where == "buffer":
        path = b.write_gltf(outside / "m.gltf", bin_name="../buf.bin")
        ref = "../buf.bin"
    else:
        b.doc["images"][0]["uri"] = "../secret.png"
        path = b.write_gltf(outside / "m.gltf")
        ref = "../secret.png"
    with pytest.raises(InputFileError, match="outside the model's folder") as e:
        load_plant(path)
    assert str(e.value).startswith(str(path)) and ref in str(e.value)
    out = outside / "exported.glb"
    _one_line_error(capsys, ["plant", "export", str(path), "--out", str(out)], "m.gltf", ref)
    assert not out.exists() and not list(outside.glob("*.tmp*"))


def test_texture_pixels_checked_from_the_header(tmp_path, capsys):
    """A PNG whose header claims 40000 × 40000 (1.6 G pixels, 6.4 GB as RGBA) is refused from
    its header: the limit's name and how to raise it, not a decoder failure or memory."""

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    png = b"\x89PNG\r\n\x1a\n" + chunk(
        b"IHDR", struct.pack(">IIBBBBB", 40000, 40000, 8, 6, 0, 0, 0)
    )
    png += chunk(b"IDAT", zlib.compress(b"\0" * 100)) + chunk(b"IEND", b"")
    (tmp_path / "huge.png").write_bytes(png)
    (tmp_path / "m.mtl").write_text("newmtl Leaves\nmap_Kd huge.png\n")
    obj = tmp_path / "m.obj"
    obj.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    with pytest.raises(
        LimitError,
        match=r"huge.png \(40000×40000\): 1,600,000,000 pixels of one "
        r"texture image is over the limit.*"
        r"LUMIFOLIA_MAX_TEXTURE_PIXELS",
    ):
        load_plant(obj)
    _one_line_error(capsys, ["plant", "info", str(obj)], "huge.png", "TEXTURE_PIXELS")


def test_texture_limit_is_raisable(tmp_path, monkeypatch):
    Image.fromarray(half_alpha_rgba(64)).save(tmp_path / "leaf.png")
    (tmp_path / "m.mtl").write_text("newmtl Leaves\nmap_Kd leaf.png\n")
    obj = tmp_path / "m.obj"
    obj.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    monkeypatch.setenv("LUMIFOLIA_MAX_TEXTURE_PIXELS", "4000")
    with pytest.raises(
        LimitError, match="4,096 pixels of one texture image is over the limit of 4,000"
    ):
        load_plant(obj)
    monkeypatch.setenv("LUMIFOLIA_MAX_TEXTURE_PIXELS", "4096")
    assert load_plant(obj).parts[0].material.color_texture.shape == (64, 64, 4)


def test_triangle_limit(tmp_path, monkeypatch, capsys):
    obj = tmp_path / "m.obj"
    obj.write_text(QUAD + FACE + "f 1/1 2/2 3/3\n")
    monkeypatch.setenv("LUMIFOLIA_MAX_TRIANGLES", "2")
    with pytest.raises(
        LimitError,
        match=r"m.obj: 3 triangles of one plant model is over the "
        r"limit of 2",
    ):
        load_plant(obj)
    b = GltfBuilder()
    b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV)
    b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV)
    glb = b.write_glb(tmp_path / "two.glb")
    with pytest.raises(LimitError, match=r"two.glb: 4 triangles .* over the limit of 2"):
        load_plant(glb)
    _one_line_error(capsys, ["plant", "info", str(glb)], "two.glb", "LUMIFOLIA_MAX_TRIANGLES")


def test_procedural_counts_are_refused_not_capped(tmp_path, capsys):
    with pytest.raises(
        LimitError,
        match=r"grass: params.blades × leaf_density: 100,000,000 grass "
        r"blades of one procedural plant is over the limit",
    ):
        build_species("grass", blades=1e8)
    with pytest.raises(LimitError, match="leaf_density = 1000000.0"):
        build_species("broadleaf", leaf_density=1e6)
    t = tmp_path / "g.toml"
    t.write_text('species = "grass"\n[params]\nblades = 1e8\n')
    _one_line_error(capsys, ["plant", "info", str(t)], "LUMIFOLIA_MAX_BLADES")
    with pytest.raises(Exception, match="not a finite number"):
        build_species("grass", height=float("nan"))
    # within the limit: built as asked, not capped
    assert build_species("grass", blades=300).n_triangles == 300 * 8 * 2


def test_nan_and_inf_vertices_name_the_file(tmp_path, capsys):
    obj = tmp_path / "inf.obj"
    obj.write_text(QUAD.replace("v 1 1 0", "v inf 1 0") + FACE)
    with pytest.raises(InputFileError, match=r"inf.obj: 1 vertices have NaN/Inf"):
        load_plant(obj)
    _one_line_error(capsys, ["plant", "info", str(obj)], "inf.obj")
    assert np.isfinite(load_plant("grass").bounds).all()


def test_zero_area_only_obj_is_an_error(tmp_path, capsys):
    """Colinear corners (distinct, zero area) are kept one by one, but a model of nothing else
    draws nothing: an error naming the file."""
    p = tmp_path / "line.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    with pytest.raises(InputFileError, match=r"line.obj: all 2 triangles are degenerate"):
        load_plant(p)
    _one_line_error(capsys, ["plant", "info", str(p)], "line.obj")


def test_failed_load_prints_only_its_error(tmp_path, capsys):
    """Warnings are held until the model loads: a binary file gives one line, the error."""
    p = tmp_path / "bin.obj"
    p.write_bytes(b"v 0 0 0\n\xff\xfe\x00 garbage\nv 1 \x00 2\nf 1 2 3")
    _one_line_error(capsys, ["plant", "info", str(p)], "bin.obj")


@pytest.mark.parametrize(
    "body,needle",
    [
        ('model = "m.obj"\nscale = nan\n', "scale must be a positive finite number"),
        ('model = "m.obj"\nscale = inf\n', "scale must be a positive finite number"),
        ('model = "m.obj"\nup_axis = "x"\n', "up_axis must be"),
        ('species = "grass"\n[params]\nblades = 1e8\n', "LUMIFOLIA_MAX_BLADES"),
        ('species = "grass"\n[params]\nheight = -1\n', "height must be > 0"),
    ],
)
def test_species_file_errors_name_the_file(tmp_path, capsys, body, needle):
    (tmp_path / "m.obj").write_text(QUAD + FACE)
    t = tmp_path / "s.toml"
    t.write_text(body)
    with pytest.raises(Exception, match=needle) as e:
        load_plant(t)
    assert str(e.value).startswith(str(t))
    _one_line_error(capsys, ["plant", "info", str(t)], "s.toml", needle)
