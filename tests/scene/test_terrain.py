"""Terrain: DEM and 16-bit PNG heightmaps, procedural hills, normals, colour, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from lumifolia.errors import InputFileError
from lumifolia.terrain import (
    GRASS_ALBEDO,
    ROCK_ALBEDO,
    load_terrain,
    procedural_terrain,
    read_heightmap,
    slope_degrees,
    terrain_from_heights,
)


def test_dem_has_25m_pixels_and_real_heights(shared_data):
    h, spacing = read_heightmap(shared_data / "terrain" / "dem_hd.tif")
    assert h.shape == (713, 1041)
    assert spacing == 25.0
    assert 30.0 < h.min() < 40.0 and 575.0 < h.max() < 590.0


def test_dem_window_and_exaggeration(shared_data):
    t = load_terrain(
        shared_data / "terrain" / "dem_hd.tif", window=(100, 200, 40, 60), zero_base=False
    )
    h, _ = read_heightmap(shared_data / "terrain" / "dem_hd.tif")
    assert t.heights.shape == (40, 60)
    assert np.allclose(t.heights, h[100:140, 200:260])
    # mesh spacing = real pixel size: neighbouring vertices 25 m apart in x and z
    p = t.positions.reshape(40, 60, 3)
    assert np.allclose(p[0, 1, 0] - p[0, 0, 0], 25.0) and np.allclose(p[1, 0, 2] - p[0, 0, 2], 25.0)
    t2 = load_terrain(
        shared_data / "terrain" / "dem_hd.tif", window=(100, 200, 40, 60), vertical_exaggeration=2.0
    )
    assert np.ptp(t2.heights) == pytest.approx(2.0 * np.ptp(t.heights), rel=1e-5)
    assert t2.heights.min() == pytest.approx(0.0, abs=1e-4)  # zero_base: lowest point at y = 0


def test_png16_heightmap(tmp_path):
    grid = (np.add.outer(np.arange(8), np.arange(10)) * 1000).astype(np.uint16)
    f = tmp_path / "h.png"
    Image.fromarray(grid).save(f)
    h, spacing = read_heightmap(f, spacing=2.0, height_scale=65.535)
    assert spacing == 2.0
    assert np.allclose(h, grid / 1000.0, atol=1e-4)  # 1000 units = 1 m at 65.535 m full scale


def test_tilted_plane_normals_and_slope():
    # h = x·tan(30°): every normal makes 30° with +y, pointing towards -x
    x = np.arange(20) * 1.5
    h = np.tile(x * np.tan(np.radians(30)), (12, 1))
    t = terrain_from_heights(h, 1.5)
    assert np.allclose(np.degrees(np.arccos(t.normals[:, 1])), 30.0, atol=1e-3)
    assert (t.normals[:, 0] < 0).all()
    assert np.allclose(slope_degrees(t, np.array([0.0]), np.array([0.0])), 30.0, atol=1e-3)
    # triangles wind counter-clockwise seen from above: geometric normals agree with vertex normals
    p = t.positions[t.faces]
    ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (ng[:, 1] > 0).all()
    # 30° is past the grass→soil ramp start: albedo is no longer pure grass
    assert not np.allclose(t.albedo, GRASS_ALBEDO)


def test_procedural_terrain_gentle_and_seeded():
    a = procedural_terrain(size=200, spacing=2.0, amplitude=5.0, seed=3)
    b = procedural_terrain(size=200, spacing=2.0, amplitude=5.0, seed=3)
    c = procedural_terrain(size=200, spacing=2.0, amplitude=5.0, seed=4)
    assert np.array_equal(a.heights, b.heights) and not np.array_equal(a.heights, c.heights)
    assert np.abs(a.heights).max() == pytest.approx(5.0, rel=1e-5)
    assert np.degrees(np.arccos(a.normals[:, 1])).max() < 25.0  # gentle hills
    assert np.allclose(np.linalg.norm(a.normals, axis=1), 1.0, atol=1e-5)
    assert a.height_at(np.array([0.0]), np.array([0.0]))[0] == pytest.approx(
        a.heights[50, 50], abs=1e-5
    )
    assert np.isnan(a.height_at(np.array([500.0]), np.array([0.0]))[0])


def test_steep_cliff_is_rock():
    h = np.zeros((10, 10))
    h[:, 5:] = 30.0  # a 30 m step over one 2 m cell: > 80°
    t = terrain_from_heights(h, 2.0)
    steep = np.degrees(np.arccos(t.normals[:, 1])) > 60
    assert np.allclose(t.albedo[steep], ROCK_ALBEDO, atol=1e-6)


def test_bad_heightmaps(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        read_heightmap(tmp_path / "missing.tif")
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"this is not a tiff")
    with pytest.raises(InputFileError, match="GeoTIFF"):
        read_heightmap(bad)
    import tifffile

    arr = np.ones((6, 6), np.float32)
    arr[2, 3] = np.nan
    nan = tmp_path / "nan.tif"
    tifffile.imwrite(nan, arr)
    with pytest.raises(InputFileError, match="NaN"):
        read_heightmap(nan)
    with pytest.raises(InputFileError, match="unsupported"):
        read_heightmap(tmp_path / "x.txt") if (tmp_path / "x.txt").write_text("1") else None
    with pytest.raises(InputFileError, match="window"):
        read_heightmap(nan, window=(0, 0, 10, 10))


def test_stretched_colour_map_power_of_two_and_srgb(tmp_path):
    """A 5×7 sRGB image stretched over a grid: resized to 8×8 (GPU mipmaps halve), decoded to
    linear; west vertices get the west colour, east the east colour."""
    img = np.zeros((5, 7, 3), np.uint8)
    img[:, :3] = (200, 30, 30)
    img[:, 4:] = (30, 30, 200)
    Image.fromarray(img).save(tmp_path / "c.png")
    h = np.zeros((11, 11), np.float32)
    Image.fromarray(h.astype(np.uint16)).save(tmp_path / "h.png")
    t = load_terrain(tmp_path / "h.png", spacing=10.0, color_map=tmp_path / "c.png")
    assert t.color_texture.shape == (8, 8, 3)
    lin = lambda v: ((v / 255 + 0.055) / 1.055) ** 2.4  # noqa: E731
    west = t.albedo[t.positions[:, 0] < -40]
    east = t.albedo[t.positions[:, 0] > 40]
    assert np.allclose(west, [lin(200), lin(30), lin(30)], atol=1e-3)
    assert np.allclose(east, [lin(30), lin(30), lin(200)], atol=1e-3)
