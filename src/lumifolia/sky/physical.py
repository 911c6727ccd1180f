"""A physical clear sky for a sun direction or a place and time, so a scene needs no sky file.

Two models, chosen by ``model=``:

- ``"hosek"`` (default): Hosek & Wilkie 2012/2013 sky and sun radiance, evaluated through
  Mitsuba 3's ``sunsky`` emitter (sky/hosek.py: frames, units). Sky shape, colour *and*
  magnitude come from the model; so does the sun (limb-darkened disk, integrated to an
  irradiance). With the sun below the horizon: twilight (sky/twilight.py), no sun, the
  horizon-sun sky dimmed by the published clear-sky fall-off and blue-shifted, down to −6°;
  below −6° the fall-off continues to a night-dark sky (not an error).
- ``"preetham"``: Preetham, Shirley & Smits 1999, "A Practical Analytic Model for Daylight"
  (Perez formula for Y, x, y with turbidity T; zenith luminance and chromaticity fits),
  xyY → XYZ → linear Rec.709, scaled to pvlib's Bird clear-sky model (Bird & Hulstrom
  1981) for the same sun zenith and an aerosol optical depth from T (Preetham's
  Ångström β = 0.04608 T − 0.04586, α = 1.3): the sky's horizontal irradiance equals
  Bird's DHI, the sun's irradiance on a plane facing it Bird's DNI. Sun colour: Rayleigh
  and aerosol transmittance along the air mass at 610/550/465 nm (Preetham's appendix).
  Daylight only (a sun below the horizon is an error: Bird's DHI is 0 there).

Common to both:
- Sun disk: a uniform disk of angular radius 0.2666°, rasterised with 8×8 sub-pixel
  coverage and normalised so the map's sun holds exactly the sun's irradiance.
- Ground (below the horizon): a uniform Lambertian ground of albedo ``ground_albedo``
  (default 0.2) lit by the sun and the sky, radiance albedo·GHI/π; 0 gives black. The
  same albedo is Hosek–Wilkie's ground albedo.

Units: W/m²/sr-like broadband linear RGB whose luminance channel carries W/m² (so the
sun is "1000 W/m²-class"); Hosek–Wilkie's photometric output is put on that scale by one
constant (sky/hosek.py). Real Poly Haven skies have arbitrary units, the renderer's
exposure takes care of either. Solar position comes from pvlib (NREL SPA).
"""

from __future__ import annotations

from datetime import datetime

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.sky import mapping
from lumifolia.sky.measure import LUMINANCE_REC709, pixel_geometry
from lumifolia.sky.types import SkyLight, Sun

SUN_ANGULAR_RADIUS_DEG = 0.2666
XYZ_TO_REC709 = np.array(
    [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ]
)
_PEREZ = {  # rows: A..E as (slope, offset) in T, for Y, x, y (Preetham 1999, appendix)
    "Y": [
        (0.1787, -1.4630),
        (-0.3554, 0.4275),
        (-0.0227, 5.3251),
        (0.1206, -2.5771),
        (-0.0670, 0.3703),
    ],
    "x": [
        (-0.0193, -0.2592),
        (-0.0665, 0.0008),
        (-0.0004, 0.2125),
        (-0.0641, -0.8989),
        (-0.0033, 0.0452),
    ],
    "y": [
        (-0.0167, -0.2608),
        (-0.0950, 0.0092),
        (-0.0079, 0.2102),
        (-0.0441, -1.6537),
        (-0.0109, 0.0529),
    ],
}
_ZENITH_X = np.array(
    [
        [0.00166, -0.00375, 0.00209, 0.0],
        [-0.02903, 0.06377, -0.03202, 0.00394],
        [0.11693, -0.21196, 0.06052, 0.25886],
    ]
)
_ZENITH_Y = np.array(
    [
        [0.00275, -0.00610, 0.00317, 0.0],
        [-0.04214, 0.08970, -0.04153, 0.00516],
        [0.15346, -0.26756, 0.06670, 0.26688],
    ]
)
TURBIDITY_RANGE = (1.7, 10.0)


def solar_position(
    when: str | datetime, latitude: float, longitude: float, altitude: float = 0.0
) -> tuple[float, float]:
    """(azimuth_deg from north towards east, apparent elevation_deg) from pvlib's SPA.

    ``when``: ISO 8601 string or datetime; a time without a zone is taken as UTC.
    """
    import pandas as pd
    import pvlib

    try:
        ts = pd.Timestamp(when)
    except (ValueError, TypeError) as exc:
        raise LumifoliaError(f"time {when!r}: not an ISO 8601 date/time ({exc})") from None
    if ts is pd.NaT:
        raise LumifoliaError(f"time {when!r}: not an ISO 8601 date/time")
    if ts.tzinfo is None:
        ts = ts.tz_localize("UTC")
    if not -90.0 <= latitude <= 90.0:
        raise LumifoliaError(f"latitude {latitude}: must be within [-90, 90] degrees")
    if not -180.0 <= longitude <= 360.0:
        raise LumifoliaError(f"longitude {longitude}: must be within [-180, 180] degrees")
    sp = pvlib.solarposition.get_solarposition(
        pd.DatetimeIndex([ts]), latitude, longitude, altitude=altitude
    )
    return float(sp["azimuth"].iloc[0]), float(sp["apparent_elevation"].iloc[0])


def _perez(cos_theta: np.ndarray, gamma: np.ndarray, coeffs: list[float]) -> np.ndarray:
    a, b, c, d, e = coeffs
    ct = np.maximum(cos_theta, 1e-4)
    return (1.0 + a * np.exp(b / ct)) * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2)


def preetham_xyY(dirs: np.ndarray, sun: np.ndarray, turbidity: float) -> np.ndarray:
    """Relative Preetham sky (..., 3) as (Y [kcd/m²], x, y) for directions above the horizon."""
    t = float(turbidity)
    theta_s = float(np.arccos(np.clip(sun[1], 0.0, 1.0)))
    cos_theta = dirs[..., 1]
    gamma = np.arccos(np.clip(dirs @ sun, -1.0, 1.0))
    chi = (4.0 / 9.0 - t / 120.0) * (np.pi - 2.0 * theta_s)
    zen_y = (4.0453 * t - 4.9710) * np.tan(chi) - 0.2155 * t + 2.4192
    tv = np.array([t * t, t, 1.0])
    th = np.array([theta_s**3, theta_s**2, theta_s, 1.0])
    zenith = {"Y": max(zen_y, 1e-6), "x": tv @ _ZENITH_X @ th, "y": tv @ _ZENITH_Y @ th}
    out = np.empty(dirs.shape[:-1] + (3,))
    for i, key in enumerate(("Y", "x", "y")):
        co = [s * t + o for s, o in _PEREZ[key]]
        f0 = _perez(np.array(1.0), np.array(theta_s), co)
        out[..., i] = zenith[key] * _perez(cos_theta, gamma, co) / f0
    return out


def _xyY_to_rgb(xyY: np.ndarray) -> np.ndarray:
    big_y, x, y = xyY[..., 0], xyY[..., 1], xyY[..., 2]
    y = np.maximum(y, 1e-6)
    xyz = np.stack([x * big_y / y, big_y, (1.0 - x - y) * big_y / y], axis=-1)
    return np.maximum(xyz @ XYZ_TO_REC709.T, 0.0)


def _bird(zenith_deg: float, turbidity: float, pressure: float, albedo: float) -> dict[str, float]:
    import pvlib

    beta = 0.04608 * turbidity - 0.04586
    am = float(np.asarray(pvlib.atmosphere.get_relative_airmass(np.array([zenith_deg])))[0])
    res = pvlib.clearsky.bird(
        np.array([zenith_deg]),
        np.array([am]),
        aod380=beta * 0.38**-1.3,
        aod500=beta * 0.5**-1.3,
        precipitable_water=1.42,
        pressure=pressure,
        albedo=albedo,
    )
    out = {k: float(np.nan_to_num(np.asarray(v)[0])) for k, v in res.items()}
    out["airmass"] = am
    out["beta"] = beta
    return out


def _sun_colour(airmass: float, beta: float) -> np.ndarray:
    """Relative RGB transmittance (Rayleigh + aerosol, Preetham's appendix) at 610/550/465 nm."""
    lam = np.array([0.610, 0.550, 0.465])  # µm
    tau_r = np.exp(-0.008735 * lam**-4.08 * airmass)
    tau_a = np.exp(-beta * lam**-1.3 * airmass)
    return tau_r * tau_a


def _sun_coverage(
    dirs: np.ndarray, width: int, height: int, sun: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of pixels near the sun, and the fraction of each (8×8 samples) in the disk."""
    margin = radius + 3.0 * np.pi / height
    near = np.flatnonzero(dirs.reshape(-1, 3) @ sun >= np.cos(margin))
    rows, cols = near // width, near % width
    sub = (np.arange(8) + 0.5) / 8.0
    su, sv = np.meshgrid(sub, sub)
    u = (cols[:, None] + su.ravel()[None]) / width
    v = (rows[:, None] + sv.ravel()[None]) / height
    # sub-samples are equal-area within a pixel only to first order in θ; weight by sin θ
    d = mapping.uv_to_direction(u, v)
    wts = np.sin(np.pi * v)
    inside = (d @ sun) >= np.cos(radius)
    cover = (inside * wts).sum(axis=1) / np.maximum(wts.sum(axis=1), 1e-30)
    keep = cover > 0
    return near[keep], cover[keep]


MODELS = ("hosek", "preetham")


def _resolve_sun(
    sun_direction,
    when,
    latitude,
    longitude,
    sun_elevation_deg,
    sun_azimuth_deg,
    altitude,
    info: dict,
) -> np.ndarray:
    if sun_direction is not None:
        sun = np.asarray(sun_direction, dtype=np.float64)
        n = float(np.linalg.norm(sun)) if sun.shape == (3,) else 0.0
        if not np.isfinite(n) or n == 0.0:
            raise LumifoliaError(
                f"sun direction {sun_direction!r}: must be a finite non-zero 3-vector"
            )
        return sun / n
    if sun_elevation_deg is not None:
        az = 0.0 if sun_azimuth_deg is None else float(sun_azimuth_deg)
        el = float(sun_elevation_deg)
        if not (np.isfinite(az) and np.isfinite(el)) or not -90.0 <= el <= 90.0:
            raise LumifoliaError(
                f"sun elevation {sun_elevation_deg}, azimuth {sun_azimuth_deg}: elevation must be "
                "within [-90, 90] degrees and both finite"
            )
        return mapping.direction_from_azimuth_elevation(np.radians(az), np.radians(el))
    if when is not None and latitude is not None and longitude is not None:
        az, el = solar_position(when, latitude, longitude, altitude)
        info.update(time=str(when), latitude=latitude, longitude=longitude)
        return mapping.direction_from_azimuth_elevation(np.radians(az), np.radians(el))
    raise LumifoliaError(
        "physical sky needs a sun direction, a sun elevation, or time + latitude + longitude"
    )


def _preetham_sky_and_sun(
    dirs_up, sun, el, turbidity, pressure, ground_albedo, up_w, half, height, width
):
    """Old model: Preetham distribution and colour scaled to Bird's DHI; sun from Bird's DNI."""
    bird = _bird(90.0 - el, turbidity, pressure, ground_albedo)
    sky = np.zeros((height, width, 3))
    sky[:half] = _xyY_to_rgb(preetham_xyY(dirs_up, sun, turbidity))
    e_sky_y = float(((sky * up_w).reshape(-1, 3) @ LUMINANCE_REC709).sum())
    sky *= bird["dhi"] / max(e_sky_y, 1e-30)
    colour = _sun_colour(bird["airmass"], bird["beta"])
    e_sun = colour * bird["dni"] / float(LUMINANCE_REC709 @ colour)
    return sky, e_sun, bird


def physical_sky(
    sun_direction: np.ndarray | None = None,
    *,
    when: str | datetime | None = None,
    latitude: float | None = None,
    longitude: float | None = None,
    sun_elevation_deg: float | None = None,
    sun_azimuth_deg: float | None = None,
    turbidity: float = 3.0,
    width: int = 1024,
    ground_albedo: float = 0.2,
    sun_radius_deg: float = SUN_ANGULAR_RADIUS_DEG,
    include_sun: bool = True,
    altitude: float = 0.0,
    details: dict | None = None,
    model: str = "hosek",
) -> np.ndarray:
    """An equirect (width/2, width, 3) float32 clear sky with its sun.

    Give the sun as a direction (unit vector towards it), as elevation/azimuth in degrees
    (azimuth from north towards east), or as ``when`` + ``latitude`` + ``longitude``.
    ``model``: "hosek" (Hosek–Wilkie through Mitsuba's sunsky, default; sky and sun from
    the model, twilight down to −6° and a night-dark sky below, see sky/twilight.py) or
    "preetham" (Preetham + Bird, sun above the horizon only).
    ``details`` (a dict) receives the sun's direction, irradiance, elevation, the regime
    ("day" / "twilight" / "night") and the model's and Bird's irradiances.
    """
    from lumifolia.sky import hosek, twilight

    if model not in MODELS:
        raise LumifoliaError(f"sky model {model!r}: must be one of {', '.join(MODELS)}")
    if (
        isinstance(width, bool)
        or not isinstance(width, (int, np.integer))
        or width < 8
        or width % 2
    ):
        raise LumifoliaError(f"sky width {width}: must be an even number ≥ 8")
    from lumifolia.limits import check_limit

    check_limit("sky_pixels", int(width) * int(width) // 2, f"physical sky of width {width}")
    t = float(turbidity)
    if model == "preetham":
        lo, hi = TURBIDITY_RANGE
        if not lo <= t <= hi:
            raise LumifoliaError(
                f"turbidity {turbidity}: Preetham's model holds for {lo} ≤ T ≤ {hi}"
            )
    else:
        hosek.check_turbidity(t)
    if not 0.0 <= float(ground_albedo) <= 1.0:
        raise LumifoliaError(f"ground albedo {ground_albedo}: must be within [0, 1]")
    if not 0.0 < float(sun_radius_deg) < 5.0:
        raise LumifoliaError(f"sun radius {sun_radius_deg}°: must be within (0, 5) degrees")
    info: dict = {}
    sun = _resolve_sun(
        sun_direction,
        when,
        latitude,
        longitude,
        sun_elevation_deg,
        sun_azimuth_deg,
        altitude,
        info,
    )
    az, el = (float(np.degrees(a)) for a in mapping.azimuth_elevation(sun))
    regime = twilight.regime(el)
    if model == "preetham" and el <= 0.0:
        raise LumifoliaError(
            f"the sun is below the horizon (elevation {el:.2f}°); "
            "Preetham's clear-sky model needs daylight (model='hosek' handles twilight)"
        )
    height = width // 2
    dirs, omega = pixel_geometry(width, height)
    pressure = 101325.0 * np.exp(-altitude / 8434.5)
    half = height // 2  # rows above the horizon (pixel centres with y > 0)
    up_w = (np.maximum(dirs[..., 1], 0.0) * omega)[..., None]

    bird = None
    if model == "preetham":
        sky, e_sun, bird = _preetham_sky_and_sun(
            dirs[:half], sun, el, t, pressure, ground_albedo, up_w, half, height, width
        )
    else:
        sky = np.zeros((height, width, 3))
        sky[:half] = hosek.sky_radiance(dirs[:half], sun, t, ground_albedo)
        if regime == "day":
            e_sun = hosek.sun_irradiance(sun, t, ground_albedo, sun_radius_deg)
            bird = _bird(90.0 - el, t, pressure, ground_albedo)
        else:  # twilight and night: the horizon-sun sky, dimmed and tinted; no sun
            sky[:half] *= twilight.brightness(el) * twilight.tint(el)
            e_sun = np.zeros(3)
    radius = np.radians(sun_radius_deg)

    # Ground: Lambertian, lit by sun and sky.
    e_sky_rgb = (sky * up_w).reshape(-1, 3).sum(axis=0)
    e_horizontal = e_sky_rgb + e_sun * max(np.sin(np.radians(el)), 0.0)
    sky[half:] = ground_albedo * e_horizontal / np.pi

    dni = float(LUMINANCE_REC709 @ e_sun)
    if include_sun and dni > 0:
        near, cover = _sun_coverage(dirs, width, height, sun, radius)
        w_near = omega.ravel()[near // width] * np.maximum(dirs.reshape(-1, 3)[near] @ sun, 0.0)
        norm = float((cover * w_near).sum())
        flat = sky.reshape(-1, 3)
        flat[near] += cover[:, None] * e_sun[None, :] / max(norm, 1e-30)
    dhi = float(LUMINANCE_REC709 @ e_sky_rgb)
    info.update(
        model=model,
        regime=regime,
        sun_direction=sun,
        elevation_deg=el,
        azimuth_deg=az,
        turbidity=t,
        sun_irradiance=e_sun,
        sun_angular_radius_deg=sun_radius_deg,
        sun_radiance=e_sun / (2.0 * np.pi * (1.0 - np.cos(radius))),
        dni=dni,
        dhi=dhi,
        ghi=dhi + dni * max(np.sin(np.radians(el)), 0.0),
        airmass=bird["airmass"] if bird else None,
        bird_dni=bird["dni"] if bird else None,
        bird_dhi=bird["dhi"] if bird else None,
        ground_albedo=ground_albedo,
    )
    if details is not None:
        details.update(info)
    return sky.astype(np.float32)


def physical_skylight(sh_order: int = 5, **kwargs) -> SkyLight:
    """A SkyLight with the analytic sun (not extracted); the residual is the sky minus the disk.

    In twilight and at night (``meta["physical"]["regime"]``) there is no sun: ``sun`` is None.
    """
    from lumifolia import sh

    info: dict = {}
    residual = physical_sky(include_sun=False, details=info, **kwargs)
    rad = np.radians(info["sun_angular_radius_deg"])
    sun = None
    if info["dni"] > 0.0:
        sun = Sun(
            direction=np.asarray(info["sun_direction"], dtype=np.float64),
            irradiance=np.asarray(info["sun_irradiance"], dtype=np.float64),
            angular_radius=float(rad),
            solid_angle=float(2.0 * np.pi * (1.0 - np.cos(rad))),
            cut_radius=0.0,
        )
    coeffs = sh.project_equirect(residual, sh_order)
    return SkyLight(
        sun=sun,
        residual=residual,
        sh=coeffs,
        sh_order=sh_order,
        source=None,
        meta={"physical": info},
    )
