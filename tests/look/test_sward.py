"""The sward BRDF (lumifolia.ground.sward): the grass ground lit as the ground cover is, so the
cover ends without a band (issue 14 item 3, "no visible edge")."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.ground import sward
from lumifolia.ground.cover import CoverSettings
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.ground_cover import COVER_LEVEL
from lumifolia.render.settings import RenderSettings
from lumifolia.render.stage import ground_plane
from lumifolia.scene.types import Camera, Scene
from lumifolia.sky import skylight_from_image
from lumifolia.sky.types import Sun

from .glsl_eval import evaluate

W, H = 200, 150
LUM = np.array([0.2126, 0.7152, 0.0722])


def test_the_shader_table_is_the_shipped_table():
    table = sward.load_table()
    assert sward.glsl_path().read_text(encoding="utf-8") == sward.glsl_source(table)
    # measured, not a placeholder: the sun gain grows as the sun sinks (blades stand, the
    # plane lies) and the sky gain stays near one
    mid = sward.VIEW_E.index(9.0)
    low, high = sward.SUN_E.index(10.0), sward.SUN_E.index(60.0)
    assert table.sun[low, mid].mean() > 2.0 * table.sun[high, mid].mean()
    assert np.all((table.sky > 0.6) & (table.sky < 1.4))


def test_glsl_lookup_equals_numpy(gl_ctx):
    table = sward.load_table()
    rng = np.random.default_rng(3)
    n = 512
    ang = np.stack(
        [rng.uniform(0, 95, n), rng.uniform(0, 92, n), rng.uniform(0, 180, n), np.zeros(n)], 1
    )
    got = evaluate(
        gl_ctx,
        ["ground_material.glsl"],
        "vec4(sward_sun_gain(in0.x, in0.y, in0.z), sward_sky_gain(in0.y), 0.0, 1.0)",
        [ang.astype(np.float32)],
    )
    np.testing.assert_allclose(got[:, 0], sward.sun_gain(table, *ang[:, :3].T), rtol=1e-4)
    np.testing.assert_allclose(got[:, 1], sward.sky_gain(table, ang[:, 1]), rtol=1e-4)


def test_angles_of_the_hot_spot_and_of_looking_into_the_sun():
    n = np.array([0.0, 1.0, 0.0])
    l = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    e_s, e_v, phi = sward.angles(n, l, l)
    assert e_s == pytest.approx(np.degrees(0.3)) and phi == pytest.approx(0.0, abs=1e-6)
    v = np.array([0.0, np.sin(0.2), -np.cos(0.2)])
    _, e_v, phi = sward.angles(n, l, v)
    assert e_v == pytest.approx(np.degrees(0.2)) and phi == pytest.approx(180.0)


# --- rendered: the cover's edge -------------------------------------------------------------


def _scene(elevation, azimuth, sky_value=0.3, irradiance=3.0):
    """Flat grass under a constant sky and a sun; azimuth 0 = the sun ahead of the camera
    (which looks along -z), 180 = behind it."""
    sky = skylight_from_image(np.full((32, 64, 3), sky_value, np.float32), sh_order=3)
    e, a, r = np.radians(elevation), np.radians(azimuth), np.radians(0.27)
    sun = Sun(
        direction=np.array([np.sin(a) * np.cos(e), np.sin(e), -np.cos(a) * np.cos(e)]),
        irradiance=np.full(3, irradiance),
        angular_radius=r,
        solid_angle=2 * np.pi * (1 - np.cos(r)),
    )
    cs = CoverSettings(radius=10.0, fade_start=6.0, variants=2)
    scene = Scene(
        "edge",
        replace(sky, sun=sun),
        ground_plane(80.0, cells=32),
        [],
        {},
        meta={"ground_cover": cs},
    )
    return BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {}), cs


def _ground_distance(cam: Camera) -> np.ndarray:
    from lumifolia.render.camera import camera_matrices

    view, proj = camera_matrices(cam, W / H)
    inv = np.linalg.inv(proj @ view)
    ys, xs = np.mgrid[0:H, 0:W]
    ndc = np.stack(
        [(xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2, np.ones_like(xs), np.ones_like(xs)], -1
    )
    far = ndc @ inv.T
    d = far[..., :3] / far[..., 3:] - cam.eye
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    t = np.where(d[..., 1] < 0, cam.eye[1] / np.maximum(-d[..., 1], 1e-9), np.inf)
    return t * np.hypot(d[..., 0], d[..., 2])


@pytest.fixture(scope="module")
def frame(gl_ctx):
    r = FrameRenderer(gl_ctx)
    yield r
    r.release()


CAM = Camera(
    "c", eye=np.array([0.0, 1.6, 0.0]), target=np.array([0.0, 0.3, -10.0]), fov_y_deg=50, far=300
)
RS = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_detail=True, sky=False)


@pytest.mark.parametrize(
    "elevation,azimuth",
    [(8.0, 180.0), (8.0, 0.0), (25.0, 180.0), (25.0, 0.0), (55.0, 90.0)],
    ids=["low-sun-behind", "low-sun-ahead", "mid-behind", "mid-ahead", "high-side"],
)
def test_no_band_where_the_cover_ends(frame, elevation, azimuth):
    """Mean luminance just inside the cover's end (its last 3 m, dissolving) and just beyond
    it (the plain grass ground) agree within 5 %; without the sward the low sun showed the
    band (the cover ≈ 3× the Lambertian plane)."""
    baked, cs = _scene(elevation, azimuth)
    img = frame.render(baked, CAM, W, H, RS.with_(ground_cover=True))
    level = frame.level_image()
    dist = _ground_distance(CAM)
    reach = 1.31 * (cs.radius + 0.71)  # blades up to 0.38 m hide ground out to 1.31 d
    inside = (dist > cs.radius - 3.0) & (dist < cs.radius)
    outside = (dist > reach) & (dist < reach + 4.0)
    assert inside.sum() > 300 and outside.sum() > 300
    assert (level[outside] == COVER_LEVEL).sum() == 0
    ratio = (img[inside] @ LUM).mean() / (img[outside] @ LUM).mean()
    # the Lambertian plane for comparison (the cover off: no sward)
    plain = frame.render(baked, CAM, W, H, RS)
    lambert = (img[inside] @ LUM).mean() / (plain[outside] @ LUM).mean()
    print(
        f"sun {elevation}/{azimuth}: inside/outside {ratio:.3f} (vs the plain plane {lambert:.3f})"
    )
    assert ratio == pytest.approx(1.0, abs=0.05)


def test_the_sward_is_off_without_the_cover_and_in_shadow_only_the_sky_gain(frame):
    """Cover off: the grass is the Lambertian plane exactly (the analytic ρL cases hold); on,
    with no sun, the ground beyond the cover is the plane × the sky gain at its view angle."""
    baked, cs = _scene(20.0, 180.0, irradiance=0.0)
    plain = frame.render(baked, CAM, W, H, RS)
    on = frame.render(baked, CAM, W, H, RS.with_(ground_cover=True))
    dist = _ground_distance(CAM)
    beyond = (dist > 1.31 * (cs.radius + 0.71)) & (dist < 40.0)
    e_v = np.degrees(np.arctan2(CAM.eye[1], dist[beyond]))
    g = sward.sky_gain(sward.load_table(), e_v)
    got = (on[beyond] @ LUM) / (plain[beyond] @ LUM)
    np.testing.assert_allclose(np.median(got), np.median(g), rtol=0.02)
    after = frame.render(baked, CAM, W, H, RS)  # switched back off: bit-identical again
    np.testing.assert_array_equal(after, plain)


def test_horizon_plane_gains_are_the_tables_at_the_horizon():
    from lumifolia.render.ground_cover_pass import _horizon_sward_gains

    table = sward.load_table()
    g_sun, g_sky = _horizon_sward_gains(1.0)  # sun at the zenith: no azimuth
    assert g_sun == pytest.approx(table.sun[-1, 0, 0], rel=1e-6)
    assert g_sky == pytest.approx(table.sky[0], rel=1e-6)
    row = table.sun[sward.SUN_E.index(10.0), 0]
    g10, _ = _horizon_sward_gains(np.sin(np.radians(10.0)))
    assert row.min() < g10 < row.max()  # the azimuth mean of the horizon row
