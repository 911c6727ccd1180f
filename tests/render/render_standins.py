"""Small hand-made scenes for render tests: quads, synthetic skies, unoccluded transfers."""

from __future__ import annotations

import numpy as np

from lumifolia import sh
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.render.stage import ground_plane
from lumifolia.scene.types import Camera, PlacedSpecies, Scene
from lumifolia.sky import mapping
from lumifolia.sky.types import SkyLight, Sun
from lumifolia.transfer.types import Transfer


def quad_part(
    material: Material,
    centre=(0.0, 0.0, 0.0),
    normal=(0.0, 0.0, 1.0),
    tangent=(1.0, 0.0, 0.0),
    size: float = 1.0,
    cells: int = 1,
) -> MeshPart:
    """A square of side ``size`` facing ``normal`` (CCW seen from the normal side)."""
    n = np.asarray(normal, np.float64)
    n /= np.linalg.norm(n)
    t = np.asarray(tangent, np.float64)
    t = t - n * np.dot(n, t)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    k = cells + 1
    s = np.linspace(-0.5, 0.5, k) * size
    uu, vv = np.meshgrid(s, s)
    pos = np.asarray(centre) + uu.reshape(-1, 1) * t + vv.reshape(-1, 1) * b
    i = np.arange(cells)
    r, c = np.meshgrid(i, i, indexing="ij")
    v0 = (r * k + c).ravel()
    faces = np.concatenate(
        [np.stack([v0, v0 + 1, v0 + k + 1], 1), np.stack([v0, v0 + k + 1, v0 + k], 1)]
    )
    uv = np.stack([(uu.ravel() / size + 0.5), (vv.ravel() / size + 0.5)], 1)
    nv = pos.shape[0]
    return MeshPart(
        material=material,
        positions=pos.astype(np.float32),
        normals=np.tile(n, (nv, 1)).astype(np.float32),
        tangents=np.tile(np.append(t, 1.0), (nv, 1)).astype(np.float32),
        uvs=uv.astype(np.float32),
        faces=faces.astype(np.int32),
    )


def leaf_material(
    albedo=(0.2, 0.5, 0.1), translucency=0.5, trans_color=(0.3, 0.6, 0.1), **kw
) -> Material:
    return Material(
        name="leaf",
        kind="leaf",
        base_color=np.asarray(albedo, np.float32),
        double_sided=True,
        translucency=translucency,
        translucency_color=np.asarray(trans_color, np.float32),
        schlick=SchlickParams(**kw) if kw else SchlickParams(roughness=0.3, f0=0.04),
    )


def unoccluded_transfer(model: PlantModel, order: int = 5) -> Transfer:
    """What PRT gives geometry that sees the whole sky: the clamped cosine about ±n, no bounce."""
    normals = np.concatenate([p.normals for p in model.parts]).astype(np.float64)
    front = sh.clamped_cosine_coeffs(normals, order)
    back = sh.clamped_cosine_coeffs(-normals, order)
    shadowed = np.stack([front, back], 1).astype(np.float32)
    return Transfer(
        order=order,
        shadowed=shadowed,
        interreflected=np.zeros(shadowed.shape + (3,), np.float32),
        part_offsets=model.vertex_offsets(),
    )


def sky_from_function(fn, sun: Sun | None = None, width: int = 256, order: int = 5) -> SkyLight:
    """A SkyLight whose residual map is fn(directions (H, W, 3)) → (H, W, 3)."""
    d = mapping.pixel_directions(width, width // 2)
    img = np.asarray(fn(d), np.float32)
    return SkyLight(sun=sun, residual=img, sh=sh.project_equirect(img, order), sh_order=order)


def constant_sky(radiance=(1.0, 1.0, 1.0), sun: Sun | None = None, order: int = 5) -> SkyLight:
    rad = np.asarray(radiance, np.float32)
    return sky_from_function(
        lambda d: np.broadcast_to(rad, d.shape).copy(), sun=sun, width=64, order=order
    )


def make_sun(direction, irradiance=(3.0, 3.0, 3.0), radius_deg: float = 0.27) -> Sun:
    d = np.asarray(direction, np.float64)
    d /= np.linalg.norm(d)
    r = np.radians(radius_deg)
    return Sun(
        direction=d,
        irradiance=np.asarray(irradiance, np.float64),
        angular_radius=r,
        solid_angle=2 * np.pi * (1 - np.cos(r)),
    )


def single_model_scene(
    model: PlantModel,
    sky: SkyLight,
    camera: Camera,
    transforms: np.ndarray | None = None,
    ground_half: float | None = None,
    ground_albedo=(0.2, 0.2, 0.2),
) -> Scene:
    m = (
        np.eye(4, dtype=np.float32)[None]
        if transforms is None
        else np.asarray(transforms, np.float32)
    )
    terrain = (
        ground_plane(ground_half, cells=24, albedo=np.asarray(ground_albedo, np.float32))
        if ground_half
        else None
    )
    return Scene(
        name="test",
        sky=sky,
        terrain=terrain,
        species=[PlacedSpecies(name=model.name, model=model, world_from_object=m)],
        cameras={"main": camera},
    )


def look_camera(eye, target, fov: float = 30.0, near: float = 0.05, far: float = 200.0) -> Camera:
    return Camera(
        name="main",
        eye=np.asarray(eye, np.float64),
        target=np.asarray(target, np.float64),
        fov_y_deg=fov,
        near=near,
        far=far,
    )


def project(camera: Camera, width: int, height: int, points) -> np.ndarray:
    """(row, col) pixel of world points (N, 3) in a width×height render of ``camera``."""
    from lumifolia.render.camera import camera_matrices

    view, proj = camera_matrices(camera, width / height)
    p = np.c_[np.asarray(points, np.float64).reshape(-1, 3), np.ones(len(np.atleast_2d(points)))]
    clip = p @ (proj @ view).T
    ndc = clip[:, :3] / clip[:, 3:4]
    col = (ndc[:, 0] * 0.5 + 0.5) * width
    row = (1.0 - (ndc[:, 1] * 0.5 + 0.5)) * height
    return np.stack([row, col], 1).astype(int)
