"""Checks a PRT run makes before it allocates or traces: settings in range, limits, memory, cache.

Everything here raises LumifoliaError / InputFileError (the CLI turns them into one line on
stderr and exit 2) *before* the long work, so a run that cannot finish fails in a second and
leaves nothing behind.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lumifolia import limits
from lumifolia.cache import ensure_writable_dir
from lumifolia.errors import LumifoliaError

MAX_ORDER = 8
MAX_BOUNCES = 16
MIN_SAMPLES = 16
MAX_SEED = 2**63 - 1


def whole_number(name: str, value, lo: int, hi: int) -> int:
    """value as an int in lo..hi; NaN, ±Inf, fractions and non-numbers refused, naming ``name``."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise LumifoliaError(f"{name} must be a whole number, got {value!r}") from None
    if not math.isfinite(f) or f != int(f):
        raise LumifoliaError(f"{name} must be a whole number, got {value!r}")
    if not lo <= int(f) <= hi:
        raise LumifoliaError(f"{name} must be {lo}..{hi}, got {int(f)}")
    return int(f)


def validate_settings(order, samples, bounces, seed, interpolation, interpolations) -> tuple:
    """(order, samples, bounces, seed) as ints, range- and limit-checked."""
    order = whole_number("SH order", order, 1, MAX_ORDER)
    limits.check_limit("sh_order", order, "PRT")
    samples = whole_number("samples", samples, MIN_SAMPLES, 2**62)
    limits.check_limit("prt_samples", samples, "PRT --samples", flag=None)
    bounces = whole_number("bounces", bounces, 0, MAX_BOUNCES)
    seed = whole_number("seed", seed, 0, MAX_SEED)
    if interpolation not in interpolations:
        raise LumifoliaError(
            f"interpolation must be one of {interpolations}, got {interpolation!r}"
        )
    return order, samples, bounces, seed


def estimate(
    n_vertices: int,
    n_two_sided: int,
    samples: int,
    order: int,
    bounces: int,
    per_hit: int,
    chunk_rays: int,
    threads: int,
) -> dict:
    """Rays and peak bytes of a run, from its sizes (an upper bound: every ray counted a hit).

    Bounce operator: 8 bytes an entry (column, value), per_hit entries a hit, held twice while
    the chunks' records are joined; result: shadowed (n²) + interreflected (3n²) float32 per
    vertex side; bounces: three more interreflected-sized arrays; chunks in flight: 2 a thread
    at ~64 bytes a ray (origins, directions, hits, records).
    """
    rays = int(n_two_sided) * samples + (int(n_vertices) - int(n_two_sided)) * (samples // 2)
    n2 = order * order
    result = n_vertices * 2 * n2 * 4 * 4
    operator = 2 * rays * per_hit * 8 + (2 * n_vertices + 1) * 8
    bounce = 3 * n_vertices * 2 * n2 * 3 * 4 if bounces else 0
    flight = 2 * max(1, threads) * min(chunk_rays, rays) * 64
    total = result + operator + bounce + flight
    return {"rays": rays, "bytes": int(total), "output_bytes": int(result + operator // 2)}


def check_resources(est: dict, context: str) -> None:
    """Rays against ``prt_rays``; the memory estimate against the shared ``memory_mb`` limit
    and the memory available now (lumifolia.limits.check_memory)."""
    limits.check_limit("prt_rays", est["rays"], context)
    limits.check_memory(est["bytes"], context)


def check_cache_dir(folder: Path, need_bytes: int) -> None:
    """The cache folder exists (or can be made), is a folder, takes a file and has room for
    about ``need_bytes`` (lumifolia.cache.ensure_writable_dir: one line, the path, the cause)."""
    ensure_writable_dir(folder, "transfer cache folder", need_bytes)


def two_sided_count(mesh) -> int:
    return int(np.count_nonzero(mesh.two_sided))
