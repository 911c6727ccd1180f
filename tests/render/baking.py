"""Test helper: BakedScenes from hand-made transfers, and a renderer that takes a Scene.

Render tests control the transfer exactly (analytic cases: unoccluded, None = clamped
cosine, a cheap PRT), so they build the BakedScene here instead of running the full bake;
tests that want the real bake call ``lumifolia.bake.bake``. LOD is off unless a test asks
(``lod=...``): these scenes test the light of level 0.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lumifolia.baked import BakedScene, BakedSpecies, BakeSettings
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings
from lumifolia.transfer import compute_transfer

CHEAP_PRT = {"order": 4, "samples": 96, "bounces": 1}


def baked_scene(
    scene, transfers=None, *, terrain_prt=True, order=None, levels=False, ctx=None
) -> BakedScene:
    """A BakedScene with level 0 only (``levels``: the whole chain — level 1 = the same mesh
    and transfer, level 2 = its impostor captured with that transfer). ``transfers``: per
    species name a Transfer or None (clamped cosine); species missing from it get a cheap
    real PRT (CHEAP_PRT)."""
    transfers = dict(transfers or {})
    for sp in scene.species:
        if sp.name not in transfers:
            transfers[sp.name] = compute_transfer(sp.model, progress=False, **CHEAP_PRT)
    if order is None:
        orders = [t.order for t in transfers.values() if t is not None]
        order = orders[0] if orders else 5
    species = {}
    for sp in scene.species:
        tr = transfers[sp.name]
        if levels:
            from lumifolia.render.impostor_capture import bake_impostor

            imp = bake_impostor(
                sp.model, tr if tr is not None and tr.order >= 3 else None, 8, 64, ctx=ctx
            )
            species[sp.name] = BakedSpecies(sp.name, [sp.model, sp.model], [tr, tr], imp)
        else:
            species[sp.name] = BakedSpecies(sp.name, [sp.model], [tr], None)
    terrain = None
    if terrain_prt and scene.terrain is not None:
        from lumifolia.envlight import terrain_transfer

        terrain = np.asarray(terrain_transfer(scene, order), np.float32)
    settings = BakeSettings(sh_order=order, terrain_prt=terrain_prt, lod=False)
    return BakedScene(scene, settings, species, env_sh=scene.env_sh, terrain_transfer=terrain)


class SceneRenderer:
    """FrameRenderer with the old test-facing call: render(scene, camera, w, h, settings,
    transfers, terrain_prt=True); each call bakes through :func:`baked_scene`."""

    def __init__(self, ctx=None):
        self.frame = FrameRenderer(ctx)
        self.last: BakedScene | None = None

    @property
    def stats(self):
        return self.frame.stats

    def render(self, scene, camera, width, height, settings=None, transfers=None, **kw):
        settings = settings or RenderSettings()
        lod = kw.pop("lod", None)
        self.last = baked_scene(scene, transfers, **kw)
        return self.frame.render(self.last, camera, width, height, replace(settings, lod=lod))

    def level_image(self):
        return self.frame.level_image()

    def release(self):
        self.frame.release()
