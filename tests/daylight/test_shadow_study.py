"""Shadow study: analytic open ground, an opaque box, a real DEM, the CLI's files."""

from __future__ import annotations

import json
from datetime import date, timedelta

import numpy as np
import pytest

from daylight.scenes import HEIDELBERG, write_scene
from lumifolia.cli import main
from lumifolia.daylight.place import make_place
from lumifolia.daylight.shadow_study import shadow_study, study_steps, sun_positions
from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.scene.loader import uniform_sky
from lumifolia.scene.types import PlacedSpecies, Scene
from lumifolia.sky import mapping
from lumifolia.terrain import flat_terrain


@pytest.fixture(scope="module")
def place():
    return make_place(*HEIDELBERG)


def _flat_scene(species=()):
    return Scene(
        "flat", uniform_sky([1.0, 1.0, 1.0], 3), flat_terrain(40.0, 4.0), list(species), {}
    )


def _sun_up_hours(day, hours, place, minutes=1):
    """Time the sun's centre is above the horizon in the window, on a 1-minute grid."""
    mids, w = study_steps(day, hours, timedelta(minutes=minutes), place)
    _, el = sun_positions(mids, place)
    return float(w[el > 0].sum())


@pytest.mark.parametrize(("day", "step"), [(date(2026, 6, 21), 15), (date(2026, 12, 21), 10)])
def test_open_ground_gets_every_hour_the_sun_is_up(place, day, step):
    hours = (3.0, 23.5)
    st = shadow_study(
        _flat_scene(), place, day, hours, timedelta(minutes=step), cell=5.0, progress=False
    )
    truth = _sun_up_hours(day, hours, place)
    assert st.occluders == "terrain" and st.hours.shape == (8, 8)
    np.testing.assert_allclose(st.hours, st.sun_up_hours, atol=1e-5)  # every point: all of it
    assert abs(st.sun_up_hours - truth) <= step / 60.0  # within one step
    # Heidelberg: ≈ 16.3 h of sun on the June solstice, ≈ 8.1 h on the December one
    assert (16.0 < truth < 16.6) if day.month == 6 else (7.8 < truth < 8.4)
    # a window that misses the day: no sun at all
    night = shadow_study(
        _flat_scene(), place, day, (0.0, 2.0), timedelta(minutes=step), cell=10.0, progress=False
    )
    assert night.hours.max() == 0.0 and night.sun_up_hours == 0.0


def _box_model(lo, hi) -> PlantModel:
    """An opaque axis-aligned box (12 triangles, outward normals)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    pos = lo + c * (hi - lo)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([f for a, b, cc, d in quads for f in ((a, b, cc), (a, cc, d))], np.int32)
    normals = pos - (lo + hi) / 2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mat = Material(name="box", kind="other", base_color=np.array([0.5, 0.5, 0.5], np.float32))
    part = MeshPart(
        material=mat,
        positions=pos.astype(np.float32),
        normals=normals.astype(np.float32),
        tangents=np.tile(np.array([1, 0, 0, 1], np.float32), (8, 1)),
        uvs=np.zeros((8, 2), np.float32),
        faces=faces,
    )
    return PlantModel(name="box", parts=[part])


def _slab_hits(o, d, lo, hi):
    """Analytic ray/box test (slabs): does o + t d, t > 0, enter [lo, hi]?"""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    return (tmax >= np.maximum(tmin, 0.0)) & (tmax > 0)


def test_an_opaque_box_shadows_exactly_its_analytic_shadow(place):
    """A 6 m × 6 m roof 1–2 m above the ground, off-centre: per step and point the sun is
    blocked exactly when the ray towards the sun enters the box (slab test); points under
    the roof's middle never see the sun except in the grazing minutes of sunrise/sunset."""
    lo, hi = np.array([-3.0, 1.0, -3.0]), np.array([3.0, 2.0, 3.0])
    box = PlacedSpecies("box", _box_model(lo, hi), np.eye(4, dtype=np.float32)[None])
    day, hours, step = date(2026, 6, 21), (4.0, 23.0), timedelta(minutes=20)
    st = shadow_study(
        _flat_scene([box]), place, day, hours, step, cell=1.0, keep_steps=True, progress=False
    )
    assert st.occluders == "full"
    gx, gz = np.meshgrid(st.x, st.z)
    o = np.stack([gx.ravel(), np.full(gx.size, 0.02), gz.ravel()], 1)
    az, el = sun_positions(st.times, place)
    checked = 0
    for k in np.flatnonzero(el > 0):
        d = mapping.direction_from_azimuth_elevation(np.radians(az[k]), np.radians(el[k]))
        d = np.broadcast_to(d, o.shape)
        # robust points: the same answer for the box grown and shrunk by 2 cm
        grow, shrink = (
            _slab_hits(o, d, lo - 0.02, hi + 0.02),
            _slab_hits(o, d, lo + 0.02, hi - 0.02),
        )
        sure = grow == shrink
        lit = st.lit[k].ravel().astype(np.float32)
        np.testing.assert_array_equal(lit[sure], np.where(grow[sure], 0.0, 1.0))
        checked += int(sure.sum())
    assert checked > 0.95 * o.shape[0] * (el > 0).sum()
    centre = st.hours[np.argmin(np.abs(st.z)), np.argmin(np.abs(st.x))]
    # under the middle (3 m from every edge, roof 1 m up) the sun must be below atan(1/3) ≈ 18°
    # and come in under the edge: only the first/last ~2 h of the day at most
    assert centre < 4.5 and st.hours.max() == pytest.approx(st.sun_up_hours)


def test_december_north_slopes_get_fewer_hours_than_south_slopes(shared_data, tmp_path):
    """The shared Heidelberg DEM (SRTM, 25 m): hills east of the Rhine plain."""
    from lumifolia.scene import load_scene

    path = tmp_path / "hills.toml"
    path.write_text(
        f"""
[scene]
name = "hills"
[sky]
uniform = [1.0, 1.0, 1.0]
[terrain]
file = "{shared_data / "terrain" / "dem_hd.tif"}"
window = [100, 560, 160, 200]
[species.grass]
procedural = "grass"
"""
    )
    scene = load_scene(path)
    from lumifolia.daylight.place import scene_place

    place = scene_place(scene)
    assert place.source == "terrain" and place.timezone == "Europe/Berlin"
    st = shadow_study(
        scene, place, date(2026, 12, 21), (7.0, 18.0), timedelta(minutes=30), progress=False
    )
    t = scene.terrain
    gz, gx = np.gradient(t.heights.astype(np.float64), t.spacing)  # dh/dz (rows), dh/dx (cols)
    col = np.clip(np.round((st.x - t.origin[0]) / t.spacing).astype(int), 0, t.heights.shape[1] - 1)
    row = np.clip(np.round((st.z - t.origin[1]) / t.spacing).astype(int), 0, t.heights.shape[0] - 1)
    dz = gz[np.ix_(row, col)]
    dx = gx[np.ix_(row, col)]
    slope = np.degrees(np.arctan(np.hypot(dx, dz)))
    north = (slope > 12) & (dz > 0) & (np.abs(dz) > 2 * np.abs(dx))  # rises to the south
    south = (slope > 12) & (dz < 0) & (np.abs(dz) > 2 * np.abs(dx))
    assert north.sum() > 50 and south.sum() > 50
    n_h, s_h = st.hours[north].mean(), st.hours[south].mean()
    assert n_h < 0.6 * s_h, (n_h, s_h)
    assert st.hours.max() <= st.sun_up_hours + 1e-6


def test_cli_writes_png_and_georeferenced_geotiff(shared_data, tmp_path, capfd):
    import rasterio
    from PIL import Image

    scene = tmp_path / "hills.toml"
    scene.write_text(
        f"""
[scene]
name = "hills"
[sky]
uniform = [1.0, 1.0, 1.0]
[terrain]
file = "{shared_data / "terrain" / "dem_hd.tif"}"
window = [100, 560, 80, 120]
[species.grass]
procedural = "grass"
"""
    )
    out = tmp_path / "study.png"
    rc = main(
        ["shadows", str(scene), "--date", "2026-12-21", "--hours", "8-17", "--step", "1h",
         "--out", str(out), "--json"]
    )  # fmt: skip
    stdout, err = capfd.readouterr()
    assert rc == 0, err
    r = json.loads(stdout)
    assert r["geotiff"] == str(tmp_path / "study.tif") and r["occluders"] == "terrain"
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 300 and img.std() > 20  # a real picture, not blank
    with rasterio.open(r["geotiff"]) as src:
        hours = src.read(1)
        assert list(hours.shape) == r["grid"]
        assert src.crs.to_epsg() == 32632
        assert src.res == pytest.approx((r["cell_m"], r["cell_m"]))
        # the raster's north-west corner is the DEM window's (row 100, col 560 of dem_hd.tif,
        # 25 m pixels, upper-left 465322.63 E 5482800.39 N) up to half a DEM pixel
        assert src.bounds.left == pytest.approx(465322.63 + 560.5 * 25.0, abs=13.0)
        assert src.bounds.top == pytest.approx(5482800.39 - 100.5 * 25.0, abs=13.0)
    assert float(hours.min()) == pytest.approx(r["min_sun_hours"], abs=1e-3)
    assert float(hours.mean()) == pytest.approx(r["mean_sun_hours"], abs=1e-3)
    assert float(hours.max()) == pytest.approx(r["max_sun_hours"], abs=1e-3)
    assert r["max_sun_hours"] <= r["sun_up_hours"] <= 9.0
    # bad input: one line, exit 2, nothing written
    for extra, words in ((["--hours", "18-8"], "--hours"), (["--step", "0min"], "--step"),
                         (["--date", "21.12.2026"], "--date")):  # fmt: skip
        bad = tmp_path / "bad.png"
        rc = main(["shadows", str(scene), "--date", "2026-12-21", "--out", str(bad), *extra])
        err = capfd.readouterr().err
        assert rc == 2 and words in err.strip().splitlines()[-1] and not bad.exists()


def test_plants_shadow_the_ground_through_the_cli(tmp_path, capfd):
    """Shrubs on flat ground (full geometry, alpha-tested): less sun than open ground, and
    the scene's flat terrain is not georeferenced, so no GeoTIFF."""
    scene = write_scene(tmp_path, "2026-06-21T12:00+02:00")
    rc = main(["shadows", str(scene), "--date", "2026-06-21", "--hours", "6-20", "--step", "1h",
               "--cell", "0.25", "--out", str(tmp_path / "s.png"), "--json"])  # fmt: skip
    stdout, err = capfd.readouterr()
    assert rc == 0, err
    r = json.loads(stdout)
    assert r["geotiff"] is None and r["occluders"] == "full"
    assert r["max_sun_hours"] == pytest.approx(r["sun_up_hours"])
    assert r["min_sun_hours"] < 0.5 * r["sun_up_hours"]  # under a shrub
    assert r["mean_sun_hours"] < r["sun_up_hours"]
    # crown proxies: semi-transparent, so expected hours, between none and full blocking
    rc = main(["shadows", str(scene), "--date", "2026-06-21", "--hours", "6-20", "--step", "1h",
               "--cell", "0.25", "--occluders", "proxy", "--out", str(tmp_path / "p.png"),
               "--json"])  # fmt: skip
    stdout, err = capfd.readouterr()
    assert rc == 0, err
    p = json.loads(stdout)
    assert p["occluders"] == "proxy"
    assert 0.0 < p["min_sun_hours"] < p["sun_up_hours"] and p["mean_sun_hours"] < p["sun_up_hours"]
    rc = main(["shadows", str(scene), "--date", "2026-06-21", "--geotiff", str(tmp_path / "x.tif"),
               "--out", str(tmp_path / "t.png")])  # fmt: skip
    assert rc == 2 and "not georeferenced" in capfd.readouterr().err
