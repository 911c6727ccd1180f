"""Stochastic tiling (numpy mirror of shaders/ground_material.glsl): no repeat at any distance.

Heitz & Neyret 2018, "High-Performance By-Example Noise using a Histogram-Preserving
Blending Operator" (HPG): the plane is cut into a triangle grid; each grid vertex shows the
texture at its own random offset; a point blends the three vertices of its triangle with
barycentric weights wᵢ by the *variance-preserving* operator

    out = μ + Σ wᵢ (tᵢ − μ) / √(Σ wᵢ²)

Its mean is μ (each tᵢ has mean μ over random offsets; the weights sum to 1 before the
normalisation, which only scales deviations), and for a Gaussian texture — ours are
(textures.py) — the blend is again Gaussian with the texture's variance, so the histogram is
kept without the paper's lookup tables. The offsets come from an integer hash of the vertex
(Wellons's "lowbias32"), the same bits in numpy (uint32) and GLSL (uint).

Sampling: bilinear, wrapped, texel centres at (i + ½)/N — what GL's ``texture()`` does with
REPEAT and LINEAR (no mipmaps in the mirror; the shader passes the un-offset derivatives to
``textureGrad`` so the offsets cause no mip seams).
"""

from __future__ import annotations

import numpy as np

GRID_SCALE = 2.0 * np.sqrt(3.0)  # triangle grid vertices per texture tile (Heitz–Neyret)


def lowbias32(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.uint32)
    with np.errstate(over="ignore"):
        x = x ^ (x >> np.uint32(16))
        x = x * np.uint32(0x7FEB352D)
        x = x ^ (x >> np.uint32(15))
        x = x * np.uint32(0x846CA68B)
        x = x ^ (x >> np.uint32(16))
    return x


def vertex_offset(vx: np.ndarray, vy: np.ndarray, seed: int = 0) -> np.ndarray:
    """Random texture offset in [0, 1)² of triangle-grid vertex (vx, vy) (int arrays)."""
    with np.errstate(over="ignore"):
        h = lowbias32(
            np.asarray(vx).astype(np.int64).astype(np.uint32) * np.uint32(0x8DA6B343)
            ^ np.asarray(vy).astype(np.int64).astype(np.uint32) * np.uint32(0xD8163841)
            ^ np.uint32(seed)
        )
    return np.stack([(h & np.uint32(0xFFFF)) / 65536.0, (h >> np.uint32(16)) / 65536.0], -1)


def triangle_grid(uv: np.ndarray, cells: float = 1.0):
    """Barycentric weights (…, 3) and vertex ids (…, 3, 2) of uv's triangle (Heitz–Neyret)."""
    p = np.asarray(uv, np.float64) * (GRID_SCALE * cells)
    sk = np.stack([p[..., 0] - 0.57735027 * p[..., 1], 1.15470054 * p[..., 1]], -1)
    base = np.floor(sk).astype(np.int64)
    f = sk - base
    z = 1.0 - f[..., 0] - f[..., 1]
    up = z > 0.0
    w = np.where(
        up[..., None],
        np.stack([z, f[..., 1], f[..., 0]], -1),
        np.stack([-z, 1.0 - f[..., 1], 1.0 - f[..., 0]], -1),
    )
    e = np.zeros_like(base)
    ex, ey, exy = e + [1, 0], e + [0, 1], e + [1, 1]
    v1 = np.where(up[..., None], base, base + exy)
    v2 = np.where(up[..., None], base + ey, base + ex)
    v3 = np.where(up[..., None], base + ex, base + ey)
    return w, np.stack([v1, v2, v3], -2)


def sample_bilinear(tex: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """GL REPEAT + LINEAR lookup of tex (N, M, C) at uv (…, 2); v runs along rows."""
    n_v, n_u = tex.shape[:2]
    x = np.asarray(uv[..., 0], np.float64) * n_u - 0.5
    y = np.asarray(uv[..., 1], np.float64) * n_v - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(np.int64) % n_u
    y0 = y0.astype(np.int64) % n_v
    x1, y1 = (x0 + 1) % n_u, (y0 + 1) % n_v
    t = np.asarray(tex, np.float64)
    return (
        t[y0, x0] * (1 - fx) * (1 - fy)
        + t[y0, x1] * fx * (1 - fy)
        + t[y1, x0] * (1 - fx) * fy
        + t[y1, x1] * fx * fy
    )


def hex_tile(
    tex: np.ndarray,
    uv: np.ndarray,
    mean: np.ndarray | None = None,
    cells: float = 1.0,
    seed: int = 0,
) -> np.ndarray:
    """Stochastically tiled lookup of tex (N, N, C) at uv (…, 2) (tile units)."""
    mu = tex.reshape(-1, tex.shape[-1]).mean(0) if mean is None else np.asarray(mean)
    w, verts = triangle_grid(uv, cells)
    acc = np.zeros(np.shape(uv)[:-1] + (tex.shape[-1],))
    for i in range(3):
        off = vertex_offset(verts[..., i, 0], verts[..., i, 1], seed)
        acc += w[..., i : i + 1] * (sample_bilinear(tex, np.asarray(uv) + off) - mu)
    return mu + acc / np.sqrt((w * w).sum(-1, keepdims=True))
