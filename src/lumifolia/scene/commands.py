"""``lumifolia scene``: info, stats (local environments + clustering), plot (error vs threshold)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lumifolia.cli import add_json_flag, count, float_in_range, set_handler
from lumifolia.errors import LumifoliaError


def _load(spec: str | None):
    from lumifolia.scene.default import resolve_scene
    from lumifolia.scene.loader import load_scene

    return load_scene(resolve_scene(spec))


def _map_extent(t) -> list[float]:
    """[west, south, east, north] of the terrain's samples in its CRS."""
    from lumifolia.terrain import terrain_extent

    x0, x1, z0, z1 = terrain_extent(t)
    w, n = t.geo.to_map(x0, z0)
    e, s = t.geo.to_map(x1, z1)
    return [float(w), float(s), float(e), float(n)]


def _info(args: argparse.Namespace) -> dict:
    from lumifolia.scene.loader import terrain_location
    from lumifolia.terrain import terrain_extent

    s = _load(args.scene)
    t = s.terrain
    return {
        "scene": s.name,
        "source": s.source,
        "instances": s.n_instances,
        "species": {
            ps.name: {"instances": ps.count, "triangles": ps.model.n_triangles} for ps in s.species
        },
        "terrain": None
        if t is None
        else {
            "grid": list(t.heights.shape),
            "spacing_m": t.spacing,
            "extent_m": list(terrain_extent(t)),
            "height_range_m": [float(t.heights.min()), float(t.heights.max())],
            "crs": None if t.geo is None else t.geo.crs,
            "map_extent": None if t.geo is None else _map_extent(t),
            "location": terrain_location(t),
            "drape": t.meta.get("drape"),
        },
        "survey": s.meta.get("survey", []),
        "sun": None
        if s.sky.sun is None
        else {"direction": s.sky.sun.direction, "irradiance": s.sky.sun.irradiance},
        "cameras": {
            n: {"eye": c.eye, "target": c.target, "fov_y_deg": c.fov_y_deg}
            for n, c in s.cameras.items()
        },
    }


def _stats(args: argparse.Namespace) -> dict:
    from lumifolia.envlight import prepare_scene_lighting

    s = _load(args.scene)
    r = prepare_scene_lighting(
        s,
        order=args.order,
        threshold=args.threshold,
        n_dirs=args.directions,
        mode=args.geometry,
        progress=not args.json,
        feature_weight=args.feature_weight,
        criterion=args.criterion,
    )
    return r.stats


def _plot(args: argparse.Namespace) -> dict:
    import time

    import numpy as np

    from lumifolia.cache import atomic_path
    from lumifolia.envlight.cluster import cluster_environments
    from lumifolia.envlight.interpolate import interpolate_environments
    from lumifolia.envlight.prepare import (
        DEFAULT_HIGH_BAND_FACTOR,
        compute_local_environments,
        evaluate,
        instance_positions,
    )

    s = _load(args.scene)
    env, secs, _, _ = compute_local_environments(
        s, args.order, args.directions, args.geometry, progress=not args.json
    )
    pos = instance_positions(s)
    thresholds = sorted(set(args.thresholds), reverse=True)
    rows = []
    for th in thresholds:
        t0 = time.perf_counter()
        # The same mixed-order store as `scene stats`, so the plot shows what stats report.
        cl = cluster_environments(
            pos,
            env,
            th,
            args.criterion,
            feature_weight=args.feature_weight,
            high_band_factor=DEFAULT_HIGH_BAND_FACTOR,
        )
        rec = interpolate_environments(cl, pos, labels=cl.labels)
        rows.append(
            {
                "threshold": th,
                "clusters": cl.n_clusters,
                "storage_ratio": cl.storage_bytes() / max(env.size * 4, 1),
                **evaluate(env, rec),
                "seconds_clustering": time.perf_counter() - t0,
            }
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    th = np.array([r["threshold"] for r in rows])
    ax.plot(
        th,
        [100 * r["irradiance_rel_error_mean"] for r in rows],
        "o-",
        label="mean irradiance error (%)",
    )
    ax.plot(th, [100 * r["sh_rel_error_mean"] for r in rows], "s--", label="mean SH L2 error (%)")
    ax.set_xlabel("cluster error threshold")
    ax.set_ylabel("error (%)")
    ax2 = ax.twinx()
    ax2.plot(th, [r["clusters"] for r in rows], "^-", color="tab:red", label="clusters")
    ax2.set_ylabel("clusters", color="tab:red")
    ax2.set_yscale("log")
    ax.set_title(f"{s.name}: {len(pos)} instances")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    out = Path(args.out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return {
        "scene": s.name,
        "instances": len(pos),
        "out": out,
        "seconds_local_env": secs,
        "points": rows,
    }


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scene", nargs="?", default=None, help="scene file or shipped scene name (default: meadow)"
    )
    # range-checked while parsing: 0, negatives, NaN and values over the limits are refused
    p.add_argument("--order", type=count("sh_order"), default=5, help="SH order (default 5)")
    p.add_argument(
        "--directions",
        type=count("env_directions"),
        default=128,
        help="rays per instance (default 128; limit LUMIFOLIA_MAX_ENV_DIRECTIONS)",
    )
    p.add_argument(
        "--geometry",
        choices=["auto", "proxy", "full"],
        default="auto",
        help="neighbour geometry: crown proxies, full meshes, or auto (full if small)",
    )
    p.add_argument(
        "--criterion",
        choices=["max", "mean"],
        default="max",
        help="cluster error: largest or mean member error (default max)",
    )
    p.add_argument(
        "--feature-weight",
        type=float_in_range(0.0, None),
        default=100.0,
        help="weight of log-irradiance features against position (metres/50) when splitting; "
        "0 = position only (a BSP tree, no per-instance index)",
    )
    add_json_flag(p)


def _thresholds(text: str) -> list[float]:
    """--thresholds: comma-separated finite numbers ≥ 0."""
    import math

    out = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is not a number") from None
        if not (math.isfinite(value) and value >= 0):
            raise argparse.ArgumentTypeError(f"{part.strip()!r} must be a finite number ≥ 0")
        out.append(value)
    return out


def register(subparsers) -> None:
    from lumifolia.envlight.prepare import DEFAULT_THRESHOLD

    scene = subparsers.add_parser(
        "scene", help="scene files: info, local-environment statistics, plots"
    )
    sub = scene.add_subparsers(dest="scene_command", metavar="SUBCOMMAND")

    info = sub.add_parser("info", help="what a scene holds")
    info.add_argument("scene", nargs="?", default=None)
    add_json_flag(info)
    set_handler(info, _info)

    stats = sub.add_parser("stats", help="local environments + clustering: counts, errors, timings")
    _common(stats)
    stats.add_argument(
        "--threshold",
        type=float_in_range(0.0, None),
        default=DEFAULT_THRESHOLD,
        help=f"cluster error threshold (default {DEFAULT_THRESHOLD})",
    )
    set_handler(stats, _stats)

    plot = sub.add_parser("plot", help="plot error and cluster count against the threshold")
    _common(plot)
    plot.add_argument("--out", required=True, help="image file to write (.png)")
    plot.add_argument(
        "--thresholds",
        type=_thresholds,
        default=_thresholds("0.3,0.2,0.1,0.07,0.05,0.03,0.02"),
        help="comma-separated thresholds",
    )
    set_handler(plot, _plot)

    def _no_sub(args: argparse.Namespace) -> None:
        raise LumifoliaError("lumifolia scene: give a subcommand (info, stats, plot)")

    set_handler(scene, _no_sub)
