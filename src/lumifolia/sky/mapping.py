"""The equirectangular mapping, re-exported from :mod:`lumifolia.equirect`.

The maths lives below ``lumifolia.sh`` (which must not import the sky package); this name
stays so that ``from lumifolia.sky import mapping`` keeps working everywhere.
"""

from __future__ import annotations

from lumifolia.equirect import (
    azimuth_elevation,
    direction_from_azimuth_elevation,
    direction_to_pixel,
    direction_to_uv,
    pixel_directions,
    pixel_solid_angles,
    uv_to_direction,
)

__all__ = [
    "azimuth_elevation",
    "direction_from_azimuth_elevation",
    "direction_to_pixel",
    "direction_to_uv",
    "pixel_directions",
    "pixel_solid_angles",
    "uv_to_direction",
]
