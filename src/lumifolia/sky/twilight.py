"""Twilight: the clear sky with the sun below the horizon (no sun light, sky only).

Hosek–Wilkie is defined for sun elevations ≥ 0. Below, we keep the sky's shape of a sun on
the horizon at the same azimuth (the bright segment stays where the sun went down) and
scale it by a published fall-off of the clear-sky horizontal illuminance with the sun's
depression, with a blue shift from ozone:

- **Fall-off** — American Meteorological Society, *Glossary of Meteorology* (entries
  "civil twilight", "nautical twilight", "astronomical twilight"): during a clear civil
  twilight the horizontal illuminance falls from ≈ 585–410 lx (sun's centre at 0°) to
  ≈ 3.5–2 lx at −6°, ≈ 0.008 lx at −12° and ≈ 6×10⁻⁴ lx at −18°, where scattered
  sunlight drops below starlight and airglow. We take the geometric mean of each range
  and interpolate log₁₀ E linearly in elevation; only the *ratio* to 0° is used, so the
  twilight sky starts from the model's own horizon-sun sky and the horizontal irradiance
  is continuous at sunrise and sunset (tests/sky/test_sky_model.py).
- **Blue shift** — the twilight zenith is lit by sunlight that grazed the ozone layer;
  ozone's Chappuis band (500–700 nm) absorbs red more than blue, which is why the twilight
  sky stays blue (Hulburt 1953, J. Opt. Soc. Am. 43, 113). Per channel the sky is
  multiplied by exp(−σ_λ N M s), s = min(depression, 6°)/6°, with the Chappuis cross-sections
  σ ≈ 4.7, 3.3, 0.7 ×10⁻²¹ cm² at 610/550/465 nm (Serdyuchenko et al. 2014, to two
  digits), an ozone column N = 300 DU = 8.07×10¹⁸ cm⁻², and M = 40 the ozone air mass of
  a ray tangent to the ground (in and out of a 25 km-high layer: 2·√(2R/h) ≈ 45). The
  factor is renormalised to unit luminance, so the fall-off above sets the brightness and
  this only the colour; at 0° it is 1 (continuity), at −6° it turns R/B down by ≈ 3.5×.
- **Below −6°** (past civil twilight) the same fall-off continues through the nautical and
  astronomical values and holds at the −18° value: a night-dark sky, not an error, so a
  time slider or a day animation can cross the night. The colour is held at −6°. No moon,
  no stars, no light pollution: "night" here means "almost black", documented as such.

This is an engineering model (shape frozen at the horizon-sun sky, one published curve for
brightness), good for lighting vegetation through dusk, not for photometry of the twilight
arch.
"""

from __future__ import annotations

import numpy as np

from lumifolia.sky.measure import LUMINANCE_REC709

CIVIL_TWILIGHT_DEG = -6.0
NIGHT_DEG = -18.0
# (sun elevation °, horizontal illuminance lx), AMS Glossary of Meteorology, geometric means
ANCHORS = (
    (0.0, float(np.sqrt(585.0 * 410.0))),
    (-6.0, float(np.sqrt(3.5 * 2.0))),
    (-12.0, 0.008),
    (-18.0, 6.6e-4),
)
_CHAPPUIS_CM2 = np.array([4.7e-21, 3.3e-21, 0.7e-21])  # 610, 550, 465 nm
_OZONE_COLUMN_CM2 = 300 * 2.687e16
_GRAZING_OZONE_AIRMASS = 40.0


def brightness(elevation_deg: float) -> float:
    """Horizontal illuminance at this (≤ 0) sun elevation relative to that at 0°: 1 at 0°,
    ≈ 5.4×10⁻³ at −6°, monotone, held constant below −18°."""
    el = float(np.clip(elevation_deg, NIGHT_DEG, 0.0))
    xs = np.array([a[0] for a in ANCHORS][::-1])
    ys = np.log10([a[1] for a in ANCHORS][::-1])
    return float(10.0 ** (np.interp(el, xs, ys) - ys[-1]))


def tint(elevation_deg: float) -> np.ndarray:
    """Per-channel (R, G, B) factor of unit luminance: 1 at 0°, bluest at −6° and below."""
    s = float(np.clip(-elevation_deg / -CIVIL_TWILIGHT_DEG, 0.0, 1.0))
    t = np.exp(-_CHAPPUIS_CM2 * _OZONE_COLUMN_CM2 * _GRAZING_OZONE_AIRMASS * s)
    return t / float(LUMINANCE_REC709 @ t)


def regime(elevation_deg: float) -> str:
    """ "day" (sun up), "twilight" (0° to −6°, civil) or "night" (below −6°)."""
    if elevation_deg > 0.0:
        return "day"
    # 1e-9°: a sun given at exactly −6° comes back from its direction as −6.000000000001°
    return "twilight" if elevation_deg >= CIVIL_TWILIGHT_DEG - 1e-9 else "night"
