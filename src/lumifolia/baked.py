"""BakedScene: everything the offline bake computes for a scene, as plain data.

This is the contract between the bake (``lumifolia.bake``, which computes and caches it)
and the renderer (``lumifolia.render``, which only reads it). It sits low in the layer
stack: it imports data types only, so the renderer can read a bake without importing the
code that makes one, and the bake never imports the renderer's frame code.

The renderer never changes a BakedScene nor the Scene inside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from lumifolia.plants.model import PlantModel
from lumifolia.scene.types import Scene
from lumifolia.transfer.types import Transfer

if TYPE_CHECKING:  # the atlas data type lives with the LOD policy (numpy only)
    from lumifolia.envlight.relight import RelightData
    from lumifolia.lod.impostor import ImpostorAtlas
    from lumifolia.transfer.volume import TransferVolume

Quality = Literal["draft", "final"]


@dataclass(frozen=True)
class BakeSettings:
    """What the bake computes and how precisely.

    sh_order: SH order of transfers and environments (n² coefficients).
    prt_samples / prt_bounces: PRT ray directions per vertex and interreflection bounces.
    local_env: per-instance local environments (terrain + neighbours) for scenes with
        several instances; off = every instance sees the open sky.
    terrain_prt: the terrain's per-vertex sky-visibility transfer.
    lod: bake the level chain (simplified meshes with their own transfer, impostors).
    impostor_grid / impostor_px: views per side of the hemi-octahedral grid, pixels a view.
    relight: keep the lighting part's relighting operator (``BakedScene.relight``), so
        ``lumifolia.bake.relight.relight`` puts the bake under another sky or hour in well
        under a second instead of a lighting run. Off by default: building it costs 1.6–5×
        the lighting part (docs/relight.md), which a single still does not need (one relight
        without it re-runs the lighting part, exactly); ``animate`` and the viewer's time
        slider turn it on.
    relight_members: instances per cluster that represent it in the operator's ray pass
        (a cluster of at most this many is exact; docs/relight.md measures the error).
    relight_suns: sun directions the operator stores besides its rings, as paths
        (sequences of unit vectors: ``envlight.sundirs.SunDirections.along_day(...).paths``
        for a day's sun, or one captured sky's sun); a sun on a path is relit from them
        instead of the rings' blend (docs/relight.md).
    """

    sh_order: int = 5
    prt_samples: int = 1024
    prt_bounces: int = 2
    local_env: bool = True
    terrain_prt: bool = True
    lod: bool = True
    impostor_grid: int = 8
    impostor_px: int = 128
    relight: bool = False
    relight_members: int = 8
    relight_suns: tuple = ()

    @classmethod
    def draft(cls, **changes) -> BakeSettings:
        """Cheap PRT (few samples, one bounce) for a quick first render."""
        base = {"prt_samples": 128, "prt_bounces": 1}
        base.update(changes)
        return cls(**base)


@dataclass
class BakedSpecies:
    """One species' baked level chain.

    levels[k] is the mesh drawn at level k (0 = the full model); transfers[k] is its PRT
    transfer for exactly that mesh's vertices (None only when PRT is switched off);
    impostor is the atlas for the far level (None when LOD is off).
    """

    name: str
    levels: list[PlantModel]
    transfers: list[Transfer | None]
    impostor: ImpostorAtlas | None = None
    # crown-interior SH visibility grid of levels[0] (lumifolia.transfer.volume; bake part
    # bake/volume_part.py), shared by every mesh level; None = the renderer uses none
    volume: TransferVolume | None = None
    # (levels, 2, SUN_GRID²) sun-term gains of each mesh level against level 0 over sun
    # directions in the object frame ([0] shadowed, [1] unshadowed; lod.sun), or None (1)
    sun_gain: np.ndarray | None = None


@dataclass
class BakedScene:
    """A Scene and what was baked for it.

    env_sh: per species name an (N, n², 3) float32 array of world-frame SH radiance each
        instance receives from outside itself (sky occluded by terrain and neighbours, plus
        their bounce); None = every instance sees the open sky (``scene.sky.sh``).
    terrain_transfer: (V, n²) float32 sky-visibility transfer of the terrain's vertices,
        or None.
    relight: what ``lumifolia.bake.relight.relight`` needs to relight env_sh under another
        sky without a re-bake (``envlight.relight.RelightData``: the lighting part's linear
        operator per cluster and the interpolation weights), or None.
    timings: seconds per bake part (for reports), cache_hits: which parts came from cache.
    report: further numbers for reports (cache files per part, clustering statistics);
        nothing the renderer needs.
    """

    scene: Scene
    settings: BakeSettings
    species: dict[str, BakedSpecies]
    env_sh: dict[str, np.ndarray] | None = None
    terrain_transfer: np.ndarray | None = None
    relight: RelightData | None = None
    timings: dict[str, float] = field(default_factory=dict)
    cache_hits: dict[str, bool] = field(default_factory=dict)
    report: dict = field(default_factory=dict)

    def environment(self, species_name: str) -> np.ndarray:
        """(N, n², 3) environments of one species' instances (open sky when none was baked)."""
        sp = next(s for s in self.scene.species if s.name == species_name)
        if self.env_sh is not None and species_name in self.env_sh:
            return self.env_sh[species_name]
        sky = np.asarray(self.scene.sky.sh, np.float32)
        n2 = self.settings.sh_order**2
        sky = sky[:n2] if sky.shape[0] >= n2 else np.pad(sky, ((0, n2 - sky.shape[0]), (0, 0)))
        return np.broadcast_to(sky, (sp.count, n2, 3))
