"""Bounded readers for plant tables: CSV and Parquet (scene coordinates) and GIS point files.

Nothing is read before its size is checked: a table file must be a regular file under the
``table_bytes`` limit, a CSV line longer than ``MAX_LINE`` characters is refused (so
``/dev/zero`` or a file without newlines cannot fill memory), rows are counted against
``table_rows`` as they are read, and Parquet / GeoPackage / Shapefile / GeoJSON row counts
come from the file's metadata before any column is read. Every error names the file, and
the line (CSV) or feature (GIS) where there is one.

GIS points: GeoPackage, Shapefile, GeoJSON, FlatGeobuf … through pyogrio (GDAL) —
``pyogrio.raw.read`` + shapely, geopandas is not needed; GeoParquet through pyarrow (its
``geo`` metadata gives the geometry column and CRS); CSV with x/y columns and a CRS given
in the scene file.
"""

from __future__ import annotations

import csv
import json
import os
import stat
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia import limits
from lumifolia.errors import InputFileError
from lumifolia.limits import check_limit

limits.define("table_bytes", 1 << 30, "bytes of a plant table file")
MAX_LINE = 65536  # characters of one CSV line
GIS_SUFFIXES = (".gpkg", ".shp", ".geojson", ".json", ".fgb", ".gml", ".kml", ".sqlite")
GEOPARQUET_SUFFIXES = (".parquet", ".geoparquet")


def check_table_file(path: Path) -> int:
    """A table must be a regular file within the byte limit; returns its size."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputFileError(path, f"cannot open the table ({exc.strerror})") from exc
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(path, "not a regular file (a device, pipe or folder)")
    check_limit("table_bytes", st.st_size, str(path))
    return st.st_size


def _lines(f, path: Path) -> Iterator[str]:
    n = 0
    while True:
        line = f.readline(MAX_LINE + 1)
        if not line:
            return
        n += 1
        if len(line) > MAX_LINE:
            raise InputFileError(path, f"line {n}: longer than {MAX_LINE} characters")
        yield line


def read_csv(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """(header, [(line number, fields)]) of a CSV file; blank lines skipped.

    A row with more fields than the header is refused with its line (extra fields would be
    lost silently otherwise), so is one with fewer.
    """
    check_table_file(path)
    rows: list[tuple[int, list[str]]] = []
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(_lines(f, path))
            header = next(reader, None)
            if header is None:
                raise InputFileError(path, "empty table (no header line)")
            header = [h.strip() for h in header]
            if len(set(header)) != len(header):
                raise InputFileError(path, f"line 1: repeated column names in {header}")
            for fields in reader:
                if not fields or (len(fields) == 1 and not fields[0].strip()):
                    continue
                line = reader.line_num
                if len(fields) != len(header):
                    raise InputFileError(
                        path,
                        f"line {line}: {len(fields)} fields, the header has {len(header)} "
                        f"({', '.join(header)})",
                    )
                rows.append((line, fields))
                if len(rows) % 65536 == 0:
                    check_limit("table_rows", len(rows), f"{path} (at line {line})")
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputFileError(path, f"not a readable CSV table ({exc})") from exc
    check_limit("table_rows", len(rows), str(path))
    return header, rows


def read_parquet(path: Path, wanted: set[str] | None = None) -> tuple[dict, dict]:
    """Columns of a Parquet file (row count checked from its metadata first) → (columns, meta)."""
    import pyarrow
    import pyarrow.parquet as pq

    check_table_file(path)
    try:
        pf = pq.ParquetFile(path)
        n = pf.metadata.num_rows
        check_limit("table_rows", n, str(path))
        names = pf.schema_arrow.names
        meta = pf.schema_arrow.metadata or {}
        cols = names if wanted is None else [c for c in names if c in wanted]
        table = pf.read(columns=cols)
    except (pyarrow.ArrowException, OSError) as exc:
        raise InputFileError(path, f"not a readable Parquet table ({exc})") from exc
    return {c: table.column(c).to_pylist() for c in cols}, {"names": names, "meta": meta}


@dataclass
class PointTable:
    """Points read from a GIS file or a CSV with a CRS, before any transform."""

    x: np.ndarray  # easting / longitude in ``crs``
    y: np.ndarray  # northing / latitude
    crs: str | None
    columns: dict[str, list]
    labels: list[str]  # "line 12" / "feature 7": where each point came from
    info: dict = field(default_factory=dict)


def _points_from_wkb(path: Path, wkb, labels: list[str]) -> tuple[np.ndarray, np.ndarray]:
    import shapely

    try:
        geoms = shapely.from_wkb(np.asarray(wkb, dtype=object))
    except shapely.errors.GEOSException as exc:
        raise InputFileError(path, f"unreadable geometry ({exc})") from exc
    missing = shapely.is_missing(geoms) | shapely.is_empty(geoms)
    if missing.any():
        i = int(np.argmax(missing))
        raise InputFileError(path, f"{labels[i]}: no geometry (empty or null)")
    kind = shapely.get_type_id(geoms)
    if (kind != 0).any():  # 0 = Point
        i = int(np.argmax(kind != 0))
        raise InputFileError(
            path, f"{labels[i]}: geometry is a {geoms[i].geom_type}, plant positions must be points"
        )
    return shapely.get_x(geoms), shapely.get_y(geoms)


def _geoparquet(path: Path, wanted: set[str]) -> PointTable:
    from pyproj import CRS

    cols, schema = read_parquet(path, None)
    geo_raw = schema["meta"].get(b"geo")
    if geo_raw is None:
        raise InputFileError(path, "a Parquet survey file must be GeoParquet (no 'geo' metadata)")
    try:
        geo = json.loads(geo_raw)
        gcol = geo["primary_column"]
        gmeta = geo["columns"][gcol]
    except (ValueError, KeyError, TypeError) as exc:
        raise InputFileError(path, f"bad GeoParquet 'geo' metadata ({exc})") from exc
    if gmeta.get("encoding", "WKB").upper() != "WKB":
        raise InputFileError(path, f"geometry encoding {gmeta.get('encoding')!r}: only WKB is read")
    # GeoParquet: a missing crs means OGC:CRS84 (lon/lat), an explicit null an unknown one
    if "crs" not in gmeta:
        crs = "OGC:CRS84"
    elif gmeta["crs"] is None:
        crs = None
    else:
        crs_obj = (
            CRS.from_json_dict(gmeta["crs"])
            if isinstance(gmeta["crs"], dict)
            else CRS(gmeta["crs"])
        )
        auth = crs_obj.to_authority()
        crs = f"{auth[0]}:{auth[1]}" if auth else crs_obj.to_wkt()
    n = len(cols[gcol])
    labels = [f"row {i + 1}" for i in range(n)]
    x, y = _points_from_wkb(path, cols[gcol], labels)
    return PointTable(
        x, y, crs, {k: v for k, v in cols.items() if k != gcol}, labels, {"format": "GeoParquet"}
    )


def _ogr(path: Path, layer: str | None) -> PointTable:
    import pyogrio
    import pyogrio.raw
    from pyogrio.errors import DataLayerError, DataSourceError, FieldError, GeometryError

    check_table_file(path)
    try:
        layers = pyogrio.list_layers(path)
        if layer is None and len(layers) > 1:
            raise InputFileError(
                path,
                f"holds {len(layers)} layers ({', '.join(str(x[0]) for x in layers)}): "
                "name one with layer",
            )
        info = pyogrio.read_info(path, layer=layer, force_feature_count=True)
        n = int(info.get("features", -1))
        check_limit("table_rows", max(n, 0), str(path))
        # the Arrow stream is ~5× faster than pyogrio.raw.read's per-feature path (100k points)
        meta, table = pyogrio.raw.read_arrow(path, layer=layer)
    except InputFileError:
        raise
    except (
        DataLayerError,
        DataSourceError,
        FieldError,
        GeometryError,
        OSError,
        RuntimeError,
    ) as exc:
        raise InputFileError(path, f"not a readable GIS file ({exc})") from exc
    gname = meta.get("geometry_name") or "wkb_geometry"
    if gname not in table.column_names:
        raise InputFileError(path, "the layer has no geometry column")
    check_limit("table_rows", table.num_rows, str(path))
    labels = [f"feature {i + 1}" for i in range(table.num_rows)]
    x, y = _points_from_wkb(path, table.column(gname).to_numpy(zero_copy_only=False), labels)
    columns = {
        name: table.column(name).to_numpy(zero_copy_only=False)
        for name in table.column_names
        if name != gname
    }
    crs = meta.get("crs")
    return PointTable(x, y, crs, columns, labels, {"format": info.get("driver")})


def _csv_points(path: Path, x_col: str, y_col: str) -> PointTable:
    header, rows = read_csv(path)
    for c in (x_col, y_col):
        if c not in header:
            raise InputFileError(
                path, f"missing coordinate column {c!r} (columns: {', '.join(header)})"
            )
    cols = {h: [r[1][i] for r in rows] for i, h in enumerate(header)}
    labels = [f"line {r[0]}" for r in rows]
    xy = []
    for c in (x_col, y_col):
        out = np.empty(len(rows))
        for i, val in enumerate(cols[c]):
            try:
                out[i] = float(val)
            except ValueError:
                raise InputFileError(
                    path, f"{labels[i]}: column {c}: not a number ({val!r})"
                ) from None
            if not np.isfinite(out[i]):
                raise InputFileError(path, f"{labels[i]}: column {c}: invalid value {val!r}")
        xy.append(out)
    return PointTable(xy[0], xy[1], None, cols, labels, {"format": "CSV"})


def read_points(
    path: Path, *, layer: str | None = None, x_column: str = "x", y_column: str = "y"
) -> PointTable:
    """Points of a survey file by its suffix (see the module doc)."""
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _csv_points(path, x_column, y_column)
    if suffix in GEOPARQUET_SUFFIXES:
        return _geoparquet(path, set())
    if suffix in GIS_SUFFIXES:
        return _ogr(path, layer)
    raise InputFileError(
        path,
        f"unsupported survey format {suffix!r} (GeoPackage, Shapefile, GeoJSON, FlatGeobuf, "
        "GeoParquet, or CSV with a crs)",
    )


def numeric_column(path: Path, table: PointTable, name: str, positive: bool = False) -> np.ndarray:
    """A column as float64, NaN where empty/null; a non-number or (positive) ≤ 0 is refused."""
    if name not in table.columns:
        raise InputFileError(
            path, f"no column {name!r} (columns: {', '.join(map(str, table.columns))})"
        )
    vals = table.columns[name]
    if isinstance(vals, np.ndarray) and vals.dtype.kind in "fiu":
        # a numeric GIS column: nulls arrive as NaN; checked in one go
        out = vals.astype(np.float64)
        bad = np.isinf(out) | ((out <= 0) if positive else False)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InputFileError(
                path, f"{table.labels[i]}: column {name}: invalid value {vals[i]!r}"
            )
        return out
    out = np.full(len(vals), np.nan)
    for i, v in enumerate(vals):
        if v is None or (isinstance(v, str) and not v.strip()):
            continue
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise InputFileError(
                path, f"{table.labels[i]}: column {name}: not a number ({v!r})"
            ) from None
        if f != f and not isinstance(v, str):
            continue  # a GIS null read as NaN
        if not np.isfinite(f) or (positive and f <= 0):
            raise InputFileError(path, f"{table.labels[i]}: column {name}: invalid value {v!r}")
        out[i] = f
    return out
