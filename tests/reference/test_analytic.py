"""Analytic cases: Lambertian plane under a constant sky and the sun; our BSDF vs quadrature."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.materials import Material, SchlickParams
from lumifolia.reference import mitsuba_export as X
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera

from .helpers import schlick_albedo

ALBEDO = np.array([0.5, 0.3, 0.2])
L_SKY = np.array([1.0, 0.8, 0.6])


def _plane_scene(sky, cos_view: float = 0.8, material: Material | None = None):
    s = np.sqrt(1 - cos_view**2)
    cam = Camera("c", eye=np.array([3 * s, 3 * cos_view, 0.0]), target=np.zeros(3), fov_y_deg=8)
    if material is None:
        return P.single_object_scene([], sky, cam, terrain=P.flat_terrain(6.0, ALBEDO))
    return P.single_object_scene([P.quad_part(material, 6.0)], sky, cam)


def _render(mi, scene, spp=256, w=16, h=16):
    return np.array(mi.render(mi.load_dict(X.export_scene(scene, None, w, h, spp=64)), spp=spp))


def test_diffuse_plane_under_constant_sky_is_albedo_times_radiance(mi):
    img = _render(mi, _plane_scene(P.constant_sky(L_SKY)))
    np.testing.assert_allclose(img.reshape(-1, 3).mean(0), ALBEDO * L_SKY, rtol=0.01)


def test_sun_as_directional_emitter_gives_lambert_cosine(mi):
    d = np.array([0.3, 0.8, -0.4])
    d /= np.linalg.norm(d)
    e_sun = np.array([5.0, 4.5, 4.0])
    sky = P.skylight(np.zeros((16, 32, 3), np.float32), P.sun_from(d, e_sun))
    img = _render(mi, _plane_scene(sky), spp=16)
    np.testing.assert_allclose(
        img.reshape(-1, 3).mean(0), ALBEDO / np.pi * e_sun * d[1], rtol=0.002
    )


def test_our_renderer_agrees_on_the_diffuse_plane(mi):
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.render import RenderSettings, render_scene

    scene = _plane_scene(P.constant_sky(L_SKY))
    cam = scene.cameras["c"]
    ref = _render(mi, scene, w=32, h=24).reshape(-1, 3).mean(0)
    baked = bake(scene, BakeSettings.draft(lod=False))
    ours = np.asarray(render_scene(baked, cam, 32, 24, RenderSettings(mode="full", msaa=1)))
    np.testing.assert_allclose(ours[4:-4, 4:-4].reshape(-1, 3).mean(0), ref, rtol=0.04)


@pytest.mark.parametrize("cos_view", [0.95, 0.5])
def test_schlick_bsdf_matches_quadrature_of_the_model(mi, cos_view):
    r, f0 = 0.3, 0.04
    mat = Material(
        "bark", kind="bark", base_color=ALBEDO.astype(np.float32), schlick=SchlickParams(r, 1.0, f0)
    )
    img = _render(mi, _plane_scene(P.constant_sky((1, 1, 1)), cos_view, mat), spp=512)
    np.testing.assert_allclose(
        img.reshape(-1, 3).mean(0), schlick_albedo(ALBEDO, r, f0, cos_view), rtol=0.01
    )


def test_leaf_reflects_and_transmits_the_whole_sky(mi):
    """A two-sided leaf in a constant sky: L = directional albedo + τ · L (light through it)."""
    tau_col, strength = np.array([0.3, 0.5, 0.2], np.float32), 0.8
    r, f0 = 0.15, 0.035
    leaf = Material(
        "leaf",
        kind="leaf",
        base_color=ALBEDO.astype(np.float32),
        double_sided=True,
        schlick=SchlickParams(r, 1.0, f0),
        translucency_color=tau_col,
        translucency=strength,
    )
    for cos_view, sign in [(0.7, 1.0), (0.7, -1.0)]:  # seen from above and from below
        scene = _plane_scene(P.constant_sky((1, 1, 1)), cos_view, leaf)
        cam = scene.cameras["c"]
        cam.eye = cam.eye * np.array([1, sign, 1])
        img = _render(mi, scene, spp=512)
        expected = schlick_albedo(ALBEDO, r, f0, cos_view) + tau_col * strength
        np.testing.assert_allclose(img.reshape(-1, 3).mean(0), expected, rtol=0.015)


def test_cutout_leaf_lets_the_sky_through_where_alpha_is_below_cutoff(mi):
    from lumifolia.reference.regions import region_mask

    tex = np.ones((8, 8, 4), np.float32)
    tex[:, :4, 3] = 0.2  # left half (u < 0.5) below the cutoff
    leaf = Material(
        "leaf",
        kind="leaf",
        base_color=np.full(3, 0.3, np.float32),
        color_texture=tex,
        alpha_mode="MASK",
        alpha_cutoff=0.5,
    )
    cam = Camera("c", eye=np.array([0.0, 0.0, 3.0]), target=np.zeros(3), fov_y_deg=12)
    scene = P.single_object_scene(
        [P.quad_part(leaf, 0.5, "z")], P.constant_sky((2.0, 2.0, 2.0)), cam
    )
    mscene = mi.load_dict(X.export_scene(scene, cam, 32, 32, spp=16))
    img = np.array(mi.render(mscene, spp=16))[..., 0]
    mask = region_mask(mscene)
    # quad spans ± 0.25 m at 3 m with fov 12°: columns 16 ± 12.7
    assert np.all(mask[8:24, 5:15] == 0) and np.all(mask[8:24, 17:27] == 1)
    np.testing.assert_allclose(img[8:24, 5:15], 2.0, rtol=1e-4)  # the sky, unattenuated
    assert img[8:24, 17:27].mean() < 1.5
