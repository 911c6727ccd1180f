"""Small scene pieces built from numpy alone: quads, flat terrain, constant and one-pixel skies.

The analytic tests and the tiny CI comparison use these; they also let the reference be
checked without the plant and sky stages.
"""

from __future__ import annotations

import numpy as np

from lumifolia import sh
from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.scene.types import Camera, PlacedSpecies, Scene, Terrain
from lumifolia.sky.types import SkyLight, Sun


def skylight(residual: np.ndarray, sun: Sun | None = None, sh_order: int = 5) -> SkyLight:
    """A SkyLight from an equirect residual map and an optional sun (SH projected here)."""
    residual = np.ascontiguousarray(residual, np.float32)
    return SkyLight(
        sun=sun, residual=residual, sh=sh.project_equirect(residual, sh_order), sh_order=sh_order
    )


def constant_sky(radiance=(1.0, 1.0, 1.0), height: int = 32, sun: Sun | None = None) -> SkyLight:
    img = np.empty((height, 2 * height, 3), np.float32)
    img[:] = np.asarray(radiance, np.float32)
    return skylight(img, sun)


def sun_from(direction, irradiance, angular_radius: float = np.radians(0.27)) -> Sun:
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    solid = 2.0 * np.pi * (1.0 - np.cos(angular_radius))
    return Sun(
        direction=d,
        irradiance=np.asarray(irradiance, np.float32),
        angular_radius=angular_radius,
        solid_angle=solid,
    )


def quad_part(material: Material, size: float = 1.0, normal_axis: str = "y") -> MeshPart:
    """A square of side ``size`` centred at the origin, facing +``normal_axis`` (y or z)."""
    h = size / 2
    if normal_axis == "y":
        pos = np.array([[-h, 0, h], [h, 0, h], [h, 0, -h], [-h, 0, -h]], np.float32)
        n = np.array([0, 1, 0], np.float32)
        t = np.array([1, 0, 0, 1], np.float32)
    else:
        pos = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
        n = np.array([0, 0, 1], np.float32)
        t = np.array([1, 0, 0, 1], np.float32)
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return MeshPart(material, pos, np.tile(n, (4, 1)), np.tile(t, (4, 1)), uvs, faces)


def flat_terrain(size: float = 20.0, albedo=(0.2, 0.2, 0.2), n: int = 3) -> Terrain:
    """A flat square terrain at y = 0, (n × n) samples."""
    xs = np.linspace(-size / 2, size / 2, n)
    gx, gz = np.meshgrid(xs, xs)
    pos = np.stack([gx, np.zeros_like(gx), gz], -1).reshape(-1, 3).astype(np.float32)
    faces = []
    for r in range(n - 1):
        for c in range(n - 1):
            i = r * n + c
            faces += [[i, i + n, i + 1], [i + 1, i + n, i + n + 1]]
    v = pos.shape[0]
    return Terrain(
        positions=pos,
        normals=np.tile(np.array([0, 1, 0], np.float32), (v, 1)),
        faces=np.array(faces, np.int32),
        albedo=np.tile(np.asarray(albedo, np.float32), (v, 1)),
        heights=np.zeros((n, n), np.float32),
        origin=np.array([-size / 2, -size / 2]),
        spacing=float(xs[1] - xs[0]),
    )


def single_object_scene(
    parts: list[MeshPart],
    sky: SkyLight,
    camera: Camera,
    terrain: Terrain | None = None,
    transforms: np.ndarray | None = None,
    name: str = "test",
) -> Scene:
    model = PlantModel(name=name, parts=parts)
    xf = (
        np.eye(4, dtype=np.float32)[None]
        if transforms is None
        else np.asarray(transforms, np.float32)
    )
    return Scene(
        name=name,
        sky=sky,
        terrain=terrain,
        species=[PlacedSpecies(name=name, model=model, world_from_object=xf)] if parts else [],
        cameras={camera.name: camera},
    )
