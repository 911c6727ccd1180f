"""Ground materials: per land-cover class detail textures, stochastic tiling, blend weights.

    classes.GROUND_CLASSES          grass, soil, rock, forest_floor: mean albedo (cited), tile size
    textures.ground_textures(...)   generated, seeded, tileable albedo + normal maps per class
    tiling.hex_tile(...)            numpy mirror of shaders/ground_material.glsl's hex tiling
    blend.weights_from_slope(...)   class weights from slope / height
    blend.weights_from_landcover(.) class weights from a land-cover raster (ESA WorldCover codes)

Standalone building blocks for issue 14 item 2: the forward pass includes
``ground_material.glsl`` and binds the arrays these functions make (docs/look.md, wiring).
"""

from lumifolia.ground.blend import weights_from_landcover, weights_from_slope
from lumifolia.ground.classes import GROUND_CLASSES, GroundClass
from lumifolia.ground.textures import GroundTextures, ground_textures
from lumifolia.ground.tiling import hex_tile

__all__ = [
    "GROUND_CLASSES",
    "GroundClass",
    "GroundTextures",
    "ground_textures",
    "hex_tile",
    "weights_from_landcover",
    "weights_from_slope",
]
