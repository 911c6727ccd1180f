"""Two `lumifolia prt` runs of one plant at once on one cache (issue 16): both succeed, the
cache entry is whole and bit-identical to a run made alone, and nothing temporary is left."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lumifolia.cache import load_npz

ARGS = ["prt", "grass", "--samples", "64", "--order", "3", "--bounces", "1", "--no-progress"]


def _env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env.update(HOME=str(tmp_path / "home"), LUMIFOLIA_CACHE=str(tmp_path / "cache"))
    return env


def test_two_prt_runs_at_once_share_one_cache(tmp_path):
    shared = tmp_path / "shared"
    alone = tmp_path / "alone"
    cmd = [sys.executable, "-m", "lumifolia.cli", *ARGS, "--json", "--cache-dir"]
    runs = [
        subprocess.Popen(
            [*cmd, str(shared)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(tmp_path),
        )
        for _ in range(2)
    ]
    results = []
    for p in runs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        results.append(json.loads(out))
    serial = subprocess.run(
        [*cmd, str(alone)], capture_output=True, text=True, env=_env(tmp_path), timeout=300
    )
    assert serial.returncode == 0, serial.stderr
    reference = json.loads(serial.stdout)

    assert results[0]["cache"] == results[1]["cache"]
    for r in results:
        assert r["vertices"] == reference["vertices"] and r["rays"] == reference["rays"]
    a = load_npz(results[0]["cache"])  # whole: a damaged entry would not load
    b = load_npz(reference["cache"])
    assert Path(results[0]["cache"]).name == Path(reference["cache"]).name  # same content hash
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not [p for p in shared.rglob("*") if ".tmp" in p.name]
    # and a third run finds the entry the two wrote
    again = subprocess.run(
        [*cmd, str(shared)], capture_output=True, text=True, env=_env(tmp_path), timeout=300
    )
    assert again.returncode == 0 and json.loads(again.stdout)["cached"] is True, again.stderr


def test_two_bakes_of_one_scene_at_once_share_one_cache(tmp_path):
    """Both bakes succeed and agree; a third finds every part cached (every entry whole)."""
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("mbi", root / "scripts" / "make_bad_inputs.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules["mbi"] = gen
    spec.loader.exec_module(gen)
    (tmp_path / "plants.csv").write_text(gen.CSV)
    scene = gen._scene(tmp_path / "scene.toml")
    cache = tmp_path / "bake-cache"
    cmd = [sys.executable, "-m", "lumifolia.cli", "bake", str(scene), "--quality", "draft"]
    cmd += ["--no-lod", "--cache-dir", str(cache), "--json"]
    runs = [
        subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp_path)
        )
        for _ in range(2)
    ]
    results = []
    for p in runs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        results.append(json.loads(out))
    # ("parts" says what each found cached: it differs when one reuses the other's entries)
    assert (
        results[0]["scene"] == results[1]["scene"]
        and results[0]["parts"].keys() == results[1]["parts"].keys()
    )
    again = subprocess.run(cmd, capture_output=True, text=True, env=_env(tmp_path), timeout=300)
    assert again.returncode == 0, again.stderr
    hits = json.loads(again.stdout)["cache_hits"]
    assert hits and all(hits.values()), hits
    assert not [p for p in cache.rglob("*") if ".tmp" in p.name]
    for entry in cache.rglob("*.npz"):
        load_npz(entry)  # every entry is a whole file
