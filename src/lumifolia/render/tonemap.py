"""Exposure, filmic tone curve and sRGB encoding (numpy mirror of shaders/tonemap.frag).

- exposure: a linear scale before the curve. Manual: ``2**-ev`` (EV 0 = unscaled
  radiance). Automatic: ``key / L_avg`` with L_avg the log-average (geometric mean)
  luminance of the frame (Reinhard et al. 2002), key 0.18 by default.
- curve: Narkowicz's 2015 fit of the ACES RRT+ODT, x(2.51x+0.03)/(x(2.43x+0.59)+0.14),
  clamped to [0, 1]; it is monotone for x ≥ 0.
- sRGB: the IEC 61966-2-1 encoding (linear toe below 0.0031308, 1/2.4 power above).
"""

from __future__ import annotations

import numpy as np

REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb: np.ndarray) -> np.ndarray:
    return np.asarray(rgb, np.float64) @ REC709_LUMA


def log_average_luminance(hdr: np.ndarray, eps: float = 1e-4) -> float:
    """Geometric mean of the luminance (ignores NaN/Inf pixels)."""
    y = luminance(np.maximum(np.nan_to_num(hdr, nan=0.0, posinf=0.0), 0.0))
    return float(np.exp(np.mean(np.log(y + eps))))


def exposure_scale(
    hdr: np.ndarray | None = None, ev: float | None = None, key: float = 0.18
) -> float:
    """Linear pre-curve scale: manual ``2**-ev``, or automatic (log-average luminance)"""
    if ev is not None:
        return float(2.0 ** (-ev))
    if hdr is None:
        return 1.0
    return float(key / max(log_average_luminance(hdr), 1e-8))


def aces_narkowicz(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    a, b, c, d, e = 2.51, 0.03, 2.43, 0.59, 0.14
    return np.clip((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0,1] → sRGB-encoded [0,1]."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def srgb_decode(s: np.ndarray) -> np.ndarray:
    s = np.clip(np.asarray(s, np.float64), 0.0, 1.0)
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def tonemap(
    hdr: np.ndarray, exposure: float | None = None, ev: float | None = None, key: float = 0.18
) -> np.ndarray:
    """HDR radiance (H, W, 3) → display-referred sRGB in [0, 1] (float32).

    ``exposure`` (a linear scale) wins over ``ev``; with neither, exposure is automatic.
    """
    if exposure is None:
        exposure = exposure_scale(hdr, ev, key)
    x = (
        np.maximum(np.nan_to_num(np.asarray(hdr, np.float64), nan=0.0, posinf=65504.0), 0.0)
        * exposure
    )
    return srgb_encode(aces_narkowicz(x)).astype(np.float32)


def to_uint8(ldr: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(ldr) * 255.0), 0, 255).astype(np.uint8)
