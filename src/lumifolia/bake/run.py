"""``bake(scene, settings) -> BakedScene``: every offline part a frame needs, cached.

Parts, in order (each cached by a content hash of its inputs by the stage that owns it, so
an interrupted bake resumes from the parts — and, for PRT, the chunks — already on disk):

    levels      per distinct model, the level chain (``lod.levels.mesh_levels``; recomputed,
                it costs well under a second and its inputs are the model itself)
    transfer    PRT of level 0 (``transfer.run_transfer``: <cache>/transfer); coarser levels
                reprojected from it (``transfer.reproject.transfer_for_level``, not cached)
    terrain     the terrain's sky-visibility transfer (<cache>/envlight/terrain-*.npz; above the
                tiling threshold per 200 m tile of terrain samples with the plants within a
                50 m halo, ``envlight.terrain_tiles``: <cache>/envlight/terrain-tile-*.npz)
    lighting    local environments → clusters → interpolation (<cache>/envlight/env-*, lighting-*)
    impostors   the far level's atlas per distinct model (<cache>/impostors)
    volume      with ``crown_volume=True`` and PRT on: the crown-interior visibility volume per
                distinct model (``bake.volume_part``'s grid; <cache>/transfer/volume, where
                ``lumifolia compare``'s ``add_volumes`` finds it), which the renderer applies
                with ``RenderSettings.crown_volume``

The parts run as tasks (``lumifolia.bake.engine``): PRT per distinct model, the terrain (per
tile for large scenes), the lighting per tile of instances (``envlight.tiles``; one task for
scenes below the tiling threshold), then impostors per model and interpolation per tile.
``engine="local"`` runs them here in order, ``engine="ray"`` as Ray tasks; both run the same
tasks on the same inputs, so the arrays are the same (tested, tests/bake/test_engine.py).

The Scene is only read. Nothing here draws a frame: the impostor capture is the only GL use.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tqdm import tqdm

from lumifolia.bake.engine.tasks import Outcome, peak_rss_mb
from lumifolia.bake.parts import bake_levels, bake_relight, bake_sun_gains
from lumifolia.baked import BakedScene, BakedSpecies, BakeSettings
from lumifolia.cache import default_cache_dir, ensure_writable_dir
from lumifolia.errors import LumifoliaError
from lumifolia.limits import check_limit, check_memory
from lumifolia.scene.types import Scene

# Bytes an instance's local environment holds at once while it is computed, clustered and
# interpolated: the per-direction radiance samples (128 directions × RGB float64) and about
# four copies of its (n², 3) float64 SH vector (local, features, cluster map, interpolated).
ENV_SAMPLE_BYTES = 128 * 3 * 8
ENV_COPIES = 4
# tiled lighting: receiver and member indices (int64, members ≈ 2.25× receivers with a 50 m
# halo on 200 m tiles) and the member transforms of the plan (float32 4×4)
TILE_PLAN_BYTES = 8 * 4 + 64 * 3
TILE_INSTANCES_MAX = 40_000  # a dense tile's receivers (meadow_1m: ~10k)


def memory_estimate(scene: Scene, settings: BakeSettings) -> int:
    """Peak bytes of the scene-wide parts, up front (an upper bound; PRT checks its own).

    Local environments grow with the instances, impostor atlases with the distinct models;
    the terrain transfer with its vertices. Checked before any work so a scene that cannot
    fit is refused at once instead of after minutes of baking.
    """
    n2 = settings.sh_order**2
    total = 0
    if settings.local_env and scene.n_instances > 1:
        from lumifolia.bake.engine.lighting import tiled

        if tiled(scene):
            # streamed by tile: the driver holds one float32 environment per instance (the
            # result) and the tile plan's indices; a tile's working set is one task's
            total += scene.n_instances * (n2 * 3 * 4 + TILE_PLAN_BYTES)
            total += TILE_INSTANCES_MAX * (ENV_SAMPLE_BYTES + ENV_COPIES * n2 * 3 * 8)
        else:
            total += scene.n_instances * (ENV_SAMPLE_BYTES + ENV_COPIES * n2 * 3 * 8)
    if settings.terrain_prt and scene.terrain is not None:
        v = int(scene.terrain.positions.shape[0])
        total += v * (64 * 3 * 8 + n2 * 8)  # 64 directions a vertex, float64, and its vector
    if settings.lod:
        models = {id(sp.model) for sp in scene.species}
        texels = (settings.impostor_grid * settings.impostor_px) ** 2
        # 2× supersampled float32 RGBA capture targets (3 atlases) plus the kept copies
        total += len(models) * texels * (4 * 3 * 4 * 4 + 3 * 4 * 4)
    return int(total)


def _plan(scene: Scene, settings: BakeSettings, crown_volume: bool = False) -> list[str]:
    """The part names this bake runs."""
    parts = ["levels"]
    if settings.prt_samples > 0:
        parts.append("transfer")
        if crown_volume:  # the volume is a ratio applied to the PRT: nothing to apply without
            parts.append("volume")
    if settings.terrain_prt and scene.terrain is not None:
        parts.append("terrain")
    if settings.local_env and scene.n_instances > 1:
        parts.append("lighting")
    if settings.lod:
        parts.append("impostors")
    return parts


class _Progress:
    """Finished tasks: a tqdm bar on stderr (progress=True) and/or a callback(outcome, done,
    total) (progress=callable; raising in it interrupts the bake like Ctrl-C)."""

    def __init__(self, progress, total: int):
        self.cb = progress if callable(progress) else None
        self.bar = tqdm(
            total=total,
            desc="bake",
            unit="task",
            file=sys.stderr,
            leave=False,
            disable=progress is not True,
        )
        self.done = 0
        self.total = total

    def add(self, n: int) -> None:
        self.total += n
        self.bar.total = self.total
        self.bar.refresh()

    def __call__(self, o: Outcome) -> None:
        self.done += 1
        self.bar.set_postfix_str(o.key, refresh=False)
        self.bar.update(1)
        if self.cb is not None:
            self.cb(o, self.done, self.total)

    def close(self) -> None:
        self.bar.close()


def bake(
    scene: Scene,
    settings: BakeSettings | None = None,
    *,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress=False,
    cache_dir: str | Path | None = None,
    ctx=None,
    crown_volume: bool = False,
) -> BakedScene:
    """Bake ``scene`` (read only) with ``settings``; every part cached under ``cache_dir``.

    engine: ``"local"`` (this process, in order; the default, no Ray) or ``"ray"`` (Ray tasks:
    ``address`` joins a running cluster, else a local one of ``workers`` CPUs, default all).
    The results do not depend on the engine. progress: True for a bar on stderr, or a
    callable(outcome, done, total) called after each finished task.
    cache_dir: the cache root (default ``lumifolia.cache.default_cache_dir()``); the parts
    use its subfolders transfer/, envlight/ and impostors/ — on a cluster a shared folder.
    ctx: a moderngl context for the impostor capture under the local engine (default: the
    shared one, made when needed; Ray workers make their own).
    crown_volume: also bake each species' crown-interior visibility volume (with PRT on), the
    per-fragment occlusion ``RenderSettings.crown_volume`` applies in full mode. Off by
    default: it costs 2–3 CPU s a small model and more on real crowns (docs/bake.md), which
    library callers and tests of other parts need not pay; ``lumifolia bake --crown-volume``,
    and render/compare pass ``RenderSettings.crown_volume``.
    """
    from lumifolia.bake.engine import make_runner

    settings = settings or BakeSettings()
    check_limit("sh_order", settings.sh_order, "bake settings")
    check_limit("prt_samples", settings.prt_samples, "bake settings")
    check_limit("instances", scene.n_instances, f"scene {scene.name!r}")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise LumifoliaError(f"bake workers must be a whole number ≥ 1, not {workers!r}")
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    check_memory(memory_estimate(scene, settings), f"baking scene {scene.name!r}")
    ensure_writable_dir(root, "bake cache folder")  # before minutes of work, not after
    t_all = time.perf_counter()
    with make_runner(engine, address, workers) as runner:
        baked = _bake(scene, settings, runner, root, progress, ctx, crown_volume)
    baked.timings["total"] = time.perf_counter() - t_all
    rep = baked.report["engine"]
    rep["peak_rss_mb"] = round(peak_rss_mb(), 1)
    return baked


def _bake(scene, settings, runner, root: Path, progress, ctx, crown_volume=False) -> BakedScene:
    from lumifolia.bake.engine import Task
    from lumifolia.bake.engine.lighting import TiledLighting, tiled
    from lumifolia.bake.engine.tasks import (
        impostor_task,
        lighting_task,
        terrain_task,
        transfer_task,
        volume_task,
    )
    from lumifolia.bake.engine.terrain import TiledTerrain
    from lumifolia.bake.engine.terrain import tiled as terrain_tiled

    plan = _plan(scene, settings, crown_volume)
    timings: dict[str, float] = {name: 0.0 for name in plan}
    hits: dict[str, bool] = {}
    files: dict[str, Path | str] = {}

    # one chain per distinct model (species may share a model object)
    by_model: dict[int, BakedSpecies] = {}
    distinct = []
    for sp in scene.species:
        if id(sp.model) not in by_model:
            by_model[id(sp.model)] = BakedSpecies(sp.name, [], [], None)
            distinct.append(sp)

    t = time.perf_counter()
    for sp in distinct:
        bs = by_model[id(sp.model)]
        bs.levels = bake_levels(sp.model) if settings.lod else [sp.model]
        bs.transfers = [None] * len(bs.levels)
        bs.sun_gain = bake_sun_gains(bs.levels, root)  # lod.sun: level k's sun vs level 0's
    timings["levels"] = time.perf_counter() - t

    # stage 1: everything that needs only the scene
    tasks: list[Task] = []
    if "transfer" in plan:
        for sp in distinct:
            bs = by_model[id(sp.model)]
            args = (bs.levels, settings, str(root / "transfer"))
            tasks.append(Task(f"transfer:{bs.name}", "transfer", transfer_task, args))
    if "volume" in plan:
        for sp in distinct:
            bs = by_model[id(sp.model)]
            args = (bs.levels[0], str(root / "transfer"), runner.threads)
            tasks.append(Task(f"volume:{bs.name}", "volume", volume_task, args))
    shared_scene = None
    lighting = None
    terrain_tiles = None
    if "lighting" in plan:
        (root / "envlight").mkdir(parents=True, exist_ok=True)
        if tiled(scene):
            lighting = TiledLighting(scene, settings, runner, root / "envlight")
    if "terrain" in plan:
        (root / "envlight").mkdir(parents=True, exist_ok=True)
        if terrain_tiled(scene):
            # per tile of terrain samples, with the plants within its halo: no task holds them all
            shared = None if lighting is None else lighting.shared
            terrain_tiles = TiledTerrain(scene, settings, runner, root / "envlight", shared=shared)
            tasks += terrain_tiles.tasks()
        else:
            shared_scene = runner.share(scene)
            args = (shared_scene, settings, str(root / "envlight"))
            tasks.append(Task("terrain", "terrain", terrain_task, args))
    if "lighting" in plan:
        if lighting is not None:
            tasks += lighting.tile_tasks()
        else:
            shared_scene = shared_scene if shared_scene is not None else runner.share(scene)
            args = (shared_scene, settings, str(root / "envlight"))
            tasks.append(Task("lighting", "lighting", lighting_task, args))
    n_second = (len(distinct) if "impostors" in plan else 0) + (
        len(lighting.tiles) if lighting is not None else 0
    )
    bar = _Progress(progress, len(tasks) + n_second)
    try:
        done = runner.run(tasks, bar)

        # stage 2: what needs stage 1's results (impostors the transfer, interpolation the
        # merged clustering)
        tasks2: list[Task] = []
        if "impostors" in plan:
            for sp in distinct:
                bs = by_model[id(sp.model)]
                tr = done[f"transfer:{bs.name}"].value[0][0] if "transfer" in plan else None
                args = (bs.levels[0], tr, settings, str(root))
                tasks2.append(Task(f"impostor:{bs.name}", "impostors", impostor_task, args))
        if lighting is not None:
            tasks2 += lighting.interpolation_tasks(done)

        def on_done(o: Outcome) -> None:
            if o.key.startswith("lighting:interpolate:"):
                lighting.take(o)
            bar(o)

        if ctx is not None and runner.name == "local":
            # the caller's GL context for the capture (local engine only: one process)
            for i, tk in enumerate(tasks2):
                if tk.fn is impostor_task:
                    tasks2[i] = Task(tk.key, tk.part, _impostor_with_ctx(ctx), tk.args)
        done.update(runner.run(tasks2, on_done))
    finally:
        bar.close()

    part_of = {tk.key: tk.part for tk in tasks + tasks2}
    for key, o in done.items():
        timings[part_of[key]] = timings.get(part_of[key], 0.0) + o.seconds

    for sp in distinct:
        bs = by_model[id(sp.model)]
        if "transfer" in plan:
            o = done[f"transfer:{bs.name}"]
            bs.transfers, files[f"transfer:{bs.name}:0"] = o.value
            for k in range(len(bs.levels)):
                # levels ≥ 1 are derived from level 0's (cached) transfer in well under a second
                hits[f"transfer:{bs.name}:{k}"] = o.cached
        if "impostors" in plan:
            o = done[f"impostor:{bs.name}"]
            (bs.impostor, files[f"impostor:{bs.name}"]), hits[f"impostor:{bs.name}"] = (
                o.value,
                o.cached,
            )

    for sp in distinct:
        if "volume" in plan:
            bs = by_model[id(sp.model)]
            o = done[f"volume:{bs.name}"]
            bs.volume, hits[f"volume:{bs.name}"] = o.value, o.cached

    terrain = None
    if "terrain" in plan:
        if terrain_tiles is not None:
            terrain, tfiles, hits["terrain"] = terrain_tiles.result(done)
            files.update(tfiles)
        else:
            o = done["terrain"]
            (terrain, files["terrain"]), hits["terrain"] = o.value, o.cached

    env_sh, relight_data, lighting_stats = None, None, {}
    if "lighting" in plan:
        if lighting is not None:
            env_sh, lighting_stats, lfiles = lighting.result(done)
            files.update(lfiles)
            # the operator over the merged clustering (driver side; None with relight off)
            relight_data = bake_relight(
                scene, settings, root / "envlight", lighting.merged, progress=progress is True
            )
            mine = [o.cached for k, o in done.items() if k.startswith("lighting:")]
            hits["lighting"] = all(mine)
        else:
            o = done["lighting"]
            part = o.value
            env_sh, lighting_stats, hits["lighting"] = part.env_sh, part.stats, part.cached
            relight_data = part.relight
            files["lighting"], files["local_environments"] = part.files[:2]

    species = {}
    for sp in scene.species:
        shared = by_model[id(sp.model)]
        species[sp.name] = BakedSpecies(
            sp.name,
            shared.levels,
            shared.transfers,
            shared.impostor,
            shared.volume,
            shared.sun_gain,
        )
    workers_rss: dict[int, float] = {}
    for o in done.values():
        workers_rss[o.pid] = max(workers_rss.get(o.pid, 0.0), o.peak_rss_mb)
    return BakedScene(
        scene=scene,
        settings=settings,
        species=species,
        env_sh=env_sh,
        terrain_transfer=terrain,
        relight=relight_data,
        timings=timings,
        cache_hits=hits,
        report={
            "files": {k: str(v) for k, v in files.items() if v is not None},
            "lighting": lighting_stats,
            "terrain": {} if terrain_tiles is None else terrain_tiles.stats(),
            "engine": {
                "engine": runner.name,
                "workers": runner.workers,
                "tasks": len(done),
                "resumed_tasks": sum(o.cached for o in done.values()),
                "task_seconds": {k: round(o.seconds, 3) for k, o in done.items()},
                "cpu_seconds": {
                    part: round(
                        sum(o.cpu_seconds for k, o in done.items() if part_of[k] == part), 3
                    )
                    for part in set(part_of.values())
                },
                "worker_peak_rss_mb": {str(p): round(v, 1) for p, v in workers_rss.items()},
            },
        },
    )


def _impostor_with_ctx(ctx):
    def impostor_task_ctx(model, transfer, settings, root):
        from lumifolia.bake.parts import bake_impostor_part

        atlas, cached, path = bake_impostor_part(model, transfer, settings, Path(root), ctx)
        return (atlas, path), cached

    return impostor_task_ctx
