"""Relight a bake under another sky or hour without baking again (issue 17).

    relight(baked, sky, *, progress=False, cache_dir=None) -> BakedScene

The PRT transfers, the terrain transfer, level chains and impostors do not depend on the
sky, so they are shared. Only the local environments change: with ``baked.relight`` (the
lighting part's operator, ``envlight.relight.RelightData``) they are the new sky's SH
through one product per cluster, a blend of the stored sun directions and the bake's
interpolation weights (tens of milliseconds for 100k plants, docs/relight.md); without it
(``BakeSettings(relight=False)``, or a bake made before it) the lighting part is run again
under the new sky (correct, but as slow as a bake's lighting part).
The Scene inside ``baked`` is not changed: the result holds a copy with the new sky.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from lumifolia.baked import BakedScene
from lumifolia.cache import default_cache_dir
from lumifolia.envlight.relight import RelightData
from lumifolia.errors import LumifoliaError
from lumifolia.sky.types import SkyLight


def relight(
    baked: BakedScene,
    sky: SkyLight,
    *,
    progress: bool = False,
    cache_dir: str | Path | None = None,
) -> BakedScene:
    """``baked`` under ``sky``: a new BakedScene sharing everything but sky and env_sh (and
    keeping the operator, so the result can be relit again)."""
    scene = replace(baked.scene, sky=sky)
    if baked.env_sh is None:
        return replace(baked, scene=scene)  # open sky everywhere: it follows scene.sky
    if isinstance(baked.relight, RelightData):
        rd = baked.relight
        counts = tuple((ps.name, int(ps.count)) for ps in baked.scene.species)
        if rd.species != counts or rd.order != baked.settings.sh_order:
            raise LumifoliaError(
                f"the bake's relighting data is for other instances or order ({rd.species}, "
                f"order {rd.order}) than its scene ({counts}, order {baked.settings.sh_order})"
            )
        return replace(baked, scene=scene, env_sh=rd.environments(sky))
    from lumifolia.bake.parts import bake_lighting

    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    # the bake's own clustering rule (a relightable bake's signature), without the operator
    env_sh = bake_lighting(scene, baked.settings, root / "envlight", progress, operator=False)
    env_sh = env_sh.env_sh
    return replace(baked, scene=scene, env_sh=env_sh)
