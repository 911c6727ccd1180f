"""The ground material against the path tracer (issue 14 "Measure"): a flat patch of the
grass class's mean albedo under the shipped sky, ground luminance within 10 %."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.reference.ground_patch import LUM, compare_patch, ours, patch_scene
from lumifolia.sky import default_sky_path, load_skylight


def test_ours_is_rho_over_pi_times_the_irradiance(gl_ctx):
    """The renderer's side alone, against the closed form: rho/pi (E_sun cos + E_sky)."""
    from lumifolia import sh

    sky = load_skylight(default_sky_path())
    scene = patch_scene(sky)
    img = ours(scene, 24, 24, gl_ctx)
    rho = scene.terrain.albedo[0].astype(np.float64)
    e_sky = sh.irradiance(np.asarray(sky.sh, np.float64), np.array([[0.0, 1.0, 0.0]]))[0]
    e_sun = np.asarray(sky.sun.irradiance) * max(sky.sun.direction[1], 0.0)
    expected = rho / np.pi * (e_sky + e_sun)
    # the ground material keeps the mean albedo: the frame's mean is the closed form
    assert (img.reshape(-1, 3) @ LUM).mean() == pytest.approx(expected @ LUM, rel=0.03)


def test_shipped_sky_ground_luminance_within_ten_percent_of_mitsuba(gl_ctx):
    r = compare_patch(default_sky_path(), size=16, spp=16, ctx=gl_ctx)
    assert r["sun"]
    assert abs(r["ratio"] - 1.0) < 0.10, r
