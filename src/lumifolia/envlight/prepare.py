"""The local-environment stage end to end: proxies → per-instance environments (cached) →
clusters → interpolated environments (returned, never written into the Scene), plus the
terrain transfer.

Caches live in ``default_cache_dir()/"envlight"``, named by a content hash of everything
that changes the result (sky SH and sun, terrain mesh and albedo, instance transforms,
species geometry and proxy optics, settings), written atomically. Every read goes through
``lumifolia.cache.load_npz_or_heal``: a damaged file is a warning, removed and recomputed.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, default_cache_dir, load_npz_or_heal
from lumifolia.envlight.cluster import Clustering, cluster_environments
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.envlight.ground import terrain_transfer_with
from lumifolia.envlight.interpolate import interpolate_environments, interpolation_weights
from lumifolia.envlight.local import local_environments_flat, split_by_species
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error, sh_rel_error
from lumifolia.envlight.operator import (
    DEFAULT_MEMBERS,
    GRID_COLUMNS,
    OperatorOptions,
    cluster_operator_pass,
)
from lumifolia.envlight.proxies import CrownProxy, build_proxy
from lumifolia.envlight.relight import RelightData
from lumifolia.envlight.signature import SIGNATURE_VERSION, compute_signature, n_groups
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.scene.types import Scene

VERSION = "envlight-1"
RELIGHT_VERSION = "relight-2"  # 2: a ground-level sun grid per direction
# Bump when terrain_transfer's algorithm changes, so cached transfers are recomputed
# (2: averaged over each vertex's triangles instead of point-sampled at the vertex).
TERRAIN_VERSION = 2
DEFAULT_THRESHOLD = 0.04
# A relightable bake's clustering (the sky-independent signature) must hold under every
# canonical lighting at once, so at 0.04 nearly every meadow plant is its own cluster; 0.07
# gives about twice the sky-tuned clustering's clusters (meadow: 1 482 against 750–1 100)
# for 1.6–4.6 % mean error vs exact (sky-tuned 2.3 %), docs/relight.md.
RELIGHT_THRESHOLD = 0.07
# mixed-order store: clusters keep bands l ≤ 2 (what irradiance needs); bands 3–4 come from a
# coarser clustering at DEFAULT_HIGH_BAND_FACTOR × threshold (see cluster_environments)
DEFAULT_HIGH_BAND_FACTOR = 2.0
DEFAULT_CRITERION = "max"
DEFAULT_FEATURE_WEIGHT = (
    100.0  # split mostly in (log-irradiance) feature space; position breaks ties
)
FULL_GEOMETRY_LIMIT = 3_000_000  # triangles of all instances together; above: crown proxies


def scene_proxies(scene: Scene) -> dict[str, CrownProxy]:
    """Crown proxy per species (opacity measured, or the scene file's ``opacity`` override)."""
    over = scene.meta.get("proxy_opacity", {}) if scene.meta else {}
    return {ps.name: build_proxy(ps.model, over.get(ps.name)) for ps in scene.species}


def choose_mode(scene: Scene, mode: str = "auto") -> str:
    if mode != "auto":
        return mode
    tris = sum(ps.count * ps.model.n_triangles for ps in scene.species)
    return "full" if tris <= FULL_GEOMETRY_LIMIT else "proxy"


def scene_hash(
    scene: Scene, proxies: dict[str, CrownProxy], settings: dict, sky: bool = True
) -> str:
    """Content hash of what the lighting depends on; ``sky=False`` leaves the sky out (the
    relighting operator's geometry part: any sky uses it)."""
    h = Hasher().add_json({"version": VERSION, **settings})
    if sky:
        h.add_array(np.asarray(scene.sky.sh, np.float32))
    sun = scene.sky.sun if sky else None
    if sun is not None:
        h.add_array(np.asarray(sun.direction, np.float64)).add_array(
            np.asarray(sun.irradiance, np.float64)
        )
    t = scene.terrain
    if t is not None:
        for a in (t.positions, t.faces, t.albedo, t.normals):
            h.add_array(a)
    for ps in scene.species:
        h.add_json(ps.name).add_array(ps.world_from_object)
        pr = proxies[ps.name]
        h.add_json(
            [
                pr.center.tolist(),
                pr.a,
                pr.b,
                pr.opacity,
                pr.albedo.tolist(),
                pr.transmittance.tolist(),
            ]
        )
        if settings.get("mode") == "full":
            for p in ps.model.parts:
                h.add_array(p.positions).add_array(p.faces)
                h.add_json(
                    [
                        p.material.mean_albedo.tolist(),
                        p.material.transmittance.tolist(),
                        p.material.alpha_mode,
                    ]
                )
    return h.hexdigest()


def _valid(data: dict, key: str, names: tuple[str, ...], path: Path) -> bool:
    """Whether a loaded cache file holds ``names`` for input hash ``key``.

    A file that loads but lacks a field (written by other code, or cut short in a way the
    zip reader did not notice) is damaged too: it is removed like an unreadable one.
    """
    if "hash" in data and str(data["hash"]) != key:
        return False  # a hash-prefix collision: another input's file, left alone
    if all(n in data for n in ("hash", *names)):
        return True
    import logging

    logging.getLogger("lumifolia.cache").warning(
        "%s: damaged envlight cache entry (missing fields): removed, recomputing", path
    )
    path.unlink(missing_ok=True)
    return False


@dataclass
class LightingResult:
    """What :func:`prepare_scene_lighting` computed (flat arrays in scene instance order).

    ``env_sh`` is ``reconstructed`` split per species name (what the renderer reads, through
    ``BakedScene.env_sh``); the Scene itself is never changed.
    """

    exact: np.ndarray  # (N, n², 3) per-instance environments
    reconstructed: np.ndarray  # (N, n², 3) interpolated from the clusters
    clustering: Clustering
    positions: np.ndarray
    seconds_local_env: float
    seconds_clustering: float
    cached: bool
    mode: str
    stats: dict = field(default_factory=dict)
    env_sh: dict[str, np.ndarray] = field(default_factory=dict)


def _env_key_path(scene, proxies, order, n_dirs, mode, multi_point, cache_dir) -> tuple[str, Path]:
    settings = {"order": order, "n_dirs": n_dirs, "mode": mode, "multi_point": multi_point}
    key = scene_hash(scene, proxies, settings)
    return key, Path(cache_dir or default_cache_dir() / "envlight") / f"env-{key[:32]}.npz"


def compute_local_environments(
    scene: Scene,
    order: int = 5,
    n_dirs: int = 128,
    mode: str = "auto",
    multi_point: bool = True,
    cache_dir: Path | None = None,
    progress: bool = True,
    use_cache: bool = True,
    shared: dict | None = None,
) -> tuple[np.ndarray, float, bool, str]:
    """Per-instance world-frame environments (N, n², 3), seconds, whether from the cache, mode.

    ``shared``: a dict that receives the OcclusionScene built here (``"occ"``), so the
    relighting operator's pass does not build the same BVH again."""
    t0 = time.perf_counter()
    mode = choose_mode(scene, mode)
    proxies = scene_proxies(scene)
    key, path = _env_key_path(scene, proxies, order, n_dirs, mode, multi_point, cache_dir)
    data = load_npz_or_heal(path, "local-environment cache") if use_cache else None
    if data is not None and _valid(data, key, ("env", "seconds"), path):
        return data["env"], float(data["seconds"]), True, mode
    occ = _occlusion(scene, proxies, mode, shared)
    env = local_environments_flat(
        scene, proxies, order, n_dirs, mode, multi_point, progress=progress, occ=occ
    )
    seconds = time.perf_counter() - t0
    if use_cache:
        atomic_save_npz(path, env=env, hash=np.array(key), seconds=np.array(seconds))
    return env, seconds, False, mode


def _occlusion(scene: Scene, proxies, mode: str, shared: dict | None) -> OcclusionScene:
    if shared is not None and shared.get("occ") is not None and shared["occ"].mode == mode:
        return shared["occ"]
    occ = OcclusionScene(scene, proxies, mode)
    if shared is not None:
        shared["occ"] = occ
    return occ


def signature_key(
    scene: Scene,
    proxies: dict[str, CrownProxy],
    n_dirs: int,
    mode: str,
    multi_point: bool = True,
    sun_directions: SunDirections | None = None,
) -> str:
    """The clustering signature's cache key: geometry and settings, not the sky."""
    sd = sun_directions or SunDirections()
    rs = {
        "what": "signature",
        "version": SIGNATURE_VERSION,
        "n_dirs": n_dirs,
        "mode": mode,
        "multi_point": multi_point,
        "elevations": list(sd.elevations),
        "n_azimuth": sd.n_azimuth,
    }
    return scene_hash(scene, proxies, rs, sky=False)


def scene_signature(
    scene: Scene,
    n_dirs: int = 128,
    mode: str = "auto",
    multi_point: bool = True,
    cache_dir: Path | None = None,
    progress: bool = False,
    use_cache: bool = True,
    shared: dict | None = None,
    subset: np.ndarray | None = None,
    proxies: dict[str, CrownProxy] | None = None,
) -> tuple[np.ndarray, int, float, bool]:
    """A relightable bake's sky-independent clustering features (envlight/signature.py):
    (features (N, 6 G), G, seconds, whether from the cache); cached by geometry, not sky.

    ``subset``: only these instances (rows in that order; a tile's receivers); ``proxies``:
    the crown proxies already built (else measured here); ``shared``: a dict whose
    ``"occ"`` OcclusionScene is used (or receives the one built here)."""
    mode = choose_mode(scene, mode)
    proxies = proxies if proxies is not None else scene_proxies(scene)
    key = signature_key(scene, proxies, n_dirs, mode, multi_point)
    if subset is not None:
        key = Hasher().add_json(key).add_array(np.asarray(subset, np.int64)).hexdigest()
    root = Path(cache_dir or default_cache_dir() / "envlight")
    feat, secs, cached = compute_signature(
        scene,
        lambda: _occlusion(scene, proxies, mode, shared),  # built only on a cache miss
        key,
        n_dirs,
        multi_point,
        root,
        use_cache,
        progress,
        subset,
        grids=shared,
    )
    return feat, n_groups(), secs, cached


def clustering_features(
    scene: Scene,
    settings: dict,
    subset: np.ndarray | None = None,
    cache_dir: Path | None = None,
    proxies: dict[str, CrownProxy] | None = None,
    occ: OcclusionScene | None = None,
) -> dict:
    """Keyword arguments for ``cluster.cluster_environments`` that make a clustering
    relightable (``settings["relightable"]`` true: the sky-independent signature of the
    instances ``subset``), or {} (cluster on the environments). For the tiled lighting
    (envlight/tiles.py): ``cluster_environments(pos, env, ..., **clustering_features(sub,
    settings, receivers, cache_dir, proxies, occ))``; ``settings`` needs ``n_dirs``,
    ``mode`` and ``multi_point``."""
    if not settings.get("relightable"):
        return {}
    feats, groups, _, _ = scene_signature(
        scene,
        settings["n_dirs"],
        settings["mode"],
        settings.get("multi_point", True),
        cache_dir=cache_dir,
        shared={"occ": occ} if occ is not None else None,
        subset=subset,
        proxies=proxies,
    )
    return {"features": feats, "feature_groups": groups}


def local_environments(scene: Scene, order: int = 5, **kwargs) -> dict[str, np.ndarray]:
    """Exact per-instance environments per species name, (N, n², 3) world frame (cached)."""
    env, *_ = compute_local_environments(scene, order, **kwargs)
    return split_by_species(scene, env)


def instance_positions(scene: Scene) -> np.ndarray:
    if not scene.species:
        return np.zeros((0, 3))
    return np.concatenate([ps.positions.astype(np.float64) for ps in scene.species])


def evaluate(exact: np.ndarray, approx: np.ndarray) -> dict:
    fe, fa = irradiance_features(exact), irradiance_features(approx)
    ie = irradiance_rel_error(fa, fe)
    se = sh_rel_error(approx, exact)
    return {
        "irradiance_rel_error_mean": float(ie.mean()) if len(ie) else 0.0,
        "irradiance_rel_error_max": float(ie.max()) if len(ie) else 0.0,
        "irradiance_rel_error_p95": float(np.percentile(ie, 95)) if len(ie) else 0.0,
        "sh_rel_error_mean": float(se.mean()) if len(se) else 0.0,
    }


def prepare_scene_lighting(
    scene: Scene,
    order: int = 5,
    threshold: float | None = None,
    n_dirs: int = 128,
    mode: str = "auto",
    criterion: str = DEFAULT_CRITERION,
    k: int = 8,
    cache_dir: Path | None = None,
    progress: bool = True,
    use_cache: bool = True,
    feature_weight: float = DEFAULT_FEATURE_WEIGHT,
    high_band_factor: float | None = DEFAULT_HIGH_BAND_FACTOR,
    shared: dict | None = None,
    relightable: bool = False,
) -> LightingResult:
    """Interpolated local environments with statistics (``.env_sh`` per species name).

    ``relightable``: cluster (and weigh the interpolation) on the sky-independent signature
    (envlight/signature.py) instead of the environments under this sky, so a bake under
    any sky gets the same clusters and weights — what relighting it keeps fixed.
    ``threshold`` None: DEFAULT_THRESHOLD, or RELIGHT_THRESHOLD when relightable.
    The Scene is not changed: the bake puts ``.env_sh`` into ``BakedScene.env_sh``.
    """
    if threshold is None:
        threshold = RELIGHT_THRESHOLD if relightable else DEFAULT_THRESHOLD
    env, secs_env, cached, mode = compute_local_environments(
        scene,
        order,
        n_dirs,
        mode,
        cache_dir=cache_dir,
        progress=progress,
        use_cache=use_cache,
        shared=shared,
    )
    pos = instance_positions(scene)
    feats, groups, secs_sig = None, 1, 0.0
    if relightable:
        feats, groups, secs_sig, _ = scene_signature(
            scene,
            n_dirs,
            mode,
            cache_dir=cache_dir,
            progress=progress,
            use_cache=use_cache,
            shared=shared,
        )
    t0 = time.perf_counter()
    cl = cluster_environments(
        pos,
        env,
        threshold,
        criterion,
        feature_weight=feature_weight,
        high_band_factor=high_band_factor,
        features=feats,
        feature_groups=groups,
    )
    rec = interpolate_environments(cl, pos, k=k, labels=cl.labels)
    secs_cl = time.perf_counter() - t0
    n = len(pos)
    per_inst_bytes = n * order * order * 3 * 4
    stats = {
        "scene": scene.name,
        "instances": n,
        "clusters": cl.n_clusters,
        "threshold": threshold,
        "criterion": criterion,
        "feature_weight": feature_weight,
        "storage_ratio": cl.storage_bytes() / per_inst_bytes if n else 0.0,
        "storage_ratio_maps_only": cl.n_clusters / n if n else 0.0,
        "high_band_factor": high_band_factor,
        "high_band_clusters": cl.high.n_clusters if cl.high is not None else None,
        **evaluate(env, rec),
        "seconds_local_env": secs_env,
        "seconds_clustering": secs_cl,
        "clustering_features": "signature" if relightable else "environments",
        "seconds_signature": secs_sig,
        "local_env_cached": cached,
        "neighbour_geometry": mode,
        "sh_order": order,
        "directions": n_dirs,
    }
    return LightingResult(
        env, rec, cl, pos, secs_env, secs_cl, cached, mode, stats, split_by_species(scene, rec)
    )


@dataclass
class LightingPart:
    """:func:`scene_lighting_part`'s result: env_sh per species, the clustering's numbers,
    whether it came from the cache, its cache files, and the relighting data (or None)."""

    env_sh: dict[str, np.ndarray]
    stats: dict
    cached: bool
    files: list[Path]
    relight: RelightData | None = None


def scene_lighting(
    scene: Scene,
    order: int = 5,
    threshold: float | None = None,
    n_dirs: int = 128,
    mode: str = "auto",
    k: int = 8,
    cache_dir: Path | None = None,
    progress: bool = True,
    use_cache: bool = True,
) -> tuple[dict[str, np.ndarray], dict, bool, list[Path]]:
    """The bake's lighting part without the relighting data: (env_sh per species, stats,
    whether it came from the cache, the cache files it rests on). See
    :func:`scene_lighting_part`."""
    r = scene_lighting_part(
        scene, order, threshold, n_dirs, mode, k, cache_dir, progress, use_cache, relight=False
    )
    return r.env_sh, r.stats, r.cached, r.files


def scene_lighting_part(
    scene: Scene,
    order: int = 5,
    threshold: float | None = None,
    n_dirs: int = 128,
    mode: str = "auto",
    k: int = 8,
    cache_dir: Path | None = None,
    progress: bool = True,
    use_cache: bool = True,
    relight: bool = True,
    relight_members: int = DEFAULT_MEMBERS,
    sun_directions: SunDirections | None = None,
    grid_columns: int = GRID_COLUMNS,
    relightable: bool | None = None,
    options: OperatorOptions | None = None,
) -> LightingPart:
    """The bake's lighting part: interpolated environments, stats, cache state and files,
    and (``relight``) the relighting operator (envlight/operator.py; its own cache file).

    ``relightable`` (default: ``relight``): cluster on the sky-independent signature, as a
    relightable bake does — also without building the operator (a relightable bake whose
    operator is gone, re-run under a new sky, keeps its bake's clustering rule).

    :func:`prepare_scene_lighting` with its clustered, interpolated result cached too (the
    clustering is seconds on a few thousand plants), keyed by the local environments' inputs
    and the clustering settings. The Scene is not changed.
    """
    mode = choose_mode(scene, mode)
    settings = {
        "order": order,
        "n_dirs": n_dirs,
        "mode": mode,
        "what": "interpolated",
        "threshold": threshold,
        "k": k,
        "criterion": DEFAULT_CRITERION,
        "feature_weight": DEFAULT_FEATURE_WEIGHT,
        "high_band_factor": DEFAULT_HIGH_BAND_FACTOR,
    }
    relightable = relight if relightable is None else relightable
    if threshold is None:
        threshold = RELIGHT_THRESHOLD if relightable else DEFAULT_THRESHOLD
    settings["threshold"] = threshold  # None would give the default one key per meaning
    if relightable:  # clustered on the sky-independent signature: another clustering, key
        settings["clustering"] = SIGNATURE_VERSION
    proxies = scene_proxies(scene)
    key = scene_hash(scene, proxies, settings)
    root = Path(cache_dir or default_cache_dir() / "envlight")
    path = root / f"lighting-{key[:32]}.npz"
    files = [path, _env_key_path(scene, proxies, order, n_dirs, mode, True, cache_dir)[1]]
    rsettings = {
        "members": relight_members,
        "sun_directions": sun_directions or SunDirections(),
        "grid_columns": grid_columns,
        "options": options,
    }
    data = load_npz_or_heal(path, "interpolated-lighting cache") if use_cache else None
    if data is not None and _valid(data, key, ("env", "stats"), path):
        env_sh = split_by_species(scene, data["env"])
        stats = json.loads(str(data["stats"]))
        if not relight:
            return LightingPart(env_sh, stats, True, files)
        if "cluster_digest" in data:
            rkey = relight_key(
                scene, proxies, order, n_dirs, mode, k, str(data["cluster_digest"]), **rsettings
            )
            rpath = root / f"relight-{rkey[:32]}.npz"
            rd = _load_relight(rpath, rkey)
            if rd is not None:
                return LightingPart(env_sh, stats, True, [*files, rpath], rd)
        # no (or a damaged) operator for this entry: the clustering is recomputed below
        # from the cached local environments, then the operator pass runs
    shared: dict = {}
    r = prepare_scene_lighting(
        scene,
        order,
        threshold,
        n_dirs,
        mode,
        k=k,
        cache_dir=cache_dir,
        progress=progress,
        use_cache=use_cache,
        shared=shared,
        relightable=relightable,
    )
    rd, rpath, digest = None, None, None
    if relight:
        rd, rcached, rpath, digest = build_relight(
            scene,
            proxies,
            r.clustering,
            r.positions,
            order,
            n_dirs,
            mode,
            k,
            root,
            progress,
            use_cache,
            occ=shared.get("occ"),
            grids=shared,
            **rsettings,
        )
        files.append(rpath)
    if use_cache:
        extra = {"cluster_digest": np.array(digest)} if digest is not None else {}
        atomic_save_npz(
            path,
            env=r.reconstructed.astype(np.float32),
            stats=np.array(json.dumps(r.stats, default=float)),
            hash=np.array(key),
            **extra,
        )
    env_sh = split_by_species(scene, r.reconstructed.astype(np.float32))
    return LightingPart(env_sh, r.stats, False, files, rd)


def _load_relight(path: Path, key: str) -> RelightData | None:
    data = load_npz_or_heal(path, "relight-operator cache")
    if data is None or not _valid(data, key, RelightData.FIELDS, path):
        return None
    try:
        return RelightData.from_arrays(data)
    except (KeyError, ValueError, TypeError):  # fields there but unreadable: damaged too
        import logging

        logging.getLogger("lumifolia.cache").warning(
            "%s: damaged relight-operator cache entry: removed, recomputing", path
        )
        path.unlink(missing_ok=True)
        return None


def interpolation_tables(
    clustering: Clustering, positions: np.ndarray, k: int = 8, chunk: int = 16384
) -> tuple[np.ndarray, np.ndarray]:
    """The bake's interpolation (as ``interpolate_environments`` does it, chunk by chunk):
    cluster ids (N, k+1) int32 and convex weights (N, k+1) float32."""
    n = len(positions)
    kk = min(k, clustering.n_clusters) + 1 if clustering.n_clusters > 1 else 1
    idx = np.zeros((n, kk), np.int32)
    w = np.zeros((n, kk), np.float32)
    for s in range(0, n, chunk):
        e = min(s + chunk, n)
        i, ww = interpolation_weights(clustering, positions[s:e], k, None, clustering.labels[s:e])
        idx[s:e], w[s:e] = i, ww
    return idx, w


def build_relight(
    scene: Scene,
    proxies: dict[str, CrownProxy],
    clustering: Clustering,
    positions: np.ndarray,
    order: int,
    n_dirs: int,
    mode: str,
    k: int,
    root: Path,
    progress: bool = False,
    use_cache: bool = True,
    occ: OcclusionScene | None = None,
    members: int = DEFAULT_MEMBERS,
    sun_directions: SunDirections | None = None,
    grid_columns: int = GRID_COLUMNS,
    grids: dict | None = None,
    options: OperatorOptions | None = None,
) -> tuple[RelightData, bool, Path, str]:
    """The relighting operator of a clustered bake: (data, whether from the cache, its file,
    the clustering's digest). The file's key (:func:`relight_key`) holds the geometry, the
    settings and the clustering — not the sky, so every sky a bake is relit to uses the same
    file. ``grids``: a dict that may hold the sun grids the signature built (shared)."""
    sd = sun_directions or SunDirections()
    idx, w = interpolation_tables(clustering, positions, k)
    h = Hasher().add_array(np.asarray(clustering.labels, np.int64)).add_array(idx).add_array(w)
    if clustering.high is not None:
        h.add_array(np.asarray(clustering.high_of_cluster, np.int64))
        h.add_json(clustering.low_order)
    digest = h.hexdigest()
    opts = options or OperatorOptions()
    key = relight_key(
        scene, proxies, order, n_dirs, mode, k, digest, members, sd, grid_columns, opts
    )
    path = Path(root) / f"relight-{key[:32]}.npz"
    if use_cache:
        rd = _load_relight(path, key)
        if rd is not None:
            return rd, True, path, digest
    occ = occ if occ is not None and occ.mode == mode else OcclusionScene(scene, proxies, mode)
    op = cluster_operator_pass(
        occ,
        scene,
        clustering,
        order,
        n_dirs,
        members=members,
        sun_directions=sd,
        grid_columns=grid_columns,
        grid_layers=opts.grid_layers,
        ground_columns=opts.ground_columns,
        progress=progress,
        grids=grids,
        sun_basis=opts.sun_basis,
        crown_rays=opts.crown_rays,
        path_grid=opts.path_grid,
    )
    rd = RelightData(
        order=order,
        sun_directions=sd,
        sky_lo=op["sky_lo"],
        sun_lo=op["sun_lo"],
        sky_hi=op["sky_hi"],
        sun_hi=op["sun_hi"],
        high_of_cluster=(
            None if clustering.high is None else np.asarray(clustering.high_of_cluster, np.int32)
        ),
        index=idx,
        weights=w,
        species=tuple((ps.name, int(ps.count)) for ps in scene.species),
        stats={**op["stats"], "clusters": clustering.n_clusters},
        sun_basis=opts.sun_basis,
    )
    rd.stats["bytes"] = rd.nbytes()
    if use_cache:
        atomic_save_npz(path, **rd.to_arrays(), hash=np.array(key))
    return rd, False, path, digest


def relight_key(
    scene: Scene,
    proxies: dict[str, CrownProxy],
    order: int,
    n_dirs: int,
    mode: str,
    k: int,
    cluster_digest: str,
    members: int = DEFAULT_MEMBERS,
    sun_directions: SunDirections | None = None,
    grid_columns: int = GRID_COLUMNS,
    options: OperatorOptions | None = None,
) -> str:
    """The operator file's key: geometry (not the sky), settings, and the clustering's
    digest (labels, interpolation tables; kept in the lighting cache entry)."""
    sd = sun_directions or SunDirections()
    opts = options or OperatorOptions()
    rs = {
        "version": RELIGHT_VERSION,
        "order": order,
        "n_dirs": n_dirs,
        "mode": mode,
        "k": k,
        "members": members,
        "elevations": list(sd.elevations),
        "n_azimuth": sd.n_azimuth,
        "paths": [[list(v) for v in p] for p in sd.paths],
        "path_tolerance": sd.path_tolerance,
        "grid_columns": grid_columns,
        "grid_layers": opts.grid_layers,
        "ground_columns": opts.ground_columns,
        "sun_basis": opts.sun_basis,
        "crown_rays": opts.crown_rays,
        "path_grid": list(opts.path_grid) if sd.paths else None,
        "clustering": cluster_digest,
    }
    return scene_hash(scene, proxies, rs, sky=False)


def terrain_transfer(
    scene: Scene,
    order: int = 5,
    n_dirs: int = 64,
    cache_dir: Path | None = None,
    use_cache: bool = True,
) -> np.ndarray:
    """Per terrain vertex SH transfer (V, n²) of the sky occluded by plants and terrain (cached)."""
    return compute_terrain_transfer(scene, order, n_dirs, cache_dir, use_cache)[0]


def compute_terrain_transfer(
    scene: Scene,
    order: int = 5,
    n_dirs: int = 64,
    cache_dir: Path | None = None,
    use_cache: bool = True,
) -> tuple[np.ndarray, bool, Path | None]:
    """:func:`terrain_transfer`, whether it came from the cache, and its cache file."""
    if scene.terrain is None:
        return np.zeros((0, order * order), np.float32), False, None
    proxies = scene_proxies(scene)
    key = scene_hash(
        scene,
        proxies,
        {
            "order": order,
            "n_dirs": n_dirs,
            "mode": "proxy",
            "what": "terrain",
            "terrain_version": TERRAIN_VERSION,
        },
    )
    path = Path(cache_dir or default_cache_dir() / "envlight") / f"terrain-{key[:32]}.npz"
    data = load_npz_or_heal(path, "terrain-transfer cache") if use_cache else None
    if data is not None and _valid(data, key, ("transfer",), path):
        return data["transfer"], True, path
    occ = OcclusionScene(scene, proxies, "proxy")
    tv = terrain_transfer_with(occ, scene, order, n_dirs)
    if use_cache:
        atomic_save_npz(path, transfer=tv, hash=np.array(key))
    return tv, False, path
