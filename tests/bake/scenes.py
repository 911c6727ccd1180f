"""Small scenes for the bake tests: real lumifolia types, a procedural species, a few plants."""

from __future__ import annotations

import numpy as np

from envlight.standins import flat_scene, leaf_ball
from lumifolia.baked import BakeSettings
from lumifolia.plants import build_species
from lumifolia.scene.placement import instance_transforms
from lumifolia.scene.types import PlacedSpecies, Scene

# cheap everywhere: order 3, 32 PRT directions, 2×2 impostor views of 16 px
TINY = BakeSettings(sh_order=3, prt_samples=32, prt_bounces=1, impostor_grid=2, impostor_px=16)


def two_species_scene() -> Scene:
    """Four leaf balls and three grass tufts on flat ground under a uniform sky."""
    xz = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=80), size=40.0, spacing=4.0, order=3)
    gx = np.array([1.5, -2.0, 4.5])
    gz = np.array([1.5, 2.0, -1.0])
    m = instance_transforms(gx, np.zeros(3), gz, np.zeros(3), np.ones(3))
    s.species.append(PlacedSpecies("grass", build_species("grass", seed=4), m))
    return s


def snapshot(scene: Scene) -> dict[str, np.ndarray]:
    """Every array the Scene holds (to check the bake leaves it as it was)."""
    out = {"sky.sh": np.array(scene.sky.sh)}
    t = scene.terrain
    for k in ("positions", "faces", "normals", "albedo"):
        out[f"terrain.{k}"] = np.array(getattr(t, k))
    for sp in scene.species:
        out[f"{sp.name}.xf"] = np.array(sp.world_from_object)
        for i, p in enumerate(sp.model.parts):
            for k in ("positions", "normals", "uvs", "faces"):
                out[f"{sp.name}.{i}.{k}"] = np.array(getattr(p, k))
    out["env_sh is None"] = np.array(scene.env_sh is None)
    return out


def stand_scene() -> Scene:
    """A 6 × 6 stand of leaf balls 3 m apart and six grass tufts on flat ground, under a
    uniform sky and a low sun (so the sun grid matters): small enough for a bake in seconds,
    wide enough for several tiles when the tests shrink the tile size."""
    from lumifolia.sky.types import Sun

    g = np.arange(6) * 3.0 - 7.5
    xz = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    d = np.array([0.5, 0.5, 0.2])
    sun = Sun(d / np.linalg.norm(d), np.array([3.0, 2.8, 2.5], np.float32), 0.005, 7.9e-5)
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=40.0, spacing=4.0, order=3, sun=sun)
    gx = np.array([-6.0, -3.5, 0.5, 2.5, 4.5, 6.0])
    gz = np.array([-6.0, 1.5, -1.5, 4.5, -4.0, 6.0])
    m = instance_transforms(gx, np.zeros(6), gz, np.zeros(6), np.ones(6))
    s.species.append(PlacedSpecies("grass", build_species("grass", seed=4), m))
    return s
