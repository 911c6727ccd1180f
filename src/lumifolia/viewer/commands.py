"""CLI: ``lumifolia view [SCENE]`` (interactive window) and ``lumifolia bench`` (frame times)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from lumifolia.cli import add_json_flag, set_handler

    v = subparsers.add_parser(
        "view",
        help="walk through a scene in a window (WASD + mouse, H for help)",
        description="Open SCENE (a scene .toml or a shipped name like meadow_100k; default: the "
        "built-in meadow) in a window: walk on the terrain at eye height or fly, toggle lighting "
        "terms, colour plants by LOD, screenshots (PNG + EXR). Press H in the window for the keys.",
    )
    v.add_argument("scene", nargs="?", help="scene file or shipped scene name")
    v.add_argument("--width", type=int, default=1280)
    v.add_argument("--height", type=int, default=976)
    v.add_argument(
        "--backend", default="glfw", choices=["glfw", "pyglet"], help="moderngl-window backend"
    )
    v.add_argument(
        "--quality", type=float, default=1.0, help="LOD quality (2 = levels switch twice as far)"
    )
    v.add_argument("--frames", type=int, help="quit after this many frames (scripted runs)")
    v.add_argument("--screenshot-dir", default=".", help="where the P key writes PNG + EXR")
    v.add_argument("--no-envlight", action="store_true", help="skip local environments (open sky)")
    v.add_argument("--no-prt", action="store_true", help="level 0 without PRT (no precompute)")
    add_json_flag(v)
    set_handler(
        v,
        _view,
        lambda r: f"{r['frames']} frames; screenshots: {', '.join(r['screenshots']) or 'none'}",
    )

    b = subparsers.add_parser(
        "bench",
        help="frame times: 1 plant, 100 plants, the 100k scene (one renderer, LOD)",
        description="Render fixed camera paths off-screen (EGL) and report median and p95 frame "
        "times per case, plus memory. Measured, never asserted.",
    )
    # defaults sized for a 2-core machine without a GPU (the whole run within minutes);
    # bigger runs by flag
    b.add_argument("--width", type=int, default=640)
    b.add_argument("--height", type=int, default=488)
    b.add_argument(
        "--frames", type=int, default=8, help="timed frames per case (after 2 warm-up frames)"
    )
    b.add_argument(
        "--plant", default="broadleaf", help="species or plant file for the 1/100-plant cases"
    )
    b.add_argument("--scene", default="meadow_100k", help="the large scene (file or shipped name)")
    b.add_argument(
        "--cases",
        default="1,100,100k",
        help="comma list of cases: 1, 100, 100k (and 100lod: the 100 plants with LOD on)",
    )
    b.add_argument(
        "--no-envlight", action="store_true", help="100k scene without local environments"
    )
    b.add_argument("--no-prt", action="store_true", help="skip the PRT precompute (SH irradiance)")
    add_json_flag(b)
    set_handler(b, _bench, _bench_text)


def _view(args: argparse.Namespace) -> dict:
    from lumifolia.errors import LumifoliaError
    from lumifolia.lod.select import LodSettings
    from lumifolia.viewer.app import ViewerApp
    from lumifolia.viewer.scenes import load_view_scene, view_bake_settings

    if args.width < 16 or args.height < 16:
        raise LumifoliaError("--width/--height must be at least 16 pixels")
    if not args.quality > 0:
        raise LumifoliaError("--quality must be > 0")
    import os
    import sys

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise LumifoliaError(
            "no display: set DISPLAY (e.g. `Xvfb :99 & export DISPLAY=:99`) to open the viewer"
        )
    app = ViewerApp(
        load_view_scene(args.scene),
        args.width,
        args.height,
        backend=args.backend,
        lod=LodSettings(quality=args.quality),
        out_dir=args.screenshot_dir,
        bake_settings=view_bake_settings(envlight=not args.no_envlight, prt=not args.no_prt),
    )
    try:
        frames = app.run(args.frames)
    finally:
        shots = [str(p) for p in app.screenshots]
        app.close()
    return {"frames": frames, "screenshots": shots}


def _bench(args: argparse.Namespace) -> dict:
    from lumifolia.errors import LumifoliaError
    from lumifolia.viewer.bench import run_bench

    if args.width < 16 or args.height < 16:
        raise LumifoliaError("--width/--height must be at least 16 pixels")
    if args.frames < 1:
        raise LumifoliaError("--frames must be at least 1")
    unknown = set(args.cases.split(",")) - {"1", "100", "100lod", "100k", ""}
    if unknown:
        raise LumifoliaError(f"--cases: unknown case(s) {sorted(unknown)}; use 1, 100, 100k")

    return run_bench(
        width=args.width,
        height=args.height,
        frames=args.frames,
        plant=args.plant,
        scene=args.scene,
        cases=[c.strip() for c in args.cases.split(",") if c.strip()],
        envlight=not args.no_envlight,
        prt=not args.no_prt,
    )


def _bench_text(r: dict) -> str:
    lines = [
        f"{r['width']}×{r['height']}, {r['frames']} frames per case, {r['gl_renderer']}",
        f"{'case':<28}{'plants':>8}{'median ms':>11}{'p95 ms':>9}  mode",
    ]
    for c in r["cases"]:
        lines.append(
            f"{c['name']:<28}{c['plants']:>8}{c['median_ms']:>11.1f}{c['p95_ms']:>9.1f}"
            f"  {c['mode']}"
        )
    lines.append(f"peak RSS {r['memory']['peak_rss_mb']:.0f} MB")
    return "\n".join(lines)
