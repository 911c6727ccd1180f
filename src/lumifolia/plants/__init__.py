"""Plant models: importers (OBJ+MTL, glTF/GLB, species TOML), procedural species,
Schlick two-layer materials, normal maps from colour, simplification for LOD.

Every PlantModel is in the object frame: y up, metres, the base of the trunk at the
origin (scenes place instances by it). Parts carry float32 positions, unit normals,
(V, 4) tangents, UVs (glTF convention: v down the image) and int32 faces.
"""

from __future__ import annotations

from lumifolia.plants.api import build_species, list_species, load_plant
from lumifolia.plants.geometry import compute_tangents, vertex_normals
from lumifolia.plants.mesh import PlantWarning
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.plants.normalmap import normal_map_from_color
from lumifolia.plants.simplify import leaf_area, simplify

__all__ = [
    "MeshPart",
    "PlantModel",
    "PlantWarning",
    "build_species",
    "compute_tangents",
    "leaf_area",
    "list_species",
    "load_plant",
    "normal_map_from_color",
    "simplify",
    "vertex_normals",
]
