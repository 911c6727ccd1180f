"""The lighting part as tasks (driver side): tiles → merged clustering → interpolation.

The driver plans the tiles (``envlight.tiles``), hands the runner one task per tile, merges
the tiles' clusterings (small: a few hundred bytes per cluster) and hands it one
interpolation task per tile; it keeps only what the BakedScene returns — one (n², 3) float32
environment per instance, scattered in as each tile's result arrives — plus the plan's index
arrays. The exact environments stay in the tiles' cache files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.bake.engine.tasks import Outcome, Task, interpolate_task, tile_task
from lumifolia.bake.parts import ENV_DIRECTIONS
from lumifolia.baked import BakeSettings
from lumifolia.cache import Hasher
from lumifolia.envlight import tiles as tl
from lumifolia.envlight.cluster import clustering_from_arrays, merge_clusterings
from lumifolia.envlight.local import split_by_species
from lumifolia.envlight.prepare import choose_mode, scene_proxies
from lumifolia.scene.types import Scene


def tiled(scene: Scene) -> bool:
    """Whether the lighting is cut into tiles (else one task for the whole scene)."""
    return scene.n_instances >= tl.MIN_TILED_INSTANCES


class TiledLighting:
    def __init__(self, scene: Scene, settings: BakeSettings, runner, cache_dir: Path):
        self.scene = scene
        self.runner = runner
        self.cache_dir = str(cache_dir)
        self.order = settings.sh_order
        mode = choose_mode(scene)
        proxies = scene_proxies(scene)
        self.settings = tl.lighting_settings(self.order, ENV_DIRECTIONS, mode, settings.relight)
        self.tile_size, self.halo = tl.TILE_SIZE, tl.HALO
        base = tl.base_scene(scene)
        self.key0 = tl.base_key(
            base, proxies, {**self.settings, "tile_size": self.tile_size, "halo": self.halo}
        )
        self.tiles = tl.plan_tiles(tl.instance_positions(scene), self.tile_size, self.halo)
        self._base, self._proxies = runner.share(base), runner.share(proxies)
        self.shared = (self._base, self._proxies, proxies)  # the tiled terrain uses them too
        self.keys: list[str] = []
        self.env: np.ndarray | None = None
        self.merged = None
        self._err_sum, self._err_max = 0.0, 0.0
        self._interp_paths: dict[tuple[int, int], str] = {}

    def name(self, tile: tl.Tile) -> str:
        return f"lighting:tile:{tile.index[0]},{tile.index[1]}"

    def tile_tasks(self) -> list[Task]:
        tasks = []
        for tile in self.tiles:
            xf = tl.tile_transforms(self.scene, tile)
            rec = tile.local_receivers
            key = tl.tile_key(self.key0, xf, rec)
            self.keys.append(key)
            args = (
                self._base,
                self._proxies,
                xf,
                rec,
                self.settings,
                key,
                self.cache_dir,
                self.runner.threads,
            )
            tasks.append(Task(self.name(tile), "lighting", tile_task, args))
        return tasks

    def interpolation_tasks(self, done: dict[str, Outcome]) -> list[Task]:
        parts = [clustering_from_arrays(done[self.name(t)].value["clustering"]) for t in self.tiles]
        n = self.scene.n_instances
        self.merged = merge_clusterings(parts, [t.receivers for t in self.tiles], n)
        view = tl.interpolation_view(self.merged)
        h = Hasher()
        for v in view.values():
            h.add_array(np.asarray(v))
        vkey = h.hexdigest()
        shared = self.runner.share(view)
        self.env = np.zeros((n, self.order**2, 3), np.float32)
        tasks = []
        for tile, key in zip(self.tiles, self.keys):
            labels = self.merged.labels[tile.receivers]
            ikey = Hasher().add_json([key, vkey]).add_array(labels).hexdigest()
            path = done[self.name(tile)].value["path"]
            args = (shared, labels, path, ikey, self.cache_dir, self.settings["k"])
            tasks.append(
                Task(
                    self.name(tile).replace("tile", "interpolate"),
                    "lighting",
                    interpolate_task,
                    args,
                )
            )
        self._tile_of = {t.key: tile for t, tile in zip(tasks, self.tiles)}
        return tasks

    def take(self, o: Outcome) -> None:
        """An interpolation result: scattered into the scene's array, then dropped."""
        tile = self._tile_of[o.key]
        self.env[tile.receivers] = o.value["env"]
        self._err_sum += o.value["err_sum"]
        self._err_max = max(self._err_max, o.value["err_max"])
        self._interp_paths[tile.index] = o.value["path"]
        o.value = {k: v for k, v in o.value.items() if k != "env"}

    def result(self, done: dict[str, Outcome]) -> tuple[dict[str, np.ndarray], dict, dict]:
        """(env_sh per species, the clustering's numbers, cache files by piece)."""
        n = self.scene.n_instances
        cl = self.merged
        stats = {
            "scene": self.scene.name,
            "instances": n,
            "clusters": cl.n_clusters,
            "high_band_clusters": cl.high.n_clusters if cl.high is not None else None,
            "threshold": self.settings["threshold"],
            "criterion": self.settings["criterion"],
            "feature_weight": self.settings["feature_weight"],
            "high_band_factor": self.settings["high_band_factor"],
            "clustering_features": "signature" if self.settings["relightable"] else "environments",
            "storage_ratio": cl.storage_bytes() / (n * self.order**2 * 3 * 4) if n else 0.0,
            "irradiance_rel_error_mean": self._err_sum / n if n else 0.0,
            "irradiance_rel_error_max": self._err_max,
            "neighbour_geometry": self.settings["mode"],
            "sh_order": self.order,
            "directions": self.settings["n_dirs"],
            "tiles": len(self.tiles),
            "tile_size_m": self.tile_size,
            "halo_m": self.halo,
        }
        files = {}
        for tile in self.tiles:
            i = f"{tile.index[0]},{tile.index[1]}"
            files[f"local_environments:{i}"] = done[self.name(tile)].value["path"]
            files[f"lighting:{i}"] = self._interp_paths[tile.index]
        return split_by_species(self.scene, self.env), stats, files
