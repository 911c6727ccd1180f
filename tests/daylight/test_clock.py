"""Times, places and the sky at a time (daylight/clock.py, daylight/place.py)."""

from __future__ import annotations

from datetime import UTC, date, timedelta
from types import SimpleNamespace

import numpy as np
import pytest

from lumifolia.daylight.clock import (
    local_day_times,
    parse_date,
    parse_hours,
    parse_step,
    parse_time,
    sky_at,
    time_range,
)
from lumifolia.daylight.place import make_place, scene_place
from lumifolia.errors import LumifoliaError
from lumifolia.sky import solar_position

HEIDELBERG = (49.41, 8.69)


@pytest.fixture(scope="module")
def heidelberg():
    return make_place(*HEIDELBERG)


def test_place_has_the_real_zone(heidelberg):
    assert heidelberg.timezone == "Europe/Berlin"
    assert make_place(40.71, -74.0).timezone == "America/New_York"


def test_naive_time_is_local_civil_time_with_daylight_saving(heidelberg):
    summer = parse_time("2026-06-21T17:00", heidelberg)
    winter = parse_time("2026-12-21T17:00", heidelberg)
    assert summer.utcoffset() == timedelta(hours=2)  # CEST
    assert winter.utcoffset() == timedelta(hours=1)  # CET
    explicit = parse_time("2026-06-21T15:00Z", heidelberg)
    assert summer == explicit  # the same instant
    assert parse_time("2026-06-21T17:00+02:00", heidelberg) == explicit


@pytest.mark.parametrize(
    "text", ["17:00", "2026-06-21", "2026-13-01T10:00", "noon", "2026-06-21T25:00"]
)
def test_bad_times_name_the_option(text, heidelberg):
    with pytest.raises(LumifoliaError, match="--time"):
        parse_time(text, heidelberg)


def test_hours_steps_and_dates():
    assert parse_hours("8-18") == (8.0, 18.0)
    assert parse_hours("8:30-17:45") == (8.5, 17.75)
    for bad in ("18-8", "8", "8-25", "8:75-9"):
        with pytest.raises(LumifoliaError, match="--hours"):
            parse_hours(bad)
    assert parse_step("15min") == timedelta(minutes=15)
    assert parse_step("1h") == timedelta(hours=1)
    assert parse_step("90s") == timedelta(seconds=90)
    with pytest.raises(LumifoliaError, match="--step"):
        parse_step("0s")
    assert parse_date("2026-12-21") == date(2026, 12, 21)
    with pytest.raises(LumifoliaError, match="--date"):
        parse_date("21.12.2026")


def test_day_times_and_ranges(heidelberg):
    ts = local_day_times(date(2026, 12, 21), (8.0, 18.0), timedelta(minutes=15), heidelberg)
    assert len(ts) == 41 and ts[0].hour == 8 and ts[-1].hour == 18
    # across the autumn DST change (25 Oct 2026, 03:00 CEST → 02:00 CET) a range is even in
    # real time: 00:00 → 06:00 local is 7 real hours
    t0 = parse_time("2026-10-25T00:00", heidelberg)
    t1 = parse_time("2026-10-25T06:00", heidelberg)
    r = time_range(t0, t1, 8)
    u = [t.astimezone(UTC) for t in r]
    gaps = {(b - a) for a, b in zip(u[:-1], u[1:], strict=True)}
    assert gaps == {timedelta(hours=1)}
    assert r[-1] == t1


def test_sky_at_agrees_with_the_solar_position(heidelberg):
    when = parse_time("2026-06-21T13:30", heidelberg)
    s = sky_at(heidelberg, when, width=256)
    az, el = solar_position(when.astimezone(UTC).isoformat(), *HEIDELBERG)
    assert s.elevation_deg == pytest.approx(el, abs=0.05)
    assert s.azimuth_deg == pytest.approx(az, abs=0.05)
    # mid-summer 13:30 CEST is near solar noon: 90 − 49.41 + 23.44 ≈ 64°
    assert 62.0 < s.elevation_deg < 64.5 and s.regime == "day"
    assert s.sky.sun is not None
    d = s.sky.sun.direction
    assert np.degrees(np.arcsin(d[1])) == pytest.approx(s.elevation_deg, abs=0.05)
    assert s.report()["time"] == "2026-06-21T13:30:00+02:00"


def test_night_is_a_dark_sky_or_a_clear_error(heidelberg):
    night = parse_time("2026-06-21T01:00", heidelberg)
    noon = sky_at(heidelberg, parse_time("2026-06-21T13:30", heidelberg), width=256)
    dark = sky_at(heidelberg, night, width=256)
    assert dark.regime == "night" and dark.sky.sun is None
    # night sky ≤ 1e-5 of the noon sky's ambient (the sky model's −18° floor)
    assert dark.sky.sh[0].mean() < 1e-5 * noon.sky.sh[0].mean()
    with pytest.raises(LumifoliaError, match=r"--time .*below civil twilight"):
        sky_at(heidelberg, night, width=256, allow_night=False)


def test_scene_place_order_and_missing_location():
    sky = SimpleNamespace(meta={"physical": {"latitude": 47.0, "longitude": 11.0}}, sh_order=5)
    scene = SimpleNamespace(name="s", sky=sky, terrain=None)
    p = scene_place(scene)
    assert (p.latitude, p.longitude, p.source, p.timezone) == (47.0, 11.0, "sky", "Europe/Vienna")
    assert scene_place(scene, 40.71, -74.0).source == "option"
    bare = SimpleNamespace(name="bare", sky=SimpleNamespace(meta={}), terrain=None)
    with pytest.raises(LumifoliaError, match="no location.*--latitude and --longitude"):
        scene_place(bare)
    with pytest.raises(LumifoliaError, match="go together"):
        scene_place(bare, 47.0, None)


def test_georeferenced_terrain_gives_the_place(shared_data):
    from lumifolia.scene import load_scene, shipped_scene_path

    scene = load_scene(shipped_scene_path("meadow_100k"), sky_loader=_cheap_sky)
    p = scene_place(scene)
    assert p.source == "terrain" and p.timezone == "Europe/Berlin"
    assert 49.3 < p.latitude < 49.5 and 8.6 < p.longitude < 8.8  # Heidelberg


def _cheap_sky(spec):
    from lumifolia.scene.loader import uniform_sky

    return uniform_sky([1.0, 1.0, 1.0], spec["sh_order"])
