"""The shipped example landscape (examples/landscape.toml): it loads with the counts, CRS and
extent its generator made, the drape covers it, the sky stands at the DEM's place, and the
generator reproduces the committed files byte for byte."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pyogrio
import pytest
from pyproj import Transformer

from envlight.standins import model_loader
from lumifolia.scene.loader import load_scene, uniform_sky
from lumifolia.scene.raster import LAND_COVER_ALBEDO

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "landscape.toml"


@pytest.fixture(scope="module")
def loaded():
    seen = {}

    def sky_loader(spec):
        seen.update(spec)
        return uniform_sky(1.0)

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the crown check's warning (stand-in models)
        s = load_scene(EXAMPLE, model_loader=model_loader, sky_loader=sky_loader)
    return s, seen


def test_counts_crs_extent(loaded):
    s, _ = loaded
    info = pyogrio.read_info(EXAMPLE.parent / "landscape" / "trees.gpkg", layer="trees")
    assert info["features"] == 2800 and info["crs"] == "EPSG:32632"
    assert s.n_instances == 2800  # every tree lies on the DEM and every species is mapped
    arts = pyogrio.raw.read(EXAMPLE.parent / "landscape" / "trees.gpkg", columns=["art"])[3][0]
    broad = int(np.isin(arts, ["Fagus sylvatica", "Quercus petraea"]).sum())
    counts = {sp.name: sp.count for sp in s.species}
    assert counts == {"broadleaf": broad, "conifer": 2800 - broad}
    t = s.terrain
    assert t.geo.crs == "EPSG:32632" and t.heights.shape == (81, 81) and t.spacing == 25.0
    st = s.meta["survey"][0]
    assert (st["points"], st["placed"], st["outside_dropped"]) == (2800, 2800, 0)
    pos = np.concatenate([sp.positions for sp in s.species])
    x0, x1 = pos[:, 0].min(), pos[:, 0].max()
    assert -1000 <= x0 and x1 <= 1000


def test_drape_covers_with_the_four_classes(loaded):
    s, _ = loaded
    d = s.terrain.meta["drape"]
    assert d["crs"] == "EPSG:25832" and d["covered_fraction"] == 1.0
    assert set(d["classes"]) == {1, 2, 3, 4}
    tex = s.terrain.color_texture.reshape(-1, 3)
    names = ["grass", "soil", "rock", "forest_floor"]
    for name in names:
        share = np.all(np.isclose(tex, LAND_COVER_ALBEDO[name], atol=1e-6), axis=1).mean()
        assert share > 0.03, name
    assert sum(d["classes"].values()) == tex.shape[0]


def test_sky_at_the_dems_location(loaded):
    s, seen = loaded
    lon, lat = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(
        482522.63 + 1012.5, 5468000.39 - 1012.5
    )
    assert seen["location_from_terrain"]
    assert abs(seen["physical"]["latitude"] - lat) < 1e-6
    assert abs(seen["physical"]["longitude"] - lon) < 1e-6
    assert 100 < seen["physical"]["altitude"] < 300


def test_generator_is_reproducible(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "make_landscape", ROOT / "examples" / "make_landscape.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(tmp_path)
    for name in ("landcover.tif", "trees.gpkg"):
        assert (tmp_path / name).read_bytes() == (
            EXAMPLE.parent / "landscape" / name
        ).read_bytes(), name


def test_cli_scene_info_json(capsys):
    """`lumifolia scene info examples/landscape.toml --json` with the real procedural species:
    exactly one JSON object on stdout."""
    import json

    from lumifolia.cli import main

    assert main(["scene", "info", str(EXAMPLE), "--json"]) == 0
    out, err = capsys.readouterr()
    info = json.loads(out)
    assert info["instances"] == 2800
    t = info["terrain"]
    assert t["crs"] == "EPSG:32632" and t["extent_m"] == [-1000.0, 1000.0, -1000.0, 1000.0]
    w, s, e, n = t["map_extent"]
    assert abs(w - 482535.13) < 0.01 and abs(n - 5467987.89) < 0.01 and abs(e - w - 2000) < 1e-6
    assert abs(t["location"]["latitude"] - 49.355) < 0.01
    assert info["survey"][0]["placed"] == 2800 and info["survey"][0]["outside_dropped"] == 0
    assert info["sun"] is not None  # the physical sky at the DEM's place has a sun in June
    assert "Traceback" not in err
