"""``lumifolia lod check PLANT``: the plant drawn at every LOD level, measured against level 0."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from lumifolia.cli import add_json_flag, set_handler

    p = subparsers.add_parser("lod", help="level-of-detail tools (lod check)")
    sub = p.add_subparsers(dest="lod_command", required=True)
    c = sub.add_parser(
        "check",
        help="draw PLANT at every LOD level from 16 views; luminance and coverage vs level 0",
        description="Bake PLANT (species name or plant file) and draw it at each level at the "
        "same camera and pixel size from 8 azimuths × 2 elevations; report per level the "
        "triangles, mean luminance and covered area relative to level 0, and FLIP.",
    )
    c.add_argument("plant", help="species name or plant file (.obj/.glb/.gltf/.toml)")
    c.add_argument("--sky", help="HDR sky file (default: the shipped sky)")
    c.add_argument("--size", type=int, default=160, help="image side in pixels")
    c.add_argument("--quality", choices=["draft", "final"], default="draft", help="bake quality")
    add_json_flag(c)
    set_handler(c, _check, _check_text)


def _check(args: argparse.Namespace) -> dict:
    from lumifolia.lod.check import lod_check

    return lod_check(args.plant, args.sky, size=args.size, quality=args.quality, progress=True)


def _check_text(r: dict) -> str:
    lines = [f"{r['plant']} under {r['sky']}", f"{'level':>5}{'triangles':>11}{'lum':>8}{'cov':>8}"]
    for lv in r["levels"]:
        lines.append(
            f"{lv['level']:>5}{lv['triangles']:>11}{lv['luminance_ratio']:>8.3f}"
            f"{lv['coverage_ratio']:>8.3f}"
        )
    return "\n".join(lines)
