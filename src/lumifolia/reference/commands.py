"""CLI: ``lumifolia compare [SCENE] [--spp N] [--width W --height H] [--quality draft|final]
[--out-dir DIR] [--json]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from lumifolia.cli import add_json_flag, int_in_range, set_handler
from lumifolia.errors import LumifoliaError

# Defaults sized for a 2-core machine: the default meadow (2,654 plants) compares within
# 10 minutes from a cold cache (docs/reference.md has the measured times); flags go bigger.
DEFAULT_SPP = 64
DEFAULT_WIDTH = 320
DEFAULT_HEIGHT = 240
# Without SCENE: the default meadow cut to its 64 nearest plants in view (Mitsuba compiles
# per instance; all 2,654 cost tens of minutes before the first sample on 2 cores).
DEFAULT_MAX_INSTANCES = 64


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help="path-trace a reference (Mitsuba 3) and compare our full and baseline renders with it",
        description="Writes reference.exr, full.exr, baseline.exr, FLIP maps, a side-by-side "
        "figure "
        "and metrics.json into --out-dir, and prints the numbers.",
    )
    p.add_argument(
        "scene",
        nargs="?",
        default=None,
        help="a scene file (.toml), or a comparison scene: backlit-shrub, front-tree, stand, tiny "
        "(default: the default scene)",
    )
    p.add_argument("--camera", default=None, help="camera name (default: the scene's first)")
    p.add_argument(
        "--spp",
        type=int_in_range(1, 1 << 20),
        default=DEFAULT_SPP,
        help=f"reference samples per pixel (default {DEFAULT_SPP}: sized so that the default "
        "run finishes within 10 minutes on 2 cores; 256 or more for publication figures)",
    )
    p.add_argument(
        "--spp-per-pass",
        type=int_in_range(1, 4096),
        default=16,
        help="samples per cached pass (default 16)",
    )
    p.add_argument(
        "--max-depth", type=int_in_range(1, 1024), default=16, help="path length limit (default 16)"
    )
    p.add_argument("--width", type=int_in_range(1, 16384), default=DEFAULT_WIDTH)
    p.add_argument("--height", type=int_in_range(1, 16384), default=DEFAULT_HEIGHT)
    p.add_argument(
        "--quality",
        choices=["draft", "final"],
        default="draft",
        help="bake quality for our renders (default draft: 128 PRT directions, 1 bounce; "
        "final: 1024 directions, 2 bounces, several times the bake time on big scenes)",
    )
    p.add_argument(
        "--cache-dir", type=Path, default=None, help="bake cache root (default: the user's)"
    )
    p.add_argument(
        "--max-instances",
        type=int,
        default=None,
        help="keep only the N plants nearest the camera in its view (both renderers get the "
        f"same cut scene); default {DEFAULT_MAX_INSTANCES} without SCENE, all with one; "
        "0 = all",
    )
    p.add_argument("--out-dir", type=Path, default=Path("compare_out"))
    p.add_argument(
        "--variant", default=None, help="Mitsuba variant (default: llvm_ad_rgb, else scalar_rgb)"
    )
    p.add_argument(
        "--set",
        dest="render_set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a RenderSettings field for our renders, e.g. --set prt=false (repeatable)",
    )
    add_json_flag(p)
    set_handler(p, _run, _format)


def load_compare_scene(spec: str | None):
    from lumifolia.reference import scenes

    if spec in scenes.NAMES:
        return scenes.build(spec)
    from lumifolia.scene import load_scene, resolve_scene

    # None: the default meadow; a shipped scene name (meadow_100k, grove) or a file
    return load_scene(resolve_scene(spec))


def _run(args: argparse.Namespace) -> dict:
    from lumifolia.baked import BakeSettings
    from lumifolia.reference.compare import compare

    if (
        args.spp < 1
        or args.width < 8
        or args.height < 8
        or args.spp_per_pass < 1
        or args.max_depth < 1
    ):
        raise LumifoliaError(
            "--spp, --spp-per-pass and --max-depth must be ≥ 1, --width/--height ≥ 8"
        )
    from lumifolia.limits import check_limit

    check_limit("render_pixels", args.width * args.height, "--width × --height")
    settings = _parse_settings(args.render_set)
    if settings:  # fail before minutes of path tracing, not after
        try:
            from lumifolia.render import RenderSettings

            RenderSettings(**settings)
        except TypeError as exc:
            raise LumifoliaError(f"--set: unknown render setting ({exc})") from exc
    scene = load_compare_scene(args.scene)
    limit = args.max_instances
    if limit is None:
        limit = DEFAULT_MAX_INSTANCES if args.scene is None else 0
    if limit < 0:
        raise LumifoliaError("--max-instances must be ≥ 0 (0 = all)")
    if limit:
        from lumifolia.reference.mitsuba_export import resolve_camera
        from lumifolia.reference.subset import visible_nearest

        scene = visible_nearest(
            scene, resolve_camera(scene, args.camera), args.width, args.height, limit
        )
    return compare(
        scene,
        args.camera,
        args.width,
        args.height,
        args.spp,
        args.out_dir,
        spp_per_pass=args.spp_per_pass,
        max_depth=args.max_depth,
        progress=True,  # bars go to stderr: stdout keeps the one JSON object
        variant=args.variant,
        render_settings=settings,
        bake_settings=BakeSettings.draft() if args.quality == "draft" else BakeSettings(),
        cache_dir=args.cache_dir,
    )


def _parse_settings(items: list[str]) -> dict:
    import json

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise LumifoliaError(f"--set wants KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value.lower() if value.lower() in ("true", "false") else value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _format(r: dict) -> str:
    def f(x):
        return "n/a" if x is None or x != x else f"{x:.4f}"

    lines = [
        f"scene {r['scene']} camera {r['camera']}  {r['width']}x{r['height']}  "
        f"{r['spp']} spp ({r['variant']})",
        f"{'':10s} {'FLIP':>8s} {'HDR-FLIP':>9s} {'relMSE':>8s} {'SSIM':>7s} "
        f"{'leaf':>7s} {'bark':>7s} {'ground':>7s}",
    ]
    for mode in ("baseline", "full"):
        lines.append(
            f"{mode:10s} {f(r[f'flip_{mode}']):>8s} {f(r[f'flip_hdr_{mode}']):>9s} "
            f"{f(r[f'relmse_{mode}']):>8s} "
            f"{f(r[f'ssim_{mode}']):>7s} {f(r[f'leaf_luminance_ratio_{mode}']):>7s} "
            f"{f(r[f'bark_luminance_ratio_{mode}']):>7s} "
            f"{f(r[f'ground_luminance_ratio_{mode}']):>7s}"
        )
    lines.append("(luminance columns: ours / reference, mean over the region)")
    s = r["seconds"]
    for row in r.get("levels", []):
        lines.append(
            f"  level {row['level']!s:8s} {row['pixels']:7d} px"
            f"  FLIP full {f(row.get('flip_full'))}"
            f"  relMSE full {f(row.get('relmse_full'))}"
            f"  leaf {f(row.get('leaf_luminance_ratio_full'))}"
            f"  bark {f(row.get('bark_luminance_ratio_full'))}"
            f"  ground {f(row.get('ground_luminance_ratio_full'))}"
        )
    if r.get("levels"):
        lines.append(f"(levels from the {r['level_source']})")
    lines.append(
        f"seconds: bake {s.get('bake', 0.0):.1f}, reference {s['reference']:.1f}, "
        f"full {s['full']:.2f}, "
        f"baseline {s['baseline']:.2f}, "
        f"total {s['total']:.1f}"
    )
    lines.append(f"figure: {r['files']['figure']}")
    return "\n".join(lines)
