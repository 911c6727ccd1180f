"""The crown volume as a bake part (``bake(..., crown_volume=True)``): the same volume that
``lumifolia compare`` adds after the bake, so render and compare use one grid; cached."""

from __future__ import annotations

import numpy as np

from bake.scenes import TINY, two_species_scene
from lumifolia.bake import bake
from lumifolia.bake.report import summary
from lumifolia.bake.volume_part import add_volumes
from lumifolia.transfer.volume import compute_volume


def test_bake_adds_the_volume_compare_would_add(tmp_path):
    s = two_species_scene()
    b = bake(s, TINY, cache_dir=tmp_path / "a", crown_volume=True)
    plain = bake(s, TINY, cache_dir=tmp_path / "b")
    assert all(bs.volume is None for bs in plain.species.values())  # off by default
    after = add_volumes(plain, cache_dir=tmp_path / "c", progress=False)  # what compare does
    for name, bs in b.species.items():
        v = bs.volume
        assert v is not None and v.resolution == (32, 32, 32) and v.order == 3
        assert np.array_equal(v.coeffs, after.species[name].volume.coeffs), name
        # visibility: the DC coefficient of a visibility function lies in [0, √(4π)]
        dc = v.coeffs[..., 0]
        assert dc.min() >= -1e-3 and dc.max() <= np.sqrt(4 * np.pi) + 1e-3
        # inside a crown some directions are blocked: not every cell sees the whole sky
        assert dc.min() < 0.98 * np.sqrt(4 * np.pi)
    # compare's add_volumes keeps a volume the bake already made
    kept = add_volumes(b, cache_dir=tmp_path / "d", progress=False)
    assert all(kept.species[n].volume is b.species[n].volume for n in b.species)
    r = summary(b)
    assert r["parts"]["volume"] == "0/2 from cache" and r["seconds"]["volume"] > 0
    again = bake(s, TINY, cache_dir=tmp_path / "a", crown_volume=True)
    assert summary(again)["parts"]["volume"] == "2/2 from cache"
    # one file per model under <cache>/transfer/volume (where compare's default finds it)
    assert len(list((tmp_path / "a" / "transfer" / "volume").glob("*.npz"))) == 2


def test_no_volume_without_prt(tmp_path):
    from dataclasses import replace

    s = two_species_scene()
    b = bake(s, replace(TINY, prt_samples=0), cache_dir=tmp_path, crown_volume=True)
    assert all(bs.volume is None for bs in b.species.values())
    assert "volume" not in b.timings


def test_volume_is_compute_volume_of_level_0(tmp_path):
    s = two_species_scene()
    b = bake(s, TINY, cache_dir=tmp_path, crown_volume=True)
    bs = b.species[s.species[0].name]
    direct = compute_volume(bs.levels[0], cache_dir=tmp_path / "x", progress=False)
    assert np.array_equal(direct.coeffs, bs.volume.coeffs)
