"""The compare command end to end on the tiny scene (real renderer, real Mitsuba)."""

from __future__ import annotations

import json
import math

import pytest

from lumifolia.cli import main

KEYS = [
    "flip_full",
    "flip_baseline",
    "relmse_full",
    "relmse_baseline",
    "leaf_luminance_ratio_full",
    "flip_hdr_full",
    "ssim_full",
    "bark_luminance_ratio_full",
    "ground_luminance_ratio_full",
]


def test_compare_tiny_writes_files_and_json(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(
        [
            "compare",
            "tiny",
            "--spp",
            "16",
            "--spp-per-pass",
            "8",
            "--width",
            "64",
            "--height",
            "48",
            "--out-dir",
            str(out),
            "--json",
        ]
    )
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert isinstance(r[k], float) and math.isfinite(r[k]), k
    assert 0.0 <= r["flip_full"] <= 1.0 and r["relmse_full"] >= 0.0
    # the same light on the same leaves: our full model within a factor 1.5 of the reference
    assert 0.67 < r["leaf_luminance_ratio_full"] < 1.5
    assert 0.8 < r["ground_luminance_ratio_full"] < 1.25
    for name in ("reference", "full", "baseline", "figure", "flip_full", "flip_baseline", "json"):
        assert (out / r["files"][name].split("/")[-1]).stat().st_size > 0
    assert r["seconds"]["reference"] > 0 and r["spp"] == 16
    # baked first (cached), drawn by the one renderer, which says what level drew each pixel
    assert r["seconds"]["bake"] > 0 and r["level_source"] == "renderer"
    non_sky = r["leaf_pixels"] + r["bark_pixels"] + r["ground_pixels"] + r["other_pixels"]
    assert sum(row["pixels"] + row["pixels_dropped"] for row in r["levels"]) <= 64 * 48
    assert sum(row["pixels"] for row in r["levels"]) > 0.9 * non_sky
    terrain = next(row for row in r["levels"] if row["level"] == "terrain")
    assert terrain["ground_luminance_ratio_full"] == pytest.approx(
        r["ground_luminance_ratio_full"], rel=0.05
    )
    assert (out / "levels.png").stat().st_size > 0


def test_compare_bad_scene_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text("this is [ not toml")
    assert main(["compare", str(bad), "--spp", "1", "--out-dir", str(tmp_path / "o")]) == 2
    assert "broken.toml" in capsys.readouterr().err


@pytest.mark.parametrize(
    "option", [["--spp", "0"], ["--width", "100000"], ["--height", "-1"], ["--max-depth", "0"]]
)
def test_compare_refuses_bad_numbers(tmp_path, capsys, option):
    with pytest.raises(SystemExit) as exc:  # argparse's range check exits from inside main
        main(["compare", "tiny", *option, "--out-dir", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert option[0] in err and len(err.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())  # nothing written


def test_compare_refuses_unknown_render_settings(tmp_path, capsys):
    assert main(["compare", "tiny", "--set", "bogus=1", "--out-dir", str(tmp_path)]) == 2
    assert "bogus" in capsys.readouterr().err


def test_compare_without_a_level_buffer_splits_by_the_lod_policy(tmp_path):
    """A renderer that returns only an image: the levels come from the LOD policy on the
    reference's first hits, and a uniformly scaled image shows the scale on every level."""
    import numpy as np

    from lumifolia.reference import scenes
    from lumifolia.reference.compare import compare
    from lumifolia.reference.pathtrace import render_reference

    scene = scenes.build("tiny")
    kw = dict(spp_per_pass=8, progress=False)
    ref = render_reference(scene, None, 64, 48, 8, **kw).image

    def half(baked, cam, w, h, mode):  # our "renderer": the reference at half brightness
        assert baked.scene is scene
        return 0.5 * ref

    r = compare(scene, None, 64, 48, 8, tmp_path / "o", renderer=half, **kw)
    assert r["level_source"] == "lod-policy"
    assert {row["level"] for row in r["levels"]} >= {"terrain"}
    for row in r["levels"]:
        assert row["pixels_dropped"] == 0  # the split comes from the reference's own hits
        for k, v in row.items():
            if "luminance_ratio" in k:
                assert v == pytest.approx(0.5, rel=1e-6), (row["level"], k)
    assert np.isclose(r["leaf_luminance_ratio_full"], 0.5)
