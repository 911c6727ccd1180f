"""Choosing and activating the Mitsuba 3 variant the reference renders with."""

from __future__ import annotations

import os

from lumifolia.errors import LumifoliaError

# llvm_ad_rgb JIT-compiles to vectorised CPU code (needs libLLVM ≥ 19); scalar_rgb always works.
PREFERRED_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")


def ensure_variant(variant: str | None = None) -> str:
    """Activate ``variant`` (or $LUMIFOLIA_MITSUBA_VARIANT, or the first that works).

    Registers our BSDF for it.

    Returns the active variant's name.
    """
    import mitsuba as mi  # a hard dependency (pyproject), imported late: it is slow to load
    wanted = variant or os.environ.get("LUMIFOLIA_MITSUBA_VARIANT")
    candidates = (wanted,) if wanted else PREFERRED_VARIANTS
    errors = []
    for name in candidates:
        if mi.variant() == name:
            break
        try:
            mi.set_variant(name)
            break
        except (ImportError, AttributeError, RuntimeError) as exc:
            errors.append(f"{name}: {exc}")
    else:
        raise LumifoliaError("no usable Mitsuba variant: " + "; ".join(errors))
    from lumifolia.reference import bsdf

    bsdf.register()
    return mi.variant()
