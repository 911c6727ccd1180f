"""The viewer's time of day: a clock that steps by hours and days, and a relighter that
turns its sky into the frame's bake (``relight`` + the GPU sky swap) and times it.

Hour steps are real hours (across a DST change 01:00 + 1 h + 1 h may read 03:00); day steps
keep the local clock time (12:00 today → 12:00 tomorrow, whatever the offset), which is what
"the same hour another day" means to a planner.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from datetime import UTC, datetime, timedelta

from lumifolia.baked import BakedScene
from lumifolia.daylight.clock import SkyAt, sky_at
from lumifolia.daylight.gpu_swap import adopt
from lumifolia.daylight.place import Place
from lumifolia.daylight.relit import relit
from lumifolia.sky.types import SkyLight

# The slider's sky map: 256×128 (SH of the residual within 0.02 % of the 1024-wide map; the
# physical sky costs ~0.2 s at 256 against ~0.4 s at 512 and ~0.7 s at 1024, measured).
SLIDER_SKY_WIDTH = 256
SKY_CACHE = 48  # skies kept (two days of hour steps): going back is instant


def start_time(scene, place: Place, now: datetime | None = None) -> datetime:
    """The scene's own sky time when its sky is physical, else the current hour, local."""
    ph = (getattr(scene.sky, "meta", None) or {}).get("physical") or {}
    if ph.get("time"):
        import pandas as pd  # the sky stage's own parser of that string (sky/physical.py)

        when = pd.Timestamp(str(ph["time"])).to_pydatetime()
        if when.tzinfo is None:  # the scene loader's rule: naive scene-file times are UTC
            when = when.replace(tzinfo=UTC)
        return when.astimezone(place.zone)
    now = now or datetime.now(place.zone)
    return now.astimezone(place.zone).replace(minute=0, second=0, microsecond=0)


class TimeOfDay:
    """A local time that the keys move; ``sky()`` is the physical sky then (cached)."""

    def __init__(
        self, place: Place, start: datetime, like: SkyLight | None, sky_width=SLIDER_SKY_WIDTH
    ):
        self.place, self.like, self.sky_width = place, like, sky_width
        self.start = start.astimezone(place.zone)
        self.when = self.start
        self._cache: OrderedDict[datetime, SkyAt] = OrderedDict()

    def shift(self, hours: float = 0.0, days: int = 0) -> datetime:
        if days:
            naive = self.when.replace(tzinfo=None) + timedelta(days=days)
            self.when = naive.replace(tzinfo=self.place.zone)
        if hours:
            self.when = (self.when.astimezone(UTC) + timedelta(hours=hours)).astimezone(
                self.place.zone
            )
        return self.when

    def sky(self) -> SkyAt:
        key = self.when.astimezone(UTC)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        at = sky_at(self.place, self.when, like=self.like, width=self.sky_width)
        self._cache[key] = at
        while len(self._cache) > SKY_CACHE:
            self._cache.popitem(last=False)
        return at

    def line(self) -> str:
        """The overlay line: local time and zone, the sun, the keys."""
        at = self.sky()
        sun = (
            f"sun {at.elevation_deg:+5.1f}° az {at.azimuth_deg:5.1f}°"
            if at.regime == "day"
            else f"sun {at.elevation_deg:+5.1f}° ({at.regime}, no sun light)"
        )
        return f"{self.when:%Y-%m-%d %H:%M %Z}  {sun}   , . hour  N M day"


class Relighter:
    """The bake under the clock's sky for a renderer: relight, swap the GPU sky, timed."""

    def __init__(self, baked: BakedScene, renderer=None):
        self.base = baked
        self.renderer = renderer
        self.ms: list[float] = []  # per change: sky + relight + GPU swap
        self.parts_ms: list[dict] = []

    def at(self, clock: TimeOfDay) -> BakedScene:
        t0 = time.perf_counter()
        at = clock.sky()
        t1 = time.perf_counter()
        lit = relit(self.base, at.sky)
        t2 = time.perf_counter()
        swapped = adopt(self.renderer, lit) if self.renderer is not None else False
        t3 = time.perf_counter()
        parts = {"sky": t1 - t0, "relight": t2 - t1, "gpu_swap": t3 - t2}
        self.parts_ms.append({k: 1000.0 * v for k, v in parts.items()} | {"swapped": swapped})
        self.ms.append(1000.0 * (t3 - t0))
        return lit
