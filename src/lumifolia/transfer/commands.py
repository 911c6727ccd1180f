"""``lumifolia prt FILE|SPECIES``: compute (or reuse) a plant's precomputed radiance transfer."""

from __future__ import annotations

import argparse
import resource

from lumifolia.cli import add_json_flag, count, int_in_range, set_handler
from lumifolia.transfer import guard


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "prt",
        help="precompute a plant's radiance transfer (cached)",
        description="Per-vertex SH transfer (shadowed + interreflected) of a plant file or "
        "built-in "
        "species, ray-cast with Embree; cached by content hash and resumable.",
    )
    p.add_argument("plant", help="plant file (.obj, .glb, .gltf, species .toml) or species name")
    # Range- and limit-checked while parsing (NaN, fractions, negatives refused; one line, exit 2).
    p.add_argument(
        "--order",
        type=int_in_range(1, guard.MAX_ORDER),
        default=5,
        help=f"SH order, 1–{guard.MAX_ORDER} (3–6 recommended, default 5)",
    )
    p.add_argument(
        "--samples",
        type=count("prt_samples", lo=guard.MIN_SAMPLES),
        default=1024,
        help="directions per vertex (default 1024; limit LUMIFOLIA_MAX_PRT_SAMPLES)",
    )
    p.add_argument(
        "--bounces",
        type=int_in_range(0, guard.MAX_BOUNCES),
        default=2,
        help=f"interreflection bounces, 0–{guard.MAX_BOUNCES} (default 2)",
    )
    p.add_argument(
        "--seed",
        type=int_in_range(0, guard.MAX_SEED),
        default=0,
        help="seed of the direction rotations (≥ 0)",
    )
    p.add_argument(
        "--cache-dir", default=None, help="cache folder (default: user cache / transfer)"
    )
    p.add_argument(
        "--interpolation",
        choices=("stochastic", "barycentric"),
        default="stochastic",
        help="how a bounce ray's hit takes its triangle's transfer (default stochastic)",
    )
    p.add_argument(
        "--force", action="store_true", help="recompute even when a cached result exists"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_json_flag(p)
    set_handler(p, _handle, _format)


def _load(spec: str):
    from lumifolia.plants import load_plant

    return load_plant(spec)


def _handle(args: argparse.Namespace) -> dict:
    from lumifolia.transfer.compute import run_transfer

    model = _load(args.plant)
    run = run_transfer(
        model,
        order=args.order,
        samples=args.samples,
        bounces=args.bounces,
        seed=args.seed,
        cache_dir=args.cache_dir,
        progress=not args.no_progress,
        interpolation=args.interpolation,
        reuse=not args.force,
        measure_raw=True,
    )
    return _report(model, run)


def _report(model, run) -> dict:
    rate = run.rays / run.seconds if run.rays and run.seconds > 0 else None
    embree_calls = run.rays + run.alpha_recasts
    raw = run.raw_rays_per_second
    return {
        "plant": model.name,
        "vertices": model.n_vertices,
        "triangles": model.n_triangles,
        "order": run.transfer.order,
        "samples": run.transfer.settings.get("samples"),
        "bounces": run.transfer.settings.get("bounces"),
        "cached": run.cached,
        "cache": str(run.cache_path) if run.cache_path else None,
        "seconds": round(run.seconds, 3),
        "rays": run.rays,
        "alpha_recasts": run.alpha_recasts,
        "rays_per_second": rate,
        "embree_rays_per_second": embree_calls / run.seconds
        if run.rays and run.seconds > 0
        else None,
        # Plain Embree on a sample of the same rays, in the scene the run traces (cut-out faces
        # cropped to their opaque texels); "_input" the same on the input triangles, where
        # transparent texels stop rays early (a cheaper, wrong answer: for comparison only).
        "raw_embree_rays_per_second": raw,
        "ratio_to_raw": (rate / raw) if rate and raw else None,
        "raw_embree_input_rays_per_second": run.raw_input_rays_per_second,
        "ratio_to_raw_input": (rate / run.raw_input_rays_per_second)
        if rate and run.raw_input_rays_per_second
        else None,
        "crop": run.crop,
        "cpu_seconds": round(run.cpu_seconds, 3),
        "raw_embree_rays_per_cpu_second": run.raw_rays_per_cpu_second,
        "cpu_ratio_to_raw": (run.rays / run.cpu_seconds / run.raw_rays_per_cpu_second)
        if run.rays and run.cpu_seconds > 0 and run.raw_rays_per_cpu_second
        else None,
        "resumed_chunks": run.resumed_chunks,
        "timings": {k: round(float(v), 3) for k, v in run.timings.items()},
        "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def _format(d: dict) -> str:
    if d["cached"]:
        return f"{d['plant']}: transfer reused from {d['cache']} ({d['seconds']:.2f} s)"
    return (
        f"{d['plant']}: {d['vertices']} vertices, order {d['order']}, {d['samples']} directions, "
        f"{d['bounces']} bounces in {d['seconds']:.1f} s — {d['rays']:,} rays "
        f"({(d['rays_per_second'] or 0) / 1e6:.2f} Mrays/s; raw Embree "
        f"{(d['raw_embree_rays_per_second'] or 0) / 1e6:.2f} Mrays/s) → {d['cache']}"
    )
