"""Synthetic skies with a known sun, and the real skies' expected sun elevations."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from lumifolia.sky import mapping
from lumifolia.sky.measure import pixel_geometry

# name → sun elevation (degrees) listed in ../shared/data/README.md
REAL_SKIES = {
    "kloofendal_48d_partly_cloudy_puresky_1k.hdr": 48.0,
    "rustig_koppie_puresky_1k.hdr": 28.0,
    "quarry_01_1k.hdr": 10.0,
    "noon_grass_1k.hdr": 86.0,
}


@dataclass
class SyntheticSky:
    image: np.ndarray
    direction: np.ndarray
    radius: float  # radians
    radiance: np.ndarray  # RGB added inside the disk
    background: np.ndarray  # the map without the disk

    @property
    def irradiance(self) -> np.ndarray:
        """Exact irradiance of a uniform disk on a plane facing it: L π sin² r."""
        return self.radiance * np.pi * np.sin(self.radius) ** 2


@lru_cache(maxsize=4)
def _background(width: int, height: int) -> np.ndarray:
    d = pixel_geometry(width, height)[0]
    y = d[..., 1]
    up = np.clip(y, 0.0, 1.0)[..., None]
    sky = np.array([0.35, 0.55, 1.0]) * (0.6 + 0.8 * (1.0 - up)) + 0.05 * d[..., :1]
    ground = np.array([0.12, 0.10, 0.08]) * np.ones_like(up)
    t = np.clip(y * 20.0 + 0.5, 0.0, 1.0)[..., None]  # soft horizon
    out = (t * sky + (1.0 - t) * ground).astype(np.float64)
    out.setflags(write=False)
    return out


def smooth_background(width: int, height: int) -> np.ndarray:
    """A bluish sky brighter at the horizon, a darker warm ground: smooth, all positive."""
    return _background(width, height).copy()


def disk_coverage(
    direction: np.ndarray, radius: float, width: int, height: int, sub: int = 16
) -> np.ndarray:
    """Fraction of each pixel's solid angle inside the disk (sub×sub samples, sin θ weighted)."""
    cover = np.zeros((height, width))
    dirs = pixel_geometry(width, height)[0]
    margin = radius + 2.5 * np.pi / height
    near = np.argwhere(dirs @ direction >= np.cos(margin))
    s = (np.arange(sub) + 0.5) / sub
    su, sv = np.meshgrid(s, s)
    for r, c in near:
        u = (c + su) / width
        v = (r + sv) / height
        d = mapping.uv_to_direction(u, v)
        w = np.sin(np.pi * v)
        cover[r, c] = float(((d @ direction >= np.cos(radius)) * w).sum() / w.sum())
    return cover


def make_synthetic(
    elevation_deg: float,
    azimuth_deg: float,
    radius_deg: float,
    radiance: float | tuple[float, float, float],
    width: int = 1024,
) -> SyntheticSky:
    height = width // 2
    direction = mapping.direction_from_azimuth_elevation(
        np.radians(azimuth_deg), np.radians(elevation_deg)
    )
    rad = np.radians(radius_deg)
    lum = np.broadcast_to(np.asarray(radiance, dtype=np.float64), (3,)).copy()
    bg = smooth_background(width, height)
    cover = disk_coverage(direction, rad, width, height)
    img = bg + cover[..., None] * lum
    return SyntheticSky(img.astype(np.float32), direction, rad, lum, bg.astype(np.float32))
