"""Ground-material class weights from a scene's land-cover raster, per terrain vertex.

The scene's legend names classes (``grass``, ``soil``, ``forest_floor``, … — the names of
:data:`lumifolia.scene.raster.LAND_COVER_ALBEDO`, or its own); each name maps to one of the
four ground classes (:data:`LEGEND_TO_GROUND`). The class raster (draped onto the terrain's
extent) is box-averaged over one vertex spacing, so a vertex gets the class fractions of
the ground around it and borders blend across one triangle instead of stepping; texels
whose name has no ground class, and texels the raster does not cover, keep the slope's
weights (:func:`lumifolia.ground.blend.weights_from_slope`) in proportion.
"""

from __future__ import annotations

import numpy as np

from lumifolia.ground.blend import weights_from_slope
from lumifolia.ground.classes import CLASS_INDEX
from lumifolia.scene.types import Terrain

# legend class name → ground class (names of scene/raster.py's LAND_COVER_ALBEDO and a few
# common synonyms); anything else keeps the slope's weights
LEGEND_TO_GROUND = {
    "grass": "grass",
    "grassland": "grass",
    "meadow": "grass",
    "pasture": "grass",
    "soil": "soil",
    "field": "soil",
    "cropland": "soil",
    "sand": "soil",
    "road": "soil",
    "built": "soil",
    "rock": "rock",
    "bare": "rock",
    "snow": "rock",
    "scree": "rock",
    "forest_floor": "forest_floor",
    "forest": "forest_floor",
    "woodland": "forest_floor",
    "shrubland": "forest_floor",
}


def class_fractions(
    codes: np.ndarray, covered: np.ndarray, names: dict[int, str], window_px: float
) -> np.ndarray:
    """(H, W, 5) fractions of grass, soil, rock, forest floor and "no ground class" over a
    box of ``window_px`` texels around each texel (scipy.ndimage.uniform_filter)."""
    from scipy.ndimage import uniform_filter

    codes = np.asarray(codes)
    ind = np.zeros(codes.shape + (5,), np.float64)
    known = np.zeros(codes.shape, bool)
    for value, name in names.items():
        g = LEGEND_TO_GROUND.get(str(name).lower())
        if g is None:
            continue
        sel = (codes == int(value)) & covered
        ind[..., CLASS_INDEX[g]] += sel
        known |= sel
    ind[..., 4] = ~known
    size = max(int(round(window_px)), 1)
    if size > 1:
        ind = np.stack([uniform_filter(ind[..., k], size, mode="nearest") for k in range(5)], -1)
        ind = np.clip(ind, 0.0, 1.0)  # the filter's running sums leave −1e-17s
    return ind


def vertex_weights(
    terrain: Terrain, codes: np.ndarray, covered: np.ndarray | None, names: dict[int, str]
) -> tuple[np.ndarray, dict]:
    """(V, 4) float32 class weights of the terrain's vertices from the draped class raster
    (texel row 0 = the terrain's v = 0 edge, as its colour drape), and stats: the mean
    weight per class and the fraction of weight that came from slope."""
    from lumifolia.terrain import slope_degrees

    codes = np.asarray(codes)
    h, w = codes.shape
    if covered is None:
        covered = np.ones(codes.shape, bool)
    rows, cols = terrain.heights.shape
    texels_per_spacing = max(w / max(cols - 1, 1), h / max(rows - 1, 1))
    frac = class_fractions(codes, covered, names, texels_per_spacing)
    uv = np.asarray(terrain.uvs, np.float64)
    # the same nearest texel the colour drape gives each vertex (terrain_from_heights)
    px = np.clip((uv[:, 0] * (w - 1)).round().astype(int), 0, w - 1)
    py = np.clip((uv[:, 1] * (h - 1)).round().astype(int), 0, h - 1)
    f = frac[py, px]
    p = np.asarray(terrain.positions, np.float64)
    slope_w = weights_from_slope(slope_degrees(terrain, p[:, 0], p[:, 2]))
    out = f[:, :4] + f[:, 4:5] * slope_w
    out /= np.maximum(out.sum(1, keepdims=True), 1e-12)
    stats = {
        "mean_weights": {
            name: float(out[:, k].mean())
            for name, k in sorted(CLASS_INDEX.items(), key=lambda kv: kv[1])
        },
        "from_slope": float(f[:, 4].mean()),
    }
    return out.astype(np.float32), stats
