"""bake(): cached and bit-identical on a second run, the Scene untouched, resumable after an
interruption, transfers sized to every level, and the baked light right on analytic cases."""

from __future__ import annotations

import numpy as np
import pytest

from bake.scenes import TINY, snapshot, two_species_scene
from lumifolia import sh
from lumifolia.bake import bake
from lumifolia.bake import run as bake_run
from lumifolia.bake.engine import tasks as engine_tasks
from lumifolia.errors import LumifoliaError


@pytest.fixture(scope="module")
def scene():
    return two_species_scene()


@pytest.fixture(scope="module")
def baked_twice(scene, tmp_path_factory):
    root = tmp_path_factory.mktemp("bake_cache")
    before = snapshot(scene)
    first = bake(scene, TINY, cache_dir=root)
    second = bake(scene, TINY, cache_dir=root)
    return root, before, first, second


def _arrays(b) -> dict[str, np.ndarray]:
    out = {"terrain": b.terrain_transfer}
    for name, env in b.env_sh.items():
        out[f"env:{name}"] = env
    for name, bs in b.species.items():
        for k, (lvl, tr) in enumerate(zip(bs.levels, bs.transfers, strict=True)):
            out[f"{name}:{k}:shadowed"] = tr.shadowed
            out[f"{name}:{k}:inter"] = tr.interreflected
            out[f"{name}:{k}:positions"] = np.concatenate([p.positions for p in lvl.parts])
        out[f"{name}:impostor"] = bs.impostor.albedo
    return out


def test_second_bake_is_all_cache_hits_and_bit_identical(baked_twice):
    _, _, first, second = baked_twice
    parts = {
        "terrain",
        "lighting",
        "impostor:ball",
        "impostor:grass",
        *(f"transfer:{n}:{k}" for n in ("ball", "grass") for k in (0, 1)),
    }
    assert set(first.cache_hits) == parts == set(second.cache_hits)
    assert not any(first.cache_hits.values())
    assert all(second.cache_hits.values())
    a, b = _arrays(first), _arrays(second)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
    for part in ("levels", "transfer", "terrain", "lighting", "impostors", "total"):
        assert first.timings[part] >= 0.0
    # the cache makes the second run cheaper than the first
    assert second.timings["total"] < first.timings["total"]


def test_bake_leaves_the_scene_unchanged(baked_twice, scene):
    _, before, first, _ = baked_twice
    after = snapshot(scene)
    assert before.keys() == after.keys()
    for k in before:
        assert np.array_equal(before[k], after[k]), k
    assert scene.env_sh is None and first.env_sh is not None
    assert first.scene is scene


def test_transfers_match_each_level(baked_twice):
    _, _, first, _ = baked_twice
    for name, bs in first.species.items():
        assert len(bs.levels) == len(bs.transfers) == 2
        assert bs.levels[1].n_triangles < bs.levels[0].n_triangles, name
        for lvl, tr in zip(bs.levels, bs.transfers, strict=True):
            assert tr.shadowed.shape == (lvl.n_vertices, 2, TINY.sh_order**2)
            assert tr.interreflected.shape == (lvl.n_vertices, 2, TINY.sh_order**2, 3)
        grid_px = TINY.impostor_grid * TINY.impostor_px
        assert bs.impostor.albedo.shape[:2] == (grid_px, grid_px)
        assert 0.0 < bs.impostor.coverage() < 1.0


def test_baked_light_analytic(baked_twice, scene):
    """Open flat ground under a uniform sky: E = π L. Plants' environments: the upper
    hemisphere's sky is occluded by neighbours only a little, the lower one sees the ground
    (albedo 0.3 × π L / π): the DC term lies between ground-only and the full sky."""
    _, _, b, _ = baked_twice
    n2 = TINY.sh_order**2
    L = np.zeros(n2)
    L[0] = 2 * np.sqrt(np.pi)  # radiance 1 everywhere
    p = scene.terrain.positions
    far = np.argmax(np.hypot(p[:, 0] - 1.5, p[:, 2] - 1.5))
    assert b.terrain_transfer.shape == (len(p), n2)
    assert b.terrain_transfer[far] @ L == pytest.approx(np.pi, rel=0.03)
    ref = sh.clamped_cosine_coeffs(np.array([[0.0, 1.0, 0.0]]), TINY.sh_order)[0]
    assert np.abs(b.terrain_transfer[far] - ref).max() < 0.1
    for name, sp in ((s.name, s) for s in scene.species):
        env = b.environment(name)
        assert env.shape == (sp.count, n2, 3)
        dc = env[:, 0, :] / L[0]  # mean radiance over the sphere
        assert np.all(dc < 1.0) and np.all(dc > 0.5 * (1 + 0.3) * 0.5), (name, dc)


def test_interrupted_bake_resumes(scene, tmp_path, monkeypatch):
    calls = {"n": 0}
    real = engine_tasks.lighting_task

    def failing(*args, **kwargs):
        calls["n"] += 1
        raise RuntimeError("power cut")

    monkeypatch.setattr(engine_tasks, "lighting_task", failing)
    # a task's failure is one error naming the task and the cause
    with pytest.raises(LumifoliaError, match="bake task lighting failed: RuntimeError: power cut"):
        bake(scene, TINY, cache_dir=tmp_path)
    assert calls["n"] == 1
    monkeypatch.setattr(engine_tasks, "lighting_task", real)
    resumed = bake(scene, TINY, cache_dir=tmp_path)
    # what was done before the failure comes from the cache, the rest is computed
    assert all(v for k, v in resumed.cache_hits.items() if k.startswith("transfer:"))
    assert resumed.cache_hits["terrain"]
    assert not resumed.cache_hits["lighting"]
    assert not resumed.cache_hits["impostor:ball"]
    clean = bake(scene, TINY, cache_dir=tmp_path / "clean")
    a, b = _arrays(resumed), _arrays(clean)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_switches_leave_parts_out(scene, tmp_path):
    from dataclasses import replace

    b = bake(
        scene, replace(TINY, local_env=False, terrain_prt=False, lod=False), cache_dir=tmp_path
    )
    assert b.env_sh is None and b.terrain_transfer is None
    assert set(b.cache_hits) == {"transfer:ball:0", "transfer:grass:0"}
    for bs in b.species.values():
        assert len(bs.levels) == 1 and bs.impostor is None
    # open sky for every instance when no environments were baked
    assert np.array_equal(b.environment("ball")[2], np.asarray(scene.sky.sh, np.float32)[:9])


def test_memory_estimate_grows_with_instances_and_refuses_before_work(scene, tmp_path, monkeypatch):
    """The up-front estimate scales with the instances; over the memory limit the bake is
    refused at once, naming the scene and the limit's variable, with nothing written."""
    from dataclasses import replace

    from lumifolia.errors import LumifoliaError

    def repeated(k):
        out = replace(scene, species=[replace(sp) for sp in scene.species])
        for sp in out.species:
            sp.world_from_object = np.repeat(sp.world_from_object, k, axis=0)
        return out

    small = bake_run.memory_estimate(scene, TINY)
    big = bake_run.memory_estimate(repeated(10), TINY)
    assert small > 0
    n2 = TINY.sh_order**2
    per_instance = bake_run.ENV_SAMPLE_BYTES + bake_run.ENV_COPIES * n2 * 3 * 8
    assert big - small == pytest.approx(9 * scene.n_instances * per_instance, rel=1e-9)

    huge = repeated(4000)  # tens of thousands of instances: over a 64 MiB limit
    assert bake_run.memory_estimate(huge, TINY) > 64 * 2**20
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "64")
    root = tmp_path / "cache"
    with pytest.raises(LumifoliaError) as err:
        bake(huge, TINY, cache_dir=root)
    assert "LUMIFOLIA_MAX_MEMORY_MB" in str(err.value) and "baking scene" in str(err.value)
    assert not root.exists()  # refused before the cache folder was even made


def test_unwritable_cache_is_refused_before_work(scene, tmp_path):
    from lumifolia.errors import LumifoliaError

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(LumifoliaError) as err:
        bake(scene, TINY, cache_dir=blocker / "cache")
    assert "bake cache folder" in str(err.value)
