"""Aerial perspective (lumifolia/atmosphere.py + shaders/aerial.glsl): physics and GPU = numpy."""

from __future__ import annotations

import numpy as np
import pytest
from tests.look.glsl_eval import evaluate

from lumifolia import atmosphere as A
from lumifolia.equirect import pixel_directions
from lumifolia.sky import default_sky_path, load_skylight, physical_skylight

LUMA = np.array([0.2126, 0.7152, 0.0722])


def _dirs(n: int, seed: int = 0, min_y: float = -0.3, max_y: float = 0.6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 1] = np.clip(d[:, 1], min_y, max_y)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def shipped():
    return load_skylight(default_sky_path())


def test_zero_density_changes_nothing(shipped):
    atm = A.clear_atmosphere()
    light = A.AerialLight.from_skylight(shipped)
    d = _dirs(200)
    dist = np.geomspace(1.0, 1e5, 200)
    np.testing.assert_array_equal(A.transmittance(atm, 2.0, d, dist), 1.0)
    np.testing.assert_array_equal(A.in_scattering(atm, light, 2.0, d, dist), 0.0)
    surf = np.random.default_rng(1).random((200, 3))
    np.testing.assert_array_equal(A.apply(surf, atm, light, 2.0, d, dist), surf)


def test_transmittance_falls_monotonically_with_distance():
    atm = A.atmosphere_from_turbidity(3.0)
    dist = np.geomspace(1.0, 2e5, 400)
    for v in ([1, 0, 0], [0.6, -0.2, 0.77], [0, 0.5, 0.87], [0, 1, 0]):
        t = A.transmittance(atm, 1.7, np.tile(v, (400, 1)), dist)
        assert np.all(np.diff(t, axis=0) <= 0.0) and np.all(t >= 0) and np.all(t <= 1)
        np.testing.assert_allclose(t[0], np.exp(-atm.extinction_at(1.7)), rtol=1e-6)  # 1 m
    # blue is scattered more than red: distant things fade bluer
    t = A.transmittance(atm, 0.0, [[1.0, 0.0, 0.0]], 1e4)[0]
    assert t[2] < t[1] < t[0]


def test_optical_depth_closed_form_equals_numerical_integral():
    atm = A.atmosphere_from_turbidity(4.0, altitude=300.0)
    v = np.array([0.3, 0.25, -0.92])
    v /= np.linalg.norm(v)
    d = 20000.0
    s = (np.arange(200000) + 0.5) * d / 200000
    num = A.Atmosphere.extinction_at(atm, 5.0 + s * v[1]).sum(axis=0) * (d / 200000)
    np.testing.assert_allclose(A.optical_depth(atm, 5.0, v, d), num, rtol=1e-6)


def test_koschmieder_visibility_and_transmittance_at_1_and_10_km():
    # Koschmieder: a black target's contrast falls to 2 % at V = 3.912/σ_e, so T(d) = 0.02^(d/V)
    # along the ground. Molecules only (T = 1): V(550 nm) = 289 km (σ_R = 13.56e-6 /m; the
    # textbook "≈ 300 km in a pure Rayleigh atmosphere"). Turbidity 3 (the physical sky's
    # default): V = 21.6 km — the standard "clear" day of 23 km (MODTRAN rural 23 km,
    # McCartney 1976's clear class 20–50 km) within 10 %; turbidity 6: 9.1 km, light haze.
    level = np.array([[1.0, 0.0, 0.0]])
    v1 = A.atmosphere_from_turbidity(1.0).visibility()[1]
    v3 = A.atmosphere_from_turbidity(3.0).visibility()[1]
    v6 = A.atmosphere_from_turbidity(6.0).visibility()[1]
    assert 280e3 < v1 < 300e3
    assert abs(v3 - 23e3) / 23e3 < 0.1 and 4e3 < v6 < 10e3
    atm = A.atmosphere_from_turbidity(3.0)
    for d, want in ((1e3, 0.835), (1e4, 0.164)):
        t = A.transmittance(atm, 0.0, level, d)[0, 1]
        np.testing.assert_allclose(t, 0.02 ** (d / v3), rtol=1e-9)
        np.testing.assert_allclose(t, want, atol=2e-3)


def test_in_scattering_grows_towards_the_far_field_and_conserves_energy(shipped):
    atm = A.atmosphere_from_turbidity(3.0)
    light = A.AerialLight.from_skylight(shipped)
    v = np.tile([[0.0, 0.0, -1.0]], (300, 1))
    dist = np.geomspace(1.0, 1e6, 300)
    li = A.in_scattering(atm, light, 0.0, v, dist)
    assert np.all(np.diff(li, axis=0) >= -1e-12)
    ff = A.far_field(atm, light, v[:1])[0]
    np.testing.assert_allclose(li[-1], ff, rtol=1e-6)  # T → 0: L_in → source/σ_e
    # a white surface's radiance (= the far field) seen through any air stays itself
    t = A.transmittance(atm, 0.0, v, dist)
    np.testing.assert_allclose(ff * t + li, np.broadcast_to(ff, li.shape), rtol=1e-9)


def test_sixteen_segments_are_converged_for_slanted_rays(shipped):
    atm = A.atmosphere_from_turbidity(3.0)
    light = A.AerialLight.from_skylight(shipped)
    d = _dirs(300, seed=2)
    dist = np.geomspace(10.0, 5e4, 300)
    coarse = A.in_scattering(atm, light, 2.0, d, dist, steps=16)
    fine = A.in_scattering(atm, light, 2.0, d, dist, steps=512)
    assert np.abs(coarse - fine).max() <= 0.01 * np.abs(fine).max()


@pytest.mark.parametrize("elevation", [20.0, 30.0, 45.0, 60.0])
def test_far_field_tends_to_the_matched_physical_horizon(elevation):
    # Preetham's sky of the same turbidity (the model whose turbidity our Mie density uses):
    # azimuth-mean horizon luminance (0.5–3° band) vs azimuth-mean L_in(∞), within 25 % for
    # the sun 20–60° up (measured 1.20, 1.09, 1.13, 1.23). At 10° the Mie forward peak
    # towards a sun on the horizon makes it 1.53 (the azimuth median is then 0.77).
    sky = physical_skylight(
        sun_elevation_deg=elevation,
        sun_azimuth_deg=180.0,
        turbidity=3.0,
        width=256,
        model="preetham",
    )
    img = np.asarray(sky.residual)
    h, w = img.shape[:2]
    band = A.horizon_radiance(img)
    atm = A.atmosphere_from_turbidity(3.0)
    ff = A.far_field(atm, A.AerialLight.from_skylight(sky), pixel_directions(w, h)[h // 2])
    ratio = (ff.mean(0) @ LUMA) / (band.mean(0) @ LUMA)
    assert abs(ratio - 1.0) < 0.25, ratio


def test_horizon_match_makes_distant_terrain_fade_to_the_sky_horizon(shipped):
    atm = A.atmosphere_from_turbidity(3.0)
    light = A.AerialLight.from_skylight(shipped).matched_to_horizon(atm, shipped)
    img = np.asarray(shipped.residual)
    h, w = img.shape[:2]
    ff = A.far_field(atm, light, pixel_directions(w, h)[h // 2]).mean(0)
    np.testing.assert_allclose(ff, A.horizon_radiance(img).mean(0), rtol=1e-6)
    assert np.all(light.gain > 0.2) and np.all(light.gain < 5.0)


def test_glsl_equals_numpy(gl_ctx, shipped):
    atm = A.atmosphere_from_turbidity(4.0, altitude=120.0)
    light = A.AerialLight.from_skylight(shipped).matched_to_horizon(atm, shipped)
    n = 1024
    d = _dirs(n, seed=5, min_y=-0.4, max_y=0.9)
    rng = np.random.default_rng(6)
    dist = np.geomspace(0.5, 8e4, n)
    y0 = rng.uniform(0.0, 300.0, n)
    surf = rng.random((n, 3)) * 2.0
    in0 = np.concatenate([d, dist[:, None]], 1)
    in1 = np.concatenate([surf, y0[:, None]], 1)
    u = A.aerial_uniforms(atm, light)
    prelude = "uniform Aerial u_aerial;"
    t_gpu = evaluate(
        gl_ctx,
        ["aerial.glsl"],
        "vec4(aerial_transmittance(u_aerial, in1.w, in0.xyz, in0.w), 1.0)",
        [in0, in1],
        uniforms=u,
        prelude=prelude,
    )[:, :3]
    c_gpu = evaluate(
        gl_ctx,
        ["aerial.glsl"],
        "vec4(aerial_apply(u_aerial, in1.rgb, in1.w, in0.xyz, in0.w), 1.0)",
        [in0, in1],
        uniforms=u,
        prelude=prelude,
    )[:, :3]
    d32 = in0[:, :3].astype(np.float32).astype(np.float64)
    t_np = A.transmittance(atm, y0, d32, dist)
    c_np = A.apply(surf, atm, light, y0, d32, dist)
    np.testing.assert_allclose(t_gpu, t_np, atol=2e-5, rtol=1e-4)
    scale = np.abs(c_np).max()
    assert np.abs(c_gpu - c_np).max() <= 1e-4 * scale + 1e-6
