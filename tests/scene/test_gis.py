"""GIS in: surveyed points in any CRS onto a georeferenced DEM, sizes from heights/crowns,
drapes reprojected from another CRS, the sky located from the terrain. Files are written here."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pyproj import Transformer

from envlight.standins import model_loader
from lumifolia.errors import InputFileError
from lumifolia.scene.loader import load_scene
from lumifolia.scene.survey import SceneWarning, model_size
from lumifolia.terrain import (
    GRASS_ALBEDO,
    ROCK_ALBEDO,
    derived_albedo,
    grid_normals,
    load_terrain,
)
from scene.gis_fixtures import write_geoparquet, write_geotiff, write_points

# A 1 km × 1 km georeferenced DEM in UTM 32N (EPSG:32632): 41 × 41 samples, 25 m pixels,
# a plane rising 0.1 m per metre eastwards (height = 100 + 0.1·(E − W0)).
W0, N0, RES, NPIX = 480000.0, 5470000.0, 25.0, 41


@pytest.fixture()
def dem(tmp_path):
    cols = np.arange(NPIX)
    e_centres = W0 + (cols + 0.5) * RES
    h = np.tile(100.0 + 0.1 * (e_centres - W0), (NPIX, 1)).astype(np.float32)
    return write_geotiff(tmp_path / "dem.tif", h, W0, N0, RES, "EPSG:32632")


SCENE = """[sky]
uniform = [1.0, 1.0, 1.0]

[terrain]
file = "dem.tif"
{terrain_extra}

[species.beech]
procedural = "broadleaf"
params = {{ height = 3.0 }}

[species.pine]
procedural = "conifer"
params = {{ height = 6.0 }}

[[instances.survey]]
file = "{file}"
{survey}
"""


def line_of(path, needle: str) -> int:
    return next(i for i, x in enumerate(path.read_text().splitlines(), 1) if needle in x)


def scene_file(tmp_path, file, survey="", terrain_extra=""):
    f = tmp_path / "scene.toml"
    f.write_text(SCENE.format(file=file, survey=survey, terrain_extra=terrain_extra))
    return f


def utm_points():
    """Five trees inside the DEM and one 2 km east of it (UTM 32N)."""
    e = np.array([480100.0, 480500.0, 480512.5, 480900.0, 480250.0, 482900.0])
    n = np.array([5469900.0, 5469500.0, 5469512.5, 5469100.0, 5469750.0, 5469500.0])
    return e, n


def expected_world(e, n):
    # first sample centre (W0 + 12.5, N0 − 12.5) sits at world (−500, −500)
    return e - (W0 + 12.5) - 500.0, (N0 - 12.5) - n - 500.0


SURVEY = """species_map = { "Fagus sylvatica" = "beech", "Pinus sylvestris" = "pine" }
height_column = "height"
rotation_column = "rot"
"""


def tree_fields():
    return {
        "species": np.array(["Fagus sylvatica", "Pinus sylvestris"] * 3, dtype=object),
        "height": np.array([30.0, 24.0, 15.0, 12.0, 27.0, 20.0]),
        "rot": np.array([0.0, 90.0, 45.0, 180.0, 270.0, 10.0]),
    }


def check_placed(s, e, n, heights):
    """Positions, terrain heights and scales of the 5 in-terrain trees of utm_points()."""
    pos = np.concatenate([sp.positions for sp in s.species])
    scale = np.concatenate(
        [np.linalg.norm(sp.world_from_object[:, :3, 1], axis=1) for sp in s.species]
    )
    order = np.concatenate([np.flatnonzero(np.arange(5) % 2 == k) for k in (0, 1)])  # beech, pine
    ex, ez = expected_world(e[:5], n[:5])
    assert np.allclose(pos[:, 0], ex[order], atol=1e-3)
    assert np.allclose(pos[:, 2], ez[order], atol=1e-3)
    # the plane: height 0.1 per metre east, DEM shifted so its lowest sample is y = 0
    assert np.allclose(pos[:, 1], 0.1 * (e[:5][order] - (W0 + 12.5)), atol=1e-3)
    models = {sp.name: sp.model for sp in s.species}
    mh = {k: model_size(m)[0] for k, m in models.items()}
    names = ["beech" if i % 2 == 0 else "pine" for i in order]
    want = np.array([heights[i] / mh[nm] for i, nm in zip(order, names)])
    assert np.allclose(scale, want, rtol=1e-5)
    # surveyed size: the placed crown top is at the surveyed height
    tops = [(sp.world_from_object[:, 1, 1] * model_size(sp.model)[0]) for sp in s.species]
    assert np.allclose(np.concatenate(tops), heights[:5][order], rtol=1e-5)


def test_geopackage_same_crs(tmp_path, dem):
    e, n = utm_points()
    write_points(tmp_path / "trees.gpkg", e, n, "EPSG:32632", tree_fields(), layer="trees")
    f = scene_file(tmp_path, "trees.gpkg", SURVEY)
    with pytest.warns(SceneWarning, match="1 of 6 points lie off the terrain"):
        s = load_scene(f, model_loader=model_loader)
    check_placed(s, e, n, tree_fields()["height"])
    st = s.meta["survey"][0]
    assert (st["points"], st["placed"], st["outside_dropped"]) == (6, 5, 1)
    assert s.terrain.geo.crs == "EPSG:32632"
    # rotation column: degrees about +y (beech 0 → identity rotation)
    m = s.species[0].world_from_object[0]
    assert np.allclose(m[:3, 0] / np.linalg.norm(m[:3, 0]), [1, 0, 0], atol=1e-6)


@pytest.mark.parametrize("fmt", ["geojson", "shp", "parquet", "csv"])
def test_other_formats_and_crs_are_transformed(tmp_path, dem, fmt):
    e, n = utm_points()
    # the same trees in lon/lat (GeoJSON, CSV) or Web Mercator (Shapefile, GeoParquet)
    target = "EPSG:4326" if fmt in ("geojson", "csv") else "EPSG:3857"
    x, y = Transformer.from_crs("EPSG:32632", target, always_xy=True).transform(e, n)
    fields = tree_fields()
    survey = SURVEY
    if fmt == "geojson":
        write_points(tmp_path / "t.geojson", x, y, target, fields)
    elif fmt == "shp":
        write_points(tmp_path / "t.shp", x, y, target, fields)
    elif fmt == "parquet":
        write_geoparquet(
            tmp_path / "t.parquet", x, y, target, {k: list(v) for k, v in fields.items()}
        )
    else:
        lines = ["lon,lat,species,height,rot"] + [
            f"{float(a)!r},{float(b)!r},{sp},{h},{r}"
            for a, b, sp, h, r in zip(x, y, fields["species"], fields["height"], fields["rot"])
        ]
        (tmp_path / "t.csv").write_text("\n".join(lines) + "\n")
        survey += 'crs = "EPSG:4326"\nx_column = "lon"\ny_column = "lat"\n'
    f = scene_file(tmp_path, f"t.{fmt}", survey)
    with pytest.warns(SceneWarning):
        s = load_scene(f, model_loader=model_loader)
    check_placed(s, e, n, fields["height"])
    assert s.meta["survey"][0]["crs"] in (target, "OGC:CRS84")


def test_outside_error_names_file_and_feature(tmp_path, dem):
    e, n = utm_points()
    write_points(tmp_path / "trees.gpkg", e, n, "EPSG:32632", tree_fields())
    f = scene_file(tmp_path, "trees.gpkg", SURVEY + 'outside = "error"\n')
    with pytest.raises(
        InputFileError, match=r"trees\.gpkg: feature 6: point \(482900\.00.*off the terrain"
    ):
        load_scene(f, model_loader=model_loader)


def test_unmapped_species_and_missing_crs(tmp_path, dem):
    e, n = utm_points()
    fields = tree_fields()
    fields["species"][2] = "Quercus robur"
    write_points(tmp_path / "trees.gpkg", e, n, "EPSG:32632", fields)
    f = scene_file(tmp_path, "trees.gpkg", SURVEY)
    with pytest.raises(InputFileError, match=r"trees\.gpkg: feature 3: species 'Quercus robur'"):
        load_scene(f, model_loader=model_loader)
    f = scene_file(tmp_path, "trees.gpkg", SURVEY + 'unmapped = "drop"\n')
    with pytest.warns(SceneWarning):
        s = load_scene(f, model_loader=model_loader)
    assert s.meta["survey"][0]["unmapped_dropped"] == 1 and s.n_instances == 4
    # a CSV without crs: the scene file's line and field are named
    (tmp_path / "t.csv").write_text("x,y,species\n480100,5469900,beech\n")
    f = scene_file(tmp_path, "t.csv")
    with pytest.raises(
        InputFileError,
        match=rf"scene\.toml: line {line_of(f, '[[instances.survey]]')}: instances\.survey\[0\]: "
        r"t\.csv: no CRS",
    ):
        load_scene(f, model_loader=model_loader)
    # a map target that is not a declared species
    f = scene_file(tmp_path, "trees.gpkg", 'species_map = { "x" = "oak" }\n')
    with pytest.raises(
        InputFileError,
        match=rf"line {line_of(f, 'species_map')}: instances\.survey\[0\]\.species_map\.x",
    ):
        load_scene(f, model_loader=model_loader)


def test_crown_rule(tmp_path, dem):
    """Crown only: scale = crown / model crown; height + crown: the crown is checked (×1.5)."""
    e, n = utm_points()
    m = model_loader({"procedural": "broadleaf", "params": {"height": 3.0}})
    mh, mc = model_size(m)
    fields = {
        "species": np.array(["beech"] * 6, dtype=object),
        "height": np.array([np.nan, 20.0, 20.0, np.nan, np.nan, 5.0]),
        # tree 2 crown fits its height (ratio 1), tree 3's is 3× too wide
        "crown": np.array([8.0, 20.0 / mh * mc, 3 * 20.0 / mh * mc, np.nan, 6.0, 1.0]),
    }
    write_points(tmp_path / "t.gpkg", e, n, "EPSG:32632", fields)
    f = scene_file(tmp_path, "t.gpkg", 'height_column = "height"\ncrown_column = "crown"\n')
    with pytest.warns(SceneWarning, match="1 trees' surveyed crown differs"):
        s = load_scene(f, model_loader=model_loader)
    sc = np.linalg.norm(s.species[0].world_from_object[:, :3, 1], axis=1)
    assert np.allclose(sc, [8.0 / mc, 20.0 / mh, 20.0 / mh, 1.0, 6.0 / mc], rtol=1e-5)
    st = s.meta["survey"][0]
    assert st["crown_mismatch"] == 1 and st["unsized"] == 1


def test_bad_heights_name_the_feature(tmp_path, dem):
    e, n = utm_points()
    fields = tree_fields()
    fields["height"][1] = -3.0
    write_points(tmp_path / "t.gpkg", e, n, "EPSG:32632", fields)
    f = scene_file(tmp_path, "t.gpkg", SURVEY)
    with pytest.raises(InputFileError, match=r"t\.gpkg: feature 2: column height: invalid value"):
        load_scene(f, model_loader=model_loader)


def test_non_point_geometry_refused(tmp_path, dem):
    import pyogrio.raw
    import shapely

    poly = shapely.to_wkb([shapely.box(480100, 5469100, 480200, 5469200)])
    pyogrio.raw.write(
        tmp_path / "p.gpkg",
        geometry=np.asarray(poly, dtype=object),
        field_data=[np.array(["beech"], dtype=object)],
        fields=["species"],
        crs="EPSG:32632",
        geometry_type="Polygon",
    )
    with pytest.raises(InputFileError, match=r"p\.gpkg: feature 1: geometry is a Polygon"):
        load_scene(scene_file(tmp_path, "p.gpkg"), model_loader=model_loader)


def test_survey_needs_georeferenced_terrain(tmp_path):
    (tmp_path / "t.csv").write_text("x,y,species\n1,2,beech\n")
    text = SCENE.format(file="t.csv", survey='crs = "EPSG:32632"', terrain_extra="").replace(
        'file = "dem.tif"', "flat = { size = 100.0, spacing = 10.0 }"
    )
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(
        InputFileError,
        match=rf"s\.toml: line {line_of(tmp_path / 's.toml', '[[instances')}: "
        r"instances\.survey\[0\]: .*georeferenced",
    ):
        load_scene(tmp_path / "s.toml", model_loader=model_loader)


def test_real_dem_points_sit_on_the_dem(tmp_path, shared_data):
    """dem_hd.tif (EPSG:32632, SRTM): a tree at a pixel centre stands at that pixel's height."""
    import rasterio

    dem_path = shared_data / "terrain" / "dem_hd.tif"
    with rasterio.open(dem_path) as src:
        t = src.transform
        rows, cols = [300, 310, 355], [400, 420, 444]
        e = np.array([t.c + (c + 0.5) * t.a for c in cols])
        n = np.array([t.f + (r + 0.5) * t.e for r in rows])
        h_true = np.array([v[0] for v in src.sample(zip(e, n))], np.float64)
    # bounds in lon/lat around the points, the DEM is cut to them
    lon, lat = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(e, n)
    bounds = [
        float(b) for b in (lon.min() - 0.01, lat.min() - 0.01, lon.max() + 0.01, lat.max() + 0.01)
    ]
    (tmp_path / "dem.tif").symlink_to(dem_path)
    write_points(
        tmp_path / "t.geojson",
        lon,
        lat,
        "EPSG:4326",
        {"species": np.array(["beech"] * 3, dtype=object), "height": np.array([20.0, 25, 30])},
    )
    f = scene_file(
        tmp_path,
        "t.geojson",
        'height_column = "height"',
        terrain_extra=f'bounds = {bounds}\nbounds_crs = "EPSG:4326"\norigin = [0.0, 0.0]',
    )
    s = load_scene(f, model_loader=model_loader)
    g = s.terrain.geo
    y = s.species[0].positions[:, 1]
    assert np.allclose(y - g.height_offset, h_true, atol=1e-3)
    x, z = s.species[0].positions[:, 0], s.species[0].positions[:, 2]
    ee, nn = g.to_map(x, z)
    assert np.allclose(ee, e, atol=1e-3) and np.allclose(nn, n, atol=1e-3)
    # origin = [0, 0]: world (0, 0) is the first sample of the cut
    assert s.terrain.heights.shape[0] * s.terrain.heights.shape[1] < 713 * 1041 / 4


def test_land_cover_in_another_crs_is_reprojected(tmp_path, dem):
    """A land-cover raster in Web Mercator: grass west of E = 480500, rock east of it."""
    tr = Transformer.from_crs("EPSG:32632", "EPSG:3857", always_xy=True)
    wx, ny = tr.transform(W0 - 200, N0 + 200)
    ex, sy = tr.transform(W0 + 1300, N0 - 1300)
    res = 10.0
    ncols, nrows = int((ex - wx) / res), int((ny - sy) / res)
    xs = wx + (np.arange(ncols) + 0.5) * res
    split_x, _ = tr.transform(480500.0, N0 - 500)
    cls = np.where(xs[None, :] < split_x, 1, 3).repeat(nrows, 0).astype(np.uint8)
    write_geotiff(tmp_path / "lc.tif", cls, wx, ny, res, "EPSG:3857", nodata=0)
    extra = '[terrain.land_cover]\nfile = "lc.tif"\nlegend = { 1 = "grass", 3 = "rock" }'
    (tmp_path / "t.csv").write_text("x,y,species\n480100,5469900,beech\n")
    s = load_scene(
        scene_file(tmp_path, "t.csv", 'crs = "EPSG:32632"', terrain_extra=extra),
        model_loader=model_loader,
    )
    t = s.terrain
    assert t.meta["drape"]["covered_fraction"] == 1.0
    tex = t.color_texture
    h, w = tex.shape[:2]
    assert h & (h - 1) == 0 and w & (w - 1) == 0  # powers of two (GPU mipmaps)
    # texture spans E 480012.5 … 480987.5: the split at 480500 is at u = 0.5
    u_split = (480500.0 - 480012.5) / 975.0
    cols_grass = np.all(np.isclose(tex, GRASS_ALBEDO, atol=1e-6), axis=(0, 2))
    cols_rock = np.all(np.isclose(tex, ROCK_ALBEDO, atol=1e-6), axis=(0, 2))
    assert cols_grass.sum() + cols_rock.sum() >= w - 2  # at most the boundary column(s) mixed
    first_rock = int(np.argmax(cols_rock)) / w
    assert abs(first_rock - u_split) < 2.0 / w + 1e-9
    # per-vertex albedo follows: west vertices grass, east rock
    xv = t.positions[:, 0]
    assert np.allclose(t.albedo[xv < -50], GRASS_ALBEDO) and np.allclose(
        t.albedo[xv > 50], ROCK_ALBEDO
    )
    # a class missing from the legend is refused naming the file
    (tmp_path / "scene.toml").write_text(
        (tmp_path / "scene.toml").read_text().replace('3 = "rock"', '2 = "soil"')
    )
    with pytest.raises(InputFileError, match=r"lc\.tif: land-cover class\(es\) \[3\]"):
        load_scene(tmp_path / "scene.toml", model_loader=model_loader)


def test_orthophoto_colour_srgb_decoded_and_partial_cover(tmp_path, dem):
    """An RGB uint8 orthophoto in lon/lat covering the west half only: sRGB 128 → 0.2158 linear;
    the uncovered half falls back to the slope/height albedo."""
    lon0, lat0 = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(
        [W0 - 100, W0 + 500], [N0 + 100, N0 - 1100]
    )
    res = 1e-4
    ncols = int((lon0[1] - lon0[0]) / res)
    nrows = int((lat0[0] - lat0[1]) / res)
    img = np.full((3, nrows, ncols), 128, np.uint8)
    write_geotiff(tmp_path / "ortho.tif", img, lon0[0], lat0[0], res, "EPSG:4326")
    t = load_terrain(dem, color_map=tmp_path / "ortho.tif")
    d = t.meta["drape"]
    assert d["encoding"] == "sRGB" and 0.4 < d["covered_fraction"] < 0.6
    lin = ((128 / 255 + 0.055) / 1.055) ** 2.4
    west = t.color_texture[:, : t.color_texture.shape[1] // 3]
    assert np.allclose(west, lin, atol=2e-3)
    # the uncovered east: the slope/height albedo of the last grid column
    alb = derived_albedo(t.heights, grid_normals(t.heights, t.spacing)).reshape(NPIX, NPIX, 3)
    assert np.allclose(t.color_texture[:, -1], alb[0, -1], atol=1e-6)
    assert not np.allclose(alb[0, -1], lin, atol=0.02)


def test_physical_sky_located_from_terrain(tmp_path, dem):
    e, n = utm_points()
    write_points(
        tmp_path / "trees.gpkg",
        e[:2],
        n[:2],
        "EPSG:32632",
        {k: v[:2] for k, v in tree_fields().items()},
    )
    f = scene_file(tmp_path, "trees.gpkg", SURVEY)
    text = f.read_text().replace(
        "uniform = [1.0, 1.0, 1.0]", 'physical = { time = "2026-06-21T12:00:00+02:00" }'
    )
    f.write_text(text)
    seen = {}

    def sky_loader(spec):
        seen.update(spec)
        from lumifolia.scene.loader import uniform_sky

        return uniform_sky(1.0)

    load_scene(f, model_loader=model_loader, sky_loader=sky_loader)
    lon, lat = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(
        W0 + 512.5, N0 - 512.5
    )  # the centre of the grid of sample centres
    assert abs(seen["physical"]["latitude"] - lat) < 1e-9
    assert abs(seen["physical"]["longitude"] - lon) < 1e-9
    assert abs(seen["physical"]["altitude"] - 151.25) < 1e-3  # 100 + 0.1 × 512.5
    assert seen["location_from_terrain"]
    # a flat terrain has no location: the error names the field
    f.write_text(
        text.replace('file = "dem.tif"', "flat = { size = 100.0 }").split("[[instances")[0]
    )
    with pytest.raises(
        InputFileError,
        match=rf"line {line_of(f, 'physical')}: sky\.physical: needs latitude and longitude",
    ):
        load_scene(f, model_loader=model_loader, sky_loader=sky_loader)


def test_shipped_dem_is_georeferenced():
    from lumifolia.scene.default import shipped_scene_path
    from lumifolia.scene.loader import terrain_location

    t = load_terrain(shipped_scene_path("meadow_100k").parent / "terrain" / "heidelberg_2km.tif")
    assert t.geo.crs == "EPSG:32632"
    loc = terrain_location(t)
    assert abs(loc["latitude"] - 49.355) < 0.01 and abs(loc["longitude"] - 8.773) < 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e, n = t.geo.to_map(np.array([-1000.0]), np.array([-1000.0]))
    assert np.allclose([e[0], n[0]], [482522.63 + 12.5, 5468000.39 - 12.5], atol=0.01)


def test_resampled_dem_is_exact_on_a_plane_and_stays_georeferenced(dem):
    """Bilinear resampling of a plane (h = 100 + 0.1·(E − W0)) to 10 m is the plane again."""
    t = load_terrain(dem, resolution=10.0, zero_base=False)
    assert t.spacing == 10.0 and t.heights.shape == (102, 102)  # floor(1025 m / 10 m)
    rows, cols = t.heights.shape
    e, _ = t.geo.to_map(t.positions[:, 0], t.positions[:, 2])
    inner = (e > W0 + 15) & (e < W0 + NPIX * RES - 15)  # away from the edge pixels
    assert np.allclose(t.positions[inner, 1], 100 + 0.1 * (e[inner] - W0), atol=1e-3)
    # sample centres of the new grid: first at W0 + 5 m
    e0, n0 = t.geo.to_map(t.origin[0], t.origin[1])
    assert np.isclose(e0, W0 + 5.0) and np.isclose(n0, N0 - 5.0)


def test_bounds_and_layers_errors(tmp_path, dem):
    with pytest.raises(InputFileError, match=r"dem\.tif: bounds .* do not overlap the DEM"):
        load_terrain(dem, bounds=(0.0, 0.0, 10.0, 10.0))
    t = load_terrain(dem, bounds=(W0 + 100, N0 - 600, W0 + 600, N0 - 100))
    assert t.heights.shape == (20, 20)  # whole 25 m pixels: 500 m / 25
    e, n = utm_points()
    g = write_points(tmp_path / "two.gpkg", e, n, "EPSG:32632", tree_fields(), layer="a")
    write_points(
        g, e[:2], n[:2], "EPSG:32632", {k: v[:2] for k, v in tree_fields().items()}, layer="b"
    )
    f = scene_file(tmp_path, "two.gpkg", SURVEY)
    with pytest.raises(
        InputFileError, match=r"two\.gpkg: holds 2 layers \(a, b\): name one with layer"
    ):
        load_scene(f, model_loader=model_loader)
    s = load_scene(
        scene_file(tmp_path, "two.gpkg", SURVEY + 'layer = "b"\n'), model_loader=model_loader
    )
    assert s.n_instances == 2


def test_scene_crs_overrides_a_wrong_file_crs(tmp_path, dem):
    """A file labelled EPSG:3857 that really holds UTM coordinates: crs = "EPSG:32632" wins."""
    e, n = utm_points()
    write_points(tmp_path / "t.gpkg", e, n, "EPSG:3857", tree_fields())
    f = scene_file(tmp_path, "t.gpkg", SURVEY)
    with pytest.warns(SceneWarning, match="6 of 6 points lie off the terrain"):
        assert load_scene(f, model_loader=model_loader).n_instances == 0
    f = scene_file(tmp_path, "t.gpkg", SURVEY + 'crs = "EPSG:32632"\n')
    with pytest.warns(SceneWarning):
        s = load_scene(f, model_loader=model_loader)
    check_placed(s, e, n, tree_fields()["height"])
    f = scene_file(tmp_path, "t.gpkg", SURVEY + 'crs = "EPSG:99999999"\n')
    with pytest.raises(InputFileError, match=r"instances\.survey\[0\]\.crs: unknown CRS"):
        load_scene(f, model_loader=model_loader)
