"""Render targets: the HDR float framebuffer (optionally multisampled) and its resolve, with
a second attachment holding the LOD level each pixel was drawn at."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.render.context import park

LEVEL_CODES = np.array([0, 1, 2, 254, 255], np.int32)  # levels, terrain, sky/background


def check_target_size(ctx: moderngl.Context, width: int, height: int) -> None:
    """Refuse a frame the GL cannot hold, before allocating: GL's own error for an oversized
    texture is a bare INVALID_VALUE at a later call."""
    info = ctx.info
    cap = min(
        int(info.get("GL_MAX_TEXTURE_SIZE", 1 << 14)),
        int(info.get("GL_MAX_RENDERBUFFER_SIZE", 1 << 14)),
    )
    viewport = info.get("GL_MAX_VIEWPORT_DIMS", (cap, cap))
    cap_w, cap_h = min(cap, int(viewport[0])), min(cap, int(viewport[1]))
    if not (1 <= width <= cap_w and 1 <= height <= cap_h):
        raise LumifoliaError(
            f"frame size {width}×{height} is outside what this OpenGL driver can render "
            f"(1…{cap_w} × 1…{cap_h}, GL_MAX_TEXTURE_SIZE / GL_MAX_VIEWPORT_DIMS); "
            "render a smaller frame"
        )


class HdrTarget:
    """RGBA32F colour + R8UI level code + depth, ``samples``-times multisampled, resolved
    into plain textures.

    32-bit float because the sun disk's radiance (irradiance / solid angle, ~1e7 and more
    for real skies) overflows half floats. The level attachment is an integer buffer (its
    multisample resolve takes one sample, never a mix of two codes) holding 255 − code, so
    the clear value 0 means background (code 255).
    """

    def __init__(self, ctx: moderngl.Context, width: int, height: int, samples: int = 1):
        self.ctx = ctx
        check_target_size(ctx, width, height)
        self.size = (width, height)
        self.samples = min(samples, max(ctx.max_samples, 1)) if samples > 1 else 1
        self.resolved = ctx.texture((width, height), 4, dtype="f4")
        self.resolved.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.level_resolved = ctx.texture((width, height), 1, dtype="u1")
        self.resolve_fbo = ctx.framebuffer(color_attachments=[self.resolved])
        self.level_resolve_fbo = ctx.framebuffer(color_attachments=[self.level_resolved])
        self.color_rb = self.level_rb = self.level_src = self.color_src = None
        if self.samples > 1:
            self.color_rb = ctx.renderbuffer((width, height), 4, samples=self.samples, dtype="f4")
            self.level_rb = ctx.renderbuffer((width, height), 1, samples=self.samples, dtype="u1")
            self.depth_rb = ctx.depth_renderbuffer((width, height), samples=self.samples)
            self.fbo = ctx.framebuffer(
                color_attachments=[self.color_rb, self.level_rb], depth_attachment=self.depth_rb
            )
            # single-attachment views of the multisampled buffers, for the resolve blits
            self.color_src = ctx.framebuffer(color_attachments=[self.color_rb])
            self.level_src = ctx.framebuffer(color_attachments=[self.level_rb])
        else:
            self.depth_rb = ctx.depth_renderbuffer((width, height))
            self.fbo = ctx.framebuffer(
                color_attachments=[self.resolved, self.level_resolved],
                depth_attachment=self.depth_rb,
            )

    def begin(self) -> None:
        self.fbo.use()
        self.fbo.viewport = (0, 0, *self.size)
        self.fbo.color_mask = ((True,) * 4, (True,) * 4)
        self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)

    def colour_only(self, on: bool) -> None:
        """Write only the colour attachment (full-screen passes leave the level codes)."""
        self.fbo.color_mask = ((True,) * 4, (not on,) * 4)

    def resolve(self) -> moderngl.Texture:
        if self.samples > 1:
            self.ctx.copy_framebuffer(self.resolve_fbo, self.color_src)
        return self.resolved

    def read(self) -> np.ndarray:
        """(H, W, 3) float32, row 0 = top of the image."""
        tex = self.resolve()
        data = np.frombuffer(tex.read(), np.float32).reshape(self.size[1], self.size[0], 4)
        return np.ascontiguousarray(data[::-1, :, :3])

    def read_levels(self) -> np.ndarray:
        """(H, W) uint8 level codes, row 0 = top."""
        if self.samples > 1:
            self.ctx.copy_framebuffer(self.level_resolve_fbo, self.level_src)
        w, h = self.size
        raw = np.frombuffer(self.level_resolved.read(), np.uint8)
        stride = raw.size // h  # rows are padded to 4 bytes
        v = raw.reshape(h, stride)[:, :w][::-1].astype(np.int32)
        return (255 - v).astype(np.uint8)

    def release(self) -> None:
        park(self.ctx)
        for o in (
            self.fbo,
            self.resolve_fbo,
            self.level_resolve_fbo,
            self.level_src,
            self.color_src,
            self.resolved,
            self.level_resolved,
            self.color_rb,
            self.level_rb,
            self.depth_rb,
        ):
            if o is not None:
                o.release()
