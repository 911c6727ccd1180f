"""A damaged local-environment, interpolated-lighting or terrain cache file is a warning,
removed and recomputed (to the same numbers), never an error."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia.envlight import compute_local_environments, compute_terrain_transfer, scene_lighting


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _not_a_zip(path):
    path.write_bytes(b"this is not an npz file\n" * 10)


def _missing_field(path):
    """A readable zip with the right input hash but without the payload."""
    key = np.load(path)["hash"]
    with open(path, "wb") as f:
        np.savez(f, hash=key)


@pytest.fixture(scope="module")
def scene():
    xz = np.stack(np.meshgrid(np.arange(3) * 3.0, np.arange(2) * 3.0), -1).reshape(-1, 2)
    return flat_scene(xz, leaf_ball(n_leaves=60), size=30.0, spacing=3.0, order=3)


@pytest.mark.parametrize("damage", [_truncate, _not_a_zip])
def test_damaged_environment_cache_heals(scene, tmp_path, caplog, damage):
    env, _, cached, _ = compute_local_environments(
        scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False
    )
    assert not cached
    (path,) = tmp_path.glob("env-*.npz")
    damage(path)
    with caplog.at_level(logging.WARNING, logger="lumifolia.cache"):
        again, _, cached, _ = compute_local_environments(
            scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False
        )
    assert not cached and np.array_equal(env, again)
    assert any(
        "removed, recomputing" in r.getMessage() and path.name in r.getMessage()
        for r in caplog.records
    )
    # healed: the rewritten file is read back next time
    third, _, cached, _ = compute_local_environments(
        scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False
    )
    assert cached and np.array_equal(env, third)


@pytest.mark.parametrize("damage", [_truncate, _not_a_zip, _missing_field])
def test_damaged_terrain_cache_heals(scene, tmp_path, caplog, damage):
    tv, cached, path = compute_terrain_transfer(scene, 3, 32, cache_dir=tmp_path)
    assert not cached and path.is_file()
    # open flat ground under radiance 1 (the plants are small and far from most vertices)
    L = np.zeros(9)
    L[0] = 2 * np.sqrt(np.pi)
    assert np.median(tv @ L) == pytest.approx(np.pi, rel=0.03)
    damage(path)
    with caplog.at_level(logging.WARNING, logger="lumifolia.cache"):
        again, cached, _ = compute_terrain_transfer(scene, 3, 32, cache_dir=tmp_path)
    assert not cached and np.array_equal(tv, again)
    assert any(path.name in r.getMessage() for r in caplog.records)
    assert compute_terrain_transfer(scene, 3, 32, cache_dir=tmp_path)[1]


@pytest.mark.parametrize("damage", [_truncate, _not_a_zip, _missing_field])
def test_damaged_lighting_cache_heals(scene, tmp_path, damage):
    env, stats, cached, files = scene_lighting(
        scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False
    )
    assert not cached and all(f.is_file() for f in files)
    damage(files[0])
    again, stats2, cached, _ = scene_lighting(
        scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False
    )
    assert not cached and stats2["clusters"] == stats["clusters"]
    assert all(np.array_equal(env[k], again[k]) for k in env)
    assert scene_lighting(scene, 3, n_dirs=32, cache_dir=tmp_path, progress=False)[2]
