"""Issue 13 item 3: an isolated leaf under a constant sky, ours against the path tracer.

The renderer's indirect term used to be ρ/π·E only (no white top layer, no (1 − F) on the
lower one): −18 % green and −50 % red/blue for the shrub's leaf. With the glossy top layer
in the indirect term (render/schlick.py `indirect`, shaders/schlick.glsl) it must be within 3 %
per channel, seen from above and from below.
"""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.materials import Material
from lumifolia.reference import mitsuba_export as X
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera


def _shrub_leaf() -> Material:
    """The built-in shrub's leaf material with its texture's mean opaque colour as a plain
    albedo (the cut-out texture would make the test one of coverage, not of light)."""
    from lumifolia.plants.builtin import build_species

    m = next(p.material for p in build_species("shrub").parts if p.material.kind == "leaf")
    tex = np.asarray(m.color_texture, np.float64)
    if tex.max() > 1.0:
        tex = tex / 255.0
    opaque = tex[..., 3] >= m.alpha_cutoff
    rho = tex[opaque][:, :3].mean(0) * np.asarray(m.base_color, np.float64)[:3]
    return Material(
        "leaf",
        kind="leaf",
        base_color=rho.astype(np.float32),
        double_sided=True,
        schlick=m.schlick,
        translucency_color=np.asarray(m.translucency_color, np.float32),
        translucency=float(m.translucency),
    )


def _scene(cos_view: float, sign: float):
    s = np.sqrt(1 - cos_view**2)
    eye = np.array([3 * s, 3 * cos_view * sign, 0.0])
    cam = Camera("c", eye=eye, target=np.zeros(3), fov_y_deg=8)
    return P.single_object_scene([P.quad_part(_shrub_leaf(), 6.0)], P.constant_sky((1, 1, 1)), cam)


@pytest.mark.parametrize(("cos_view", "sign"), [(0.7, 1.0), (0.7, -1.0), (0.35, 1.0)])
def test_isolated_leaf_under_constant_sky_matches_the_path_tracer(mi, cos_view, sign):
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.render import RenderSettings, render_scene

    scene = _scene(cos_view, sign)
    cam = scene.cameras["c"]
    mscene = mi.load_dict(X.export_scene(scene, cam, 16, 16, spp=64))
    ref = np.array(mi.render(mscene, spp=1024)).reshape(-1, 3).mean(0)
    baked = bake(scene, BakeSettings.draft(lod=False))
    full = RenderSettings(mode="full", msaa=1, shadows=False, glossy_indirect=True)
    ours = np.asarray(render_scene(baked, cam, 32, 24, full))[4:-4, 4:-4].reshape(-1, 3).mean(0)
    np.testing.assert_allclose(ours, ref, rtol=0.03)
    # the paper's diffuse-only indirect term misses it by more (the test can tell)
    diffuse = np.asarray(render_scene(baked, cam, 32, 24, full.with_(glossy_indirect=False)))
    diffuse = diffuse[4:-4, 4:-4].reshape(-1, 3).mean(0)
    assert np.max(np.abs(diffuse / ref - 1.0)) > 0.08
