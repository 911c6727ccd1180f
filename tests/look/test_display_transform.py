"""Display transforms (render/tonemap.py + shaders/tonemap_curve.glsl): greys, order, hue, GPU."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from tests.look.glsl_eval import evaluate

from lumifolia.errors import LumifoliaError
from lumifolia.render.tonemap_pass import TonemapPass
from lumifolia.sky import default_sky_path, load_hdr

T = importlib.import_module("lumifolia.render.tonemap")  # the package re-exports tonemap()

ALL = T.DISPLAY_TRANSFORMS

# Oklab (Ottosson 2020, published matrices): the hue angle of a colour whose hue is judged
# the same at every lightness far better than CIELAB's is in the blues (CIELAB bends blue
# towards purple). Written out because no installed library has it (six lines).
_M1 = np.array(
    [
        [0.4122214708, 0.5363325363, 0.0514459929],
        [0.2119034982, 0.6806995451, 0.1073969566],
        [0.0883024619, 0.2817188376, 0.6299787005],
    ]
)
_M2 = np.array(
    [
        [0.2104542553, 0.7936177850, -0.0040720468],
        [1.9779984951, -2.4285922050, 0.4505937099],
        [0.0259040371, 0.7827717662, -0.8086757660],
    ]
)


def oklab_hue(linear_rgb: np.ndarray) -> np.ndarray:
    lab = np.cbrt(np.asarray(linear_rgb, np.float64) @ _M1.T) @ _M2.T
    return np.degrees(np.arctan2(lab[..., 2], lab[..., 1]))


def hue_shift(display: str, colour, scales) -> np.ndarray:
    c = np.asarray(colour, np.float64)
    out = T.display_curve(np.asarray(scales)[:, None] * c, display)
    return (oklab_hue(out) - oklab_hue(c) + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("display", ALL)
def test_grey_ramp_stays_neutral_monotone_and_black_is_black(display):
    v = np.concatenate([[0.0], np.geomspace(1e-5, 1e3, 2000)])
    out = T.display_curve(np.repeat(v[:, None], 3, 1), display)
    assert np.abs(out - out[:, :1]).max() <= 1e-6  # R = G = B
    # monotone; AgX's published polynomial dips by 2.4e-7 just above black (its slope at 0 is
    # −0.17), 6e-5 of one 8-bit step: allowed, nothing more
    assert np.all(np.diff(out[:, 0]) >= -3e-7)
    assert out[0, 0] <= 1e-3  # black → black (AgX's log floor leaves 2.4e-4: < 1/2 of 1/255)
    # whites reach the top (AgX: 0.96 = sRGB 250/255, its sigmoid ends at 0.982), never beyond
    assert out[-1, 0] >= 0.95 and out.max() <= 1.0
    enc = T.tonemap(np.repeat(v[None, :, None], 3, 2), exposure=1.0, display=display)[0]
    assert np.abs(enc - enc[:, :1]).max() <= 1e-6


def test_middle_grey_lands_in_the_middle_of_the_display():
    # 0.18 scene grey: ACES fit 0.267, AgX 0.215 (Filament's published curve: sRGB ≈ 0.50),
    # PBR Neutral half a stop up: 0.18·√2 − F90 (0.04, the spec's toe) = 0.2146, AgX's grey.
    g = np.full((1, 3), 0.18)
    np.testing.assert_allclose(T.display_curve(g, "aces")[0, 0], 0.2669, atol=1e-3)
    np.testing.assert_allclose(T.display_curve(g, "agx")[0, 0], 0.2148, atol=1e-3)
    np.testing.assert_allclose(T.display_curve(g, "neutral")[0, 0], 0.18 * 2**0.5 - 0.04, atol=1e-9)
    np.testing.assert_allclose(T.pbr_neutral(g)[0, 0], 0.14, atol=1e-9)  # the spec's own
    assert abs(T.srgb_encode(T.display_curve(g, "agx"))[0, 0] - 0.5) < 0.02


def test_neutral_is_the_identity_below_compression_after_its_offset():
    # PBR Neutral spec: c_out = c − f for peak ≤ Ks; f = F90 = 0.04 once min(c) > 0.08.
    c = np.array([[0.1, 0.3, 0.7], [0.5, 0.2, 0.09]])
    np.testing.assert_allclose(T.pbr_neutral(c), c - 0.04, atol=1e-12)


# The sky's deep blue (kloofendal: linear b/r ≈ 7), a foliage green and bark, from dim to
# four stops over white. The old fit rotates the blue by up to 44° in Oklab (towards cyan);
# AgX keeps every case within 18°, PBR Neutral (as applied, half a stop up) within 12°.
CASES = {
    "sky_blue": [0.09, 0.22, 0.63],
    "deep_blue": [0.05, 0.15, 0.6],
    "leaf_green": [0.1, 0.35, 0.05],
    "bark": [0.2, 0.12, 0.07],
}
SCALES = np.geomspace(0.05, 16.0, 12)


@pytest.mark.parametrize("name", list(CASES))
def test_hue_is_kept_where_the_aces_fit_turns_it(name):
    agx = np.abs(hue_shift("agx", CASES[name], SCALES)).max()
    neutral = np.abs(hue_shift("neutral", CASES[name], SCALES)).max()
    aces = np.abs(hue_shift("aces", CASES[name], SCALES)).max()
    assert agx <= 18.0, agx
    assert neutral <= 12.0, neutral
    assert aces > 1.2 * max(agx, neutral) or aces > 12.0  # the old fit is worse every time
    if "blue" in name:
        assert aces >= 35.0  # the reported cyan shift, measured
        assert agx <= 0.45 * aces


def test_shipped_sky_blue_stays_blue_under_the_default():
    sky = load_hdr(default_sky_path())
    top = sky[: sky.shape[0] // 6].reshape(-1, 3)  # zenith band: the deep blue
    blue = top[top[:, 2] > 4.0 * top[:, 0]]
    assert blue.size > 0
    ldr_new = T.tonemap(blue[None], exposure=T.exposure_scale(sky))[0]
    ldr_old = T.tonemap(blue[None], exposure=T.exposure_scale(sky), display="aces")[0]
    h_in = np.median(oklab_hue(blue))
    h_new = np.median(oklab_hue(T.srgb_decode(ldr_new)))
    h_old = np.median(oklab_hue(T.srgb_decode(ldr_old)))
    assert abs(h_new - h_in) < 12.0 and abs(h_old - h_in) > abs(h_new - h_in)


def test_unknown_display_is_a_user_error():
    with pytest.raises(LumifoliaError, match="display transform"):
        T.tonemap(np.ones((2, 2, 3)), display="filmic")
    assert T.resolve_display(None) == T.DEFAULT_DISPLAY == "neutral"


@pytest.mark.parametrize("display", ALL)
def test_glsl_curve_equals_numpy(gl_ctx, display):
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            rng.random((1500, 3)) ** 3 * 30.0,
            np.repeat(np.geomspace(1e-4, 200, 300)[:, None], 3, 1),
            np.array(list(CASES.values()))[rng.integers(0, 4, 300)] * rng.random((300, 1)) * 20,
        ]
    )
    inp = np.concatenate([x, np.ones((len(x), 1))], 1).astype(np.float32)
    got = evaluate(
        gl_ctx,
        ["tonemap_curve.glsl"],
        "vec4(srgb_encode(display_curve(in0.rgb)), 1.0)",
        [inp],
        defines={"DISPLAY_TRANSFORM": T.DISPLAY_DEFINE[display]},
    )[:, :3]
    want = T.srgb_encode(T.display_curve(x.astype(np.float32), display))
    assert np.abs(got - want).max() <= 1.0 / 255.0


@pytest.mark.parametrize("display", [None, "agx", "aces"])
def test_tonemap_pass_equals_numpy_tonemap(gl_ctx, display):
    sky = load_hdr(default_sky_path())[::8, ::8].astype(np.float32)  # 64 × 128, real sky
    h, w, _ = sky.shape
    rgba = np.concatenate([sky[::-1], np.ones((h, w, 1), np.float32)], -1)
    tex = gl_ctx.texture((w, h), 4, rgba.tobytes(), dtype="f4")
    exposure = T.exposure_scale(sky)
    tp = TonemapPass(gl_ctx, display=display)
    tp.render(tex, exposure)
    got = tp.read().astype(int)
    want = T.to_uint8(T.tonemap(sky, exposure=exposure, display=display)).astype(int)
    assert np.abs(got - want).max() <= 1
    tex.release()
