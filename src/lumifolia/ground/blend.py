"""Per-point class weights (grass, soil, rock, forest floor) for the ground material.

From a land-cover raster where the scene gives one (ESA WorldCover 2021 class codes,
Zanaga et al. 2022), else from slope and height. Weights are ≥ 0 and sum to 1; the shader
gets them as a vec4 per vertex (or a splat texture) in GROUND_CLASSES order.
"""

from __future__ import annotations

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.ground.classes import CLASS_INDEX

# ESA WorldCover codes → ground class under the plants (forest → its litter floor).
WORLDCOVER = {
    10: "forest_floor",  # tree cover
    20: "forest_floor",  # shrubland
    30: "grass",  # grassland
    40: "soil",  # cropland (bare between the rows most of the year)
    50: "soil",  # built-up (no pavement class here)
    60: "rock",  # bare / sparse vegetation
    70: "rock",  # snow and ice (no snow class here)
    80: "soil",  # permanent water bodies (their banks)
    90: "grass",  # herbaceous wetland
    95: "forest_floor",  # mangroves
    100: "grass",  # moss and lichen
}


def _smoothstep(a: float, b: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((np.asarray(x, np.float64) - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def weights_from_slope(
    slope_deg: np.ndarray,
    height: np.ndarray | None = None,
    soil_slope: tuple[float, float] = (18.0, 28.0),
    rock_slope: tuple[float, float] = (30.0, 42.0),
    rock_height: tuple[float, float] | None = None,
) -> np.ndarray:
    """(…, 4) weights: grass on gentle ground, soil on steeper, rock on the steepest (and,
    with ``rock_height`` = (start, full) metres, above a height)."""
    s = np.asarray(slope_deg, np.float64)
    rock = _smoothstep(*rock_slope, s)
    if rock_height is not None and height is not None:
        rock = np.maximum(rock, _smoothstep(*rock_height, height))
    soil = _smoothstep(*soil_slope, s) * (1.0 - rock)
    grass = 1.0 - rock - soil
    w = np.zeros(s.shape + (4,))
    w[..., CLASS_INDEX["grass"]] = grass
    w[..., CLASS_INDEX["soil"]] = soil
    w[..., CLASS_INDEX["rock"]] = rock
    return w


def weights_from_landcover(
    codes: np.ndarray, mapping: dict[int, str] | None = None, soften_px: int = 3
) -> np.ndarray:
    """(H, W, 4) weights from a class-code raster; edges softened over ``soften_px`` pixels
    (a box filter, scipy.ndimage) so that class borders blend instead of stepping."""
    from scipy.ndimage import uniform_filter

    table = WORLDCOVER if mapping is None else mapping
    codes = np.asarray(codes)
    unknown = np.setdiff1d(np.unique(codes), list(table))
    if unknown.size:
        raise LumifoliaError(
            f"land-cover raster holds class codes {unknown[:8].tolist()} with no ground class"
        )
    w = np.zeros(codes.shape + (4,))
    for code, name in table.items():
        w[..., CLASS_INDEX[name]] += codes == code
    if soften_px > 1:
        w = np.stack([uniform_filter(w[..., k], soften_px, mode="nearest") for k in range(4)], -1)
    return w / w.sum(-1, keepdims=True)
