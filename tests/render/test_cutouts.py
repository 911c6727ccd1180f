"""Alpha-tested cut-outs keep their coverage when seen small (coverage-preserving mipmaps).

A plain box-filtered mip chain averages a leaf's alpha with its transparent surround: at
small screen (or shadow-map) sizes the alpha falls below the cutoff and leaves vanish. The
textured quads here repeat a leaf texture (40 % opaque texels) 1× ("large": one leaf over
~90 px) or many times ("small": a leaf every ~3 px, i.e. the mip levels a distant leaf uses).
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
    project,
    quad_part,
    single_model_scene,
    unoccluded_transfer,
)

from lumifolia.plants.model import PlantModel
from lumifolia.render.mipmaps import coverage, mip_chain
from lumifolia.render.settings import RenderSettings

COVERAGE0 = 0.40
ALBEDO = np.array([0.3, 0.5, 0.2])
TRANS = np.array([0.2, 0.3, 0.1])


def _leaf_texture(n: int = 128) -> np.ndarray:
    """An ellipse covering 40 % of the tile (π·a·b/4 = 0.4), white, on transparent black."""
    v, u = (np.mgrid[0:n, 0:n] + 0.5) / n * 2 - 1
    a = 0.9
    b = 4 * COVERAGE0 / (np.pi * a)
    tex = np.zeros((n, n, 4), np.float32)
    inside = (u / a) ** 2 + (v / b) ** 2 <= 1.0
    tex[inside] = 1.0
    return tex


def _cutout(repeats: int, centre, normal, tangent, size: float) -> PlantModel:
    mat = dataclasses.replace(
        leaf_material(albedo=ALBEDO, translucency=1.0, trans_color=TRANS),
        color_texture=_leaf_texture(),
        alpha_mode="MASK",
        alpha_cutoff=0.5,
    )
    part = quad_part(mat, centre=centre, normal=normal, tangent=tangent, size=size)
    part = dataclasses.replace(part, uvs=(part.uvs * repeats).astype(np.float32))
    return PlantModel(name="cutout", parts=[part])


def test_level0_texture_coverage():
    assert abs(coverage(_leaf_texture()[..., 3], 0.5) - COVERAGE0) < 0.01


def test_mip_chain_keeps_alpha_tested_coverage():
    """Every level of the cut-out chain passes the alpha test on 40 % ± 10 % (relative) of its
    texels; a plain box chain of the same texture drops to 0 at 2×2 (the defect)."""
    tex = _leaf_texture()
    chain = mip_chain(tex, 0.5)
    assert len(chain) >= 3 and chain[-1].shape[0] >= 32
    for lvl in chain:
        assert abs(coverage(lvl[..., 3], 0.5) - COVERAGE0) < 0.1 * COVERAGE0
        # alpha-weighted colour: transparent black texels don't darken the leaf
        assert np.allclose(lvl[lvl[..., 3] >= 0.5, :3], 1.0, atol=1e-5)
    plain = mip_chain(tex)
    assert plain[-1].shape[:2] == (1, 1)
    assert coverage(plain[6][..., 3], 0.5) == 0.0  # 2×2: every texel averages to 0.4


def _colour_coverage(renderer, repeats: int, msaa: int) -> float:
    """Covered fraction of the quad's interior: radiance / ((ρ + τ) L) under a constant sky."""
    model = _cutout(repeats, (0, 0, 0), (0, 0, 1), (1, 0, 0), 1.0)
    cam = look_camera((0, 0, 2.2), (0, 0, 0), fov=30)
    scene = single_model_scene(model, constant_sky((1.0, 1.0, 1.0)), cam)
    settings = RenderSettings(msaa=msaa, sky=False, shadows=False)
    hdr = renderer.render(scene, cam, 128, 128, settings, {model.name: unoccluded_transfer(model)})
    (r0, c0), (r1, c1) = project(cam, 128, 128, [(-0.5, 0.5, 0), (0.5, -0.5, 0)])
    crop = hdr[r0 + 2 : r1 - 2, c0 + 2 : c1 - 2]
    assert crop.shape[0] > 80  # the quad spans ~90 px
    return float((crop / (ALBEDO + TRANS)).mean())


@pytest.mark.parametrize("msaa", [1, 4])
def test_cutout_seen_small_keeps_its_coverage_in_the_colour_pass(renderer, msaa):
    """Tolerance: small-leaf coverage within 0.06 (absolute, 15 % relative) of the large one,
    both within 0.06 of the texture's 0.40 (the old box mip chain gave ≈ 0 for the small)."""
    large = _colour_coverage(renderer, 1, msaa)
    small = _colour_coverage(renderer, 32, msaa)
    assert abs(large - COVERAGE0) < 0.06, large
    assert abs(small - large) < 0.06, (small, large)


def _shadowed_fraction(renderer, repeats: int) -> float:
    """A horizontal cut-out 1 m up, sun at 45° from +z: its shadow is the 1 m square at z = −1.

    No sky light, so ground radiance = ρ/π E cos45° · vis; the shadowed fraction is 1 − vis.
    """
    model = _cutout(repeats, (0, 1.0, 0), (0, 1, 0), (1, 0, 0), 1.0)
    sun = make_sun((0, 1, 1), irradiance=(3.0, 3.0, 3.0))
    cam = look_camera((0, 6.0, -1.6), (0, 0, -1.0), fov=12)
    scene = single_model_scene(model, constant_sky((0, 0, 0), sun=sun), cam, ground_half=6.0)
    settings = RenderSettings(msaa=1, sky=False, shadow_map_size=512)
    hdr = renderer.render(
        scene, cam, 96, 96, settings, {model.name: unoccluded_transfer(model)}, terrain_prt=False
    )
    pts = [(-0.25, 0, -0.75), (0.25, 0, -1.25)]  # whole tiles inside the shadow footprint
    (r0, c0), (r1, c1) = project(cam, 96, 96, pts)
    (r0, r1), (c0, c1) = sorted((r0, r1)), sorted((c0, c1))
    crop = hdr[r0:r1, c0:c1]
    assert crop.shape[0] > 20 and crop.shape[1] > 20
    open_ground = 0.2 / np.pi * 3.0 * np.cos(np.radians(45))
    return float(1.0 - crop.mean() / open_ground)


def test_cutout_seen_small_keeps_its_coverage_in_the_shadow_pass(renderer):
    """Shadowed fraction of the ground under a tiled cut-out: small leaves (128 per metre,
    512² cascade tiles) within 0.08 of large ones (2 per metre), both within 0.08 of 0.40."""
    large = _shadowed_fraction(renderer, 2)
    small = _shadowed_fraction(renderer, 128)
    assert abs(large - COVERAGE0) < 0.08, large
    assert abs(small - large) < 0.08, (small, large)
