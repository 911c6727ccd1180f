"""Direct sun shading: Schlick two-layer (numpy vs shader), energy, highlight, translucency."""

from __future__ import annotations

import numpy as np
import pytest
from render_standins import (
    constant_sky,
    leaf_material,
    look_camera,
    make_sun,
    quad_part,
    single_model_scene,
)

from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import PlantModel
from lumifolia.render import schlick
from lumifolia.render.settings import RenderSettings

DIRECT_ONLY = RenderSettings(msaa=1, sky=False, shadows=False, prt=False)
W, H = 65, 49  # odd: the centre pixel's ray hits the target exactly


def _render_centre(renderer, model, sun_dir, eye, settings=DIRECT_ONLY, irradiance=(2.0, 2.0, 2.0)):
    sky = constant_sky((0.0, 0.0, 0.0), sun=make_sun(sun_dir, irradiance))
    scene = single_model_scene(model, sky, look_camera(eye, (0, 0, 0), fov=20))
    hdr = renderer.render(scene, scene.cameras["main"], W, H, settings, {model.name: None})
    return hdr[H // 2, W // 2].astype(np.float64)


@pytest.mark.parametrize("r", [0.02, 0.1, 0.5, 1.0])
@pytest.mark.parametrize("p", [1.0, 0.3])
def test_two_layer_reflectance_at_most_one(r, p):
    """White furnace of the BRDF with albedo 1: ∫ f cos dω ≤ 1 at every view angle, and the
    lower layer keeps most of it at normal incidence (≥ 0.85 with f0 = 0.04)."""
    for theta in np.radians([0, 30, 60, 80, 89]):
        e = schlick.directional_albedo(theta, r, p=p, f0=0.04, albedo=1.0, samples=160)
        assert e <= 1.0 + 1e-3
    assert schlick.directional_albedo(0.0, r, p=p, f0=0.04, albedo=1.0, samples=160) > 0.85


def test_glossy_lobe_peaks_at_the_mirror_direction():
    n, t = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    l = np.array([np.sin(0.6), 0.0, np.cos(0.6)])
    angles = np.radians(np.linspace(-80, 80, 321))
    v = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], -1)
    top, _ = schlick.two_layer(n, t, v, l, r=0.005, p=1.0, f0=0.04)
    peak = np.degrees(angles[np.argmax(top)])
    assert abs(peak - (-np.degrees(0.6))) < 1.0  # (rougher lobes peak slightly off-specular)
    assert top.max() > 20 * np.median(top)


def _glossy_plane(albedo=(0.3, 0.3, 0.3), r=0.08, f0=0.04):
    mat = Material(
        name="gloss",
        kind="other",
        base_color=np.asarray(albedo, np.float32),
        schlick=SchlickParams(roughness=r, isotropy=1.0, f0=f0),
    )
    return PlantModel(name="plane", parts=[quad_part(mat, normal=(0, 0, 1), size=3.0)])


@pytest.mark.parametrize("view_deg", [-35.0, 0.0, 20.0, 60.0])
def test_shader_matches_numpy_schlick(renderer, view_deg):
    """Centre pixel of a lit quad = (top + low·albedo) · E_sun · n·l from numpy, within 1 %."""
    albedo = np.array([0.3, 0.5, 0.2])
    model = _glossy_plane(albedo)
    l = np.array([np.sin(0.5), 0.0, np.cos(0.5)])
    th = np.radians(view_deg)
    v = np.array([np.sin(th), 0.2, np.cos(th)])
    v /= np.linalg.norm(v)
    got = _render_centre(renderer, model, l, 5.0 * v)
    top, low = schlick.two_layer(
        np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), v, l, 0.08, 1.0, 0.04
    )
    expected = (top + low * albedo) * 2.0 * l[2]
    np.testing.assert_allclose(got, expected, rtol=1e-2)


def test_highlight_appears_at_mirror_direction_in_the_shader(renderer):
    model = _glossy_plane((0.1, 0.1, 0.1), r=0.03)
    l = np.array([np.sin(0.5), 0.0, np.cos(0.5)])
    mirror = np.array([-l[0], 0.0, l[2]])
    at_mirror = _render_centre(renderer, model, l, 5.0 * mirror).mean()
    off = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    away = _render_centre(renderer, model, l, 5.0 * off).mean()
    assert (
        at_mirror > 4.0 * away
    )  # diffuse 0.1 albedo away from the lobe, glossy peak at the mirror


def _leaf(translucency=0.6):
    return PlantModel(
        name="leaf", parts=[quad_part(leaf_material(translucency=translucency), size=2.0)]
    )


def test_back_lit_leaf_brighter_with_translucency_and_darker_than_front_lit(renderer):
    """Viewer on the leaf's front (+z), sun behind (−z side, 40° off the axis) or in front."""
    eye = (0.0, 0.3, 4.0)
    behind = np.array([0.4, 0.3, -1.0])
    front = np.array([0.4, 0.3, 1.0])
    leaf = _leaf()
    on = _render_centre(renderer, leaf, behind, eye)
    off = _render_centre(renderer, leaf, behind, eye, DIRECT_ONLY.with_(translucency=False))
    lit_front = _render_centre(renderer, leaf, front, eye)
    assert off.max() < 1e-6  # nothing but the sun, and it's behind: black without translucency
    assert on.mean() > 0.02
    assert on.mean() < lit_front.mean()
    # the transmitted radiance is transmittance/π · E · |n·l| (diffuse transmission)
    m = leaf.parts[0].material
    ln = behind / np.linalg.norm(behind)
    np.testing.assert_allclose(on, m.transmittance / np.pi * 2.0 * abs(ln[2]), rtol=1e-2)


def test_leaf_seen_from_behind_is_shaded_as_its_back_face(renderer):
    """Two-sided: a camera behind the leaf with the sun on its side sees a lit (flipped) face."""
    leaf = _leaf(translucency=0.0)
    got = _render_centre(renderer, leaf, (0.2, 0.3, -1.0), (0.0, 0.2, -4.0))
    assert got.mean() > 0.05


def test_baseline_mode_lambert_plus_blinn_phong(renderer):
    """Baseline on a matte quad = ambient(0) + albedo/π E n·l + Blinn-Phong, checked numerically."""
    albedo = np.array([0.4, 0.4, 0.4])
    model = _glossy_plane(albedo, r=0.5, f0=0.04)
    l = np.array([0.0, 0.0, 1.0])
    eye = np.array([0.0, 3.0, 4.0])
    got = _render_centre(renderer, model, l, eye, DIRECT_ONLY.with_(mode="baseline"))
    v = eye / np.linalg.norm(eye)
    h = (l + v) / np.linalg.norm(l + v)
    s = 32.0
    spec = 0.04 * (s + 8) / (8 * np.pi) * h[2] ** s
    np.testing.assert_allclose(got, (albedo / np.pi + spec) * 2.0, rtol=1e-2)
