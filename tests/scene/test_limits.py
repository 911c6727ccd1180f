"""Scene-side hardening (issue 16): limits checked before allocating, nothing dropped silently,
NaN/Inf refused, damaged files give one clear error naming the file (and line / field)."""

from __future__ import annotations

import resource
import time

import numpy as np
import pytest
from PIL import Image

from envlight.standins import model_loader
from lumifolia.cli import main
from lumifolia.errors import InputFileError, LumifoliaError
from lumifolia.scene.loader import load_scene
from lumifolia.terrain import read_heightmap
from scene.gis_fixtures import write_geotiff, write_points

BASE = """[sky]
uniform = [1.0, 1.0, 1.0]

[terrain]
flat = { size = 100.0, spacing = 10.0 }

[species.oak]
procedural = "broadleaf"
"""


def scene(tmp_path, extra: str, text: str = BASE) -> object:
    f = tmp_path / "scene.toml"
    f.write_text(text + extra)
    return f


def line_of(f, needle: str) -> int:
    return next(i for i, x in enumerate(f.read_text().splitlines(), 1) if needle in x)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_count_1e9_refused_by_the_limit_fast(tmp_path):
    f = scene(tmp_path, '[[instances.generate]]\nspecies = "oak"\ncount = 1e9\nspacing = 0.02\n')
    t0, rss0 = time.perf_counter(), peak_rss_mb()
    with pytest.raises(LumifoliaError) as exc:
        load_scene(f, model_loader=model_loader)
    msg = str(exc.value)
    assert "scene.toml" in msg and f"line {line_of(f, 'count')}" in msg
    assert "instances.generate[0].count" in msg
    assert "1,000,000,000 plant instances" in msg and "LUMIFOLIA_MAX_INSTANCES" in msg
    # refused up front: seconds and no memory, where placing would run for minutes
    assert time.perf_counter() - t0 < 30 and peak_rss_mb() - rss0 < 200


def test_count_that_cannot_fit_is_refused_not_capped(tmp_path):
    # 100 m × 100 m at 8 m spacing: hexagonal packing holds ≈ 180 + edge; 5000 cannot fit
    f = scene(tmp_path, '[[instances.generate]]\nspecies = "oak"\ncount = 5000\nspacing = 8.0\n')
    with pytest.raises(InputFileError, match=r"line 11: instances\.generate\[0\]\.count: 5,000"):
        load_scene(f, model_loader=model_loader)
    # fits the packing bound, but Poisson-disk placement reaches fewer: refused with the count
    f = scene(tmp_path, '[[instances.generate]]\nspecies = "oak"\ncount = 170\nspacing = 8.0\n')
    with pytest.raises(InputFileError, match=r"count: only \d+ of 170 instances fit"):
        load_scene(f, model_loader=model_loader)
    # a count that fits is placed exactly
    f = scene(tmp_path, '[[instances.generate]]\nspecies = "oak"\ncount = 60\nspacing = 8.0\n')
    assert load_scene(f, model_loader=model_loader).n_instances == 60


def test_instance_limit_counts_every_source(tmp_path, monkeypatch):
    monkeypatch.setenv("LUMIFOLIA_MAX_INSTANCES", "10")
    (tmp_path / "t.csv").write_text("species,x,z\n" + "oak,1,1\n" * 6)
    extra = (
        '[instances]\ntable = "t.csv"\n\n'
        '[[instances.generate]]\nspecies = "oak"\ncount = 5\nspacing = 5.0\n'
    )
    f = scene(tmp_path, extra)
    with pytest.raises(
        LumifoliaError,
        match=r"instances\.generate\[0\]\.count: 11 plant instances in a scene is over the limit "
        r"of 10",
    ):
        load_scene(f, model_loader=model_loader)


def test_flat_terrain_vertices_refused_before_allocating(tmp_path):
    f = scene(
        tmp_path,
        "",
        BASE.replace("{ size = 100.0, spacing = 10.0 }", "{ size = 400, spacing = 0.05 }"),
    )
    rss0 = peak_rss_mb()
    with pytest.raises(InputFileError) as exc:
        load_scene(f, model_loader=model_loader)
    msg = str(exc.value)
    assert f"scene.toml: line {line_of(f, 'flat')}: terrain.flat:" in msg
    assert "64,016,001 terrain vertices" in msg and "LUMIFOLIA_MAX_TERRAIN_VERTICES" in msg
    assert peak_rss_mb() - rss0 < 200


def test_dem_and_png_limits_from_the_header(tmp_path, monkeypatch, shared_data):
    dem = shared_data / "terrain" / "dem_hd.tif"
    monkeypatch.setenv("LUMIFOLIA_MAX_TERRAIN_VERTICES", "10000")
    with pytest.raises(LumifoliaError, match=r"dem_hd\.tif: 742,233 terrain vertices"):
        read_heightmap(dem)
    from lumifolia.terrain import load_terrain

    # resampling to 1 m would be 26 025 × 17 825 samples: refused before any pixel is read
    monkeypatch.delenv("LUMIFOLIA_MAX_TERRAIN_VERTICES")
    with pytest.raises(LumifoliaError, match=r"dem_hd\.tif: 463,895,625 terrain vertices"):
        load_terrain(dem, resolution=1.0)
    monkeypatch.setenv("LUMIFOLIA_MAX_TERRAIN_VERTICES", "100")
    png = tmp_path / "h.png"
    Image.fromarray(np.zeros((20, 20), np.uint16)).save(png)
    with pytest.raises(LumifoliaError, match=r"h\.png: 400 terrain vertices"):
        read_heightmap(png, spacing=1.0)


def test_table_dev_zero_and_size_and_row_limits(tmp_path, monkeypatch):
    f = scene(tmp_path, '[instances]\ntable = "/dev/zero"\n')
    t0 = time.perf_counter()
    with pytest.raises(InputFileError, match=r"/dev/zero: not a regular file"):
        load_scene(f, model_loader=model_loader)
    assert time.perf_counter() - t0 < 30
    rows = "species,x,z\n" + "".join(f"oak,{i % 40},{i % 30}\n" for i in range(50))
    (tmp_path / "t.csv").write_text(rows)
    f = scene(tmp_path, '[instances]\ntable = "t.csv"\n')
    monkeypatch.setenv("LUMIFOLIA_MAX_TABLE_ROWS", "20")
    with pytest.raises(LumifoliaError, match=r"t\.csv: 50 rows of a plant table is over the limit"):
        load_scene(f, model_loader=model_loader)
    monkeypatch.delenv("LUMIFOLIA_MAX_TABLE_ROWS")
    monkeypatch.setenv("LUMIFOLIA_MAX_TABLE_BYTES", "100")
    with pytest.raises(
        LumifoliaError, match=r"t\.csv: \d+ bytes of a plant table file .*LUMIFOLIA_MAX_TABLE_BYTES"
    ):
        load_scene(f, model_loader=model_loader)
    monkeypatch.delenv("LUMIFOLIA_MAX_TABLE_BYTES")
    # one endless line (no newline) is stopped at 64 KiB, not read whole
    (tmp_path / "t.csv").write_text("species,x,z\noak,1," + "9" * 200_000)
    with pytest.raises(InputFileError, match=r"t\.csv: line 2: longer than 65536 characters"):
        load_scene(f, model_loader=model_loader)


def test_parquet_rows_checked_from_metadata(tmp_path, monkeypatch):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(
        pa.table({"species": ["oak"] * 30, "x": [1.0] * 30, "z": [2.0] * 30}),
        tmp_path / "t.parquet",
    )
    f = scene(tmp_path, '[instances]\ntable = "t.parquet"\n')
    assert load_scene(f, model_loader=model_loader).n_instances == 30
    monkeypatch.setenv("LUMIFOLIA_MAX_TABLE_ROWS", "29")
    with pytest.raises(LumifoliaError, match=r"t\.parquet: 30 rows"):
        load_scene(f, model_loader=model_loader)


@pytest.mark.parametrize(
    "csv, message",
    [
        ("species,x,z,height\noak,1,2,3\n", r"t\.csv: line 1: unknown column\(s\) height"),
        ("species,x,z\noak,1,2\noak,1,2,7\n", r"t\.csv: line 3: 4 fields, the header has 3"),
        ("species,x,z\noak,1\n", r"t\.csv: line 2: 2 fields, the header has 3"),
        ("species,x,z\noak,1,nan\n", r"t\.csv: line 2: column z: invalid value 'nan'"),
        ("species,x,z,scale\noak,1,2,inf\n", r"t\.csv: line 2: column scale: invalid value 'inf'"),
        ("species,x,z\n", None),
    ],
)
def test_csv_columns_and_fields_refused_with_the_line(tmp_path, csv, message):
    (tmp_path / "t.csv").write_text(csv)
    f = scene(tmp_path, '[instances]\ntable = "t.csv"\n')
    if message is None:
        assert load_scene(f, model_loader=model_loader).n_instances == 0
        return
    with pytest.raises(InputFileError, match=message):
        load_scene(f, model_loader=model_loader)


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("uniform = [1.0, 1.0, 1.0]", "uniform = [nan, 1.0, 1.0]", "sky.uniform"),
        ("spacing = 10.0", "spacing = inf", "terrain.flat.spacing"),
        (
            'procedural = "broadleaf"',
            'procedural = "broadleaf"\nparams = { height = nan }',
            "species.oak.params.height",
        ),
        ('procedural = "broadleaf"', 'procedural = "broadleaf"\nscale = -inf', "species.oak.scale"),
        (
            'procedural = "broadleaf"',
            'procedural = "broadleaf"\n[cameras.a]\neye = [0.0, inf, 1.0]\ntarget = [0.0, 0, 0]',
            "cameras.a.eye",
        ),
    ],
)
def test_nan_inf_refused_with_file_line_field(tmp_path, old, new, field):
    f = scene(tmp_path, "", BASE.replace(old, new))
    key = field.split(".")[-1]
    with pytest.raises(InputFileError) as exc:
        load_scene(f, model_loader=model_loader)
    msg = str(exc.value)
    assert "scene.toml: line " in msg and f"{field}:" in msg, msg
    line = int(msg.split("line ")[1].split(":")[0])
    assert key in f.read_text().splitlines()[line - 1], msg


def test_missing_and_truncated_terrain_and_tables(tmp_path):
    text = BASE.replace("flat = { size = 100.0, spacing = 10.0 }", 'file = "dem.tif"')
    f = scene(tmp_path, "", text)
    with pytest.raises(InputFileError, match=r"line 5: terrain\.file: file not found: .*dem\.tif"):
        load_scene(f, model_loader=model_loader)
    h = np.random.default_rng(0).random((200, 200)).astype(np.float32) * 50
    dem = write_geotiff(tmp_path / "dem.tif", h, 480000.0, 5470000.0, 5.0, "EPSG:32632")
    data = dem.read_bytes()
    dem.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match=r"dem\.tif: (not a readable DEM|cannot read the DEM)"):
        load_scene(f, model_loader=model_loader)
    # a truncated GeoPackage survey and a truncated Parquet table
    write_geotiff(tmp_path / "dem.tif", h, 480000.0, 5470000.0, 5.0, "EPSG:32632")
    g = write_points(
        tmp_path / "t.gpkg",
        np.full(50, 480100.0),
        np.full(50, 5469900.0),
        "EPSG:32632",
        {"species": np.array(["oak"] * 50, dtype=object)},
    )
    g.write_bytes(g.read_bytes()[:5000])
    f = scene(tmp_path, '[[instances.survey]]\nfile = "t.gpkg"\n', text)
    with pytest.raises(InputFileError, match=r"t\.gpkg: not a readable GIS file"):
        load_scene(f, model_loader=model_loader)
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(
        pa.table({"species": ["oak"] * 30, "x": [1.0] * 30, "z": [2.0] * 30}),
        tmp_path / "t.parquet",
    )
    p = tmp_path / "t.parquet"
    p.write_bytes(p.read_bytes()[:200])
    f = scene(tmp_path, '[instances]\ntable = "t.parquet"\n', text)
    with pytest.raises(InputFileError, match=r"t\.parquet: not a readable Parquet table"):
        load_scene(f, model_loader=model_loader)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--directions", "1e8"], "65,536"),
        (["--directions", "0"], "below the minimum of 1"),
        (["--order", "0"], "below the minimum of 1"),
        (["--order", "50"], "LUMIFOLIA_MAX_SH_ORDER"),
        (["--threshold", "nan"], "not a finite number"),
    ],
)
def test_scene_stats_options_range_checked(args, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["scene", "stats", "grove", *args, "--json"])
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and needle in err
    assert "Traceback" not in err


def test_cli_one_line_error_for_a_bad_table(tmp_path, capsys):
    (tmp_path / "t.csv").write_text("species,x,z\noak,1,2,3\n")
    f = scene(tmp_path, '[instances]\ntable = "t.csv"\n')
    assert main(["scene", "info", str(f), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert "t.csv: line 2: 4 fields" in err
