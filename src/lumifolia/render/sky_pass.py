"""Sky pass: the residual HDR sky behind the scene, with the sun disk added back, and below
the horizon the horizon plane (``horizon``: uniforms from
:meth:`lumifolia.render.ground_cover_pass.GroundPass.horizon_uniforms`)."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.render.resources import SkyTexture
from lumifolia.render.shader_units import UNIT_IMAGE
from lumifolia.render.shaderlib import build_program, set_uniform
from lumifolia.render.shadow_pass import mat_bytes
from lumifolia.sky.types import Sun


class SkyPass:
    """A full-screen triangle at the far plane, drawn after the geometry where depth is clear."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.prog = build_program(ctx, "fullscreen.vert", "sky.frag")
        self.vao = ctx.vertex_array(self.prog, [])

    def render(
        self,
        sky: SkyTexture,
        view_proj: np.ndarray,
        eye: np.ndarray,
        sun: Sun | None,
        horizon: dict | None = None,
    ) -> None:
        """``horizon``: ``u_horizon_*`` / ``u_aerial.*`` values, or None (the sky only)."""
        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        ctx.disable(moderngl.CULL_FACE)
        self.prog["u_inv_view_proj"].write(mat_bytes(np.linalg.inv(view_proj)))
        set_uniform(self.prog, "u_eye", tuple(map(float, eye)))
        sky.tex.use(UNIT_IMAGE)
        set_uniform(self.prog, "u_sky", UNIT_IMAGE)
        if sun is not None:
            set_uniform(self.prog, "u_sun_dir", tuple(map(float, sun.direction)))
            set_uniform(self.prog, "u_sun_radiance", tuple(map(float, sun.radiance)))
            set_uniform(self.prog, "u_sun_cos_radius", float(np.cos(sun.angular_radius)))
        else:
            set_uniform(self.prog, "u_sun_radiance", (0.0, 0.0, 0.0))
            set_uniform(self.prog, "u_sun_cos_radius", 2.0)
        set_uniform(self.prog, "u_horizon", horizon is not None)
        set_uniform(self.prog, "u_use_aerial", False)
        for k, v in (horizon or {}).items():
            set_uniform(self.prog, k, v)
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.depth_func = "<"
