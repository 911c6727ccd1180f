"""The bake under another sky: a sky from ``--time`` or ``--sky FILE``, and the relit bake.

Everything here goes through ``lumifolia.bake.relight.relight`` (the relight area's entry
point), never the bake's internals, so it gets fast when the relight operator lands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lumifolia.baked import BakedScene
from lumifolia.daylight.clock import STILL_SKY_WIDTH, SkyAt, parse_time, sky_at
from lumifolia.daylight.place import scene_place
from lumifolia.errors import LumifoliaError
from lumifolia.sky.types import SkyLight


def sun_angles(sky: SkyLight) -> tuple[float | None, float | None]:
    """(elevation°, azimuth° from north towards east) of the sky's sun; None without one."""
    from lumifolia.sky import mapping

    ph = (sky.meta or {}).get("physical")
    if ph and ph.get("elevation_deg") is not None:  # physical: also below the horizon
        return float(ph["elevation_deg"]), float(ph["azimuth_deg"])
    if sky.sun is None:
        return None, None
    az, el = mapping.azimuth_elevation(np.asarray(sky.sun.direction, np.float64))
    return float(math.degrees(el)), float(math.degrees(az) % 360.0)


def sky_report(sky: SkyLight) -> dict:
    """``time``, ``sun_elevation_deg``, ``sun_azimuth_deg`` of a scene's sky (render's JSON)."""
    el, az = sun_angles(sky)
    ph = (sky.meta or {}).get("physical") or {}
    return {
        "time": ph.get("time"),
        "sun_elevation_deg": None if el is None else round(el, 4),
        "sun_azimuth_deg": None if az is None else round(az, 4),
    }


def requested_sky(
    scene,
    *,
    time: str | None = None,
    sky_file: str | Path | None = None,
    latitude: float | None = None,
    longitude: float | None = None,
    width: int = STILL_SKY_WIDTH,
    allow_night: bool = False,
) -> tuple[SkyLight, dict] | None:
    """The sky ``--time`` or ``--sky FILE`` asks for (None when neither), and its report."""
    if time is not None and sky_file is not None:
        raise LumifoliaError("give --time or --sky, not both")
    if time is not None:
        place = scene_place(scene, latitude, longitude)
        at: SkyAt = sky_at(
            place, parse_time(time, place), like=scene.sky, width=width, allow_night=allow_night
        )
        return at.sky, {**at.report(), "place": place.as_dict()}
    if sky_file is not None:
        from lumifolia.sky import load_skylight

        path = Path(sky_file)
        if not path.is_file():
            raise LumifoliaError(f"{path}: sky file not found (--sky)")
        sky = load_skylight(path, sh_order=int(scene.sky.sh_order))
        return sky, {**sky_report(sky), "sky": str(path)}
    return None


def relit(
    baked: BakedScene, sky: SkyLight, *, progress: bool = False, cache_dir=None
) -> BakedScene:
    """``baked`` under ``sky`` (lumifolia.bake.relight.relight)."""
    from lumifolia.bake.relight import relight

    return relight(baked, sky, progress=progress, cache_dir=cache_dir)
