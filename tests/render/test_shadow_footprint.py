"""The ground under cut-out leaves gets the sun a box-filtered pixel sees (issue 13 item 2).

The sun is a delta light: the reference's pixel (Mitsuba, box filter) holds the mean of the
sun's visibility over the pixel's footprint on the receiver. A shadow-map kernel of a fixed
number of texels blurs each leaf's shadow by that many texels whatever the pixel covers, and
a receiver pushed along its normal looks the map up beside its own point: both let sun into
the small, dark shadows of leaves (the back-lit shrub's ground in leaf shadow got 3.6× the
sun the ray cast gives, docs/reference.md). Ground truth here: Embree through the same
alpha-tested card (``lumifolia.transfer.raycast``), 4 × 4 rays per pixel onto the ground,
each tested towards the sun — the box-filtered pixel.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from render_standins import (
    constant_sky,
    leaf_material,
    look_camera,
    make_sun,
    quad_part,
    single_model_scene,
    unoccluded_transfer,
)

from lumifolia.plants.model import PlantModel
from lumifolia.render.camera import camera_matrices
from lumifolia.render.settings import RenderSettings

W, H = 160, 120
RHO = 0.2
E_SUN = 3.0
SUN_EL = np.radians(20.0)
SUN_DIR = np.array([0.0, np.sin(SUN_EL), -np.cos(SUN_EL)])  # low sun behind the card
TERRAIN_CODE = 254
COVERAGE0 = 0.40


def _leaf_texture(n: int = 64) -> np.ndarray:
    """An ellipse covering 40 % of the tile, white on transparent black (as test_cutouts)."""
    v, u = (np.mgrid[0:n, 0:n] + 0.5) / n * 2 - 1
    a = 0.9
    b = 4 * COVERAGE0 / (np.pi * a)
    tex = np.zeros((n, n, 4), np.float32)
    tex[(u / a) ** 2 + (v / b) ** 2 <= 1.0] = 1.0
    return tex


def _card(repeats: int) -> PlantModel:
    """A horizontal 1 m card 0.5 m up, its texture tiled: leaves of 1/repeats m."""
    mat = dataclasses.replace(
        leaf_material(albedo=(0.3, 0.5, 0.2), translucency=0.0),
        color_texture=_leaf_texture(),
        alpha_mode="MASK",
        alpha_cutoff=0.5,
    )
    part = quad_part(mat, centre=(0, 0.5, 0), normal=(0, 1, 0), tangent=(1, 0, 0), size=1.0)
    part = dataclasses.replace(part, uvs=(part.uvs * repeats).astype(np.float32))
    return PlantModel(name="card", parts=[part])


def _ground_points(camera, sub: int) -> np.ndarray:
    """(H, W, sub², 3) points where a sub × sub grid of rays through each pixel meets y = 0."""
    view, proj = camera_matrices(camera, W / H)
    inv = np.linalg.inv(proj @ view)
    s = (np.arange(sub) + 0.5) / sub
    sy, sx = np.meshgrid(s, s, indexing="ij")
    row, col = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    x = col[..., None] + sx.ravel()
    y = row[..., None] + sy.ravel()
    one = np.ones_like(x)
    ndc = np.stack([x / W * 2 - 1, 1 - y / H * 2, one, one], -1)
    far = ndc @ inv.T
    far = far[..., :3] / far[..., 3:]
    eye = np.asarray(camera.eye, np.float64)
    d = far - eye
    t = -eye[1] / d[..., 1]
    return eye + t[..., None] * d


def _visibility(renderer, repeats: int, settings: RenderSettings):
    """(ours, box-filtered truth) sun visibility over the ground pixels that see no card."""
    from lumifolia.transfer.raycast import caster_for_model

    model = _card(repeats)
    cam = look_camera((0.0, 1.2, 3.4), (0.0, 0.0, 1.3), fov=40)
    sky = constant_sky((0.0, 0.0, 0.0), sun=make_sun(SUN_DIR, (E_SUN,) * 3))
    scene = single_model_scene(model, sky, cam, ground_half=8.0, ground_albedo=(RHO,) * 3)
    hdr = renderer.render(
        scene, cam, W, H, settings, {model.name: unoccluded_transfer(model)}, terrain_prt=False
    )
    ground = renderer.level_image() == TERRAIN_CODE
    ours = hdr.mean(axis=2) / (RHO / np.pi * E_SUN * SUN_DIR[1])
    caster = caster_for_model(model)
    sub = 4
    pts = _ground_points(cam, sub)[ground].reshape(-1, 3)
    # pixels whose view of the ground the card hides are the card's, not the ground's
    eye = np.asarray(cam.eye, np.float64)
    to_eye = eye - pts
    seen = ~caster.occluded(pts + [0, 1e-4, 0], to_eye / np.linalg.norm(to_eye, axis=1)[:, None])
    lit = ~caster.occluded(pts + [0, 1e-4, 0], np.tile(SUN_DIR, (len(pts), 1)))
    truth = lit.reshape(-1, sub * sub).mean(1)
    keep = seen.reshape(-1, sub * sub).all(1)
    # the card's square seen from the ground along the sun: the shadow's footprint
    hit = pts + SUN_DIR * (0.5 / SUN_DIR[1])
    inside = (np.abs(hit[:, 0]) < 0.5) & (np.abs(hit[:, 2]) < 0.5)
    foot = inside.reshape(-1, sub * sub).all(1)
    return ours[ground][keep], truth[keep], foot[keep]


@pytest.mark.parametrize("repeats", [16, 8])
def test_ground_under_cut_out_leaves_gets_the_box_filtered_sun(renderer, repeats):
    """Leaves of 6 cm (16 per metre) and 12.5 cm (8) 0.5 m over the ground, a 20° sun, the
    shadow ~1.4 m in front of the card seen from 3.4 m (3.4 mm texels there, 2048² tiles).
    Over the card's shadow footprint the mean visibility equals the ray cast's (≈ 0.6 =
    1 − coverage) within 0.04 (any kernel keeps the mean). Over the pixels the ray cast
    finds dark (truth < 0.15: what the ground-in-leaf-shadow metric selects) ours within
    0.075 of the truth and per pixel mean |error| < 0.11. Measured (16 / 8): dark 0.085 /
    0.014 for truth 0.021 / 0.011, |error| 0.089 / 0.047; the fixed 4 × 4-texel kernel with
    a 1.5-texel normal offset (before): dark 0.168 / 0.091, |error| 0.218 / 0.129 (fails)."""
    ours, truth, foot = _visibility(renderer, repeats, RenderSettings(sky=False, lod=None))
    assert np.isfinite(ours).all() and ours.min() > -0.01 and ours.max() < 1.02
    assert foot.sum() > 1500, foot.sum()
    assert abs(truth[foot].mean() - (1 - COVERAGE0)) < 0.05  # the texture's 40 % coverage
    assert abs(ours[foot].mean() - truth[foot].mean()) < 0.04, (
        ours[foot].mean(),
        truth[foot].mean(),
    )
    dark = truth < 0.15
    assert dark.sum() > 150, dark.sum()
    assert ours[dark].mean() < truth[dark].mean() + 0.075, (ours[dark].mean(), truth[dark].mean())
    err = np.abs(ours[foot] - truth[foot]).mean()
    assert err < 0.11, err
    # open ground beside the shadow: fully lit, no acne from the receiver-plane taps
    open_ = (truth > 0.999) & ~foot
    assert ours[open_].mean() > 0.985, ours[open_].mean()
