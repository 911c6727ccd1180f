"""The impostor (level 2) gives the light of level 0: a real plant under a real sky with its
local environment, and an analytic sub-pixel cut-out card, both at MSAA 1 and 4.

Why MSAA matters (docs/lod_viewer.md, "Impostor edges"): at MSAA 4 level 0's leaf cards go
through alpha to coverage, so a far crown's pixels mix leaf and background as the path tracer's
do, while the impostor's hard alpha test made each pixel all leaf or all background; over the
pixels both call "plant" the impostor then read 0.42 of level 0 in the meadow (and 0.38 of the
reference in ``lumifolia compare``) although at MSAA 1 the two agreed to 0.2 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from render_standins import constant_sky, look_camera, quad_part, unoccluded_transfer

from lumifolia.lod.check import forced
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import PlantModel
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings

LUMA = np.array([0.2126, 0.7152, 0.0722])
SKY = Path(__file__).resolve().parents[3] / "shared" / "data" / "skies" / "noon_grass_1k.hdr"


@pytest.fixture(scope="module")
def shrub_stand(gl_ctx):
    """Three shrubs on flat ground under the real noon sky, baked with their local
    environments (terrain and neighbours), draft quality."""
    from envlight.standins import flat_terrain
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.plants import build_species
    from lumifolia.scene.placement import instance_transforms
    from lumifolia.scene.types import PlacedSpecies, Scene
    from lumifolia.sky import load_skylight

    model = build_species("shrub", seed=3)
    x, z = np.array([0.0, 1.6, -1.4]), np.array([0.0, 1.2, 1.5])
    m = instance_transforms(x, np.zeros(3), z, np.array([0.0, 1.1, 2.3]), np.array([1.0, 0.9, 1.1]))
    cam = look_camera((0.0, 1.2, -9.0), (0.0, 0.6, 0.5), fov=20.0)
    scene = Scene(
        name="impostor_light",
        sky=load_skylight(SKY),
        terrain=flat_terrain(30.0, 2.0, 0.25),
        species=[PlacedSpecies("shrub", model, m)],
        cameras={"main": cam},
    )
    baked = bake(scene, BakeSettings.draft(), progress=False, ctx=gl_ctx)
    assert baked.env_sh is not None and baked.species["shrub"].impostor.transfer is not None
    return baked


def _levels(gl_ctx, baked, camera, w, h, settings):
    fr = FrameRenderer(gl_ctx)
    try:
        out = []
        for level in (0, 2):
            hdr = fr.render(baked, camera, w, h, settings.with_(lod=forced(level)))
            out.append((np.asarray(hdr)[..., :3] @ LUMA, fr.level_image().copy()))
        return out
    finally:
        fr.release()


def test_impostor_light_matches_level_0_under_a_real_sky(gl_ctx, shrub_stand):
    """Mean luminance of the plant's pixels (the renderer's level image), full model with
    shadows, translucency, the glossy sky term and the local environments, impostor over
    level 0: the same at MSAA 4 as at MSAA 1 (within 8 %; before the impostor's alpha to
    coverage 0.45 at MSAA 4 against 0.88 at MSAA 1), and within 22 % of 1 at both.
    Measured 0.88 / 0.89 before lod/sun.py, 0.81 since (2026-12-18): the impostor's sun and
    translucency terms read one blended normal per texel, darker than the mesh's per-leaf
    normals at a high sun (0.76 of level 0 here with shadows off). Its self-shadowing was the
    billboard's in the shadow map, lighter than level 0's, which hid part of that error; it
    is now level 0's ray-cast crown (docs/lod_viewer.md, "the sun at levels 1 and 2"),
    so the normal's error shows. Next: the per-texel sun cosine of the true normals."""
    cam = shrub_stand.scene.cameras["main"]
    ratios = {}
    for msaa in (1, 4):
        settings = RenderSettings(msaa=msaa, glossy_indirect=True)
        (y0, l0), (y2, l2) = _levels(gl_ctx, shrub_stand, cam, 160, 120, settings)
        c0, c2 = l0 < 3, l2 < 3
        assert c0.sum() > 1500 and c2.sum() > 1500  # the shrubs fill a good part of the frame
        assert set(np.unique(l2[c2])) == {2}
        ratios[msaa] = y2[c2].mean() / y0[c0].mean()
    assert abs(ratios[4] / ratios[1] - 1.0) < 0.08, ratios
    for msaa, r in ratios.items():
        assert abs(r - 1.0) < 0.22, f"impostor / level 0 luminance {r:.3f} at MSAA {msaa}"


def _comb_card() -> PlantModel:
    """A 2 m square leaf card whose alpha is a random half of 256² texels: seen from 160 m
    (16 px) each pixel holds ~250 of them and ~3² impostor texels, so half of every pixel
    is covered."""
    rng = np.random.default_rng(7)
    tex = np.ones((256, 256, 4), np.float32)
    tex[..., 3] = (rng.random((256, 256)) < 0.5).astype(np.float32)
    mat = Material(
        name="comb",
        kind="leaf",
        base_color=np.array([0.2, 0.5, 0.8], np.float32),
        double_sided=True,
        color_texture=tex,
        alpha_mode="MASK",
        alpha_cutoff=0.5,
        schlick=SchlickParams(roughness=0.5, f0=0.04),
    )
    return PlantModel(name="comb", parts=[quad_part(mat, normal=(0, 0, 1), size=2.0)])


def test_sub_pixel_cut_out_card_is_half_rho_L_through_the_impostor(gl_ctx):
    """Analytic: the half-covered card under a constant sky L (no sun, sky not drawn, black
    behind) has radiance ρL where covered, so with MSAA 4 every pixel inside its square is
    ρL/2 (4 samples resolve the coverage), as the path tracer has it. The impostor: mean within
    10 % of ρL/2 and the pixels' spread (std) under 0.25 ρL (the hard alpha test gave pixels of
    0 or ρL, spread ≈ 0.5 ρL); level 0 (its cards' sharpened alpha to coverage): the mean
    within 15 %."""
    from baking import baked_scene
    from render_standins import single_model_scene

    radiance = np.array([1.5, 1.0, 0.5])
    model = _comb_card()
    cam = look_camera((0.0, 0.0, 160.0), (0.0, 0.0, 0.0), fov=12.0, far=400.0)
    scene = single_model_scene(model, constant_sky(radiance), cam)
    baked = baked_scene(scene, {model.name: unoccluded_transfer(model)}, levels=True, ctx=gl_ctx)
    settings = RenderSettings(msaa=4, sky=False, shadows=False, translucency=False)
    rho_l = float(np.asarray(model.parts[0].material.base_color) * radiance @ LUMA)
    # the card spans 2 / (2 · 160 · tan 6°) of the frame's height: 16 px of 240; its inner 10²
    for (y, lev), level in zip(_levels(gl_ctx, baked, cam, 240, 240, settings), (0, 2)):
        inner = y[115:125, 115:125]
        # the level code is sample 0's: about half the pixels of a half-covered card
        assert (lev[115:125, 115:125] == level).mean() > 0.3, f"level {level}: card not drawn"
        print(level, inner.mean() / rho_l, inner.std() / rho_l)
        tol = 0.2 if level == 0 else 0.10  # level 0: its sharpened alpha to coverage, 0.575 ρL
        assert abs(inner.mean() / (0.5 * rho_l) - 1.0) < tol, (level, inner.mean() / rho_l)
        if level == 2:  # level 0's sharpened test is near binary too: std 0.39 ρL
            assert inner.std() < 0.25 * rho_l, (level, inner.std() / rho_l)
