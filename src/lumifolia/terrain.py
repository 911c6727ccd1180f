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
from lumifolia.limits import check_limit
from lumifolia.scene.raster import LAND_COVER_ALBEDO, drape, read_dem
from lumifolia.scene.types import GeoRef, Terrain

DEM_SUFFIXES = (".tif", ".tiff", ".asc")

# Linear diffuse albedos (Rec.709). Green grass ~0.1 overall; dry soil; grey rock.
GRASS_ALBEDO = np.array([0.080, 0.135, 0.045], np.float32)
SOIL_ALBEDO = np.array([0.170, 0.130, 0.090], np.float32)
ROCK_ALBEDO = np.array([0.250, 0.240, 0.225], np.float32)


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def read_heightmap(
    path: str | Path,
    window: tuple[int, int, int, int] | None = None,
    spacing: float | None = None,
    height_scale: float = 1.0,
) -> tuple[np.ndarray, float]:
    """Read a height grid → (heights (rows, cols) float32 metres, spacing metres).

    GeoTIFF (.tif/.tiff) or ASCII grid (.asc), read with rasterio: heights as stored, spacing
    from the geotransform unless given; no-data cells (nodata value or NaN) are an error.
    16-bit PNG: values 0..65535 mapped to 0..``height_scale`` metres (spacing required,
    default 1 m). ``window`` = (row0, col0, rows, cols) crops before anything else.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "heightmap file not found")
    suffix = path.suffix.lower()
    if suffix in DEM_SUFFIXES:
        g = read_dem(path, window=window, spacing=spacing, height_scale=height_scale)
        return g.heights.astype(np.float32), g.spacing
    if suffix == ".png":
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(path) as im:
                w, h = im.size  # from the header: the limit is checked before decoding
                check_limit("terrain_vertices", w * h, str(path))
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
            path, f"unsupported heightmap format {suffix!r} (use .tif, .asc or a 16-bit .png)"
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


def grid_side(size: float, spacing: float, what: str) -> int:
    """Samples along a side of a square grid, checked against the vertex limit first."""
    if not (np.isfinite(size) and np.isfinite(spacing) and size > 0 and spacing > 0):
        raise LumifoliaError(f"{what}: size and spacing must be finite and > 0")
    n = int(round(size / spacing)) + 1
    check_limit("terrain_vertices", float(n) * n, f"{what} of {size:g} m at {spacing:g} m spacing")
    return n


def procedural_heights(
    size: float = 400.0,
    spacing: float = 2.0,
    amplitude: float = 6.0,
    feature_size: float = 120.0,
    octaves: int = 4,
    seed: int = 0,
) -> np.ndarray:
    """Seeded fBm of smooth value noise (gentle hills): an (n, n) grid, n = size/spacing + 1."""
    n = grid_side(size, spacing, "procedural terrain")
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
    *,
    bounds: tuple[float, float, float, float] | None = None,
    bounds_crs: str | None = None,
    resolution: float | None = None,
    fill_nodata: bool = False,
    land_cover: str | Path | None = None,
    legend: dict[int, np.ndarray] | None = None,
    texture_resolution: float | None = None,
    land_cover_classes: dict[int, str] | None = None,
) -> Terrain:
    """Heightmap file (+ optional colour or land-cover raster) → Terrain.

    A georeferenced DEM (GeoTIFF with a CRS) gives a Terrain with ``geo`` set: survey
    points and the sky's location are placed through it. ``bounds`` (west, south, east,
    north; in the DEM's CRS or ``bounds_crs``) or ``window`` (pixels) crop, ``resolution``
    resamples (see :func:`lumifolia.scene.raster.read_dem`). A georeferenced ``color_map``
    or ``land_cover`` (class value → albedo through ``legend``) is reprojected onto the
    terrain's extent whatever its CRS and resolution; a plain image is stretched over it.
    ``land_cover_classes`` (class value → legend name) gives the ground material's class
    weights per vertex (``Terrain.ground_weights``, :func:`lumifolia.ground.landcover.
    vertex_weights`): names it does not know, and uncovered ground, keep the slope's.
    """
    path = Path(path)
    if path.suffix.lower() in DEM_SUFFIXES:
        g = read_dem(
            path,
            window=window,
            bounds=bounds,
            bounds_crs=bounds_crs,
            resolution=resolution,
            spacing=spacing,
            height_scale=height_scale,
            fill_nodata=fill_nodata,
        )
        heights, spacing, crs, first = (
            g.heights.astype(np.float32),
            g.spacing,
            g.crs,
            g.first_center,
        )
    else:
        if bounds is not None or resolution is not None:
            raise InputFileError(path, "bounds and resolution need a georeferenced DEM (.tif)")
        heights, spacing = read_heightmap(
            path, window=window, spacing=spacing, height_scale=height_scale
        )
        crs, first = None, None
    check_limit("terrain_vertices", heights.size, str(path))
    offset = -float(heights.min()) * vertical_exaggeration if zero_base else 0.0
    rows, cols = heights.shape
    if origin is None:
        origin = (-(cols - 1) * spacing / 2.0, -(rows - 1) * spacing / 2.0)
    georef = None
    if crs is not None:
        georef = GeoRef(
            crs=crs,
            map_origin=np.array([first[0] - origin[0], first[1] + origin[1]], np.float64),
            height_offset=offset,
            source=path,
        )
    colors, meta, codes, covered = None, {}, None, None
    if color_map is not None and land_cover is not None:
        raise LumifoliaError(f"{path}: give color_map or land_cover, not both")
    drape_path = color_map if color_map is not None else land_cover
    if drape_path is not None:
        from lumifolia.scene.raster import raster_crs

        if raster_crs(drape_path) is not None and georef is not None:
            colors, covered, meta = drape(
                drape_path,
                crs=crs,
                first_center=first,
                shape=heights.shape,
                spacing=spacing,
                legend=legend if land_cover is not None else None,
                texture_resolution=texture_resolution,
                keep_codes=land_cover is not None,
            )
            codes = meta.pop("codes", None)
            if not covered.all():
                colors = _fill_uncovered(colors, covered, heights * vertical_exaggeration, spacing)
        elif land_cover is not None:
            raise InputFileError(
                drape_path, "a land-cover raster needs a CRS and a georeferenced DEM to be draped"
            )
        else:
            colors = _pow2_image(read_color_map(drape_path))
            meta = {"file": str(drape_path), "stretched": True, "texture": list(colors.shape[:2])}
    t = terrain_from_heights(
        heights,
        spacing,
        origin=origin,
        color_map=colors,
        vertical_exaggeration=vertical_exaggeration,
        height_offset=offset if zero_base else None,
    )
    t.geo = georef
    t.meta["vertical_exaggeration"] = float(vertical_exaggeration)
    if codes is not None:
        from lumifolia.ground.landcover import vertex_weights

        t.ground_weights, cover_stats = vertex_weights(t, codes, covered, land_cover_classes or {})
        meta["ground_classes"] = cover_stats
    if meta:
        t.meta["drape"] = meta
    return t


def _pow2_image(img: np.ndarray) -> np.ndarray:
    """Resize (bilinear, per channel) to power-of-two sides: the renderer's mipmap builder
    halves each level and fails on odd sizes (see scene/raster.py drape)."""
    from PIL import Image

    h, w = img.shape[:2]
    h2, w2 = (1 << max(int(np.ceil(np.log2(max(n, 2)))), 1) for n in (h, w))
    if (h2, w2) == (h, w):
        return img
    chans = [
        np.asarray(Image.fromarray(np.ascontiguousarray(img[..., c]), "F").resize((w2, h2), 2))
        for c in range(img.shape[2])
    ]
    return np.stack(chans, -1).astype(np.float32)


def _fill_uncovered(
    tex: np.ndarray, covered: np.ndarray, heights: np.ndarray, spacing: float
) -> np.ndarray:
    """Texels the drape raster does not cover get the slope/height albedo of the nearest sample."""
    rows, cols = heights.shape
    alb = derived_albedo(heights, grid_normals(heights, spacing)).reshape(rows, cols, 3)
    h, w = covered.shape
    r = np.clip(np.round(np.linspace(0, rows - 1, h)).astype(int), 0, rows - 1)
    c = np.clip(np.round(np.linspace(0, cols - 1, w)).astype(int), 0, cols - 1)
    fallback = alb[r[:, None], c[None, :]]
    return np.where(covered[..., None], tex, fallback).astype(np.float32)


def land_cover_legend(entries: dict) -> dict[int, np.ndarray]:
    """{class value: name or (name, rgb)} → {value: linear RGB}; names from LAND_COVER_ALBEDO."""
    out = {}
    for value, e in entries.items():
        rgb = e[1] if isinstance(e, tuple) else LAND_COVER_ALBEDO[e]
        out[int(value)] = np.asarray(rgb, np.float32)
    return out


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
    n = grid_side(size, spacing, "flat terrain")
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
