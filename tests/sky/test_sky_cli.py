"""`lumifolia sky info | extract | make`: JSON on stdout, exit 2 on bad input, files written."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from lumifolia.cli import main
from lumifolia.sky import irradiance_on_planes, load_hdr


def run_json(capsys, argv) -> dict:
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out.endswith("\n")  # exactly one JSON object, one line
    return json.loads(out)


def test_info_json(capsys, sky_dir):
    d = run_json(capsys, ["sky", "info", str(sky_dir / "quarry_01_1k.hdr"), "--json"])
    sun = d["sun"]
    assert set(sun) >= {
        "direction",
        "elevation_deg",
        "azimuth_deg",
        "irradiance",
        "angular_radius_deg",
    }
    assert abs(sun["elevation_deg"] - 10.0) < 2.0
    assert np.isclose(np.linalg.norm(sun["direction"]), 1.0)
    assert len(sun["irradiance"]) == 3 and min(sun["irradiance"]) > 0
    assert d["sh_order"] == 5 and np.array(d["sh"]).shape == (25, 3)
    assert len(d["sky_irradiance_up"]) == 3 and min(d["sky_irradiance_up"]) > 0
    # sky_irradiance_up is the residual's: with the sun's share it gives the map's own
    img = load_hdr(sky_dir / "quarry_01_1k.hdr")
    e_map = irradiance_on_planes(img, np.array([0.0, 1.0, 0.0]))
    e_split = np.array(d["sky_irradiance_up"]) + np.array(sun["irradiance"]) * max(
        sun["direction"][1], 0
    )
    assert np.allclose(e_split, e_map, rtol=0.01)


def test_info_order_and_text(capsys, sky_dir):
    d = run_json(
        capsys, ["sky", "info", str(sky_dir / "noon_grass_1k.hdr"), "--json", "--order", "3"]
    )
    assert d["sh_order"] == 3 and len(d["sh"]) == 9
    assert main(["sky", "info", str(sky_dir / "noon_grass_1k.hdr")]) == 0
    text = capsys.readouterr().out
    assert "sun: elevation 85." in text and "SH order 5" in text


def test_info_sunless(capsys, tmp_path):
    from lumifolia.sky import write_hdr

    p = write_hdr(tmp_path / "overcast.exr", np.full((64, 128, 3), 500.0, np.float32))
    d = run_json(capsys, ["sky", "info", str(p), "--json"])
    assert d["sun"] is None
    # pixel-centre quadrature of the cosine: O(pixel²) error, 3e-4 at 128×64
    assert np.allclose(d["sky_irradiance_up"], np.pi * 500.0, rtol=1e-3)


@pytest.mark.parametrize(
    "content, problem",
    [
        (None, "file not found"),
        (b"", "file is empty"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 512 +X 1024\n\x02\x02", "truncated or corrupt"),
        (b"P6 definitely not a sky", "not a Radiance .hdr or OpenEXR"),
    ],
)
def test_bad_files_exit_2_with_one_line(capsys, tmp_path, content, problem):
    p = tmp_path / "sky.hdr"
    if content is not None:
        p.write_bytes(content)
    assert main(["sky", "info", str(p), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and problem in lines[0]


def test_nan_pixels_warn_on_stderr_and_keep_stdout_clean(capsys, tmp_path):
    import OpenEXR

    img = np.ones((32, 64, 3), np.float32)
    img[5, 5] = np.nan
    p = tmp_path / "nan.exr"
    with OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": img}
    ) as f:
        f.write(str(p))
    d = run_json(capsys, ["sky", "info", str(p), "--json"])
    assert d["warnings"] and "1 NaN pixel" in d["warnings"][0]


def test_extract_writes_residual_and_sidecar(capsys, tmp_path, sky_dir):
    out = tmp_path / "res" / "residual.exr"
    d = run_json(
        capsys,
        [
            "sky",
            "extract",
            str(sky_dir / "rustig_koppie_puresky_1k.hdr"),
            "--out",
            str(out),
            "--json",
        ],
    )
    assert out.is_file() and d["residual"] == str(out)
    side = json.loads((tmp_path / "res" / "residual.sun.json").read_text())
    assert side["sun"] == d["sun"] and np.array(side["sh"]).shape == (25, 3)
    residual = load_hdr(out)
    original = load_hdr(sky_dir / "rustig_koppie_puresky_1k.hdr")
    s = np.array(side["sun"]["direction"])
    planes = np.array([s, [0, 1, 0], [1, 0, 0], [0, 0, 1]], float)
    e = irradiance_on_planes(residual, planes) + np.maximum(planes @ s, 0)[:, None] * np.array(
        side["sun"]["irradiance"]
    )
    assert np.allclose(e, irradiance_on_planes(original, planes), rtol=0.01)
    assert sorted(q.name for q in out.parent.iterdir()) == ["residual.exr", "residual.sun.json"]


def test_make_by_place_and_time(capsys, tmp_path):
    out = tmp_path / "sky.exr"
    d = run_json(
        capsys,
        [
            "sky",
            "make",
            "--lat",
            "49.4",
            "--lon",
            "8.7",
            "--time",
            "2024-06-21T12:00+02:00",
            "--turbidity",
            "2.5",
            "--width",
            "256",
            "--out",
            str(out),
            "--json",
        ],
    )
    img = load_hdr(out)
    assert img.shape == (128, 256, 3)
    assert abs(d["sun"]["elevation_deg"] - 58.93) < 0.1 and 700 < d["dni"] < 1000
    # and `sky info` finds that sun again (1.4° pixels here, so within half a pixel)
    info = run_json(capsys, ["sky", "info", str(out), "--json"])
    assert abs(info["sun"]["elevation_deg"] - d["sun"]["elevation_deg"]) < 0.7
    assert np.allclose(info["sun"]["irradiance"], d["sun"]["irradiance"], rtol=0.02)


def test_make_by_angles_and_hdr_output(capsys, tmp_path):
    out = tmp_path / "sky.hdr"
    d = run_json(
        capsys,
        [
            "sky",
            "make",
            "--sun-elevation",
            "20",
            "--sun-azimuth",
            "90",
            "--width",
            "128",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert out.is_file() and abs(d["sun"]["azimuth_deg"] - 90) < 1e-6


@pytest.mark.parametrize(
    "argv, problem",
    [
        (["--sun-elevation", "-10", "--model", "preetham"], "below the horizon"),
        (["--lat", "49"], "go together"),
        (["--lat", "49", "--lon", "8", "--time", "noonish"], "ISO 8601"),
        (["--lat", "49", "--lon", "8", "--time", "2024-13-45T12:00"], "ISO 8601"),
        (["--lat", "49", "--lon", "8", "--time", ""], "ISO 8601"),
        (["--lat", "95", "--lon", "8", "--time", "2024-06-21T12:00Z"], "--lat"),
        (["--lat", "nan", "--lon", "8", "--time", "2024-06-21T12:00Z"], "--lat"),
        (["--lat", "49", "--lon", "200", "--time", "2024-06-21T12:00Z"], "--lon"),
        ([], "give --time"),
        (["--sun-elevation", "30", "--turbidity", "50"], "turbidity"),
        (["--sun-elevation", "30", "--turbidity", "0.5"], "Hosek"),
        (["--sun-elevation", "30", "--turbidity", "1.5", "--model", "preetham"], "Preetham"),
        (["--sun-elevation", "30", "--turbidity", "nan"], "--turbidity"),
        (["--sun-elevation", "30", "--model", "nishita"], "--model"),
        (["--sun-elevation", "nan"], "--sun-elevation"),
        (["--sun-elevation", "30", "--sun-azimuth", "inf"], "--sun-azimuth"),
        (["--sun-elevation", "30", "--ground-albedo", "-0.1"], "--ground-albedo"),
        (["--sun-elevation", "30", "--width", "100000"], "over the limit"),
        (["--sun-elevation", "30", "--width", "0"], "--width"),
        (["--sun-elevation", "30", "--width", "-64"], "--width"),
        (["--sun-elevation", "30", "--width", "nan"], "--width"),
        (["--sun-elevation", "30", "--width", "101"], "even number"),
    ],
)
def test_make_bad_arguments_exit_2(capsys, tmp_path, argv, problem):
    try:  # argparse's own refusals (type/range) exit through SystemExit(2)
        rc = main(["sky", "make", *argv, "--out", str(tmp_path / "x.exr")])
    except SystemExit as exc:
        rc = exc.code
    assert rc == 2
    cap = capsys.readouterr()
    assert cap.out == "" and problem in cap.err and len(cap.err.strip().splitlines()) == 1
    assert "Traceback" not in cap.err
    assert not (tmp_path / "x.exr").exists()


def test_make_width_limit_is_checked_before_allocating(tmp_path):
    """`--width 100000` would be 5·10⁹ pixels (60 GB of float32 RGB); it must be refused in
    the real process within a small memory bound, naming the limit's variable."""
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            # VmHWM, not ru_maxrss: Linux carries ru_maxrss over fork and exec, so under a
            # big pytest process it reports the parent's peak, not this command's
            "import re, sys; from lumifolia.cli import main; rc = main(sys.argv[1:]); "
            "hwm = re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()); "
            "print(hwm.group(1), file=sys.stderr); sys.exit(rc)",
            "sky",
            "make",
            "--sun-elevation",
            "30",
            "--width",
            "100000",
            "--out",
            str(tmp_path / "big.exr"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert "LUMIFOLIA_MAX_SKY_PIXELS" in err[0] and "--width 100000" in err[0]
    assert int(err[-1]) < 600_000  # peak RSS in KiB: < 0.6 GB (imports only)
    assert not (tmp_path / "big.exr").exists()


@pytest.mark.parametrize("model", ["hosek", "preetham"])
def test_make_model_choice_and_twilight(capsys, tmp_path, model):
    out = tmp_path / f"{model}.exr"
    d = run_json(
        capsys,
        ["sky", "make", "--sun-elevation", "25", "--sun-azimuth", "120", "--width", "1024"]
        + ["--model", model, "--out", str(out), "--json"],
    )
    assert d["model"] == model and d["regime"] == "day" and d["dni"] > 100
    assert np.isclose(d["ghi"], d["dhi"] + d["dni"] * np.sin(np.radians(25)), rtol=1e-9)
    img = load_hdr(out)
    e_up = irradiance_on_planes(img, np.array([0.0, 1.0, 0.0]))
    # the disk's pixels are normalised on the plane facing the sun; on the upward plane their
    # spread in elevation (±0.09° at 1024 px) leaves ≲ 1 % of the sun's share
    assert np.isclose(float(e_up @ [0.2126, 0.7152, 0.0722]), d["ghi"], rtol=0.01)
    if model == "hosek":
        # Heidelberg, 21 June 2024, 21:50 CEST: the sun is ≈ 3.5° below the horizon
        dusk = tmp_path / "dusk.exr"
        d = run_json(
            capsys,
            ["sky", "make", "--lat", "49.4", "--lon", "8.7", "--time", "2024-06-21T21:50+02:00"]
            + ["--width", "128", "--out", str(dusk), "--json"],
        )
        assert d["regime"] == "twilight" and -6 < d["sun"]["elevation_deg"] < 0
        assert d["dni"] == 0 and 0 < d["dhi"] < 5
        sky = load_hdr(dusk)
        assert sky[:32].mean(axis=(0, 1))[2] > sky[:32].mean(axis=(0, 1))[0]  # blue above


def test_console_entry_point(tmp_path):
    """The real process: exit code 2, one line on stderr, no traceback."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "lumifolia.cli",
            "sky",
            "info",
            str(tmp_path / "none.exr"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert "none.exr: file not found" in r.stderr and "Traceback" not in r.stderr
