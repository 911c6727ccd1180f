"""Local environments and clustering per tile of instances: the lighting part as tasks.

A landscape's instances are cut into square tiles of ``TILE_SIZE`` metres (by position, on a
grid anchored at the instances' lower corner). One tile task traces the environments of its
own instances (the *receivers*) in an occlusion scene that holds the terrain whole plus every
instance within ``HALO`` metres of the tile (its neighbours' crowns, in the geometry mode the
whole scene would use: crown proxies above ``prepare.FULL_GEOMETRY_LIMIT`` triangles), then
clusters the receivers' environments (``cluster.cluster_environments`` with the stage's
defaults) and writes both to ``<cache>/envlight/tile-<hash>.npz``. The driver merges the tile
clusterings (``cluster.merge_clusterings``); interpolation runs per tile again against the
merged clusters (so plants at a tile border blend with the neighbour tile's clusters).

The tiling is part of the algorithm: whichever engine runs the tasks (in-process or Ray),
the same tiles give the same arrays. It changes the result against tracing the whole scene at
once only through what lies beyond the halo (rays that would have hit a crown further away
see the sky instead) and the sun grid, which covers the tile and its halo at its own cell
size: docs/scaling.md measures the halo's effect on the default meadow.

Scenes below ``MIN_TILED_INSTANCES`` are one tile (the whole scene, the untiled path of
``envlight.prepare``): tiles pay off only when the scene is too large for one task.

The task functions here take only plain data and a scene *without* instances (``base_scene``)
plus the tile's own transforms, so a distributed runner ships the terrain and models once and
per task only the tile's instances.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, load_npz_or_heal
from lumifolia.envlight.cluster import (
    Clustering,
    cluster_environments,
    clustering_from_arrays,
    clustering_to_arrays,
    features_from_view,
    features_view,
)
from lumifolia.envlight.interpolate import interpolate_environments
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error
from lumifolia.envlight.prepare import (
    DEFAULT_CRITERION,
    DEFAULT_FEATURE_WEIGHT,
    DEFAULT_HIGH_BAND_FACTOR,
    DEFAULT_THRESHOLD,
    RELIGHT_THRESHOLD,
    clustering_features,
)
from lumifolia.scene.types import PlacedSpecies, Scene

VERSION = "tiles-2"  # 2: relightable tiles cluster on the signature
TILE_SIZE = 200.0  # metres; ~10k instances of meadow_1m's density per tile
# metres of neighbouring instances around a tile. Measured on the default meadow (100 m tiles
# against the untiled environments, docs/scaling.md): irradiance error mean / p99 12.7 % /
# 77 % with no halo, 1.9 / 12 % at 20 m, 1.1 / 8.1 % at 30 m, 0.39 / 3.5 % at 50 m — the
# sampling noise of 128 directions is 3.6 / 8.1 %. 50 m: the tiling's error 10× below the noise.
HALO = 50.0
MIN_TILED_INSTANCES = 20_000


@dataclass
class Tile:
    """One tile: ``index`` (ix, iz) on the grid, ``receivers`` the instances whose
    environments it computes and ``members`` every instance in its occlusion scene (receivers
    and halo), both as sorted indices into the scene's flat instance order."""

    index: tuple[int, int]
    receivers: np.ndarray
    members: np.ndarray

    @property
    def local_receivers(self) -> np.ndarray:
        """The receivers' rows in the tile's own scene (its members, in order)."""
        return np.searchsorted(self.members, self.receivers)


def instance_positions(scene: Scene) -> np.ndarray:
    if not scene.species:
        return np.zeros((0, 3))
    return np.concatenate([ps.positions.astype(np.float64) for ps in scene.species])


def plan_tiles(
    positions: np.ndarray, tile_size: float = TILE_SIZE, halo: float = HALO
) -> list[Tile]:
    """The tiles of instances at ``positions`` (N, 3): non-empty tiles in (iz, ix) order."""
    if halo < 0 or halo > tile_size:
        raise ValueError(f"halo {halo} m must lie in [0, tile size {tile_size} m]")
    xz = np.asarray(positions, np.float64)[:, [0, 2]]
    if len(xz) == 0:
        return []
    lo = xz.min(0)
    ij = np.floor((xz - lo) / tile_size).astype(np.int64)  # (N, 2) = (ix, iz)
    nx = int(ij[:, 0].max()) + 1
    flat = ij[:, 1] * nx + ij[:, 0]
    order = np.argsort(flat, kind="stable")  # stable: indices ascending within a tile
    keys, starts = np.unique(flat[order], return_index=True)
    ends = np.append(starts[1:], len(order))
    by_key = {int(k): order[s:e] for k, s, e in zip(keys, starts, ends)}
    tiles = []
    for k in keys:
        k = int(k)
        ix, iz = k % nx, k // nx
        rec = np.sort(by_key[k])
        near = [
            by_key[(iz + dz) * nx + ix + dx]
            for dz in (-1, 0, 1)
            for dx in (-1, 0, 1)
            if 0 <= ix + dx < nx and (iz + dz) * nx + ix + dx in by_key
        ]
        cand = np.concatenate(near)
        x0, z0 = lo + np.array([ix, iz]) * tile_size
        p = xz[cand]
        inside = (
            (p[:, 0] >= x0 - halo)
            & (p[:, 0] <= x0 + tile_size + halo)
            & (p[:, 1] >= z0 - halo)
            & (p[:, 1] <= z0 + tile_size + halo)
        )
        mem = np.union1d(cand[inside], rec)
        tiles.append(Tile((ix, iz), rec, mem))
    return tiles


def base_scene(scene: Scene) -> Scene:
    """``scene`` without its instances (terrain, sky, models): what every tile task shares."""
    return replace(
        scene,
        species=[
            PlacedSpecies(ps.name, ps.model, np.zeros((0, 4, 4), np.float32))
            for ps in scene.species
        ],
        env_sh=None,
    )


def tile_transforms(scene: Scene, tile: Tile) -> list[np.ndarray]:
    """Per species, the transforms of the tile's members (the tile scene's instances)."""
    out, off = [], 0
    for ps in scene.species:
        sel = tile.members[(tile.members >= off) & (tile.members < off + ps.count)] - off
        out.append(np.ascontiguousarray(ps.world_from_object[sel]))
        off += ps.count
    return out


def tile_scene(base: Scene, xforms: list[np.ndarray]) -> Scene:
    return replace(
        base,
        species=[
            PlacedSpecies(ps.name, ps.model, np.asarray(x, np.float32))
            for ps, x in zip(base.species, xforms)
        ],
    )


def lighting_settings(order: int, n_dirs: int, mode: str, relightable: bool = False) -> dict:
    """Everything besides geometry and sky that the tiled lighting's result depends on.

    ``relightable``: the tiles cluster on the sky-independent signature (with the
    relightable threshold), as the untiled bake does (envlight/prepare.py), so a relit bake
    keeps clusters that hold under any sky."""
    return {
        "version": VERSION,
        "order": order,
        "n_dirs": n_dirs,
        "mode": mode,
        "multi_point": True,
        "relightable": bool(relightable),
        "threshold": RELIGHT_THRESHOLD if relightable else DEFAULT_THRESHOLD,
        "criterion": DEFAULT_CRITERION,
        "feature_weight": DEFAULT_FEATURE_WEIGHT,
        "high_band_factor": DEFAULT_HIGH_BAND_FACTOR,
        "k": 8,
    }


def base_key(base: Scene, proxies: dict, settings: dict) -> str:
    """Hash of what every tile shares: settings, sky and sun, terrain, species and proxies."""
    h = Hasher().add_json(settings)
    h.add_array(np.asarray(base.sky.sh, np.float32))
    sun = base.sky.sun
    if sun is not None:
        h.add_array(np.asarray(sun.direction, np.float64))
        h.add_array(np.asarray(sun.irradiance, np.float64))
    t = base.terrain
    if t is not None:
        for a in (t.positions, t.faces, t.albedo, t.normals):
            h.add_array(a)
    for ps in base.species:
        pr = proxies[ps.name]
        h.add_json([ps.name, pr.center.tolist(), pr.a, pr.b, pr.opacity])
        h.add_json([pr.albedo.tolist(), pr.transmittance.tolist()])
        if settings["mode"] == "full":
            for p in ps.model.parts:
                h.add_array(p.positions).add_array(p.faces)
                h.add_json([p.material.mean_albedo.tolist(), p.material.transmittance.tolist()])
                h.add_json(p.material.alpha_mode)
    return h.hexdigest()


def tile_key(key0: str, xforms: list[np.ndarray], receivers_local: np.ndarray) -> str:
    h = Hasher().add_json(key0)
    for x in xforms:
        h.add_array(np.asarray(x, np.float32))
    return h.add_array(np.asarray(receivers_local, np.int64)).hexdigest()


def _valid(data, key: str, names: tuple[str, ...]) -> bool:
    return (
        data is not None
        and "hash" in data
        and str(data["hash"]) == key
        and all(n in data for n in names)
    )


def compute_tile(
    base: Scene,
    proxies: dict,
    xforms: list[np.ndarray],
    receivers_local: np.ndarray,
    settings: dict,
    key: str,
    cache_dir: str,
    threads: int | None = None,
) -> dict:
    """One tile task: its receivers' environments and their clustering, cached.

    Returns small data only (what a distributed runner moves back): the clustering's arrays,
    the receiver count, whether it came from the cache, the cache file and the seconds it took.
    The environments stay in the file (the interpolation task reads them back there).
    """
    t0 = time.perf_counter()
    path = Path(cache_dir) / f"tile-{key[:32]}.npz"
    data = load_npz_or_heal(path, "tile local-environment cache")
    names = ("env", "positions", "cl.meta")
    if _valid(data, key, names):
        cl = {k[3:]: v for k, v in data.items() if k.startswith("cl.")}
        return {
            "clustering": cl,
            "n": len(data["env"]),
            "cached": True,
            "path": str(path),
            "seconds": time.perf_counter() - t0,
        }
    sub = tile_scene(base, xforms)
    env = local_environments_flat(
        sub,
        proxies,
        settings["order"],
        settings["n_dirs"],
        settings["mode"],
        settings["multi_point"],
        threads=threads,
        progress=False,
        subset=np.asarray(receivers_local, np.int64),
    )
    pos = instance_positions(sub)[receivers_local]
    cl = cluster_environments(
        pos,
        env,
        settings["threshold"],
        settings["criterion"],
        feature_weight=settings["feature_weight"],
        high_band_factor=settings["high_band_factor"],
        **clustering_features(sub, settings, receivers_local, Path(cache_dir), proxies),
    )
    arrays = clustering_to_arrays(cl)
    atomic_save_npz(
        path,
        env=env,
        positions=pos,
        hash=np.array(key),
        **{"cl." + k: v for k, v in arrays.items()},
    )
    return {
        "clustering": arrays,
        "n": len(env),
        "cached": False,
        "path": str(path),
        "seconds": time.perf_counter() - t0,
    }


def interpolation_view(cl: Clustering) -> dict[str, np.ndarray]:
    """What interpolation needs of the merged clustering (no per-instance labels): shipped
    once to every interpolation task."""
    return {
        "centroids": cl.centroids,
        "maps": cl.maps,
        "radius": cl.radius,
        "threshold": np.array(cl.threshold),
        **features_view(cl),
    }


def _view_clustering(v: dict) -> Clustering:
    c = len(v["centroids"])
    return Clustering(
        centroids=v["centroids"],
        maps=v["maps"],
        radius=v["radius"],
        errors=np.zeros(c),
        labels=np.zeros(0, np.int64),
        node_axis=np.zeros((0, 3)),
        node_offset=np.zeros(0),
        node_children=np.zeros((0, 2), np.int64),
        node_leaf=np.zeros(0, np.int64),
        threshold=float(v["threshold"]),
        criterion=DEFAULT_CRITERION,
        positional=False,
        **features_from_view(v),
    )


def interpolate_tile(
    view: dict, labels: np.ndarray, tile_path: str, key: str, cache_dir: str, k: int = 8
) -> dict:
    """One interpolation task: the tile's receivers' environments blended from the merged
    clusters (``labels``: their clusters), cached; with the tile's irradiance error against
    its exact environments (sum, max, count: the driver reduces them)."""
    path = Path(cache_dir) / f"interp-{key[:32]}.npz"
    data = load_npz_or_heal(path, "tile interpolated-lighting cache")
    if _valid(data, key, ("env", "err")):
        e = data["err"]
        return {
            "env": data["env"],
            "err_sum": float(e[0]),
            "err_max": float(e[1]),
            "n": len(data["env"]),
            "cached": True,
            "path": str(path),
        }
    tile = load_npz_or_heal(tile_path, "tile local-environment cache")
    if tile is None or "env" not in tile:
        raise FileNotFoundError(f"{tile_path}: the tile's environments are gone; bake again")
    exact, pos = tile["env"], tile["positions"]
    rec = interpolate_environments(_view_clustering(view), pos, k=k, labels=labels)
    ie = irradiance_rel_error(irradiance_features(rec), irradiance_features(exact))
    err = np.array([ie.sum(), ie.max() if len(ie) else 0.0])
    atomic_save_npz(path, env=rec, err=err, hash=np.array(key))
    return {
        "env": rec,
        "err_sum": float(err[0]),
        "err_max": float(err[1]),
        "n": len(rec),
        "cached": False,
        "path": str(path),
    }


def load_tile_clustering(result: dict) -> Clustering:
    return clustering_from_arrays(result["clustering"])
