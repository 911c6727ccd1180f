"""The bake on Ray: halo width against the untiled environments, and scaling with workers.

    python benchmarks/bench_scaling.py halo [--tile 100] [--halos 0,10,20,30,50] [--mode proxy]
    python benchmarks/bench_scaling.py scaling [--scene meadow_100k] [--side 1000] \
        [--workers 1,2,4] [--cache DIR]

``halo``: the default meadow's local environments traced whole (today's untiled result) and
per tile of ``--tile`` metres with each halo width; the irradiance error of each against the
untiled one, over all plants and over those within one halo of a tile border, beside the
sampling noise (the untiled result with its direction set turned: an independent estimate).

``scaling``: warms the cache's scene-independent parts (PRT, impostors, terrain) with one bake,
then bakes the lighting cold (its tile files removed) with the Ray engine and 1, 2, 4 workers:
wall seconds, speed-up, the driver's peak RSS and each worker's. ``--side S`` keeps the
instances of ``--scene`` within the central S × S metres (meadow_1m with --side 1000 is a
quarter of it, ~250k instances): what fits this shared 2-core machine's time.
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
    warm = _child(args.scene, args.side, 0, cache, engine="local")
    print(json.dumps({"what": "warm-up", **_pick(warm)}), flush=True)
    base = None
    for w in [int(x) for x in args.workers.split(",")]:
        for f in (cache / "envlight").glob("*"):
            if f.name.startswith(("tile-", "interp-")):
                f.unlink()  # the lighting cold; PRT, terrain, impostors stay warm
        r = _child(args.scene, args.side, w, cache)
        light = sum(v for k, v in r["task_seconds"].items() if k.startswith("lighting:"))
        base = base or r["seconds"]["total"]
        print(
            json.dumps(
                {
                    "what": "ray",
                    "workers": w,
                    "speedup": base / r["seconds"]["total"],
                    "lighting_task_seconds": light,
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
        "load_s": r["load_seconds"],
        "load_peak_rss_mb": r["load_peak_rss_mb"],
        "driver_peak_rss_mb": r["peak_rss_mb"],
        "worker_peak_rss_mb": sorted(r["worker_peak_rss_mb"].values()),
        "lighting": r["lighting"],
        "loadavg": os.getloadavg(),
    }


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
    args = ap.parse_args()
    {"halo": halo, "scaling": scaling}[args.cmd](args)


if __name__ == "__main__":
    main()
