"""Exact per-pixel integrals over an equirectangular map (irradiance, total power).

These use the same quadrature as :func:`lumifolia.sh.project_equirect`: every pixel
weighted by its exact solid angle (:func:`lumifolia.sky.mapping.pixel_solid_angles`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lumifolia import equirect as mapping

LUMINANCE_REC709 = np.array([0.2126, 0.7152, 0.0722])


@lru_cache(maxsize=2)  # a grid is 24 B a pixel: keep few (an 8k sky: 0.8 GB each)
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


def _row_blocks(width: int, height: int):
    """(row slice, directions (rows·W, 3), solid angles (rows,)) over blocks of ~1 M pixels.

    The whole-map integrals below walk the map a block of rows at a time, so they need no
    (H, W, 3) float64 direction grid (24 bytes a pixel) or float64 copy of the map.
    """
    omega = mapping.pixel_solid_angles(width, height)[:, 0]
    u = (np.arange(width) + 0.5) / width
    block = max(1, (1 << 20) // width)
    for r0 in range(0, height, block):
        r1 = min(r0 + block, height)
        uu, vv = np.meshgrid(u, (np.arange(r0, r1) + 0.5) / height)
        yield slice(r0, r1), mapping.uv_to_direction(uu, vv).reshape(-1, 3), omega[r0:r1]


def irradiance_on_planes(img: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """E(n) = Σ_pixels L max(n·ω, 0) Ω for each normal (N, 3) → (N, 3) RGB (float64).

    A single normal (3,) gives (3,).
    """
    img = np.asarray(img)
    h, w = img.shape[:2]
    n = np.asarray(normals, dtype=np.float64)
    single = n.ndim == 1
    n = np.atleast_2d(n)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    out = np.zeros((len(n), img.shape[2]))
    for rows, dirs, omega in _row_blocks(w, h):
        weighted = (np.asarray(img[rows], dtype=np.float64) * omega[:, None, None]).reshape(
            -1, img.shape[2]
        )
        cos = np.maximum(dirs @ n.T, 0.0)  # (rows·W, N)
        out += cos.T @ weighted
    return out[0] if single else out


def total_radiant_solid_angle_integral(img: np.ndarray) -> np.ndarray:
    """∫ L dω over the whole sphere, RGB (3,) — the scale against which a sun's share is judged."""
    img = np.asarray(img)
    h, w = img.shape[:2]
    omega = mapping.pixel_solid_angles(w, h)[:, 0]
    # per-row sums in float64 (a row at a time through the reduction), weighted by row Ω
    return np.einsum("hwc,h->c", img, omega, dtype=np.float64)
