"""Bake part: each species' crown-interior occlusion volume (issue 13 item 1).

``add_volumes(baked)`` returns the BakedScene with ``BakedSpecies.volume`` set from
``lumifolia.transfer.volume.compute_volume`` on level 0 (cached there by content hash under
the bake's cache folder, ``<cache>/volume/``; atomic, a damaged file healed). Every mesh level
of the species uses the same volume (object frame); impostors do not (their atlas texels
have no vertices to take the volume's ratio to). The bake's run.py does not call it yet:
``lumifolia compare`` does, after the bake.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from lumifolia.baked import BakedScene

# docs/prt.md's study: 32³ cells over the crown (15–36 cm on the real trees), 256 directions,
# order 3 (9 coefficients: three RGBA16F 3-D textures)
VOLUME_RESOLUTION = 32
VOLUME_SAMPLES = 256
VOLUME_ORDER = 3


def add_volumes(
    baked: BakedScene,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    *,
    resolution: int = VOLUME_RESOLUTION,
    samples: int = VOLUME_SAMPLES,
) -> BakedScene:
    """The bake with a volume per species (species that already have one are kept)."""
    from lumifolia.transfer.volume import compute_volume

    t0 = time.perf_counter()
    species, hits = {}, []
    for name, bs in baked.species.items():
        if getattr(bs, "volume", None) is not None or not bs.levels:
            species[name] = bs
            continue
        vol = compute_volume(
            bs.levels[0],
            resolution=resolution,
            order=VOLUME_ORDER,
            samples=samples,
            cache_dir=cache_dir,
            progress=progress,
        )
        hits.append(vol.cached)
        species[name] = dataclasses.replace(bs, volume=vol)
    timings = {**baked.timings, "volume": time.perf_counter() - t0}
    cache_hits = {**baked.cache_hits, "volume": all(hits)} if hits else dict(baked.cache_hits)
    return dataclasses.replace(baked, species=species, timings=timings, cache_hits=cache_hits)
