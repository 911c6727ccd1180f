"""Plain data objects of a scene: what the renderer, local environments and the exporter share."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia.plants.model import PlantModel
from lumifolia.sky.types import SkyLight


@dataclass
class Camera:
    """A pinhole camera: eye and target in world space (y up, metres), vertical field of view."""

    name: str
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_y_deg: float = 50.0
    near: float = 0.1
    far: float = 5000.0
    eye_height: float | None = None  # walking cameras keep this height above the terrain


@dataclass
class GeoRef:
    """Where a terrain lies on the Earth: its map CRS and the map point at world (0, 0).

    World x runs east and z south (y up), in metres of the CRS (a projected, metric, north-up
    CRS): easting = map_origin[0] + x, northing = map_origin[1] − z. ``height_offset`` is
    what was added to the DEM's heights (world y = altitude·exaggeration + height_offset).
    """

    crs: str  # as pyproj.CRS.to_string() gives it, e.g. "EPSG:32632"
    map_origin: np.ndarray  # (2,) easting, northing of world x = z = 0
    height_offset: float = 0.0
    source: Path | None = None

    def to_world(self, easting: np.ndarray, northing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e, n = np.asarray(easting, np.float64), np.asarray(northing, np.float64)
        return e - self.map_origin[0], self.map_origin[1] - n

    def to_map(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, z = np.asarray(x, np.float64), np.asarray(z, np.float64)
        return x + self.map_origin[0], self.map_origin[1] - z


@dataclass
class Terrain:
    """Terrain as a triangle mesh in world space, with a per-vertex colour (linear albedo) map.

    heights: the (rows, cols) height grid it was built from; origin: world (x, z) of grid
    sample [0, 0]; spacing: metres between samples. ``height_at`` interpolates the grid.
    """

    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32
    faces: np.ndarray  # (F, 3) int32
    albedo: np.ndarray  # (V, 3) float32 linear diffuse albedo
    heights: np.ndarray  # (rows, cols) float32
    origin: np.ndarray  # (2,) world x, z of sample [0, 0]
    spacing: float
    uvs: np.ndarray | None = None  # (V, 2) for a colour texture
    color_texture: np.ndarray | None = None  # (H, W, 3) float32 linear
    geo: GeoRef | None = None  # set for a georeferenced DEM
    meta: dict = field(default_factory=dict)  # e.g. what the colour/land-cover drape did
    # (V, 4) ground-material class weights (grass, soil, rock, forest floor) per vertex, from
    # the scene's land-cover raster; None = the renderer derives them from slope
    ground_weights: np.ndarray | None = None

    def height_at(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Bilinear height at world (x, z); NaN outside the grid."""
        rows, cols = self.heights.shape
        fx = (np.asarray(x, np.float64) - self.origin[0]) / self.spacing
        fz = (np.asarray(z, np.float64) - self.origin[1]) / self.spacing
        inside = (fx >= 0) & (fx <= cols - 1) & (fz >= 0) & (fz <= rows - 1)
        fx = np.clip(fx, 0, cols - 1)
        fz = np.clip(fz, 0, rows - 1)
        x0 = np.minimum(np.floor(fx).astype(int), cols - 2)
        z0 = np.minimum(np.floor(fz).astype(int), rows - 2)
        tx, tz = fx - x0, fz - z0
        h = self.heights
        top = h[z0, x0] * (1 - tx) + h[z0, x0 + 1] * tx
        bot = h[z0 + 1, x0] * (1 - tx) + h[z0 + 1, x0 + 1] * tx
        out = top * (1 - tz) + bot * tz
        return np.where(inside, out, np.nan)


@dataclass
class PlacedSpecies:
    """All instances of one species.

    world_from_object: (N, 4, 4) float32 transforms (rotation about y, uniform scale,
    translation onto the terrain).
    """

    name: str
    model: PlantModel
    world_from_object: np.ndarray

    @property
    def count(self) -> int:
        return int(self.world_from_object.shape[0])

    @property
    def positions(self) -> np.ndarray:
        return self.world_from_object[:, :3, 3]


@dataclass
class Scene:
    """A whole scene. ``env_sh`` is filled by the local-environment stage:
    per species name an array (N, n², 3) of world-frame SH radiance each instance receives
    from outside itself (sky occluded by terrain/neighbours + their bounce), or None
    (then the renderer uses the open sky)."""

    name: str
    sky: SkyLight
    terrain: Terrain | None
    species: list[PlacedSpecies]
    cameras: dict[str, Camera]
    source: Path | None = None
    env_sh: dict[str, np.ndarray] | None = None
    meta: dict = field(default_factory=dict)

    @property
    def n_instances(self) -> int:
        return sum(s.count for s in self.species)
