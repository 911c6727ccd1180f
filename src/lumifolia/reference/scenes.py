"""Comparison scenes after the seed paper's figures, built in Python.

- ``backlit-shrub`` (Fig. 7, translucency): a shrub between the camera and a low sun;
- ``front-tree`` (Fig. 6, dynamic range, subtle shading): a broadleaf tree lit from the front
  under a bright, soft sky;
- ``stand``: ~100 plants on a flat ground (local environments: neighbours occlude the sky);
- ``tiny``: a stem and a few cut-out leaves, numpy only (CI and tests).

Skies are analytic (zenith-to-horizon gradient + a sun of chosen direction) so the light
direction is exactly where the figure needs it; the sun's irradiance and the sky's are in
a daylight ratio (sun ≈ 5–10 × the sky's horizontal irradiance on a clear day).
"""

from __future__ import annotations

import numpy as np

from lumifolia import equirect as mapping
from lumifolia.errors import LumifoliaError
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera, PlacedSpecies, Scene
from lumifolia.sky.types import SkyLight

NAMES = ("backlit-shrub", "front-tree", "stand", "tiny")


def gradient_sky(
    zenith,
    horizon,
    ground,
    sun_azimuth_deg: float,
    sun_elevation_deg: float,
    sun_irradiance,
    height: int = 64,
) -> SkyLight:
    """Sky blending horizon → zenith with elevation, constant ``ground`` below, plus a sun."""
    d = mapping.pixel_directions(2 * height, height)
    y = d[..., 1:2]
    t = np.sqrt(np.clip(y, 0, 1))
    img = np.where(
        y >= 0, (1 - t) * np.asarray(horizon) + t * np.asarray(zenith), np.asarray(ground)
    )
    sun_dir = mapping.direction_from_azimuth_elevation(
        np.radians(sun_azimuth_deg), np.radians(sun_elevation_deg)
    )
    return P.skylight(img.astype(np.float32), P.sun_from(sun_dir, sun_irradiance))


def _leaf_texture(n: int = 64) -> np.ndarray:
    """An elliptic leaf with a midrib on a transparent background (linear RGBA)."""
    v, u = np.mgrid[0:n, 0:n] / (n - 1) * 2 - 1
    inside = (u / 0.55) ** 2 + v**2 <= 1.0
    tex = np.zeros((n, n, 4), np.float32)
    tex[..., :3] = [0.09, 0.22, 0.04]
    tex[np.abs(u) < 0.04, :3] = [0.16, 0.3, 0.07]
    tex[..., 3] = inside
    return tex


def tiny_plant() -> PlantModel:
    """A vertical stem (box) with six cut-out leaves; numpy only."""
    leaf = Material(
        "leaves",
        kind="leaf",
        base_color=np.ones(3, np.float32),
        color_texture=_leaf_texture(),
        alpha_mode="MASK",
        double_sided=True,
        schlick=SchlickParams(0.15, 1.0, 0.035),
        translucency_color=np.array([0.12, 0.3, 0.03], np.float32),
        translucency=1.0,
    )
    bark = Material(
        "bark",
        kind="bark",
        base_color=np.array([0.25, 0.17, 0.1], np.float32),
        schlick=SchlickParams(0.6, 1.0, 0.03),
    )
    # stem: a thin box from y=0 to 1
    w = 0.03
    corners = np.array(
        [[x, y, z] for y in (0.0, 1.0) for x in (-w, w) for z in (-w, w)], np.float32
    )
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ],
        np.int32,
    )
    nrm = corners - np.array([0, 0.5, 0], np.float32)
    nrm[:, 1] = 0
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    # wind every triangle counter-clockwise about its outward normal (renderers use the winding)
    fn = np.cross(
        corners[faces[:, 1]] - corners[faces[:, 0]], corners[faces[:, 2]] - corners[faces[:, 0]]
    )
    centre = corners[faces].mean(axis=1) - np.array([0, 0.5, 0], np.float32)
    flip = (fn * centre).sum(axis=1) < 0
    faces[flip] = faces[flip][:, ::-1]
    stem = MeshPart(
        bark,
        corners,
        nrm,
        np.tile([1, 0, 0, 1], (8, 1)).astype(np.float32),
        np.zeros((8, 2), np.float32),
        faces,
    )
    parts_pos, parts_n, parts_uv, parts_f = [], [], [], []
    q = P.quad_part(leaf, 0.35, "z")
    for k in range(6):
        ang = k * np.pi / 3
        rot = np.array([[np.cos(ang), 0, np.sin(ang)], [0, 1, 0], [-np.sin(ang), 0, np.cos(ang)]])
        tilt = np.radians(35)
        rx = np.array(
            [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
        )
        m = rot @ rx
        off = rot @ np.array([0, 0.35 + 0.1 * k, 0.2])
        parts_pos.append(q.positions @ m.T + off)
        parts_n.append(q.normals @ m.T)
        parts_uv.append(q.uvs)
        parts_f.append(q.faces + 4 * k)
    leaves = MeshPart(
        leaf,
        np.concatenate(parts_pos).astype(np.float32),
        np.concatenate(parts_n).astype(np.float32),
        np.tile([1, 0, 0, 1], (24, 1)).astype(np.float32),
        np.concatenate(parts_uv).astype(np.float32),
        np.concatenate(parts_f).astype(np.int32),
    )
    return PlantModel("tiny", [stem, leaves])


def _one(
    name: str,
    model: PlantModel,
    sky: SkyLight,
    camera: Camera,
    terrain_size: float,
    transforms: np.ndarray | None = None,
) -> Scene:
    xf = np.eye(4, dtype=np.float32)[None] if transforms is None else transforms.astype(np.float32)
    return Scene(
        name=name,
        sky=sky,
        terrain=P.flat_terrain(terrain_size, (0.12, 0.11, 0.07)),
        species=[PlacedSpecies(model.name, model, xf)],
        cameras={camera.name: camera},
    )


def _species(name: str, **params) -> PlantModel:
    from lumifolia.plants import build_species

    return build_species(name, **params)


def build(name: str) -> Scene:
    """One of :data:`NAMES`."""
    if name == "tiny":
        sky = gradient_sky(
            [0.6, 0.8, 1.3], [1.2, 1.3, 1.4], [0.1, 0.1, 0.1], 200.0, 25.0, [7.0, 6.6, 6.0]
        )
        cam = Camera(
            "main", eye=np.array([0.0, 0.6, 2.2]), target=np.array([0.0, 0.55, 0.0]), fov_y_deg=40
        )
        return _one("tiny", tiny_plant(), sky, cam, 200.0)
    if name == "backlit-shrub":
        # camera looks north; the sun is low in the north, behind the shrub
        sky = gradient_sky(
            [0.5, 0.7, 1.2], [1.4, 1.4, 1.4], [0.1, 0.1, 0.1], 0.0, 18.0, [9.0, 8.4, 7.4]
        )
        model = _species("shrub")
        h = float(model.bounds[1, 1])
        cam = Camera(
            "main",
            eye=np.array([0.0, 0.5 * h, 2.2 * h]),
            target=np.array([0.0, 0.5 * h, 0.0]),
            fov_y_deg=45,
        )
        return _one("backlit-shrub", model, sky, cam, 30.0)
    if name == "front-tree":
        # soft bright sky, sun behind the camera (south), camera looks north
        sky = gradient_sky(
            [1.6, 1.8, 2.2], [2.4, 2.4, 2.4], [0.15, 0.15, 0.15], 180.0, 35.0, [4.0, 3.9, 3.7]
        )
        model = _species("broadleaf")
        h = float(model.bounds[1, 1])
        cam = Camera(
            "main",
            eye=np.array([0.0, 0.45 * h, 1.6 * h]),
            target=np.array([0.0, 0.45 * h, 0.0]),
            fov_y_deg=45,
        )
        return _one("front-tree", model, sky, cam, 6 * h)
    if name == "stand":
        sky = gradient_sky(
            [0.5, 0.7, 1.2], [1.3, 1.3, 1.4], [0.1, 0.1, 0.1], 150.0, 40.0, [8.0, 7.6, 7.0]
        )
        model = _species("shrub", height=2.5)
        rng = np.random.default_rng(7)
        gx, gz = np.meshgrid(np.arange(10), np.arange(10))
        pos = np.stack([gx.ravel(), gz.ravel()], 1) * 2.0 - 9.0 + rng.uniform(-0.6, 0.6, (100, 2))
        xf = np.repeat(np.eye(4)[None], 100, 0)
        for k, (x, z) in enumerate(pos):
            a = rng.uniform(0, 2 * np.pi)
            s = rng.uniform(0.8, 1.2)
            xf[k, :3, :3] = s * np.array(
                [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
            )
            xf[k, :3, 3] = [x, 0.0, z]
        cam = Camera(
            "main", eye=np.array([0.0, 6.0, 19.0]), target=np.array([0.0, 0.5, 0.0]), fov_y_deg=50
        )
        # its local environments come from the bake (lumifolia.bake), not from the builder
        return _one("stand", model, sky, cam, 60.0, xf)
    raise LumifoliaError(f"unknown comparison scene {name!r} (known: {', '.join(NAMES)})")
