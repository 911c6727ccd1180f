"""Stand-in plants and scenes for the scene/envlight tests (real lumifolia types, tiny meshes)."""

from __future__ import annotations

import numpy as np

from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.scene.loader import uniform_sky
from lumifolia.scene.placement import instance_transforms
from lumifolia.scene.types import Camera, PlacedSpecies, Scene
from lumifolia.terrain import flat_terrain


def leaf_ball(
    radius: float = 1.0,
    center_y: float = 1.5,
    n_leaves: int = 300,
    leaf: float = 0.25,
    seed: int = 0,
    albedo: float = 0.3,
    name: str = "ball",
) -> PlantModel:
    """Random leaf quads filling a sphere (a crown), plus nothing else."""
    rng = np.random.default_rng(seed)
    c = rng.standard_normal((n_leaves, 3))
    c *= (rng.random(n_leaves) ** (1 / 3) / np.linalg.norm(c, axis=1))[:, None] * radius
    c[:, 1] += center_y
    n = rng.standard_normal((n_leaves, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.cross(n, [0.3, 0.9, 0.1])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    h = leaf / 2
    corners = np.stack(
        [c - h * t - h * b, c + h * t - h * b, c + h * t + h * b, c - h * t + h * b], 1
    )
    pos = corners.reshape(-1, 3).astype(np.float32)
    nrm = np.repeat(n, 4, axis=0).astype(np.float32)
    base = 4 * np.arange(n_leaves)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]]).astype(np.int32)
    tang = np.concatenate([np.repeat(t, 4, axis=0), np.ones((4 * n_leaves, 1))], 1).astype(
        np.float32
    )
    uvs = np.tile([[0, 0], [1, 0], [1, 1], [0, 1]], (n_leaves, 1)).astype(np.float32)
    mat = Material(
        name="leaf",
        kind="leaf",
        base_color=np.array([albedo] * 3, np.float32),
        double_sided=True,
        translucency_color=np.array([1, 1, 1], np.float32),
        translucency=0.0,
    )
    return PlantModel(name=name, parts=[MeshPart(mat, pos, nrm, tang, uvs, faces)])


def flat_scene(
    xz: np.ndarray,
    model: PlantModel | None = None,
    radiance: float = 1.0,
    ground_albedo: float = 0.3,
    size: float = 400.0,
    spacing: float = 20.0,
    sun=None,
    order: int = 5,
) -> Scene:
    model = model or leaf_ball()
    xz = np.asarray(xz, float).reshape(-1, 2)
    terrain = flat_terrain(size, spacing, ground_albedo)
    m = instance_transforms(
        xz[:, 0], np.zeros(len(xz)), xz[:, 1], np.zeros(len(xz)), np.ones(len(xz))
    )
    cam = Camera("main", eye=np.array([0, 1.7, 20.0]), target=np.array([0, 1.5, 0.0]))
    return Scene(
        name="test",
        sky=uniform_sky(radiance, order, sun),
        terrain=terrain,
        species=[PlacedSpecies("ball", model, m)],
        cameras={"main": cam},
    )


def model_loader(spec: dict) -> PlantModel:
    """Stand-in for lumifolia.plants in scene-file tests: every species is a leaf ball."""
    if spec.get("procedural") not in (None, "broadleaf", "conifer", "shrub", "grass"):
        from lumifolia.errors import LumifoliaError

        raise LumifoliaError(f"unknown species {spec['procedural']!r}")
    h = float(spec.get("params", {}).get("height", 3.0))
    return leaf_ball(radius=h / 3, center_y=h * 0.6, n_leaves=200, seed=spec.get("seed", 0))


def ring_stand(seed: int, half: float, outer: float, inner: float):
    """A clearing surrounded by a ring-shaped stand of leaf balls (environments vary with
    position): Poisson-disk plants in [-half, half]², kept for inner < r < outer (plus 15 %
    inside the clearing). Returns (positions (N, 3) float64, local environments)."""
    from lumifolia.envlight.local import local_environments_flat
    from lumifolia.envlight.proxies import build_proxy
    from lumifolia.scene.placement import poisson_disk

    rng = np.random.default_rng(seed)
    xz = poisson_disk((-half, half, -half, half), 2.6, rng)
    r = np.hypot(xz[:, 0], xz[:, 1])
    xz = xz[(r < outer) & ((r > inner) | (rng.random(len(xz)) < 0.15))]
    m = leaf_ball(radius=1.0, center_y=1.4)
    s = flat_scene(xz, m, ground_albedo=0.2)
    env = local_environments_flat(s, {"ball": build_proxy(m)}, n_dirs=96, progress=False)
    return s.species[0].positions.astype(np.float64), env
