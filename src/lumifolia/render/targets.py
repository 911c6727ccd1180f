"""Render targets: the HDR float framebuffer (optionally multisampled) and its resolve."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.render.context import park


class HdrTarget:
    """RGBA32F colour + depth, ``samples``-times multisampled, resolved into a plain texture.

    32-bit float because the sun disk's radiance (irradiance / solid angle, ~1e7 and more
    for real skies) overflows half floats.
    """

    def __init__(self, ctx: moderngl.Context, width: int, height: int, samples: int = 1):
        self.ctx = ctx
        self.size = (width, height)
        self.samples = min(samples, max(ctx.max_samples, 1)) if samples > 1 else 1
        self.resolved = ctx.texture((width, height), 4, dtype="f4")
        self.resolved.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.resolve_fbo = ctx.framebuffer(color_attachments=[self.resolved])
        if self.samples > 1:
            self.color_rb = ctx.renderbuffer((width, height), 4, samples=self.samples, dtype="f4")
            self.depth_rb = ctx.depth_renderbuffer((width, height), samples=self.samples)
            self.fbo = ctx.framebuffer(
                color_attachments=[self.color_rb], depth_attachment=self.depth_rb
            )
        else:
            self.color_rb = None
            self.depth_rb = ctx.depth_renderbuffer((width, height))
            self.fbo = ctx.framebuffer(
                color_attachments=[self.resolved], depth_attachment=self.depth_rb
            )

    def begin(self) -> None:
        self.fbo.use()
        self.fbo.viewport = (0, 0, *self.size)
        self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)

    def resolve(self) -> moderngl.Texture:
        if self.samples > 1:
            self.ctx.copy_framebuffer(self.resolve_fbo, self.fbo)
        return self.resolved

    def read(self) -> np.ndarray:
        """(H, W, 3) float32, row 0 = top of the image."""
        tex = self.resolve()
        data = np.frombuffer(tex.read(), np.float32).reshape(self.size[1], self.size[0], 4)
        return np.ascontiguousarray(data[::-1, :, :3])

    def release(self) -> None:
        park(self.ctx)
        for o in (self.fbo, self.resolve_fbo, self.resolved, self.color_rb, self.depth_rb):
            if o is not None:
                o.release()
