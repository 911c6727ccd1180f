"""The glossy top layer in the indirect term (issue 13 item 3): numpy mirror and the shader.

Schlick's white top layer reflects the SH sky about the mirror direction (its lobe's zonal
bands), Fresnel-weighted, and the lower layer gets (1 − F)(1 − F̄) — the split of the sun term.
The path-traced check (a leaf under a constant sky within 3 % per channel) is in
tests/reference/test_glossy_leaf.py.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from render_standins import (
    leaf_material,
    look_camera,
    quad_part,
    single_model_scene,
    sky_from_function,
    unoccluded_transfer,
)

from lumifolia import sh
from lumifolia.plants.model import PlantModel
from lumifolia.render import schlick as S
from lumifolia.render.settings import RenderSettings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "reference"))
from helpers import hemisphere_grid, schlick_albedo  # noqa: E402  (independent quadrature)

CASES = [(0.15, 0.035), (0.6, 0.03), (0.05, 0.04)]


@pytest.mark.parametrize(("r", "f0"), CASES)
def test_top_albedo_is_the_models_directional_albedo(r, f0):
    """A_spec + A_diff = the top layer's ∫ f cos dω by an independent quadrature (0.1 %), and
    the shader's 32-entry table interpolates it within 0.5 % over n·v ∈ [0.01, 1]."""
    for cv in (0.95, 0.7, 0.3, 0.1):
        ours = S.top_albedo(cv, r, f0).sum()
        np.testing.assert_allclose(ours, schlick_albedo(np.zeros(3), r, f0, cv)[0], rtol=1e-3)
    nv = np.linspace(0.01, 1.0, 300)
    exact = S.top_albedo(nv, r, f0).sum(-1)
    np.testing.assert_allclose(S.top_lut_lookup(S.top_lut(r, f0), nv).sum(-1), exact, rtol=5e-3)


def test_mean_fresnel_is_the_cosine_weighted_mean():
    mu = (np.arange(20000) + 0.5) / 20000
    for f0 in (0.0, 0.04, 0.5):
        assert S.mean_fresnel(f0) == pytest.approx(2 * np.mean(S.fresnel(f0, mu) * mu), rel=1e-6)


def _constant_env(radiance) -> np.ndarray:
    env = np.zeros((9, 3))
    env[0] = np.asarray(radiance) * np.sqrt(4 * np.pi)
    return env


@pytest.mark.parametrize(("r", "f0"), CASES)
def test_constant_sky_gives_the_directional_albedo_and_the_furnace_stays_below_one(r, f0):
    """Unoccluded, under L = 1: indirect = top + (1 − F)(1 − F̄)·ρ = the model's albedo (the
    quadrature, 0.5 %) and ≤ 1 for a white lower layer at every view (white furnace)."""
    n = np.array([0.0, 1.0, 0.0])
    for cv in (0.99, 0.7, 0.3, 0.05):
        v = np.array([np.sqrt(1 - cv * cv), cv, 0.0])
        rho = np.array([0.2, 0.5, 1.0])
        got = S.indirect(n, v, rho, _constant_env(1.0), np.full(3, np.pi), 1.0, r, f0)
        np.testing.assert_allclose(got, schlick_albedo(rho, r, f0, cv), rtol=5e-3)
        assert got[2] <= 1.0
        if cv >= 0.3:  # and loses little away from grazing (Schlick's G darkens grazing views)
            assert got[2] > 0.75


def test_lobe_bands_convolve_a_linear_sky_exactly():
    """For a sky L(ω) = a + b·ω (bands 0, 1 only), the lobe-weighted mean radiance about R at
    normal view equals Σ Λ_l L_lm Y_lm(R): checked by brute-force quadrature of the lobe."""
    r, f0 = 0.3, 0.04
    lam = S.lobe_bands(r, f0, 3)
    assert lam[0] == pytest.approx(1.0) and 1.0 > lam[1] > lam[2] > 0.0
    assert S.lobe_bands(1e-3, f0, 3)[2] > 0.95  # a near mirror keeps every band
    # the roughest lobe is about the normalised clamped cosine (bands 2/3, 1/4)
    np.testing.assert_allclose(S.lobe_bands(1.0, f0, 3)[1:], [2 / 3, 1 / 4], atol=0.04)
    d, dw = hemisphere_grid(400)  # about +z = n = v = R
    v = np.array([0.0, 0.0, 1.0])
    h = (d + v) / np.linalg.norm(d + v, axis=1, keepdims=True)
    top, _ = S.two_layer(v, np.array([1.0, 0, 0]), v, d, r, 1.0, f0)
    gg = S.g(r, 1.0) * S.g(r, np.maximum(d[:, 2], 1e-4))
    spec = S.fresnel(f0, h @ v) * gg * S.z(r, h[:, 2]) / (4 * np.pi * np.maximum(d[:, 2], 1e-4))
    w = spec * d[:, 2] * dw
    assert np.all(top >= spec - 1e-12)
    b = np.array([0.3, -0.2, 0.7])
    mean = np.sum(w * (1.0 + d @ b)) / np.sum(w)
    c = np.zeros(9)
    c[0] = np.sqrt(4 * np.pi)
    # b·ω = Σ_m c_1m Y_1m: Y_1,-1 = k x, Y_10 = k y, Y_11 = −k z with k = sqrt(3/4π)
    k = np.sqrt(3 / (4 * np.pi))
    c[1], c[2], c[3] = b[0] / k, b[1] / k, -b[2] / k
    band = np.repeat(lam, [1, 3, 5])
    conv = float((S.sh3_basis(v) * band) @ c)
    assert conv == pytest.approx(mean, rel=2e-3)


def test_sh3_basis_is_lumifolias():
    d = np.random.default_rng(3).normal(size=(64, 3))
    np.testing.assert_allclose(S.sh3_basis(d), sh.eval_basis(d, 3), atol=2e-6)


# --- the shader -------------------------------------------------------------------------


def _gradient_sky(d):
    """A sky brighter overhead and towards +x: the glossy lobe sees where it points."""
    y = np.clip(d[..., 1:2], -1, 1)
    return (0.6 + 0.5 * y + 0.3 * d[..., 0:1]) * np.array([1.0, 0.9, 0.7])


def _leaf_scene(cos_view: float, rotate: bool = False):
    leaf = leaf_material(albedo=(0.1, 0.3, 0.05), translucency=0.0, roughness=0.15, f0=0.035)
    model = PlantModel(name="leaf", parts=[quad_part(leaf, normal=(0, 1, 0), size=4.0)])
    s = np.sqrt(1 - cos_view**2)
    eye = np.array([-4 * s, 4 * cos_view, 0.0])
    cam = look_camera(eye, (0, 0, 0), fov=6)
    m = np.eye(4, dtype=np.float32)
    if rotate:  # a y rotation of the instance: the env is rotated into its frame, R too
        a = np.radians(70.0)
        m[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    sky = sky_from_function(_gradient_sky, width=128, order=5)
    return model, cam, single_model_scene(model, sky, cam, transforms=m[None]), eye


@pytest.mark.parametrize(("cos_view", "rotate"), [(0.8, False), (0.35, False), (0.6, True)])
def test_shader_matches_the_numpy_mirror_under_a_gradient_sky(renderer, cos_view, rotate):
    """Full mode, unoccluded leaf under a non-constant sky: the centre pixels equal
    schlick.indirect (1.5 %); glossy_indirect=False is the paper's ρ/π·E."""
    model, cam, scene, eye = _leaf_scene(cos_view, rotate)
    tr = unoccluded_transfer(model)
    base = RenderSettings(msaa=1, sky=False, shadows=False, lod=None, glossy_indirect=True)
    hdr = renderer.render(scene, cam, 48, 36, base, {model.name: tr})
    px = hdr[14:22, 20:28].reshape(-1, 3).mean(0)
    n = np.array([0.0, 1.0, 0.0])
    v = eye / np.linalg.norm(eye)
    env = sh.project_equirect(scene.sky.residual, 3)
    e = sh.irradiance(env, n[None])[0]
    mat = model.parts[0].material
    want = S.indirect(n, v, mat.base_color, env, e, 1.0, 0.15, 0.035)
    np.testing.assert_allclose(px, want, rtol=0.015)
    off = renderer.render(
        scene, cam, 48, 36, dataclasses.replace(base, glossy_indirect=False), {model.name: tr}
    )
    np.testing.assert_allclose(
        off[14:22, 20:28].reshape(-1, 3).mean(0), mat.base_color * e / np.pi, rtol=0.015
    )
    # the white sheen lifts the channels where the dark albedo is lowest the most
    assert np.all(px[[0, 2]] > 1.2 * off[14:22, 20:28].reshape(-1, 3).mean(0)[[0, 2]])


def test_occluded_side_dims_the_glossy_lobe(renderer):
    """A transfer whose shadowed side sees 40 % of the sky scales the lobe by 0.4 (the DC
    visibility), the diffuse parts by the transfer itself."""
    model, cam, scene, eye = _leaf_scene(0.8)
    tr = unoccluded_transfer(model)
    tr = dataclasses.replace(tr, shadowed=tr.shadowed * 0.4)
    base = RenderSettings(msaa=1, sky=False, shadows=False, lod=None, glossy_indirect=True)
    px = renderer.render(scene, cam, 48, 36, base, {model.name: tr})[14:22, 20:28]
    n = np.array([0.0, 1.0, 0.0])
    v = eye / np.linalg.norm(eye)
    env = sh.project_equirect(scene.sky.residual, 3)
    e = 0.4 * sh.irradiance(env, n[None])[0]
    want = S.indirect(n, v, model.parts[0].material.base_color, env, e, 0.4, 0.15, 0.035)
    np.testing.assert_allclose(px.reshape(-1, 3).mean(0), want, rtol=0.015)


def test_glossy_indirect_at_every_level(gl_ctx):
    """Level 0, level 1 and the impostor under a constant sky L with the glossy term: the
    model's directional albedo × L (constant sky: schlick.indirect is exact), levels 0/1 within
    1 %, the impostor within 3 % (8-bit atlas, the occlusion from its irradiance ratio)."""
    from baking import baked_scene
    from render_standins import constant_sky

    from lumifolia.lod.check import forced
    from lumifolia.materials import Material, SchlickParams
    from lumifolia.render.frame import FrameRenderer

    albedo = np.array([0.2, 0.5, 0.8])
    radiance = np.array([1.5, 1.0, 0.5])
    mat = Material(
        name="grey", kind="other", base_color=albedo.astype(np.float32),
        schlick=SchlickParams(roughness=0.3, f0=0.04),
    )  # fmt: skip
    model = PlantModel(name="plane", parts=[quad_part(mat, normal=(0, 0, 1), size=2.0)])
    eye = np.array([0.0, 0.0, 4.0])
    scene = single_model_scene(model, constant_sky(radiance), look_camera(eye, (0, 0, 0)))
    baked = baked_scene(scene, {model.name: unoccluded_transfer(model)}, levels=True, ctx=gl_ctx)
    env = _constant_env(1.0)
    want = S.indirect(np.array([0, 0, 1.0]), eye, albedo, env, np.full(3, np.pi), 1.0, 0.3, 0.04)
    assert np.all(np.abs(want / albedo - 1.0) > 0.02)  # differs from the diffuse-only ρL
    settings = RenderSettings(msaa=1, sky=False, shadows=False, glossy_indirect=True)
    fr = FrameRenderer(gl_ctx)
    try:
        for level, tol in ((0, 1e-2), (1, 1e-2), (2, 3e-2)):
            hdr = fr.render(baked, scene.cameras["main"], 64, 48, settings.with_(lod=forced(level)))
            assert set(np.unique(fr.level_image()[18:30, 26:38])) == {level}
            centre = hdr[18:30, 26:38].reshape(-1, 3).mean(axis=0)
            np.testing.assert_allclose(centre, want * radiance, rtol=tol, err_msg=f"level {level}")
    finally:
        fr.release()
