"""Shadow pass: the plan's casters into the cascades of a 2×2 depth atlas, and the depth-only
frame of mode "depth" — both through forward.* with DEPTH_ONLY (meshes at their level with
alpha-tested cut-outs, impostors as sun-facing billboards with their baked depth)."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.lod.plan import Batch
from lumifolia.render.cascades import Cascade
from lumifolia.render.context import park
from lumifolia.render.forward_pass import Programs, draw_batches, draw_terrain, mat_bytes
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.shader_units import UNIT_COLOR
from lumifolia.render.shaderlib import set_uniform, set_uniform_bytes

__all__ = ["DepthDrawer", "ShadowPass", "mat_bytes"]


class DepthDrawer:
    """Draws batches and the terrain depth-only for one view_proj (ortho = a light's view)."""

    def __init__(self, ctx: moderngl.Context, programs: Programs):
        self.ctx = ctx
        self.programs = programs

    def draw(
        self,
        gpu: SceneGPU,
        batches: list[Batch],
        view_proj: np.ndarray,
        white: moderngl.Texture,
        eye: np.ndarray,
        light_dir: np.ndarray | None = None,
        stream_kind: str = "shadow",
    ) -> int:
        vp = mat_bytes(view_proj)

        def setup(prog):
            set_uniform_bytes(prog, "u_view_proj", vp)
            set_uniform(prog, "u_color_tex", UNIT_COLOR)
            set_uniform(prog, "u_eye", tuple(map(float, eye)))
            set_uniform(prog, "u_ortho", int(light_dir is not None))
            if light_dir is not None:
                set_uniform(prog, "u_view_dir", tuple(map(float, light_dir)))

        tris = draw_batches(
            self.ctx,
            self.programs,
            gpu,
            batches,
            white,
            depth_only=True,
            setup=setup,
            stream_kind=stream_kind,
        )
        return tris + draw_terrain(
            self.ctx, self.programs, gpu, white, depth_only=True, prt=False, setup=setup
        )


class ShadowPass:
    """Owns the depth atlas; renders each cascade into its tile with slope-scaled depth bias."""

    def __init__(self, ctx: moderngl.Context, tile_size: int, drawer: DepthDrawer):
        self.ctx = ctx
        self.tile_size = tile_size
        size = 2 * tile_size
        self.atlas = ctx.depth_texture((size, size))
        self.atlas.compare_func = "<="
        self.atlas.filter = (moderngl.LINEAR, moderngl.LINEAR)  # hardware 2×2 PCF
        self.atlas.repeat_x = self.atlas.repeat_y = False
        self.fbo = ctx.framebuffer(depth_attachment=self.atlas)
        self.drawer = drawer

    def render(
        self,
        gpu: SceneGPU,
        casters: list[list[Batch]],
        cascades: list[Cascade],
        white: moderngl.Texture,
        polygon_offset: tuple[float, float],
        sun_dir: np.ndarray,
    ) -> None:
        ctx = self.ctx
        self.fbo.use()
        self.fbo.viewport = (0, 0, 2 * self.tile_size, 2 * self.tile_size)
        self.fbo.clear(depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        ctx.disable(moderngl.CULL_FACE)  # two-sided leaves cast from both sides
        ctx.polygon_offset = polygon_offset
        for i, c in enumerate(cascades):
            x = int(round(c.tile[0] * 2 * self.tile_size))
            y = int(round(c.tile[1] * 2 * self.tile_size))
            self.fbo.viewport = (x, y, self.tile_size, self.tile_size)
            ctx.scissor = (x, y, self.tile_size, self.tile_size)
            # each cascade draws the casters culled to its own light frustum; impostors face
            # the sun (orthographic rays), so they need no eye
            self.drawer.draw(
                gpu, casters[i], c.light_view_proj, white, np.zeros(3), sun_dir, f"shadow{i}"
            )
        ctx.scissor = None
        ctx.polygon_offset = (0.0, 0.0)

    def release(self) -> None:
        park(self.ctx)
        self.fbo.release()
        self.atlas.release()
