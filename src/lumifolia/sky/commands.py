"""``lumifolia sky info | extract | make``."""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_write_bytes
from lumifolia.cli import (
    add_json_flag,
    finite_float,
    float_in_range,
    int_in_range,
    set_handler,
)
from lumifolia.errors import LumifoliaError
from lumifolia.sky import mapping


def _sun_dict(sun) -> dict | None:
    if sun is None:
        return None
    az, el = mapping.azimuth_elevation(sun.direction)
    return {
        "direction": [float(v) for v in sun.direction],
        "elevation_deg": float(np.degrees(el)),
        "azimuth_deg": float(np.degrees(az)),
        "irradiance": [float(v) for v in sun.irradiance],
        "angular_radius_deg": float(np.degrees(sun.angular_radius)),
        "solid_angle_sr": float(sun.solid_angle),
        "radiance": [float(v) for v in sun.radiance],
        "cut_radius_deg": float(np.degrees(sun.cut_radius)),
    }


def _load(path: str, order: int):
    from lumifolia.sky import load_skylight

    if order < 1 or order > 16:
        raise LumifoliaError(f"--order {order}: must be between 1 and 16")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sky = load_skylight(path, sh_order=order)
    notes = [str(w.message) for w in caught]
    for note in notes:  # to stderr, never stdout (which may carry JSON)
        import sys

        print(f"lumifolia: warning: {note}", file=sys.stderr)
    return sky, notes


def _info(args: argparse.Namespace) -> dict:
    from lumifolia.sky.measure import irradiance_on_planes

    sky, notes = _load(args.file, args.order)
    h, w = sky.residual.shape[:2]
    return {
        "file": str(Path(args.file)),
        "width": w,
        "height": h,
        "sun": _sun_dict(sky.sun),
        "sky_irradiance_up": [
            float(v) for v in irradiance_on_planes(sky.residual, np.array([0.0, 1.0, 0.0]))
        ],
        "sh_order": sky.sh_order,
        "sh": np.asarray(sky.sh, dtype=np.float64).tolist(),
        "sun_search": sky.meta.get("sun_search", {}),
        "warnings": notes,
    }


def _format_info(d: dict) -> str:
    lines = [f"{d['file']}: {d['width']}×{d['height']}"]
    sun = d["sun"]
    if sun is None:
        lines.append(f"  no sun ({d['sun_search'].get('reason', '')})")
    else:
        e = ", ".join(f"{v:.4g}" for v in sun["irradiance"])
        lines.append(
            f"  sun: elevation {sun['elevation_deg']:.2f}°, azimuth {sun['azimuth_deg']:.2f}°, "
            f"irradiance [{e}], radius {sun['angular_radius_deg']:.3f}° "
            f"(cut {sun['cut_radius_deg']:.2f}°)"
        )
    up = ", ".join(f"{v:.4g}" for v in d["sky_irradiance_up"])
    lines.append(f"  sky irradiance on an upward plane (sun removed): [{up}]")
    lines.append(
        f"  SH order {d['sh_order']} ({len(d['sh'])} coefficients × 3); use --json to see them"
    )
    return "\n".join(lines)


def _extract(args: argparse.Namespace) -> dict:
    from lumifolia.sky import write_hdr

    out = Path(args.out)
    if out.suffix.lower() not in (".exr", ".hdr"):
        raise LumifoliaError(f"{out}: --out must end in .exr or .hdr")
    sky, notes = _load(args.file, args.order)
    write_hdr(out, sky.residual)
    sidecar = out.with_suffix(".sun.json")
    record = {
        "source": str(Path(args.file)),
        "residual": str(out),
        "sun": _sun_dict(sky.sun),
        "sh_order": sky.sh_order,
        "sh": np.asarray(sky.sh).tolist(),
    }
    try:
        atomic_write_bytes(sidecar, (json.dumps(record, indent=2) + "\n").encode())
    except OSError as exc:
        raise LumifoliaError(f"{sidecar}: cannot write ({exc.strerror or exc})") from None
    return {"residual": str(out), "sidecar": str(sidecar), "sun": record["sun"], "warnings": notes}


def _make(args: argparse.Namespace) -> dict:
    from lumifolia.sky import physical_sky, write_hdr

    out = Path(args.out)
    if out.suffix.lower() not in (".exr", ".hdr"):
        raise LumifoliaError(f"{out}: --out must end in .exr or .hdr")
    by_place = args.time is not None or args.lat is not None or args.lon is not None
    by_angle = args.sun_elevation is not None
    if by_place and by_angle:
        raise LumifoliaError(
            "give either --time/--lat/--lon or --sun-elevation/--sun-azimuth, not both"
        )
    if by_place and (args.time is None or args.lat is None or args.lon is None):
        raise LumifoliaError("--time, --lat and --lon go together")
    if not by_place and not by_angle:
        raise LumifoliaError("give --time, --lat and --lon, or --sun-elevation (and --sun-azimuth)")
    if args.width % 2:
        raise LumifoliaError(f"--width {args.width}: must be an even number ≥ 8")
    from lumifolia.limits import check_limit

    # before anything is allocated (issue 16): the map has width × width/2 pixels
    check_limit("sky_pixels", args.width * (args.width // 2), f"--width {args.width}")
    info: dict = {}
    img = physical_sky(
        when=args.time,
        latitude=args.lat,
        longitude=args.lon,
        sun_elevation_deg=args.sun_elevation,
        sun_azimuth_deg=args.sun_azimuth,
        turbidity=args.turbidity,
        width=args.width,
        ground_albedo=args.ground_albedo,
        details=info,
        model=args.model,
    )
    write_hdr(out, img)
    return {
        "out": str(out),
        "width": img.shape[1],
        "height": img.shape[0],
        "sun": {
            "direction": [float(v) for v in info["sun_direction"]],
            "elevation_deg": info["elevation_deg"],
            "azimuth_deg": info["azimuth_deg"],
            "irradiance": [float(v) for v in info["sun_irradiance"]],
            "angular_radius_deg": info["sun_angular_radius_deg"],
        },
        "model": info["model"],
        "regime": info["regime"],
        "turbidity": args.turbidity,
        "dni": info["dni"],
        "dhi": info["dhi"],
        "ghi": info["ghi"],
        "bird_dni": info["bird_dni"],
        "bird_dhi": info["bird_dhi"],
    }


def register(subparsers: argparse._SubParsersAction) -> None:
    sky = subparsers.add_parser("sky", help="inspect, split and make HDR skies")
    sub = sky.add_subparsers(dest="sky_command", metavar="SKY_COMMAND", required=True)

    p = sub.add_parser("info", help="find the sun and project the residual sky onto SH")
    p.add_argument("file", help="equirectangular .hdr or .exr (2:1)")
    p.add_argument("--order", type=int, default=5, help="SH order (bands 0..n-1; default 5)")
    add_json_flag(p)
    set_handler(p, _info, _format_info)

    p = sub.add_parser(
        "extract", help="write the residual sky (sun removed) and a .sun.json sidecar"
    )
    p.add_argument("file", help="equirectangular .hdr or .exr (2:1)")
    p.add_argument("--out", required=True, help="residual map, .exr (float32) or .hdr")
    p.add_argument(
        "--order", type=int, default=5, help="SH order recorded in the sidecar (default 5)"
    )
    add_json_flag(p)
    set_handler(p, _extract)

    p = sub.add_parser(
        "make",
        help="a physical clear sky (Hosek–Wilkie, or Preetham + Bird) for a place and time, "
        "twilight included",
    )
    p.add_argument("--lat", type=float_in_range(-90.0, 90.0), help="latitude, degrees north")
    p.add_argument("--lon", type=float_in_range(-180.0, 180.0), help="longitude, degrees east")
    p.add_argument("--time", help="ISO 8601 date-time, e.g. 2024-06-21T12:00+02:00 (no zone = UTC)")
    p.add_argument(
        "--sun-elevation",
        type=float_in_range(-90.0, 90.0),
        help="instead of place and time: degrees above the horizon (below 0: twilight, "
        "below −6: night-dark; Hosek only)",
    )
    p.add_argument(
        "--sun-azimuth",
        type=finite_float,
        default=180.0,
        help="degrees from north towards east (default 180)",
    )
    p.add_argument(
        "--model",
        choices=("hosek", "preetham"),
        default="hosek",
        help="sky model: hosek (Hosek–Wilkie via Mitsuba's sunsky, default) or preetham",
    )
    p.add_argument(
        "--turbidity",
        type=finite_float,
        default=3.0,
        help="turbidity, Hosek 1–10, Preetham 1.7–10 (default 3)",
    )
    p.add_argument(
        "--width",
        type=int_in_range(8, None),
        default=1024,
        help="map width in pixels, even, height = width/2 (default 1024; limit "
        "LUMIFOLIA_MAX_SKY_PIXELS)",
    )
    p.add_argument(
        "--ground-albedo",
        type=float_in_range(0.0, 1.0),
        default=0.2,
        help="albedo of the ground below the horizon (0 = black)",
    )
    p.add_argument("--out", required=True, help="output .exr (float32) or .hdr")
    add_json_flag(p)
    set_handler(p, _make)
