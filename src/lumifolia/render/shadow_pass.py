"""Shadow pass: the plan's casters into the cascades of a 2×2 depth atlas, and the depth-only
frame of mode "depth" — both through forward.* with DEPTH_ONLY (meshes at their level with
alpha-tested cut-outs, impostors as sun-facing billboards with their baked depth). In the far
cascades (``FAR_CASCADE`` on) impostor casters take the cheap far caster instead
(shadow_impostor.*: the nearest view's coverage and baked depth; :class:`FarCasterDrawer`)."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.lod.plan import Batch
from lumifolia.render.cascades import Cascade
from lumifolia.render.context import park
from lumifolia.render.forward_pass import (
    IMPOSTOR_SHADOW_BIAS_TEXELS,
    Programs,
    draw_batches,
    draw_terrain,
    mat_bytes,
)
from lumifolia.render.scene_gpu import SceneGPU, impostor_vao
from lumifolia.render.shader_units import UNIT_COLOR, UNIT_IMP_ALBEDO, UNIT_IMP_NORMAL
from lumifolia.render.shaderlib import build_program, set_uniform, set_uniform_bytes

__all__ = ["FAR_CASCADE", "DepthDrawer", "FarCasterDrawer", "ShadowPass", "mat_bytes"]

# Cascades from this one on draw impostor casters with the cheap far caster. The plan puts
# impostors (level 2) into cascades ≥ 2 anyway (lod.plan.CASTER_MIN_LEVEL); in the 100k
# meadow those two cascades held 95 % of the shadow pass's impostors and 60 % of its time.
FAR_CASCADE = 2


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


class FarCasterDrawer:
    """Impostor batches as cheap sun-facing casters (shadow_impostor.vert/.frag)."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._prog: moderngl.Program | None = None

    @property
    def program(self) -> moderngl.Program:
        if self._prog is None:
            self._prog = build_program(self.ctx, "shadow_impostor.vert", "shadow_impostor.frag")
        return self._prog

    def draw(
        self,
        gpu: SceneGPU,
        batches: list[Batch],
        cascade: Cascade,
        sun_dir: np.ndarray,
        stream_kind: str,
    ) -> int:
        prog = self.program
        set_uniform_bytes(prog, "u_view_proj", mat_bytes(cascade.light_view_proj))
        set_uniform(prog, "u_view_dir", tuple(map(float, sun_dir)))
        set_uniform(prog, "u_texel_world", float(cascade.texel_world))
        set_uniform(prog, "u_imp_albedo", UNIT_IMP_ALBEDO)
        set_uniform(prog, "u_imp_normal", UNIT_IMP_NORMAL)
        tris = 0
        self.ctx.disable(moderngl.CULL_FACE)
        for b in batches:
            s = gpu.species[b.species]
            imp = s.impostor
            stream = s.stream(self.ctx, stream_kind, b.level)
            stream.write(s.instance_data(b.indices, b.fade, b.side, b.level))
            set_uniform(prog, "u_imp_center", tuple(map(float, s.center)))
            set_uniform(prog, "u_imp_radius", float(s.radius))
            set_uniform(prog, "u_grid", int(imp.atlas.grid))
            set_uniform(prog, "u_imp_cutoff", float(imp.cutoff))
            set_uniform_bytes(prog, "u_frame_dir", imp.frames[0])
            set_uniform_bytes(prog, "u_frame_right", imp.frames[1])
            set_uniform_bytes(prog, "u_frame_up", imp.frames[2])
            # the full impostor caster's push-back (forward_pass), in atlas texels
            texel = 2.0 * s.radius / imp.atlas.frame_px
            set_uniform(prog, "u_imp_depth_bias", IMPOSTOR_SHADOW_BIAS_TEXELS * texel)
            imp.textures[0].use(UNIT_IMP_ALBEDO)
            imp.textures[1].use(UNIT_IMP_NORMAL)
            impostor_vao(self.ctx, prog, imp.corners, stream).render(
                moderngl.TRIANGLE_STRIP, instances=b.count
            )
            tris += 2 * b.count
        return tris

    def release(self) -> None:
        if self._prog is not None:
            self._prog.release()
            self._prog = None


def _is_impostor(gpu: SceneGPU, b: Batch) -> bool:
    s = gpu.species[b.species]
    return b.level >= len(s.levels) and s.impostor is not None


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
        self.far = FarCasterDrawer(ctx)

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
            near, far = casters[i], []
            if i >= FAR_CASCADE:
                far = [b for b in casters[i] if _is_impostor(gpu, b)]
                near = [b for b in casters[i] if not _is_impostor(gpu, b)]
            self.drawer.draw(
                gpu, near, c.light_view_proj, white, np.zeros(3), sun_dir, f"shadow{i}"
            )
            if far:
                self.far.draw(gpu, far, c, sun_dir, f"shadow{i}")
        ctx.scissor = None
        ctx.polygon_offset = (0.0, 0.0)

    def release(self) -> None:
        park(self.ctx)
        self.far.release()
        self.fbo.release()
        self.atlas.release()
