"""A day as frames: bake once, then per frame the physical sky at its time, the bake relit
under it (``bake.relight.relight``) and one render, written by a FrameSink.

Exposure is the same for every frame (so noon is brighter than dusk on screen, as it is
outside): ``--ev`` if given, else the automatic exposure of the frame whose sun is highest
in the range (rendered first, and again in its place). Night frames (sun below −6°) get the
sky model's documented night-dark sky: at that exposure they are black.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from lumifolia import limits
from lumifolia.daylight.clock import FRAME_SKY_WIDTH, sky_at, time_range
from lumifolia.daylight.frames_out import FrameSink, check_size, output_kind
from lumifolia.daylight.gpu_swap import adopt
from lumifolia.daylight.place import Place
from lumifolia.daylight.relit import relit

limits.define("animation_frames", 20_000, "frames of one animation")


def frame_bytes(width: int, height: int, msaa: int) -> int:
    """Peak memory of one frame (the render CLI's estimate) plus its uint8 copy for the sink."""
    from lumifolia.render.commands import frame_bytes as still_bytes

    return still_bytes(width, height, msaa) + 3 * int(width) * int(height)


def check_animation(frames: int, width: int, height: int, msaa: int, out: str) -> str:
    """Every size check before anything is allocated; returns the output kind."""
    kind = output_kind(out)
    limits.check_limit("animation_frames", frames, "lumifolia animate", "--frames")
    limits.check_limit("render_pixels", width * height, "lumifolia animate", "--width/--height")
    limits.check_memory(
        frame_bytes(width, height, msaa),
        f"lumifolia animate {width}×{height} at msaa {msaa}",
        "--width/--height/--msaa",
    )
    check_size(kind, width, height)
    return kind


@dataclass
class AnimationResult:
    out: str
    kind: str
    frames: int
    width: int
    height: int
    fps: float
    exposure: float
    times: list[str]
    sun_elevation_deg: list[float]
    mean_luminance: list[float]  # of each frame's HDR radiance (before exposure)
    timings_ms: dict[str, list[float]] = field(default_factory=dict)  # per frame, per stage
    paths: list[str] = field(default_factory=list)


def animate(
    baked,
    camera,
    place: Place,
    t0: datetime,
    t1: datetime,
    frames: int,
    out: str,
    *,
    width: int = 320,
    height: int = 240,
    fps: float = 12.0,
    settings=None,
    ev: float | None = None,
    display: str | None = None,
    renderer=None,
    progress: bool = True,
    sky_width: int = FRAME_SKY_WIDTH,
) -> AnimationResult:
    """Render ``frames`` instants from t0 to t1 of ``baked`` (the scene's own bake) to ``out``."""
    from tqdm import tqdm

    from lumifolia.render.frame import default_renderer
    from lumifolia.render.settings import RenderSettings
    from lumifolia.render.tonemap import exposure_scale, luminance, to_uint8, tonemap

    settings = (settings or RenderSettings()).validated()
    kind = check_animation(frames, width, height, settings.msaa, out)
    renderer = renderer or default_renderer()
    times = time_range(t0, t1, frames)
    like = baked.scene.sky

    def render_at(when):
        ts = time.perf_counter()
        at = sky_at(place, when, like=like, width=sky_width, allow_night=True)
        tr = time.perf_counter()
        lit = relit(baked, at.sky)
        tu = time.perf_counter()
        adopt(renderer, lit)  # only the sky's GPU data follows (gpu_swap.py)
        tg = time.perf_counter()
        hdr = renderer.render(lit, camera, width, height, settings)
        te = time.perf_counter()
        ms = {"sky": tr - ts, "relight": tu - tr, "upload": tg - tu, "render": te - tg}
        return at, hdr, {k: 1000.0 * v for k, v in ms.items()}

    if ev is not None:
        exposure = exposure_scale(None, ev)
    else:  # the exposure of the highest sun in the range, for all frames
        from lumifolia.sky import solar_position

        els = [
            solar_position(t.isoformat(), place.latitude, place.longitude, place.altitude)[1]
            for t in times
        ]
        _, key_hdr, _ = render_at(times[int(np.argmax(els))])
        exposure = exposure_scale(key_hdr)

    result = AnimationResult(
        out=str(out),
        kind=kind,
        frames=frames,
        width=width,
        height=height,
        fps=fps,
        exposure=float(exposure),
        times=[],
        sun_elevation_deg=[],
        mean_luminance=[],
        timings_ms={k: [] for k in ("sky", "relight", "upload", "render", "encode", "frame")},
    )
    sink = FrameSink(out, fps, frames)
    try:
        bar = tqdm(times, desc="animate", unit="frame", file=sys.stderr, disable=not progress)
        for when in bar:
            tf = time.perf_counter()
            at, hdr, ms = render_at(when)
            te = time.perf_counter()
            sink.append(to_uint8(tonemap(hdr, exposure=exposure, display=display)))
            ms["encode"] = 1000.0 * (time.perf_counter() - te)
            ms["frame"] = 1000.0 * (time.perf_counter() - tf)
            for k, v in ms.items():
                result.timings_ms[k].append(v)
            result.times.append(at.when.isoformat())
            result.sun_elevation_deg.append(round(at.elevation_deg, 4))
            result.mean_luminance.append(float(luminance(hdr).mean()))
            bar.set_postfix_str(f"{at.when:%H:%M} sun {at.elevation_deg:+.1f}°")
    except BaseException:
        sink.abort()
        raise
    sink.close()
    result.paths = [str(p) for p in sink.paths]
    return result
