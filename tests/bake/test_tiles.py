"""The lighting part per tile (envlight/tiles.py) and the clustering merge (cluster.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bake.scenes import TINY, stand_scene
from lumifolia.bake import bake
from lumifolia.envlight import tiles as tl
from lumifolia.envlight.cluster import (
    cluster_environments,
    clustering_from_arrays,
    clustering_to_arrays,
    merge_clusterings,
)
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.prepare import choose_mode, scene_proxies


def test_plan_covers_every_instance_once_with_its_halo():
    rng = np.random.default_rng(3)
    pos = np.zeros((2000, 3))
    pos[:, [0, 2]] = rng.uniform(-50, 70, (2000, 2))
    size, halo = 25.0, 6.0
    tiles = tl.plan_tiles(pos, size, halo)
    rec = np.concatenate([t.receivers for t in tiles])
    assert np.array_equal(np.sort(rec), np.arange(2000))  # each instance in exactly one tile
    lo = pos[:, [0, 2]].min(0)
    for t in tiles:
        x0, z0 = lo + np.array(t.index) * size
        p = pos[:, [0, 2]]
        in_tile = (p[:, 0] >= x0) & (p[:, 0] < x0 + size) & (p[:, 1] >= z0) & (p[:, 1] < z0 + size)
        near = (
            (p[:, 0] >= x0 - halo)
            & (p[:, 0] <= x0 + size + halo)
            & (p[:, 1] >= z0 - halo)
            & (p[:, 1] <= z0 + size + halo)
        )
        assert np.array_equal(t.receivers, np.flatnonzero(in_tile))
        assert np.array_equal(t.members, np.flatnonzero(near | in_tile))  # brute force
        assert np.array_equal(t.members[t.local_receivers], t.receivers)
    with pytest.raises(ValueError):
        tl.plan_tiles(pos, 10.0, 11.0)


def _tile_envs(scene, size, halo, tmp_path):
    mode = choose_mode(scene)
    proxies = scene_proxies(scene)
    settings = tl.lighting_settings(TINY.sh_order, 128, mode)
    base = tl.base_scene(scene)
    out = np.zeros((scene.n_instances, TINY.sh_order**2, 3), np.float32)
    tiles = tl.plan_tiles(tl.instance_positions(scene), size, halo)
    for t in tiles:
        xf = tl.tile_transforms(scene, t)
        key = tl.tile_key(tl.base_key(base, proxies, settings), xf, t.local_receivers)
        r = tl.compute_tile(base, proxies, xf, t.local_receivers, settings, key, str(tmp_path))
        out[t.receivers] = np.load(r["path"])["env"]
    return out, tiles, mode, proxies


def test_a_halo_over_the_whole_scene_gives_the_untiled_environments(tmp_path):
    """With every instance in every tile's occlusion scene, a tile's environments are the
    untiled ones of its receivers (same rays, same neighbours, same sun grid)."""
    scene = stand_scene()
    tiled, tiles, mode, proxies = _tile_envs(scene, 10.0, 10.0, tmp_path)
    assert len(tiles) == 4 and all(len(t.members) == scene.n_instances for t in tiles)
    whole = local_environments_flat(scene, proxies, TINY.sh_order, 128, mode, progress=False)
    np.testing.assert_allclose(tiled, whole, rtol=1e-6, atol=1e-7 * np.abs(whole).max())


def test_a_narrow_halo_changes_only_what_lies_beyond_it(tmp_path):
    """Halo 0: a tile's border plants lose their neighbours outside the tile — more open sky,
    so brighter (DC) than untiled on average; a halo of two rows of plants repairs most of it."""
    scene = stand_scene()
    mode = choose_mode(scene)
    whole = local_environments_flat(
        scene, scene_proxies(scene), TINY.sh_order, 128, mode, progress=False
    )
    narrow, *_ = _tile_envs(scene, 6.0, 0.0, tmp_path / "a")
    wide, *_ = _tile_envs(scene, 6.0, 6.0, tmp_path / "b")
    dc = lambda e: e[:, 0, :].mean(1)  # noqa: E731
    err_narrow = np.abs(dc(narrow) - dc(whole)) / dc(whole)
    err_wide = np.abs(dc(wide) - dc(whole)) / dc(whole)
    assert err_narrow.max() > 0.01  # cutting neighbours away is visible
    assert err_wide.mean() < err_narrow.mean() / 3  # a halo of two rows of plants repairs it
    assert (dc(narrow) - dc(whole)).mean() > 0  # missing occluders: more sky


def test_merged_clusterings_keep_every_cluster_a_mean_of_its_members():
    rng = np.random.default_rng(0)
    n = 600
    pos = np.zeros((n, 3))
    pos[:, [0, 2]] = rng.uniform(0, 100, (n, 2))
    env = np.zeros((n, 9, 3), np.float32)
    env[:, 0] = 1.0 + 0.5 * np.sin(pos[:, [0]] / 15.0) + 0.02 * rng.random((n, 1))
    env[:, 2] = 0.4 * env[:, 0] * np.cos(pos[:, [2]] / 20.0)
    env[:, 4:] = 0.05 * rng.random((n, 5, 3))
    left = np.flatnonzero(pos[:, 0] < 50)
    right = np.flatnonzero(pos[:, 0] >= 50)
    parts = [
        cluster_environments(pos[m], env[m], 0.04, "max", high_band_factor=2.0, low_order=2)
        for m in (left, right)
    ]
    parts = [clustering_from_arrays(clustering_to_arrays(p)) for p in parts]  # cache round trip
    merged = merge_clusterings(parts, [left, right], n)
    assert merged.n_clusters == parts[0].n_clusters + parts[1].n_clusters
    assert merged.high.n_clusters == parts[0].high.n_clusters + parts[1].high.n_clusters
    for c in range(merged.n_clusters):
        members = merged.labels == c
        assert members.any()
        # bands l < 2 (rows 0–3) are the members' mean, bands l ≥ 2 the coarse cluster's
        np.testing.assert_allclose(merged.maps[c, :4], env[members, :4].mean(0), rtol=1e-5)
        hc = merged.high_of_cluster[c]
        np.testing.assert_allclose(
            merged.maps[c, 4:], env[merged.high.labels == hc, 4:].mean(0), rtol=1e-5, atol=1e-7
        )
    # a region's instances never share a cluster with the other region's
    assert set(merged.labels[left]).isdisjoint(merged.labels[right])


def test_tiled_bake_lights_every_instance(tmp_path, monkeypatch):
    monkeypatch.setattr(tl, "MIN_TILED_INSTANCES", 10)
    monkeypatch.setattr(tl, "TILE_SIZE", 6.0)
    monkeypatch.setattr(tl, "HALO", 3.0)
    scene = stand_scene()
    s = replace(TINY, lod=False)
    b = bake(scene, s, cache_dir=tmp_path)
    st = b.report["lighting"]
    assert st["tiles"] == 9 and st["halo_m"] == 3.0
    L = np.asarray(scene.sky.sh)[0, 0]
    for sp in scene.species:
        env = b.environment(sp.name)
        assert env.shape == (sp.count, TINY.sh_order**2, 3)
        # ground albedo 0.3 below, leaves above: less than the open sky, more than ground alone
        dc = env[:, 0, :].mean(1) / L
        assert np.all(dc < 1.0) and np.all(dc > 0.3), (sp.name, dc)
    assert 0 < st["irradiance_rel_error_mean"] <= st["irradiance_rel_error_max"] < 0.2
    again = bake(scene, s, cache_dir=tmp_path)
    assert (
        again.cache_hits["lighting"]
        and again.report["engine"]["resumed_tasks"] == (again.report["engine"]["tasks"])
    )
    for sp in scene.species:
        assert np.array_equal(again.environment(sp.name), b.environment(sp.name))


def test_tiled_bake_keeps_a_relight_operator(tmp_path, monkeypatch):
    """relight=True on a tiled bake: the operator over the merged clustering; relit under the
    baked sky it gives back the baked environments as closely as the untiled bake's operator
    does (at these tiny settings both are ~3 % off on average, ~10-14 % facing down)."""
    from lumifolia.bake.relight import relight
    from lumifolia.envlight.metrics import irradiance_features

    def errors(b):
        lit = relight(b, b.scene.sky, cache_dir=tmp_path)
        out = []
        for sp in b.scene.species:
            e0 = irradiance_features(b.environment(sp.name).astype(np.float64)).mean(0)
            e1 = irradiance_features(lit.environment(sp.name).astype(np.float64)).mean(0)
            out.append(np.abs(e1 - e0) / np.abs(e0))
        return np.concatenate(out)

    scene = stand_scene()
    settings = replace(TINY, lod=False, relight=True)
    untiled = errors(bake(scene, settings, cache_dir=tmp_path / "untiled"))
    monkeypatch.setattr(tl, "MIN_TILED_INSTANCES", 10)
    monkeypatch.setattr(tl, "TILE_SIZE", 6.0)
    monkeypatch.setattr(tl, "HALO", 3.0)
    b = bake(scene, settings, cache_dir=tmp_path)
    assert b.report["lighting"]["tiles"] == 9
    assert b.relight is not None
    tiled = errors(b)
    assert tiled.mean() < 0.05 and tiled.max() < 0.2, tiled
    assert tiled.mean() <= 1.5 * untiled.mean() + 0.005, (tiled, untiled)
    off = bake(scene, replace(TINY, lod=False), cache_dir=tmp_path)
    assert off.relight is None


def test_tiled_relightable_bakes_share_clusters_relit_equals_fresh(
    tmp_path, monkeypatch, shared_data
):
    """Relightable tiles cluster on the sky-independent signature, as the untiled bake does:
    a fresh tiled bake under another captured sky (its sun at a stored direction) has the same
    clusters and weights as the tiled bake under kloofendal, and relighting that bake gives
    the fresh one's environments to 1e-4 though the light changed a lot. (The halo spans the
    stand, so the tiles see what the operator's whole-scene pass sees: what is compared is the
    relighting, not the halo's cut.)"""
    from lumifolia.bake.relight import relight
    from lumifolia.envlight.sundirs import SunDirections
    from lumifolia.sky import load_skylight

    monkeypatch.setattr(tl, "MIN_TILED_INSTANCES", 10)
    monkeypatch.setattr(tl, "TILE_SIZE", 10.0)
    monkeypatch.setattr(tl, "HALO", 10.0)
    skies = shared_data / "skies"
    sky_a = load_skylight(skies / "kloofendal_48d_partly_cloudy_puresky_1k.hdr", sh_order=3)
    settings = replace(TINY, lod=False, relight=True, relight_members=64)
    a = bake(replace(stand_scene(), sky=sky_a), settings, cache_dir=tmp_path / "a")
    st = a.report["lighting"]
    assert st["tiles"] == 4 and st["clustering_features"] == "signature"
    sky_b = load_skylight(skies / "noon_grass_1k.hdr", sh_order=3)
    sd = SunDirections()
    d = sd.directions()[3 * sd.n_azimuth + 5].astype(np.float32)
    sky_b = replace(sky_b, sun=replace(sky_b.sun, direction=d))
    fresh = bake(replace(a.scene, sky=sky_b), settings, cache_dir=tmp_path / "b")
    assert fresh.report["lighting"]["clusters"] == st["clusters"]
    assert np.array_equal(fresh.relight.index, a.relight.index)
    assert np.array_equal(fresh.relight.weights, a.relight.weights)
    out = relight(a, sky_b)
    scale = max(np.abs(v).max() for v in fresh.env_sh.values())
    for k in a.env_sh:
        np.testing.assert_allclose(out.env_sh[k], fresh.env_sh[k], rtol=1e-4, atol=1e-4 * scale)
        assert np.abs(out.env_sh[k] - a.env_sh[k]).max() > 0.05 * scale
