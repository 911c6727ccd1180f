"""The ground cover's self-shadowing term (lumifolia.ground.cover_shadow): a turbid medium of
the patch's own blade-area profile, its one constant fitted to ray casting the patch."""

from __future__ import annotations

import re

import numpy as np
import pytest

from lumifolia.ground import cover_shadow as cs
from lumifolia.ground.cover import CoverSettings, patch_model

from .glsl_eval import evaluate


@pytest.fixture(scope="module")
def fitted():
    c = CoverSettings()
    return cs.fit_self_shadow(patch_model(0, c.blades, c.herbs, c.seed))


def test_area_profile_is_the_patch_area_and_falls_to_zero_above_the_blades():
    c = CoverSettings()
    m = patch_model(0, c.blades, c.herbs, c.seed)
    p = m.parts[0]
    tri = np.asarray(p.positions, np.float64)[p.faces]
    total = (
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    a = cs.area_profile(m)
    assert a[0] == pytest.approx(total, rel=1e-9)  # every triangle lies above the ground
    assert a[-1] == 0.0  # nothing above 40 cm (blades ≤ 38 cm)
    assert (np.diff(a) <= 0).all()


def test_turbid_medium_matches_ray_casting_the_patch(fitted):
    ss, vis, centres, elevations = fitted
    mu = np.sin(np.radians(np.asarray(elevations)))[:, None]
    model = ss.visibility(centres[None, :], mu)
    ok = np.isfinite(vis)
    print("G", ss.g, "max |V_model - V_ray|", np.abs(model - vis)[ok].max())
    assert 0.4 < ss.g < 0.8  # near a spherical leaf-angle distribution's 0.5
    assert np.abs(model - vis)[ok].max() < 0.08
    # the physics: a low sun is hidden near the ground, the tips see it
    assert vis[0, 0] < 0.25 and vis[0, -2] > 0.95 and vis[-1, 0] > 0.8


def test_shipped_glsl_holds_this_patch_and_equals_numpy(gl_ctx, fitted):
    ss = fitted[0]
    text = cs.glsl_path().read_text(encoding="utf-8")
    g = float(re.search(r"COVER_SHADOW_G = ([0-9.]+);", text).group(1))
    assert g == pytest.approx(ss.g, rel=0.03)
    assert text == cs.glsl_source(cs.SelfShadow(g, ss.heights, ss.area))
    rng = np.random.default_rng(0)
    x = np.stack([rng.uniform(-0.05, 0.5, 400), rng.uniform(0.0, 1.0, 400)], 1)
    inp = np.concatenate([x, np.zeros((400, 2))], 1).astype(np.float32)
    got = evaluate(
        gl_ctx, ["ground_cover.glsl"], "vec4(cover_sun_visibility(in0.x, in0.y))", [inp]
    )[:, 0]
    want = cs.SelfShadow(g, ss.heights, ss.area).visibility(x[:, 0], x[:, 1])
    np.testing.assert_allclose(got, want, rtol=2e-4, atol=1e-6)
