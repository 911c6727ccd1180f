"""The bake on Ray: the same arrays as the local engine, and resumes from finished tasks.

One local Ray cluster of 2 workers for the module (``ray.init(num_cpus=2)``: CI has two
cores), shut down after. The stand scene is cut into 9 lighting tiles and 16 terrain tiles
(tile sizes and threshold shrunk in the driver, where the plan is made), so every kind of
task runs: PRT and the crown volume per species, 16 terrain tiles, 9 tile tasks, 9
interpolation tasks and 2 impostor captures (GL in a worker).
"""

from __future__ import annotations

import numpy as np
import pytest
import ray  # the [ray] extra: CI installs it, so these tests run there (never skipped)

from bake.scenes import TINY, stand_scene
from lumifolia.bake import bake
from lumifolia.bake.report import summary
from lumifolia.envlight import terrain_tiles as tt
from lumifolia.envlight import tiles as tl


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=128 * 2**20)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tl, "MIN_TILED_INSTANCES", 10)
        mp.setattr(tl, "TILE_SIZE", 6.0)
        mp.setattr(tl, "HALO", 3.0)
        mp.setattr(tt, "TILE_SIZE", 10.0)
        mp.setattr(tt, "HALO", 5.0)
        yield
    ray.shutdown()


@pytest.fixture(scope="module")
def scene():
    return stand_scene()


@pytest.fixture(scope="module")
def local_bake(cluster, scene, tmp_path_factory):
    return bake(scene, TINY, cache_dir=tmp_path_factory.mktemp("local"), crown_volume=True)


def arrays(b) -> dict[str, np.ndarray]:
    out = {"terrain": b.terrain_transfer}
    for name, bs in b.species.items():
        out[f"env:{name}"] = b.env_sh[name]
        for k, tr in enumerate(bs.transfers):
            out[f"shadowed:{name}:{k}"] = tr.shadowed
            out[f"inter:{name}:{k}"] = tr.interreflected
        out[f"volume:{name}"] = bs.volume.coeffs
        for f in ("albedo", "normal", "transmit", "transfer"):
            if getattr(bs.impostor, f, None) is not None:
                out[f"impostor.{f}:{name}"] = np.asarray(getattr(bs.impostor, f))
    return out


def test_ray_gives_the_local_arrays_bit_for_bit(local_bake, scene, tmp_path):
    r = bake(scene, TINY, engine="ray", cache_dir=tmp_path, crown_volume=True)
    a, b = arrays(local_bake), arrays(r)
    assert set(a) == set(b) and len(a) > 10
    for k in a:
        # every task is the same function on the same inputs, reduced in the same order
        assert np.array_equal(a[k], b[k]), k
    s = summary(r)
    assert s["engine"] == "ray" and s["workers"] == 2
    assert s["tasks"] == 2 + 2 + 16 + 9 + 9 + 2 and s["resumed_tasks"] == 0
    terrain = [k for k in r.report["engine"]["task_seconds"] if k.startswith("terrain")]
    assert len(terrain) == 16 and all(k.startswith("terrain:tile:") for k in terrain)
    pids = s["worker_peak_rss_mb"]
    assert len(pids) >= 2  # the tasks ran in more than one worker process
    assert s["peak_rss_mb"] > 0 and all(v > 0 for v in pids.values())
    assert summary(local_bake)["engine"] == "local"


class Interrupt(Exception):
    pass


def test_interrupted_ray_bake_resumes_from_finished_tasks(local_bake, scene, tmp_path):
    seen: list[str] = []

    def stop_after_five(outcome, done, total):
        seen.append(outcome.key)
        if done == 5:
            raise Interrupt  # the driver stops here, like Ctrl-C; the rest is cancelled

    with pytest.raises(Interrupt):
        bake(
            scene,
            TINY,
            engine="ray",
            cache_dir=tmp_path,
            progress=stop_after_five,
            crown_volume=True,
        )
    assert len(seen) == 5
    again = bake(scene, TINY, engine="ray", cache_dir=tmp_path, crown_volume=True)
    rep = again.report["engine"]
    # at least the five finished tasks came from the cache (tasks still running when the
    # driver stopped may have finished too); the rest was computed
    assert 5 <= rep["resumed_tasks"] < rep["tasks"]
    for key in seen:
        if key.startswith("transfer:"):
            assert again.cache_hits[f"{key}:0"]
    a, b = arrays(local_bake), arrays(again)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
