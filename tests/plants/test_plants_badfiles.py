"""Bad input: clear errors naming the file, or documented repairs with warnings; CLI exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lumifolia.cli import main
from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.plants import PlantWarning, build_species, load_plant
from lumifolia.plants.export import export_gltf

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"


def _obj(tmp_path, text, name="m.obj"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _cli_fails(capsys, *args):
    rc = main(["plant", "info", *map(str, args)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "lumifolia: error:" in err and "Traceback" not in err
    return err


def test_missing_file(tmp_path, capsys):
    with pytest.raises(InputFileError, match="not found"):
        load_plant(tmp_path / "nope.obj")
    with pytest.raises(LumifoliaError, match="not a species name"):
        load_plant("nope_nothing")
    assert "nope.glb" in _cli_fails(capsys, tmp_path / "nope.glb")


def test_truncated_obj_mid_line(tmp_path, capsys):
    """Cut mid-line: a warning naming the file and the line; what is complete loads."""
    p = _obj(tmp_path, QUAD + "f 1/1 2/2 3/3 4/4\nv 0.5 0.")
    with pytest.warns(PlantWarning, match=r"m.obj: line 10 is cut off \(vertex needs 3 numbers"):
        m = load_plant(p)
    assert m.n_triangles == 2
    assert main(["plant", "info", str(p), "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["triangles"] == 2 and "line 10" in out.err


def test_corrupt_line_inside_an_obj_is_an_error(tmp_path, capsys):
    """A bad line that is not the last one is corruption, not truncation: an error."""
    p = _obj(tmp_path, QUAD + "v 0.5 0.\nf 1/1 2/2 3/3 4/4\n")
    with pytest.raises(InputFileError, match=r"line 9: vertex needs 3 numbers"):
        load_plant(p)
    assert "m.obj" in _cli_fails(capsys, p)


def test_obj_face_beyond_vertices(tmp_path, capsys):
    p = _obj(tmp_path, QUAD + "f 1/1 2/2 7/3\n")
    with pytest.raises(InputFileError, match="refers to vertex 7 but only 4"):
        load_plant(p)
    _cli_fails(capsys, p)


def test_empty_obj(tmp_path, capsys):
    p = _obj(tmp_path, "# nothing\n")
    with pytest.raises(InputFileError, match="no faces"):
        load_plant(p)
    _cli_fails(capsys, p)


def test_nan_vertices(tmp_path, capsys):
    p = _obj(tmp_path, QUAD.replace("v 1 1 0", "v nan 1 0") + "f 1/1 2/2 3/3 4/4\n")
    with pytest.raises(InputFileError, match="1 vertices have NaN"):
        load_plant(p)
    _cli_fails(capsys, p)


def test_degenerate_triangles_dropped_with_count(tmp_path, capsys):
    p = _obj(tmp_path, QUAD + "f 1/1 2/2 3/3 4/4\nf 1/1 1/2 2/3\nf 2/1 3/2 3/3\n")
    with pytest.warns(PlantWarning, match="dropped 2 degenerate triangles"):
        m = load_plant(p)
    assert m.n_triangles == 2
    assert main(["plant", "info", str(p), "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["triangles"] == 2
    assert "warning: " in out.err and "Traceback" not in out.err


def test_no_uvs_get_planar_projection(tmp_path):
    p = _obj(tmp_path, "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n")
    with pytest.warns(PlantWarning, match="no UVs; using a planar projection"):
        m = load_plant(p, recenter=False)
    uv = m.parts[0].uvs
    assert uv.min() >= 0 and uv.max() <= 1 and np.ptp(uv[:, 0]) == pytest.approx(1.0)
    assert np.isfinite(m.parts[0].tangents).all()


def test_missing_mtl_texture_warns_and_uses_plain_colour(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl Leaves\nKd 1 1 1\nmap_Kd gone.png\n")
    p = _obj(tmp_path, "mtllib m.mtl\nusemtl Leaves\n" + QUAD + "f 1/1 2/2 3/3 4/4\n")
    with pytest.warns(PlantWarning, match="gone.png.*missing"):
        m = load_plant(p)
    mat = m.parts[0].material
    assert mat.kind == "leaf" and mat.color_texture is None
    assert mat.base_color[1] > mat.base_color[0] and mat.base_color.max() < 0.3  # plain green


def test_species_file_with_missing_texture_is_an_error(tmp_path, capsys):
    _obj(tmp_path, QUAD + "usemtl Bark\nf 1/1 2/2 3/3 4/4\n")
    t = tmp_path / "s.toml"
    t.write_text('model = "m.obj"\n[materials.Bark]\ncolor_texture = "no_such.png"\n')
    with pytest.raises(InputFileError, match="no_such.png.*not found"):
        load_plant(t)
    _cli_fails(capsys, t)


@pytest.mark.parametrize(
    "body,match",
    [
        ('model = "m.obj"\nspecies = "grass"\n', "exactly one"),
        ('model = "m.obj"\ncolour = 3\n', "unknown keys"),
        ('model = "m.obj"\n[materials.Nope]\nkind = "leaf"\n', "does not have"),
        ('model = "m.obj"\n[materials.Bark]\nroughness = 7\n', "roughness must be in"),
        ("model = = 3", "not valid TOML"),
    ],
)
def test_bad_species_files(tmp_path, body, match):
    _obj(tmp_path, QUAD + "usemtl Bark\nf 1/1 2/2 3/3 4/4\n")
    t = tmp_path / "s.toml"
    t.write_text(body)
    with pytest.raises(LumifoliaError, match=match):
        load_plant(t)


@pytest.fixture(scope="module")
def grass_glb(tmp_path_factory):
    return export_gltf(build_species("grass"), tmp_path_factory.mktemp("g") / "grass.glb")


def test_truncated_glb(tmp_path, grass_glb, capsys):
    data = grass_glb.read_bytes()
    bad = tmp_path / "cut.glb"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match="truncated GLB"):
        load_plant(bad)
    _cli_fails(capsys, bad)
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"PK\x03\x04 not a glb at all")
    with pytest.raises(InputFileError, match="not a GLB"):
        load_plant(junk)


def test_truncated_gltf_and_missing_buffer(tmp_path, data_root, capsys):
    src = (data_root / "plants/euro_beech/scene.gltf").read_text()
    t = tmp_path / "scene.gltf"
    t.write_text(src[: len(src) // 2])
    with pytest.raises(InputFileError, match="not valid glTF JSON"):
        load_plant(t)
    t.write_text(src)  # scene.bin is not beside it
    with pytest.raises(InputFileError, match="scene.bin not found"):
        load_plant(t)
    _cli_fails(capsys, t)
    (tmp_path / "scene.bin").write_bytes(
        (data_root / "plants/euro_beech/scene.bin").read_bytes()[:1000]
    )
    with pytest.raises(InputFileError, match="truncated buffer"):
        load_plant(t)


def test_bad_options():
    with pytest.raises(LumifoliaError, match="up_axis"):
        load_plant("grass", up_axis="x")
    with pytest.raises(LumifoliaError, match="scale"):
        load_plant("grass", scale=-1)


def test_species_file_for_a_procedural_species(tmp_path):
    t = tmp_path / "tall_grass.toml"
    t.write_text(
        'name = "tall_grass"\nspecies = "grass"\nseed = 2\n[params]\nheight = 0.9\n'
        "[materials.blades]\nroughness = 0.3\ntranslucency = 0.4\n"
    )
    m = load_plant(t)
    assert m.name == "tall_grass" and 0.6 < m.bounds[1, 1] < 1.0
    mat = m.parts[0].material
    assert mat.schlick.roughness == 0.3 and mat.translucency == 0.4
    ref = load_plant("grass", seed=2, height=0.9)
    np.testing.assert_array_equal(m.parts[0].positions, ref.parts[0].positions)
