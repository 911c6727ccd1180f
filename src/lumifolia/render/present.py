"""Showing a frame on a window: the tone-map pass onto its framebuffer, then an optional
RGBA overlay (the viewer's text) alpha-blended on top."""

from __future__ import annotations

import moderngl

from lumifolia.render.shader_units import UNIT_IMAGE
from lumifolia.render.shaderlib import build_program, set_uniform
from lumifolia.render.tonemap_pass import TonemapPass


class Presenter:
    def __init__(self, ctx: moderngl.Context, tonemap: TonemapPass):
        self.ctx = ctx
        self.tonemap = tonemap
        self.prog = build_program(ctx, "fullscreen.vert", "overlay.frag")
        self.vao = ctx.vertex_array(self.prog, [])

    def show(
        self,
        hdr: moderngl.Texture,
        fbo: moderngl.Framebuffer,
        exposure: float,
        overlay: moderngl.Texture | None = None,
    ) -> None:
        self.tonemap.render(hdr, exposure, fbo)
        if overlay is None:
            return
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        overlay.use(UNIT_IMAGE)
        set_uniform(self.prog, "u_overlay", UNIT_IMAGE)
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.disable(moderngl.BLEND)
