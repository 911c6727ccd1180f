"""The one renderer on a baked stand-in scene, for the LOD tests (level forcing, HDR back)."""

from __future__ import annotations

from dataclasses import replace

from lumifolia.bake import bake
from lumifolia.baked import BakeSettings
from lumifolia.lod.select import LodSettings
from lumifolia.render.frame import FrameRenderer, FrameStats
from lumifolia.render.settings import RenderSettings


def forced(level: int) -> LodSettings:
    """Settings that put every plant at one level (0 full, 1 simplified, 2 impostor)."""
    return LodSettings([(1e-3, 1e-4), (1e6, 1e-3), (2e6, 1e6)][level], band=0.0)


class Harness:
    """bake (draft PRT or none, no local environments) → FrameRenderer."""

    def __init__(
        self,
        ctx,
        scene,
        *,
        prt: bool = False,
        impostor_grid: int = 8,
        impostor_px: int = 96,
        shadow_map_size: int = 512,
        sh_order: int = 3,
        cache_dir=None,
    ):
        settings = BakeSettings(
            sh_order=sh_order,
            prt_samples=64 if prt else 0,
            prt_bounces=1,
            local_env=False,
            terrain_prt=False,
            impostor_grid=impostor_grid,
            impostor_px=impostor_px,
        )
        self.baked = bake(scene, settings, ctx=ctx, cache_dir=cache_dir)
        self.scene = scene
        self.frame = FrameRenderer(ctx)
        self.base = RenderSettings(msaa=1, sky=False, shadow_map_size=shadow_map_size)

    @property
    def gpu(self):
        return self.frame.prepare(self.baked)

    def render(self, cam, w, h, lod: LodSettings | None = None, **changes) -> FrameStats:
        settings = replace(self.base, lod=lod if lod is not None else LodSettings(), **changes)
        self.frame.draw(self.baked, cam, w, h, settings)
        return self.frame.stats

    def read_hdr(self):
        return self.frame.target.read()

    def level_image(self):
        return self.frame.level_image()

    def release(self):
        self.frame.release()
