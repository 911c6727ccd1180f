"""Checks a PRT run makes before it allocates or traces: settings in range, limits, memory, cache.

Everything here raises LumifoliaError / InputFileError (the CLI turns them into one line on
stderr and exit 2) *before* the long work, so a run that cannot finish fails in a second and
leaves nothing behind.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from lumifolia import limits
from lumifolia.errors import InputFileError, LumifoliaError, describe_os_error

MAX_ORDER = 8
MAX_BOUNCES = 16
MIN_SAMPLES = 16
MAX_SEED = 2**63 - 1


def _physical_mb() -> int:
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2**20)
    except (ValueError, OSError, AttributeError):  # not on this platform: no physical cap
        return 1 << 30


# The estimate of one run's peak memory may use at most this (default: 80 % of this machine's
# physical memory; raise with LUMIFOLIA_MAX_PRT_MEMORY_MB).
limits.define("prt_memory_mb", max(256, int(0.8 * _physical_mb())), "MB of PRT memory (estimate)")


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
    limits.check_limit("prt_rays", est["rays"], context)
    limits.check_limit("prt_memory_mb", math.ceil(est["bytes"] / 2**20), context)


def _probe(folder: Path) -> None:
    """Create and remove a small file in folder (raises OSError when it cannot be written)."""
    with tempfile.TemporaryFile(dir=folder, prefix=".lumifolia-probe-") as f:
        f.write(b"\0" * 4096)
        f.flush()
        os.fsync(f.fileno())


def check_cache_dir(folder: Path, need_bytes: int) -> None:
    """The cache folder exists (or can be made), is a folder, takes a file and has room."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputFileError(folder, "the transfer cache path is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _probe(folder)
    except OSError as exc:
        raise InputFileError(
            folder, f"the transfer cache folder cannot be written ({describe_os_error(exc)})"
        ) from None
    free = shutil.disk_usage(folder).free
    if free < need_bytes:
        raise InputFileError(
            folder,
            f"the transfer cache folder has {free / 2**20:,.0f} MB free; this run writes about "
            f"{need_bytes / 2**20:,.0f} MB (free some space or pass another --cache-dir)",
        )


def two_sided_count(mesh) -> int:
    return int(np.count_nonzero(mesh.two_sided))
