"""Main (forward) pass: plants (instanced, one draw call per part) and terrain → HDR target."""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from lumifolia.render.cascades import Cascade
from lumifolia.render.scene_gpu import SceneGPU
from lumifolia.render.settings import RenderSettings
from lumifolia.render.shader_units import (
    UNIT_COLOR,
    UNIT_ENV,
    UNIT_NORMAL,
    UNIT_SHADOW,
    UNIT_TRANSFER,
)
from lumifolia.render.shaderlib import build_program, set_uniform
from lumifolia.render.shadow_pass import mat_bytes

GL_SAMPLE_ALPHA_TO_COVERAGE = 0x809E


@dataclass
class FrameLights:
    """Per-frame uniforms shared by every draw."""

    view: np.ndarray
    view_proj: np.ndarray
    eye: np.ndarray
    sun_dir: np.ndarray
    sun_irradiance: np.ndarray
    ambient_irradiance: np.ndarray


class ForwardPass:
    """Shades plants and terrain; programs are compiled per SH order (SH_N = n²) and kind."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._progs: dict[tuple[int, bool], moderngl.Program] = {}

    def program(self, order: int, terrain: bool) -> moderngl.Program:
        key = (order, terrain)
        if key not in self._progs:
            defines: dict[str, object] = {"SH_N": order * order}
            if terrain:
                defines["TERRAIN"] = True
            self._progs[key] = build_program(self.ctx, "forward.vert", "forward.frag", defines)
        return self._progs[key]

    def _frame_uniforms(
        self,
        prog: moderngl.Program,
        lights: FrameLights,
        cascades: list[Cascade],
        atlas_size: int,
        settings: RenderSettings,
    ) -> None:
        prog["u_view_proj"].write(mat_bytes(lights.view_proj))
        if "u_view" in prog:
            prog["u_view"].write(mat_bytes(lights.view))
        set_uniform(prog, "u_eye", tuple(map(float, lights.eye)))
        set_uniform(prog, "u_sun_dir", tuple(map(float, lights.sun_dir)))
        set_uniform(prog, "u_sun_irradiance", tuple(map(float, lights.sun_irradiance)))
        set_uniform(prog, "u_ambient_irradiance", tuple(map(float, lights.ambient_irradiance)))
        set_uniform(prog, "u_mode", 0 if settings.mode == "full" else 1)
        full = settings.mode == "full"
        set_uniform(prog, "u_use_shadows", settings.shadows and bool(cascades))
        set_uniform(prog, "u_use_translucency", full and settings.translucency)
        set_uniform(prog, "u_use_normal_maps", full and settings.normal_maps)
        set_uniform(prog, "u_use_indirect", full)
        set_uniform(prog, "u_phong_exponent", float(settings.phong_exponent))
        set_uniform(prog, "u_alpha_to_coverage", settings.msaa > 1)
        set_uniform(prog, "u_color_tex", UNIT_COLOR)
        set_uniform(prog, "u_normal_tex", UNIT_NORMAL)
        set_uniform(prog, "u_transfer", UNIT_TRANSFER)
        set_uniform(prog, "u_env", UNIT_ENV)
        set_uniform(prog, "u_shadow_atlas", UNIT_SHADOW)
        set_uniform(prog, "u_instance_base", 0)
        n = len(cascades)
        set_uniform(prog, "u_cascade_count", max(n, 1))
        if n:
            mats = np.zeros((4, 4, 4), np.float32)
            splits = np.full(4, 1e30, np.float32)
            texel = np.zeros(4, np.float32)
            rects = np.zeros((4, 4), np.float32)
            for i, c in enumerate(cascades):
                mats[i] = np.asarray(c.atlas_matrix, np.float32).T
                splits[i] = c.split_far
                texel[i] = c.texel_world
                rects[i] = c.tile
            for name, arr in (
                ("u_cascade_matrix", mats),
                ("u_cascade_splits", splits),
                ("u_cascade_texel", texel),
                ("u_tile_rect", rects),
            ):
                if name in prog:
                    prog[name].write(arr.tobytes())
            set_uniform(prog, "u_atlas_texel", (1.0 / atlas_size, 1.0 / atlas_size))
            set_uniform(prog, "u_normal_offset", float(settings.normal_offset_texels))

    def render(
        self,
        gpu: SceneGPU,
        lights: FrameLights,
        cascades: list[Cascade],
        atlas: moderngl.Texture | None,
        settings: RenderSettings,
        white: moderngl.Texture,
    ) -> None:
        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        atlas_size = atlas.size[0] if atlas is not None else 1
        if atlas is not None:
            atlas.use(UNIT_SHADOW)
        a2c = settings.msaa > 1
        if a2c:
            ctx.enable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
        try:
            done: set[int] = set()
            for s in gpu.species:
                prog = self.program(s.model.order, terrain=False)
                if id(prog) not in done:
                    self._frame_uniforms(prog, lights, cascades, atlas_size, settings)
                    done.add(id(prog))
                transfer = s.model.transfer_tex if settings.prt else s.model.fallback_transfer_tex()
                transfer.use(UNIT_TRANSFER)
                s.instances.env_tex.use(UNIT_ENV)
                for part in s.model.parts:
                    self._material(prog, part, white, lambert=False)
                    set_uniform(prog, "u_vertex_offset", part.vertex_offset)
                    if part.two_sided:
                        ctx.disable(moderngl.CULL_FACE)
                    else:
                        ctx.enable(moderngl.CULL_FACE)
                        ctx.cull_face = "back"
                    gpu.part_vao(prog, part, s.instances).render(
                        moderngl.TRIANGLES, instances=s.instances.count
                    )
            if gpu.terrain is not None:
                t = gpu.terrain
                prog = self.program(t.order, terrain=True)
                if id(prog) not in done:
                    self._frame_uniforms(prog, lights, cascades, atlas_size, settings)
                (t.transfer_tex if settings.prt else t.fallback_tex).use(UNIT_TRANSFER)
                gpu.terrain_instances.env_tex.use(UNIT_ENV)
                (t.color_tex or white).use(UNIT_COLOR)
                white.use(UNIT_NORMAL)
                set_uniform(prog, "u_has_color_tex", t.color_tex is not None)
                set_uniform(prog, "u_has_normal_tex", False)
                set_uniform(prog, "u_alpha_test", False)
                set_uniform(prog, "u_base_color", (1.0, 1.0, 1.0))
                set_uniform(prog, "u_lambert", True)
                set_uniform(prog, "u_transmittance", (0.0, 0.0, 0.0))
                set_uniform(prog, "u_roughness", 1.0)
                set_uniform(prog, "u_isotropy", 1.0)
                set_uniform(prog, "u_f0", 0.0)
                set_uniform(prog, "u_vertex_offset", 0)
                ctx.disable(moderngl.CULL_FACE)
                gpu.terrain_vao(prog).render(moderngl.TRIANGLES)
        finally:
            if a2c:
                ctx.disable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
            ctx.disable(moderngl.CULL_FACE)

    @staticmethod
    def _material(prog: moderngl.Program, part, white: moderngl.Texture, lambert: bool) -> None:
        m = part.material
        (part.color_tex or white).use(UNIT_COLOR)
        (part.normal_tex or white).use(UNIT_NORMAL)
        set_uniform(prog, "u_has_color_tex", part.color_tex is not None)
        set_uniform(prog, "u_has_normal_tex", part.normal_tex is not None)
        set_uniform(prog, "u_alpha_test", part.alpha_test)
        set_uniform(prog, "u_alpha_cutoff", float(m.alpha_cutoff))
        set_uniform(prog, "u_base_color", tuple(float(x) for x in np.asarray(m.base_color)[:3]))
        set_uniform(prog, "u_lambert", lambert)
        set_uniform(prog, "u_transmittance", tuple(float(x) for x in m.transmittance[:3]))
        set_uniform(prog, "u_roughness", float(m.schlick.roughness))
        set_uniform(prog, "u_isotropy", float(m.schlick.isotropy))
        set_uniform(prog, "u_f0", float(m.schlick.f0))
