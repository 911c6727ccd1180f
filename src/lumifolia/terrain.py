"""Terrain: height grids (16-bit PNG, GeoTIFF DEM, procedural fBm) → a lit triangle mesh.

The grid's row index runs along +z (south), its column index along +x (east), so
``heights[r, c]`` is the height at world (origin_x + c·spacing, origin_z + r·spacing).
GeoTIFF rows run north → south, which is +z: the image is used as it is.

Colour: either an image stretched over the grid (sRGB decoded to linear), or
derived from slope and height — grass on gentle slopes, soil where it gets steeper,
rock on cliffs — with measured-ish linear albedos (grass ≈0.10–0.15, soil ≈0.18, rock ≈0.25).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.scene.types import Terrain

# Linear diffuse albedos (Rec.709). Green grass ~0.1 overall; dry soil; grey rock.
GRASS_ALBEDO = np.array([0.080, 0.135, 0.045], np.float32)
SOIL_ALBEDO = np.array([0.170, 0.130, 0.090], np.float32)
ROCK_ALBEDO = np.array([0.250, 0.240, 0.225], np.float32)
MODEL_PIXEL_SCALE_TAG = 33550
GDAL_NODATA_TAG = 42113


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def read_heightmap(
    path: str | Path,
    window: tuple[int, int, int, int] | None = None,
    spacing: float | None = None,
    height_scale: float = 1.0,
) -> tuple[np.ndarray, float]:
    """Read a height grid → (heights (rows, cols) float32 metres, spacing metres).

    GeoTIFF (.tif/.tiff): heights as stored, spacing from ModelPixelScaleTag unless given;
    no-data cells (GDAL_NODATA tag or NaN) are an error. 16-bit PNG: values 0..65535 mapped
    to 0..``height_scale`` metres (spacing required, default 1 m). ``window`` = (row0, col0,
    rows, cols) crops before anything else.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "heightmap file not found")
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        import logging

        import tifffile

        # tifffile logs a warning for GDAL_NODATA values outside float32 (this DEM's -3.4e38)
        logging.getLogger("tifffile").setLevel(logging.ERROR)
        try:
            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                data = page.asarray()
                tags = page.tags
                if spacing is None and MODEL_PIXEL_SCALE_TAG in tags:
                    sx, sy = tags[MODEL_PIXEL_SCALE_TAG].value[:2]
                    if abs(sx - sy) > 1e-6 * max(abs(sx), 1.0):
                        raise InputFileError(
                            path, f"non-square pixels ({sx} × {sy}) are not supported"
                        )
                    spacing = float(sx)
                nodata = None
                if GDAL_NODATA_TAG in tags:
                    try:
                        nodata = float(str(tags[GDAL_NODATA_TAG].value).strip("\x00 "))
                    except ValueError:
                        nodata = None
        except InputFileError:
            raise
        except Exception as exc:  # tifffile raises many kinds on broken files
            raise InputFileError(path, f"not a readable GeoTIFF ({exc})") from exc
        heights = np.asarray(data, dtype=np.float64)
        if heights.ndim == 3:
            heights = heights[..., 0]
        if nodata is not None:
            heights = np.where(heights == nodata, np.nan, heights)
        heights = heights * height_scale
    elif suffix == ".png":
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(path) as im:
                im.load()
                arr = np.asarray(im)
        except (UnidentifiedImageError, OSError) as exc:
            raise InputFileError(path, f"not a readable PNG ({exc})") from exc
        if arr.ndim == 3:
            arr = arr[..., 0]
        peak = 65535.0 if arr.dtype == np.uint16 or arr.max() > 255 else 255.0
        heights = arr.astype(np.float64) / peak * height_scale
    else:
        raise InputFileError(
            path, f"unsupported heightmap format {suffix!r} (use .tif or a 16-bit .png)"
        )
    if heights.ndim != 2:
        raise InputFileError(
            path, f"heightmap must be a single-band grid, got shape {heights.shape}"
        )
    if window is not None:
        r0, c0, nr, nc = (int(v) for v in window)
        if (
            r0 < 0
            or c0 < 0
            or nr < 2
            or nc < 2
            or r0 + nr > heights.shape[0]
            or c0 + nc > heights.shape[1]
        ):
            raise InputFileError(
                path, f"window {list(window)} does not fit the {heights.shape} grid"
            )
        heights = heights[r0 : r0 + nr, c0 : c0 + nc]
    if heights.shape[0] < 2 or heights.shape[1] < 2:
        raise InputFileError(path, f"heightmap too small ({heights.shape})")
    bad = ~np.isfinite(heights)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputFileError(
            path, f"{int(bad.sum())} no-data/NaN height cells (first at row {r}, col {c})"
        )
    spacing = 1.0 if spacing is None else float(spacing)
    if not (spacing > 0 and np.isfinite(spacing)):
        raise InputFileError(path, f"invalid pixel spacing {spacing}")
    return heights.astype(np.float32), spacing


def procedural_heights(
    size: float = 400.0,
    spacing: float = 2.0,
    amplitude: float = 6.0,
    feature_size: float = 120.0,
    octaves: int = 4,
    seed: int = 0,
) -> np.ndarray:
    """Seeded fBm of smooth value noise (gentle hills): an (n, n) grid, n = size/spacing + 1."""
    n = int(round(size / spacing)) + 1
    rng = np.random.default_rng(seed)
    coords = np.arange(n) * spacing
    out = np.zeros((n, n))
    amp, freq, total = 1.0, 1.0 / feature_size, 0.0
    for _ in range(octaves):
        cells = int(np.ceil(size * freq)) + 2
        lattice = rng.standard_normal((cells + 1, cells + 1))
        f = coords * freq
        i0 = np.floor(f).astype(int)
        t = f - i0
        t = t * t * (3 - 2 * t)  # smoothstep: C¹ hills, no creases
        a = lattice[np.ix_(i0, i0)]
        b = lattice[np.ix_(i0, i0 + 1)]
        c = lattice[np.ix_(i0 + 1, i0)]
        d = lattice[np.ix_(i0 + 1, i0 + 1)]
        tz, tx = t[:, None], t[None, :]
        out += amp * ((a * (1 - tx) + b * tx) * (1 - tz) + (c * (1 - tx) + d * tx) * tz)
        total += amp
        amp *= 0.5
        freq *= 2.0
    out = out / total
    out -= out.mean()
    peak = np.abs(out).max()
    return (out / max(peak, 1e-9) * amplitude).astype(np.float32)


def grid_normals(heights: np.ndarray, spacing: float) -> np.ndarray:
    """Unit normals of a height grid by central differences, (rows·cols, 3) float32."""
    h = heights.astype(np.float64)
    dz, dx = np.gradient(h, spacing)
    n = np.stack([-dx, np.ones_like(h), -dz], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return n.reshape(-1, 3).astype(np.float32)


def derived_albedo(heights: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Albedo from slope and height: grass → soil (20–35°) → rock (> 40°); rock on the top 10 %."""
    slope = np.degrees(np.arccos(np.clip(normals[:, 1], -1, 1)))
    h = heights.reshape(-1).astype(np.float64)
    span = max(float(h.max() - h.min()), 1e-6)
    rel = (h - h.min()) / span
    soil = np.clip((slope - 20.0) / 15.0, 0, 1)
    rock = np.clip((slope - 35.0) / 10.0, 0, 1)
    rock = np.maximum(rock, np.clip((rel - 0.9) / 0.1, 0, 1) * 0.6) if span > 50 else rock
    col = GRASS_ALBEDO * (1 - soil)[:, None] + SOIL_ALBEDO * soil[:, None]
    col = col * (1 - rock)[:, None] + ROCK_ALBEDO * rock[:, None]
    return col.astype(np.float32)


def read_color_map(path: str | Path) -> np.ndarray:
    """An sRGB image (PNG/JPEG) → linear (H, W, 3) float32."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "colour map file not found")
    try:
        with Image.open(path) as im:
            arr = np.asarray(im.convert("RGB"), dtype=np.float32) / 255.0
    except (UnidentifiedImageError, OSError) as exc:
        raise InputFileError(path, f"not a readable image ({exc})") from exc
    return _srgb_to_linear(arr)


def terrain_from_heights(
    heights: np.ndarray,
    spacing: float,
    origin: tuple[float, float] | None = None,
    color_map: np.ndarray | None = None,
    vertical_exaggeration: float = 1.0,
    height_offset: float | None = None,
) -> Terrain:
    """Mesh a height grid: two triangles per cell, counter-clockwise seen from above (normals +y).

    ``origin`` defaults to centring the grid on x = z = 0. Heights are multiplied by
    ``vertical_exaggeration`` and shifted by ``height_offset`` (default: minimum → 0 for
    DEMs, so the scene sits near y = 0 whatever the absolute altitude).
    """
    h = np.asarray(heights, np.float64)
    if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
        raise LumifoliaError(f"terrain heights must be a 2-D grid of at least 2×2, got {h.shape}")
    if not np.isfinite(h).all():
        raise LumifoliaError("terrain heights contain NaN/Inf")
    rows, cols = h.shape
    h = h * vertical_exaggeration
    if height_offset is not None:
        h = h + height_offset
    if origin is None:
        origin = (-(cols - 1) * spacing / 2.0, -(rows - 1) * spacing / 2.0)
    ox, oz = float(origin[0]), float(origin[1])
    xs = ox + np.arange(cols) * spacing
    zs = oz + np.arange(rows) * spacing
    xx, zz = np.meshgrid(xs, zs)
    positions = np.stack([xx, h, zz], axis=-1).reshape(-1, 3).astype(np.float32)
    normals = grid_normals(h.astype(np.float32), spacing)
    idx = np.arange(rows * cols).reshape(rows, cols)
    a = idx[:-1, :-1].ravel()
    b = idx[:-1, 1:].ravel()
    c = idx[1:, :-1].ravel()
    d = idx[1:, 1:].ravel()
    # Seen from +y (x right, z down the screen) (a, c, b) turns counter-clockwise: normal +y.
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)]).astype(np.int32)
    uvs = np.stack(
        [(xx - ox) / max((cols - 1) * spacing, 1e-9), (zz - oz) / max((rows - 1) * spacing, 1e-9)],
        -1,
    )
    uvs = uvs.reshape(-1, 2).astype(np.float32)
    if color_map is not None:
        cm = np.asarray(color_map, np.float32)
        hh, ww = cm.shape[:2]
        px = np.clip((uvs[:, 0] * (ww - 1)).round().astype(int), 0, ww - 1)
        py = np.clip((uvs[:, 1] * (hh - 1)).round().astype(int), 0, hh - 1)
        albedo = cm[py, px, :3].astype(np.float32)
    else:
        albedo = derived_albedo(h, normals)
    return Terrain(
        positions=positions,
        normals=normals,
        faces=faces,
        albedo=albedo,
        heights=h.astype(np.float32),
        origin=np.array([ox, oz], np.float64),
        spacing=float(spacing),
        uvs=uvs,
        color_texture=None if color_map is None else np.asarray(color_map, np.float32)[..., :3],
    )


def load_terrain(
    path: str | Path,
    window: tuple[int, int, int, int] | None = None,
    spacing: float | None = None,
    height_scale: float = 1.0,
    vertical_exaggeration: float = 1.0,
    color_map: str | Path | None = None,
    origin: tuple[float, float] | None = None,
    zero_base: bool = True,
) -> Terrain:
    """Heightmap file (+ optional colour image) → Terrain (see :func:`read_heightmap`)."""
    heights, spacing = read_heightmap(
        path, window=window, spacing=spacing, height_scale=height_scale
    )
    colors = read_color_map(color_map) if color_map is not None else None
    offset = -float(heights.min()) * vertical_exaggeration if zero_base else None
    return terrain_from_heights(
        heights,
        spacing,
        origin=origin,
        color_map=colors,
        vertical_exaggeration=vertical_exaggeration,
        height_offset=offset,
    )


def procedural_terrain(
    size: float = 400.0,
    spacing: float = 2.0,
    amplitude: float = 6.0,
    feature_size: float = 120.0,
    octaves: int = 4,
    seed: int = 0,
) -> Terrain:
    """Gentle seeded fBm hills centred on the origin (the default meadow's ground)."""
    h = procedural_heights(size, spacing, amplitude, feature_size, octaves, seed)
    return terrain_from_heights(h, spacing)


def flat_terrain(
    size: float = 100.0, spacing: float = 10.0, albedo: float | np.ndarray = 0.2
) -> Terrain:
    """A flat square at y = 0 with uniform albedo (tests, analytic cases)."""
    n = int(round(size / spacing)) + 1
    t = terrain_from_heights(np.zeros((n, n), np.float32), spacing)
    t.albedo[:] = np.broadcast_to(np.asarray(albedo, np.float32), (3,))
    return t


def slope_degrees(terrain: Terrain, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Terrain slope (degrees from horizontal) at world (x, z), from the grid gradient."""
    dz, dx = np.gradient(terrain.heights.astype(np.float64), terrain.spacing)
    rows, cols = terrain.heights.shape
    c = np.clip(
        np.round((np.asarray(x) - terrain.origin[0]) / terrain.spacing).astype(int), 0, cols - 1
    )
    r = np.clip(
        np.round((np.asarray(z) - terrain.origin[1]) / terrain.spacing).astype(int), 0, rows - 1
    )
    g = np.hypot(dx[r, c], dz[r, c])
    return np.degrees(np.arctan(g))


def terrain_extent(terrain: Terrain) -> tuple[float, float, float, float]:
    """(x_min, x_max, z_min, z_max) of the grid."""
    rows, cols = terrain.heights.shape
    x0, z0 = float(terrain.origin[0]), float(terrain.origin[1])
    return x0, x0 + (cols - 1) * terrain.spacing, z0, z0 + (rows - 1) * terrain.spacing
