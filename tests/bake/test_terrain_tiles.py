"""The terrain transfer per tile (envlight/terrain_tiles.py, bake/engine/terrain.py).

The stand scene (36 leaf balls and 6 grass tufts on a 40 m ground of 4 m cells) has a coarse
terrain next to its crowns, so the transfer uses the hat-function lattice (13 subdivisions a
face): the tiled reduction is tested on the path that mixes samples across tile borders.
"""

from __future__ import annotations

import numpy as np
import pytest

from bake.scenes import TINY, stand_scene
from lumifolia import sh
from lumifolia.bake import bake
from lumifolia.bake.report import summary
from lumifolia.envlight import terrain_tiles as tt
from lumifolia.envlight import tiles as tl
from lumifolia.envlight.prepare import compute_terrain_transfer, scene_proxies

ORDER, DIRS = 3, 64


@pytest.fixture(scope="module")
def stand():
    s = stand_scene()
    pr = scene_proxies(s)
    smp = tt.samples(s, tt.sample_spacing(s, pr))
    ref = compute_terrain_transfer(s, ORDER, DIRS, use_cache=False)[0]
    return s, pr, smp, ref


def tiled_transfer(s, pr, smp, size, halo, cache):
    origin = s.terrain.positions[:, [0, 2]].astype(np.float64).min(0)
    tiles = tt.plan(smp.pts, tl.instance_positions(s)[:, [0, 2]], origin, size, halo)
    base = tl.base_scene(s)
    key0 = tt.base_key(base, pr, ORDER, DIRS, size, halo)
    vals = np.zeros((len(smp.pts), ORDER**2), np.float32)
    for t in tiles:
        xf = tl.tile_transforms(s, t)
        p, n = smp.pts[t.samples], smp.nrm[t.samples]
        r = tt.compute_tile(base, pr, xf, p, n, ORDER, DIRS, tt.tile_key(key0, xf, p, n), cache)
        vals[t.samples] = r["transfer"]
    return tt.assemble(smp, vals), tiles


def test_samples_are_the_untiled_lattice(stand):
    s, pr, smp, _ = stand
    assert smp.n_vertices == len(s.terrain.positions)
    assert (smp.m > 1).all()  # the lattice path, not point samples only
    # the hat weights of every face's lattice and corners sum to its area (quadrature of 1)
    corner = smp.area / (3.0 * smp.m**2) * 3
    per_face = np.bincount(smp.sf, smp.sw, len(smp.faces)) + corner
    assert np.allclose(per_face, smp.area, rtol=1e-12)


def test_plan_puts_every_sample_in_one_tile_with_the_plants_within_its_halo(stand):
    s, _, smp, _ = stand
    xz = tl.instance_positions(s)[:, [0, 2]]
    origin = s.terrain.positions[:, [0, 2]].min(0)
    size, halo = 10.0, 3.0
    tiles = tt.plan(smp.pts, xz, origin, size, halo)
    got = np.sort(np.concatenate([t.samples for t in tiles]))
    assert np.array_equal(got, np.arange(len(smp.pts)))
    for t in tiles:
        x0, z0 = origin + np.array(t.index) * size
        p = smp.pts[t.samples][:, [0, 2]]
        tol = 1e-9  # lattice points on the terrain's edge, rounded just outside it
        assert (p >= np.array([x0, z0]) - tol).all()
        assert (p <= np.array([x0, z0]) + size + tol).all()
        want = np.flatnonzero(
            (xz[:, 0] >= x0 - halo)
            & (xz[:, 0] <= x0 + size + halo)
            & (xz[:, 1] >= z0 - halo)
            & (xz[:, 1] <= z0 + size + halo)
        )
        assert np.array_equal(t.members, want)  # brute force over every plant


def test_one_tile_over_the_whole_terrain_is_the_untiled_transfer_bit_for_bit(stand, tmp_path):
    s, pr, smp, ref = stand
    tv, tiles = tiled_transfer(s, pr, smp, 100.0, 0.0, str(tmp_path))
    assert len(tiles) == 1 and len(tiles[0].members) == s.n_instances
    assert np.array_equal(tv, ref)


def test_a_halo_lets_in_only_the_sky_behind_plants_beyond_it(stand, tmp_path):
    """Missing occluders can only let more sky through: the tiled transfer's irradiance
    under a uniform sky is ≥ the untiled one at every vertex, by less the wider the halo, and
    equal where the halo holds every plant."""
    s, pr, smp, ref = stand
    uniform = np.zeros(ORDER**2)
    uniform[0] = 1.0 / sh.eval_basis(np.array([[0.0, 1.0, 0.0]]), 1)[0, 0]  # L = 1 everywhere
    e_ref = ref @ uniform
    gaps = []
    for halo in (0.0, 3.0, 10.0):
        tv, tiles = tiled_transfer(s, pr, smp, 10.0, halo, str(tmp_path))
        e = tv @ uniform
        assert (e >= e_ref - 2e-6).all(), halo
        assert (e <= np.pi + 1e-4).all()  # never more than the open sky's π·L
        gaps.append(float(np.mean(e - e_ref)))
        assert len(tiles) == 16
    assert gaps[0] > gaps[1] > gaps[2] >= 0.0
    assert gaps[0] > 0.01 and gaps[2] < 0.2 * gaps[0]


def test_a_tile_without_plants_sees_the_open_sky(stand, tmp_path):
    """No plant within the halo: the tile task still works (OcclusionScene with no
    instances), and flat ground gets the clamped cosine exactly (its control variate)."""
    s, pr, smp, _ = stand
    base = tl.base_scene(s)
    flat = np.flatnonzero(smp.nrm[:, 1] > 1 - 1e-9)[:50]
    xf = [np.zeros((0, 4, 4), np.float32) for _ in s.species]
    r = tt.compute_tile(base, pr, xf, smp.pts[flat], smp.nrm[flat], ORDER, DIRS, "k", str(tmp_path))
    cc = sh.clamped_cosine_coeffs(np.array([[0.0, 1.0, 0.0]]), ORDER)[0]
    assert np.allclose(r["transfer"], cc[None], atol=1e-6)


def test_tile_cache_heals_and_resumes(stand, tmp_path):
    s, pr, smp, _ = stand
    base = tl.base_scene(s)
    sel = np.arange(0, len(smp.pts), 97)
    xf = [np.asarray(ps.world_from_object) for ps in s.species]
    args = (base, pr, xf, smp.pts[sel], smp.nrm[sel], ORDER, DIRS, "key-a", str(tmp_path))
    a = tt.compute_tile(*args)
    b = tt.compute_tile(*args)
    assert not a["cached"] and b["cached"] and np.array_equal(a["transfer"], b["transfer"])
    with open(a["path"], "r+b") as f:  # a damaged entry: cut short
        f.truncate(100)
    c = tt.compute_tile(*args)
    assert not c["cached"] and np.array_equal(a["transfer"], c["transfer"])


def test_tiled_bake_uses_terrain_tiles(tmp_path, monkeypatch):
    """Above the tiling threshold the bake's terrain part is one task per tile; with one tile
    over the whole ground it equals the untiled part."""
    s = stand_scene()
    monkeypatch.setattr(tl, "MIN_TILED_INSTANCES", 10)
    monkeypatch.setattr(tt, "TILE_SIZE", 10.0)
    monkeypatch.setattr(tt, "HALO", 10.0)
    b = bake(s, TINY, cache_dir=tmp_path)
    keys = [k for k in b.report["engine"]["task_seconds"] if k.startswith("terrain")]
    assert len(keys) == 16 and all(k.startswith("terrain:tile:") for k in keys)
    rep = summary(b)["terrain"]
    assert rep["tiles"] == 16 and rep["tile_size_m"] == 10.0 and rep["halo_m"] == 10.0
    ref = compute_terrain_transfer(s, TINY.sh_order, 64, use_cache=False)[0]
    d = b.terrain_transfer - ref
    assert d.shape == ref.shape and (d[:, 0] >= -2e-6).all() and np.abs(d).max() < 0.01
    again = bake(s, TINY, cache_dir=tmp_path)
    assert again.cache_hits["terrain"]
    assert np.array_equal(again.terrain_transfer, b.terrain_transfer)
    monkeypatch.setattr(tt, "TILE_SIZE", 100.0)
    monkeypatch.setattr(tt, "HALO", 0.0)
    one = bake(s, TINY, cache_dir=tmp_path)
    assert np.array_equal(one.terrain_transfer, ref)


def test_a_tile_task_holds_only_its_neighbourhood(stand, tmp_path):
    """The memory bound: plants beyond a tile's halo never enter its task. Adding 3,000
    plants 150–250 m away leaves the stand's tiles' members, keys and transfers as they were."""
    from dataclasses import replace

    from lumifolia.scene.placement import instance_transforms
    from lumifolia.scene.types import PlacedSpecies

    s, pr, smp, _ = stand
    rng = np.random.default_rng(5)
    far = rng.uniform(150.0, 250.0, (3000, 2)) * rng.choice([-1.0, 1.0], (3000, 2))
    m = instance_transforms(far[:, 0], np.zeros(3000), far[:, 1], np.zeros(3000), np.ones(3000))
    grass = s.species[1]
    big = replace(
        s,
        species=[
            s.species[0],
            PlacedSpecies(grass.name, grass.model, np.concatenate([grass.world_from_object, m])),
        ],
    )
    origin = s.terrain.positions[:, [0, 2]].astype(np.float64).min(0)
    size, halo = 10.0, 10.0
    small_t = tt.plan(smp.pts, tl.instance_positions(s)[:, [0, 2]], origin, size, halo)
    big_t = tt.plan(smp.pts, tl.instance_positions(big)[:, [0, 2]], origin, size, halo)
    base, base_big = tl.base_scene(s), tl.base_scene(big)
    k0 = tt.base_key(base, pr, ORDER, DIRS, size, halo)
    assert k0 == tt.base_key(base_big, pr, ORDER, DIRS, size, halo)
    for a, b in zip(small_t, big_t):
        assert np.array_equal(a.samples, b.samples) and np.array_equal(a.members, b.members)
        xa, xb = tl.tile_transforms(s, a), tl.tile_transforms(big, b)
        assert all(np.array_equal(u, v) for u, v in zip(xa, xb))  # the task's whole input
        p, n = smp.pts[a.samples], smp.nrm[a.samples]
        assert tt.tile_key(k0, xa, p, n) == tt.tile_key(k0, xb, p, n)
    assert sum(len(t.members) for t in big_t) == sum(len(t.members) for t in small_t)
