"""`lumifolia prt`: JSON report on a built-in species, reuse from the cache, user errors exit 2."""

from __future__ import annotations

import json

import pytest

from lumifolia.cli import main


def test_prt_json_report_and_cache(tmp_path, capsys):
    args = [
        "prt",
        "grass",
        "--samples",
        "64",
        "--bounces",
        "1",
        "--order",
        "3",
        "--cache-dir",
        str(tmp_path),
        "--no-progress",
        "--json",
    ]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "seconds",
        "vertices",
        "rays",
        "rays_per_second",
        "raw_embree_rays_per_second",
        "raw_embree_input_rays_per_second",
        "ratio_to_raw",
        "crop",
        "cache",
        "order",
        "cached",
    ):
        assert key in out, key
    assert out["cached"] is False and out["order"] == 3
    assert out["rays"] >= out["vertices"] * 64 // 2  # each vertex traces at least a hemisphere
    assert out["rays_per_second"] > 0 and out["raw_embree_rays_per_second"] > 0
    assert out["raw_embree_input_rays_per_second"] > 0 and out["ratio_to_raw"] > 0
    assert out["crop"]["cut_faces"] > 0  # grass blades are cut-outs (rounded tips)
    assert (tmp_path / out["cache"].split("/")[-1]).is_file()
    assert main(args) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["cached"] is True and again["cache"] == out["cache"]


def test_prt_bad_input_exits_2(tmp_path, capsys):
    assert main(["prt", str(tmp_path / "nope.obj"), "--json"]) == 2
    assert "nope.obj" in capsys.readouterr().err
    # --order is range-checked while parsing: argparse exits 2 from inside main.
    with pytest.raises(SystemExit) as exc:
        main(["prt", "grass", "--order", "0", "--json"])
    assert exc.value.code == 2
    assert "--order" in capsys.readouterr().err
