"""On-screen text: lines drawn with Pillow into an RGBA image, uploaded as a texture."""

from __future__ import annotations

import moderngl
import numpy as np
from PIL import Image, ImageDraw, ImageFont


def text_image(
    lines: list[str], size: tuple[int, int], origin=(8, 8), line_px: int = 14
) -> np.ndarray:
    """RGBA uint8 (H, W, 4), transparent except a dark box with white text, top-left."""
    w, h = size
    img = Image.new("RGBA", (w, h), (0, 0, 0, 0))
    if lines:
        d = ImageDraw.Draw(img)
        font = ImageFont.load_default()
        box_w = min(w - origin[0], 8 + max(int(d.textlength(ln, font=font)) for ln in lines))
        box_h = min(h - origin[1], 6 + line_px * len(lines))
        d.rectangle(
            [origin[0] - 4, origin[1] - 3, origin[0] + box_w, origin[1] + box_h],
            fill=(0, 0, 0, 150),
        )
        for i, ln in enumerate(lines):
            d.text((origin[0], origin[1] + i * line_px), ln, fill=(255, 255, 255, 255), font=font)
    return np.asarray(img, np.uint8)


class Overlay:
    """A window-sized RGBA texture holding the current overlay text."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        self.ctx = ctx
        self.tex: moderngl.Texture | None = None
        self.size = (0, 0)
        self.resize(size)
        self.lines: list[str] = []

    def resize(self, size: tuple[int, int]) -> None:
        size = (max(1, int(size[0])), max(1, int(size[1])))
        if size != self.size:
            if self.tex is not None:
                self.tex.release()
            self.tex = self.ctx.texture(size, 4)
            self.size = size
            self.lines = []

    def update(self, lines: list[str]) -> None:
        if lines != self.lines:
            self.tex.write(text_image(lines, self.size).tobytes())
            self.lines = list(lines)

    def release(self) -> None:
        if self.tex is not None:
            self.tex.release()
