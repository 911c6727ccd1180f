"""CLI: ``lumifolia bake [SCENE] [--quality draft|final] [--cache-dir DIR] [--crown-volume]
[--engine local|ray] [--address ADDR] [--workers N] [--json]``.

Runs the bake alone (render, view, bench and compare bake what is missing themselves) and
reports per-part seconds, cache hits, counts and the bytes its cache files take on disk.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lumifolia.cli import add_json_flag, int_in_range, set_handler


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bake",
        help="precompute PRT per level, terrain transfer, local environments and impostors",
        description="Bakes SCENE (a .toml file or a shipped scene name; default: the default "
        "meadow) into the cache, resuming from what is already there.",
    )
    p.add_argument("scene", nargs="?", default=None, help="scene file or shipped scene name")
    p.add_argument(
        "--quality",
        choices=["draft", "final"],
        default="final",
        help="draft: cheap PRT (128 samples, 1 bounce); final: 1024 samples, 2 bounces",
    )
    p.add_argument("--cache-dir", type=Path, default=None, help="cache root (default: the user's)")
    p.add_argument("--no-local-env", action="store_true", help="every instance sees the open sky")
    p.add_argument("--no-terrain-prt", action="store_true", help="no terrain sky transfer")
    p.add_argument("--no-lod", action="store_true", help="level 0 only: no simplified levels")
    p.add_argument(
        "--crown-volume",
        action="store_true",
        help="also bake each species' crown-interior visibility volume (used by full render)",
    )
    p.add_argument(
        "--engine",
        choices=["local", "ray"],
        default="local",
        help="local: this process (default); ray: Ray tasks (same results; needs lumifolia[ray])",
    )
    p.add_argument(
        "--address",
        default=None,
        help="with --engine ray: a running Ray cluster to join (e.g. 10.0.0.5:6379 or auto)",
    )
    p.add_argument(
        "--workers",
        type=int_in_range(1, None),
        default=None,
        help="with --engine ray and no --address: CPUs of the local Ray cluster (default: all)",
    )
    add_json_flag(p)
    set_handler(p, run, format_text)


def settings_from_args(args: argparse.Namespace):
    from lumifolia.baked import BakeSettings

    changes = {
        "local_env": not args.no_local_env,
        "terrain_prt": not args.no_terrain_prt,
        "lod": not args.no_lod,
    }
    return BakeSettings.draft(**changes) if args.quality == "draft" else BakeSettings(**changes)


def run(args: argparse.Namespace) -> dict:
    from lumifolia.bake import bake
    from lumifolia.bake.report import summary
    from lumifolia.scene import load_scene, resolve_scene

    scene = load_scene(resolve_scene(args.scene))
    from lumifolia.errors import LumifoliaError

    if args.engine != "ray" and (args.address is not None or args.workers is not None):
        raise LumifoliaError("--address and --workers need --engine ray")
    baked = bake(
        scene,
        settings_from_args(args),
        engine=args.engine,
        address=args.address,
        workers=args.workers,
        progress=True,
        cache_dir=args.cache_dir,
        crown_volume=args.crown_volume,
    )
    return {"quality": args.quality, **summary(baked)}


def format_text(r: dict) -> str:
    c = r["counts"]
    lines = [
        f"baked {r['scene']}: {c['species']} species, {c['levels']} level meshes, "
        f"{c['instances']} instances, {c['clusters']} clusters ({r['quality']})",
        f"  engine {r['engine']}: {r['workers']} workers, {r['tasks']} tasks "
        f"({r['resumed_tasks']} from the cache), peak memory {r['peak_rss_mb']:.0f} MiB",
    ]
    for part, secs in r["seconds"].items():
        if part != "total":
            lines.append(f"  {part:10s} {secs:8.2f} s   {r['parts'].get(part, '')}")
    lines.append(
        f"  total      {r['seconds']['total']:8.2f} s   "
        f"{r['bytes_on_disk'] / 2**20:.1f} MiB on disk, "
        f"{sum(r['cache_hits'].values())}/{len(r['cache_hits'])} parts from the cache"
    )
    return "\n".join(lines)
