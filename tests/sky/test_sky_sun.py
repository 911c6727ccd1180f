"""Sun extraction: real skies (direction, energy split), synthetic suns, sunless skies."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.sky import extract_sun, irradiance_on_planes, mapping
from lumifolia.sky.measure import luminance

from .sky_helpers import REAL_SKIES, smooth_background


def test_planes(sun_dir: np.ndarray, graze: float = 0.02) -> np.ndarray:
    """Axis planes, the plane facing the sun, and planes that barely see it (n·s = ``graze``)
    or barely don't (−``graze``).

    A plane whose horizon cuts through the sun's disk sees part of it, which no directional
    light can split; such planes (|n·s| < ``graze``) are left out, axis planes included.
    """
    helper = np.array([0.0, 1.0, 0.0]) if abs(sun_dir[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t = np.cross(sun_dir, helper)
    t /= np.linalg.norm(t)
    planes = [sun_dir, *np.eye(3), *-np.eye(3)]
    for c in (0.5, 0.1, graze, -graze, -0.3):  # n·s
        planes.append(c * sun_dir + np.sqrt(1 - c * c) * t)
        planes.append(c * sun_dir - np.sqrt(1 - c * c) * np.cross(sun_dir, t))
    planes = np.array(planes)
    return planes[np.abs(planes @ sun_dir) >= graze - 1e-12]


test_planes.__test__ = False  # a helper, not a test


def energy_error(img, sun, residual, planes) -> np.ndarray:
    """|E_residual + E_sun − E_original| / E_original per plane (max over RGB)."""
    e0 = irradiance_on_planes(img, planes)
    e1 = irradiance_on_planes(residual, planes)
    es = np.maximum(planes @ sun.direction, 0.0)[:, None] * sun.irradiance[None, :]
    return np.max(np.abs(e1 + es - e0) / e0, axis=1)


@pytest.mark.parametrize("name", list(REAL_SKIES))
def test_real_sky_sun_direction_and_energy_split(name, real_skies):
    img = real_skies[name]
    details = {}
    sun, residual = extract_sun(img, details=details)
    assert sun is not None, details
    _, el = mapping.azimuth_elevation(sun.direction)
    assert abs(np.degrees(el) - REAL_SKIES[name]) < 2.0
    assert np.isclose(np.linalg.norm(sun.direction), 1.0)
    # the sun is the brightest pixel's neighbourhood: within a pixel and a half of it
    lum = luminance(img)
    peak = mapping.pixel_directions(img.shape[1], img.shape[0])[
        np.unravel_index(lum.argmax(), lum.shape)
    ]
    assert np.degrees(np.arccos(min(1.0, peak @ sun.direction))) < 0.55
    # energy: residual + sun on every plane, including near-grazing ones, within 1 %
    planes = test_planes(sun.direction)
    assert energy_error(img, sun, residual, planes).max() < 0.01
    assert len(planes) >= 13
    # a plane exactly edge-on to the sun sees half of a disk that a delta light cannot split:
    # documented bound (docs/sky.md), measured ≤ 3.5 % on these skies
    side = planes[-1] - (planes[-1] @ sun.direction) * sun.direction
    side /= np.linalg.norm(side)
    assert energy_error(img, sun, residual, side[None]).max() < 0.05
    # the residual never gains light and has no sun left in it
    assert np.all(residual <= img)
    assert luminance(residual).max() < 0.01 * lum.max()
    # the sun is most of the light on a plane facing it, and its size is the real sun's (0.266°)
    assert np.all(sun.irradiance > 0)
    assert 0.15 < np.degrees(sun.angular_radius) < 0.5
    assert np.isclose(sun.solid_angle, 2 * np.pi * (1 - np.cos(sun.angular_radius)))
    assert sun.angular_radius < sun.cut_radius < np.radians(6.0)
    assert details["contrast"] > 1000 and details["energy_fraction"] > 0.05


def test_real_sky_sun_azimuths_agree_with_the_brightest_pixel(real_skies):
    """All four suns: azimuth within a degree of the peak pixel's (noon_grass is near the zenith,
    where azimuth is ill-defined, so it only needs the elevation check above)."""
    for name in (
        "kloofendal_48d_partly_cloudy_puresky_1k.hdr",
        "rustig_koppie_puresky_1k.hdr",
        "quarry_01_1k.hdr",
    ):
        img = real_skies[name]
        sun, _ = extract_sun(img)
        lum = luminance(img)
        r, c = np.unravel_index(lum.argmax(), lum.shape)
        az_peak = 360.0 * (c + 0.5) / img.shape[1] - 180.0
        az, _ = mapping.azimuth_elevation(sun.direction)
        diff = (np.degrees(az) - az_peak + 180.0) % 360.0 - 180.0
        assert abs(diff) < 1.0, name


SYNTHETIC_CASES = [
    # elevation, azimuth, radius (deg), radiance
    (48.0, 34.0, 1.0, 5e4),
    (86.0, 290.0, 0.8, 2e4),  # near the zenith: the disk spans many columns
    (10.0, 180.0, 1.5, 1e4),  # on the seam (u = 0 = 1)
    (25.0, 179.9, 0.5, 1e5),
    (60.0, 120.0, 2.5, (3e3, 2.5e3, 2e3)),  # coloured
    (3.0, 270.0, 1.0, 2e4),  # touching the horizon
]


@pytest.mark.parametrize("case", SYNTHETIC_CASES)
def test_synthetic_sun_is_recovered(case, synthetic):
    s = synthetic(*case)
    sun, residual = extract_sun(s.image)
    assert sun is not None
    angle = np.degrees(np.arccos(np.clip(sun.direction @ s.direction, -1, 1)))
    assert angle < 0.25
    assert np.allclose(sun.irradiance, s.irradiance, rtol=0.02)
    assert abs(np.degrees(sun.angular_radius - s.radius)) < 0.25
    assert np.allclose(sun.radiance, s.radiance, rtol=0.02)
    # planes that see all of the disk or none of it (the disk here is up to 2.5° wide)
    planes = test_planes(sun.direction, graze=np.sin(s.radius) + 0.01)
    assert len(planes) >= 9
    assert energy_error(s.image, sun, residual, planes).max() < 0.01
    # away from the horizon, the filled region is the smooth background again
    if case[0] > 10:
        assert np.abs(residual - s.background).max() < 1e-3 * np.max(s.background)


def test_sub_pixel_sun_keeps_its_energy(synthetic):
    """A real-size sun (0.27°, smaller than a 1k pixel): irradiance exact, radius close."""
    s = synthetic(30.0, 60.0, 0.27, 3e5)
    sun, _ = extract_sun(s.image)
    assert np.allclose(sun.irradiance, s.irradiance, rtol=0.02)
    assert abs(np.degrees(sun.angular_radius) - 0.27) < 0.05
    assert np.degrees(np.arccos(min(1.0, sun.direction @ s.direction))) < 0.05


def test_hot_pixel_does_not_win_over_the_sun(synthetic):
    s = synthetic(40.0, 200.0, 1.0, 5e4)
    img = s.image.copy()
    img[400, 100] = 1e6  # brighter than the sun, but a single ground pixel: far less energy
    sun, _ = extract_sun(img)
    assert np.degrees(np.arccos(min(1.0, sun.direction @ s.direction))) < 0.25


def test_smaller_map_works_too(synthetic):
    s = synthetic(35.0, 80.0, 2.0, 2e4, width=256)
    sun, _ = extract_sun(s.image)
    assert np.degrees(np.arccos(min(1.0, sun.direction @ s.direction))) < 0.25
    assert np.allclose(sun.irradiance, s.irradiance, rtol=0.02)


# --- sunless skies --------------------------------------------------------------------


def _overcast(w=512):
    """CIE overcast sky: L(θ) = Lz (1 + 2 cos θ)/3 above the horizon, dim ground."""
    d = mapping.pixel_directions(w, w // 2)
    y = d[..., 1]
    lum = np.where(y > 0, (1 + 2 * y) / 3, 0.1)
    return np.repeat(lum[..., None], 3, axis=-1).astype(np.float32) * 800.0


def _clipped_ldr(w=512):
    """An 8-bit-style sky: the sun clipped at 1.0 with a bloom, the sky 0.3–0.7."""
    d = mapping.pixel_directions(w, w // 2)
    img = np.clip(smooth_background(w, w // 2) * 0.6, 0, 1)
    s = mapping.direction_from_azimuth_elevation(np.radians(150), np.radians(40))
    ang = np.arccos(np.clip(d @ s, -1, 1))
    bloom = np.exp(-((np.degrees(ang) / 4.0) ** 2))[..., None]
    return np.clip(img + bloom, 0.0, 1.0).astype(np.float32)


def _night(w=512):
    rng = np.random.default_rng(0)
    img = np.full((w // 2, w, 3), 2e-4, np.float32)
    rows = rng.integers(0, w // 4, 300)
    cols = rng.integers(0, w, 300)
    img[rows, cols] = rng.uniform(0.01, 0.1, (300, 1))  # stars: high contrast, no energy
    return img


@pytest.mark.parametrize(
    "make",
    [
        _overcast,
        _clipped_ldr,
        _night,
        lambda: np.ones((64, 128, 3), np.float32),
        lambda: np.zeros((64, 128, 3), np.float32),
    ],
    ids=["overcast", "clipped-ldr", "night", "uniform", "black"],
)
def test_sunless_skies_keep_all_their_light(make):
    img = make()
    details = {}
    sun, residual = extract_sun(img, details=details)
    assert sun is None, details
    assert details["found"] is False and details["reason"]
    assert np.array_equal(residual, img)
    assert residual is not img  # a copy: callers may modify it


def test_thresholds_are_options(synthetic):
    s = synthetic(45.0, 10.0, 1.0, 300.0)  # a faint "sun": 300× a sky of ≈ 1
    assert extract_sun(s.image)[0] is not None
    assert extract_sun(s.image, min_contrast=1000.0)[0] is None


def test_unvalidated_nan_map_is_reported_not_crashed():
    img = np.ones((32, 64, 3), np.float32)
    img[3, 3] = np.nan
    details = {}
    sun, residual = extract_sun(img, details=details)
    assert sun is None and "NaN/Inf" in details["reason"]
    assert np.array_equal(residual, img, equal_nan=True)
