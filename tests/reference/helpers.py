"""Numpy helpers of the reference tests (an independent Schlick model, hemisphere quadrature)."""

from __future__ import annotations

import numpy as np


def hemisphere_grid(n: int = 400):
    """Midpoint grid over the upper hemisphere: directions (N, 3) and their solid angles (N,)."""
    th = (np.arange(n) + 0.5) / n * np.pi / 2
    ph = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    t, p = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    dw = (np.sin(t) * (np.pi / 2 / n) * (np.pi / n)).reshape(-1)
    return d, dw


def schlick_albedo(rho: np.ndarray, r: float, f0: float, cos_i: float) -> np.ndarray:
    """Directional albedo of Schlick's two-layer model (shaders/schlick.glsl), by quadrature."""
    wo, dw = hemisphere_grid()
    wi = np.array([np.sqrt(1 - cos_i**2), 0.0, cos_i])
    co = wo[:, 2]

    def fr(u):
        return f0 + (1 - f0) * np.clip(1 - u, 0, 1) ** 5

    def g(v):
        return v / (r - r * v + v)

    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    t = h[:, 2]
    gg = g(cos_i) * g(co)
    z = r / (1 + r * t * t - t * t) ** 2
    top = fr((h * wo).sum(1)) * (gg * z / (4 * np.pi * cos_i * co) + (1 - gg) / np.pi)
    low = (1 - fr(cos_i)) * (1 - fr(co)) / np.pi
    return (top * co * dw).sum() + (low * co * dw).sum() * np.asarray(rho, np.float64)
