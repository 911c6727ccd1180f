"""OBJ/MTL conformance (issue 15 item 1): map_d's alpha channel, d/Tr, map options, names with
spaces, truncated files; on generated Blender-style fixtures."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from lumifolia.cli import main
from lumifolia.errors import InputFileError
from lumifolia.plants import PlantWarning, leaf_area, load_plant
from lumifolia.plants.obj import map_file

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
FACE = "f 1/1/1 2/2/1 3/3/1 4/4/1\n"
N_OPAQUE, N_RED, SIZE = 889, 111, 64  # 889 / 4096 = 21.7 %, 111 / 4096 = 2.7 %


def _maple_png(path):
    """An RGBA leaf texture like a Blender export's: 21.7 % of texels opaque (alpha 255), the
    leaves green, with a few red texels (2.7 %) — so red-as-alpha would keep only those."""
    rgba = np.zeros((SIZE * SIZE, 4), np.uint8)
    rgba[:, 1] = 140
    rgba[:N_OPAQUE, 3] = 255
    rgba[:N_RED, 0] = 255
    Image.fromarray(rgba.reshape(SIZE, SIZE, 4), "RGBA").save(path)


@pytest.fixture
def blender_maple(tmp_path):
    """OBJ + MTL as Blender writes them: the RGBA colour texture named by map_Kd and map_d,
    a file name with a space, options on the map statements."""
    _maple_png(tmp_path / "maple leaf.png")
    (tmp_path / "maple.mtl").write_text(
        "# Blender MTL File: 'maple.blend'\n# Material Count: 1\n\nnewmtl Maple\nNs 250.000000\n"
        "Ka 1.000000 1.000000 1.000000\nKd 0.800000 0.800000 0.800000\n"
        "Ks 0.500000 0.500000 0.500000\nKe 0.0 0.0 0.0\nNi 1.450000\nd 1.000000\nillum 2\n"
        "map_Kd -s 1 1 1 -bm 1.0 maple leaf.png\nmap_d -clamp on maple leaf.png\n"
    )
    obj = tmp_path / "maple.obj"
    obj.write_text(
        "# Blender v2.93 OBJ File\nmtllib maple.mtl\no Leaf\n"
        + QUAD
        + "usemtl Maple\ns off\n"
        + FACE
    )
    return obj


def test_blender_map_d_uses_the_alpha_channel(blender_maple, capsys):
    m = load_plant(blender_maple, recenter=False)
    mat = m.parts[0].material
    assert mat.alpha_mode == "MASK" and mat.kind == "leaf"  # the cut-out makes it a leaf
    alpha = mat.color_texture[..., 3]
    assert (alpha >= mat.alpha_cutoff).mean() == pytest.approx(N_OPAQUE / SIZE**2, abs=1e-9)
    # the colour is the texture's green, not the Kd 0.8 grey
    assert mat.mean_albedo[1] > 5 * mat.mean_albedo[2]
    # the leaf card keeps its leaves (36 samples per triangle on the 14-row opaque band: 1/6);
    # red as alpha would keep ≤ 2.7 %
    assert leaf_area(m, opaque=True) / leaf_area(m) == pytest.approx(1 / 6)
    assert main(["plant", "info", str(blender_maple), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["materials"][0]
    # rasterised over the 64×64 alpha map, the quad covers every texel centre once
    assert info["opaque_fraction"] == pytest.approx(N_OPAQUE / SIZE**2, abs=1e-9)
    assert "alpha mode MASK" in info["kind_reason"]


def test_map_d_without_alpha_uses_the_value(tmp_path):
    """A grey alpha map (no alpha channel): its value is the opacity; half white → half kept."""
    grey = np.zeros((32, 32), np.uint8)
    grey[:, :16] = 255
    Image.fromarray(grey, "L").save(tmp_path / "cut.png")
    _maple_png(tmp_path / "col.png")
    (tmp_path / "m.mtl").write_text("newmtl Foliage\nmap_Kd col.png\nmap_d cut.png\n")
    p = tmp_path / "m.obj"
    p.write_text("mtllib m.mtl\nusemtl Foliage\n" + QUAD + FACE)
    mat = load_plant(p, recenter=False).parts[0].material
    # the 32² alpha map is resampled to the 64² colour map: the left half stays opaque
    a = mat.color_texture[..., 3]
    assert a.shape == (64, 64) and (a >= 0.5).mean() == pytest.approx(0.5)
    assert (a[:, :32] == 1).all() and (a[:, 32:] == 0).all()
    assert mat.provenance["alpha_channel"] == "value"


@pytest.mark.parametrize(
    "stmt,expect",
    [("d 0.4", 0.4), ("Tr 0.25", 0.75), ("Tr 0.9\nd 0.6", 0.6), ("d 0.6\nTr 0.9", 0.6)],
)
def test_d_and_tr_multiply_the_alpha(tmp_path, stmt, expect):
    """d is opacity, Tr = 1 − d; with both, d wins. They scale the texture's alpha."""
    _maple_png(tmp_path / "col.png")
    (tmp_path / "m.mtl").write_text(f"newmtl Leaves\nmap_Kd col.png\n{stmt}\n")
    p = tmp_path / "m.obj"
    p.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    mat = load_plant(p, recenter=False).parts[0].material
    a = mat.color_texture[..., 3].reshape(-1)
    np.testing.assert_allclose(a[:N_OPAQUE], expect, atol=1e-6)
    assert (a[N_OPAQUE:] == 0).all()


@pytest.mark.parametrize(
    "line,name",
    [
        ("map_Kd leaf.png", "leaf.png"),
        ("map_Kd -s 1 1 1 -o 0 0 0 leaf.png", "leaf.png"),
        ("map_Kd -s 2 2 leaf.png", "leaf.png"),
        (
            "map_Kd -blendu on -blendv off -clamp on -bm 0.5 -mm 0 1 -texres 512 my leaf.png",
            "my leaf.png",
        ),
        ("map_Kd -imfchan m textures/a b c.png", "textures/a b c.png"),
        ("map_Kd 2.png", "2.png"),
    ],
)
def test_map_statement_options(line, name):
    assert map_file(line.split()[1:]) == name


def test_truncated_mid_face_warns_with_the_line_and_loads_the_rest(tmp_path, capsys):
    p = tmp_path / "cut.obj"
    p.write_text(QUAD + FACE + "f 1/1/1 3/3/1 4/")  # cut inside the second face
    with pytest.warns(PlantWarning, match=r"cut.obj: line 11"):
        m = load_plant(p, recenter=False)
    assert m.n_triangles == 2
    p.write_text(QUAD + FACE + "f 1/1/1 3/3/1 4")  # cut: a corner shorter than the others
    with pytest.warns(PlantWarning, match=r"line 11 is cut off \(face corners"):
        assert load_plant(p, recenter=False).n_triangles == 2
    assert main(["plant", "info", str(p), "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["triangles"] == 2
    assert "cut.obj: line 11" in out.err and "Traceback" not in out.err


def test_truncated_mtl_warns(tmp_path):
    _maple_png(tmp_path / "col.png")
    (tmp_path / "m.mtl").write_text("newmtl Leaves\nmap_Kd col.png\nKd 0.5 0.")
    p = tmp_path / "m.obj"
    p.write_text("mtllib m.mtl\nusemtl Leaves\n" + QUAD + FACE)
    with pytest.warns(PlantWarning, match=r"m.mtl: line 3 is cut off"):
        mat = load_plant(p, recenter=False).parts[0].material
    assert mat.color_texture is not None


def test_all_degenerate_faces_are_an_error(tmp_path, capsys):
    p = tmp_path / "flat.obj"
    p.write_text(QUAD + "f 1 1 2\nf 3 3 3\n")
    with pytest.raises(InputFileError, match=r"flat.obj: all 2 triangles are degenerate"):
        load_plant(p)
    assert main(["plant", "info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "flat.obj" in err and "Traceback" not in err
