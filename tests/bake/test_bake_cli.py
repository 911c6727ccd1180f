"""``lumifolia bake --json``: one JSON object with seconds, cache hits, counts and bytes."""

from __future__ import annotations

import json
from pathlib import Path

from lumifolia.cli import main


def _run(capsys, *argv) -> tuple[int, dict | None, str]:
    try:
        rc = main(["bake", *argv])
    except SystemExit as e:  # argparse refuses an option before the command runs
        rc = e.code
    cap = capsys.readouterr()
    return rc, (json.loads(cap.out) if rc == 0 else None), cap.err


def test_bake_cli_json_on_the_shipped_grove(capsys, tmp_path):
    args = ("grove", "--quality", "draft", "--no-lod", "--cache-dir", str(tmp_path), "--json")
    rc, first, _ = _run(capsys, *args)
    assert rc == 0
    c = first["counts"]
    # grove.csv: 69 plants of two species; no LOD → one level mesh each
    assert (c["species"], c["instances"], c["levels"]) == (2, 69, 2)
    assert 1 < c["clusters"] < 69
    assert c["terrain_vertices"] == 31 * 31  # 120 m at 4 m spacing
    assert set(first["seconds"]) == {"levels", "transfer", "terrain", "lighting", "total"}
    assert not any(first["cache_hits"].values())
    files = [Path(f) for f in first["files"].values()]
    assert all(f.is_file() and tmp_path in f.parents for f in files)
    assert first["bytes_on_disk"] == sum(f.stat().st_size for f in set(files)) > 0
    assert first["settings"]["prt_samples"] == 128
    rc, second, _ = _run(capsys, *args)
    assert rc == 0 and all(second["cache_hits"].values())
    assert second["bytes_on_disk"] == first["bytes_on_disk"]
    assert second["seconds"]["total"] < first["seconds"]["total"]
    # how it ran: the local engine, one worker; PRT ×2, terrain, lighting; all resumed the 2nd time
    assert (first["engine"], first["workers"], first["tasks"]) == ("local", 1, 4)
    assert first["resumed_tasks"] == 0 and second["resumed_tasks"] == second["tasks"] == 4
    assert 50 < first["peak_rss_mb"] < 16384
    # --crown-volume: the rest from the cache, one volume task per species on top
    rc, third, _ = _run(capsys, *args, "--crown-volume")
    assert rc == 0 and third["parts"]["volume"] == "0/2 from cache"
    assert (third["tasks"], third["resumed_tasks"]) == (6, 4) and third["seconds"]["volume"] > 0


def test_bake_cli_missing_scene_is_one_line_exit_2(capsys, tmp_path):
    rc, _, err = _run(capsys, str(tmp_path / "nope.toml"), "--json")
    assert rc == 2
    assert "nope.toml" in err and len(err.strip().splitlines()) == 1


def test_bake_cli_engine_options_are_checked_in_one_line(capsys, tmp_path):
    for argv, words in (
        (("--address", "127.0.0.1:6379"), "--engine ray"),
        (("--workers", "2"), "--engine ray"),
        (("--engine", "ray", "--workers", "0"), "--workers"),
        (("--engine", "spark"), "--engine"),
        # nothing listens on port 1: refused at once (Ray itself would retry for minutes)
        (("--engine", "ray", "--address", "127.0.0.1:1"), "cannot reach the Ray cluster"),
    ):
        rc, _, err = _run(capsys, "grove", "--cache-dir", str(tmp_path), *argv, "--json")
        assert rc == 2, argv
        assert words in err and len(err.strip().splitlines()) == 1, (argv, err)
