"""Ground materials (lumifolia.ground + shaders/ground_material.glsl): albedos, tiling, weights."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
from tests.look.glsl_eval import evaluate

from lumifolia.errors import LumifoliaError
from lumifolia.ground import (
    GROUND_CLASSES,
    ground_textures,
    hex_tile,
    weights_from_landcover,
    weights_from_slope,
)
from lumifolia.ground.classes import CLASS_INDEX, luminance
from lumifolia.ground.tiling import sample_bilinear
from lumifolia.terrain import load_terrain, slope_degrees

# Measured broadband albedo (Oke 1987, Boundary Layer Climates, Table 1.1; the brief's bands)
EXPECTED = {
    "grass": (0.16, 0.26),
    "soil": (0.15, 0.25),
    "rock": (0.25, 0.35),
    "forest_floor": (0.10, 0.15),
}


@pytest.fixture(scope="module")
def tex():
    return ground_textures(128, seed=0)


def test_each_class_mean_albedo_is_the_measured_one(tex):
    for k, c in enumerate(GROUND_CLASSES):
        lo, hi = EXPECTED[c.name]
        mean = tex.albedo[k].reshape(-1, 3).astype(np.float64).mean(0)
        np.testing.assert_allclose(mean, c.mean_albedo, rtol=1e-5)  # exact by construction
        assert lo <= luminance(mean) <= hi, (c.name, luminance(mean))
        assert tex.albedo[k].min() > 0.0
    g = np.asarray(GROUND_CLASSES[CLASS_INDEX["grass"]].mean_albedo)
    assert g[1] > g[0] > g[2] and abs(luminance(g) - 0.2) < 0.01  # green-weighted ≈ 0.2
    for name in ("soil", "forest_floor"):
        s = GROUND_CLASSES[CLASS_INDEX[name]].mean_albedo
        assert s[0] > s[1] > s[2]  # red-brown


def test_textures_vary_tile_seamlessly_and_are_seeded(tex):
    for k, c in enumerate(GROUND_CLASSES):
        y = luminance(tex.albedo[k])
        assert 0.5 * c.variation < y.std() / y.mean() < 1.5 * c.variation
        # the step across the wrap-around seam is like any other neighbour step
        inner = np.abs(np.diff(y, axis=1)).mean()
        seam = np.abs(y[:, 0] - y[:, -1]).mean()
        assert seam < 1.3 * inner
        inner_v = np.abs(np.diff(y, axis=0)).mean()
        assert np.abs(y[0] - y[-1]).mean() < 1.3 * inner_v
    again = ground_textures(128, seed=0)
    np.testing.assert_array_equal(again.albedo, tex.albedo)
    other = ground_textures(128, seed=1)
    assert np.abs(other.albedo - tex.albedo).mean() > 0.01


def test_normal_maps_are_unit_and_follow_the_relief(tex):
    for k in range(len(GROUND_CLASSES)):
        n = tex.normal[k].astype(np.float64)
        np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
        assert n[..., 2].min() > 0.5  # relief, not cliffs
        np.testing.assert_allclose(n[..., :2].mean(axis=(0, 1)), 0.0, atol=1e-3)  # periodic


def test_normal_from_a_known_slope():
    from lumifolia.ground.textures import normal_from_height

    n = 64
    h = np.tile(np.sin(2 * np.pi * np.arange(n) / n), (n, 1)) * 0.1  # varies along u
    nrm = normal_from_height(h, texel_m=1.0 / n)
    slope = 0.1 * 2 * np.pi * np.cos(2 * np.pi * np.arange(n) / n)  # dh/du, analytic
    central = np.sin(2 * np.pi / n) / (2 * np.pi / n)  # central difference of a sine
    np.testing.assert_allclose(-nrm[0, :, 0] / nrm[0, :, 2], slope * central, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(nrm[..., 1], 0.0, atol=1e-12)


def _grid(tiles: float, per_tile: int) -> np.ndarray:
    u = (np.arange(int(tiles * per_tile)) + 0.5) / per_tile
    return np.stack(np.meshgrid(u, u), -1)


def test_tiled_mean_over_a_large_area_is_the_texture_mean(tex):
    # 30 × 30 tiles, sparse sampling (the mean needs area, not resolution)
    uv = _grid(30.0, 16)
    for k in range(len(GROUND_CLASSES)):
        out = hex_tile(tex.albedo[k], uv, tex.mean[k], seed=k)
        got = out.reshape(-1, 3).mean(0)
        np.testing.assert_allclose(got, tex.mean[k], rtol=0.01)


def _autocorrelation_at(img: np.ndarray, lag: int) -> float:
    """Normalised autocorrelation of img (periodic FFT estimate) at (lag, 0) and (0, lag)."""
    z = img - img.mean()
    f = np.fft.fft2(z)
    ac = np.fft.ifft2(f * np.conj(f)).real / ac_norm(z)
    return float(max(ac[0, lag], ac[lag, 0]))


def ac_norm(z: np.ndarray) -> float:
    return float((z * z).sum())


def test_no_period_at_ten_tiles(tex):
    # 10 × 10 tiles at 32 px per tile: a plain repeat correlates 1.0 with itself one tile
    # over; the stochastic tiling must not (measured ≈ 0.0–0.1 at lags of 1 and 2 tiles).
    per = 32
    uv = _grid(10.0, per)
    k = CLASS_INDEX["grass"]
    y_tiled = luminance(hex_tile(tex.albedo[k], uv, tex.mean[k], seed=k))
    y_plain = luminance(sample_bilinear(tex.albedo[k], uv))
    assert _autocorrelation_at(y_plain, per) > 0.99
    for lag in (per, 2 * per, 5 * per):
        assert abs(_autocorrelation_at(y_tiled, lag)) < 0.15, lag
    # ... and keeps the texture's contrast (the variance-preserving blend): within 15 %
    assert 0.85 < y_tiled.std() / luminance(tex.albedo[k]).std() < 1.15


def test_glsl_tiling_equals_numpy(gl_ctx, tex):
    n = tex.albedo.shape[1]
    layers = len(GROUND_CLASSES)
    arr = gl_ctx.texture_array(
        (n, n, layers),
        4,
        np.concatenate([tex.albedo, np.ones(tex.albedo.shape[:3] + (1,), np.float32)], -1)
        .astype(np.float32)
        .tobytes(),
        dtype="f4",
    )
    arr.filter = (moderngl.LINEAR, moderngl.LINEAR)
    arr.repeat_x = arr.repeat_y = True
    rng = np.random.default_rng(4)
    m = 2048
    uv = rng.uniform(-20.0, 20.0, (m, 2))
    k = rng.integers(0, layers, m)
    inp = np.concatenate([uv, k[:, None], np.zeros((m, 1))], 1)
    means = ", ".join(f"vec3({a:.9g}, {b:.9g}, {c:.9g})" for a, b, c in tex.mean)
    prelude = f"uniform sampler2DArray u_tex;\nconst vec3 MEANS[4] = vec3[4]({means});"
    got = evaluate(
        gl_ctx,
        ["ground_material.glsl"],
        "vec4(ground_tile_sample(u_tex, in0.z, in0.xy, MEANS[int(in0.z)], 1.0, uint(in0.z)), 1.0)",
        [inp],
        textures={"u_tex": arr},
        prelude=prelude,
    )[:, :3]
    want = np.stack(
        [
            hex_tile(tex.albedo[j], uv[i : i + 1], tex.mean[j], seed=int(j))[0]
            for i, j in enumerate(k)
        ]
    )
    err = np.abs(got - want)
    # GL filters with 8 fractional bits: ≤ 1/256 of a neighbour difference; a texel near a
    # grid edge may land one cell over in float32 (weight ≈ 0 there): allow 0.5 % of points
    assert np.quantile(err.max(1), 0.995) < 2e-3
    assert np.median(err) < 2e-4
    arr.release()


def test_weights_from_slope_and_height():
    s = np.array([0.0, 10.0, 23.0, 35.0, 60.0])
    w = weights_from_slope(s)
    np.testing.assert_allclose(w.sum(-1), 1.0)
    assert np.all(w >= 0)
    assert w[0, CLASS_INDEX["grass"]] == 1.0 and w[-1, CLASS_INDEX["rock"]] == 1.0
    assert w[2, CLASS_INDEX["soil"]] > 0.3
    assert np.all(np.diff(w[:, CLASS_INDEX["rock"]]) >= 0)
    wh = weights_from_slope(np.zeros(3), np.array([0.0, 500.0, 900.0]), rock_height=(400, 800))
    assert wh[0, CLASS_INDEX["rock"]] == 0 and wh[2, CLASS_INDEX["rock"]] == 1.0


def test_weights_on_the_real_dem(shared_data):
    # Heidelberg DEM (25 m): the Neckar valley floor and the Odenwald's slopes (median 7°,
    # 99th percentile 35°): mostly grass, soil on the steeper sides, rock on the steepest.
    t = load_terrain(shared_data / "terrain" / "dem_hd.tif")
    p = t.positions
    s = slope_degrees(t, p[:, 0], p[:, 2])
    w = weights_from_slope(s)
    np.testing.assert_allclose(w.sum(-1), 1.0)
    assert 0.7 < w[:, CLASS_INDEX["grass"]].mean() < 0.97
    assert 0.001 < w[:, CLASS_INDEX["rock"]].mean() < 0.05
    np.testing.assert_allclose(w[s > 42.0, CLASS_INDEX["rock"]], 1.0)
    np.testing.assert_allclose(w[s < 18.0, CLASS_INDEX["grass"]], 1.0)


def test_weights_from_landcover_codes():
    codes = np.full((20, 20), 30)
    codes[:, 10:] = 10  # tree cover on the right half
    w = weights_from_landcover(codes)
    np.testing.assert_allclose(w.sum(-1), 1.0)
    assert w[5, 2, CLASS_INDEX["grass"]] == 1.0 and w[5, 17, CLASS_INDEX["forest_floor"]] == 1.0
    edge = w[5, 9:11]
    assert 0.0 < edge[0, CLASS_INDEX["forest_floor"]] < 1.0  # softened border
    with pytest.raises(LumifoliaError, match="class codes"):
        weights_from_landcover(np.array([[30, 12]]))


def test_grey_material_under_a_constant_sky_is_rho_times_l(gl_ctx):
    # Issue 14's pin: a grey ground of albedo ρ under a constant sky L reflects ρ·L. Every
    # layer constant ρ, flat normal maps: the tiled, blended albedo must be ρ for any weights
    # (the blend keeps the mean and a constant has no deviation), the normal N itself; then
    # Lambert under the constant sky's irradiance E = π·L gives ρ/π·E = ρ·L.
    rho, radiance = 0.23, np.array([1.7, 2.1, 2.9])
    n = 16
    alb = np.full((4, n, n, 4), rho, np.float32)
    nrm = np.zeros((4, n, n, 4), np.float32)
    nrm[..., 2] = 1.0
    ta = gl_ctx.texture_array((n, n, 4), 4, alb.tobytes(), dtype="f4")
    tn = gl_ctx.texture_array((n, n, 4), 4, nrm.tobytes(), dtype="f4")
    for t in (ta, tn):
        t.filter = (moderngl.LINEAR, moderngl.LINEAR)
    rng = np.random.default_rng(9)
    m = 512
    w = rng.random((m, 4)) * (rng.random((m, 4)) > 0.3)
    w[w.sum(1) == 0, 0] = 1.0
    w /= w.sum(1, keepdims=True)
    xz = rng.uniform(-500, 500, (m, 2))
    in0 = np.concatenate([xz, np.zeros((m, 2))], 1)
    prelude = (
        "uniform sampler2DArray u_a; uniform sampler2DArray u_n;\n"
        "const vec3 MEANS[4] = vec3[4](vec3(0.23), vec3(0.23), vec3(0.23), vec3(0.23));\n"
        "const float TILES[4] = float[4](1.5, 2.0, 4.0, 2.5);\n"
        f"const vec3 L_SKY = vec3({radiance[0]}, {radiance[1]}, {radiance[2]});"
    )
    expr = (
        "vec4(ground_albedo(u_a, MEANS, TILES, in0.xy, in1) / 3.14159265 * (3.14159265 * L_SKY)"
        " * max(dot(ground_normal(u_n, TILES, in0.xy, in1, vec3(0, 1, 0), vec3(1, 0, 0),"
        " vec3(0, 0, 1)), vec3(0, 1, 0)), 0.0), 1.0)"
    )
    got = evaluate(
        gl_ctx,
        ["ground_material.glsl"],
        expr,
        [in0, w],
        textures={"u_a": ta, "u_n": tn},
        prelude=prelude,
    )[:, :3]
    np.testing.assert_allclose(got, np.broadcast_to(rho * radiance, got.shape), rtol=1e-5)
    ta.release()
    tn.release()


def test_ground_surface_equals_the_separate_functions(gl_ctx, tex):
    n = tex.albedo.shape[1]
    pad = np.ones(tex.albedo.shape[:3] + (1,), np.float32)
    arrays = []
    for maps in (tex.albedo, tex.normal):
        a = gl_ctx.texture_array(
            (n, n, 4), 4, np.concatenate([maps, pad], -1).astype(np.float32).tobytes(), dtype="f4"
        )
        a.filter = (moderngl.LINEAR, moderngl.LINEAR)
        arrays.append(a)
    rng = np.random.default_rng(11)
    m = 1024
    w = rng.random((m, 4)) * (rng.random((m, 4)) > 0.4)
    w[w.sum(1) == 0, 2] = 1.0
    w /= w.sum(1, keepdims=True)
    in0 = np.concatenate([rng.uniform(-300, 300, (m, 2)), np.zeros((m, 2))], 1)
    means = ", ".join(f"vec3({a:.9g}, {b:.9g}, {c:.9g})" for a, b, c in tex.mean)
    prelude = (
        "uniform sampler2DArray u_a; uniform sampler2DArray u_n;\n"
        f"const vec3 MEANS[4] = vec3[4]({means});\n"
        "const float TILES[4] = float[4](1.5, 2.0, 4.0, 2.5);\n"
        "vec3 both(vec2 xz, vec4 w, bool want_normal) {\n"
        "    vec3 a, nn;\n"
        "    ground_surface(u_a, u_n, MEANS, TILES, xz, w, vec3(0, 1, 0), vec3(1, 0, 0),"
        " vec3(0, 0, 1), a, nn);\n"
        "    return want_normal ? nn : a;\n}"
    )
    textures = {"u_a": arrays[0], "u_n": arrays[1]}

    def run(expr: str) -> np.ndarray:
        return evaluate(
            gl_ctx,
            ["ground_material.glsl"],
            f"vec4({expr}, 1.0)",
            [in0, w],
            textures=textures,
            prelude=prelude,
        )[:, :3]

    a_sep = run("ground_albedo(u_a, MEANS, TILES, in0.xy, in1)")
    n_sep = run(
        "ground_normal(u_n, TILES, in0.xy, in1, vec3(0, 1, 0), vec3(1, 0, 0), vec3(0, 0, 1))"
    )
    np.testing.assert_allclose(run("both(in0.xy, in1, false)"), a_sep, atol=1e-6)
    np.testing.assert_allclose(run("both(in0.xy, in1, true)"), n_sep, atol=1e-6)
    # and the blended albedo is the weighted sum of the per-class numpy tiling
    want = sum(
        w[:, k : k + 1]
        * np.maximum(hex_tile(tex.albedo[k], in0[:, :2] / t, tex.mean[k], seed=k), 0)
        for k, t in enumerate((1.5, 2.0, 4.0, 2.5))
    )
    assert np.quantile(np.abs(a_sep - want).max(1), 0.99) < 2e-3
    for a in arrays:
        a.release()


def _shift_correlation(img: np.ndarray, dx: int, dy: int) -> float:
    """Correlation of the image with itself moved by (dx, dy) pixels (overlap only)."""
    h, w = img.shape
    a = img[: h - dy, : w - dx]
    b = img[dy:, dx:]
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


@pytest.mark.parametrize("height", [60.0, 120.0])
def test_no_period_in_the_rendered_ground_at_distance(gl_ctx, height):
    """Issue 14: "no visible tiling at distance". The whole frame path (terrain program,
    mipmaps, the hex tiling): grass seen straight down from 60 and 120 m under a constant sky,
    8 and 4 pixels a 1.5 m tile. A plain repeat is periodic with the tile (correlation 1 one
    tile over); the rendered ground is not (measured |r| ≤ 0.011 at one and two tiles), though
    at 8 px a tile neighbouring pixels still correlate (0.38: the texture's structure survives
    the mipmaps)."""
    from lumifolia.baked import BakedScene, BakeSettings
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings
    from lumifolia.render.stage import ground_plane
    from lumifolia.scene.types import Camera, Scene
    from lumifolia.sky import skylight_from_image

    tile = GROUND_CLASSES[CLASS_INDEX["grass"]].tile_size_m
    assert tile == 1.5
    size, per = 192, int(round(8 * 60.0 / height))
    half_view = size * tile / per / 2.0  # metres from the centre to the frame's edge
    cam = Camera(
        "down",
        eye=np.array([0.3, height, 0.7]),
        target=np.array([0.3, 0.0, 0.7]),
        up=np.array([0.0, 0.0, -1.0]),
        fov_y_deg=float(2 * np.degrees(np.arctan(half_view / height))),
        near=1.0,
        far=2 * height,
    )
    sky = skylight_from_image(np.full((32, 64, 3), 0.3, np.float32), sh_order=3)
    scene = Scene("far-ground", sky, ground_plane(2 * half_view + 10, 8), [], {"down": cam})
    baked = BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {})
    r = FrameRenderer(gl_ctx)
    try:
        img = r.render(baked, cam, size, size, RenderSettings(msaa=1, lod=None, ground_detail=True))
    finally:
        r.release()
    y = img @ np.array([0.2126, 0.7152, 0.0722])
    assert y.std() / y.mean() > 0.02  # detail is there, not the flat mean
    near = _shift_correlation(y, 1, 0)
    periods = [_shift_correlation(y, k * per, 0) for k in (1, 2)]
    periods += [_shift_correlation(y, 0, k * per) for k in (1, 2)]
    print(
        f"{height} m: contrast {y.std() / y.mean():.3f}, 1 px {near:.3f}, "
        f"one and two tiles over {np.round(periods, 3)}"
    )
    if per >= 8:  # at 4 px a tile the hex grid's cells are about a pixel: no structure left
        assert near > 0.3
    assert max(abs(c) for c in periods) < 0.2
