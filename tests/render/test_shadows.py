"""Sun shadows: the ground under an occluder is darker by the ratio sky and sun predict."""

from __future__ import annotations

import numpy as np
from render_standins import (
    constant_sky,
    look_camera,
    make_sun,
    project,
    quad_part,
    single_model_scene,
)

from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel
from lumifolia.render.camera import look_at
from lumifolia.render.cascades import fit_cascades, split_depths
from lumifolia.render.settings import RenderSettings

W, H = 200, 150
SKY_L = 0.25
E_SUN = 3.0
GROUND_RHO = 0.3
SUN_DIR = np.array([0.0, np.sin(np.radians(55)), -np.cos(np.radians(55))])  # north, 55° up


def _ground_values(renderer, model, transfers, points, settings, terrain_prt=False):
    sky = constant_sky((SKY_L,) * 3, sun=make_sun(SUN_DIR, (E_SUN,) * 3))
    cam = look_camera((0.0, 9.0, 7.0), (0.0, 0.0, 0.5), fov=45)
    scene = single_model_scene(model, sky, cam, ground_half=12.0, ground_albedo=(GROUND_RHO,) * 3)
    hdr = renderer.render(scene, cam, W, H, settings, transfers, terrain_prt=terrain_prt)
    px = project(cam, W, H, points)
    vals = np.array([hdr[r - 1 : r + 2, c - 1 : c + 2].mean(axis=(0, 1)) for r, c in px])
    return vals, hdr


def _predicted():
    open_ground = (E_SUN * SUN_DIR[1] + np.pi * SKY_L) * GROUND_RHO / np.pi
    shadowed = np.pi * SKY_L * GROUND_RHO / np.pi  # terrain indirect = unoccluded sky SH irradiance
    return open_ground, shadowed


def test_ground_under_opaque_canopy_matches_predicted_ratio(renderer):
    """A 2 m × 2 m opaque roof 2 m up: its shadow centre sits 2/tan(55°) m south of it."""
    roof = Material(name="roof", kind="bark", base_color=np.array([0.3, 0.3, 0.3], np.float32))
    model = PlantModel(
        name="roof",
        parts=[quad_part(roof, centre=(0, 2.0, 0), normal=(0, 1, 0), tangent=(1, 0, 0), size=2.0)],
    )
    shift = 2.0 / np.tan(np.radians(55))
    points = [(0.0, 0.0, shift), (3.5, 0.0, 3.0)]  # shadow centre (south), open ground
    unocc = RenderSettings(msaa=1, sky=False)
    vals, _ = _ground_values(renderer, model, {model.name: None}, points, unocc)
    open_pred, shadow_pred = _predicted()
    np.testing.assert_allclose(vals[1], open_pred, rtol=0.01)
    np.testing.assert_allclose(vals[0], shadow_pred, rtol=0.02)
    ratio = vals[0].mean() / vals[1].mean()
    assert abs(ratio - shadow_pred / open_pred) < 0.01
    # without shadows the same spot is open ground again
    no_sh, _ = _ground_values(
        renderer, model, {model.name: None}, points, unocc.with_(shadows=False)
    )
    np.testing.assert_allclose(no_sh[0], open_pred, rtol=0.01)


def _roof():
    roof = Material(name="roof", kind="bark", base_color=np.array([0.3, 0.3, 0.3], np.float32))
    part = quad_part(roof, centre=(0, 2.0, 0), normal=(0, 1, 0), tangent=(1, 0, 0), size=2.0)
    return PlantModel(name="roof", parts=[part])


def test_terrain_prt_darkens_ground_under_roof(renderer):
    """With the terrain's sky-visibility transfer (lumifolia.envlight.terrain_transfer) the roof
    also hides part of the sky: darker than the unoccluded prediction, but a 2 m × 2 m roof 2 m up
    covers well under half of the cosine-weighted sky there."""
    model = _roof()
    shift = 2.0 / np.tan(np.radians(55))
    points = [(0.0, 0.0, shift), (3.5, 0.0, 3.0)]
    open_pred, shadow_pred = _predicted()
    occ, _ = _ground_values(
        renderer,
        model,
        {model.name: None},
        points,
        RenderSettings(msaa=1, sky=False),
        terrain_prt=True,
    )
    assert 0.5 * shadow_pred < occ[0].mean() < 0.97 * shadow_pred
    np.testing.assert_allclose(occ[1], open_pred, rtol=0.02)


def test_ground_under_a_tree_is_darker_by_about_the_predicted_ratio(renderer, small_tree):
    """Real leaves let light through gaps, so the tree's shadow lies between open ground and full
    shadow; its darkest part (the trunk and the dense crown's core) reaches the full-shadow
    value within 10 %, and it is nowhere darker than full shadow beyond PCF/round-off (2 %)."""
    model, transfer = small_tree
    b = model.bounds
    crown_y = 0.5 * (b[0, 1] + b[1, 1]) + 0.15 * (b[1, 1] - b[0, 1])
    shift = crown_y / np.tan(np.radians(55))
    # a patch of ground where the crown's shadow falls
    xs, zs = np.meshgrid(np.linspace(-0.8, 0.8, 9), np.linspace(shift - 0.8, shift + 0.8, 9))
    shadow_pts = np.stack([xs.ravel(), np.zeros(xs.size), zs.ravel()], 1)
    open_pts = np.array([[-4.0, 0.0, 1.0], [4.0, 0.0, 1.5]])
    vals, hdr = _ground_values(
        renderer,
        model,
        {model.name: transfer},
        np.vstack([shadow_pts, open_pts]),
        RenderSettings(msaa=1, sky=False),
    )
    open_pred, shadow_pred = _predicted()
    lum = vals.mean(axis=1)
    np.testing.assert_allclose(lum[-2:], open_pred, rtol=0.01)
    shadow = lum[:-2]
    assert shadow.mean() < 0.8 * open_pred  # clearly in shade
    assert np.percentile(shadow, 10) < 1.10 * shadow_pred
    assert shadow.min() > 0.98 * shadow_pred


def test_cascade_splits_and_stable_snapping():
    s = split_depths(0.1, 100.0, 4, 0.75)
    assert s[0] == 0.1 and abs(s[-1] - 100.0) < 1e-9 and np.all(np.diff(s) > 0)
    box = np.array([[-50.0, 0.0, -50.0], [50.0, 20.0, 50.0]])
    view = look_at(np.array([0.0, 2.0, 10.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    a = fit_cascades(view, 45.0, 4 / 3, 0.1, 80.0, SUN_DIR, box, 4, 512)
    # moving the camera sideways a little: the light matrix moves by whole texels only
    view2 = look_at(
        np.array([0.003, 2.0, 10.0]), np.array([0.003, 1.0, 0.0]), np.array([0.0, 1.0, 0.0])
    )
    b = fit_cascades(view2, 45.0, 4 / 3, 0.1, 80.0, SUN_DIR, box, 4, 512)
    for ca, cb in zip(a, b, strict=True):
        assert ca.texel_world == cb.texel_world  # radius from the slice shape only
        shift = (
            (cb.light_view_proj[:2, 3] - ca.light_view_proj[:2, 3])
            / (2.0 / (512 * ca.texel_world))
            / ca.texel_world
        )
        # translation difference, in texels, is an integer
        assert np.allclose(shift, np.round(shift), atol=1e-6)
    # nearer cascades have smaller texels
    assert all(a[i].texel_world < a[i + 1].texel_world for i in range(3))


def test_ground_under_the_roof_at_every_level(gl_ctx):
    """The roof drawn at level 0, level 1 and as an impostor (a sun-facing caster with its
    baked depth in the cascades): the ground in its shadow is the sky-only prediction and
    open ground the sun + sky one, at every level (1 % / 2 %; impostor shadow 4 %: its
    silhouette comes from a 64-px atlas view)."""
    from baking import baked_scene

    from lumifolia.lod.check import forced
    from lumifolia.render.frame import FrameRenderer

    model = _roof()
    shift = 2.0 / np.tan(np.radians(55))
    points = [(0.0, 0.0, shift), (3.5, 0.0, 3.0)]
    sky = constant_sky((SKY_L,) * 3, sun=make_sun(SUN_DIR, (E_SUN,) * 3))
    cam = look_camera((0.0, 9.0, 7.0), (0.0, 0.0, 0.5), fov=45)
    scene = single_model_scene(model, sky, cam, ground_half=12.0, ground_albedo=(GROUND_RHO,) * 3)
    baked = baked_scene(scene, {model.name: None}, terrain_prt=False, levels=True, ctx=gl_ctx)
    open_pred, shadow_pred = _predicted()
    px = project(cam, W, H, points)
    fr = FrameRenderer(gl_ctx)
    try:
        for level, tol in ((0, 0.02), (1, 0.02), (2, 0.04)):
            hdr = fr.render(baked, cam, W, H, RenderSettings(msaa=1, sky=False, lod=forced(level)))
            vals = np.array([hdr[r - 1 : r + 2, c - 1 : c + 2].mean(axis=(0, 1)) for r, c in px])
            np.testing.assert_allclose(vals[1], open_pred, rtol=0.01, err_msg=f"level {level}")
            np.testing.assert_allclose(vals[0], shadow_pred, rtol=tol, err_msg=f"level {level}")
            assert (fr.level_image() == level).any()
    finally:
        fr.release()
