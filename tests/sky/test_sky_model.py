"""Hosek–Wilkie sky (through Mitsuba's sunsky), twilight, and the captured-sky comparison.

Every number here is physics or measured data: the sun's place in the map, the sky's
symmetry, horizon brightening, an independent model (pvlib's Bird) for the magnitudes,
Preetham's model for the ordering, the published twilight fall-off, SH energy, and the
four captured skies.
"""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia import sh
from lumifolia.sky import (
    hosek,
    irradiance_on_planes,
    mapping,
    physical,
    physical_sky,
    physical_skylight,
    twilight,
)
from lumifolia.sky.measure import LUMINANCE_REC709, luminance
from lumifolia.sky.physical import _bird

W = 512


def _sun(az_deg: float, el_deg: float) -> np.ndarray:
    return mapping.direction_from_azimuth_elevation(np.radians(az_deg), np.radians(el_deg))


def _az_el_of_pixel(row: int, col: int, width: int) -> tuple[float, float]:
    d = mapping.pixel_directions(width, width // 2)[row, col]
    az, el = mapping.azimuth_elevation(d)
    return float(np.degrees(az)), float(np.degrees(el))


@pytest.mark.parametrize("az, el", [(70.0, 35.0), (200.0, 12.0), (310.0, 60.0)])
def test_orientation_brightest_pixel_is_the_requested_sun(az, el):
    """The frame change y-up → Mitsuba's z-up must not mirror or turn the sky: the map's
    brightest pixel is the sun (within one 0.7° pixel), and the brightest *sky* pixel lies
    in the sun's azimuth (the horizon under the sun, where Hosek–Wilkie is brightest)."""
    pix = 360.0 / W
    img = physical_sky(sun_elevation_deg=el, sun_azimuth_deg=az, width=W)
    lum = luminance(img)[: W // 4]
    a, e = _az_el_of_pixel(*np.unravel_index(np.argmax(lum), lum.shape), W)
    assert abs((a - az + 180) % 360 - 180) < pix and abs(e - el) < pix
    sky = luminance(physical_sky(sun_elevation_deg=el, sun_azimuth_deg=az, width=W, include_sun=0))
    a, e = _az_el_of_pixel(*np.unravel_index(np.argmax(sky[: W // 4]), (W // 4, W)), W)
    assert abs((a - az + 180) % 360 - 180) < pix and e < el


def test_sky_is_symmetric_about_the_suns_vertical_plane():
    sun = _sun(130.0, 25.0)
    rng = np.random.default_rng(4)
    d = rng.normal(size=(400, 3))
    d[:, 1] = np.abs(d[:, 1])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = np.cross([0.0, 1.0, 0.0], sun)
    n /= np.linalg.norm(n)
    mirrored = d - 2.0 * (d @ n)[:, None] * n
    a = hosek.sky_radiance(d, sun)
    b = hosek.sky_radiance(mirrored, sun)
    assert np.allclose(a, b, rtol=1e-4, atol=1e-6)  # Mitsuba evaluates in float32
    # and turning sun and directions together about the vertical changes nothing
    rot = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    assert np.allclose(hosek.sky_radiance(d @ rot.T, rot @ sun), a, rtol=1e-4, atol=1e-6)


def test_horizon_brightening():
    """Hosek–Wilkie's horizon is brighter than the zenith and the mid sky, 90° from the sun,
    for a high and a low sun (Preetham's horizon, at high sun, is not: its known weakness)."""
    for el in (60.0, 20.0):
        sun = _sun(0.0, el)
        dirs = np.array([_sun(90.0, 3.0), _sun(90.0, 45.0), [0.0, 1.0, 0.0]])
        lum = luminance(hosek.sky_radiance(dirs, sun))
        assert lum[0] > 1.5 * lum[1] and lum[0] > 1.5 * lum[2]
    p = physical.preetham_xyY(dirs, _sun(0.0, 60.0), 3.0)[:, 0]
    assert p[0] < 1.5 * p[2]


def test_magnitudes_against_bird():
    """Independent check of Mitsuba's numbers: pvlib's Bird clear-sky model (another model
    family). The one scale constant is pinned at 60° (0.5 %); elsewhere Hosek–Wilkie's sun is
    0–20 % above Bird's DNI and its sky 4–10 % below Bird's DHI (measured, 20°–60°)."""
    info = {}
    physical_sky(sun_elevation_deg=60.0, turbidity=3.0, width=64, details=info)
    assert np.isclose(info["dni"], info["bird_dni"], rtol=0.005)
    for el in (20.0, 30.0, 45.0):
        info = {}
        physical_sky(sun_elevation_deg=el, turbidity=3.0, width=128, details=info)
        assert 0.98 < info["dni"] / info["bird_dni"] < 1.22
        assert 0.88 < info["dhi"] / info["bird_dhi"] < 1.0
    # the scale constant is a plausible luminous efficacy of the solar beam (90–115 lm/W)
    efficacy = 683.0 * hosek.MITSUBA_CIE_Y_INTEGRAL / hosek.BROADBAND_PER_MITSUBA
    assert 90.0 < efficacy < 115.0


def test_ordering_agrees_with_preetham():
    """Where the two models must agree: near the sun brighter than 90° away at the same
    elevation; the zenith brighter for a higher sun; a blue zenith; a hazier sky brighter
    relative to its sun."""
    for model in ("hosek", "preetham"):
        zen = []
        for el in (10.0, 30.0, 60.0):
            img = physical_sky(
                sun_elevation_deg=el, sun_azimuth_deg=0.0, width=256, include_sun=False, model=model
            )
            zen.append(img[0].mean(axis=0))
            if el == 30.0:
                d = np.array([_sun(10.0, 30.0), _sun(90.0, 30.0)])
                r, c = mapping.direction_to_pixel(d, 256, 128)
                near, far = luminance(img[r, c])
                assert near > 1.5 * far
        zl = [float(LUMINANCE_REC709 @ z) for z in zen]
        assert zl[0] < zl[1] < zl[2]
        assert all(z[2] > z[1] > z[0] for z in zen[1:])
        ratios = []
        for t in (2.0, 6.0):
            info = {}
            physical_sky(sun_elevation_deg=40.0, turbidity=t, width=64, details=info, model=model)
            ratios.append(info["dhi"] / info["dni"])
        assert ratios[1] > 1.5 * ratios[0]


def test_sun_irradiance_quadrature():
    """The 12×48 midpoint rule over the limb-darkened disk agrees with 40 000 random
    points (Monte Carlo σ ≈ 0.05 %), and the disk's power does not depend on its radius."""
    sun = _sun(45.0, 30.0)
    e = hosek.sun_irradiance(sun, 3.0)
    rng = np.random.default_rng(0)
    r = np.radians(0.2666)
    cos_t = 1.0 - rng.random(40_000) * (1.0 - np.cos(r))
    phi = 2 * np.pi * rng.random(40_000)
    a = np.cross(sun, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(sun, a)
    sin_t = np.sqrt(1 - cos_t**2)
    d = cos_t[:, None] * sun + sin_t[:, None] * (
        np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
    )
    rad = hosek._evaluate(d, sun, 3.0, 0.2, 0.0, 1.0, 0.2666 * 1.0001)
    rad *= (1.0 - np.cos(np.radians(0.2666 * 1.0001))) / (1.0 - np.cos(r))
    mc = (rad * cos_t[:, None]).mean(axis=0) * 2 * np.pi * (1 - np.cos(r))
    assert np.allclose(e, mc, rtol=2e-3)
    assert np.allclose(hosek.sun_irradiance(sun, 3.0, radius_deg=0.5), e, rtol=5e-3)


ELS = [0.3, 0.1, 0.005, -0.005, -0.5, -1.0, -2.0, -3.0, -4.0, -5.0, -6.0]


def test_twilight_is_continuous_monotone_and_follows_the_published_fall_off():
    infos, imgs = [], []
    for el in ELS:
        info = {}
        imgs.append(
            physical_sky(sun_elevation_deg=el, sun_azimuth_deg=250.0, width=128, details=info)
        )
        infos.append(info)
    ghi = np.array([i["ghi"] for i in infos])
    assert np.all(np.diff(ghi) < 0)  # monotone darkening from day through −6°
    # continuity at sunset: 0.005° → −0.005° changes the horizontal irradiance < 0.6 % (the
    # published fall-off is steep, 0.38 decades per degree: 0.43 % over 0.005°)
    k = ELS.index(0.005)
    assert abs(ghi[k + 1] / ghi[k] - 1) < 0.006
    assert [i["regime"] for i in infos] == ["day"] * 3 + ["twilight"] * 8
    assert all(i["dni"] == 0.0 for i in infos[3:]) and all(i["dni"] > 0 for i in infos[:3])
    # no sun disk in twilight: the brightest sky pixel is a few times the median, not 10⁵
    lum = luminance(imgs[-1][:32])
    assert lum.max() < 50 * np.median(lum)
    # the fall-off from 0° to −6° is the AMS Glossary's: ≈ 490 lx → ≈ 2.65 lx
    assert np.isclose(ghi[-1] / ghi[k + 1], (2.65 / 490.0) / twilight.brightness(-0.005), rtol=0.02)
    assert np.isclose(twilight.brightness(-6.0), np.sqrt(3.5 * 2.0) / np.sqrt(585 * 410), rtol=1e-9)
    # blue shift: the zenith's blue-to-red ratio grows ≥ 3× from sunset to −6°
    br = [imgs[i][0].mean(axis=0) for i in (k, len(ELS) - 1)]
    assert (br[1][2] / br[1][0]) > 3.0 * (br[0][2] / br[0][0])


def test_night_is_dark_and_held_below_minus_18():
    e = {}
    for el in (-6.0, -12.0, -18.0, -40.0):
        info = {}
        physical_sky(sun_elevation_deg=el, width=64, details=info)
        e[el] = info
    assert e[-6.0]["regime"] == "twilight" and e[-12.0]["regime"] == "night"
    assert e[-6.0]["ghi"] > 100 * e[-12.0]["ghi"] > 0
    assert np.isclose(e[-12.0]["ghi"] / e[-6.0]["ghi"], 0.008 / 2.6458, rtol=0.01)
    assert np.isclose(e[-40.0]["ghi"], e[-18.0]["ghi"], rtol=1e-6)


@pytest.mark.parametrize("el", [30.0, -3.0])
def test_sh_projection_conserves_energy(el):
    """Residual sky's SH (order 5): irradiance on 60 random planes within a few % of the
    per-pixel integral, and sun + residual give the full map's irradiance; in twilight
    the SkyLight has no sun."""
    kw = dict(sun_elevation_deg=el, sun_azimuth_deg=100.0, width=W)
    sl = physical_skylight(sh_order=5, **kw)
    n = np.random.default_rng(3).normal(size=(60, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    exact = irradiance_on_planes(sl.residual, n)
    approx = sh.irradiance(sl.sh, n)
    rel = np.abs(approx / exact - 1)
    assert rel.max() < 0.05 and rel.mean() < 0.015
    # ∫ L dω = 2√π c₀₀ (the DC term holds the energy)
    h, w = sl.residual.shape[:2]
    total = (sl.residual * mapping.pixel_solid_angles(w, h)[..., None]).sum(axis=(0, 1))
    assert np.allclose(2 * np.sqrt(np.pi) * sl.sh[0], total, rtol=1e-3)
    if el < 0:
        assert sl.sun is None and sl.meta["physical"]["regime"] == "twilight"
    else:
        full = physical_sky(**kw)
        e_sun = np.maximum(n @ sl.sun.direction, 0)[:, None] * sl.sun.irradiance
        # the disk's pixels spread ±0.35° at 512 px, so planes that see it at a grazing angle
        # (|n·s| < 0.2: up to 1.3 %) differ; test_sky_physical pins 2e-3 at 1024 px
        keep = np.abs(n @ sl.sun.direction) > 0.2
        assert np.allclose((exact + e_sun)[keep], irradiance_on_planes(full, n[keep]), rtol=0.01)


def test_captured_clear_sky_has_the_horizon_brightening_hosek_reproduces(real_skies):
    """rustig_koppie (clear, sun 28°): its zenith-angle profile rises ≥ 4× from the zenith to
    the horizon; Hosek–Wilkie's does too (≥ 4×), Preetham's by < 2× (measured 5.4×, 5.8×,
    1.5×). Both models' shapes are within RMS ln 0.5 of it at T = 3 (0.38 / 0.40)."""
    from lumifolia.sky.model_compare import compare_sky

    r = compare_sky(real_skies["rustig_koppie_puresky_1k.hdr"], width=256)
    assert abs(r["sun_elevation_deg"] - 28.3) < 1.0

    def rise(p):
        z = p["vs_zenith"]
        return z[-1] / z[0]

    assert rise(r["captured"]) > 4 and rise(r["hosek"]) > 4 and rise(r["preetham"]) < 2
    assert r["hosek_rms_vs_zenith"] < 0.5 and r["preetham_rms_vs_zenith"] < 0.5
    # near the sun the captured sky and both models fall with γ (aureole), up to 60°
    for key in ("captured", "hosek", "preetham"):
        g = r[key]["vs_sun"][:25]  # γ = 5°…53°
        assert g[0] > 2 * g[-1]


def test_bird_is_zero_at_the_horizon_hence_hosek_for_twilight():
    """Why twilight starts from Hosek–Wilkie's horizon sky and not Bird: Bird's DHI is 0 at
    a horizon sun (and negative just above), so a Bird-scaled sky would go black before
    sunset. Hosek–Wilkie's horizontal sky irradiance there is ≈ 21 W/m² in our units."""
    assert _bird(90.0, 3.0, 101325.0, 0.2)["dhi"] <= 0.0
    info = {}
    physical_sky(sun_elevation_deg=0.05, width=128, details=info)
    assert 10.0 < info["dhi"] < 40.0


def test_batched_evaluation_equals_mitsubas_scalar_variant_and_restores_the_variant():
    """Our batched llvm evaluation (frame change, -wi, unit scale) against Mitsuba's own
    scalar_rgb sunsky, one direction at a time, built independently here in its z-up frame;
    and the caller's variant is active again afterwards."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    sun = _sun(215.0, 33.0)
    dirs = np.array([_sun(215.0, 50.0), _sun(30.0, 10.0), _sun(300.0, 70.0), [0.0, 1.0, 0.0]])
    ours = hosek.sky_radiance(dirs, sun, 4.0, 0.3)
    assert mi.variant() == "scalar_rgb"
    # z-up by hand: east (+x) stays x, north (−z ours) becomes +y, up becomes +z
    zup = lambda d: [float(d[0]), float(-d[2]), float(d[1])]  # noqa: E731
    em = mi.load_dict(
        {"type": "sunsky", "sun_direction": zup(sun), "turbidity": 4.0, "albedo": 0.3}
    )
    for d, o in zip(dirs, ours, strict=True):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*(-np.asarray(zup(d))))
        ref = np.array(em.eval(si)) * hosek.BROADBAND_PER_MITSUBA
        assert np.allclose(o, ref, rtol=1e-4)


def test_mitsuba_warnings_stay_off_stdout(capfd):
    """Mitsuba's logger writes warnings to stdout; during our evaluation it is held at Error
    (a --json command must print only its JSON), and restored after."""
    import mitsuba as mi

    hosek.sky_radiance(np.array([[0.0, 1.0, 0.0]]), _sun(0.0, 20.0))
    level = mi.logger().log_level()
    with hosek._llvm_variant() as m:
        m.load_dict({"type": "sunsky", "sun_direction": [0.0, 0.5, -0.5]})  # "below horizon"
    assert capfd.readouterr().out == ""
    assert mi.logger().log_level() == level


def test_comparison_command_reproduces_the_documented_table(tmp_path, sky_dir, capsys):
    """`python -m lumifolia.sky.model_compare --json` on rustig_koppie: one JSON object on
    stdout, the figures written as real PNGs, and the RMS numbers of docs/sky.md's table
    (0.44 / 0.39 Hosek, 0.49 / 0.40 Preetham at T = 3; best T 6 and 2)."""
    import imageio.v3 as iio

    from lumifolia.sky import model_compare

    skies = tmp_path / "skies"
    skies.mkdir()
    (skies / "rustig_koppie_puresky_1k.hdr").symlink_to(sky_dir / "rustig_koppie_puresky_1k.hdr")
    out = tmp_path / "fig"
    argv = ["--skies", str(skies), "--out", str(out), "--scan", "2,3,6", "--json"]
    assert model_compare.main(argv) == 0
    text = capsys.readouterr().out
    assert text.count("\n") == 1
    import json

    row = json.loads(text)["rustig_koppie_puresky"]
    expect = {
        "hosek_rms_vs_sun": 0.44,
        "hosek_rms_vs_zenith": 0.39,
        "preetham_rms_vs_sun": 0.49,
        "preetham_rms_vs_zenith": 0.40,
    }
    for k, v in expect.items():
        assert abs(row[k] - v) < 0.01, k
    assert row["hosek_best_turbidity"] == 6.0 and row["preetham_best_turbidity"] == 2.0
    assert row["hosek_best_rms_vs_zenith"] < row["hosek_rms_vs_zenith"]
    for name in ("sky_model_rustig_koppie_puresky.png", "sky_twilight.png"):
        img = iio.imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 700
        assert img[..., :3].std() > 10  # drawn, not blank


def test_rgb_photometry_matches_mitsubas_spectral_model():
    """Our lux scale (683 · 106.857 × Mitsuba's RGB luminance) against the spectral variant
    of the same emitter integrated against CIE ȳ (10 nm steps): within 2 % at 60° and at a
    horizon sun (measured 0.7 % and 1.3 %). So the bright horizon sky (≈ 2500 lx at 0.2°)
    is Hosek–Wilkie's own, not a unit slip."""
    import drjit as dr
    import mitsuba as mi

    from lumifolia.sky.measure import pixel_geometry

    w = 64
    dirs, omega = pixel_geometry(w, w // 2)
    d = dirs[: w // 4].reshape(-1, 3)
    cosw = np.maximum(d[:, 1], 0) * np.repeat(omega[: w // 4, 0], w)
    lux_per_unit = 683.0 * hosek.MITSUBA_CIE_Y_INTEGRAL / hosek.BROADBAND_PER_MITSUBA
    lams = np.arange(365.0, 845.0, 10.0)  # 48 wavelengths, 4 per evaluation

    for el in (60.0, 0.2):
        sun = _sun(40.0, el)
        e_rgb = float((luminance(hosek.sky_radiance(d, sun)) * cosw).sum()) * lux_per_unit
        before = mi.variant()
        mi.set_variant("llvm_ad_spectral")
        try:
            s = hosek._TO_ZUP @ sun
            em = mi.load_dict(
                {"type": "sunsky", "sun_direction": [float(v) for v in s], "sun_scale": 0.0}
                | {"turbidity": 3.0, "albedo": 0.2}
            )
            dz = d @ hosek._TO_ZUP.T
            e_spec = 0.0
            for group in lams.reshape(-1, 4):  # a spectral sample carries 4 wavelengths
                si = dr.zeros(mi.SurfaceInteraction3f, dz.shape[0])
                si.wi = mi.Vector3f(-dz[:, 0], -dz[:, 1], -dz[:, 2])
                si.wavelengths = mi.Spectrum(*(float(v) for v in group))
                radiance = np.asarray(em.eval(si))  # (4, n)
                ybar = np.array(
                    [np.asarray(mi.cie1931_y(mi.Float(float(v)))).ravel()[0] for v in group]
                )
                e_spec += float(((radiance * cosw).sum(axis=1) * ybar).sum()) * 10.0
            e_spec *= 683.0
        finally:  # leave an RGB variant active for whoever runs next in this process
            mi.set_variant(before or "llvm_ad_rgb")
        assert np.isclose(e_rgb, e_spec, rtol=0.02), (el, e_rgb, e_spec)
