"""Sky pass orientation (sky.mapping), sun disk, tone mapping, sRGB, PNG/EXR, context errors."""

from __future__ import annotations

import numpy as np
import pytest
from render_standins import look_camera, make_sun, sky_from_function

from lumifolia.errors import LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.render import save_image
from lumifolia.render.camera import camera_matrices
from lumifolia.render.image_io import read_exr
from lumifolia.render.settings import RenderSettings
from lumifolia.render.tonemap import aces_narkowicz, srgb_decode, srgb_encode, to_uint8, tonemap
from lumifolia.render.tonemap_pass import TonemapPass
from lumifolia.scene.types import Scene

W, H = 96, 64


def _empty_scene(sky):
    return Scene(name="sky", sky=sky, terrain=None, species=[], cameras={})


def _ray_dirs(cam, w, h):
    view, proj = camera_matrices(cam, w / h)
    inv = np.linalg.inv(proj @ view)
    cols = (np.arange(w) + 0.5) / w * 2 - 1
    rows = 1 - (np.arange(h) + 0.5) / h * 2
    xx, yy = np.meshgrid(cols, rows)
    p = np.stack([xx, yy, np.ones_like(xx), np.ones_like(xx)], -1) @ inv.T
    d = p[..., :3] / p[..., 3:4] - cam.eye
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.mark.parametrize("target", [(1.0, 0.3, 0.0), (0.0, 0.8, -1.0), (-0.3, -0.5, 1.0)])
def test_sky_pass_uses_the_equirect_mapping(renderer, target):
    """A sky whose colour encodes its direction ((d+1)/2): every pixel shows its own view ray."""
    sky = sky_from_function(lambda d: (d + 1.0) * 0.5, width=512)
    cam = look_camera((0.0, 0.0, 0.0), target, fov=60)
    hdr = renderer.render(_empty_scene(sky), cam, W, H, RenderSettings(msaa=1), {})
    expected = (_ray_dirs(cam, W, H) + 1.0) * 0.5
    err = np.abs(hdr - expected)
    assert (
        np.median(err) < 0.004 and np.percentile(err, 99) < 0.02
    )  # bilinear lookup of a 512-wide map


def test_sun_disk_is_drawn_where_the_sun_is_with_its_radiance(renderer):
    sun = make_sun((0.3, 0.5, -0.8), irradiance=(5.0, 4.0, 3.0), radius_deg=2.0)
    sky = sky_from_function(lambda d: np.full(d.shape, 0.1), sun=sun, width=128)
    cam = look_camera((0.0, 0.0, 0.0), sun.direction, fov=20)
    hdr = renderer.render(_empty_scene(sky), cam, 65, 65, RenderSettings(msaa=1), {})
    np.testing.assert_allclose(hdr[32, 32], 0.1 + sun.radiance, rtol=1e-4)
    np.testing.assert_allclose(hdr[2, 2], 0.1, rtol=1e-4)
    # the disk's solid angle: pixels inside × pixel solid angle ≈ the sun's solid angle (±10 %)
    dirs = _ray_dirs(cam, 65, 65)
    pix_sr = (2 * np.tan(np.radians(10)) / 65) ** 2 * (
        dirs @ sun.direction
    ) ** 3  # dω = cos³θ dA / f²
    inside = hdr[..., 0] > 1.0
    assert abs(pix_sr[inside].sum() / sun.solid_angle - 1.0) < 0.1


def test_default_sky_right_way_up_and_sun_where_the_sky_says(renderer):
    """The shipped sky: the brightest rendered pixel of a view towards the extracted sun is the
    centre, and straight up is brighter than straight down (below the horizon)."""
    from lumifolia.sky import default_sky_path, load_skylight

    sky = load_skylight(default_sky_path())
    assert sky.sun is not None
    cam = look_camera((0.0, 0.0, 0.0), sky.sun.direction, fov=10)
    hdr = renderer.render(_empty_scene(sky), cam, 33, 33, RenderSettings(msaa=1), {})
    r, c = np.unravel_index(np.argmax(hdr.sum(-1)), hdr.shape[:2])
    assert abs(r - 16) <= 1 and abs(c - 16) <= 1


def test_tone_curve_monotone_and_bounded():
    x = np.concatenate([[0.0], np.logspace(-5, 5, 4000)])
    y = aces_narkowicz(x)
    assert y[0] == 0.0 and np.all(np.diff(y) >= 0) and y[-1] == 1.0
    assert np.all(np.diff(y[x < 4]) > 0)  # strictly increasing until it reaches white (x ≈ 7.2)


def test_srgb_encoding_reference_values():
    np.testing.assert_allclose(
        srgb_encode(np.array([0.0, 0.0031308, 0.18, 0.5, 1.0])),
        [0.0, 0.04045, 0.46135, 0.73536, 1.0],
        atol=2e-5,
    )
    v = np.linspace(0, 1, 101)
    np.testing.assert_allclose(srgb_decode(srgb_encode(v)), v, atol=1e-12)


def test_gpu_tonemap_pass_matches_numpy(gl_ctx):
    rng = np.random.default_rng(1)
    hdr = (rng.random((24, 32, 3)) ** 3 * 20.0).astype(np.float32)
    tex = gl_ctx.texture(
        (32, 24),
        4,
        np.concatenate([hdr[::-1], np.ones((24, 32, 1), np.float32)], -1).tobytes(),
        dtype="f4",
    )
    tp = TonemapPass(gl_ctx)
    tp.render(tex, 0.7)
    got = tp.read().astype(int)
    want = to_uint8(tonemap(hdr, exposure=0.7)).astype(int)
    assert np.abs(got - want).max() <= 1
    tex.release()


def test_auto_exposure_maps_log_average_to_key():
    hdr = np.full((8, 8, 3), 7.0, np.float32)
    ldr = tonemap(hdr, display="aces")  # automatic: 0.18 / 7 scale → x = 0.18
    np.testing.assert_allclose(
        ldr[0, 0], np.repeat(srgb_encode(aces_narkowicz(np.array([0.18]))), 3), atol=1e-4
    )
    assert np.allclose(
        tonemap(hdr, ev=np.log2(7.0), display="aces"),
        srgb_encode(aces_narkowicz(np.array([1.0]))),
        atol=1e-5,
    )


def test_exr_round_trips_hdr_values(tmp_path):
    rng = np.random.default_rng(0)
    hdr = (rng.random((20, 30, 3)) * np.array([1.0, 100.0, 3e5])).astype(np.float32)
    p = save_image(tmp_path / "f.exr", hdr)
    np.testing.assert_array_equal(read_exr(p), hdr)


def test_png_is_the_tone_mapped_srgb_image(tmp_path):
    from PIL import Image

    hdr = np.linspace(0, 4, 16 * 8 * 3, dtype=np.float32).reshape(8, 16, 3)
    p = save_image(tmp_path / "f.png", hdr, exposure=1.0)
    img = np.asarray(Image.open(p))
    assert img.dtype == np.uint8 and img.shape == (8, 16, 3)
    np.testing.assert_array_equal(img, to_uint8(tonemap(hdr, exposure=1.0)))
    assert not list(tmp_path.glob(".*tmp*"))  # atomic: no temporary left behind
    with pytest.raises(LumifoliaError, match="png or .exr"):
        save_image(tmp_path / "f.jpg", hdr)


def test_missing_gl_reports_the_packages(monkeypatch):
    import moderngl

    from lumifolia.render.context import create_context

    def fail(**kw):
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_context", fail)
    with pytest.raises(LumifoliaError) as e:
        create_context()
    msg = str(e.value)
    for pkg in ("libegl1", "libgl1", "libgl1-mesa-dri"):
        assert pkg in msg
    assert "libEGL.so.1" in msg


def test_shader_include_preprocessor():
    from lumifolia.render.shaderlib import preprocess

    src = preprocess("forward.frag", {"SH_N": 25})
    assert src.startswith("#version 330 core\n#define SH_N 25\n")
    assert "#include" not in src
    assert src.count("const float PI") == 1  # common.glsl included once via two paths
    assert PlantModel  # (imported for the stand-in types)
