"""CLI: ``lumifolia animate`` (a day as video or images) and ``lumifolia shadows`` (a shadow
study: hours of direct sun per ground point). ``render --time`` lives in render/commands.py."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lumifolia.errors import LumifoliaError


def _place_options(p: argparse.ArgumentParser) -> None:
    from lumifolia.cli import float_in_range

    p.add_argument(
        "--latitude",
        type=float_in_range(-90, 90),
        help="the place when the scene has none (no [sky] physical, no georeferenced terrain)",
    )
    p.add_argument("--longitude", type=float_in_range(-180, 180), help="with --latitude")


def register(subparsers: argparse._SubParsersAction) -> None:
    from lumifolia.cli import add_json_flag, count, float_in_range, int_in_range, set_handler
    from lumifolia.daylight import animate as _animate  # noqa: F401 - defines its limit
    from lumifolia.render.tonemap import DEFAULT_DISPLAY, DISPLAY_TRANSFORMS

    a = subparsers.add_parser(
        "animate",
        help="a day as video (.mp4) or image sequence: bake once, relight per frame",
        description=(
            "Render SCENE (file or shipped name) from --from to --to under the physical sky "
            "at its place: baked once, relit per frame. Times are ISO 8601; without an offset "
            "they are civil time at the scene's place. One exposure for all frames (that of "
            "the highest sun, or --ev). Night (sun below −6°) is a near-black sky."
        ),
    )
    a.add_argument("scene", nargs="?", help="scene file or shipped name (default: meadow)")
    a.add_argument("--from", dest="t0", required=True, help="first frame's time (ISO 8601)")
    a.add_argument("--to", dest="t1", required=True, help="last frame's time (ISO 8601)")
    a.add_argument("--frames", type=count("animation_frames"), default=24)
    a.add_argument(
        "--out",
        default="day.mp4",
        help="video (.mp4 .mkv .mov .avi .webm), .gif, a name_%%04d.png pattern or a folder",
    )
    a.add_argument("--fps", type=float_in_range(0.1, 240), default=12.0)
    a.add_argument("--width", type=int_in_range(16, 16384), default=320)
    a.add_argument("--height", type=int_in_range(16, 16384), default=240)
    a.add_argument("--msaa", type=int, choices=[1, 2, 4, 8, 16], default=2)
    a.add_argument("--camera", help="camera name in the scene (default: its first camera)")
    a.add_argument("--mode", choices=["full", "baseline"], default="full")
    a.add_argument(
        "--quality",
        choices=["draft", "final"],
        default="draft",
        help="bake quality (draft: 128 PRT samples, 1 bounce)",
    )
    from lumifolia.cli import finite_float

    a.add_argument("--ev", type=finite_float, help="manual exposure for every frame")
    a.add_argument("--display", choices=DISPLAY_TRANSFORMS, default=DEFAULT_DISPLAY)
    _place_options(a)
    add_json_flag(a)
    set_handler(
        a,
        run_animate,
        lambda r: (
            f"wrote {r['out']} ({r['frames']} frames {r['width']}×{r['height']}, "
            f"{r['per_frame_ms']:.0f} ms a frame) in {r['seconds']:.1f} s"
        ),
    )


def load(spec: str | None):
    from lumifolia.scene import load_scene
    from lumifolia.scene.default import resolve_scene

    path = resolve_scene(spec)
    if not path.is_file():
        raise LumifoliaError(f"{path}: scene file not found")
    return load_scene(path)


def pick_camera(scene, name: str | None):
    from lumifolia.render.camera import auto_camera

    if name:
        if name not in scene.cameras:
            names = ", ".join(scene.cameras) or "none"
            raise LumifoliaError(f"scene {scene.name!r} has no camera {name!r} (cameras: {names})")
        return scene.cameras[name]
    return next(iter(scene.cameras.values())) if scene.cameras else auto_camera(scene)


def run_animate(args: argparse.Namespace) -> dict:
    import numpy as np

    from lumifolia.bake import bake
    from lumifolia.daylight.animate import animate, check_animation
    from lumifolia.daylight.clock import parse_time
    from lumifolia.daylight.place import scene_place
    from lumifolia.render.commands import bake_settings
    from lumifolia.render.settings import RenderSettings

    check_animation(args.frames, args.width, args.height, args.msaa, args.out)
    t_start = time.perf_counter()
    scene = load(args.scene)
    place = scene_place(scene, args.latitude, args.longitude)
    t0 = parse_time(args.t0, place, "--from")
    t1 = parse_time(args.t1, place, "--to")
    if t1 < t0:
        raise LumifoliaError(f"--to {args.t1} is before --from {args.t0}")
    camera = pick_camera(scene, args.camera)
    base = RenderSettings.draft if args.quality == "draft" else RenderSettings
    settings = base(mode=args.mode, msaa=args.msaa, aerial=True, ground_detail=True).validated()
    baked = bake(scene, bake_settings(args, args.mode), progress=True)
    t_bake = time.perf_counter() - t_start
    r = animate(
        baked,
        camera,
        place,
        t0,
        t1,
        args.frames,
        args.out,
        width=args.width,
        height=args.height,
        fps=args.fps,
        settings=settings,
        ev=args.ev,
        display=args.display,
    )
    seconds = time.perf_counter() - t_start
    mean = {k: round(float(np.mean(v)), 2) for k, v in r.timings_ms.items()}
    return {
        "out": str(Path(args.out)),
        "kind": r.kind,
        "frames": r.frames,
        "width": r.width,
        "height": r.height,
        "fps": r.fps,
        "seconds": round(seconds, 3),
        "bake_seconds": round(t_bake, 3),
        "per_frame_ms": mean["frame"],
        "stage_ms": mean,
        "exposure": r.exposure,
        "times": r.times,
        "sun_elevation_deg": r.sun_elevation_deg,
        "mean_luminance": r.mean_luminance,
        "place": place.as_dict(),
        "scene": scene.name,
        "camera": camera.name,
        "paths": r.paths if r.kind in ("pattern", "folder") else [r.out],
    }
