"""Where a scene lies on the Earth, and the civil time zone there.

The location comes, in this order, from: explicit ``latitude``/``longitude`` (CLI options),
the scene's ``[sky] physical`` table (the sky stage keeps it in ``sky.meta["physical"]``), a
georeferenced terrain's centre (``scene.loader.terrain_location``, the same rule the scene
loader uses for a physical sky without coordinates). A scene with none of them has no place:
asking it for a time is an error that says which options would give one.

The time zone is the IANA zone at that point (``timezonefinder``: offline polygons of the
tz database's zones, so daylight saving time is the real one of that place and year); over
the open sea it is the nautical ``Etc/GMT±h`` zone timezonefinder gives.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from zoneinfo import ZoneInfo

from lumifolia.errors import LumifoliaError


@dataclass(frozen=True)
class Place:
    """A point on the Earth (degrees, metres above sea level) and its IANA time zone."""

    latitude: float
    longitude: float
    altitude: float = 0.0
    timezone: str = "UTC"
    source: str = "option"  # "option" | "sky" | "terrain"

    @property
    def zone(self) -> ZoneInfo:
        return ZoneInfo(self.timezone)

    def as_dict(self) -> dict:
        return {
            "latitude": self.latitude,
            "longitude": self.longitude,
            "altitude": self.altitude,
            "timezone": self.timezone,
            "source": self.source,
        }


@functools.lru_cache(maxsize=1)
def _finder():
    # Loading the zone polygons takes ~1 s: once per process.
    from timezonefinder import TimezoneFinder

    return TimezoneFinder()


def timezone_at(latitude: float, longitude: float) -> str:
    """IANA zone name at this point ("UTC" when timezonefinder finds none)."""
    name = _finder().timezone_at(lat=float(latitude), lng=float(longitude))
    return name or "UTC"


def make_place(
    latitude: float, longitude: float, altitude: float = 0.0, source: str = "option"
) -> Place:
    lat, lon = float(latitude), float(longitude)
    if not -90.0 <= lat <= 90.0:
        raise LumifoliaError(f"--latitude {latitude}: must be within [-90, 90] degrees")
    if not -180.0 <= lon <= 180.0:
        raise LumifoliaError(f"--longitude {longitude}: must be within [-180, 180] degrees")
    return Place(lat, lon, float(altitude), timezone_at(lat, lon), source)


def scene_place(scene, latitude: float | None = None, longitude: float | None = None) -> Place:
    """The scene's place (module docstring for the order); LumifoliaError when it has none."""
    if (latitude is None) != (longitude is None):
        raise LumifoliaError("--latitude and --longitude go together: give both or neither")
    if latitude is not None:
        return make_place(latitude, longitude, 0.0, "option")
    ph = (getattr(scene.sky, "meta", None) or {}).get("physical") or {}
    if ph.get("latitude") is not None and ph.get("longitude") is not None:
        alt = 0.0
        where = _terrain_where(scene)
        if where is not None:
            alt = where["altitude"]
        return make_place(ph["latitude"], ph["longitude"], alt, "sky")
    where = _terrain_where(scene)
    if where is not None:
        return make_place(where["latitude"], where["longitude"], where["altitude"], "terrain")
    raise LumifoliaError(
        f"scene {scene.name!r} has no location for a time of day: it has no [sky] physical "
        "table and no georeferenced terrain; give --latitude and --longitude"
    )


def _terrain_where(scene) -> dict | None:
    if scene.terrain is None or scene.terrain.geo is None:
        return None
    from lumifolia.scene.loader import terrain_location

    return terrain_location(scene.terrain)
