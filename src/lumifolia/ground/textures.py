"""Generated detail textures per ground class: tileable, seeded, Gaussian, exact mean.

Why generated, not CC0 photographs: the machines that build lumifolia reach no texture
site; generated maps are tileable by construction (they are sums of the tile's own Fourier
modes), reproducible from a seed, and their mean is set exactly to the measured albedo
(classes.py). And they are Gaussian random fields, which is what makes the variance-
preserving blend of the stochastic tiling (tiling.py; Heitz & Neyret 2018) keep their
histogram without a lookup table.

Each class: two zero-mean, unit-variance fields with a 1/f^β power spectrum (numpy FFT),
    albedo = mean · (1 + variation·g₁) + hue_variation·g₂·(alt − mean)
(so its mean is exactly ``mean_albedo``), and a relief field → tangent-space normal map
(T = +u along columns, B = +v along rows, N up; the plants' convention, interfaces.md).
Generating all four at 256² takes ≈ 0.1 s: no cache (hashing would cost as much).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.ground.classes import GROUND_CLASSES, GroundClass
from lumifolia.limits import check_limit


@dataclass(frozen=True)
class GroundTextures:
    """albedo (C, N, N, 3) float32 linear; normal (C, N, N, 3) float32 in [-1, 1] (T, B, N);
    mean (C, 3) float64, the albedo maps' exact means; classes as in GROUND_CLASSES."""

    albedo: np.ndarray
    normal: np.ndarray
    mean: np.ndarray
    classes: tuple[GroundClass, ...]


def gaussian_field(n: int, beta: float, rng: np.random.Generator) -> np.ndarray:
    """Periodic (n, n) zero-mean unit-variance Gaussian field with power spectrum ∝ 1/f^β."""
    f = np.fft.fftfreq(n)
    fr = np.hypot(f[:, None], f[None, :])
    amp = np.zeros_like(fr)
    amp[fr > 0] = fr[fr > 0] ** (-beta / 2.0)
    spec = np.fft.fft2(rng.standard_normal((n, n))) * amp
    g = np.fft.ifft2(spec).real
    g -= g.mean()
    return g / g.std()


def normal_from_height(h: np.ndarray, texel_m: float) -> np.ndarray:
    """Tangent-space normals of a periodic height field (m) with texel spacing ``texel_m``."""
    dhdu = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / (2.0 * texel_m)
    dhdv = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / (2.0 * texel_m)
    n = np.stack([-dhdu, -dhdv, np.ones_like(h)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def class_texture(c: GroundClass, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng([seed, sum(map(ord, c.name))])
    g1 = gaussian_field(n, c.spectrum_slope, rng)
    g2 = gaussian_field(n, c.spectrum_slope + 0.6, rng)
    hgt = gaussian_field(n, c.spectrum_slope + 1.0, rng) * c.bump_m
    mean = np.asarray(c.mean_albedo)
    alt = np.asarray(c.alt_albedo)
    alb = mean * (1.0 + c.variation * g1[..., None]) + c.hue_variation * g2[..., None] * (
        alt - mean
    )
    # a floor at 1 % of the mean keeps albedo positive where both patterns dip (≈ 4.5σ: 22
    # of 65536 grass texels, 5 forest-floor, none else at 256²); the exact mean is restored
    alb = np.maximum(alb, 0.01 * mean)
    alb *= mean / alb.reshape(-1, 3).mean(axis=0)
    nrm = normal_from_height(hgt, c.tile_size_m / n)
    return alb.astype(np.float32), nrm.astype(np.float32)


def ground_textures(size: int = 256, seed: int = 0) -> GroundTextures:
    """All classes' albedo and normal maps at ``size``² texels per tile."""
    size = int(size)
    check_limit("texture_pixels", size * size, "ground texture")
    if size < 8 or size & (size - 1):
        from lumifolia.errors import LumifoliaError

        raise LumifoliaError(f"ground texture size {size}: must be a power of two ≥ 8")
    maps = [class_texture(c, size, seed) for c in GROUND_CLASSES]
    albedo = np.stack([m[0] for m in maps])
    normal = np.stack([m[1] for m in maps])
    mean = albedo.reshape(len(maps), -1, 3).astype(np.float64).mean(axis=1)
    return GroundTextures(albedo, normal, mean, GROUND_CLASSES)
