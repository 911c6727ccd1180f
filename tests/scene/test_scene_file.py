"""Scene files: loading, relative paths, errors naming the field and the line (CLI exit 2)."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import model_loader
from lumifolia.cli import main
from lumifolia.errors import InputFileError
from lumifolia.scene.default import shipped_scene_path
from lumifolia.scene.loader import load_scene

GOOD = """[scene]
name = "t"

[sky]
uniform = [1.0, 0.9, 0.8]

[terrain]
flat = { size = 100.0, spacing = 10.0, albedo = 0.25 }

[species.oak]
procedural = "broadleaf"
params = { height = 6.0 }

[instances]
table = "inst.csv"

[[instances.generate]]
species = "oak"
count = 5
spacing = 8.0
seed = 3

[cameras.walk]
eye = [0.0, 30.0]
eye_height = 1.7
target = [0.0, 2.0, 0.0]
"""


def write(
    tmp_path, text=GOOD, csv="species,x,z,rotation,scale\noak,1.0,2.0,90,1.5\noak,-10,5,0,1\n"
):
    (tmp_path / "inst.csv").write_text(csv)
    f = tmp_path / "scene.toml"
    f.write_text(text)
    return f


def line_of(text: str, needle: str) -> int:
    return next(i for i, l in enumerate(text.splitlines(), 1) if needle in l)


def test_good_scene(tmp_path):
    s = load_scene(write(tmp_path), model_loader=model_loader)
    oak = s.species[0]
    assert oak.count == 7  # 2 from the table + 5 generated
    m = oak.world_from_object[0]
    assert np.allclose(m[:3, 3], [1.0, 0.0, 2.0], atol=1e-6)  # y from the flat terrain
    assert np.allclose(np.linalg.norm(m[:3, 0]), 1.5, atol=1e-6)
    assert np.allclose(
        m[:3, 0] / 1.5, [0.0, 0.0, -1.0], atol=1e-6
    )  # rotation 90° about +y (degrees)
    cam = s.cameras["walk"]
    assert cam.eye[1] == pytest.approx(1.7) and cam.eye_height == 1.7
    assert np.allclose(s.terrain.albedo, 0.25)
    assert np.allclose(s.sky.sh[0], np.array([1.0, 0.9, 0.8]) * 2 * np.sqrt(np.pi), rtol=1e-5)


def test_shipped_grove_loads_with_relative_table():
    s = load_scene(shipped_scene_path("grove"), model_loader=model_loader)
    assert {p.name: p.count for p in s.species} == {"shrub": 49, "grass": 20}
    assert s.sky.sun is not None and "main" in s.cameras


@pytest.mark.parametrize(
    "change, needle, message",
    [
        (
            lambda t: t.replace('name = "t"', 'name = "t"\ncolour = 3'),
            "colour = 3",
            "scene.colour: unknown key",
        ),
        (
            lambda t: t.replace("count = 5", "count = 5.5"),
            "count = 5.5",
            "count: expected an integer",
        ),
        (
            lambda t: t.replace("spacing = 8.0", 'spacing = "far"'),
            'spacing = "far"',
            "spacing: expected a number",
        ),
        (
            lambda t: t.replace('table = "inst.csv"', 'table = "nope.csv"'),
            "nope.csv",
            "file not found",
        ),
        (
            lambda t: t.replace('species = "oak"', 'species = "elm"'),
            'species = "elm"',
            "unknown species 'elm'",
        ),
        (
            lambda t: t.replace("flat = { size = 100.0,", "flat = { size = 100.0, bumpy = 1,"),
            "bumpy",
            "terrain.flat.bumpy",
        ),
        (
            lambda t: t.replace("[sky]\nuniform", '[sky]\nfile = "sky.hdr"\nuniform'),
            'file = "sky.hdr"',
            "sky: give exactly one",
        ),
        (
            lambda t: t.replace("eye = [0.0, 30.0]", "eye = [0.0, 300.0]"),
            "eye = [0.0, 300.0]",
            "off the terrain",
        ),
    ],
)
def test_bad_fields_name_field_and_line(tmp_path, change, needle, message):
    text = change(GOOD)
    f = write(tmp_path, text)
    with pytest.raises(InputFileError) as err:
        load_scene(f, model_loader=model_loader)
    msg = str(err.value)
    assert message in msg
    line = line_of(text, needle)
    if "sky: give" in message:
        line = line_of(text, "[sky]")
    assert f"line {line}:" in msg, msg
    assert str(f) in msg


def test_table_rows_off_terrain_and_unknown_species(tmp_path):
    f = write(tmp_path, csv="species,x,z\noak,1,2\noak,500,0\n")
    with pytest.raises(
        InputFileError, match=r"inst\.csv: line 3: instance at x=500, z=0 is off the terrain"
    ):
        load_scene(f, model_loader=model_loader)
    f = write(tmp_path, csv="species,x,z\noak,1,2\nbirch,3,4\n")
    with pytest.raises(InputFileError, match=r"inst\.csv: line 3: unknown species 'birch'"):
        load_scene(f, model_loader=model_loader)
    f = write(tmp_path, csv="species,x,z,height\noak,1,2,3\n")
    with pytest.raises(InputFileError, match="unknown column"):
        load_scene(f, model_loader=model_loader)
    f = write(tmp_path, csv="species,x,z\noak,1,abc\n")
    with pytest.raises(InputFileError, match="line 2: column z: not a number"):
        load_scene(f, model_loader=model_loader)


def test_generated_region_off_terrain(tmp_path):
    text = GOOD.replace("seed = 3", "seed = 3\nrect = [0.0, 80.0, 0.0, 10.0]")
    with pytest.raises(
        InputFileError, match=r"line \d+: instances\.generate\[0\]\.rect: .*off the terrain"
    ):
        load_scene(write(tmp_path, text), model_loader=model_loader)


def test_cli_exits_2_on_bad_scene(tmp_path, capsys):
    f = write(tmp_path, GOOD.replace("[terrain]", "[terrain]\nslope = 3"))
    assert main(["scene", "info", str(f)]) == 2
    err = capsys.readouterr().err
    assert "terrain.slope: unknown key" in err and "line 8" in err and "Traceback" not in err
    assert main(["scene", "stats", str(tmp_path / "missing.toml"), "--json"]) == 2
    assert "scene file not found" in capsys.readouterr().err
    bad = tmp_path / "broken.toml"
    bad.write_text("[sky\nuniform = 1")
    assert main(["scene", "info", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name, expected", [("meadow", (2400, 3200)), ("meadow_100k", (100_000, 100_000))]
)
def test_shipped_scenes_validate(name, expected):
    """The shipped scene files parse and place what their docs say (stand-in plants and sky)."""
    from lumifolia.scene.loader import uniform_sky

    s = load_scene(
        shipped_scene_path(name),
        model_loader=model_loader,
        sky_loader=lambda spec: uniform_sky(1.0),
    )
    assert expected[0] <= s.n_instances <= expected[1]
    assert "main" in s.cameras and s.terrain is not None
    if name == "meadow":  # about 100 plants within 35 m of the origin, thousands beyond
        pos = np.concatenate([p.positions for p in s.species])
        near = (np.hypot(pos[:, 0], pos[:, 2]) < 35).sum()
        assert 80 <= near <= 130
    else:
        assert s.terrain.spacing == 25.0 and s.terrain.heights.shape == (25, 25)


PHYSICAL = 'physical = { latitude = 52.4, longitude = 13.0, time = "2026-06-21T12:00:00+02:00"'


def test_physical_sky_model_key(tmp_path):
    """[sky] physical.model picks the sky model; Preetham and Hosek–Wilkie differ, both load."""
    sh0 = {}
    for model in ("preetham", "hosek"):
        text = GOOD.replace("uniform = [1.0, 0.9, 0.8]", PHYSICAL + f', model = "{model}" }}')
        s = load_scene(write(tmp_path, text), model_loader=model_loader)
        assert s.sky.sun is not None and s.sky.sun.direction[1] > 0.8  # noon in June, Berlin
        sh0[model] = np.asarray(s.sky.sh)[0]
    assert not np.allclose(sh0["preetham"], sh0["hosek"], rtol=0.02)


def test_physical_sky_unknown_model_names_field(tmp_path):
    text = GOOD.replace("uniform = [1.0, 0.9, 0.8]", PHYSICAL + ', model = "cie" }')
    f = write(tmp_path, text)
    with pytest.raises(InputFileError) as err:
        load_scene(f, model_loader=model_loader)
    assert "sky.physical.model" in str(err.value) and "hosek" in str(err.value)
    assert str(f) in str(err.value)
