"""Small real inputs for the LOD/viewer tests: a procedural tree (bark box + cut-out leaf
quads), the real Poly Haven sky, scenes built from them. Local stand-ins so these tests
do not depend on the plant/scene stages' progress."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.scene.types import Camera, PlacedSpecies, Scene, Terrain

SHARED = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data").resolve()


def _quad_part(material, centers, normals, ups, size):
    n = len(centers)
    rights = np.cross(ups, normals)
    corners = np.array([[-1, 0], [1, 0], [1, 2], [-1, 2]], np.float64) * 0.5
    pos = centers[:, None, :] + size * (
        corners[None, :, 0, None] * rights[:, None, :] + corners[None, :, 1, None] * ups[:, None, :]
    )
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    faces = (np.arange(n)[:, None, None] * 4 + np.array([[0, 1, 2], [0, 2, 3]])[None]).reshape(
        -1, 3
    )
    tang = np.concatenate([rights, np.ones((n, 1))], axis=1)
    return MeshPart(
        material,
        pos.reshape(-1, 3).astype(np.float32),
        np.repeat(normals, 4, axis=0).astype(np.float32),
        np.repeat(tang, 4, axis=0).astype(np.float32),
        np.tile(uv, (n, 1)),
        faces.astype(np.int32),
    )


def leaf_texture(size=32):
    y, x = np.mgrid[0:size, 0:size] / (size - 1)
    inside = ((x - 0.5) / 0.45) ** 2 + ((y - 0.5) / 0.5) ** 2 <= 1.0
    tex = np.zeros((size, size, 4), np.float32)
    tex[..., 0], tex[..., 1], tex[..., 2] = 0.35 + 0.1 * y, 0.75, 0.25
    tex[..., 3] = inside
    return tex


def make_tree(seed: int = 0, n_leaves: int = 300) -> PlantModel:
    rng = np.random.default_rng(seed)
    bark = Material(
        "bark",
        "bark",
        np.array([0.35, 0.25, 0.18], np.float32),
        schlick=SchlickParams(0.7, 1.0, 0.04),
    )
    leaf = Material(
        "leaf",
        "leaf",
        np.array([0.5, 0.6, 0.4], np.float32),
        color_texture=leaf_texture(),
        alpha_mode="MASK",
        alpha_cutoff=0.5,
        double_sided=True,
        schlick=SchlickParams(0.3, 1.0, 0.05),
        translucency_color=np.array([0.6, 0.8, 0.3], np.float32),
        translucency=0.4,
    )
    # Trunk: 4 vertical quads forming a square column 0.3 m wide, 3 m high.
    c = np.array([[0.15, 0, 0], [-0.15, 0, 0], [0, 0, 0.15], [0, 0, -0.15]], np.float64)
    nrm = c / 0.15
    trunk = _quad_part(bark, c, nrm, np.tile([0.0, 1.0, 0.0], (4, 1)), 3.0)
    trunk.positions[:, [0, 2]] *= np.where(np.abs(trunk.positions[:, [0, 2]]) > 0.2, 0.1, 1.0)
    # Crown: leaves on a sphere of radius 1.6 around (0, 4, 0), facing outwards-ish.
    d = rng.normal(size=(n_leaves, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centers = np.array([0.0, 4.0, 0.0]) + d * rng.uniform(0.6, 1.6, (n_leaves, 1))
    normals = d + rng.normal(scale=0.3, size=d.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    ups = np.cross(normals, rng.normal(size=d.shape))
    ups /= np.linalg.norm(ups, axis=1, keepdims=True)
    leaves = _quad_part(leaf, centers, normals, ups, 0.35)
    return PlantModel("standin_tree", [trunk, leaves])


def flat_terrain(extent=200.0, n=41, albedo=(0.25, 0.22, 0.15)) -> Terrain:
    a = np.linspace(-extent, extent, n)
    x, z = np.meshgrid(a, a, indexing="xy")
    pos = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1).astype(np.float32)
    i = np.arange(n - 1)
    ii, jj = np.meshgrid(i, i, indexing="xy")
    v0 = (jj * n + ii).ravel()
    faces = np.concatenate(
        [np.stack([v0, v0 + n, v0 + 1], 1), np.stack([v0 + 1, v0 + n, v0 + n + 1], 1)]
    )
    return Terrain(
        pos,
        np.tile([0.0, 1.0, 0.0], (pos.shape[0], 1)).astype(np.float32),
        faces.astype(np.int32),
        np.tile(albedo, (pos.shape[0], 1)).astype(np.float32),
        np.zeros((n, n), np.float32),
        np.array([-extent, -extent]),
        2 * extent / (n - 1),
    )


def sky(name: str = "kloofendal_48d_partly_cloudy_puresky_1k.hdr"):
    """A real Poly Haven sky (default partly cloudy; "rustig_koppie_puresky_1k.hdr" is clear)."""
    from lumifolia.sky import load_skylight

    return load_skylight(SHARED / "skies" / name, sh_order=3)


def transforms(positions: np.ndarray, seed: int = 0, scale: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, len(positions))
    m = np.zeros((len(positions), 4, 4), np.float32)
    m[:, 0, 0], m[:, 0, 2], m[:, 2, 0], m[:, 2, 2] = np.cos(a), np.sin(a), -np.sin(a), np.cos(a)
    m[:, 1, 1] = 1.0
    m[:, :3, :3] *= scale
    m[:, :3, 3] = positions
    m[:, 3, 3] = 1.0
    return m


def scene_with(
    positions: np.ndarray, model: PlantModel | None = None, skylight=None, terrain=True
) -> Scene:
    model = model or make_tree()
    cam = Camera("main", eye=np.array([0.0, 1.7, 10.0]), target=np.array([0.0, 3.0, 0.0]))
    return Scene(
        "test",
        skylight or sky(),
        flat_terrain() if terrain else None,
        [PlacedSpecies("tree", model, transforms(positions))],
        {"main": cam},
    )
