"""Times, dates and hour windows from the command line, and the physical sky at a time.

Decisions (docs/daylight.md):
- A time is ISO 8601 (``2026-06-21T17:00+02:00``, ``…Z``, seconds optional). With an offset
  it is that instant. **Without an offset it is the civil time of the scene's place** (its
  IANA zone, daylight saving time included: ``2026-06-21T17:00`` in Heidelberg is 15:00 UTC),
  because a planner asks for "17:00 in June" on the local clock. (The scene file's own
  ``[sky] physical time`` without an offset is UTC — the sky stage's rule; give offsets
  where both must agree.)
- The sky is ``sky.physical_skylight`` (Hosek–Wilkie through Mitsuba's ``sunsky``) with the
  scene's own turbidity, ground albedo, model and SH order when its sky is physical, else
  the physical sky's defaults. Sun at or below −6° (past civil twilight) gives the sky
  model's documented night-dark sky; ``allow_night=False`` (stills) refuses it instead.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, date, datetime, time, timedelta

import numpy as np

from lumifolia.daylight.place import Place
from lumifolia.errors import LumifoliaError
from lumifolia.sky.types import SkyLight

STILL_SKY_WIDTH = 1024  # the scene loader's physical sky width: a --time still matches it
FRAME_SKY_WIDTH = 512  # animation / slider frames: SH of the residual within 0.03 % of 1024


def parse_time(text: str, place: Place, option: str = "--time") -> datetime:
    """An aware datetime from ISO 8601; a naive one is civil time at ``place``."""
    try:
        when = datetime.fromisoformat(str(text).strip())
    except ValueError:
        raise LumifoliaError(
            f"{option} {text!r}: not an ISO 8601 date and time (e.g. 2026-06-21T17:00+02:00)"
        ) from None
    if len(str(text).strip()) <= 10:  # a date alone: fromisoformat gives midnight
        raise LumifoliaError(f"{option} {text!r}: give a time of day too (e.g. {text}T12:00)")
    if when.tzinfo is None:
        when = when.replace(tzinfo=place.zone)
    return when


def parse_date(text: str, option: str = "--date") -> date:
    try:
        return date.fromisoformat(str(text).strip())
    except ValueError:
        raise LumifoliaError(f"{option} {text!r}: not an ISO 8601 date (e.g. 2026-12-21)") from None


_HOUR = r"(\d{1,2})(?::(\d{2}))?"


def parse_hours(text: str, option: str = "--hours") -> tuple[float, float]:
    """``8-18`` or ``8:30-17:45`` → (start, end) in hours of the local day, start < end."""
    m = re.fullmatch(rf"\s*{_HOUR}\s*-\s*{_HOUR}\s*", str(text))
    if not m:
        raise LumifoliaError(f"{option} {text!r}: give a window as H-H or HH:MM-HH:MM (e.g. 8-18)")
    h0, m0, h1, m1 = (int(g) if g else 0 for g in m.groups())
    start, end = h0 + m0 / 60.0, h1 + m1 / 60.0
    if m0 >= 60 or m1 >= 60 or not 0.0 <= start < end <= 24.0:
        raise LumifoliaError(f"{option} {text!r}: need 0 ≤ start < end ≤ 24 (hours of the day)")
    return start, end


def parse_step(text: str, option: str = "--step") -> timedelta:
    """``15min``, ``1h``, ``90s``, ``0.5h`` → a positive timedelta (at least 1 s)."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*(s|sec|min|m|h|hr)?\s*", str(text))
    if not m:
        raise LumifoliaError(f"{option} {text!r}: give a duration like 15min, 1h or 90s")
    value = float(m.group(1))
    unit = {"s": 1, "sec": 1, "min": 60, "m": 60, "h": 3600, "hr": 3600}[m.group(2) or "min"]
    step = timedelta(seconds=value * unit)
    if step < timedelta(seconds=1):
        raise LumifoliaError(f"{option} {text!r}: must be at least 1 s")
    return step


def local_day_times(day: date, hours: tuple[float, float], step: timedelta, place: Place):
    """Aware datetimes from ``day`` + start to + end (inclusive when it falls on a step), in
    the place's civil time."""
    t0 = datetime.combine(day, time(0), tzinfo=place.zone) + timedelta(hours=hours[0])
    t1 = datetime.combine(day, time(0), tzinfo=place.zone) + timedelta(hours=hours[1])
    n = int(np.floor((t1 - t0) / step + 1e-9)) + 1
    return [t0 + i * step for i in range(n)]


def time_range(t0: datetime, t1: datetime, frames: int) -> list[datetime]:
    """``frames`` instants evenly from t0 to t1 inclusive (one frame: t0)."""
    if frames == 1:
        return [t0]
    # in UTC: aware datetimes sharing a tzinfo subtract as wall clocks (wrong across DST)
    u0, u1 = t0.astimezone(UTC), t1.astimezone(UTC)
    span = u1 - u0
    return [(u0 + span * (i / (frames - 1))).astimezone(t0.tzinfo) for i in range(frames)]


@dataclass(frozen=True)
class SkyAt:
    """The sky at an instant and what the reports print about it."""

    sky: SkyLight
    when: datetime
    elevation_deg: float
    azimuth_deg: float
    regime: str  # "day" | "twilight" | "night" (sky/twilight.py)

    def report(self) -> dict:
        return {
            "time": self.when.isoformat(),
            "sun_elevation_deg": round(self.elevation_deg, 4),
            "sun_azimuth_deg": round(self.azimuth_deg, 4),
            "sky_regime": self.regime,
        }


def sky_options(sky: SkyLight | None) -> dict:
    """The physical-sky parameters to keep from a scene's own sky (when it is physical)."""
    ph = ((sky.meta if sky is not None else None) or {}).get("physical") or {}
    out = {}
    for key in ("turbidity", "ground_albedo", "model"):
        if ph.get(key) is not None:
            out[key] = ph[key]
    return out


def sky_at(
    place: Place,
    when: datetime,
    *,
    like: SkyLight | None = None,
    width: int = STILL_SKY_WIDTH,
    allow_night: bool = True,
    option: str = "--time",
) -> SkyAt:
    """The physical sky at ``place`` and ``when`` (aware), with ``like``'s sky parameters."""
    from lumifolia.sky import physical_skylight

    order = int(like.sh_order) if like is not None else 5
    sky = physical_skylight(
        sh_order=order,
        when=when.isoformat(),
        latitude=place.latitude,
        longitude=place.longitude,
        altitude=place.altitude,
        width=width,
        **sky_options(like),
    )
    info = sky.meta["physical"]
    out = SkyAt(sky, when, float(info["elevation_deg"]), float(info["azimuth_deg"]), info["regime"])
    if not allow_night and out.regime == "night":
        raise LumifoliaError(
            f"{option} {when.isoformat()}: the sun is at {out.elevation_deg:.1f}° at "
            f"({place.latitude:.3f}, {place.longitude:.3f}), below civil twilight (−6°): the sky "
            "model has no night light; pick a time when the sun is above −6°"
        )
    return out
