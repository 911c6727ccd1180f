"""Ground to the horizon (issue 14 item 5): the far skirt and the horizon plane."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.baked import BakedScene, BakeSettings
from lumifolia.ground.skirt import build_skirt, edge_loop
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings
from lumifolia.render.stage import ground_plane
from lumifolia.scene.types import Camera, Scene
from lumifolia.sky import skylight_from_image
from lumifolia.sky.types import Sun
from lumifolia.terrain import load_terrain

W, H = 160, 120
RHO = 0.25
SKY_L = 0.8
DEM = "src/lumifolia/data/scenes/terrain/heidelberg_2km.tif"


@pytest.fixture(scope="module")
def frame(gl_ctx):
    r = FrameRenderer(gl_ctx)
    yield r
    r.release()


def _constant_sky(value=SKY_L, sun_elevation=None):
    """A constant sky of radiance ``value`` (its SH exact), optionally with a sun of
    irradiance 3 at ``sun_elevation`` degrees, due north."""
    from dataclasses import replace

    sky = skylight_from_image(np.full((64, 128, 3), value, np.float32), sh_order=3)
    if sun_elevation is None:
        return replace(sky, sun=None)
    e = np.radians(sun_elevation)
    r = np.radians(0.27)
    sun = Sun(
        direction=np.array([0.0, np.sin(e), -np.cos(e)]),
        irradiance=np.full(3, 3.0),
        angular_radius=r,
        solid_angle=2 * np.pi * (1 - np.cos(r)),
    )
    return replace(sky, sun=sun)


def _baked(terrain, sky) -> BakedScene:
    scene = Scene("skirt-test", sky, terrain, [], {})
    return BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {})


def _low_camera(height=1.7, pitch_deg=-4.0, fov=40.0, far=500.0):
    eye = np.array([0.0, height, 0.0])
    d = np.array([0.0, np.sin(np.radians(pitch_deg)), -np.cos(np.radians(pitch_deg))])
    return Camera("low", eye=eye, target=eye + 10 * d, fov_y_deg=fov, far=far)


def _horizon_row(cam: Camera) -> float:
    """Image row (top = 0, pixel centres at +0.5) of the true horizon for a level camera
    pitched by the camera's target."""
    d = cam.target - cam.eye
    pitch = np.arctan2(d[1], np.hypot(d[0], d[2]))
    t = np.tan(-pitch) / np.tan(np.radians(cam.fov_y_deg) / 2)  # NDC y of the horizon = −t
    return (1.0 - t) / 2.0 * H


# --- the mesh ----------------------------------------------------------------------------


def test_skirt_starts_on_the_terrain_edge_and_ends_flat_at_the_mean_edge_height():
    t = load_terrain(DEM, resolution=120.0)  # the real Heidelberg DEM, coarsened
    sk = build_skirt(t, reach=5000.0, rings=10)
    loop = edge_loop(t)
    m = loop.size
    rows, cols = t.heights.shape
    assert m == 2 * (rows - 1) + 2 * (cols - 1)
    assert np.unique(loop).size == m
    pos = sk.terrain.positions
    # ring 0 = the terrain's boundary vertices exactly (no crack)
    np.testing.assert_array_equal(pos[:m], t.positions[loop])
    outer = pos[-m:]
    h_mean = t.positions[loop, 1].mean()
    np.testing.assert_allclose(outer[:, 1], h_mean, atol=1e-3)
    assert sk.horizon.height == pytest.approx(h_mean, abs=1e-3)
    # outer ring: reach beyond the edge; everything outside the grid's rectangle
    x0, z0 = t.origin
    x1, z1 = x0 + (cols - 1) * t.spacing, z0 + (rows - 1) * t.spacing
    beyond = np.maximum.reduce(
        [x0 - outer[:, 0], outer[:, 0] - x1, z0 - outer[:, 2], outer[:, 2] - z1]
    )
    assert beyond.min() > 0.7 * 5000.0
    inside = (
        (pos[m:, 0] > x0 + 1e-3)
        & (pos[m:, 0] < x1 - 1e-3)
        & (pos[m:, 2] > z0 + 1e-3)
        & (pos[m:, 2] < z1 - 1e-3)
    )
    assert not inside.any()  # the skirt never lies over the terrain
    # normals up; no face folded over (every face's normal points up)
    assert (sk.terrain.normals[:, 1] > 0.5).all()
    f = sk.terrain.faces
    e1 = pos[f[:, 1]] - pos[f[:, 0]]
    e2 = pos[f[:, 2]] - pos[f[:, 0]]
    fy = np.cross(e1, e2)[:, 1]
    assert (np.sign(fy) == np.sign(fy[0])).all() and (np.abs(fy) > 0).all()
    # weights: a partition of unity, the edge's at ring 0
    np.testing.assert_allclose(sk.weights.sum(1), 1.0, atol=1e-5)
    # the ridges cut by the edge ease down: skirt slopes stay gentle (< 20°) on this DEM
    h_range = np.ptp(t.positions[loop, 1])
    assert h_range > 50.0  # the edge really has relief to ease away
    tilt = np.degrees(np.arccos(np.abs(fy) / np.linalg.norm(np.cross(e1, e2), axis=1)))
    assert np.percentile(tilt, 99) < 20.0, np.percentile(tilt, [50, 99, 100])


# --- rendered ----------------------------------------------------------------------------


def test_low_camera_sees_ground_not_sky_below_the_horizon(frame):
    sky = _constant_sky()
    baked = _baked(ground_plane(30.0, cells=16, albedo=np.full(3, RHO, np.float32)), sky)
    cam = _low_camera()
    rs = RenderSettings(msaa=1, shadow_map_size=256, lod=None)
    off = frame.render(baked, cam, W, H, rs)
    lv_off = frame.level_image()
    on = frame.render(baked, cam, W, H, rs.with_(skirt=True))
    lv_on = frame.level_image()
    row = _horizon_row(cam)
    below = slice(int(np.ceil(row + 1.5)), H)
    above = slice(0, int(np.floor(row - 1.5)))
    # without the skirt the 30 m plane ends: the sky shows in a band below the horizon
    assert (lv_off[below] == 255).mean() > 0.05
    # with it every pixel below the horizon is ground: terrain/skirt geometry or the plane,
    # whose radiance is the open ground's rho L (constant sky of radiance L, no sun), which
    # the sky's own lower half (L) is not
    ground = lv_on[below] == 254
    assert ground.mean() > 0.5  # the skirt geometry, out to the camera's far plane
    np.testing.assert_allclose(on[below], RHO * SKY_L, rtol=0.03)
    # above the horizon nothing changed: the sky
    np.testing.assert_array_equal(on[above], off[above])
    assert (lv_on[above] == 255).all()


def test_skirt_does_not_change_the_lit_scene(frame):
    """The terrain's pixels are bit-identical with and without the skirt (under a sun with
    shadows): the skirt is not in the bake and casts nothing."""
    sky = _constant_sky(0.3, sun_elevation=25.0)
    assert sky.sun is not None
    t = load_terrain(DEM, resolution=120.0)
    baked = _baked(t, sky)
    c = t.positions.mean(0)
    eye = np.array([c[0], t.positions[:, 1].max() + 30.0, c[2] + 600.0])
    cam = Camera("over", eye=eye, target=np.array([c[0], c[1], c[2] - 2000.0]), fov_y_deg=50)
    rs = RenderSettings(msaa=1, shadow_map_size=256, lod=None, aerial=True, ground_detail=True)
    off = frame.render(baked, cam, W, H, rs)
    lv_off = frame.level_image()
    on = frame.render(baked, cam, W, H, rs.with_(skirt=True))
    lv_on = frame.level_image()
    terrain = lv_off == 254
    assert terrain.mean() > 0.3
    np.testing.assert_array_equal(on[terrain], off[terrain])
    np.testing.assert_array_equal(lv_on[terrain], lv_off[terrain])
    # and where the terrain ended the skirt (or the plane) took the sky's place
    gained = (lv_off == 255) & (lv_on == 254)
    assert gained.sum() > 0.02 * W * H


def test_horizon_plane_matches_the_skirt_far_away(frame):
    """Where the skirt geometry ends (the camera's far plane) the horizon plane takes over
    with the same radiance: no visible seam. Without air both are the open ground's
    rho/pi (E_sun sin(e) + pi L) exactly; with air the step across the seam lies between
    its neighbours' (the air's own gradient towards the horizon)."""
    sky = _constant_sky(0.3, sun_elevation=20.0)
    baked = _baked(ground_plane(30.0, cells=16, albedo=np.full(3, RHO, np.float32)), sky)
    cam = _low_camera(height=20.0, pitch_deg=-3.0, fov=20.0, far=1500.0)
    rs = RenderSettings(msaa=1, shadow_map_size=256, lod=None, skirt=True)
    col = W // 2
    lum_w = np.array([0.2126, 0.7152, 0.0722])

    vacuum = frame.render(baked, cam, W, H, rs)
    row = _horizon_row(cam)
    below = vacuum[int(np.ceil(row + 1.5)) :]
    expected = RHO / np.pi * (3.0 * np.sin(np.radians(20.0)) + np.pi * 0.3)
    np.testing.assert_allclose(below, expected, rtol=0.02)

    img = frame.render(baked, cam, W, H, rs.with_(aerial=True))
    lv = frame.level_image()
    rows = np.where(np.diff((lv[:, col] == 254).astype(int)) != 0)[0]
    seam = rows[rows > row]
    assert seam.size >= 1  # plane above (farther), skirt below (nearer) the seam
    r = int(seam[0])
    assert lv[r, col] == 255 and lv[r + 1, col] == 254
    lum = img[:, col] @ lum_w
    step = lum[r] / lum[r + 1]
    above, after = lum[r - 1] / lum[r], lum[r + 1] / lum[r + 2]
    assert min(above, after) * 0.98 < step < max(above, after) * 1.02, lum[r - 2 : r + 4]


def test_grey_ground_material_under_a_constant_sky_is_rho_l_to_the_horizon(gl_ctx, monkeypatch):
    """Issue 14's pin through the whole frame: the ground material on (every class layer a
    constant grey, flat normals), a constant sky of radiance L, no sun: terrain, skirt and
    horizon plane all reflect rho L (the material's blend keeps a constant; E = pi L)."""
    import lumifolia.ground as ground
    from lumifolia.ground.classes import GROUND_CLASSES
    from lumifolia.ground.textures import GroundTextures

    def grey(size=256, seed=0):
        n = 16
        nrm = np.zeros((4, n, n, 3), np.float32)
        nrm[..., 2] = 1.0
        return GroundTextures(
            np.full((4, n, n, 3), RHO, np.float32), nrm, np.full((4, 3), RHO), GROUND_CLASSES
        )

    monkeypatch.setattr(ground, "ground_textures", grey)
    r = FrameRenderer(gl_ctx)  # a fresh one: the ground textures are uploaded on first use
    try:
        sky = _constant_sky()
        baked = _baked(ground_plane(30.0, cells=16, albedo=np.full(3, RHO, np.float32)), sky)
        cam = _low_camera(pitch_deg=-8.0)
        rs = RenderSettings(msaa=1, shadow_map_size=256, lod=None, ground_detail=True, skirt=True)
        img = r.render(baked, cam, W, H, rs)
        below = img[int(np.ceil(_horizon_row(cam) + 1.5)) :]
        np.testing.assert_allclose(below, RHO * SKY_L, rtol=0.01)
    finally:
        r.release()
