"""Scenes: scene files (TOML), placement of instances, the built-in scenes.

load_scene(path) -> Scene        validated scene file (errors name field and line)
default_scene() -> Scene         the built-in meadow under the shipped real sky
shipped_scene_path(name)         "meadow", "meadow_100k", "grove"
GIS in: scene/raster.py (rasterio DEMs and drapes), scene/tables.py (bounded table and GIS
point readers), scene/survey.py ([[instances.survey]]); Terrain.geo is a GeoRef.
"""

from __future__ import annotations

from lumifolia.scene.types import Camera, GeoRef, PlacedSpecies, Scene, Terrain

__all__ = [
    "Camera",
    "GeoRef",
    "PlacedSpecies",
    "Scene",
    "Terrain",
    "default_scene",
    "default_scene_path",
    "load_scene",
    "shipped_scene_path",
    "uniform_sky",
]


def __getattr__(name: str):
    # lazy: loading scene files pulls in the plants and sky stages, the types must not
    if name in ("load_scene", "uniform_sky"):
        from lumifolia.scene import loader

        return getattr(loader, name)
    if name in ("default_scene", "default_scene_path", "shipped_scene_path", "resolve_scene"):
        from lumifolia.scene import default

        return getattr(default, name)
    raise AttributeError(name)
