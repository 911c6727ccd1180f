"""Tasks of the bake: a key, a module-level function and its arguments.

Every task function writes its result to the shared cache (atomically, through the stage
that owns it) before it returns, and says whether it found it there: so an interrupted bake
resumes from every task that finished, under either runner. ``execute`` is what a runner
calls: it times the task and reads the process's peak resident memory (VmHWM: what this
process itself touched, unlike ru_maxrss, which a child inherits over fork+exec).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lumifolia.errors import LumifoliaError


@dataclass
class Task:
    """``fn(*args)`` → (value, from cache). Arguments may be a runner's shared handles
    (``runner.share``), which a distributed runner resolves on the worker."""

    key: str
    part: str  # the bake part it belongs to: transfer, terrain, lighting, impostors
    fn: Callable[..., tuple[Any, bool]]
    args: tuple = ()


@dataclass
class Outcome:
    key: str
    value: Any
    cached: bool
    seconds: float
    pid: int
    peak_rss_mb: float
    cpu_seconds: float = 0.0  # this process's CPU time in the task (all its threads)
    extra: dict = field(default_factory=dict)


def peak_rss_mb() -> float:
    """This process's peak resident memory in MiB (VmHWM; ru_maxrss where /proc is absent)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def execute(key: str, fn: Callable, *args) -> Outcome:
    t0, c0 = time.perf_counter(), time.process_time()
    value, cached = fn(*args)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return Outcome(key, value, bool(cached), wall, os.getpid(), peak_rss_mb(), cpu)


def task_failed(key: str, exc: BaseException) -> LumifoliaError:
    """One line naming the task: what a runner raises when a task fails."""
    if isinstance(exc, LumifoliaError):
        return exc
    return LumifoliaError(f"bake task {key} failed: {type(exc).__name__}: {exc}")


# --- the task functions (module level, so a distributed runner imports them by name) -------


def transfer_task(levels, settings, cache_dir: str):
    """PRT of one distinct model: level 0 traced (``run_transfer`` with its chunk cache),
    coarser levels reprojected from it. Value: (transfers per level, level-0 cache file)."""
    from lumifolia.bake.parts import bake_level_transfer, bake_transfer

    tr, cached, path = bake_transfer(levels[0], settings, Path(cache_dir), False)
    out = [tr]
    for level in levels[1:]:
        out.append(tr if level is levels[0] else bake_level_transfer(levels[0], tr, level))
    return (out, path), cached


def terrain_task(scene, settings, cache_dir: str):
    from lumifolia.bake.parts import bake_terrain

    tv, cached, path = bake_terrain(scene, settings, Path(cache_dir))
    return (tv, path), cached


def terrain_tile_task(base, proxies, xforms, pts, nrm, order, n_dirs, key, cache_dir, threads):
    """One tile of the terrain transfer's samples (scenes above the tiling threshold)."""
    from lumifolia.envlight.terrain_tiles import compute_tile

    r = compute_tile(base, proxies, xforms, pts, nrm, order, n_dirs, key, cache_dir, threads)
    return r, r["cached"]


def lighting_task(scene, settings, cache_dir: str):
    """The whole scene's lighting as one task (scenes below the tiling threshold)."""
    from lumifolia.bake.parts import bake_lighting

    part = bake_lighting(scene, settings, Path(cache_dir), False)
    return part, part.cached


def tile_task(base, proxies, xforms, receivers, settings: dict, key: str, cache_dir: str, threads):
    from lumifolia.envlight.tiles import compute_tile

    r = compute_tile(base, proxies, xforms, receivers, settings, key, cache_dir, threads)
    return r, r["cached"]


def interpolate_task(view, labels, tile_path: str, key: str, cache_dir: str, k: int):
    from lumifolia.envlight.tiles import interpolate_tile

    r = interpolate_tile(view, labels, tile_path, key, cache_dir, k)
    return r, r["cached"]


def volume_task(model, cache_dir: str, threads):
    """The crown-interior visibility volume of one model's level 0 (``bake/volume_part``'s
    resolution and samples; cached by ``transfer.volume.compute_volume``)."""
    from lumifolia.bake.volume_part import VOLUME_ORDER, VOLUME_RESOLUTION, VOLUME_SAMPLES
    from lumifolia.transfer.volume import compute_volume

    vol = compute_volume(
        model,
        resolution=VOLUME_RESOLUTION,
        order=VOLUME_ORDER,
        samples=VOLUME_SAMPLES,
        cache_dir=cache_dir,
        progress=False,
        threads=threads or 2,
    )
    return vol, vol.cached


def impostor_task(model, transfer, settings, root: str):
    """The far level's atlas of one model (GL: the worker's own EGL context)."""
    from lumifolia.bake.parts import bake_impostor_part

    atlas, cached, path = bake_impostor_part(model, transfer, settings, Path(root), None)
    return (atlas, path), cached
