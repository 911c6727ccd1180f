"""Shadow pass: all casters into the cascades of a 2×2 depth atlas (and the depth-only mode)."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.render.cascades import Cascade
from lumifolia.render.context import park
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.shaderlib import build_program, set_uniform


def mat_bytes(m: np.ndarray) -> bytes:
    """A 4×4 numpy matrix (column vectors) as GLSL mat4 bytes (column-major)."""
    return np.asarray(m, np.float32).T.tobytes()


class DepthDrawer:
    """Draws every caster (plants with alpha-tested cut-outs, terrain) with a depth-only program."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.prog = build_program(ctx, "shadow.vert", "shadow.frag")

    def draw(self, gpu: SceneGPU, view_proj: np.ndarray, white: moderngl.Texture) -> None:
        vp = mat_bytes(view_proj)
        self.prog["u_light_view_proj"].write(vp)
        set_uniform(self.prog, "u_color_tex", 0)
        for s in gpu.species:
            for part in s.model.parts:
                (part.color_tex or white).use(0)
                set_uniform(self.prog, "u_alpha_test", part.alpha_test)
                set_uniform(self.prog, "u_alpha_cutoff", float(part.material.alpha_cutoff))
                gpu.part_vao(self.prog, part, s.instances).render(
                    moderngl.TRIANGLES, instances=s.instances.count
                )
        if gpu.terrain is not None:
            set_uniform(self.prog, "u_alpha_test", False)
            gpu.terrain_vao(self.prog).render(moderngl.TRIANGLES)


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
        cascades: list[Cascade],
        white: moderngl.Texture,
        polygon_offset: tuple[float, float],
    ) -> None:
        ctx = self.ctx
        self.fbo.use()
        self.fbo.viewport = (0, 0, 2 * self.tile_size, 2 * self.tile_size)
        self.fbo.clear(depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)  # two-sided leaves cast from both sides
        ctx.polygon_offset = polygon_offset
        for c in cascades:
            x = int(round(c.tile[0] * 2 * self.tile_size))
            y = int(round(c.tile[1] * 2 * self.tile_size))
            self.fbo.viewport = (x, y, self.tile_size, self.tile_size)
            ctx.scissor = (x, y, self.tile_size, self.tile_size)
            self.drawer.draw(gpu, c.light_view_proj, white)
        ctx.scissor = None
        ctx.polygon_offset = (0.0, 0.0)

    def release(self) -> None:
        park(self.ctx)
        self.fbo.release()
        self.atlas.release()
