"""A BakedScene summed up as plain numbers (what ``lumifolia bake --json`` prints)."""

from __future__ import annotations

from pathlib import Path

from lumifolia.baked import BakedScene


def bytes_on_disk(files: dict[str, str]) -> int:
    """Bytes of the distinct cache files a bake rests on (PRT partial chunks excluded)."""
    seen = {Path(f) for f in files.values() if f}
    return int(sum(p.stat().st_size for p in seen if p.is_file()))


def summary(baked: BakedScene) -> dict:
    files = baked.report.get("files", {})
    lighting = baked.report.get("lighting", {})
    levels = {id(m) for bs in baked.species.values() for m in bs.levels}
    hits = dict(baked.cache_hits)
    # per part: how many of its pieces came from the cache ("3/4 cached")
    parts: dict[str, str] = {}
    for name in ("transfer", "terrain", "lighting", "impostor", "volume"):
        mine = [v for k, v in hits.items() if k == name or k.startswith(name + ":")]
        if mine:
            parts["impostors" if name == "impostor" else name] = (
                f"{sum(mine)}/{len(mine)} from cache"
            )
    eng = baked.report.get("engine", {})
    return {
        "scene": baked.scene.name,
        # how it ran (the arrays do not depend on it): runner, its CPUs, tasks and how many
        # came from the cache, the driver's and each worker process's peak resident memory
        "engine": eng.get("engine", "local"),
        "workers": int(eng.get("workers", 1)),
        "tasks": int(eng.get("tasks", 0)),
        "resumed_tasks": int(eng.get("resumed_tasks", 0)),
        "peak_rss_mb": float(eng.get("peak_rss_mb", 0.0)),
        "worker_peak_rss_mb": dict(eng.get("worker_peak_rss_mb", {})),
        # CPU seconds per part, summed over its tasks' processes (wall time overlaps under Ray)
        "cpu_seconds": dict(eng.get("cpu_seconds", {})),
        "seconds": dict(baked.timings),
        "cache_hits": hits,
        "parts": parts,
        "counts": {
            "species": len(baked.species),
            "distinct_models": len({id(bs.levels[0]) for bs in baked.species.values()}),
            "levels": len(levels),
            "instances": baked.scene.n_instances,
            "clusters": int(lighting.get("clusters", 0)),
            "terrain_vertices": 0
            if baked.terrain_transfer is None
            else int(baked.terrain_transfer.shape[0]),
        },
        "lighting": {
            k: lighting[k]
            for k in (
                "irradiance_rel_error_mean",
                "irradiance_rel_error_max",
                "storage_ratio",
                "tiles",
                "tile_size_m",
                "halo_m",
            )
            if k in lighting
        },
        # tiled terrain transfer (scenes above the tiling threshold): tiles, size, halo
        "terrain": dict(baked.report.get("terrain", {})),
        "bytes_on_disk": bytes_on_disk(files),
        "files": files,
        "settings": dict(baked.settings.__dict__),
    }
