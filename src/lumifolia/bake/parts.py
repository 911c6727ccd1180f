"""The bake's parts, one function each: compute (or load from the owning stage's cache) one
thing and say whether it came from the cache. See :mod:`lumifolia.bake.run` for the order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia.baked import BakeSettings
from lumifolia.envlight.prepare import compute_terrain_transfer, scene_lighting_part
from lumifolia.envlight.relight import RelightData
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.lod.levels import mesh_levels
from lumifolia.plants.model import PlantModel
from lumifolia.scene.types import Scene
from lumifolia.transfer.compute import run_transfer
from lumifolia.transfer.types import Transfer

# Ray directions per terrain vertex and per local environment: the envlight stage's own
# defaults (docs/scenes.md measures them), not separate bake settings.
TERRAIN_DIRECTIONS = 64
ENV_DIRECTIONS = 128


def bake_levels(model: PlantModel) -> list[PlantModel]:
    """The level chain's meshes (level 0 = the model itself)."""
    return mesh_levels(model)


def bake_sun_gains(levels: list[PlantModel], cache_dir: Path) -> np.ndarray:
    """(levels, 2, SUN_GRID²) float32: per level the ratio of level 0's seen sun light to its
    own over the sun grid, [0] self-shadowed, [1] unshadowed (``lod.sun.sun_gain_table``;
    ray cast, cached under <cache>/lod/); ones for level 0."""
    from lumifolia.lod.sun import sun_gain_table

    return np.stack([sun_gain_table(levels[0], m, cache_dir) for m in levels]).astype(np.float32)


def bake_transfer(
    level: PlantModel, settings: BakeSettings, cache_dir: Path, progress: bool
) -> tuple[Transfer, bool, Path]:
    """PRT for one level mesh: (transfer, from cache, cache file)."""
    run = run_transfer(
        level,
        order=settings.sh_order,
        samples=settings.prt_samples,
        bounces=settings.prt_bounces,
        cache_dir=cache_dir,
        progress=progress,
    )
    return run.transfer, bool(run.cached), Path(run.cache_path)


def bake_level_transfer(level0: PlantModel, transfer0: Transfer, level: PlantModel) -> Transfer:
    """Transfer for a coarser level's vertices, reprojected from level 0's.

    ``transfer.reproject.transfer_for_level`` (k-nearest gather, crown mean matched to level
    0): docs/prt.md measured it against recomputing on the level's own mesh — exact crown
    means where recomputing is 12–33 % too bright in the leaves, and 20–30× faster (so it is
    not cached: it is derived from the cached level-0 transfer in a fraction of a second).
    """
    from lumifolia.transfer.reproject import transfer_for_level

    return transfer_for_level(level0, transfer0, level)


def bake_terrain(
    scene: Scene, settings: BakeSettings, cache_dir: Path
) -> tuple[np.ndarray, bool, Path | None]:
    """The terrain's (V, n²) transfer, whether it came from the cache, its cache file."""
    tv, cached, path = compute_terrain_transfer(
        scene, settings.sh_order, TERRAIN_DIRECTIONS, cache_dir=cache_dir
    )
    return np.asarray(tv, np.float32), cached, path


@dataclass
class LightingPart:
    """What the lighting part hands the bake.

    env_sh: interpolated local environments per species; stats: the clustering's numbers;
    cached: whether it came from the cache; files: its cache files; relight: data to relight
    the environments under another sky without a re-bake (``lumifolia.bake.relight``;
    ``envlight.relight.RelightData``), or None when the bake did not keep it
    (``BakeSettings.relight`` off).
    """

    env_sh: dict[str, np.ndarray]
    stats: dict
    cached: bool
    files: list[Path]
    relight: RelightData | None = None
    extra: dict = field(default_factory=dict)


def bake_lighting(
    scene: Scene, settings: BakeSettings, cache_dir: Path, progress: bool, operator: bool = True
) -> LightingPart:
    """Interpolated local environments per species, the clustering's numbers, whether from
    the cache, the cache files, and (``settings.relight``) the relighting operator.

    A relightable bake (``settings.relight``) clusters on the sky-independent signature
    (envlight/signature.py), so bakes under every sky share clusters and weights;
    ``operator=False`` keeps that clustering but skips the operator (``bake.relight``'s
    re-run of a relightable bake whose operator is gone)."""
    r = scene_lighting_part(
        scene,
        settings.sh_order,
        n_dirs=ENV_DIRECTIONS,
        cache_dir=cache_dir,
        progress=progress,
        relight=settings.relight and operator,
        relight_members=settings.relight_members,
        relightable=settings.relight,
        sun_directions=SunDirections.for_settings(settings.relight_suns),
    )
    stats = dict(r.stats)
    if r.relight is not None:
        stats["relight"] = dict(r.relight.stats)
    return LightingPart(
        {k: np.asarray(v, np.float32) for k, v in r.env_sh.items()},
        stats,
        r.cached,
        r.files,
        relight=r.relight,
    )


def bake_relight(
    scene: Scene,
    settings: BakeSettings,
    cache_dir: Path,
    clustering,
    k: int = 8,
    progress: bool = False,
) -> RelightData | None:
    """The relighting operator for environments clustered elsewhere — the tiled engine's
    merged clustering (bake/engine/lighting.py) — or None with ``settings.relight`` off.

    Same data and cache file as the one :func:`bake_lighting` returns for an untiled scene
    (``envlight.prepare.build_relight``: one vector-valued ray pass over up to
    ``settings.relight_members`` representatives per cluster against the whole scene).
    ``k``: the interpolation's neighbour count the environments were blended with.
    """
    if not settings.relight or scene.n_instances == 0:
        return None
    from lumifolia.envlight.prepare import (
        build_relight,
        choose_mode,
        instance_positions,
        scene_proxies,
    )

    mode = choose_mode(scene)
    rd, *_ = build_relight(
        scene,
        scene_proxies(scene),
        clustering,
        instance_positions(scene),
        settings.sh_order,
        ENV_DIRECTIONS,
        mode,
        k,
        Path(cache_dir),
        progress,
        members=settings.relight_members,
        sun_directions=SunDirections.for_settings(settings.relight_suns),
    )
    return rd


def bake_impostor_part(
    model: PlantModel, transfer: Transfer | None, settings: BakeSettings, root: Path, ctx=None
):
    """The impostor atlas of one model: (atlas, from cache, cache file).

    The renderer's capture (``render.impostor_capture``; the bake's only GL use) with the
    level-0 transfer, so the atlas carries baked transfer per texel; it caches under
    <root>/impostors by a content hash of model, settings and transfer.
    """
    from lumifolia.lod.impostor import TRANSFER_ORDER, impostor_hash
    from lumifolia.render.impostor_capture import bake_impostor

    if transfer is not None and transfer.order < TRANSFER_ORDER:
        transfer = None  # too low an order to carry: the atlas is lit without it
    grid, px = settings.impostor_grid, settings.impostor_px
    path = root / "impostors" / f"{impostor_hash(model, grid, px, transfer)[:24]}.npz"
    before = path.stat().st_mtime_ns if path.is_file() else None
    atlas = bake_impostor(model, transfer, grid, px, ctx=ctx, cache_dir=root)
    # the capture says nothing about its cache: the file it left unchanged was a hit
    cached = before is not None and path.is_file() and path.stat().st_mtime_ns == before
    return atlas, cached, path
