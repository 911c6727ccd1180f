"""The stage end to end: scene.env_sh, caching, terrain transfer, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia import sh
from lumifolia.cli import main
from lumifolia.envlight import prepare_scene_lighting, terrain_transfer
from lumifolia.envlight.ground import fibonacci_hemisphere


def test_prepare_returns_env_sh_and_caches(tmp_path):
    xz = np.stack(np.meshgrid(np.arange(5) * 3.0, np.arange(4) * 3.0), -1).reshape(-1, 2)
    s = flat_scene(xz, leaf_ball(n_leaves=120))
    r1 = prepare_scene_lighting(
        s, order=4, threshold=0.02, n_dirs=64, cache_dir=tmp_path, progress=False
    )
    assert r1.env_sh["ball"].shape == (20, 16, 3)
    assert s.env_sh is None  # the scene is only read; the bake carries the result
    assert np.array_equal(r1.env_sh["ball"], r1.reconstructed)
    assert not r1.cached and any(tmp_path.glob("env-*.npz"))
    for key in (
        "instances",
        "clusters",
        "storage_ratio",
        "irradiance_rel_error_mean",
        "irradiance_rel_error_max",
        "sh_rel_error_mean",
        "seconds_local_env",
        "seconds_clustering",
    ):
        assert key in r1.stats
    r2 = prepare_scene_lighting(
        s, order=4, threshold=0.02, n_dirs=64, cache_dir=tmp_path, progress=False
    )
    assert r2.cached and np.array_equal(r1.exact, r2.exact)
    # moving one plant changes the inputs: recomputed
    s.species[0].world_from_object[0, 0, 3] += 1.0
    r3 = prepare_scene_lighting(
        s, order=4, threshold=0.02, n_dirs=64, cache_dir=tmp_path, progress=False
    )
    assert not r3.cached


def test_terrain_transfer_darker_under_a_plant(tmp_path):
    s = flat_scene(
        [[0.0, 0.0]], leaf_ball(radius=2.0, center_y=2.5, n_leaves=1500), size=40.0, spacing=1.0
    )
    tv = terrain_transfer(s, order=5, n_dirs=64, cache_dir=tmp_path)
    assert tv.shape == (len(s.terrain.positions), 25)
    p = s.terrain.positions
    under = np.argmin(np.hypot(p[:, 0], p[:, 2]))
    far = np.argmax(np.hypot(p[:, 0], p[:, 2]))
    # open flat ground, constant sky (L00 = 2√π): T·L = ∫ cos over the hemisphere = π
    L = np.zeros(25)
    L[0] = 2 * np.sqrt(np.pi)
    e_far = tv[far] @ L
    e_under = tv[under] @ L
    assert e_far == pytest.approx(np.pi, rel=0.02)
    assert e_under < 0.6 * e_far
    # and matches the clamped cosine's projection in the open (few directions: loose)
    ref = sh.clamped_cosine_coeffs(np.array([[0.0, 1.0, 0.0]]), 5)[0]
    assert np.abs(tv[far] - ref)[:9].max() < 0.1
    assert len(fibonacci_hemisphere(64)) == 64


@pytest.fixture(scope="module")
def grove_cache(tmp_path_factory):
    """One cache for the CLI tests: plot reuses the environments stats computed."""
    return tmp_path_factory.mktemp("grove_cache")


def test_cli_stats_json_on_shipped_grove(capsys, grove_cache, monkeypatch):
    monkeypatch.setenv("LUMIFOLIA_CACHE", str(grove_cache))
    assert (
        main(["scene", "stats", "grove", "--threshold", "0.05", "--directions", "64", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["instances"] == 69 and 1 <= out["clusters"] <= 69
    assert out["neighbour_geometry"] == "full"  # a small scene uses the real meshes
    assert 0 <= out["irradiance_rel_error_mean"] <= out["irradiance_rel_error_max"]
    assert out["storage_ratio"] > 0


def test_cli_plot(tmp_path, grove_cache, monkeypatch, capsys):
    monkeypatch.setenv("LUMIFOLIA_CACHE", str(grove_cache))
    png = tmp_path / "plot.png"
    assert (
        main(
            [
                "scene",
                "plot",
                "grove",
                "--directions",
                "64",
                "--thresholds",
                "0.2,0.05,0.0",
                "--out",
                str(png),
                "--json",
            ]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 5000
    assert res["seconds_local_env"] > 0  # from the cache written by the stats test (its timing)
    pts = res["points"]
    assert [p["threshold"] for p in pts] == [0.2, 0.05, 0.0]
    assert pts[-1]["irradiance_rel_error_mean"] == 0.0 and pts[-1]["clusters"] == 69
