"""Small GIS files written in the tests: points (GPKG, GeoJSON, Shapefile, GeoParquet, CSV) and
GeoTIFF rasters in a chosen CRS."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def write_points(
    path: Path,
    x: np.ndarray,
    y: np.ndarray,
    crs: str | None,
    fields: dict[str, np.ndarray],
    driver: str | None = None,
    layer: str | None = None,
) -> Path:
    """Point features with attribute columns, through pyogrio (GDAL)."""
    import pyogrio.raw
    import shapely

    geoms = shapely.to_wkb(shapely.points(np.asarray(x, float), np.asarray(y, float)))
    names = list(fields)
    pyogrio.raw.write(
        path,
        geometry=np.asarray(geoms, dtype=object),
        field_data=[np.asarray(fields[k]) for k in names],
        fields=names,
        crs=crs,
        geometry_type="Point",
        driver=driver,
        layer=layer,
    )
    return path


def write_geoparquet(path: Path, x, y, crs: str, fields: dict[str, list]) -> Path:
    """GeoParquet 1.0: a WKB geometry column and the 'geo' metadata with the CRS as PROJJSON."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import shapely
    from pyproj import CRS

    geoms = shapely.to_wkb(shapely.points(np.asarray(x, float), np.asarray(y, float)))
    table = pa.table({**{k: pa.array(v) for k, v in fields.items()}, "geometry": list(geoms)})
    geo = {
        "version": "1.0.0",
        "primary_column": "geometry",
        "columns": {
            "geometry": {
                "encoding": "WKB",
                "geometry_types": ["Point"],
                "crs": CRS.from_user_input(crs).to_json_dict(),
            }
        },
    }
    table = table.replace_schema_metadata({b"geo": json.dumps(geo).encode()})
    pq.write_table(table, path)
    return path


def write_geotiff(
    path: Path, data: np.ndarray, west: float, north: float, res: float, crs: str, nodata=None
) -> Path:
    """A north-up GeoTIFF: data (bands, rows, cols) or (rows, cols), pixel size res (CRS units)."""
    import rasterio
    from rasterio.transform import Affine

    arr = data if data.ndim == 3 else data[None]
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=arr.shape[2],
        height=arr.shape[1],
        count=arr.shape[0],
        dtype=arr.dtype,
        crs=crs,
        transform=Affine(res, 0.0, west, 0.0, -res, north),
        nodata=nodata,
    ) as dst:
        dst.write(arr)
    return path
