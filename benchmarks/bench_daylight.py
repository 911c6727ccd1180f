"""Daylight numbers (docs/daylight.md): measured, never asserted.

- animate: per-frame ms at 320×240 (sky, relight, GPU upload, render, encode), with the GPU
  sky swap (daylight/gpu_swap.py) and without it (a full upload per frame), side by side;
- slider: ms per time-of-day step (sky + relight + GPU swap), the viewer's Relighter;
- shadows: seconds of a shadow study (terrain-only on the shared Heidelberg DEM; plants with
  full geometry and with crown proxies on the small test scene).

    .venv/bin/python benchmarks/bench_daylight.py [--scene meadow] [--frames 6] > out.json

Prints one JSON object (progress on stderr); state `cat /proc/loadavg` with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from datetime import date, timedelta
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def _scene(spec: str | None, folder: Path):
    from daylight.scenes import write_scene
    from lumifolia.scene import load_scene
    from lumifolia.scene.default import resolve_scene

    if spec is None:
        return load_scene(write_scene(folder, "2026-06-21T12:00+02:00"))
    return load_scene(resolve_scene(spec))


def bench_animate(baked, place, frames: int, swap: bool, out: Path) -> dict:
    from lumifolia.daylight import animate as anim
    from lumifolia.daylight.clock import parse_time
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings

    cam = next(iter(baked.scene.cameras.values())) if baked.scene.cameras else None
    if cam is None:
        from lumifolia.render.camera import auto_camera

        cam = auto_camera(baked.scene)
    saved = anim.adopt
    if not swap:
        anim.adopt = lambda renderer, lit: False  # the renderer uploads each relit bake
    try:
        r = anim.animate(
            baked,
            cam,
            place,
            parse_time("2026-06-21T07:00", place),
            parse_time("2026-06-21T19:00", place),
            frames,
            str(out),
            width=320,
            height=240,
            settings=RenderSettings.draft(msaa=2, aerial=True, ground_detail=True),
            renderer=FrameRenderer(),
            progress=True,
        )
    finally:
        anim.adopt = saved
    # the first frame uploads the scene in both runs: report frames 2.. as the steady state
    return {
        k: round(float(np.median(v[1:] if len(v) > 1 else v)), 1) for k, v in r.timings_ms.items()
    }


def bench_slider(baked, place, steps: int) -> dict:
    from lumifolia.daylight.clock import parse_time
    from lumifolia.daylight.slider import Relighter, TimeOfDay
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings

    r = FrameRenderer()
    cam = next(iter(baked.scene.cameras.values()))
    settings = RenderSettings.draft(msaa=1)
    r.render(baked, cam, 320, 240, settings)
    rel = Relighter(baked, r)
    clock = TimeOfDay(place, parse_time("2026-06-21T06:00", place), like=baked.scene.sky)
    frame_ms = []
    for _ in range(steps):
        clock.shift(hours=1)
        lit = rel.at(clock)
        t = time.perf_counter()
        r.render(lit, cam, 320, 240, settings)
        frame_ms.append(1000 * (time.perf_counter() - t))
    med = lambda key: round(float(np.median([p[key] for p in rel.parts_ms])), 1)  # noqa: E731
    out = {
        "step_ms": round(float(np.median(rel.ms)), 1),
        "sky_ms": med("sky"),
        "relight_ms": med("relight"),
        "gpu_swap_ms": med("gpu_swap"),
        "frame_after_ms": round(float(np.median(frame_ms)), 1),
        "revisit_ms": None,
    }
    clock.shift(hours=-1)  # an hour already seen: its sky is cached
    rel.at(clock)
    out["revisit_ms"] = round(rel.ms[-1], 1)
    r.release()
    return out


def bench_shadows(scene, place, occluders: str, cell: float | None, day: date) -> dict:
    from lumifolia.daylight.shadow_study import shadow_study

    t = time.perf_counter()
    st = shadow_study(
        scene, place, day, (8.0, 17.0), timedelta(minutes=15), cell=cell, occluders=occluders
    )
    return {
        "seconds": round(time.perf_counter() - t, 2),
        "trace_seconds": round(st.seconds["trace"], 2),
        "grid": list(st.hours.shape),
        "steps_sun_up": int((st.elevation_deg > 0).sum()),
        "occluders": st.occluders,
        "mean_hours": round(float(st.hours.mean()), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", help="shipped name or file (default: the small test scene)")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--parts", default="animate,slider,shadows", help="comma list")
    args = ap.parse_args()
    parts = set(args.parts.split(","))
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.daylight.place import make_place, scene_place
    from lumifolia.errors import LumifoliaError
    from lumifolia.scene import load_scene

    folder = Path(tempfile.mkdtemp(prefix="bench_daylight_"))
    scene = _scene(args.scene, folder)
    try:
        place = scene_place(scene)
    except LumifoliaError:
        place = make_place(49.41, 8.69)
    t = time.perf_counter()
    baked = bake(scene, BakeSettings.draft(), progress=True)
    res: dict = {
        "scene": scene.name,
        "instances": scene.n_instances,
        "bake_seconds": round(time.perf_counter() - t, 2),
        "loadavg_start": open("/proc/loadavg").read().split()[:3],
        "cpus": os.cpu_count(),
    }
    if "animate" in parts:
        res["animate_swap"] = bench_animate(baked, place, args.frames, True, folder / "a.mp4")
        res["animate_full_upload"] = bench_animate(
            baked, place, args.frames, False, folder / "b.mp4"
        )
        res["animate_ratio_full_over_swap"] = round(
            res["animate_full_upload"]["frame"] / res["animate_swap"]["frame"], 2
        )
    if "slider" in parts:
        res["slider"] = bench_slider(baked, place, args.steps)
    if "shadows" not in parts:
        res["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
        print(json.dumps(res))
        return
    dem = folder / "hills.toml"
    dem.write_text(
        "[scene]\nname='hills'\n[sky]\nuniform=[1.0,1.0,1.0]\n[terrain]\n"
        f"file='{ROOT.parent / 'shared' / 'data' / 'terrain' / 'dem_hd.tif'}'\n"
        "window=[100,560,240,320]\n[species.grass]\nprocedural='grass'\n"
    )
    hills = load_scene(dem)
    res["shadows_dem_terrain"] = bench_shadows(
        hills, scene_place(hills), "auto", None, date(2026, 12, 21)
    )
    small = _scene(None, folder)
    for occ in ("full", "proxy"):
        res[f"shadows_plants_{occ}"] = bench_shadows(small, place, occ, 0.1, date(2026, 6, 21))
    res["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
    print(json.dumps(res))


if __name__ == "__main__":
    main()
