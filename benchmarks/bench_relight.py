"""Relight a bake under new skies vs a fresh bake of the lighting part, side by side (issue 17).

    python benchmarks/bench_relight.py [--scene meadow_100k] [--skies all|captured|physical|N,..]
        [--cache DIR] [--members 8] [--json]

For the scene: the lighting part under the scene's own sky (cold cache: local environments,
clustering) and the relighting operator (envlight/operator.py), both timed; then for every
sky: ``relight`` (the operator applied, what ``lumifolia.bake.relight.relight`` does) and
a fresh lighting part under that sky (``prepare_scene_lighting``, no cache), timed in the
same process one after the other. Irradiance differences (the project's measure, relative
luminance irradiance on six axis normals, per instance; mean and max over instances):

* ``vs_fresh``: relit vs the fresh bake's environments (what a re-bake would hand the
  renderer; it re-clusters under the new sky, so both sides carry a clustering error);
* ``vs_same_clusters``: relit vs the fresh per-instance environments reduced through the
  bake's own clusters and interpolation (the error relighting itself adds: sun-direction
  blend, coarse sun grids, representatives);
* ``fresh_cluster_error``: the fresh bake's own clustering error (its environments vs its
  per-instance ones), for scale.

Skies: the four captured ones in /work/shared/data/skies and Hosek–Wilkie physical skies at
six hours of 21 June 2026 at the scene's location (the terrain's, or Heidelberg's for a
scene without a georeferenced terrain). The baked scene's operator is cached in --cache, so
runs with a few skies each can share it. Measured, never asserted; docs/relight.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

SKIES = Path("/work/shared/data/skies")
HOURS = ("07:00", "09:00", "11:00", "13:00", "15:00", "17:00")
OFF_HOURS = ("07:10", "11:30", "15:50")
DATE = "2026-06-21"
HEIDELBERG = {"latitude": 49.41, "longitude": 8.69}


def _where(scene) -> dict:
    """The scene's location (its terrain's, else Heidelberg's)."""
    from lumifolia.scene.loader import terrain_location

    where = terrain_location(scene.terrain) if scene.terrain is not None else None
    return {k: where[k] for k in ("latitude", "longitude")} if where else HEIDELBERG


def _skies(which: str, scene, order: int) -> list[tuple[str, object]]:
    """``which``: all, captured, physical, or names/hours joined by commas; a "+off" suffix
    adds the physical skies at OFF_HOURS (between a 20-minute day path's samples)."""
    from lumifolia.sky import load_skylight, physical_skylight

    out = []
    off = which.endswith("+off")
    which = which.removesuffix("+off")
    if which in ("all", "captured") or "," in which or "_" in which:
        files = sorted(SKIES.glob("*.hdr")) + sorted(SKIES.glob("*.exr"))
        for f in files:
            if which in ("all", "captured") or f.stem in which.split(","):
                out.append((f.stem, load_skylight(f, sh_order=order)))
    where = _where(scene)
    hours = HOURS + (OFF_HOURS if off else ())
    for h in hours:
        if which in ("all", "physical") or h in which.split(",") or h == which or h in OFF_HOURS:
            when = f"{DATE}T{h}+02:00"
            out.append((f"hosek {when}", physical_skylight(sh_order=order, when=when, **where)))
    return out


def _errors(approx: np.ndarray, exact: np.ndarray) -> dict:
    from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error

    e = irradiance_rel_error(irradiance_features(approx), irradiance_features(exact))
    return {"mean": float(e.mean()), "max": float(e.max()), "p95": float(np.percentile(e, 95))}


def _through_clusters(exact: np.ndarray, cl, rd) -> np.ndarray:
    """Per-instance environments reduced as the bake reduces them: cluster means (the
    mixed-order store's high bands from the coarse clusters), then rd's interpolation."""
    c = cl.n_clusters
    cnt = np.bincount(cl.labels, minlength=c).astype(np.float64)
    maps = np.zeros((c,) + exact.shape[1:])
    np.add.at(maps, cl.labels, exact)
    maps /= np.maximum(cnt, 1)[:, None, None]
    if cl.high is not None:
        lo = cl.low_order**2
        h = cl.high
        hm = np.zeros((h.n_clusters,) + exact.shape[1:])
        np.add.at(hm, h.labels, exact)
        hm /= np.maximum(np.bincount(h.labels, minlength=h.n_clusters), 1)[:, None, None]
        maps[:, lo:] = hm[cl.high_of_cluster, lo:]
    return np.einsum("pk,pkac->pac", rd.weights, maps[rd.index].astype(np.float32))


def main(argv: list[str] | None = None) -> int:
    from lumifolia.envlight.prepare import (
        DEFAULT_THRESHOLD,
        RELIGHT_THRESHOLD,
        build_relight,
        prepare_scene_lighting,
        scene_proxies,
    )
    from lumifolia.scene.default import shipped_scene_path
    from lumifolia.scene.loader import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="meadow_100k")
    ap.add_argument("--skies", default="all")
    ap.add_argument("--cache", default="/tmp/bench_relight_cache")
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--order", type=int, default=5)
    ap.add_argument(
        "--bake-sky", default=None, help="bake under this sky (a name as in --skies) instead"
    )
    ap.add_argument(
        "--clustering",
        choices=("signature", "environments"),
        default="signature",
        help="signature: the relightable bake's sky-independent clustering (what "
        "BakeSettings.relight bakes use); environments: clusters fitted to each sky",
    )
    ap.add_argument("--threshold", type=float, default=None)
    ap.add_argument(
        "--ground-columns", type=int, default=None, help="operator ground grid (default: its own)"
    )
    ap.add_argument("--grid-layers", type=int, default=None, help="operator crown grid layers")
    ap.add_argument(
        "--crown", choices=("grid", "rays"), default=None, help="crown hits: 3-D grid or rays"
    )
    ap.add_argument("--sun-basis", choices=("bounce", "vector"), default=None)
    ap.add_argument(
        "--path-grid",
        default=None,
        metavar="C,L,G",
        help="the stored paths' grids: crown columns, layers, ground columns",
    )
    ap.add_argument(
        "--day-path",
        type=float,
        default=None,
        metavar="MINUTES",
        help="also store the benchmark day's sun path every MINUTES (a time slider's bake)",
    )
    ap.add_argument(
        "--sky-suns",
        action="store_true",
        help="also store the captured skies' own sun directions (a bake for those skies)",
    )
    ap.add_argument(
        "--off-hours",
        action="store_true",
        help="also physical skies between the path's samples (07:10, 11:30, 15:50)",
    )
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    say = lambda *x: print(*x, file=sys.stderr, flush=True)  # noqa: E731

    scene = load_scene(shipped_scene_path(a.scene))
    if a.bake_sky:
        scene = replace(scene, sky=_skies(a.bake_sky, scene, a.order)[0][1])
    n = sum(ps.count for ps in scene.species)
    cache = Path(a.cache) / a.scene
    cache.mkdir(parents=True, exist_ok=True)
    say(f"{a.scene}: {n} instances, load {os.getloadavg()}")

    t = time.perf_counter()
    shared: dict = {}
    relightable = a.clustering == "signature"
    if a.threshold is not None:
        th = a.threshold
    else:  # the bake's own choice: sky-tuned or relightable
        th = RELIGHT_THRESHOLD if relightable else DEFAULT_THRESHOLD
    base = prepare_scene_lighting(
        scene,
        a.order,
        th,
        cache_dir=cache,
        progress=True,
        shared=shared,
        relightable=relightable,
    )
    t_light = time.perf_counter() - t
    from lumifolia.envlight.operator import OperatorOptions
    from lumifolia.envlight.sundirs import SunDirections

    d = OperatorOptions()
    opts = OperatorOptions(
        grid_layers=a.grid_layers or d.grid_layers,
        ground_columns=a.ground_columns or d.ground_columns,
        sun_basis=a.sun_basis or d.sun_basis,
        crown_rays=d.crown_rays if a.crown is None else a.crown == "rays",
        path_grid=tuple(int(x) for x in a.path_grid.split(",")) if a.path_grid else d.path_grid,
    )
    sd = SunDirections()
    where = _where(scene)
    if a.day_path:
        sd = SunDirections.along_day(
            DATE, where["latitude"], where["longitude"], a.day_path, "+02:00"
        )
    if a.sky_suns:
        suns = [[s.sun.direction] for _, s in _skies("captured", scene, a.order)]
        sd = SunDirections.with_paths(sd.paths + tuple(suns), sd)
    t = time.perf_counter()
    rd, rcached, _, _ = build_relight(  # the sun grids: shared with the signature
        scene,
        scene_proxies(scene),
        base.clustering,
        base.positions,
        a.order,
        128,
        base.mode,
        8,
        cache,
        progress=True,
        occ=shared.get("occ"),
        members=a.members,
        grids=shared,
        sun_directions=sd,
        options=opts,
    )
    t_op = time.perf_counter() - t
    res = {
        "scene": a.scene,
        "instances": n,
        "clusters": base.clustering.n_clusters,
        "lighting_seconds": t_light,
        "lighting_cached": base.cached,
        "operator_seconds": t_op if not rcached else rd.stats["seconds"],
        "operator_cached": rcached,
        "operator_stats": rd.stats,
        "operator_mb": rd.nbytes() / 2**20,
        "threshold": th,
        "operator_options": {**opts.__dict__, "sun_directions": sd.count},
        "bake_seconds": t_light + (t_op if not rcached else rd.stats["seconds"]),
        "clustering": a.clustering,
        "signature_seconds": base.stats.get("seconds_signature"),
        "own_error_baked_sky": _errors(base.reconstructed, base.exact),
        "skies": [],
    }
    say(json.dumps({k: v for k, v in res.items() if k != "skies"}, default=float))
    for name, sky in _skies(a.skies + ("+off" if a.off_hours else ""), scene, a.order):
        t = time.perf_counter()
        relit = rd.environments_flat(sky)
        t_relight = time.perf_counter() - t
        s2 = replace(scene, sky=sky)
        t = time.perf_counter()
        # cold local environments; the signature (geometry only) as a re-bake finds it:
        # cached, copied into an empty cache folder
        with tempfile.TemporaryDirectory() as tmp:
            for f in cache.glob("signature-*.npz"):
                shutil.copy(f, tmp)
            fresh = prepare_scene_lighting(
                s2, a.order, th, progress=False, cache_dir=Path(tmp), relightable=relightable
            )
        t_fresh = time.perf_counter() - t
        row = {
            "sky": name,
            "sun_elevation_deg": (
                None
                if sky.sun is None
                else float(np.degrees(np.arcsin(np.clip(sky.sun.direction[1], -1, 1))))
            ),
            "relight_seconds": t_relight,
            "fresh_seconds": t_fresh,
            "speedup": t_fresh / t_relight,
            "vs_fresh": _errors(relit, fresh.reconstructed),
            "vs_fresh_exact": _errors(relit, fresh.exact),
            "vs_same_clusters": _errors(relit, _through_clusters(fresh.exact, base.clustering, rd)),
            "fresh_cluster_error": _errors(fresh.reconstructed, fresh.exact),
            "same_clustering": bool(
                np.array_equal(fresh.clustering.labels, base.clustering.labels)
            ),
            "load": os.getloadavg()[0],
        }
        say(json.dumps(row, default=float))
        res["skies"].append(row)
    if a.json:
        print(json.dumps(res, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
