"""The default stage: one plant on a ground plane under the shipped CC0 sky, framed automatically.

Used by ``lumifolia render`` when no scene is given and lumifolia.scene has no
default scene, and whenever ``--sky`` / ``--plant`` are given.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.plants.model import PlantModel
from lumifolia.render.camera import auto_camera
from lumifolia.scene.types import PlacedSpecies, Scene, Terrain
from lumifolia.sky import mapping
from lumifolia.sky.types import SkyLight

GROUND_ALBEDO = np.array([0.16, 0.20, 0.09], np.float32)  # grass-like meadow, linear


def ground_plane(half_size: float, cells: int = 32, albedo: np.ndarray = GROUND_ALBEDO) -> Terrain:
    """A flat square terrain at y = 0 of (cells+1)² vertices (per-vertex PRT needs some density)."""
    n = cells + 1
    xs = np.linspace(-half_size, half_size, n)
    xx, zz = np.meshgrid(xs, xs)  # row = z, col = x
    pos = np.stack([xx.ravel(), np.zeros(n * n), zz.ravel()], axis=1).astype(np.float32)
    nrm = np.tile(np.array([0.0, 1.0, 0.0], np.float32), (n * n, 1))
    i = np.arange(cells)
    r, c = np.meshgrid(i, i, indexing="ij")
    v0 = (r * n + c).ravel()
    v1, v2, v3 = v0 + 1, v0 + n, v0 + n + 1
    # counter-clockwise seen from above (+y), so the geometric normal agrees with +y
    faces = np.concatenate([np.stack([v0, v2, v1], 1), np.stack([v1, v2, v3], 1)]).astype(np.int32)
    return Terrain(
        positions=pos,
        normals=nrm,
        faces=faces,
        albedo=np.tile(np.asarray(albedo, np.float32), (n * n, 1)),
        heights=np.zeros((n, n), np.float32),
        origin=np.array([-half_size, -half_size]),
        spacing=2.0 * half_size / cells,
        uvs=np.stack(
            [(pos[:, 0] + half_size) / (2 * half_size), (pos[:, 2] + half_size) / (2 * half_size)],
            1,
        ).astype(np.float32),
    )


def _sky(sky: SkyLight | str | Path | None) -> SkyLight:
    if isinstance(sky, SkyLight):
        return sky
    from lumifolia.sky import default_sky_path, load_skylight

    return load_skylight(default_sky_path() if sky is None else Path(sky))


def _plant(plant: PlantModel | str | Path | None) -> PlantModel:
    if isinstance(plant, PlantModel):
        return plant
    from lumifolia.plants import build_species, load_plant

    if plant is None:
        return build_species("broadleaf", seed=0)
    return load_plant(plant)


def default_stage(
    sky: SkyLight | str | Path | None = None, plant: PlantModel | str | Path | None = None
) -> Scene:
    """A plant at the origin on a ground plane under ``sky`` (default: the shipped CC0 sky).

    ``plant``: a PlantModel, a file, or a species name (default: the procedural broadleaf).
    The camera looks at the plant from the sun's side (40° off), a little above, so it
    sees the lit crown and the shadow falling away behind.
    """
    skylight = _sky(sky)
    model = _plant(plant)
    bounds = model.bounds
    height = float(bounds[1, 1] - bounds[0, 1])
    extent = float(np.max(np.abs(bounds[:, [0, 2]])))
    half = max(10.0 * height, 6.0 * extent, 20.0)
    terrain = ground_plane(half)
    sun_az = 180.0
    if skylight.sun is not None:
        sun_az = float(np.degrees(mapping.azimuth_elevation(np.asarray(skylight.sun.direction))[0]))
    camera = auto_camera(bounds, azimuth_deg=sun_az + 40.0, elevation_deg=10.0, name="auto")
    species = PlacedSpecies(
        name=model.name or "plant", model=model, world_from_object=np.eye(4, dtype=np.float32)[None]
    )
    return Scene(
        name="default-stage",
        sky=skylight,
        terrain=terrain,
        species=[species],
        cameras={"auto": camera},
        meta={"stage": True},
    )
