"""The one equirectangular (latitude-longitude) mapping between pixels and directions.

A low-level module (numpy only) so that :mod:`lumifolia.sh` and the sky stage can both use
it without an import loop; :mod:`lumifolia.sky.mapping` re-exports it for existing imports.

World frame: right-handed, y up, metres. Compass: -z is north, +x is east
(so +z is south). Azimuth is measured from north towards east.

An H×W map (W = 2H) covers the sphere: the top row is the zenith (+y), the
bottom row the nadir; column u = 0.5 (the image centre) looks north (-z),
u = 0.75 looks east (+x). Values sit at pixel centres. Mitsuba 3's ``envmap`` is *not*
the same layout (measured by the reference area: a half turn about y, and its rows sit
on pixel corners in v), so :mod:`lumifolia.reference.envmap` resamples our maps for it.

    u = 0.5 + atan2(x, -z) / (2π)        v = acos(y) / π
    x = sin θ sin φ,  y = cos θ,  z = -sin θ cos φ,  θ = π v,  φ = 2π (u - 0.5)
"""

from __future__ import annotations

import numpy as np


def uv_to_direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Texture coordinates in [0,1]² → unit directions (..., 3)."""
    theta = np.pi * np.asarray(v, dtype=np.float64)
    phi = 2.0 * np.pi * (np.asarray(u, dtype=np.float64) - 0.5)
    s = np.sin(theta)
    return np.stack([s * np.sin(phi), np.cos(theta), -s * np.cos(phi)], axis=-1)


def direction_to_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directions (..., 3) (need not be unit) → (u, v) in [0,1]."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    u = 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi)
    u = np.mod(u, 1.0)
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    return u, v


def direction_to_pixel(d: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions → integer (row, col) of the pixel that contains them."""
    u, v = direction_to_uv(d)
    col = np.minimum((u * width).astype(np.int64), width - 1)
    row = np.minimum((v * height).astype(np.int64), height - 1)
    return row, col


def pixel_directions(width: int, height: int) -> np.ndarray:
    """Unit direction through each pixel centre, shape (H, W, 3)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    return uv_to_direction(uu, vv)


def pixel_solid_angles(width: int, height: int) -> np.ndarray:
    """Exact solid angle of each pixel, shape (H, 1): rows differ, columns do not.

    A pixel spans Δφ = 2π/W and θ in [θ0, θ1]: Ω = Δφ (cos θ0 - cos θ1). They sum to 4π exactly.
    """
    theta_edges = np.pi * np.arange(height + 1) / height
    band = np.cos(theta_edges[:-1]) - np.cos(theta_edges[1:])
    return (2.0 * np.pi / width * band)[:, None]


def azimuth_elevation(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compass azimuth (radians, north towards east, in [0, 2π)) and elevation above the horizon."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    az = np.mod(np.arctan2(d[..., 0], -d[..., 2]), 2.0 * np.pi)
    el = np.arcsin(np.clip(d[..., 1], -1.0, 1.0))
    return az, el


def direction_from_azimuth_elevation(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`azimuth_elevation` (radians)."""
    az = np.asarray(azimuth, dtype=np.float64)
    el = np.asarray(elevation, dtype=np.float64)
    c = np.cos(el)
    return np.stack([c * np.sin(az), np.sin(el), -c * np.cos(az)], axis=-1)
