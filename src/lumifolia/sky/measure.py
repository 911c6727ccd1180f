"""Exact per-pixel integrals over an equirectangular map (irradiance, total power).

These use the same quadrature as :func:`lumifolia.sh.project_equirect`: every pixel
weighted by its exact solid angle (:func:`lumifolia.sky.mapping.pixel_solid_angles`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lumifolia import equirect as mapping

LUMINANCE_REC709 = np.array([0.2126, 0.7152, 0.0722])


@lru_cache(maxsize=8)
def _geometry(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    dirs = mapping.pixel_directions(width, height)
    omega = mapping.pixel_solid_angles(width, height)
    dirs.setflags(write=False)
    omega.setflags(write=False)
    return dirs, omega


def pixel_geometry(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Cached (read-only) pixel-centre directions (H, W, 3) and solid angles (H, 1)."""
    return _geometry(int(width), int(height))


def luminance(img: np.ndarray) -> np.ndarray:
    """Rec.709 luminance of linear RGB (..., 3) → (...), float64."""
    return np.asarray(img, dtype=np.float64) @ LUMINANCE_REC709


def irradiance_on_planes(img: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """E(n) = Σ_pixels L max(n·ω, 0) Ω for each normal (N, 3) → (N, 3) RGB (float64).

    A single normal (3,) gives (3,).
    """
    img = np.asarray(img)
    h, w = img.shape[:2]
    dirs, omega = pixel_geometry(w, h)
    n = np.asarray(normals, dtype=np.float64)
    single = n.ndim == 1
    n = np.atleast_2d(n)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    weighted = (np.asarray(img, dtype=np.float64) * omega[..., None]).reshape(-1, 3)
    cos = np.maximum(dirs.reshape(-1, 3) @ n.T, 0.0)  # (HW, N)
    out = cos.T @ weighted
    return out[0] if single else out


def total_radiant_solid_angle_integral(img: np.ndarray) -> np.ndarray:
    """∫ L dω over the whole sphere, RGB (3,) — the scale against which a sun's share is judged."""
    img = np.asarray(img, dtype=np.float64)
    h, w = img.shape[:2]
    _, omega = pixel_geometry(w, h)
    return (img * omega[..., None]).reshape(-1, 3).sum(axis=0)
