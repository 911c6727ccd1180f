"""Normal maps generated from colour maps (Clasen & Hege §3.1).

The paper takes the mean colour intensity as a height field and turns its
gradient into a tangent-space normal: bright = high. With h(x, y) in texel
units (x = column = +u, y = row = +v), the surface z = s · h has the normal
(-s ∂h/∂x, -s ∂h/∂y, 1) / |·|, where s is the ``strength`` (texel heights per
unit intensity). Central differences wrap around, because bark and leaf
textures are sampled with repeat. Components are in the (T, B, N) frame of
:func:`lumifolia.plants.geometry.compute_tangents` (T along +u, B along +v).
"""

from __future__ import annotations

import numpy as np

from lumifolia.errors import LumifoliaError


def height_from_color(rgba: np.ndarray) -> np.ndarray:
    """Mean of the colour channels (alpha ignored), float64 (H, W)."""
    a = np.asarray(rgba)
    if a.ndim == 2:
        return a.astype(np.float64)
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise LumifoliaError(f"normal map: expected an (H, W[, 1|3|4]) image, got shape {a.shape}")
    ch = 1 if a.shape[2] == 1 else 3
    return a[..., :ch].astype(np.float64).mean(axis=2)


def normal_map_from_color(
    rgba: np.ndarray, strength: float = 2.0, *, alpha_cutoff: float | None = None
) -> np.ndarray:
    """Tangent-space normal map (H, W, 3) float32 in [-1, 1] from a colour image.

    ``strength`` scales the height (intensity 0..1 → 0..strength texels). A flat colour
    gives exactly (0, 0, 1) everywhere. With ``alpha_cutoff`` and an RGBA image, cut-out
    texels take the mean opaque height, so leaf outlines do not become cliffs.
    """
    h = height_from_color(rgba)
    a = np.asarray(rgba)
    if alpha_cutoff is not None and a.ndim == 3 and a.shape[2] == 4:
        opaque = a[..., 3] >= alpha_cutoff
        if opaque.any() and not opaque.all():
            h = np.where(opaque, h, h[opaque].mean())
    dx = 0.5 * (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1))
    dy = 0.5 * (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0))
    n = np.stack([-strength * dx, -strength * dy, np.ones_like(h)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return n.astype(np.float32)


def encode_normal_map(n: np.ndarray) -> np.ndarray:
    """[-1, 1] normals → uint8 RGB (for export as a PNG)."""
    return np.clip(np.round((np.asarray(n) * 0.5 + 0.5) * 255.0), 0, 255).astype(np.uint8)


def decode_normal_map(rgb8: np.ndarray) -> np.ndarray:
    """uint8 RGB (or float in 0..1) → unit normals in [-1, 1] (float32)."""
    a = np.asarray(rgb8)
    x = a.astype(np.float32) / 255.0 if a.dtype == np.uint8 else a.astype(np.float32)
    n = x[..., :3] * 2.0 - 1.0
    ln = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(ln > 1e-6, n / np.maximum(ln, 1e-6), np.array([0, 0, 1], np.float32))
