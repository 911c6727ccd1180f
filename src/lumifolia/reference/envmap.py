"""Our equirectangular sky → the bitmap Mitsuba 3's ``envmap`` plugin needs.

Measured with Mitsuba 3.9 (tests/reference/test_envmap.py pins it): the envmap
plugin looks a direction d up at u_m = atan2(d.x, -d.z)/2π (wrapped to [0, 1)),
v_m = acos(d.y)/π and interpolates bilinearly between values that sit on pixel
column centres in u but on *corners* in v: column j at u_m = (j + ½)/W (wrapping),
row i at v_m = i/(H-1) (the first and last rows sit on the poles). Our mapping
(:mod:`lumifolia.sky.mapping`) has
u = 0.5 + atan2(x, -z)/2π and values at pixel centres. So the two differ by a
half turn about y and half a pixel; passing our map through unchanged would
rotate the sky by 180°. Instead we resample: each Mitsuba grid point takes our
map's bilinear (centre-aligned) value in the grid point's direction.
"""

from __future__ import annotations

import numpy as np

from lumifolia import equirect as mapping


def mitsuba_grid_directions(width: int, height: int) -> np.ndarray:
    """Direction of each value of an (H, W) Mitsuba envmap bitmap, shape (H, W, 3)."""
    u = (np.arange(width) + 0.5) / width
    theta = np.pi * np.arange(height) / (height - 1)
    phi = 2.0 * np.pi * u
    s = np.sin(theta)[:, None]
    x = s * np.sin(phi)[None, :]
    y = np.broadcast_to(np.cos(theta)[:, None], x.shape)
    z = -s * np.cos(phi)[None, :]
    return np.stack([x, y, z], axis=-1)


def sample_bilinear(img: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Our map's bilinear value (pixel-centre samples, wrap in u, clamp in v) in directions d."""
    h, w = img.shape[:2]
    u, v = mapping.direction_to_uv(d)
    x = u * w - 0.5
    y = np.clip(v * h - 0.5, 0.0, h - 1.0)
    x0 = np.floor(x).astype(np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2) if h > 1 else np.zeros_like(x0)
    tx = (x - x0)[..., None]
    ty = (y - y0)[..., None] if h > 1 else np.zeros_like(tx)
    x0 %= w
    x1 = (x0 + 1) % w
    y1 = np.minimum(y0 + 1, h - 1)
    top = img[y0, x0] * (1 - tx) + img[y0, x1] * tx
    bot = img[y1, x0] * (1 - tx) + img[y1, x1] * tx
    return top * (1 - ty) + bot * ty


def to_mitsuba_envmap(residual: np.ndarray, height: int | None = None) -> np.ndarray:
    """Resample an (H, W, 3) map in our convention onto Mitsuba's envmap grid (float32).

    Mitsuba interpolates between corner-aligned rows, which blurs a sharp horizon by about
    one source pixel more than our centre-aligned lookup. So small maps go onto a finer
    grid (up to 4× the rows, at most 1024 + 1), which halves or quarters that extra blur.
    """
    h, w = residual.shape[:2]
    hm = height or max(h, min(4 * h, 1024)) + 1
    wm = 2 * (hm - 1)
    dirs = mitsuba_grid_directions(wm, hm)
    out = sample_bilinear(np.asarray(residual, np.float64), dirs)
    return np.ascontiguousarray(np.maximum(out, 0.0), dtype=np.float32)
