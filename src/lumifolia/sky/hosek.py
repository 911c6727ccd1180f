"""Hosek–Wilkie clear-sky and sun radiance, evaluated through Mitsuba 3's ``sunsky`` emitter.

We do not carry the model's tables: Mitsuba ships the published Hosek–Wilkie datasets
(sky: Hosek & Wilkie 2012, "An analytic model for full spectral sky-dome radiance";
sun: Hosek & Wilkie 2013, "Adding a solar-radiance function to the Hosek–Wilkie skylight
model") and evaluates them per direction. We build the emitter once per sun/turbidity/
albedo in the ``llvm_ad_rgb`` variant and call ``emitter.eval`` on all directions at once
(one vectorised JIT kernel, ≈ 0.2 s for a 1024×512 map).

Frames: Mitsuba's sunsky is z-up in its local frame (``Frame3f::cos_theta`` = z) and its
``eval`` looks along ``-si.wi``. Our world is y-up (:mod:`lumifolia.sky.mapping`). The sky
depends only on the zenith angle and the angle to the sun, so any proper rotation that
takes our +y to Mitsuba's +z is exact; we use (x, y, z) → (x, −z, y) for the directions
and the sun alike and leave ``to_world`` at identity. The tests check the orientation by
the brightest pixel and by the sun's azimuth.

Units: Mitsuba's RGB sunsky is spectral radiance (W m⁻² sr⁻¹ nm⁻¹) weighted by the CIE ȳ
and divided by ∫ȳ dλ = 106.857 nm, so 683 × 106.857 × its luminance is cd/m² exactly.
The project's convention (docs/sky.md) is "luminance channel carries broadband W/m²";
we multiply by :data:`BROADBAND_PER_MITSUBA`, the one constant that makes Hosek–Wilkie's
sun at 60° elevation, T = 3 equal pvlib's Bird direct normal irradiance (832 W/m²). It
equals a luminous efficacy of 683·106.857/648.5 = 112.5 lm/W, inside the published range
of clear-sky beam efficacy (≈ 90–115 lm/W), so the scale is physical, not a fudge.

The model is defined for sun elevations ≥ 0 and turbidity 1–10. Mitsuba returns 0 for a
sun at exactly 0°, so the lowest elevation evaluated is :data:`MIN_ELEVATION_DEG`.
Negative RGB (the low sun is redder than the sRGB gamut) is clipped to 0.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from lumifolia.errors import LumifoliaError

TURBIDITY_RANGE = (1.0, 10.0)
MIN_ELEVATION_DEG = 0.01
MITSUBA_CIE_Y_INTEGRAL = 106.856895  # nm; Mitsuba's MI_CIE_Y_NORMALIZATION = 1/this
# Hosek–Wilkie's sun (Mitsuba RGB luminance, plane facing the sun) at 60° elevation, T = 3,
# albedo 0.2 is 1.2830; pvlib's Bird DNI there is 832.0 W/m² (tests/sky/test_sky_model.py
# recomputes both and pins this ratio to 0.5 %).
BROADBAND_PER_MITSUBA = 648.5
_VARIANT = "llvm_ad_rgb"
# ours (y up) → Mitsuba sunsky local (z up): (x, y, z) → (x, −z, y), a proper rotation
_TO_ZUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@contextmanager
def _llvm_variant() -> Iterator[object]:
    """Activate Mitsuba's llvm_ad_rgb for the evaluation and restore the caller's variant
    after (the reference renderer may have chosen another; ``mi.variant_context`` fails when
    none was set, hence our own)."""
    import mitsuba as mi

    before = mi.variant()
    try:
        if before != _VARIANT:
            mi.set_variant(_VARIANT)
    except (ImportError, AttributeError, RuntimeError) as exc:
        raise LumifoliaError(
            f"the Hosek–Wilkie sky needs Mitsuba's {_VARIANT} variant (libLLVM): {exc}; "
            "use model='preetham'"
        ) from None
    # Mitsuba logs warnings to stdout, which would break a command's --json; nothing it
    # could warn about here is actionable (the sun is kept above the horizon), so only
    # errors (which raise) stay on while we evaluate
    logger = mi.logger()
    level = logger.log_level()
    logger.set_log_level(mi.LogLevel.Error)
    try:
        yield mi
    finally:
        logger.set_log_level(level)
        if before is not None and mi.variant() != before:
            mi.set_variant(before)


def check_turbidity(turbidity: float) -> float:
    lo, hi = TURBIDITY_RANGE
    t = float(turbidity)
    if not lo <= t <= hi:  # also refuses NaN
        raise LumifoliaError(
            f"turbidity {turbidity}: Hosek–Wilkie's model holds for {lo} ≤ T ≤ {hi}"
        )
    return t


def _sun_for_model(sun: np.ndarray) -> np.ndarray:
    """The sun raised to at least MIN_ELEVATION_DEG (same azimuth), in Mitsuba's z-up frame."""
    s = np.asarray(sun, dtype=np.float64)
    s = s / np.linalg.norm(s)
    min_y = np.sin(np.radians(MIN_ELEVATION_DEG))
    if s[1] < min_y:
        horiz = np.array([s[0], 0.0, s[2]])
        n = np.linalg.norm(horiz)
        horiz = horiz / n if n > 0 else np.array([0.0, 0.0, -1.0])
        s = horiz * np.cos(np.radians(MIN_ELEVATION_DEG)) + np.array([0.0, min_y, 0.0])
    return _TO_ZUP @ s


def _evaluate(
    dirs: np.ndarray,
    sun: np.ndarray,
    turbidity: float,
    albedo: float,
    sky_scale: float,
    sun_scale: float,
    sun_radius_deg: float,
) -> np.ndarray:
    flat = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((flat.shape[0], 3))
    up = flat[:, 1] >= 0.0  # the model is zero below the horizon; skip those directions
    if not up.any():
        return out.reshape(np.shape(dirs)[:-1] + (3,))
    dz = flat[up] @ _TO_ZUP.T
    s = _sun_for_model(sun)
    with _llvm_variant() as mi:
        import drjit as dr

        emitter = mi.load_dict(
            {
                "type": "sunsky",
                "sun_direction": mi.ScalarVector3f(*(float(v) for v in s)),
                "turbidity": float(turbidity),
                "albedo": float(albedo),
                "sky_scale": float(sky_scale),
                "sun_scale": float(sun_scale),
                "sun_aperture": 2.0 * float(sun_radius_deg),
            }
        )
        si = dr.zeros(mi.SurfaceInteraction3f, dz.shape[0])
        si.wi = mi.Vector3f(-dz[:, 0], -dz[:, 1], -dz[:, 2])
        rgb = np.asarray(emitter.eval(si), dtype=np.float64)
    rgb = rgb.T if rgb.shape[0] == 3 and rgb.ndim == 2 else rgb
    out[up] = np.maximum(np.nan_to_num(rgb, nan=0.0), 0.0) * BROADBAND_PER_MITSUBA
    return out.reshape(np.shape(dirs)[:-1] + (3,))


def sky_radiance(
    dirs: np.ndarray, sun: np.ndarray, turbidity: float = 3.0, albedo: float = 0.2
) -> np.ndarray:
    """Hosek–Wilkie sky radiance (..., 3), linear Rec.709, project units (W/m²/sr-like),
    without the sun disk; 0 below the horizon. ``sun``: unit vector (y up), elevation ≥ 0
    (a lower sun is evaluated at MIN_ELEVATION_DEG, same azimuth)."""
    t = check_turbidity(turbidity)
    return _evaluate(dirs, sun, t, albedo, 1.0, 0.0, 0.2666)


def sun_irradiance(
    sun: np.ndarray,
    turbidity: float = 3.0,
    albedo: float = 0.2,
    radius_deg: float = 0.2666,
    rings: int = 12,
    spokes: int = 48,
) -> np.ndarray:
    """RGB irradiance of Hosek–Wilkie's sun (limb darkening included) on a plane facing it.

    ∫_disk L(ω) (ω·s) dω by a midpoint rule on equal-area rings (rings × spokes points, each
    of solid angle Ω/(rings·spokes)); the radiance varies smoothly over the disk, so 576
    points agree with 20 000 random ones to 0.1 %. The part of the disk below the horizon
    gives nothing (Mitsuba masks it), so a setting sun fades continuously to 0.
    """
    t = check_turbidity(turbidity)
    s = np.asarray(sun, dtype=np.float64)
    s = s / np.linalg.norm(s)
    r = np.radians(radius_deg)
    cos_r = np.cos(r)
    # equal-area rings in cos: cos θ_k uniformly spaced in [cos r, 1], midpoints
    cos_t = 1.0 - (np.arange(rings) + 0.5) / rings * (1.0 - cos_r)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t**2, 0.0))
    phi = 2.0 * np.pi * (np.arange(spokes) + 0.5) / spokes
    a = np.cross(s, [0.0, 1.0, 0.0]) if abs(s[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(s, a)
    d = (
        cos_t[:, None, None] * s
        + sin_t[:, None, None] * (np.cos(phi)[None, :, None] * a + np.sin(phi)[None, :, None] * b)
    ).reshape(-1, 3)
    # the disk is evaluated with the sun itself at its true elevation ≥ 0 (points of the disk
    # below the horizon are zero), a slightly larger aperture so no point falls outside
    rad = _evaluate(d, s, t, albedo, 0.0, 1.0, radius_deg * 1.0001)
    # Mitsuba keeps the disk's power fixed when the aperture changes (area ratio); undo our
    # 1.0001 widening so the disk carries the irradiance of radius_deg
    rad *= (1.0 - np.cos(np.radians(radius_deg * 1.0001))) / (1.0 - cos_r)
    omega = 2.0 * np.pi * (1.0 - cos_r)
    cos_w = np.repeat(cos_t, spokes)
    return (rad * cos_w[:, None]).sum(axis=0) * omega / d.shape[0]
