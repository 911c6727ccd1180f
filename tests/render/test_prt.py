"""PRT indirect term against analytic irradiance."""

from __future__ import annotations

import numpy as np
from render_standins import (
    constant_sky,
    look_camera,
    quad_part,
    single_model_scene,
    sky_from_function,
    unoccluded_transfer,
)

from lumifolia import sh
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import PlantModel
from lumifolia.render.settings import RenderSettings

INDIRECT_ONLY = RenderSettings(msaa=1, sky=False, shadows=False)


def _plane(albedo):
    mat = Material(
        name="grey",
        kind="other",
        base_color=np.asarray(albedo, np.float32),
        schlick=SchlickParams(roughness=0.5, f0=0.04),
    )
    return PlantModel(name="plane", parts=[quad_part(mat, normal=(0, 0, 1), size=2.0)])


def test_plane_under_constant_sky_reflects_albedo_times_radiance(renderer):
    """Constant sky L, no sun: E = πL on an open plane, so the diffuse radiance out is ρL.

    Tolerance 0.5 %: the only approximations are float32 SH and the RGBA32F target.
    """
    albedo = np.array([0.2, 0.5, 0.8])
    radiance = np.array([1.5, 1.0, 0.5])
    model = _plane(albedo)
    scene = single_model_scene(model, constant_sky(radiance), look_camera((0, 0, 4), (0, 0, 0)))
    hdr = renderer.render(
        scene,
        scene.cameras["main"],
        64,
        48,
        INDIRECT_ONLY,
        {model.name: unoccluded_transfer(model)},
    )
    centre = hdr[18:30, 26:38].reshape(-1, 3)
    np.testing.assert_allclose(centre.mean(axis=0), albedo * radiance, rtol=5e-3)
    assert centre.std(axis=0).max() < 1e-4  # flat: no per-pixel noise in the PRT term


def test_rotated_instance_under_gradient_sky_matches_sh_irradiance(renderer):
    """A non-constant sky (brighter towards +x and up), a plane instance turned 90° about y:

    the shader's rotated-environment dot product must equal sh.irradiance at the world normal.
    """
    order = 5
    sky = sky_from_function(
        lambda d: (1.0 + 0.8 * d[..., 0:1] + 0.5 * d[..., 1:2]) * np.array([1.0, 0.9, 0.8]),
        order=order,
    )
    albedo = np.array([0.5, 0.5, 0.5])
    model = _plane(albedo)  # object-frame normal +z
    rot = np.eye(4, dtype=np.float32)
    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    rot[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]  # +z → +x
    world_n = rot[:3, :3] @ np.array([0.0, 0.0, 1.0])
    scene = single_model_scene(
        model, sky, look_camera(4 * world_n, (0, 0, 0)), transforms=rot[None]
    )
    hdr = renderer.render(
        scene,
        scene.cameras["main"],
        64,
        48,
        INDIRECT_ONLY,
        {model.name: unoccluded_transfer(model, order)},
    )
    expected = albedo / np.pi * sh.irradiance(sky.sh, world_n[None])[0]
    got = hdr[18:30, 26:38].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(got, expected, rtol=5e-3)
    # and it differs clearly from the unrotated plane's value (so the test can fail)
    unrotated = albedo / np.pi * sh.irradiance(sky.sh, np.array([[0.0, 0.0, 1.0]]))[0]
    assert np.abs(unrotated - expected).max() > 0.05


def test_model_without_transfer_falls_back_to_unshadowed_irradiance(renderer):
    albedo = np.array([0.3, 0.3, 0.3])
    model = _plane(albedo)
    sky = sky_from_function(lambda d: 1.0 + 0.5 * d[..., 2:3] * np.ones(3))
    scene = single_model_scene(model, sky, look_camera((0, 0, 4), (0, 0, 0)))
    hdr = renderer.render(scene, scene.cameras["main"], 64, 48, INDIRECT_ONLY, {model.name: None})
    expected = albedo / np.pi * sh.irradiance(sky.sh, np.array([[0.0, 0.0, 1.0]]))[0]
    np.testing.assert_allclose(hdr[18:30, 26:38].reshape(-1, 3).mean(axis=0), expected, rtol=5e-3)


def test_shadowed_and_interreflected_terms_use_residual_and_total_environments(renderer):
    """Transfer with a zero shadowed part and a constant interreflected part: only the sun's
    SH (residual + sun) lights it, so the sun's SH reaches the interreflected term and the
    residual alone the shadowed term."""
    from render_standins import make_sun

    order = 3
    model = _plane((1.0, 1.0, 1.0))
    base = unoccluded_transfer(model, order)
    v = model.n_vertices
    sun = make_sun((0, 1, 0), irradiance=(2.0, 2.0, 2.0))
    sky = constant_sky((0.0, 0.0, 0.0), sun=sun, order=order)
    ir = np.zeros((v, 2, order * order, 3), np.float32)
    ir[:, :, 0, :] = 1.0  # picks L_00 of the total environment
    tr = type(base)(
        order=order, shadowed=base.shadowed, interreflected=ir, part_offsets=base.part_offsets
    )
    scene = single_model_scene(model, sky, look_camera((0, 0, 4), (0, 0, 0)))
    settings = INDIRECT_ONLY.with_(mode="full")
    hdr = renderer.render(scene, scene.cameras["main"], 64, 48, settings, {model.name: tr})
    # direct sun grazes the plane (n·l = 0): all light is indirect = Y00 · E_sun / π
    expected = sh.eval_basis(np.array([[0.0, 1.0, 0.0]]), 1)[0, 0] * 2.0 / np.pi
    np.testing.assert_allclose(hdr[18:30, 26:38].reshape(-1, 3).mean(axis=0), expected, rtol=5e-3)


def test_sh_ringing_never_gives_negative_radiance(renderer):
    """A plane facing away from a sharp, bright lobe: the order-5 SH product rings below zero
    there (checked first, so the test can fail), but the rendered radiance must stay ≥ 0."""
    order = 5
    lobe = np.array([0.0, 0.0, -1.0])
    sky = sky_from_function(
        lambda d: 0.05 + 2000.0 * np.exp(80.0 * (d @ lobe - 1.0))[..., None] * np.ones(3),
        order=order,
    )
    normal = np.array([0.0, 0.0, 1.0])  # faces away from the lobe
    truncated = sh.irradiance(np.asarray(sky.sh, np.float64), normal[None])[0]
    assert truncated.max() < 0.0, "precondition: SH ringing makes the truncated irradiance < 0"
    model = _plane([0.5, 0.5, 0.5])
    scene = single_model_scene(model, sky, look_camera((0, 0, 4), (0, 0, 0)))
    hdr = renderer.render(
        scene,
        scene.cameras["main"],
        64,
        48,
        INDIRECT_ONLY,
        {model.name: unoccluded_transfer(model, order)},
    )
    centre = hdr[18:30, 26:38].reshape(-1, 3)
    assert centre.min() >= 0.0


def test_plane_under_constant_sky_is_rho_L_at_every_level(renderer, gl_ctx):
    """The same analytic case drawn at level 0, level 1 (own transfer) and as an impostor
    (per-texel transfer, order 3): E = πL on the open plane, radiance ρL. Level 0/1 within
    0.5 %; the impostor within 2 % (albedo through an 8-bit atlas)."""
    from baking import baked_scene

    from lumifolia.lod.check import forced
    from lumifolia.render.frame import FrameRenderer

    albedo = np.array([0.2, 0.5, 0.8])
    radiance = np.array([1.5, 1.0, 0.5])
    model = _plane(albedo)
    scene = single_model_scene(model, constant_sky(radiance), look_camera((0, 0, 4), (0, 0, 0)))
    baked = baked_scene(scene, {model.name: unoccluded_transfer(model)}, levels=True, ctx=gl_ctx)
    fr = FrameRenderer(gl_ctx)
    try:
        for level, tol in ((0, 5e-3), (1, 5e-3), (2, 2e-2)):
            settings = INDIRECT_ONLY.with_(lod=forced(level))
            hdr = fr.render(baked, scene.cameras["main"], 64, 48, settings)
            assert set(np.unique(fr.level_image()[18:30, 26:38])) == {level}
            centre = hdr[18:30, 26:38].reshape(-1, 3)
            np.testing.assert_allclose(
                centre.mean(axis=0), albedo * radiance, rtol=tol, err_msg=f"level {level}"
            )
    finally:
        fr.release()
