"""Generate the example landscape's GIS inputs (reproducibly, seed fixed): run from the repo root

    .venv/bin/python examples/make_landscape.py [OUT_DIR]

Writes, next to examples/landscape.toml:

* ``landscape/landcover.tif`` — a land-cover raster, 10 m pixels, in ETRS89 / UTM 32N
  (EPSG:25832; the DEM is WGS 84 / UTM 32N, EPSG:32632, so the scene reprojects it), uint8
  classes 1 grass, 2 soil (fields), 3 rock (slopes over 22°), 4 forest floor (woods), 0 nodata;
* ``landscape/trees.gpkg`` — layer ``trees``: surveyed-style tree points in the DEM's CRS with
  columns ``art`` (Latin species name), ``hoehe_m`` (height, m), ``krone_m`` (crown diameter,
  m), ``azimut`` (degrees): Poisson-disk stands in the woods plus scattered field trees.

The numbers are made up but shaped like a forest inventory: beech and oak low, spruce and
pine higher, heights normal per species, crowns ≈ the model's crown/height ratio × a
log-normal spread (a few trees fail the scene's crown check on purpose).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEM = ROOT / "src" / "lumifolia" / "data" / "scenes" / "terrain" / "heidelberg_2km.tif"
OUT = HERE / "landscape"
SEED = 2026
LC_CRS = "EPSG:25832"
LC_RES = 10.0

# (Latin name, share, height mean/sd (m), crown/height ratio of the scene's model, zone)
SPECIES = [
    ("Fagus sylvatica", 0.40, 27.0, 3.5, 0.69, "low"),
    ("Quercus petraea", 0.20, 23.0, 3.0, 0.69, "low"),
    ("Picea abies", 0.25, 29.0, 4.0, 0.84, "high"),
    ("Pinus sylvestris", 0.15, 22.0, 3.0, 0.84, "high"),
]


def smooth_noise(shape: tuple[int, int], cells: int, rng: np.random.Generator) -> np.ndarray:
    """Value noise on a coarse lattice, bicubic-ish (smoothstep) interpolated to ``shape``."""
    lat = rng.standard_normal((cells + 2, cells + 2))
    out = np.zeros(shape)
    fy = np.linspace(0, cells, shape[0])
    fx = np.linspace(0, cells, shape[1])
    iy, ix = np.floor(fy).astype(int), np.floor(fx).astype(int)
    ty, tx = fy - iy, fx - ix
    ty, tx = ty * ty * (3 - 2 * ty), tx * tx * (3 - 2 * tx)
    a, b = lat[np.ix_(iy, ix)], lat[np.ix_(iy, ix + 1)]
    c, d = lat[np.ix_(iy + 1, ix)], lat[np.ix_(iy + 1, ix + 1)]
    out = (a * (1 - tx) + b * tx) * (1 - ty[:, None]) + (c * (1 - tx) + d * tx) * ty[:, None]
    return out


def main(out: Path = OUT) -> None:
    os.environ.setdefault("OGR_CURRENT_DATE", "2026-01-01T00:00:00Z")  # reproducible GPKG
    sys.path.insert(0, str(ROOT / "src"))
    import pyogrio.raw
    import rasterio
    import shapely
    from pyproj import Transformer
    from rasterio.transform import Affine

    from lumifolia.scene.placement import poisson_disk
    from lumifolia.terrain import load_terrain, slope_degrees

    rng = np.random.default_rng(SEED)
    t = load_terrain(DEM)
    geo = t.geo
    x0, z0 = t.origin
    x1 = x0 + (t.heights.shape[1] - 1) * t.spacing
    z1 = z0 + (t.heights.shape[0] - 1) * t.spacing

    # --- land cover on a 10 m grid in EPSG:25832, 100 m beyond the DEM on every side ---
    to_lc = Transformer.from_crs(geo.crs, LC_CRS, always_xy=True)
    from_lc = Transformer.from_crs(LC_CRS, geo.crs, always_xy=True)
    e_min, n_max = geo.to_map(x0 - 100, z0 - 100)
    e_max, n_min = geo.to_map(x1 + 100, z1 + 100)
    (w, e2), (s2, n) = zip(*[to_lc.transform(a, b) for a, b in ((e_min, n_min), (e_max, n_max))])
    west, north = np.floor(w / LC_RES) * LC_RES, np.ceil(n / LC_RES) * LC_RES
    cols = int(np.ceil((e2 - west) / LC_RES))
    rows = int(np.ceil((north - s2) / LC_RES))
    ce = west + (np.arange(cols) + 0.5) * LC_RES
    cn = north - (np.arange(rows) + 0.5) * LC_RES
    ge, gn = np.meshgrid(ce, cn)
    de, dn = from_lc.transform(ge.ravel(), gn.ravel())
    wx, wz = geo.to_world(np.asarray(de), np.asarray(dn))
    wxc, wzc = np.clip(wx, x0, x1), np.clip(wz, z0, z1)
    slope = slope_degrees(t, wxc, wzc).reshape(rows, cols)
    height = t.height_at(wxc, wzc).reshape(rows, cols)
    rel = (height - height.min()) / max(np.ptp(height), 1e-9)
    woods = smooth_noise((rows, cols), 6, rng) + 0.9 * (rel - 0.35)
    fields = smooth_noise((rows, cols), 9, rng)
    lc = np.ones((rows, cols), np.uint8)  # grass
    lc[(fields > 0.6) & (slope < 8)] = 2  # soil: ploughed fields on gentle ground
    lc[woods > 0.35] = 4  # forest floor
    lc[slope > 22] = 3  # rock on the steepest slopes
    out.mkdir(parents=True, exist_ok=True)
    with rasterio.open(
        out / "landcover.tif",
        "w",
        driver="GTiff",
        width=cols,
        height=rows,
        count=1,
        dtype="uint8",
        crs=LC_CRS,
        transform=Affine(LC_RES, 0.0, west, 0.0, -LC_RES, north),
        nodata=0,
        compress="deflate",
    ) as dst:
        dst.write(lc[None])

    # --- trees: Poisson-disk stands where the land cover is forest, plus field trees ---
    pts = poisson_disk((x0 + 5, x1 - 5, z0 + 5, z1 - 5), 9.0, rng)
    pe, pn = geo.to_map(pts[:, 0], pts[:, 1])
    le, ln = to_lc.transform(pe, pn)
    li = np.clip(((north - np.asarray(ln)) / LC_RES).astype(int), 0, rows - 1)
    lj = np.clip(((np.asarray(le) - west) / LC_RES).astype(int), 0, cols - 1)
    cls = lc[li, lj]
    forest = pts[cls == 4]
    forest = forest[rng.permutation(len(forest))[:2600]]
    grass = pts[cls == 1]
    solitary = grass[rng.permutation(len(grass))[:200]]
    xy = np.concatenate([forest, solitary])
    rel_h = (t.height_at(xy[:, 0], xy[:, 1]) - t.heights.min()) / np.ptp(t.heights)
    names, heights, crowns = [], [], []
    for r in rel_h:
        # conifers more likely on the upper half, broadleaves below
        w_sp = np.array([sh * (1.6 - r if z == "low" else 0.4 + r) for _, sh, *_, z in SPECIES])
        k = rng.choice(len(SPECIES), p=w_sp / w_sp.sum())
        name, _, hm, hs, ratio, _ = SPECIES[k]
        h = float(np.clip(rng.normal(hm, hs), 8.0, 42.0))
        names.append(name)
        heights.append(round(h, 1))
        crowns.append(round(h * ratio * float(np.exp(rng.normal(0.0, 0.15))), 1))
    e, nn = geo.to_map(xy[:, 0], xy[:, 1])
    e, nn = np.round(e, 2), np.round(nn, 2)  # centimetres, as a survey would
    gpkg = out / "trees.gpkg"
    if gpkg.exists():
        gpkg.unlink()
    pyogrio.raw.write(
        gpkg,
        geometry=np.asarray(shapely.to_wkb(shapely.points(e, nn)), dtype=object),
        field_data=[
            np.asarray(names, dtype=object),
            np.asarray(heights),
            np.asarray(crowns),
            np.round(rng.uniform(0, 360, len(xy)), 0),
        ],
        fields=["art", "hoehe_m", "krone_m", "azimut"],
        crs=geo.crs,
        geometry_type="Point",
        driver="GPKG",
        layer="trees",
        layer_options={"SPATIAL_INDEX": "NO"},  # a few thousand points: no R-tree, half the size
    )
    counts = {c: int((lc == c).sum()) for c in (1, 2, 3, 4)}
    print(
        f"wrote {out / 'landcover.tif'} ({rows}×{cols}, classes {counts}) and {gpkg} "
        f"({len(xy)} trees: {len(forest)} in woods, {len(solitary)} solitary)",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
