"""Resource limits, checked before anything is allocated.

Every size, count and sample number that a user input can make large is compared with a
limit here *before* memory is allocated or work starts. Each limit has a default that fits
a laptop and can be raised by an environment variable ``LUMIFOLIA_MAX_<NAME>`` (and, where
a command has one, by a flag); the error says which limit and how to raise it.

This is the one place limits are defined: stages call ``check_limit``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from lumifolia.errors import LumifoliaError


@dataclass(frozen=True)
class Limit:
    name: str  # key, also the environment variable suffix (upper-cased)
    default: int
    what: str  # what is counted, for the message


_LIMITS: dict[str, Limit] = {}


def define(name: str, default: int, what: str) -> Limit:
    lim = Limit(name, int(default), what)
    _LIMITS[name] = lim
    return lim


# Defaults: sized for a 2-core, 8–24 GiB machine.
define("sky_pixels", 8192 * 4096, "pixels of a sky map")
define("texture_pixels", 8192 * 8192, "pixels of one texture image")
define("terrain_vertices", 4_000_000, "terrain vertices")
define("instances", 2_000_000, "plant instances in a scene")
define("table_rows", 2_000_000, "rows of a plant table")
define("prt_samples", 16384, "PRT ray directions per vertex")
define("prt_rays", 2_000_000_000, "PRT rays in one precompute (vertices × samples)")
define("sh_order", 10, "SH order")
define("env_directions", 65536, "ray directions per local environment")
define("render_pixels", 8192 * 8192, "pixels of a rendered image")
define("blades", 2_000_000, "grass blades of one procedural plant")
define("triangles", 20_000_000, "triangles of one plant model")
define("memory_mb", 16384, "MiB of memory one stage may plan to use")


class LimitError(LumifoliaError):
    """A requested size is over a stated limit."""


def limits() -> dict[str, Limit]:
    return dict(_LIMITS)


def env_var(name: str) -> str:
    return f"LUMIFOLIA_MAX_{name.upper()}"


def limit(name: str) -> int:
    """The limit in force: the environment's ``LUMIFOLIA_MAX_<NAME>`` or the default."""
    lim = _LIMITS[name]
    raw = os.environ.get(env_var(name))
    if raw is None or raw == "":
        return lim.default
    try:
        value = float(raw)
    except ValueError:
        raise LumifoliaError(f"{env_var(name)}={raw!r} is not a number") from None
    if not math.isfinite(value) or value < 1:
        raise LumifoliaError(f"{env_var(name)}={raw!r} must be a finite number ≥ 1")
    return int(value)


def check_limit(name: str, value: float, context: str = "", flag: str | None = None) -> None:
    """Raise LimitError when ``value`` exceeds the limit ``name``.

    context: what the value belongs to (a file, an option), put first in the message.
    flag: a command-line flag that raises the limit too, named in the message.
    """
    lim = _LIMITS[name]
    if not math.isfinite(float(value)):
        raise LimitError(f"{context + ': ' if context else ''}{lim.what} is {value}")
    cap = limit(name)
    if value > cap:
        how = f"set {env_var(name)}" + (f" or pass {flag}" if flag else "")
        raise LimitError(
            f"{context + ': ' if context else ''}{int(value):,} {lim.what} is over the limit of "
            f"{cap:,} ({how} to raise it)"
        )


def available_memory_bytes() -> int | None:
    """Memory this process can still get: MemAvailable, capped by RLIMIT_AS headroom.

    /proc/meminfo and the rlimit are read directly (no psutil dependency for two numbers);
    None where neither is known (non-Linux without sysconf).
    """
    avail: int | None = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError):
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, AttributeError):
            avail = None
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            used = 0
            try:
                with open("/proc/self/statm") as f:
                    used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            except (OSError, ValueError):
                pass
            headroom = max(soft - used, 0)
            avail = headroom if avail is None else min(avail, headroom)
    except (ImportError, OSError, ValueError):
        pass
    return avail


def check_memory(bytes_needed: float, what: str, flag: str | None = None) -> None:
    """Refuse, before allocating, work whose up-front estimate cannot fit.

    Compares ``bytes_needed`` (the stage's own estimate of its peak) with the ``memory_mb``
    limit and with the memory available now. ``what`` names the work (and the input that
    made it big), e.g. ``"render 8192×8192 (--width/--height)"``.
    """
    need = float(bytes_needed)
    if not math.isfinite(need) or need < 0:
        raise LimitError(f"{what}: memory estimate is {bytes_needed}")
    mib = need / 2**20
    cap = limit("memory_mb")
    if mib > cap:
        how = f"set {env_var('memory_mb')}" + (f" or pass {flag}" if flag else "")
        raise LimitError(
            f"{what}: needs about {mib:,.0f} MiB of memory, over the limit of {cap:,} MiB "
            f"({how} to raise it)"
        )
    avail = available_memory_bytes()
    if avail is not None and need > avail:
        raise LimitError(
            f"{what}: needs about {mib:,.0f} MiB of memory but only {avail / 2**20:,.0f} MiB "
            "is available (close other programs or make the input smaller)"
        )


def registry(complete: bool = False) -> dict[str, Limit]:
    """Every limit defined so far; ``complete`` first imports every lumifolia module.

    Areas define their own limits at import (``limits.define`` in their module), so the full
    list needs them imported: that is what docs/limits.md is generated from.
    """
    if complete:
        import importlib
        import pkgutil

        import lumifolia

        for info in pkgutil.walk_packages(lumifolia.__path__, "lumifolia."):
            importlib.import_module(info.name)
    return limits()


def markdown_table(entries: dict[str, Limit] | None = None) -> str:
    """The limits as a Markdown table (docs/limits.md): name, default, what, how to raise."""
    entries = limits() if entries is None else entries
    lines = [
        "| limit | default | what it counts | raise it with |",
        "|---|---:|---|---|",
    ]
    for name in sorted(entries):
        lim = entries[name]
        lines.append(f"| `{name}` | {lim.default:,} | {lim.what} | `{env_var(name)}=N` |")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m lumifolia.limits: the table for docs/limits.md
    # run as __main__ this file is a second copy of the module: use the registry the
    # other modules define into
    from lumifolia import limits as _registry

    print(_registry.markdown_table(_registry.registry(complete=True)))
