"""Physical sky: solar position, Bird's magnitudes, Preetham distribution, sun disk, ground."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.sky import (
    extract_sun,
    irradiance_on_planes,
    mapping,
    physical_sky,
    physical_skylight,
    solar_position,
)
from lumifolia.sky.measure import luminance

W = 512  # 0.7° pixels: the 0.27° sun is sub-pixel, as in real 1k skies


def test_solar_position_at_solstice_noon():
    """Heidelberg (49.4° N, 8.7° E), June solstice: at solar noon the elevation is
    90° − 49.4° + 23.44° = 64.04° and the sun is due south."""
    az, el = solar_position("2024-06-21T11:27:30Z", 49.4, 8.7)
    assert abs(el - 64.04) < 0.3
    assert abs(az - 180.0) < 2.0
    # morning: east of south and lower; a naive time is UTC
    az_m, el_m = solar_position("2024-06-21T07:00:00", 49.4, 8.7)
    assert 60 < az_m < 110 and 20 < el_m < 45
    with pytest.raises(LumifoliaError, match="not an ISO 8601"):
        solar_position("midsummer", 49.4, 8.7)
    with pytest.raises(LumifoliaError, match="latitude"):
        solar_position("2024-06-21T12:00Z", 95.0, 8.7)


@pytest.mark.parametrize("model", ["hosek", "preetham"])
def test_high_sun_magnitudes_and_energy(model):
    info = {}
    img = physical_sky(
        sun_elevation_deg=60.0,
        sun_azimuth_deg=150.0,
        turbidity=2.5,
        width=W,
        details=info,
        model=model,
    )
    assert img.shape == (W // 2, W, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.min() >= 0
    # Bird clear sky at 30° zenith: DNI ≈ 800–950 W/m², DHI ≈ 100–200 W/m²
    assert 800 < info["dni"] < 950 and 90 < info["dhi"] < 200
    assert np.isclose(
        float(info["sun_irradiance"] @ [0.2126, 0.7152, 0.0722]), info["dni"], rtol=1e-9
    )
    # the sun disk in the map holds exactly the DNI (plane facing the sun), the sky exactly the DHI
    sky_only = physical_sky(
        sun_elevation_deg=60.0,
        sun_azimuth_deg=150.0,
        turbidity=2.5,
        width=W,
        include_sun=False,
        model=model,
    )
    s = info["sun_direction"]
    e_disk = irradiance_on_planes(img, s) - irradiance_on_planes(sky_only, s)
    assert np.allclose(e_disk, info["sun_irradiance"], rtol=1e-5)
    up = np.array([0.0, 1.0, 0.0])
    sky_up = irradiance_on_planes(sky_only, up)
    ground = sky_only[-1, 0]  # the ground adds nothing to an upward plane
    assert np.isclose(float(luminance(sky_up)), info["dhi"], rtol=1e-6)
    # sky : sun radiance ≥ 1 : 100,000 (as in real skies)
    sun_l = float(luminance(info["sun_radiance"]))
    assert sun_l / np.median(luminance(sky_only[: W // 4])) > 1e5
    # ground = albedo × horizontal irradiance / π
    e_h = sky_up + info["sun_irradiance"] * np.sin(np.radians(60.0))
    assert np.allclose(ground, 0.2 * e_h / np.pi, rtol=1e-5)


def test_preetham_shape_and_colour():
    img = physical_sky(
        sun_elevation_deg=45.0,
        sun_azimuth_deg=90.0,
        turbidity=3.0,
        width=W,
        include_sun=False,
        model="preetham",
    )
    dirs = mapping.pixel_directions(W, W // 2)
    s = mapping.direction_from_azimuth_elevation(np.radians(90.0), np.radians(45.0))
    lum = luminance(img)
    upper = dirs[..., 1] > 0.05
    cosg = dirs @ s
    # brightest near the sun (circumsolar), the sky opposite the sun at 45° is darker than near it
    assert np.median(lum[upper & (cosg > 0.98)]) > 2 * np.median(lum[upper & (cosg < -0.5)])
    # a clear sky is blue at the zenith
    zen = img[0].mean(axis=0)
    assert zen[2] > zen[1] > zen[0]


@pytest.mark.parametrize(
    "model, hazy_dni, hazy_dhi",
    # measured: Hosek–Wilkie's sun loses 12.5 % from T = 2 to 6 at 45° (Bird with Preetham's
    # β(T): 34.5 %), its sky gains 85 % (Preetham + Bird: 131 %)
    [("hosek", 0.9, 1.6), ("preetham", 0.75, 2.0)],
)
def test_low_sun_is_weaker_and_redder_and_turbidity_dims_the_sun(model, hazy_dni, hazy_dhi):
    def sun_of(el, t):
        info = {}
        physical_sky(sun_elevation_deg=el, turbidity=t, width=64, details=info, model=model)
        return info

    high, low = sun_of(60.0, 3.0), sun_of(8.0, 3.0)
    assert low["dni"] < 0.75 * high["dni"]
    r_high = high["sun_irradiance"][0] / high["sun_irradiance"][2]
    r_low = low["sun_irradiance"][0] / low["sun_irradiance"][2]
    assert r_low > 1.5 * r_high > 1.5
    clear, hazy = sun_of(45.0, 2.0), sun_of(45.0, 6.0)
    assert hazy["dni"] < hazy_dni * clear["dni"] and hazy["dhi"] > hazy_dhi * clear["dhi"]


def test_extract_sun_recovers_the_analytic_sun():
    info = {}
    img = physical_sky(
        when="2024-06-21T12:00+02:00",
        latitude=49.4,
        longitude=8.7,
        turbidity=2.0,
        width=1024,
        details=info,
    )
    sun, residual = extract_sun(img)
    assert sun is not None
    assert np.degrees(np.arccos(min(1.0, sun.direction @ info["sun_direction"]))) < 0.25
    assert np.allclose(sun.irradiance, info["sun_irradiance"], rtol=0.02)
    assert abs(np.degrees(sun.angular_radius) - 0.2666) < 0.1
    assert abs(info["elevation_deg"] - 58.93) < 0.1  # pvlib SPA for that place and time


@pytest.mark.parametrize("model", ["hosek", "preetham"])
def test_physical_skylight_is_exact(model):
    """Residual + analytic sun = the map with its rasterised disk. The disk's pixels put its
    centroid
    within 0.012° of the sun at 1024 px (0.1° at 512), hence 2e-3 rather than round-off."""
    kw = dict(sun_elevation_deg=35.0, sun_azimuth_deg=200.0, turbidity=3.0, width=1024, model=model)
    full = physical_sky(**kw)
    sl = physical_skylight(sh_order=4, **kw)
    assert sl.sh.shape == (16, 3) and sl.sh_order == 4
    planes = np.array(
        [[0, 1, 0], [1, 0, 0], [0, 0, -1], [0, -1, 0], sl.sun.direction, [0.3, 0.2, 0.9]], float
    )
    planes /= np.linalg.norm(planes, axis=1, keepdims=True)
    e_sun = np.maximum(planes @ sl.sun.direction, 0)[:, None] * sl.sun.irradiance
    e_split = irradiance_on_planes(sl.residual, planes) + e_sun
    assert np.allclose(e_split, irradiance_on_planes(full, planes), rtol=2e-3)
    assert sl.sun is not None and sl.meta["physical"]["dni"] > 0
    assert np.isclose(np.degrees(sl.sun.angular_radius), 0.2666)


def test_black_ground_option():
    img = physical_sky(sun_elevation_deg=30.0, width=64, ground_albedo=0.0)
    assert np.all(img[40:] == 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sun_elevation_deg=-5.0, model="preetham"), "below the horizon"),
        (dict(sun_elevation_deg=30.0, turbidity=20.0), "turbidity"),
        (dict(sun_elevation_deg=30.0, turbidity=1.2, model="preetham"), "Preetham"),
        (dict(sun_elevation_deg=30.0, turbidity=float("nan")), "turbidity"),
        (dict(sun_elevation_deg=30.0, turbidity=0.5), "Hosek"),
        (dict(sun_elevation_deg=30.0, model="nishita"), "sky model"),
        (dict(sun_elevation_deg=float("nan")), "elevation"),
        (dict(sun_elevation_deg=95.0), "elevation"),
        (dict(sun_direction=[0.0, 0.0, 0.0]), "sun direction"),
        (dict(sun_elevation_deg=30.0, width=0), "even number"),
        (dict(sun_elevation_deg=30.0, width=100_000), "over the limit"),
        (dict(sun_elevation_deg=30.0, width=101), "even number"),
        (dict(sun_elevation_deg=30.0, ground_albedo=1.5), "albedo"),
        (dict(), "needs a sun direction"),
        (
            dict(when="2024-12-21T23:00Z", latitude=49.4, longitude=8.7, model="preetham"),
            "below the horizon",
        ),
    ],
)
def test_bad_requests(kwargs, match):
    with pytest.raises(LumifoliaError, match=match):
        physical_sky(**kwargs)
