"""``lumifolia render``: a headless still of a scene, or of a sky and plant on the default stage."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lumifolia.errors import LumifoliaError


def register(subparsers: argparse._SubParsersAction) -> None:
    from lumifolia.cli import (
        add_json_flag,
        finite_float,
        float_in_range,
        int_in_range,
        set_handler,
    )
    from lumifolia.render.tonemap import DEFAULT_DISPLAY, DISPLAY_TRANSFORMS

    p = subparsers.add_parser(
        "render",
        help="render a still (PNG tone-mapped, EXR linear HDR)",
        description=(
            "Render SCENE (a scene .toml) headless. Without SCENE: the built-in default scene; "
            "--sky/--plant put any sky and plant on the default stage with an automatic camera. "
            "With SCENE, --time T or --sky FILE re-use the scene's bake (cached) and relight it "
            "under the physical sky at T or under FILE's sky."
        ),
    )
    p.add_argument("scene", nargs="?", help="scene file (.toml); default: the built-in scene")
    p.add_argument(
        "--sky",
        help="HDR sky (.hdr/.exr): for the default stage, or with SCENE its bake relit under it",
    )
    p.add_argument(
        "--time",
        help="ISO 8601 time, e.g. 2026-06-21T17:00+02:00 (no offset: civil time at the scene's "
        "place): the bake relit under the physical sky then (docs/daylight.md)",
    )
    p.add_argument(
        "--latitude",
        type=float_in_range(-90, 90),
        help="place for --time when the scene has none (no [sky] physical, no georeferenced "
        "terrain)",
    )
    p.add_argument("--longitude", type=float_in_range(-180, 180), help="with --latitude")
    p.add_argument(
        "--plant", help="plant file (.obj/.glb/.gltf/.toml) or species name for the default stage"
    )
    p.add_argument(
        "--out", default="frame.png", help="output .png (tone-mapped) or .exr (linear HDR)"
    )
    p.add_argument("--width", type=int_in_range(1, 16384), default=1280)
    p.add_argument("--height", type=int_in_range(1, 16384), default=976)
    p.add_argument("--mode", choices=["full", "baseline"], default="full")
    p.add_argument("--camera", help="camera name in the scene (default: its first camera)")
    ev = p.add_mutually_exclusive_group()
    ev.add_argument(
        "--ev",
        type=finite_float,
        help="manual exposure: radiance scaled by 2^-EV before tone mapping",
    )
    ev.add_argument(
        "--auto-exposure",
        action="store_true",
        help="exposure from the frame's log-average luminance (default)",
    )
    p.add_argument("--no-shadows", action="store_true")
    p.add_argument("--no-prt", action="store_true", help="unshadowed SH irradiance instead of PRT")
    p.add_argument("--no-translucency", action="store_true")
    p.add_argument("--no-normal-maps", action="store_true")
    p.add_argument(
        "--no-glossy-indirect",
        dest="glossy_indirect",
        action="store_false",
        help="full mode: no white top layer reflecting the SH sky (the paper's diffuse-only PRT)",
    )
    # On for stills (the product's look); RenderSettings keeps them off so the analytic
    # cases (vacuum, uniform grey ground) stay exact for library callers and tests.
    p.add_argument(
        "--no-aerial",
        dest="aerial",
        action="store_false",
        help="no aerial perspective (single-scattering air from the scene's sun and sky)",
    )
    p.add_argument(
        "--no-ground-detail",
        dest="ground_detail",
        action="store_false",
        help="no ground-material detail maps on the terrain (mean albedo unchanged)",
    )
    p.add_argument(
        "--no-skirt",
        dest="skirt",
        action="store_false",
        help="the ground ends at the terrain's edge (no far skirt, no horizon plane)",
    )
    p.add_argument(
        "--no-ground-cover",
        dest="ground_cover",
        action="store_false",
        help="no grass and herbs instanced near the camera (the ground material only)",
    )
    p.add_argument(
        "--msaa", type=int, choices=[1, 2, 4, 8, 16], default=4, help="samples per pixel (1 = off)"
    )
    p.add_argument(
        "--display",
        choices=DISPLAY_TRANSFORMS,
        default=DEFAULT_DISPLAY,
        help=f"display transform of PNG output (default {DEFAULT_DISPLAY}: Khronos PBR Neutral, "
        "hue-preserving; agx; aces = the old per-channel fit); EXR stays linear",
    )
    p.add_argument(
        "--no-local-env",
        action="store_true",
        help="light every instance by the open sky instead of its local environment",
    )
    p.add_argument(
        "--quality",
        choices=["draft", "final"],
        default="final",
        help="draft: cheap PRT (128 samples, 1 bounce) for a quick first render",
    )
    add_json_flag(p)
    set_handler(
        p,
        run,
        format_text=lambda r: (
            f"wrote {r['out']} ({r['width']}×{r['height']}, {r['mode']}, "
            f"{r['triangles']} triangles, {r['instances']} instances) in {r['seconds']:.2f} s"
        ),
    )


def _scene(args: argparse.Namespace):
    from lumifolia.render.stage import default_stage

    if args.scene and args.plant:
        raise LumifoliaError(
            "give either SCENE or --sky/--plant (the latter use the default stage)"
        )
    if args.sky and getattr(args, "time", None):
        raise LumifoliaError("give --time or --sky, not both")
    if args.scene:
        path = Path(args.scene)
        if not path.exists():
            raise LumifoliaError(f"{path}: scene file not found")
        from lumifolia.scene import load_scene

        return load_scene(path)  # with --sky: relit under it after the bake (run)
    if args.sky or args.plant:
        if args.sky and not Path(args.sky).exists():
            raise LumifoliaError(f"{args.sky}: sky file not found")
        return default_stage(sky=args.sky, plant=args.plant)
    from lumifolia.scene import default_scene

    return default_scene()


def bake_settings(args: argparse.Namespace, mode: str):
    """What ``render``/``view``/``bench`` bake before drawing: the baseline needs no PRT nor
    local environments (ambient + Lambert + Blinn-Phong); --no-prt skips the PRT."""
    from lumifolia.baked import BakeSettings

    changes: dict = {}
    if mode != "full" or getattr(args, "no_prt", False):
        changes.update(prt_samples=0, terrain_prt=False)
    if mode != "full" or getattr(args, "no_local_env", False):
        changes["local_env"] = False
    quality = getattr(args, "quality", "final")
    return BakeSettings.draft(**changes) if quality == "draft" else BakeSettings(**changes)


def frame_bytes(width: int, height: int, msaa: int) -> int:
    """Upper estimate of a still's peak memory: per sample RGBA32F colour, depth and the level
    id; per pixel the resolved target, its float32 read-back and the float64 tone-map copies."""
    return int(width) * int(height) * (int(msaa) * (16 + 4 + 1) + 16 + 16 + 3 * 3 * 8)


def run(args: argparse.Namespace) -> dict:
    from lumifolia.bake import bake
    from lumifolia.render.camera import auto_camera
    from lumifolia.render.frame import default_renderer
    from lumifolia.render.image_io import save_image
    from lumifolia.render.settings import RenderSettings
    from lumifolia.render.tonemap import exposure_scale

    out = Path(args.out)
    if out.suffix.lower() not in (".png", ".exr"):
        raise LumifoliaError(f"{out}: --out must end in .png or .exr")
    if args.width < 1 or args.height < 1 or args.width > 16384 or args.height > 16384:
        raise LumifoliaError(f"--width/--height must be 1..16384, got {args.width}×{args.height}")
    from lumifolia.limits import check_limit, check_memory

    check_limit("render_pixels", args.width * args.height, "lumifolia render", "--width/--height")
    check_memory(
        frame_bytes(args.width, args.height, args.msaa),
        f"lumifolia render {args.width}×{args.height} at msaa {args.msaa}",
        "--width/--height/--msaa",
    )
    base = RenderSettings.draft if args.quality == "draft" else RenderSettings
    settings = base(
        mode=args.mode,
        shadows=not args.no_shadows,
        prt=not args.no_prt,
        translucency=not args.no_translucency,
        normal_maps=not args.no_normal_maps,
        aerial=args.aerial,
        ground_detail=args.ground_detail,
        skirt=args.skirt,
        ground_cover=args.ground_cover,
        glossy_indirect=args.glossy_indirect,
        msaa=args.msaa,
        ev=args.ev,
    ).validated()
    t0 = time.perf_counter()
    scene = _scene(args)
    if args.camera:
        if args.camera not in scene.cameras:
            names = ", ".join(scene.cameras) or "none"
            raise LumifoliaError(
                f"scene {scene.name!r} has no camera {args.camera!r} (cameras: {names})"
            )
        camera = scene.cameras[args.camera]
    else:
        camera = next(iter(scene.cameras.values())) if scene.cameras else auto_camera(scene)
    from lumifolia.daylight.relit import relit, requested_sky, sky_report

    # --time / --sky with SCENE: the scene's own bake (cached), relit under the asked sky
    asked = requested_sky(
        scene,
        time=args.time,
        sky_file=args.sky if args.scene else None,
        latitude=args.latitude,
        longitude=args.longitude,
    )
    baked = bake(scene, bake_settings(args, settings.mode), progress=True)
    t_bake = time.perf_counter() - t0
    t_relight = None
    if asked is not None:
        t1 = time.perf_counter()
        baked = relit(baked, asked[0], progress=True)
        t_relight = time.perf_counter() - t1
    renderer = default_renderer()
    hdr = renderer.render(baked, camera, args.width, args.height, settings)
    stats = renderer.stats
    save_image(
        out,
        hdr,
        exposure=exposure_scale(hdr, settings.ev, settings.key_value),
        display=args.display,
    )
    return {
        "out": str(out),
        "width": args.width,
        "height": args.height,
        "mode": args.mode,
        "seconds": round(time.perf_counter() - t0, 3),
        "bake_seconds": round(t_bake, 3),
        "triangles": int(stats.triangles),
        "instances": scene.n_instances,
        "per_level": stats.per_level,
        "renderer": renderer.name,
        "camera": camera.name,
        "scene": scene.name,
        **(asked[1] if asked is not None else sky_report(scene.sky)),
        "relight_seconds": None if t_relight is None else round(t_relight, 3),
    }
