"""CLI: ``lumifolia animate`` (a day as video or images) and ``lumifolia shadows`` (a shadow
study: hours of direct sun per ground point). ``render --time`` lives in render/commands.py."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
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
    _register_shadows(subparsers, add_json_flag, set_handler, float_in_range)
    set_handler(
        a,
        run_animate,
        lambda r: (
            f"wrote {r['out']} ({r['frames']} frames {r['width']}×{r['height']}, "
            f"{r['per_frame_ms']:.0f} ms a frame) in {r['seconds']:.1f} s"
        ),
    )


def _register_shadows(subparsers, add_json_flag, set_handler, float_in_range) -> None:
    from lumifolia.daylight.shadow_study import OCCLUDERS

    s = subparsers.add_parser(
        "shadows",
        help="shadow study: hours of direct sun per ground point (PNG map, GeoTIFF)",
        description=(
            "Hours of direct sun per ground point of SCENE's terrain on --date within --hours "
            "(local civil time at the scene's place), traced with Embree through the terrain "
            "and the plants. Writes a colour map with a colour bar, and a GeoTIFF of the hours "
            "when the terrain is georeferenced."
        ),
    )
    s.add_argument("scene", nargs="?", help="scene file or shipped name (default: meadow)")
    s.add_argument("--date", required=True, help="ISO date, e.g. 2026-12-21")
    s.add_argument("--hours", default="8-18", help="local window, e.g. 8-18 or 7:30-16:45")
    s.add_argument("--step", default="15min", help="time step, e.g. 15min, 1h, 90s")
    s.add_argument(
        "--cell",
        type=float_in_range(1e-3, None),
        help="grid cell in metres (default: 256 cells along the longer side)",
    )
    s.add_argument(
        "--occluders",
        choices=OCCLUDERS,
        default="auto",
        help="full: every plant triangle, alpha-tested; proxy: crown proxies; terrain: "
        "plants ignored; auto: full up to 3M triangles",
    )
    s.add_argument("--out", default="study.png", help="colour map (.png)")
    s.add_argument(
        "--geotiff",
        help="GeoTIFF of the hours (default: --out with .tif when the terrain is georeferenced)",
    )
    s.add_argument("--no-geotiff", action="store_true", help="write no GeoTIFF")
    _place_options(s)
    add_json_flag(s)
    set_handler(
        s,
        run_shadows,
        lambda r: (
            f"wrote {r['out']}"
            + (f" and {r['geotiff']}" if r["geotiff"] else "")
            + f": {r['grid'][0]}×{r['grid'][1]} points, sun hours min {r['min_sun_hours']:.2f} "
            f"mean {r['mean_sun_hours']:.2f} max {r['max_sun_hours']:.2f} "
            f"(sun up {r['sun_up_hours']:.2f} h) in {r['seconds']:.1f} s"
        ),
    )


def run_shadows(args: argparse.Namespace) -> dict:
    import numpy as np

    from lumifolia.cache import ensure_writable_dir
    from lumifolia.daylight.clock import parse_date, parse_hours, parse_step
    from lumifolia.daylight.place import scene_place
    from lumifolia.daylight.shadow_study import shadow_study
    from lumifolia.daylight.study_out import write_geotiff, write_png

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise LumifoliaError(f"--out {out}: the colour map is a .png")
    if args.geotiff and args.no_geotiff:
        raise LumifoliaError("give --geotiff or --no-geotiff, not both")
    if args.geotiff and Path(args.geotiff).suffix.lower() not in (".tif", ".tiff"):
        raise LumifoliaError(f"--geotiff {args.geotiff}: must end in .tif or .tiff")
    day = parse_date(args.date)
    window = parse_hours(args.hours)
    step = parse_step(args.step)
    t0 = time.perf_counter()
    scene = load(args.scene)
    place = scene_place(scene, args.latitude, args.longitude)
    geo = scene.terrain.geo if scene.terrain is not None else None
    tif = None
    if not args.no_geotiff and (args.geotiff or geo is not None):
        if geo is None:
            raise LumifoliaError(
                f"--geotiff: scene {scene.name!r}'s terrain is not georeferenced (no CRS)"
            )
        tif = Path(args.geotiff) if args.geotiff else out.with_suffix(".tif")
        ensure_writable_dir(tif.parent, "output folder")
    study = shadow_study(scene, place, day, window, step, cell=args.cell, occluders=args.occluders)
    write_png(out, study, place, geo)
    if tif is not None:
        write_geotiff(tif, study, geo)
    h = study.hours
    return {
        "out": str(out),
        "geotiff": None if tif is None else str(tif),
        "grid": [int(h.shape[0]), int(h.shape[1])],
        "cell_m": round(study.cell, 4),
        "date": day.isoformat(),
        "hours": args.hours,
        "window_hours": round(window[1] - window[0], 4),
        "step_minutes": round(step.total_seconds() / 60.0, 4),
        "steps": len(study.times),
        "sun_up_hours": round(study.sun_up_hours, 4),
        "min_sun_hours": round(float(h.min()), 4),
        "mean_sun_hours": round(float(h.mean()), 4),
        "max_sun_hours": round(float(h.max()), 4),
        "occluders": study.occluders,
        "place": place.as_dict(),
        "scene": scene.name,
        "seconds": round(time.perf_counter() - t0, 3),
        "trace_seconds": round(study.seconds["trace"], 3),
        "timezone": place.timezone,
        "sun_elevation_max_deg": round(float(np.max(study.elevation_deg)), 4),
    }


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
    settings = base(
        mode=args.mode, msaa=args.msaa, aerial=True, ground_detail=True, glossy_indirect=True
    ).validated()
    # many frames under many skies: keep the relighting operator (one product per cluster)
    baked = bake(scene, replace(bake_settings(args, args.mode), relight=True), progress=True)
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
