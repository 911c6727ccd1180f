"""The CLI: `lumifolia bench --json` keys and numbers, user errors exit 2."""

from __future__ import annotations

import json

from lumifolia.cli import main


def test_bench_json_cases(capsys, shared_data):
    pine = shared_data / "plants" / "quaternius" / "OBJ" / "Pine_1.obj"
    rc = main(
        [
            "bench",
            "--json",
            "--cases",
            "1,100",
            "--frames",
            "3",
            "--width",
            "96",
            "--height",
            "72",
            "--plant",
            str(pine),
            "--no-prt",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    r = json.loads(out)  # one JSON object, nothing else on stdout
    assert [c["plants"] for c in r["cases"]] == [1, 100]
    for c in r["cases"]:
        assert set(c) >= {"name", "plants", "median_ms", "p95_ms", "mode"}
        assert 0 < c["median_ms"] <= c["p95_ms"] < 60_000
    assert r["memory"]["peak_rss_mb"] > 10


def test_view_missing_scene_is_a_user_error(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":12345")  # past the display check; the scene fails first
    rc = main(["view", str(tmp_path / "nope.toml"), "--frames", "1"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "nope.toml" in err and "Traceback" not in err


def test_view_without_display_is_a_user_error(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "--frames", "1"]) == 2
    assert "DISPLAY" in capsys.readouterr().err


def test_bench_rejects_bad_sizes(capsys):
    rc = main(["bench", "--width", "0", "--cases", "1"])
    assert rc == 2
    assert "width" in capsys.readouterr().err
