"""The forward pass's aerial perspective and ground material (issue 14 items 2 and 4)."""

from __future__ import annotations

import numpy as np
from render_standins import (
    constant_sky,
    leaf_material,
    look_camera,
    make_sun,
    project,
    quad_part,
    single_model_scene,
    unoccluded_transfer,
)

from lumifolia.atmosphere import clear_atmosphere, horizon_radiance
from lumifolia.plants.model import PlantModel
from lumifolia.render import forward_pass
from lumifolia.render.settings import RenderSettings

W, H = 160, 120
SKY_L = 0.5
RHO = 0.2
SUN = make_sun((0.0, np.sin(np.radians(40)), -np.cos(np.radians(40))), (3.0, 3.0, 3.0))
# a camera 4 m up looking 8° down a 6 km plane: the far probe (300 m) sits ~3 px below the
# horizon, the near one (12 m) near the bottom of the frame
CAM = dict(eye=(0.0, 4.0, 0.0), target=(0.0, 4.0 - 100 * np.tan(np.radians(8)), -100.0))
FAR, NEAR = (0.0, 0.0, -300.0), (0.0, 0.0, -12.0)


def _scene(cam, half=3000.0):
    # the one plant, a small leaf under the ground: out of sight and out of the sun
    model = PlantModel(
        name="hidden", parts=[quad_part(leaf_material(), centre=(0, -50, 0), normal=(0, 1, 0))]
    )
    sky = constant_sky((SKY_L,) * 3, sun=SUN)
    scene = single_model_scene(model, sky, cam, ground_half=half, ground_albedo=(RHO,) * 3)
    return scene, {model.name: unoccluded_transfer(model)}


def _render(renderer, cam, settings, half=3000.0):
    scene, transfers = _scene(cam, half)  # a fresh scene per frame: no cached air carries over
    return renderer.render(scene, cam, W, H, settings, transfers, terrain_prt=False)


def test_aerial_off_and_air_of_zero_density_are_bit_identical(renderer, monkeypatch):
    cam = look_camera(CAM["eye"], CAM["target"], fov=30, far=10000.0)
    base = RenderSettings(msaa=1, sky=False)
    off = _render(renderer, cam, base.with_(aerial=False))
    monkeypatch.setattr(forward_pass, "scene_atmosphere", lambda scene: clear_atmosphere())
    clear = _render(renderer, cam, base.with_(aerial=True))
    assert np.array_equal(off, clear)


def test_aerial_fades_far_ground_to_the_horizon_and_leaves_near_ground(renderer):
    cam = look_camera(CAM["eye"], CAM["target"], fov=30, far=10000.0)
    base = RenderSettings(msaa=1, sky=False)
    off = _render(renderer, cam, base.with_(aerial=False))
    on = _render(renderer, cam, base.with_(aerial=True))
    (rf, cf), (rn, cn) = project(cam, W, H, np.array([FAR, NEAR]))
    assert 0 < rf < rn < H
    horizon = horizon_radiance(_scene(cam)[0].sky.residual).mean(axis=0)
    d_off = np.linalg.norm(off[rf, cf] - horizon)
    d_on = np.linalg.norm(on[rf, cf] - horizon)
    assert d_on < 0.97 * d_off, (off[rf, cf], on[rf, cf], horizon)
    near_change = np.abs(on[rn, cn] / off[rn, cn] - 1.0)
    assert near_change.max() < 0.01, near_change


def test_aerial_in_baseline_mode_too(renderer):
    cam = look_camera(CAM["eye"], CAM["target"], fov=30, far=10000.0)
    base = RenderSettings(mode="baseline", msaa=1, sky=False)
    off = _render(renderer, cam, base.with_(aerial=False))
    on = _render(renderer, cam, base.with_(aerial=True))
    rf, cf = project(cam, W, H, np.array([FAR]))[0]
    assert not np.allclose(on[rf, cf], off[rf, cf], rtol=0.005)


def test_ground_detail_keeps_the_mean_and_adds_variance(renderer):
    # looking straight down at a flat, sunlit patch (slope 0: all grass)
    cam = look_camera((0.0, 20.0, 0.01), (0.0, 0.0, 0.0), fov=40, far=200.0)
    base = RenderSettings(msaa=1, sky=False, aerial=False)
    off = _render(renderer, cam, base.with_(ground_detail=False), half=50.0)
    on = _render(renderer, cam, base.with_(ground_detail=True), half=50.0)
    lum = np.array([0.2126, 0.7152, 0.0722])
    l_off, l_on = off @ lum, on @ lum
    assert abs(l_on.mean() / l_off.mean() - 1.0) < 0.02, (l_on.mean(), l_off.mean())
    assert np.abs(on.mean(axis=(0, 1)) / off.mean(axis=(0, 1)) - 1.0).max() < 0.02
    assert l_on.std() > 0.03 * l_on.mean() > 0 and l_on.std() > 5 * l_off.std()
