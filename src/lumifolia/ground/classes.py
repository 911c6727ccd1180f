"""The four ground classes and their measured albedos.

Mean albedo targets (linear Rec.709 RGB; the Rec.709 luminance is what the tests pin):

| class        | luminance | measured range (source)                                   |
|--------------|-----------|-----------------------------------------------------------|
| grass        | 0.20      | grass 0.16–0.26 (Oke 1987, Boundary Layer Climates, T.1.1) |
| soil         | 0.19      | bare soils 0.05–0.40, dry loam ≈ 0.15–0.25 (Oke 1987)      |
| rock         | 0.30      | granite/sandstone 0.25–0.35 (Oke 1987; Brest 1987)         |
| forest floor | 0.12      | deciduous/coniferous litter & canopy 0.05–0.20 (Oke 1987)  |

The colours follow the spectral shape of each: grass green-weighted (chlorophyll's green
peak and red absorption, G > R > B), soil and litter red-brown (iron oxides, R > G > B),
rock near-neutral and slightly warm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GroundClass:
    name: str
    mean_albedo: tuple[float, float, float]  # linear Rec.709, the texture's exact mean
    measured_range: tuple[float, float]  # broadband albedo range the source gives
    tile_size_m: float  # metres one texture tile covers
    variation: float  # std of the luminance pattern, relative to the mean
    hue_variation: float  # std of the two-colour mix (0 = one hue)
    alt_albedo: tuple[float, float, float]  # the second colour of the mix (same luminance-ish)
    spectrum_slope: float  # power-spectrum exponent β of the pattern (1/f^β)
    bump_m: float  # RMS height of the normal map's relief, metres


GROUND_CLASSES: tuple[GroundClass, ...] = (
    GroundClass(
        "grass",
        (0.12, 0.24, 0.06),
        (0.16, 0.26),
        1.5,
        0.22,
        0.5,
        (0.17, 0.22, 0.07),
        1.6,
        0.004,
    ),
    GroundClass(
        "soil",
        (0.24, 0.18, 0.13),
        (0.15, 0.25),
        2.0,
        0.18,
        0.4,
        (0.20, 0.17, 0.14),
        2.2,
        0.006,
    ),
    GroundClass(
        "rock",
        (0.32, 0.30, 0.27),
        (0.25, 0.35),
        4.0,
        0.20,
        0.3,
        (0.30, 0.30, 0.30),
        2.6,
        0.03,
    ),
    GroundClass(
        "forest_floor",
        (0.15, 0.12, 0.08),
        (0.10, 0.15),
        2.5,
        0.25,
        0.5,
        (0.12, 0.12, 0.07),
        1.8,
        0.008,
    ),
)

CLASS_INDEX = {c.name: i for i, c in enumerate(GROUND_CLASSES)}
LUMA = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb) -> float | np.ndarray:
    return np.asarray(rgb, np.float64) @ LUMA
