"""Benchmark of scenes and local environments (measured, never asserted).

    python benchmarks/bench_scene.py [--quick] [--json out.json]

1. the shipped 100,000-instance scene (meadow_100k): load + placement, local environments
   (crown proxies), clustering at the default threshold, storage and errors, peak memory;
   a threshold sweep; the per-instance sampling noise (a second, rotated direction set on
   a random subset);
2. proxy vs full geometry: the same small stand with crown proxies and with the full meshes;
3. the default meadow through `prepare_scene_lighting` (what `lumifolia scene stats` does).

Wall time and process CPU time are both reported: on a shared machine the wall time
depends on the load (os.getloadavg is printed too).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

import numpy as np


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array(
        [[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]]
    )


def bench_100k(quick: bool) -> dict:
    from lumifolia.envlight.cluster import cluster_environments
    from lumifolia.envlight.geometry import OcclusionScene
    from lumifolia.envlight.interpolate import interpolate_environments
    from lumifolia.envlight.local import local_environments_flat
    from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error, sh_rel_error
    from lumifolia.envlight.prepare import (
        DEFAULT_CRITERION,
        DEFAULT_FEATURE_WEIGHT,
        DEFAULT_HIGH_BAND_FACTOR,
        DEFAULT_THRESHOLD,
        evaluate,
        instance_positions,
        scene_proxies,
    )
    from lumifolia.scene import load_scene, shipped_scene_path

    out: dict = {"loadavg_start": os.getloadavg()}
    t0, c0 = time.perf_counter(), time.process_time()
    scene = load_scene(shipped_scene_path("meadow_100k"))
    out["instances"] = scene.n_instances
    out["per_species"] = {p.name: p.count for p in scene.species}
    out["seconds_load_scene"] = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    proxies = scene_proxies(scene)
    out["proxies"] = {k: {"a": p.a, "b": p.b, "opacity": p.opacity} for k, p in proxies.items()}
    occ = OcclusionScene(scene, proxies, "proxy")
    out["proxy_triangles"] = occ.n_triangles
    env = local_environments_flat(scene, proxies, order=5, n_dirs=128, occ=occ, progress=True)
    out["seconds_local_env"] = time.perf_counter() - t0
    out["cpu_seconds_local_env"] = time.process_time() - c0
    pos = instance_positions(scene)
    t0, c0 = time.perf_counter(), time.process_time()
    cl = cluster_environments(
        pos,
        env,
        DEFAULT_THRESHOLD,
        DEFAULT_CRITERION,
        feature_weight=DEFAULT_FEATURE_WEIGHT,
        high_band_factor=DEFAULT_HIGH_BAND_FACTOR,
    )
    rec = interpolate_environments(cl, pos, labels=cl.labels)
    out["seconds_clustering"] = time.perf_counter() - t0
    out["cpu_seconds_clustering"] = time.process_time() - c0
    out["default"] = {
        "threshold": DEFAULT_THRESHOLD,
        "criterion": DEFAULT_CRITERION,
        "feature_weight": DEFAULT_FEATURE_WEIGHT,
        "high_band_factor": DEFAULT_HIGH_BAND_FACTOR,
        "clusters": cl.n_clusters,
        "high_band_clusters": cl.high.n_clusters if cl.high is not None else None,
        "storage_ratio": cl.storage_bytes() / (env.size * 4),
        **evaluate(env, rec),
    }
    out["peak_rss_mb"] = _rss_mb()
    sweep = []
    configs = [(DEFAULT_FEATURE_WEIGHT, DEFAULT_HIGH_BAND_FACTOR), (DEFAULT_FEATURE_WEIGHT, None)]
    configs += [(0.0, None)]
    for fw, hb in configs:
        for th in (0.1, 0.05) if quick else (0.2, 0.1, 0.07, 0.05, 0.04, 0.03):
            c = cluster_environments(
                pos, env, th, DEFAULT_CRITERION, feature_weight=fw, high_band_factor=hb
            )
            r = interpolate_environments(c, pos, labels=c.labels)
            sweep.append(
                {
                    "feature_weight": fw,
                    "high_band_factor": hb,
                    "threshold": th,
                    "clusters": c.n_clusters,
                    "high_band_clusters": c.high.n_clusters if c.high is not None else None,
                    "storage_ratio": c.storage_bytes() / (env.size * 4),
                    **evaluate(env, r),
                }
            )
    out["sweep"] = sweep
    # sampling noise: the same instances with a rotated direction set
    rng = np.random.default_rng(0)
    sub = np.sort(rng.choice(len(pos), 2000 if quick else 5000, replace=False))
    env2 = local_environments_flat(
        scene, proxies, order=5, n_dirs=128, occ=occ, subset=sub, rotation=_rot(0.7), progress=False
    )
    fe, f2 = irradiance_features(env[sub]), irradiance_features(env2)
    out["noise_irradiance_rel_error_mean"] = float(irradiance_rel_error(f2, fe).mean())
    out["noise_sh_rel_error_mean"] = float(sh_rel_error(env2, env[sub]).mean())
    # error of the clustered result against the independent estimate (it averages sampling noise)
    out["default"]["irradiance_rel_error_vs_independent"] = float(
        irradiance_rel_error(irradiance_features(rec[sub]), f2).mean()
    )
    out["loadavg_end"] = os.getloadavg()
    return out


def bench_proxy_vs_full() -> dict:
    """A stand of broadleaf trees and shrubs under the shipped sky: proxies vs full meshes."""
    from lumifolia.envlight.local import local_environments_flat
    from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error, sh_rel_error
    from lumifolia.envlight.prepare import scene_proxies
    from lumifolia.plants import build_species
    from lumifolia.scene.placement import instance_transforms, poisson_disk
    from lumifolia.scene.types import Camera, PlacedSpecies, Scene
    from lumifolia.sky import default_sky_path, load_skylight
    from lumifolia.terrain import procedural_terrain

    terrain = procedural_terrain(size=120, spacing=2.0, amplitude=2.0, seed=1)
    rng = np.random.default_rng(2)
    species = []
    for name, spacing, n in (("broadleaf", 9.0, 24), ("shrub", 3.0, 80)):
        pts = poisson_disk((-35, 35, -35, 35), spacing, rng)[:n]
        y = terrain.height_at(pts[:, 0], pts[:, 1])
        m = instance_transforms(
            pts[:, 0],
            y,
            pts[:, 1],
            rng.uniform(0, 2 * np.pi, len(pts)),
            rng.uniform(0.8, 1.1, len(pts)),
        )
        species.append(PlacedSpecies(name, build_species(name, seed=1), m))
    scene = Scene(
        "stand",
        load_skylight(default_sky_path()),
        terrain,
        species,
        {"main": Camera("main", np.array([0, 2, 40.0]), np.zeros(3))},
    )
    proxies = scene_proxies(scene)
    res = {
        "instances": scene.n_instances,
        "full_triangles": sum(p.count * p.model.n_triangles for p in species),
    }
    envs = {}
    for mode in ("proxy", "full"):
        t0 = time.perf_counter()
        envs[mode] = local_environments_flat(scene, proxies, n_dirs=256, mode=mode, progress=False)
        res[f"seconds_{mode}"] = time.perf_counter() - t0
    envs["full_rot"] = local_environments_flat(
        scene, proxies, n_dirs=256, mode="full", rotation=_rot(0.7), progress=False
    )
    ff = irradiance_features(envs["full"])
    res["proxy_vs_full_irradiance_rel_error_mean"] = float(
        irradiance_rel_error(irradiance_features(envs["proxy"]), ff).mean()
    )
    res["proxy_vs_full_sh_rel_error_mean"] = float(sh_rel_error(envs["proxy"], envs["full"]).mean())
    res["full_noise_irradiance_rel_error_mean"] = float(
        irradiance_rel_error(irradiance_features(envs["full_rot"]), ff).mean()
    )
    res["proxy_vs_full_bias_up"] = float(
        irradiance_features(envs["proxy"])[:, 2].mean() / ff[:, 2].mean() - 1
    )
    res["proxy_vs_full_bias_side"] = float(
        irradiance_features(envs["proxy"])[:, [0, 1, 4, 5]].mean() / ff[:, [0, 1, 4, 5]].mean() - 1
    )
    return res


def bench_default_meadow() -> dict:
    from lumifolia.envlight import prepare_scene_lighting, terrain_transfer
    from lumifolia.scene import default_scene

    t0 = time.perf_counter()
    s = default_scene()
    t_load = time.perf_counter() - t0
    r = prepare_scene_lighting(s, progress=False, use_cache=False)
    t0 = time.perf_counter()
    tv = terrain_transfer(s, use_cache=False)
    return {
        "seconds_load_scene": t_load,
        **r.stats,
        "seconds_terrain_transfer": time.perf_counter() - t0,
        "terrain_vertices": len(tv),
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", default="100k,proxy,meadow")
    args = ap.parse_args()
    res = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count()}
    only = args.only.split(",")
    if "100k" in only:
        res["meadow_100k"] = bench_100k(args.quick)
        print(json.dumps(res["meadow_100k"], default=float), file=sys.stderr, flush=True)
    if "proxy" in only:
        res["proxy_vs_full"] = bench_proxy_vs_full()
        print(json.dumps(res["proxy_vs_full"], default=float), file=sys.stderr, flush=True)
    if "meadow" in only:
        res["default_meadow"] = bench_default_meadow()
    text = json.dumps(res, indent=2, default=float)
    print(text)
    if args.json:
        from lumifolia.cache import atomic_write_bytes

        atomic_write_bytes(args.json, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
