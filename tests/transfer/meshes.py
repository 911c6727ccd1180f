"""Small analytic test meshes as PlantModels (quads, boxes, spheres)."""

from __future__ import annotations

import numpy as np

from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart, PlantModel


def part(positions, faces, normals, material: Material, uvs=None) -> MeshPart:
    positions = np.asarray(positions, np.float32)
    n = positions.shape[0]
    normals = np.broadcast_to(np.asarray(normals, np.float32), (n, 3)).copy()
    tangents = np.zeros((n, 4), np.float32)
    tangents[:, 0] = 1.0
    tangents[:, 3] = 1.0
    uvs = np.zeros((n, 2), np.float32) if uvs is None else np.asarray(uvs, np.float32)
    return MeshPart(material, positions, normals, tangents, uvs, np.asarray(faces, np.int32))


def quad(center, half: float, normal: str, material: Material, grid: int = 1) -> MeshPart:
    """Square of side 2·half ⟂ to the axis named by normal ('+y', '-y', ...), grid×grid cells."""
    sign = 1.0 if normal[0] == "+" else -1.0
    axis = "xyz".index(normal[1])
    a, b = [k for k in range(3) if k != axis]
    s = np.linspace(-half, half, grid + 1)
    uu, vv = np.meshgrid(s, s, indexing="ij")
    p = np.zeros(uu.shape + (3,))
    p[..., a], p[..., b] = uu, vv
    p = p.reshape(-1, 3) + np.asarray(center, float)
    uv = np.stack([(uu.reshape(-1) + half) / (2 * half), (vv.reshape(-1) + half) / (2 * half)], 1)
    idx = np.arange((grid + 1) ** 2).reshape(grid + 1, grid + 1)
    q0, q1, q2, q3 = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate(
        [np.stack([q0, q1, q2], -1).reshape(-1, 3), np.stack([q0, q2, q3], -1).reshape(-1, 3)]
    )
    n = np.zeros(3)
    n[axis] = sign
    # Wind the triangles so the geometric normal agrees with the normal.
    tri = p[f]
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = ng @ n < 0
    f[flip] = f[flip][:, ::-1]
    return part(p, f, n, material, uv)


def box(half: float, material: Material, grid: int = 4, inward: bool = True) -> list[MeshPart]:
    """Closed cube [-half, half]³ as six grid quads with normals pointing in (or out)."""
    parts = []
    for ax in "xyz":
        for sgn in "+-":
            k = "xyz".index(ax)
            c = np.zeros(3)
            c[k] = half if sgn == "+" else -half
            facing = ("-" if sgn == "+" else "+") if inward else sgn
            parts.append(quad(c, half, facing + ax, material, grid))
    return parts


def model(parts: list[MeshPart], name: str = "test") -> PlantModel:
    return PlantModel(name=name, parts=list(parts))


def bark(albedo=0.5, name="bark") -> Material:
    return Material(name=name, kind="bark", base_color=np.full(3, albedo, np.float32))


def leaf(albedo=0.3, transmittance=0.0, name="leaf", texture=None) -> Material:
    return Material(
        name=name,
        kind="leaf",
        base_color=np.full(3, albedo, np.float32),
        double_sided=True,
        translucency_color=np.ones(3, np.float32),
        translucency=float(transmittance),
        color_texture=texture,
        alpha_mode="MASK" if texture is not None else "OPAQUE",
    )
