"""The ground beyond the bake: the far skirt and the horizon plane (issue 14 item 5), and
the dense ground cover near the viewer (item 3, render/ground_cover.py).

Drawn after the forward pass, before the sky: the skirt (:func:`lumifolia.ground.skirt.
build_skirt`) through the forward pass's own TERRAIN program (ground material, sun,
shadows, open-sky PRT, aerial perspective: the same shading as the terrain), and the
horizon plane's uniforms for the sky pass. Neither is in the bake: the plants' local
environments and the terrain's transfer are what the bake computed.

Also holds the adapter that gives the terrain's GPU vertices the land-cover class weights
(``Terrain.ground_weights``) — render/resources.py builds them from slope only.
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.ground import sward
from lumifolia.ground.skirt import Skirt, build_skirt, terrain_weights
from lumifolia.render.cascades import Cascade
from lumifolia.render.forward_pass import FrameLights, Programs, draw_terrain
from lumifolia.render.ground_cover import GroundCoverGPU
from lumifolia.render.resources import TerrainGPU
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.settings import RenderSettings
from lumifolia.render.shader_units import UNIT_SHADOW
from lumifolia.render.shaderlib import set_uniform


class _SkirtView:
    """The SceneGPU as draw_terrain sees it, with the skirt in the terrain's place (its
    environment and identity-instance stream are the terrain's: open sky, no transform)."""

    def __init__(self, gpu: SceneGPU, skirt: TerrainGPU):
        self._gpu = gpu
        self.terrain = skirt

    def __getattr__(self, name):
        return getattr(self._gpu, name)


class GroundPass:
    """Skirt + horizon plane for one SceneGPU (rebuilt when the scene changes)."""

    def __init__(self, ctx: moderngl.Context, programs: Programs, forward):
        self.ctx = ctx
        self.programs = programs
        self.forward = forward  # the ForwardPass: its frame uniforms and aerial values
        self._gpu: SceneGPU | None = None
        self._skirt: Skirt | None = None
        self._skirt_gpu: TerrainGPU | None = None
        self._cover: GroundCoverGPU | None = None
        self._covers: dict[str, GroundCoverGPU] = {}
        # CoverSettings to draw instead of the scene's (benchmarks: variants side by side)
        self.cover_override = None
        self.cover_per_vertex = True  # False: the forward pass's mesh program (benchmarks)

    def prepare(self, gpu: SceneGPU) -> None:
        """Once per uploaded scene, before its first frame (the skirt and the cover are built
        when first drawn; TerrainGPU already carries the land-cover weights)."""
        if self._gpu is gpu:
            return
        self.release()
        self._gpu = gpu

    def before_forward(self, gpu: SceneGPU, settings: RenderSettings) -> None:
        """Before the forward pass draws the terrain: the sward BRDF (lumifolia.ground.sward)
        on the grass class while the ground cover is drawn, off otherwise. A uniform the
        forward pass does not know: set on the terrain programs, which keep it (the terrain's
        own is compiled now, so its first frame has it too)."""
        self.prepare(gpu)
        on = settings.ground_cover and settings.ground_detail and settings.mode == "full"
        if gpu.terrain is not None:
            self.programs.get(gpu.terrain.order, "terrain", False)
        for prog in self.programs.all():
            set_uniform(prog, "u_sward", 1.0 if on else 0.0)

    def _ensure_skirt(self, gpu: SceneGPU) -> None:
        self.prepare(gpu)
        if self._skirt is not None or gpu.terrain is None:
            return
        self._skirt = build_skirt(gpu.baked.scene.terrain)
        self._skirt_gpu = TerrainGPU(self.ctx, self._skirt.terrain, None, gpu.terrain.order)

    @property
    def skirt(self) -> Skirt | None:
        return self._skirt

    def render(
        self,
        gpu: SceneGPU,
        lights: FrameLights,
        cascades: list[Cascade],
        atlas: moderngl.Texture | None,
        settings: RenderSettings,
        white: moderngl.Texture,
    ) -> int:
        """Draw the skirt and the ground cover into the bound HDR target; returns the
        triangles drawn."""
        if settings.mode == "depth" or not (settings.skirt or settings.ground_cover):
            return 0
        self.prepare(gpu)
        if gpu.terrain is None:
            return 0
        if settings.skirt:
            self._ensure_skirt(gpu)
        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        atlas_size = atlas.size[0] if atlas is not None else 1
        if atlas is not None:
            atlas.use(UNIT_SHADOW)
        aerial = self.forward.aerial_values(gpu.baked.scene) if settings.aerial else None

        def setup(prog):
            self.forward._frame_uniforms(prog, lights, cascades, atlas_size, settings)
            set_uniform(prog, "u_use_aerial", aerial is not None)
            for k, v in (aerial or {}).items():
                set_uniform(prog, k, v)

        tris = 0
        if settings.skirt and self._skirt_gpu is not None:
            # the skirt through the terrain's own draw: its env (open sky), identity instance
            view = _SkirtView(gpu, self._skirt_gpu)
            ground = self.forward.ground() if settings.ground_detail else None
            tris += draw_terrain(
                ctx,
                self.programs,
                view,
                white,
                depth_only=False,
                prt=settings.prt,
                setup=setup,
                ground=ground,
            )
        if settings.ground_cover:
            key = repr(self.cover_override)
            if key not in self._covers:
                self._covers[key] = GroundCoverGPU(ctx, gpu.baked, self.cover_override)
            self._cover = self._covers[key]
            self._cover.per_vertex = self.cover_per_vertex
            tris += self._cover.draw(
                self.programs, gpu, lights, setup, white, settings.prt, settings.mode == "full"
            )
        ctx.disable(moderngl.CULL_FACE)
        return tris

    @property
    def cover(self) -> GroundCoverGPU | None:
        """The ground cover of the current scene (None until a frame drew it)."""
        return self._cover

    def horizon_uniforms(
        self, gpu: SceneGPU, lights: FrameLights, settings: RenderSettings
    ) -> dict | None:
        """The sky pass's horizon-plane values (None: no plane — skirt off or no terrain)."""
        if not settings.skirt or settings.mode == "depth":
            return None
        self._ensure_skirt(gpu)
        if self._skirt is None:
            return None
        plane = self._skirt.horizon
        sun_e = np.asarray(lights.sun_irradiance, np.float64) * max(float(lights.sun_dir[1]), 0.0)
        if settings.mode == "full":
            sky_e = _open_sky_irradiance(gpu)
        else:
            sky_e = np.asarray(lights.ambient_irradiance, np.float64)
        if settings.ground_cover and settings.ground_detail and settings.mode == "full":
            # the sward on the plane's grass share too (as on the skirt it continues), seen
            # at the horizon: view elevation at the table's lowest node, azimuth-averaged
            g_sun, g_sky = _horizon_sward_gains(float(lights.sun_dir[1]))
            share = float(np.mean(terrain_weights(self._skirt.terrain)[:, 0]))
            sun_e = sun_e * (1.0 + share * (g_sun - 1.0))
            sky_e = sky_e * (1.0 + share * (g_sky - 1.0))
        radiance = np.asarray(plane.albedo) / np.pi * (sun_e + sky_e)
        # below the eye: seen from a valley the plane would lie above the eye and vanish
        y = min(plane.height, float(lights.eye[1]) - 1.0)
        out = {
            "u_horizon_y": y,
            "u_horizon_radiance": tuple(float(c) for c in radiance),
            "u_use_aerial": bool(settings.aerial),
        }
        if settings.aerial:
            out.update(self.forward.aerial_values(gpu.baked.scene))
        return out

    def release(self) -> None:
        if self._skirt_gpu is not None:
            self._skirt_gpu.release()
        for c in self._covers.values():
            c.release()
        self._covers = {}
        self._skirt_gpu = None
        self._cover = None
        self._skirt = None
        self._gpu = None


def _horizon_sward_gains(sun_y: float) -> tuple[float, float]:
    """(sun, sky) gains of the sward BRDF for ground seen at the horizon (the lowest view
    elevation of the table), the sun term averaged over the azimuth between sun and view."""
    table = sward.shipped_table()
    e_s = np.degrees(np.arcsin(np.clip(sun_y, 0.0, 1.0)))
    phi = np.linspace(0.0, 180.0, 37)
    g = sward.sun_gain(table, np.full_like(phi, e_s), np.full_like(phi, sward.VIEW_E[0]), phi)
    return float(np.trapezoid(g, phi) / 180.0), float(sward.sky_gain(table, sward.VIEW_E[0]))


def _open_sky_irradiance(gpu: SceneGPU) -> np.ndarray:
    """Residual-sky irradiance of an open horizontal plane at the terrain's SH order (what
    the skirt's unshadowed PRT gives its flat outer rings)."""
    from lumifolia import sh

    order = gpu.terrain.order if gpu.terrain is not None else gpu.order
    c = np.asarray(gpu.baked.scene.sky.sh, np.float64)[: order * order]
    return sh.irradiance(c, np.array([[0.0, 1.0, 0.0]]))[0]
