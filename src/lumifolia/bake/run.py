"""``bake(scene, settings) -> BakedScene``: every offline part a frame needs, cached.

Parts, in order (each cached by a content hash of its inputs by the stage that owns it, so
an interrupted bake resumes from the parts — and, for PRT, the chunks — already on disk):

    levels      per distinct model, the level chain (``lod.levels.mesh_levels``; recomputed,
                it costs well under a second and its inputs are the model itself)
    transfer    PRT of level 0 (``transfer.run_transfer``: <cache>/transfer); coarser levels
                reprojected from it (``transfer.reproject.transfer_for_level``, not cached)
    terrain     the terrain's sky-visibility transfer (<cache>/envlight/terrain-*.npz)
    lighting    local environments → clusters → interpolation (<cache>/envlight/env-*, lighting-*)
    impostors   the far level's atlas per distinct model (<cache>/impostors)

The Scene is only read. Nothing here draws a frame: the impostor capture is the only GL use.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tqdm import tqdm

from lumifolia.bake.parts import (
    bake_impostor_part,
    bake_level_transfer,
    bake_levels,
    bake_lighting,
    bake_terrain,
    bake_transfer,
)
from lumifolia.baked import BakedScene, BakedSpecies, BakeSettings
from lumifolia.cache import default_cache_dir, ensure_writable_dir
from lumifolia.limits import check_limit, check_memory
from lumifolia.scene.types import Scene

# Bytes an instance's local environment holds at once while it is computed, clustered and
# interpolated: the per-direction radiance samples (128 directions × RGB float64) and about
# four copies of its (n², 3) float64 SH vector (local, features, cluster map, interpolated).
ENV_SAMPLE_BYTES = 128 * 3 * 8
ENV_COPIES = 4


def memory_estimate(scene: Scene, settings: BakeSettings) -> int:
    """Peak bytes of the scene-wide parts, up front (an upper bound; PRT checks its own).

    Local environments grow with the instances, impostor atlases with the distinct models;
    the terrain transfer with its vertices. Checked before any work so a scene that cannot
    fit is refused at once instead of after minutes of baking.
    """
    n2 = settings.sh_order**2
    total = 0
    if settings.local_env and scene.n_instances > 1:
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


def _plan(scene: Scene, settings: BakeSettings) -> list[str]:
    """The part names this bake runs (for the progress bar's total)."""
    parts = ["levels"]
    if settings.prt_samples > 0:
        parts.append("transfer")
    if settings.terrain_prt and scene.terrain is not None:
        parts.append("terrain")
    if settings.local_env and scene.n_instances > 1:
        parts.append("lighting")
    if settings.lod:
        parts.append("impostors")
    return parts


def bake(
    scene: Scene,
    settings: BakeSettings | None = None,
    *,
    progress: bool = False,
    cache_dir: str | Path | None = None,
    ctx=None,
) -> BakedScene:
    """Bake ``scene`` (read only) with ``settings``; every part cached under ``cache_dir``.

    cache_dir: the cache root (default ``lumifolia.cache.default_cache_dir()``); the parts
    use its subfolders transfer/, envlight/ and impostors/.
    ctx: a moderngl context for the impostor capture (default: the shared one, made when
    needed).
    """
    settings = settings or BakeSettings()
    check_limit("sh_order", settings.sh_order, "bake settings")
    check_limit("prt_samples", settings.prt_samples, "bake settings")
    check_limit("instances", scene.n_instances, f"scene {scene.name!r}")
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    check_memory(memory_estimate(scene, settings), f"baking scene {scene.name!r}")
    ensure_writable_dir(root, "bake cache folder")  # before minutes of work, not after
    plan = _plan(scene, settings)
    timings: dict[str, float] = {name: 0.0 for name in plan}
    hits: dict[str, bool] = {}
    files: dict[str, Path] = {}
    t_all = time.perf_counter()
    bar = tqdm(plan, desc="bake", unit="part", file=sys.stderr, disable=not progress, leave=False)

    # one chain per distinct model (species may share a model object)
    by_model: dict[int, BakedSpecies] = {}
    distinct = []
    for sp in scene.species:
        if id(sp.model) not in by_model:
            by_model[id(sp.model)] = BakedSpecies(sp.name, [], [], None)
            distinct.append(sp)

    bar.set_postfix_str("levels")
    t = time.perf_counter()
    for sp in distinct:
        bs = by_model[id(sp.model)]
        bs.levels = bake_levels(sp.model) if settings.lod else [sp.model]
        bs.transfers = [None] * len(bs.levels)
    timings["levels"] = time.perf_counter() - t
    bar.update(1)

    if "transfer" in plan:
        bar.set_postfix_str("transfer")
        t = time.perf_counter()
        for sp in distinct:
            bs = by_model[id(sp.model)]
            tr, cached, path = bake_transfer(bs.levels[0], settings, root / "transfer", progress)
            bs.transfers[0] = tr
            hits[f"transfer:{bs.name}:0"] = cached
            files[f"transfer:{bs.name}:0"] = path
            for k, level in enumerate(bs.levels[1:], start=1):
                if level is bs.levels[0]:
                    bs.transfers[k] = tr  # the chain fell back to the full mesh
                else:
                    bs.transfers[k] = bake_level_transfer(bs.levels[0], tr, level)
                # derived from level 0's (cached) transfer, recomputed in well under a second
                hits[f"transfer:{bs.name}:{k}"] = cached
        timings["transfer"] = time.perf_counter() - t
        bar.update(1)

    terrain = None
    if "terrain" in plan:
        bar.set_postfix_str("terrain")
        t = time.perf_counter()
        terrain, hits["terrain"], files["terrain"] = bake_terrain(
            scene, settings, root / "envlight"
        )
        timings["terrain"] = time.perf_counter() - t
        bar.update(1)

    env_sh = None
    relight_data = None
    lighting_stats: dict = {}
    if "lighting" in plan:
        bar.set_postfix_str("lighting")
        t = time.perf_counter()
        lighting = bake_lighting(scene, settings, root / "envlight", progress)
        env_sh, lighting_stats, hits["lighting"] = lighting.env_sh, lighting.stats, lighting.cached
        relight_data = lighting.relight
        files["lighting"], files["local_environments"] = lighting.files[:2]
        timings["lighting"] = time.perf_counter() - t
        bar.update(1)

    if "impostors" in plan:
        bar.set_postfix_str("impostors")
        t = time.perf_counter()
        for sp in distinct:
            bs = by_model[id(sp.model)]
            bs.impostor, hits[f"impostor:{bs.name}"], files[f"impostor:{bs.name}"] = (
                bake_impostor_part(bs.levels[0], bs.transfers[0], settings, root, ctx)
            )
        timings["impostors"] = time.perf_counter() - t
        bar.update(1)
    bar.close()
    timings["total"] = time.perf_counter() - t_all

    species = {}
    for sp in scene.species:
        shared = by_model[id(sp.model)]
        species[sp.name] = BakedSpecies(sp.name, shared.levels, shared.transfers, shared.impostor)
    baked = BakedScene(
        scene=scene,
        settings=settings,
        species=species,
        env_sh=env_sh,
        terrain_transfer=terrain,
        relight=relight_data,
        timings=timings,
        cache_hits=hits,
        report={"files": {k: str(v) for k, v in files.items()}, "lighting": lighting_stats},
    )
    return baked
