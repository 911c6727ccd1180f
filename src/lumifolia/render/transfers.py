"""Where the renderer gets PRT transfer from: lumifolia.transfer (cached on disk), per species.

Models without a transfer (prt off, or the PRT stage missing) fall back to unshadowed
SH irradiance — the clamped cosine about each vertex normal (resources.unshadowed_transfer).
"""

from __future__ import annotations

import logging

import numpy as np

from lumifolia.render.settings import RenderSettings
from lumifolia.scene.types import Scene
from lumifolia.transfer.types import Transfer

log = logging.getLogger(__name__)


def transfers_for(
    scene: Scene, settings: RenderSettings, progress: bool = True
) -> dict[str, Transfer | None]:
    """Transfer per species name (once per distinct model; cached by lumifolia.transfer)."""
    if settings.mode != "full" or not settings.prt:
        return {sp.name: None for sp in scene.species}
    try:
        from lumifolia.transfer import compute_transfer
    except ImportError:  # PRT stage not installed: unshadowed fallback
        log.warning(
            "lumifolia.transfer unavailable: rendering without PRT (unshadowed SH irradiance)"
        )
        return {sp.name: None for sp in scene.species}
    by_model: dict[int, Transfer] = {}
    out: dict[str, Transfer | None] = {}
    for sp in scene.species:
        key = id(sp.model)
        if key not in by_model:
            by_model[key] = compute_transfer(
                sp.model,
                order=settings.sh_order,
                samples=settings.prt_samples,
                bounces=settings.prt_bounces,
                progress=progress,
            )
        out[sp.name] = by_model[key]
    return out


def terrain_transfer_for(scene: Scene, settings: RenderSettings) -> np.ndarray | None:
    """The terrain's per-vertex sky-visibility transfer (V, n²) when lumifolia.envlight has one."""
    if (
        not (settings.terrain_prt and settings.prt and settings.mode == "full")
        or scene.terrain is None
    ):
        return None
    try:
        from lumifolia.envlight import terrain_transfer  # type: ignore[attr-defined]
    except ImportError:
        return None
    t = np.asarray(terrain_transfer(scene, settings.sh_order), np.float32)
    if t.ndim != 2 or t.shape[0] != scene.terrain.positions.shape[0]:
        log.warning(
            "terrain transfer has shape %s for %d vertices: ignored",
            t.shape,
            scene.terrain.positions.shape[0],
        )
        return None
    return t
