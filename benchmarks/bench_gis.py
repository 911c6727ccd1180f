"""GIS-in timings (measured, never asserted): DEM read (rasterio vs tifffile, side by side),
survey points (GeoPackage / GeoParquet → placed instances), land-cover drape.

    .venv/bin/python benchmarks/bench_gis.py [--points 100000]   → one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100_000)
    args = ap.parse_args()
    import tifffile

    from envlight.standins import model_loader
    from lumifolia.scene.loader import load_scene
    from lumifolia.scene.raster import read_dem
    from scene.gis_fixtures import write_geoparquet, write_points

    dem = ROOT.parent / "shared" / "data" / "terrain" / "dem_hd.tif"
    out: dict = {"loadavg": open("/proc/loadavg").read().split()[:3]}
    out["dem_read_rasterio_s"] = best(lambda: read_dem(dem))
    out["dem_read_tifffile_s"] = best(lambda: tifffile.imread(dem).astype(np.float64))
    out["dem_resample_10m_window_s"] = best(
        lambda: read_dem(dem, window=(100, 100, 200, 200), resolution=10.0)
    )
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "dem.tif").symlink_to(dem)
        rng = np.random.default_rng(0)
        n = args.points
        e = rng.uniform(466000, 490000, n)
        nn = rng.uniform(5466000, 5482000, n)
        fields = {
            "species": np.array(["Fagus sylvatica"] * n, dtype=object),
            "height": rng.uniform(10, 30, n),
        }
        write_points(d / "t.gpkg", e, nn, "EPSG:32632", fields)
        write_geoparquet(
            d / "t.parquet", e, nn, "EPSG:32632", {k: list(v) for k, v in fields.items()}
        )
        for fmt in ("gpkg", "parquet"):
            (d / f"{fmt}.toml").write_text(
                '[sky]\nuniform = [1.0, 1.0, 1.0]\n[terrain]\nfile = "dem.tif"\n'
                '[species.beech]\nprocedural = "broadleaf"\n'
                f'[[instances.survey]]\nfile = "t.{fmt}"\n'
                'species_map = { "Fagus sylvatica" = "beech" }\nheight_column = "height"\n'
            )
            out[f"survey_{fmt}_{n}_points_scene_load_s"] = best(
                lambda fmt=fmt: load_scene(d / f"{fmt}.toml", model_loader=model_loader), 2
            )
        out["scene_load_without_survey_s"] = best(
            lambda: load_scene(
                (d / "x.toml").write_text(
                    '[sky]\nuniform = [1.0, 1.0, 1.0]\n[terrain]\nfile = "dem.tif"\n'
                    '[species.beech]\nprocedural = "broadleaf"\n'
                )
                and d / "x.toml",
                model_loader=model_loader,
            ),
            2,
        )
    ex = ROOT / "examples" / "landscape.toml"
    out["example_landscape_load_s (stand-in models, drape + 2800-tree survey)"] = best(
        lambda: load_scene(ex, model_loader=model_loader), 2
    )
    print(json.dumps(out))


if __name__ == "__main__":
    import warnings

    warnings.simplefilter("ignore")
    main()
