"""The bake on Ray: halo width against the untiled environments, and scaling with workers.

    python benchmarks/bench_scaling.py halo [--tile 100] [--halos 0,10,20,30,50] [--mode proxy]
    python benchmarks/bench_scaling.py scaling [--scene meadow_100k] [--side 1000] \
        [--workers 1,2,4] [--cache DIR]
    python benchmarks/bench_scaling.py tile [--scene meadow_100k]
    python benchmarks/bench_scaling.py terrain-tile [--scene meadow_1m]
    python benchmarks/bench_scaling.py terrain-halo [--scene meadow_100k] [--tile 200] \
        [--halos 0,25,50,100,200]

``halo``: the default meadow's local environments traced whole (today's untiled result) and
per tile of ``--tile`` metres with each halo width; the irradiance error of each against the
untiled one, over all plants and over those within one halo of a tile border, beside the
sampling noise (the untiled result with its direction set turned: an independent estimate).

``scaling``: warms the cache's scene-independent parts (PRT, impostors, terrain) with one bake,
then bakes the lighting cold (its tile files removed; ``--cold-terrain``: the terrain's too)
with the Ray engine and 1, 2, 4 workers:
wall seconds, speed-up, the driver's peak RSS and each worker's. ``--side S`` keeps the
instances of ``--scene`` within the central S × S metres (meadow_1m with --side 1000 is a
quarter of it, ~250k instances): what fits this shared 2-core machine's time.
``tile``: the scene's largest tile task alone, in this process: one thread's seconds, the
task's own peak memory, bytes in and out.
``terrain-halo``: the terrain transfer traced whole (``compute_terrain_transfer``, today's
untiled result) and per tile (``envlight.terrain_tiles``) with each halo width: the
difference of the vertices' irradiance under a uniform sky (relative, and as a fraction of the
open sky's π), seconds, plants per tile, the largest tile's occlusion-scene size.
Each run is a child process (a fresh driver: its peak RSS is its own). Prints one JSON object
per measurement on stdout; measured, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _irr_err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error

    return irradiance_rel_error(irradiance_features(a), irradiance_features(b))


def halo(args) -> None:
    from scipy.spatial.transform import Rotation

    from lumifolia.envlight import tiles as tl
    from lumifolia.envlight.local import local_environments_flat
    from lumifolia.envlight.prepare import choose_mode, scene_proxies
    from lumifolia.scene import load_scene, resolve_scene

    scene = load_scene(resolve_scene(args.scene))
    mode = args.mode or choose_mode(scene)
    proxies = scene_proxies(scene)
    order, n_dirs = 5, 128
    t = time.perf_counter()
    whole = local_environments_flat(scene, proxies, order, n_dirs, mode, progress=False)
    t_whole = time.perf_counter() - t
    rot = Rotation.from_euler("xyz", [0.3, 0.7, 0.2]).as_matrix()
    other = local_environments_flat(
        scene, proxies, order, n_dirs, mode, progress=False, rotation=rot
    )
    noise = _irr_err(other, whole)
    pos = tl.instance_positions(scene)
    lo = pos[:, [0, 2]].min(0)
    frac = np.mod(pos[:, [0, 2]] - lo, args.tile)
    border_dist = np.minimum(frac, args.tile - frac).min(1)  # to the nearest tile border
    base = tl.base_scene(scene)
    print(
        json.dumps(
            {
                "what": "untiled",
                "scene": scene.name,
                "instances": scene.n_instances,
                "mode": mode,
                "seconds": round(t_whole, 2),
                "noise_irr_err_mean": float(noise.mean()),
                "noise_irr_err_p99": float(np.percentile(noise, 99)),
                "load": os.getloadavg(),
            }
        ),
        flush=True,
    )
    for h in [float(x) for x in args.halos.split(",")]:
        t = time.perf_counter()
        tiles = tl.plan_tiles(pos, args.tile, h)
        out = np.zeros_like(whole)
        for tile in tiles:
            sub = tl.tile_scene(base, tl.tile_transforms(scene, tile))
            out[tile.receivers] = local_environments_flat(
                sub, proxies, order, n_dirs, mode, progress=False, subset=tile.local_receivers
            )
        secs = time.perf_counter() - t
        e = _irr_err(out, whole)
        near = border_dist < max(h, 10.0)
        dc = (out[:, 0].mean(1) - whole[:, 0].mean(1)) / whole[:, 0].mean(1)
        print(
            json.dumps(
                {
                    "what": "tiled",
                    "tile_m": args.tile,
                    "halo_m": h,
                    "tiles": len(tiles),
                    "members_per_receiver": sum(len(t.members) for t in tiles) / len(pos),
                    "seconds": round(secs, 2),
                    "irr_err_mean": float(e.mean()),
                    "irr_err_p99": float(np.percentile(e, 99)),
                    "irr_err_max": float(e.max()),
                    "border_plants": int(near.sum()),
                    "border_irr_err_mean": float(e[near].mean()) if near.any() else 0.0,
                    "dc_bias_mean": float(dc.mean()),
                    "load": os.getloadavg(),
                },
                default=float,
            ),
            flush=True,
        )


CHILD = r"""
import json, sys, time
import numpy as np
from dataclasses import replace
from lumifolia.bake import bake
from lumifolia.bake.report import summary
from lumifolia.baked import BakeSettings
from lumifolia.scene import load_scene, resolve_scene
from lumifolia.scene.types import PlacedSpecies
scene_name, side, workers, cache, engine, relight = sys.argv[1:7]
t = time.perf_counter()
scene = load_scene(resolve_scene(scene_name))
side = float(side)
if side > 0:
    sp = []
    for ps in scene.species:
        p = ps.positions
        keep = (np.abs(p[:, 0]) <= side / 2) & (np.abs(p[:, 2]) <= side / 2)
        sp.append(PlacedSpecies(ps.name, ps.model, ps.world_from_object[keep]))
    scene = replace(scene, species=sp, name=f"{scene.name}[{side:.0f} m]")
t_load = time.perf_counter() - t
from lumifolia.bake.engine.tasks import peak_rss_mb
load_peak = peak_rss_mb()
try:  # reset the peak (VmHWM) so the bake's own peak is measured, not the scene generator's
    open("/proc/self/clear_refs", "w").write("5")
except OSError:
    pass
s = BakeSettings.draft()
if "relight" in BakeSettings.__dataclass_fields__:
    s = replace(s, relight=relight == "1")
w = None if workers == "0" else int(workers)
b = bake(scene, s, engine=engine, workers=w, cache_dir=cache)
r = summary(b)
r["load_seconds"] = t_load
r["load_peak_rss_mb"] = load_peak
print(json.dumps(r, default=float))
"""


def _child(scene, side, workers, cache, engine="ray", relight=False) -> dict:
    cmd = [sys.executable, "-c", CHILD, scene, str(side), str(workers), str(cache), engine]
    cmd.append("1" if relight else "0")
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.stderr.write(p.stderr[-4000:])
        raise SystemExit(f"bake child failed ({p.returncode})")
    r = json.loads(p.stdout.strip().splitlines()[-1])
    r["child_wall_s"] = time.perf_counter() - t
    return r


def scaling(args) -> None:
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    if not args.no_warm:  # (meadow_1m: warm PRT and impostors with meadow_100k, same species)
        warm = _child(args.scene, args.side, 0, cache, engine="local")
        print(json.dumps({"what": "warm-up", **_pick(warm)}), flush=True)
    base = None
    for w in [int(x) for x in args.workers.split(",")]:
        for f in (cache / "envlight").glob("*"):
            cold = ("tile-", "interp-") + (("terrain-",) if args.cold_terrain else ())
            if not args.keep and f.name.startswith(cold):
                f.unlink()  # the lighting (and the terrain) cold; PRT, impostors stay warm
        r = _child(args.scene, args.side, w, cache)
        light = r["seconds"].get("lighting", 0.0)  # the lighting tasks' seconds, summed
        base = base or r["seconds"]["total"]
        print(
            json.dumps(
                {
                    "what": "ray",
                    "workers": w,
                    "speedup": base / r["seconds"]["total"],
                    "lighting_task_seconds": light,
                    "lighting_cpu_seconds": r.get("cpu_seconds", {}).get("lighting"),
                    **_pick(r),
                }
            ),
            flush=True,
        )
    if args.clean:
        shutil.rmtree(cache, ignore_errors=True)


def _pick(r: dict) -> dict:
    return {
        "scene": r["scene"],
        "instances": r["counts"]["instances"],
        "clusters": r["counts"]["clusters"],
        "engine": r["engine"],
        "tasks": r["tasks"],
        "resumed_tasks": r["resumed_tasks"],
        "total_s": r["seconds"]["total"],
        "part_seconds": r["seconds"],  # per part, its tasks' wall seconds summed
        "cpu_seconds": r.get("cpu_seconds", {}),  # per part, its tasks' CPU seconds summed
        "load_s": r["load_seconds"],
        "load_peak_rss_mb": r["load_peak_rss_mb"],
        "driver_peak_rss_mb": r["peak_rss_mb"],
        "worker_peak_rss_mb": sorted(r["worker_peak_rss_mb"].values()),
        "lighting": r["lighting"],
        "loadavg": os.getloadavg(),
    }


def tile(args) -> None:
    """One tile task in this fresh process: its seconds, its own peak memory (VmHWM after a
    reset) and the bytes it takes in and gives back (pickled, what Ray moves)."""
    import pickle
    import tempfile

    from lumifolia.bake.engine.tasks import peak_rss_mb
    from lumifolia.envlight import tiles as tl
    from lumifolia.envlight.prepare import choose_mode, scene_proxies
    from lumifolia.scene import load_scene, resolve_scene

    scene = load_scene(resolve_scene(args.scene))
    mode = choose_mode(scene)
    proxies = scene_proxies(scene)
    settings = tl.lighting_settings(5, 128, mode)
    base = tl.base_scene(scene)
    key0 = tl.base_key(base, proxies, settings)
    tiles = tl.plan_tiles(tl.instance_positions(scene), tl.TILE_SIZE, tl.HALO)
    t = max(tiles, key=lambda t: len(t.receivers))
    xf = tl.tile_transforms(scene, t)
    rec = t.local_receivers
    shared_bytes = len(pickle.dumps((base, proxies), protocol=5))
    own_bytes = len(pickle.dumps((xf, rec), protocol=5))
    before = peak_rss_mb()
    del scene
    import gc

    gc.collect()
    open("/proc/self/clear_refs", "w").write("5")
    base_rss = peak_rss_mb()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        r = tl.compute_tile(base, proxies, xf, rec, settings, tl.tile_key(key0, xf, rec), d, 1)
        secs = time.perf_counter() - t0
        file_bytes = Path(r["path"]).stat().st_size
    print(
        json.dumps(
            {
                "what": "tile",
                "scene": args.scene,
                "tiles": len(tiles),
                "receivers": len(t.receivers),
                "members": len(t.members),
                "receivers_per_tile_mean": float(np.mean([len(x.receivers) for x in tiles])),
                "members_per_receiver": sum(len(x.members) for x in tiles)
                / sum(len(x.receivers) for x in tiles),
                "seconds_one_thread": secs,
                "rss_before_mb": base_rss,
                "tile_peak_rss_mb": peak_rss_mb(),
                "tile_working_set_mb": peak_rss_mb() - base_rss,
                "load_peak_rss_mb": before,
                "bytes_shared_once": shared_bytes,
                "bytes_in": own_bytes,
                "bytes_out": len(pickle.dumps(r, protocol=5)),
                "clusters": len(r["clustering"]["centroids"]),
                "cache_file_bytes": file_bytes,
                "loadavg": os.getloadavg(),
            }
        ),
        flush=True,
    )


def terrain_halo(args) -> None:
    from lumifolia import sh
    from lumifolia.envlight import terrain_tiles as tt
    from lumifolia.envlight import tiles as tl
    from lumifolia.envlight.prepare import compute_terrain_transfer, scene_proxies
    from lumifolia.scene import load_scene, resolve_scene

    scene = load_scene(resolve_scene(args.scene))
    order, n_dirs = 5, 64
    proxies = scene_proxies(scene)
    t = time.perf_counter()
    whole = compute_terrain_transfer(scene, order, n_dirs, use_cache=False)[0]
    t_whole = time.perf_counter() - t
    c = np.zeros(order * order)
    c[0] = 1.0 / sh.eval_basis(np.array([[0.0, 1.0, 0.0]]), 1)[0, 0]  # uniform sky, L = 1
    e_whole = whole @ c
    smp = tt.samples(scene, tt.sample_spacing(scene, proxies))
    print(
        json.dumps(
            {
                "what": "terrain-untiled",
                "scene": scene.name,
                "instances": scene.n_instances,
                "terrain_vertices": smp.n_vertices,
                "samples": len(smp.pts),
                "seconds": round(t_whole, 2),
                "irradiance_mean_over_pi": float(e_whole.mean() / np.pi),
                "load": os.getloadavg(),
            }
        ),
        flush=True,
    )
    base = tl.base_scene(scene)
    origin = scene.terrain.positions[:, [0, 2]].astype(np.float64).min(0)
    xz = tl.instance_positions(scene)[:, [0, 2]]
    for h in [float(x) for x in args.halos.split(",")]:
        if h > args.tile:
            continue
        t = time.perf_counter()
        tiles = tt.plan(smp.pts, xz, origin, args.tile, h)
        key0 = tt.base_key(base, proxies, order, n_dirs, args.tile, h)
        vals = np.zeros((len(smp.pts), order * order), np.float32)
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            for tile in tiles:
                xf = tl.tile_transforms(scene, tile)
                p, n = smp.pts[tile.samples], smp.nrm[tile.samples]
                key = tt.tile_key(key0, xf, p, n)
                r = tt.compute_tile(base, proxies, xf, p, n, order, n_dirs, key, d)
                vals[tile.samples] = r["transfer"]
        tv = tt.assemble(smp, vals)
        secs = time.perf_counter() - t
        e = tv @ c
        rel = (e - e_whole) / np.maximum(e_whole, 1e-6)
        print(
            json.dumps(
                {
                    "what": "terrain-tiled",
                    "tile_m": args.tile,
                    "halo_m": h,
                    "tiles": len(tiles),
                    "plants_per_tile_mean": float(np.mean([len(x.members) for x in tiles])),
                    "plants_per_tile_max": int(max(len(x.members) for x in tiles)),
                    "seconds": round(secs, 2),
                    "rel_mean": float(np.abs(rel).mean()),
                    "rel_p99": float(np.percentile(np.abs(rel), 99)),
                    "rel_max": float(np.abs(rel).max()),
                    "rel_min_signed": float(rel.min()),
                    "abs_max_over_pi": float(np.abs(e - e_whole).max() / np.pi),
                    "abs_mean_over_pi": float(np.abs(e - e_whole).mean() / np.pi),
                    "coeff_max_abs": float(np.abs(tv - whole).max()),
                    "load": os.getloadavg(),
                },
                default=float,
            ),
            flush=True,
        )


def terrain_tile(args) -> None:
    """The largest terrain tile task alone in this fresh process (as ``tile`` for the
    lighting): seconds on one thread, its own peak memory, bytes in and out."""
    import gc
    import pickle
    import tempfile

    from lumifolia.bake.engine.tasks import peak_rss_mb
    from lumifolia.envlight import terrain_tiles as tt
    from lumifolia.envlight import tiles as tl
    from lumifolia.envlight.prepare import scene_proxies
    from lumifolia.scene import load_scene, resolve_scene

    scene = load_scene(resolve_scene(args.scene))
    proxies = scene_proxies(scene)
    smp = tt.samples(scene, tt.sample_spacing(scene, proxies))
    origin = scene.terrain.positions[:, [0, 2]].astype(np.float64).min(0)
    tiles = tt.plan(smp.pts, tl.instance_positions(scene)[:, [0, 2]], origin)
    t = max(tiles, key=lambda t: len(t.members))
    base = tl.base_scene(scene)
    xf = tl.tile_transforms(scene, t)
    p, n = smp.pts[t.samples], smp.nrm[t.samples]
    key = tt.tile_key(tt.base_key(base, proxies, 5, 64, tt.TILE_SIZE, tt.HALO), xf, p, n)
    shared_bytes = len(pickle.dumps((base, proxies), protocol=5))
    own_bytes = len(pickle.dumps((xf, p, n), protocol=5))
    before = peak_rss_mb()
    n_inst = scene.n_instances
    del scene
    gc.collect()
    open("/proc/self/clear_refs", "w").write("5")
    base_rss = peak_rss_mb()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        r = tt.compute_tile(base, proxies, xf, p, n, 5, 64, key, d, 1)
        secs = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "what": "terrain-tile",
                "scene": args.scene,
                "instances": n_inst,
                "tiles": len(tiles),
                "samples": len(t.samples),
                "plants": len(t.members),
                "plants_per_tile_mean": float(np.mean([len(x.members) for x in tiles])),
                "seconds_one_thread": secs,
                "rss_before_mb": base_rss,
                "tile_peak_rss_mb": peak_rss_mb(),
                "tile_working_set_mb": peak_rss_mb() - base_rss,
                "load_peak_rss_mb": before,
                "bytes_shared_once": shared_bytes,
                "bytes_in": own_bytes,
                "bytes_out": len(pickle.dumps(r, protocol=5)),
                "loadavg": os.getloadavg(),
            }
        ),
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("halo")
    h.add_argument("--scene", default=None)
    h.add_argument("--tile", type=float, default=100.0)
    h.add_argument("--halos", default="0,10,20,30,50")
    h.add_argument("--mode", choices=["proxy", "full"], default=None)
    s = sub.add_parser("scaling")
    s.add_argument("--scene", default="meadow_100k")
    s.add_argument("--side", type=float, default=0.0)
    s.add_argument("--workers", default="1,2,4")
    s.add_argument("--cache", default="/tmp/bench_scaling_cache")
    s.add_argument("--clean", action="store_true")
    s.add_argument("--no-warm", action="store_true", help="no local warm-up bake first")
    s.add_argument("--keep", action="store_true", help="keep the lighting's tile files")
    s.add_argument(
        "--cold-terrain", action="store_true", help="the terrain transfer cold in each run too"
    )
    t = sub.add_parser("tile")
    t.add_argument("--scene", default="meadow_100k")
    th = sub.add_parser("terrain-halo")
    th.add_argument("--scene", default="meadow_100k")
    th.add_argument("--tile", type=float, default=200.0)
    th.add_argument("--halos", default="0,25,50,100,200")
    tt_ = sub.add_parser("terrain-tile")
    tt_.add_argument("--scene", default="meadow_1m")
    args = ap.parse_args()
    cmds = {
        "halo": halo,
        "scaling": scaling,
        "tile": tile,
        "terrain-halo": terrain_halo,
        "terrain-tile": terrain_tile,
    }
    cmds[args.cmd](args)


if __name__ == "__main__":
    main()
