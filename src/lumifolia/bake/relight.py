"""Relight a bake under another sky or hour without baking again (issue 17).

    relight(baked, sky, *, progress=False, cache_dir=None) -> BakedScene

The PRT transfers, the terrain transfer, level chains and impostors do not depend on the
sky, so they are shared. Only the local environments change: with ``baked.relight`` (the
lighting part's linear operator) they are one product per cluster; without it the lighting
part is run again under the new sky (correct, but as slow as a bake's lighting part).
The Scene inside ``baked`` is not changed: the result holds a copy with the new sky.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from lumifolia.baked import BakedScene
from lumifolia.cache import default_cache_dir
from lumifolia.sky.types import SkyLight


def relight(
    baked: BakedScene,
    sky: SkyLight,
    *,
    progress: bool = False,
    cache_dir: str | Path | None = None,
) -> BakedScene:
    """``baked`` under ``sky``: a new BakedScene sharing everything but sky and env_sh."""
    from lumifolia.bake.parts import bake_lighting

    scene = replace(baked.scene, sky=sky)
    env_sh = None
    if baked.env_sh is not None:
        root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        env_sh = bake_lighting(scene, baked.settings, root / "envlight", progress).env_sh
    return replace(baked, scene=scene, env_sh=env_sh)
