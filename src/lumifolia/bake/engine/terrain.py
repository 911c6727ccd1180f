"""The terrain part as tasks (driver side): one task per tile of terrain samples.

The driver plans the samples (``envlight.terrain_tiles.samples``: the vertices and the
hat-function lattice, a few floats a terrain vertex) and the tiles, hands the runner one task
per tile (the tile's samples and the transforms of the plants within its halo), scatters the
returned point transfers into one (P, n²) array and reduces it to the per-vertex transfer.
No process ever holds every plant's proxy (docs/scaling.md, "the memory bound").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.bake.engine.tasks import Outcome, Task, terrain_tile_task
from lumifolia.bake.parts import TERRAIN_DIRECTIONS
from lumifolia.baked import BakeSettings
from lumifolia.envlight import terrain_tiles as tt
from lumifolia.envlight import tiles as tl
from lumifolia.envlight.prepare import scene_proxies
from lumifolia.scene.types import Scene


def tiled(scene: Scene) -> bool:
    """Whether the terrain transfer is cut into tiles: the lighting's threshold (below it the
    whole scene is one task, the untiled ``compute_terrain_transfer`` as before)."""
    return scene.terrain is not None and scene.n_instances >= tl.MIN_TILED_INSTANCES


class TiledTerrain:
    def __init__(
        self,
        scene: Scene,
        settings: BakeSettings,
        runner,
        cache_dir: Path,
        tile_size: float | None = None,
        halo: float | None = None,
        shared=None,
    ):
        """``shared``: (base handle, proxies handle, proxies) already in the runner's store
        (the tiled lighting's), else made here. Tile size and halo: ``terrain_tiles``'s."""
        tile_size = tt.TILE_SIZE if tile_size is None else tile_size
        halo = tt.HALO if halo is None else halo
        self.scene, self.runner, self.cache_dir = scene, runner, str(cache_dir)
        self.order, self.n_dirs = settings.sh_order, TERRAIN_DIRECTIONS
        self.tile_size, self.halo = tile_size, halo
        if shared is None:
            proxies = scene_proxies(scene)
            base = tl.base_scene(scene)
            shared = (runner.share(base), runner.share(proxies), proxies)
        else:
            base = tl.base_scene(scene)
        self._base, self._proxies, proxies = shared
        self.samples = tt.samples(scene, tt.sample_spacing(scene, proxies))
        origin = scene.terrain.positions[:, [0, 2]].astype(np.float64).min(0)
        inst_xz = tl.instance_positions(scene)[:, [0, 2]]
        self.tiles = tt.plan(self.samples.pts, inst_xz, origin, tile_size, halo)
        self.key0 = tt.base_key(base, proxies, self.order, self.n_dirs, tile_size, halo)
        self._paths: dict[str, str] = {}

    def name(self, tile: tt.TerrainTile) -> str:
        return f"terrain:tile:{tile.index[0]},{tile.index[1]}"

    def tasks(self) -> list[Task]:
        out = []
        for tile in self.tiles:
            xf = tl.tile_transforms(self.scene, tile)
            pts = np.ascontiguousarray(self.samples.pts[tile.samples])
            nrm = np.ascontiguousarray(self.samples.nrm[tile.samples])
            key = tt.tile_key(self.key0, xf, pts, nrm)
            args = (
                self._base,
                self._proxies,
                xf,
                pts,
                nrm,
                self.order,
                self.n_dirs,
                key,
                self.cache_dir,
                self.runner.threads,
            )
            out.append(Task(self.name(tile), "terrain", terrain_tile_task, args))
        return out

    def stats(self) -> dict:
        return {
            "tiles": len(self.tiles),
            "tile_size_m": self.tile_size,
            "halo_m": self.halo,
            "samples": len(self.samples.pts),
            "plants_per_tile_max": max((len(t.members) for t in self.tiles), default=0),
        }

    def result(self, done: dict[str, Outcome]) -> tuple[np.ndarray, dict[str, str], bool]:
        """(the (V, n²) float32 transfer, cache files by tile, whether all came from cache)."""
        values = np.zeros((len(self.samples.pts), self.order**2), np.float32)
        files, cached = {}, True
        for tile in self.tiles:
            o = done[self.name(tile)]
            values[tile.samples] = o.value["transfer"]
            files[f"terrain:{tile.index[0]},{tile.index[1]}"] = o.value["path"]
            cached &= o.cached
        return tt.assemble(self.samples, values), files, cached
