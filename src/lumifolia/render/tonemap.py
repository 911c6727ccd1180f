"""Exposure, display transform and sRGB encoding (numpy mirror of shaders/tonemap_curve.glsl).

- exposure: a linear scale before the curve. Manual: ``2**-ev`` (EV 0 = unscaled
  radiance). Automatic: ``key / L_avg`` with L_avg the log-average (geometric mean)
  luminance of the frame (Reinhard et al. 2002), key 0.18 by default.
- display transform (``display=``, default :data:`DEFAULT_DISPLAY`), scene-linear Rec.709 →
  display-linear Rec.709 in [0, 1]:

  * ``"neutral"`` (default): the Khronos PBR Neutral tone mapper, from its specification
    (KhronosGroup/ToneMapping PBR_Neutral/README.md): linear up to 0.76 after a small toe
    offset (F90 = 0.04), then a hue-preserving highlight compression (one scale on all
    channels) with a mild push towards white. Chosen by looking at the shipped skies and
    rendered scenes (docs/look.md, docs/figures/look_display_transforms.png): the sky stays
    blue with its gradation, bark stays brown, greens keep their hue; AgX looked hazy.
    Applied half a stop up (:data:`NEUTRAL_EXPOSURE`), so mid-grey lands where AgX puts it.
  * ``"agx"``: Troy Sobotka's AgX as in Filament's ``AgxToneMapper`` (no look) and
    Blender 4 / three.js: Rec.709 → Rec.2020, the inset matrix (primaries pulled towards
    white, so saturated colours desaturate towards white instead of clipping per channel),
    log2 encoding of [-12.47, +4.03] EV around 0.18, the 6th-order sigmoid polynomial,
    the outset matrix, a 2.2 power back to linear, Rec.2020 → Rec.709. Constants from
    google/filament filament/src/ToneMapper.cpp (matrices: EaryChow/AgX_LUT_Gen
    AgXBaseRec2020.py; polynomial: Wrensch, "Minimal AgX implementation", iolite-engine.com).
    Keeps hue well but, without a "look", renders our frames flat and greyish.
  * ``"aces"``: Narkowicz's 2015 per-channel fit of the ACES RRT+ODT,
    x(2.51x+0.03)/(x(2.43x+0.59)+0.14), clamped to [0, 1] (the old default: it shifts
    saturated blues to cyan because each channel is compressed on its own).

- sRGB: the IEC 61966-2-1 encoding (linear toe below 0.0031308, 1/2.4 power above).

Hand-written because no maintained Python package implements these curves; each is a few
lines of published formula, mirrored one for one in GLSL (tests/look compare the two).
"""

from __future__ import annotations

import numpy as np

from lumifolia.errors import LumifoliaError

REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])

DISPLAY_TRANSFORMS = ("neutral", "agx", "aces")
DEFAULT_DISPLAY = "neutral"
# Value of the GLSL ``DISPLAY_TRANSFORM`` define for each transform (tonemap_curve.glsl).
DISPLAY_DEFINE = {"aces": 0, "agx": 1, "neutral": 2}

# Linear Rec.709 → linear Rec.2020, from the primaries and D65 (ITU-R BT.2087 to 4 digits);
# rows sum to 1, so greys stay grey.
REC709_TO_REC2020 = np.array(
    [
        [0.627403895935, 0.329283038378, 0.043313065687],
        [0.069097289358, 0.919540395075, 0.011362315566],
        [0.016391438875, 0.088013307877, 0.895595253248],
    ]
)
REC2020_TO_REC709 = np.linalg.inv(REC709_TO_REC2020)


def _rows_to_one(m: np.ndarray) -> np.ndarray:
    # The published matrices are rounded to ~1e-7; rescaling each row to sum to exactly 1
    # keeps R = G = B inputs exactly neutral (changes every entry by < 4e-7).
    return m / m.sum(axis=1, keepdims=True)


# Filament stores these column-major (mat3f{col0, col1, col2}); here they are row-major.
AGX_INSET = _rows_to_one(
    np.array(
        [
            [0.856627153315983, 0.137318972929847, 0.11189821299995],
            [0.0951212405381588, 0.761241990602591, 0.0767994186031903],
            [0.0482516061458583, 0.101439036467562, 0.811302368396859],
        ]
    ).T
)
AGX_OUTSET = np.linalg.inv(
    _rows_to_one(
        np.array(
            [
                [0.899796955911611, 0.11142098895748, 0.11142098895748],
                [0.0871996192028351, 0.875575586156966, 0.0871996192028349],
                [0.013003424885555, 0.0130034248855548, 0.801379391839686],
            ]
        ).T
    )
)
AGX_MIN_EV = -12.47393  # log2(2^-10 · 0.18)
AGX_MAX_EV = 4.026069  # log2(2^6.5 · 0.18)
# Sigmoid polynomial, highest power first (x^7 … x^0).
AGX_POLY = (-17.86, 78.01, -126.7, 92.06, -28.72, 4.361, -0.1718, 0.002857)
# Combined matrices the GLSL applies (so both sides do the same two products).
AGX_IN = AGX_INSET @ REC709_TO_REC2020

# The default applies PBR Neutral half a stop up: scene mid-grey 0.18 then displays at 0.215
# (sRGB 0.50), where AgX and Filament put it; at the spec's own placement (0.14, sRGB 0.41)
# every frame looked half a stop darker than with the old fit (docs/look.md). Exposure only:
# the curve itself is the spec's.
NEUTRAL_EXPOSURE = 2.0**0.5
NEUTRAL_F90 = 0.04
NEUTRAL_KS = 0.8 - NEUTRAL_F90
NEUTRAL_KD = 0.15


def luminance(rgb: np.ndarray) -> np.ndarray:
    return np.asarray(rgb, np.float64) @ REC709_LUMA


def log_average_luminance(hdr: np.ndarray, eps: float = 1e-4) -> float:
    """Geometric mean of the luminance (ignores NaN/Inf pixels)."""
    y = luminance(np.maximum(np.nan_to_num(hdr, nan=0.0, posinf=0.0), 0.0))
    return float(np.exp(np.mean(np.log(y + eps))))


def exposure_scale(
    hdr: np.ndarray | None = None, ev: float | None = None, key: float = 0.18
) -> float:
    """Linear pre-curve scale: manual ``2**-ev``, or automatic (log-average luminance)"""
    if ev is not None:
        return float(2.0 ** (-ev))
    if hdr is None:
        return 1.0
    return float(key / max(log_average_luminance(hdr), 1e-8))


def aces_narkowicz(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    a, b, c, d, e = 2.51, 0.03, 2.43, 0.59, 0.14
    return np.clip((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0)


def agx(x: np.ndarray) -> np.ndarray:
    """AgX base (no look): scene-linear Rec.709 (..., 3) → display-linear Rec.709 in [0, 1]."""
    v = np.maximum(np.asarray(x, np.float64), 0.0) @ AGX_IN.T
    v = np.log2(np.maximum(v, 1e-10))
    v = np.clip((v - AGX_MIN_EV) / (AGX_MAX_EV - AGX_MIN_EV), 0.0, 1.0)
    v = np.polyval(AGX_POLY, v)
    v = v @ AGX_OUTSET.T
    v = np.power(np.maximum(v, 0.0), 2.2)
    return np.clip(v @ REC2020_TO_REC709.T, 0.0, 1.0)


def pbr_neutral(x: np.ndarray) -> np.ndarray:
    """Khronos PBR Neutral: scene-linear Rec.709 (..., 3) → display-linear Rec.709 in [0, 1]."""
    c = np.maximum(np.asarray(x, np.float64), 0.0)
    m = c.min(axis=-1, keepdims=True)
    f = np.where(m <= 2.0 * NEUTRAL_F90, m - m * m / (4.0 * NEUTRAL_F90), NEUTRAL_F90)
    c = c - f
    p = c.max(axis=-1, keepdims=True)
    d = 1.0 - NEUTRAL_KS
    pn = 1.0 - d * d / (p + d - NEUTRAL_KS)
    g = 1.0 / (NEUTRAL_KD * (p - pn) + 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = c * (pn / p) * g + pn * (1.0 - g)
    return np.clip(np.where(p <= NEUTRAL_KS, c, hi), 0.0, 1.0)


def resolve_display(display: str | None) -> str:
    """The transform's name (``None`` → the default); an unknown name is a user error."""
    name = DEFAULT_DISPLAY if display is None else str(display).lower()
    if name not in DISPLAY_TRANSFORMS:
        raise LumifoliaError(
            f"unknown display transform {display!r}; choose one of {', '.join(DISPLAY_TRANSFORMS)}"
        )
    return name


def display_curve(x: np.ndarray, display: str | None = None) -> np.ndarray:
    """Exposed scene-linear RGB (..., 3) → display-linear RGB in [0, 1] (before sRGB)."""
    name = resolve_display(display)
    if name == "aces":
        return aces_narkowicz(x)
    if name == "agx":
        return agx(x)
    return pbr_neutral(np.asarray(x, np.float64) * NEUTRAL_EXPOSURE)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0,1] → sRGB-encoded [0,1]."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def srgb_decode(s: np.ndarray) -> np.ndarray:
    s = np.clip(np.asarray(s, np.float64), 0.0, 1.0)
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def tonemap(
    hdr: np.ndarray,
    exposure: float | None = None,
    ev: float | None = None,
    key: float = 0.18,
    display: str | None = None,
) -> np.ndarray:
    """HDR radiance (H, W, 3) → display-referred sRGB in [0, 1] (float32).

    ``exposure`` (a linear scale) wins over ``ev``; with neither, exposure is automatic.
    ``display`` picks the transform (:data:`DISPLAY_TRANSFORMS`; default :data:`DEFAULT_DISPLAY`).
    """
    name = resolve_display(display)
    if exposure is None:
        exposure = exposure_scale(hdr, ev, key)
    x = (
        np.maximum(np.nan_to_num(np.asarray(hdr, np.float64), nan=0.0, posinf=65504.0), 0.0)
        * exposure
    )
    return srgb_encode(display_curve(x, name)).astype(np.float32)


def to_uint8(ldr: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(ldr) * 255.0), 0, 255).astype(np.uint8)
