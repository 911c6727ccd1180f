"""Tone-map pass: HDR texture → 8-bit sRGB image on the GPU (viewer path; stills: tonemap.py).

The display transform is a compile-time choice (``DISPLAY_TRANSFORM`` in tonemap_curve.glsl);
``display=None`` takes the project's default, the same as :func:`lumifolia.render.tonemap`.
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.render.context import park
from lumifolia.render.shader_units import UNIT_IMAGE
from lumifolia.render.shaderlib import build_program, set_uniform
from lumifolia.render.tonemap import DISPLAY_DEFINE, resolve_display


class TonemapPass:
    """Exposure + display transform + sRGB into an RGBA8 target (or any framebuffer)."""

    def __init__(self, ctx: moderngl.Context, display: str | None = None):
        self.ctx = ctx
        self.display = resolve_display(display)
        self.prog = build_program(
            ctx,
            "fullscreen.vert",
            "tonemap.frag",
            defines={"DISPLAY_TRANSFORM": DISPLAY_DEFINE[self.display]},
        )
        self.vao = ctx.vertex_array(self.prog, [])
        self._target: tuple[tuple[int, int], moderngl.Texture, moderngl.Framebuffer] | None = None

    def render(
        self, hdr: moderngl.Texture, exposure: float, fbo: moderngl.Framebuffer | None = None
    ) -> None:
        """Draw into ``fbo`` (default: an internal RGBA8 target of the input's size)."""
        if fbo is None:
            fbo = self._own_target(hdr.size)
        fbo.use()
        fbo.viewport = (0, 0, *hdr.size)
        self.ctx.disable(moderngl.DEPTH_TEST)
        hdr.use(UNIT_IMAGE)
        set_uniform(self.prog, "u_hdr", UNIT_IMAGE)
        set_uniform(self.prog, "u_exposure", float(exposure))
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def read(self) -> np.ndarray:
        """(H, W, 3) uint8 sRGB of the internal target, row 0 = top."""
        assert self._target is not None
        (w, h), tex, _ = self._target
        return np.frombuffer(tex.read(), np.uint8).reshape(h, w, 4)[::-1, :, :3].copy()

    def _own_target(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        if self._target is None or self._target[0] != size:
            if self._target is not None:
                park(self.ctx)
                self._target[2].release()
                self._target[1].release()
            tex = self.ctx.texture(size, 4)
            self._target = (size, tex, self.ctx.framebuffer(color_attachments=[tex]))
        return self._target[2]
