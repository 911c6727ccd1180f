"""Plain data objects of the sky stage."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Sun:
    """The sun as a directional light.

    direction: unit vector towards the sun (world frame, y up).
    irradiance: RGB irradiance on a plane facing the sun (W/m²-ish, linear Rec.709).
    angular_radius: radians, of the uniform disk with this irradiance and the peak
        radiance found (≈ 0.27° for real 1k skies, whose sun is blurred over ~2 pixels).
    solid_angle: steradians of that disk, 2π(1 − cos angular_radius), so that
        ``radiance`` is what a renderer draws the disk with.
    cut_radius: radians of the region that was cut out of the map and filled
        (≥ angular_radius: it also holds the blur and the brightest aureole); 0 if unknown.
    """

    direction: np.ndarray
    irradiance: np.ndarray
    angular_radius: float
    solid_angle: float
    cut_radius: float = 0.0

    @property
    def radiance(self) -> np.ndarray:
        """Mean RGB radiance over the disk."""
        return self.irradiance / max(self.solid_angle, 1e-30)


@dataclass
class SkyLight:
    """A sky ready for lighting: the sun (or None), the residual map, and its SH projection.

    residual: equirectangular (H, W, 3) float32 linear RGB, sun region filled in
    (see :mod:`lumifolia.sky.mapping`). sh: (order², 3) radiance coefficients of the residual.
    """

    sun: Sun | None
    residual: np.ndarray
    sh: np.ndarray
    sh_order: int
    source: Path | None = None
    meta: dict = field(default_factory=dict)
