"""Local environments against analytic cases: open ground, a sun's bounce, a dense stand."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia import sh
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.proxies import build_proxy, measure_opacity
from lumifolia.sky.types import Sun

UP_DOWN = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


@pytest.mark.parametrize("mode", ["proxy", "full"])
def test_isolated_plant_sees_sky_above_and_ground_bounce_below(mode):
    """Constant sky L over a Lambertian ground of albedo ρ: from below the radiance is ρ·πL/π = ρL,
    so E(up) = πL and E(down) = ρπL; a vertical plane gets half of each."""
    L, rho = 1.5, 0.3
    m = leaf_ball(center_y=1.2)
    s = flat_scene([[0.0, 0.0]], m, radiance=L, ground_albedo=rho, size=2000.0, spacing=100.0)
    env = local_environments_flat(
        s, {"ball": build_proxy(m)}, n_dirs=256, mode=mode, progress=False
    )[0]
    e = sh.irradiance(env, UP_DOWN)[:, 0]
    assert e[0] == pytest.approx(np.pi * L, rel=5e-3)
    assert e[1] == pytest.approx(rho * np.pi * L, rel=1e-2)
    assert e[2] == pytest.approx(0.5 * np.pi * L * (1 + rho), rel=2e-2)
    # grey in, grey out
    assert np.allclose(env[:, 0], env[:, 1], atol=1e-6) and np.allclose(
        env[:, 0], env[:, 2], atol=1e-6
    )


def test_sun_bounce_off_the_ground_is_included():
    """With a sun (irradiance E_s at elevation θ) the ground's bounce becomes ρ(πL + E_s sin θ); a
    transparent stand-in (opacity 0) does not shadow its own ground."""
    L, rho, es = 1.0, 0.2, 6.0
    sdir = np.array([0.0, np.sin(np.radians(40)), -np.cos(np.radians(40))])
    sun = Sun(
        direction=sdir,
        irradiance=np.array([es, es, es]),
        angular_radius=0.00465,
        solid_angle=6.8e-5,
    )
    m = leaf_ball(center_y=1.2)
    s = flat_scene(
        [[0.0, 0.0]], m, radiance=L, ground_albedo=rho, size=2000.0, spacing=100.0, sun=sun
    )
    env = local_environments_flat(
        s, {"ball": build_proxy(m, opacity=0.0)}, n_dirs=256, progress=False
    )[0]
    e = sh.irradiance(env, UP_DOWN)[:, 0]
    assert e[0] == pytest.approx(
        np.pi * L, rel=5e-3
    )  # the sun's direct light is not in the environment
    assert e[1] == pytest.approx(rho * (np.pi * L + es * sdir[1]), rel=1e-2)


def test_dense_stand_centre_sees_less_sky_than_border():
    m = leaf_ball(radius=1.0, center_y=1.5)
    g = (np.arange(9) - 4) * 2.2
    xz = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    s = flat_scene(xz, m, ground_albedo=0.0, size=400.0, spacing=20.0)
    env = local_environments_flat(s, {"ball": build_proxy(m)}, n_dirs=256, progress=False)
    r = np.hypot(xz[:, 0], xz[:, 1])
    centre, corner = np.argmin(r), np.argmax(r)
    # ground albedo 0: all light is sky seen past the neighbours (plus their bounce)
    side = sh.irradiance(env[centre], np.array([[1.0, 0, 0], [0, 0, 1.0]]))[:, 0]
    out = np.array(
        [[np.sign(xz[corner, 0]), 0, 0], [0, 0, np.sign(xz[corner, 1])]]
    )  # facing out of the stand
    side_b = sh.irradiance(env[corner], out)[:, 0]
    l00 = env[:, 0, 0]
    assert l00[centre] < 0.95 * l00[corner]
    assert side.mean() < 0.85 * side_b.mean()
    # an open plant (same settings) sees more than any plant in the stand
    alone = local_environments_flat(
        flat_scene([[0, 0]], m, ground_albedo=0.0),
        {"ball": build_proxy(m)},
        n_dirs=256,
        progress=False,
    )[0, 0, 0]
    assert l00.max() < alone and alone == pytest.approx(2 * np.sqrt(np.pi) * 0.5, rel=1e-2)


def test_measured_opacity_grows_with_leaf_count():
    sparse = measure_opacity(leaf_ball(n_leaves=60), n_rays=4096)
    dense = measure_opacity(leaf_ball(n_leaves=800), n_rays=4096)
    assert 0.02 < sparse < dense < 1.0
    # Beer–Lambert-ish: 800 leaves of 0.0625 m² in a unit ball stop most rays
    assert dense > 0.8
