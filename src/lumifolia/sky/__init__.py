"""Skies: HDR io, sun extraction, physical sky, and the SkyLight every scene is lit by.

    load_skylight(path)              file → validate → extract sun → SH of the residual
    skylight_from_image(img)         the same for an array already in memory
    physical_sky(...) / physical_skylight(...)   a clear sky for a sun direction or place+time
    default_sky_path()               the CC0 Poly Haven sky shipped with the package

Nothing here is cached: loading, extracting and projecting a 1k sky takes ≈ 0.1 s
(docs/benchmarks.md), less than hashing and reading a cache would save.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from lumifolia.limits import check_memory
from lumifolia.sky.hdr_io import SkyDataWarning, load_hdr, validate_sky, write_hdr
from lumifolia.sky.measure import irradiance_on_planes
from lumifolia.sky.physical import physical_sky, physical_skylight, solar_position
from lumifolia.sky.sun import extract_sun
from lumifolia.sky.types import SkyLight, Sun

DEFAULT_SKY = "kloofendal_48d_partly_cloudy_puresky_1k.hdr"
SKYLIGHT_BYTES_PER_PIXEL = 32

__all__ = [
    "SkyDataWarning",
    "SkyLight",
    "Sun",
    "default_sky_path",
    "extract_sun",
    "irradiance_on_planes",
    "load_hdr",
    "load_skylight",
    "physical_sky",
    "physical_skylight",
    "skylight_from_image",
    "solar_position",
    "validate_sky",
    "write_hdr",
]


def default_sky_path() -> Path:
    """Path of the sky shipped in the package (Poly Haven, CC0; see data/skies/CREDITS.txt)."""
    return Path(str(resources.files("lumifolia") / "data" / "skies" / DEFAULT_SKY))


def skylight_from_image(
    img: np.ndarray, sh_order: int = 5, source: str | Path | None = None, **extract_options
) -> SkyLight:
    """Validate an equirect image, split off its sun and project the residual onto SH.

    ``meta`` holds what the sun search found (``meta["sun_search"]``).
    """
    from lumifolia import sh

    if int(sh_order) < 1:
        raise ValueError(f"sh_order must be ≥ 1, got {sh_order}")
    img = validate_sky(img, source if source is not None else "<image>")
    h, w = img.shape[:2]
    # measured (docs/limits.md): the sun search holds luminance, labels and the residual,
    # ≈ 32 bytes a pixel on top of the image
    check_memory(
        h * w * SKYLIGHT_BYTES_PER_PIXEL, f"{source or '<image>'}: sun and SH of a {w}×{h} sky"
    )
    details: dict = {}
    sun, residual = extract_sun(img, details=details, **extract_options)
    coeffs = sh.project_equirect(residual, int(sh_order))
    return SkyLight(
        sun=sun,
        residual=residual,
        sh=coeffs,
        sh_order=int(sh_order),
        source=Path(source) if source is not None else None,
        meta={"sun_search": details},
    )


def load_skylight(
    path: str | Path, sh_order: int = 5, strict: bool = False, **extract_options
) -> SkyLight:
    """Load a sky file and turn it into a SkyLight (sun + residual + order-``sh_order`` SH)."""
    img = load_hdr(path, strict=strict)
    return skylight_from_image(img, sh_order=sh_order, source=path, **extract_options)
