"""Georeferenced rasters through rasterio: DEM grids and colour / land-cover drapes.

rasterio (GDAL) does the geotransform, CRS, nodata, windows by map coordinates and
resampling/reprojection (``rasterio.warp.reproject`` reads only the source blocks it needs,
so a large orthophoto is never read whole). This module turns its errors into
``InputFileError`` naming the file, and checks sizes against ``lumifolia.limits`` before
anything is allocated.

Grid convention (as in ``lumifolia.terrain``): ``heights[r, c]`` is the value at the centre
of pixel (r, c); rows run north → south (world +z), columns west → east (world +x).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lumifolia.errors import InputFileError
from lumifolia.limits import check_limit

# Linear albedos of the land-cover class names a legend may use without giving a colour.
LAND_COVER_ALBEDO = {
    "grass": (0.080, 0.135, 0.045),
    "meadow": (0.090, 0.140, 0.050),
    "soil": (0.170, 0.130, 0.090),
    "rock": (0.250, 0.240, 0.225),
    "forest_floor": (0.055, 0.048, 0.032),
    "sand": (0.350, 0.300, 0.220),
    "water": (0.030, 0.040, 0.045),
    "snow": (0.800, 0.800, 0.820),
    "road": (0.100, 0.100, 0.100),
    "field": (0.150, 0.120, 0.070),
}
MAX_DRAPE_SIDE = 4096  # texels along the longer side of a drape unless texture_resolution is given


@contextlib.contextmanager
def open_raster(path: str | Path, what: str = "raster") -> Iterator:
    """rasterio.open with every failure (missing, truncated, not a raster) → InputFileError."""
    import rasterio
    from rasterio._err import CPLE_BaseError
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, f"{what} file not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            # rasterio 1.4's own calls into affine ("use @ instead of *"): not ours to fix
            warnings.filterwarnings("ignore", "Use `@` matmul", PendingDeprecationWarning)
            with rasterio.open(path) as src:
                yield src
    except InputFileError:
        raise
    except (RasterioError, CPLE_BaseError, OSError, ValueError) as exc:
        why = str(exc).replace(f"'{path}' ", "").replace(str(path), "the file")
        raise InputFileError(path, f"not a readable {what} ({why})") from exc


def _crs_string(crs) -> str:
    from pyproj import CRS

    c = CRS.from_user_input(crs)
    auth = c.to_authority()
    return f"{auth[0]}:{auth[1]}" if auth else c.to_wkt()


@dataclass
class DemGrid:
    """A DEM read onto a square grid: values at pixel centres, and where they lie."""

    heights: np.ndarray  # (rows, cols) float64, metres as stored × height_scale
    spacing: float
    crs: str | None  # None: the file has no CRS (or no geotransform)
    first_center: tuple[float, float] | None  # map (easting, northing) of heights[0, 0]
    nodata_filled: int = 0


def _check_transform(path: Path, src) -> tuple[float, float]:
    t = src.transform
    if t.is_identity:  # no geotransform at all (GDAL reports the identity)
        return 1.0, 1.0
    if abs(t.b) > 1e-12 or abs(t.d) > 1e-12:
        raise InputFileError(path, "rotated or sheared geotransforms are not supported")
    if t.e > 0:
        raise InputFileError(path, "south-up rasters are not supported (pixel height > 0)")
    return float(t.a), float(-t.e)


def read_dem(
    path: str | Path,
    window: tuple[int, int, int, int] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    bounds_crs: str | None = None,
    resolution: float | None = None,
    spacing: float | None = None,
    height_scale: float = 1.0,
    fill_nodata: bool = False,
) -> DemGrid:
    """Read band 1 of a DEM (GeoTIFF or any GDAL raster) onto a square grid.

    window = (row0, col0, rows, cols) in pixels, or bounds = (west, south, east, north) in
    the DEM's CRS (or in ``bounds_crs``); resolution: resample (bilinear) to this pixel size
    in metres; spacing: overrides the file's pixel size (the grid is then not georeferenced).
    Nodata cells are an error unless ``fill_nodata`` (then filled by inverse-distance
    interpolation, GDAL).
    """
    from rasterio.enums import Resampling
    from rasterio.windows import Window, from_bounds

    path = Path(path)
    with open_raster(path, "DEM (GeoTIFF)") as src:
        georef = src.crs is not None and not src.transform.is_identity
        sx, sy = _check_transform(path, src)
        crs = _crs_string(src.crs) if src.crs is not None else None
        if crs is not None and src.crs.is_geographic:
            raise InputFileError(
                path,
                f"DEM in a geographic CRS ({crs}, degrees): reproject it to a projected, "
                "metric CRS first (e.g. gdalwarp -t_srs EPSG:326xx)",
            )
        if spacing is not None and georef and resolution is None:
            georef = False  # a given pixel size overrides the file's: no longer georeferenced
        if not georef and spacing is None and not src.transform.is_identity:
            spacing = sx  # pixel size tag without a CRS
        if abs(sx - sy) > 1e-6 * max(sx, 1.0) and resolution is None:
            raise InputFileError(
                path, f"non-square pixels ({sx} × {sy}): give resolution to resample"
            )
        full = Window(0, 0, src.width, src.height)
        if bounds is not None:
            if not georef:
                raise InputFileError(path, "bounds need a georeferenced DEM (no CRS in the file)")
            b = bounds
            if bounds_crs is not None:
                from rasterio.warp import transform_bounds

                b = transform_bounds(bounds_crs, src.crs, *bounds, densify_pts=21)
            win = from_bounds(*b, transform=src.transform)
            # whole pixels: the grid's samples stay pixel centres of the file
            c0, r0 = math.floor(win.col_off + 1e-6), math.floor(win.row_off + 1e-6)
            c1 = math.ceil(win.col_off + win.width - 1e-6)
            r1 = math.ceil(win.row_off + win.height - 1e-6)
            win = Window(c0, r0, c1 - c0, r1 - r0)
            try:
                win = win.intersection(full)
            except Exception as exc:  # rasterio raises WindowError when they do not overlap
                raise InputFileError(path, f"bounds {list(bounds)} do not overlap the DEM") from exc
            if win.width < 2 or win.height < 2:
                raise InputFileError(path, f"bounds {list(bounds)} cover less than 2×2 pixels")
        elif window is not None:
            r0, c0, nr, nc = (int(v) for v in window)
            if r0 < 0 or c0 < 0 or nr < 2 or nc < 2 or r0 + nr > src.height or c0 + nc > src.width:
                raise InputFileError(
                    path, f"window {list(window)} does not fit the {src.height}×{src.width} grid"
                )
            win = Window(c0, r0, nc, nr)
        else:
            win = full
        # the window's own transform (rasterio's window_transform warns inside affine)
        t = src.transform
        win_t = type(t)(t.a, 0.0, t.c + win.col_off * t.a, 0.0, t.e, t.f + win.row_off * t.e)
        if resolution is None:
            rows, cols = int(round(win.height)), int(round(win.width))
            check_limit("terrain_vertices", rows * cols, f"{path}")
            try:
                # plain read + nodata compare: a masked read is ~3× slower here
                data = src.read(1, window=win).astype(np.float64)
                if src.nodata is not None and not np.isnan(src.nodata):
                    data[data == np.float64(np.float32(src.nodata))] = np.nan
                    data[data == src.nodata] = np.nan
            except Exception as exc:  # GDAL read errors of a truncated/damaged file
                raise InputFileError(path, f"cannot read the DEM's pixels ({exc})") from exc
            px = spacing if spacing is not None else sx
            first = (win_t.c + 0.5 * sx, win_t.f - 0.5 * sy) if georef else None
        else:
            from rasterio.transform import Affine
            from rasterio.warp import reproject

            width_m, height_m = win.width * sx, win.height * sy
            cols = int(math.floor(width_m / resolution))
            rows = int(math.floor(height_m / resolution))
            if rows < 2 or cols < 2:
                raise InputFileError(path, f"resolution {resolution} m leaves < 2×2 samples")
            check_limit("terrain_vertices", rows * cols, f"{path}")
            dst_t = Affine(resolution, 0, win_t.c, 0, -resolution, win_t.f)
            dst = np.full((rows, cols), np.nan, np.float64)
            try:
                reproject(
                    _band(src),
                    dst,
                    src_transform=src.transform,
                    src_crs=src.crs,
                    dst_transform=dst_t,
                    dst_crs=src.crs,
                    src_nodata=src.nodata,
                    dst_nodata=np.nan,
                    resampling=Resampling.bilinear,
                )
            except Exception as exc:
                raise InputFileError(path, f"cannot resample the DEM ({exc})") from exc
            data = np.ma.masked_invalid(dst)
            px = float(resolution)
            first = (dst_t.c + 0.5 * resolution, dst_t.f - 0.5 * resolution) if georef else None
    heights = (
        np.ma.masked_invalid(data).filled(np.nan) * height_scale
        if np.ma.isMaskedArray(data)
        else data * height_scale
    )
    bad = ~np.isfinite(heights)
    filled = 0
    if bad.any():
        if not fill_nodata or bad.all():
            r, c = np.argwhere(bad)[0]
            raise InputFileError(
                path,
                f"{int(bad.sum())} no-data/NaN height cells (first at row {r}, col {c}); "
                "set fill_nodata = true to interpolate them",
            )
        from rasterio.fill import fillnodata

        heights = fillnodata(
            np.where(bad, 0.0, heights).astype(np.float32), mask=(~bad).astype(np.uint8)
        ).astype(np.float64)
        filled = int(bad.sum())
    px = 1.0 if px is None else float(px)
    if not (px > 0 and np.isfinite(px)):
        raise InputFileError(path, f"invalid pixel spacing {px}")
    return DemGrid(heights, px, crs if georef else None, first, filled)


def _band(src, index: int = 1):
    import rasterio

    return rasterio.band(src, index)


def _pow2(n: float) -> int:
    return 1 << max(int(math.ceil(math.log2(max(n, 2)))), 1)


def raster_crs(path: str | Path) -> str | None:
    with open_raster(path) as src:
        return _crs_string(src.crs) if src.crs is not None else None


def drape(
    path: str | Path,
    *,
    crs: str,
    first_center: tuple[float, float],
    shape: tuple[int, int],
    spacing: float,
    legend: dict[int, np.ndarray] | None = None,
    texture_resolution: float | None = None,
    keep_codes: bool = False,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Resample a georeferenced raster onto the terrain grid's extent → linear RGB texture.

    The texture covers the grid from the first to the last sample centre (the terrain's UVs
    run 0 → 1 over that span), north-up: texel row 0 is the north edge. Colour rasters:
    integer bands are sRGB-encoded (÷ 255 or ÷ 65535, then decoded), float bands are taken
    as linear albedo; bilinear (average when shrinking). Land cover (``legend`` = class value
    → linear RGB albedo): nearest (mode when shrinking), every class found must be in the legend.
    Returns (texture (H, W, 3) float32, covered (H, W) bool, stats); with ``keep_codes``
    (land cover only) ``stats["codes"]`` is the (H, W) int64 class raster itself (0 where
    not covered), for the ground material's class weights — pop it before reporting stats.
    """
    from rasterio.enums import Resampling
    from rasterio.transform import Affine
    from rasterio.warp import calculate_default_transform, reproject

    path = Path(path)
    rows, cols = shape
    west, north = first_center
    east = west + (cols - 1) * spacing
    south = north - (rows - 1) * spacing
    what = "land-cover raster" if legend is not None else "colour raster"
    with open_raster(path, what) as src:
        if src.crs is None or src.transform.is_identity:
            raise InputFileError(path, f"{what} has no CRS/geotransform; it cannot be draped")
        _check_transform(path, src)
        if texture_resolution is None:
            try:
                _, w0, h0 = calculate_default_transform(
                    src.crs, crs, src.width, src.height, *src.bounds
                )
                b = src.bounds
                from rasterio.warp import transform_bounds

                tb = transform_bounds(src.crs, crs, *b, densify_pts=21)
                res = max((tb[2] - tb[0]) / w0, (tb[3] - tb[1]) / h0)
            except Exception as exc:
                raise InputFileError(
                    path, f"cannot transform to the terrain's {crs} ({exc})"
                ) from exc
            res = max(res, spacing / 8.0, max(east - west, north - south) / MAX_DRAPE_SIDE)
        else:
            res = float(texture_resolution)
        # powers of two: the renderer builds GPU mipmaps by halving (odd sizes do not halve)
        w = _pow2(math.ceil((east - west) / res))
        h = _pow2(math.ceil((north - south) / res))
        check_limit("texture_pixels", w * h, f"{path} (draped at {res:g} m per texel)")
        # (rasterio's from_bounds warns inside affine; the same transform written out)
        dst_t = Affine((east - west) / w, 0.0, west, 0.0, -(north - south) / h, north)
        shrink = res > 1.5 * abs(src.transform.a)
        if legend is not None:
            dst = np.zeros((h, w), np.int64)
            src_nd = src.nodata
            nd = -(2**31) if src_nd is None else src_nd
            tmp = np.full((h, w), nd, np.float64)
            try:
                reproject(
                    _band(src),
                    tmp,
                    src_transform=src.transform,
                    src_crs=src.crs,
                    dst_transform=dst_t,
                    dst_crs=crs,
                    src_nodata=src_nd,
                    dst_nodata=nd,
                    resampling=Resampling.mode if shrink else Resampling.nearest,
                )
            except Exception as exc:
                raise InputFileError(path, f"cannot resample ({exc})") from exc
            covered = tmp != nd
            dst = np.where(covered, tmp, 0).astype(np.int64)
            found, counts = np.unique(dst[covered], return_counts=True)
            unknown = [int(c) for c in found if int(c) not in legend]
            if unknown:
                raise InputFileError(
                    path, f"land-cover class(es) {unknown} are not in the scene's legend"
                )
            tex = np.zeros((h, w, 3), np.float32)
            for value, rgb in legend.items():
                tex[dst == value] = rgb
            stats = {
                "classes": {int(c): int(n) for c, n in zip(found, counts)},
            }
            if keep_codes:
                stats["codes"] = dst
        else:
            nb = min(src.count, 3)
            dtype = np.dtype(src.dtypes[0])
            tmp = np.full((nb, h, w), np.nan, np.float64)
            try:
                for b in range(nb):
                    reproject(
                        _band(src, b + 1),
                        tmp[b],
                        src_transform=src.transform,
                        src_crs=src.crs,
                        dst_transform=dst_t,
                        dst_crs=crs,
                        src_nodata=src.nodata,
                        dst_nodata=np.nan,
                        resampling=Resampling.average if shrink else Resampling.bilinear,
                    )
            except Exception as exc:
                raise InputFileError(path, f"cannot resample ({exc})") from exc
            covered = np.isfinite(tmp).all(axis=0)
            img = np.where(np.isfinite(tmp), tmp, 0.0)
            if nb == 1:
                img = np.repeat(img, 3, axis=0)
            img = np.moveaxis(img, 0, -1)
            if np.issubdtype(dtype, np.integer):
                peak = 65535.0 if dtype.itemsize >= 2 else 255.0
                c = np.clip(img / peak, 0, 1)
                img = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
                encoding = "sRGB"
            else:
                encoding = "linear"
            tex = np.clip(img, 0, 1).astype(np.float32)
            stats = {"encoding": encoding, "bands": nb}
        stats.update(
            {
                "file": str(path),
                "crs": _crs_string(src.crs),
                "texture": [h, w],
                "texel_m": [(east - west) / w, (north - south) / h],
                "covered_fraction": float(covered.mean()),
            }
        )
    return tex, covered, stats
