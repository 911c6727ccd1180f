"""The viewer's time of day without a window: keys, the clock, the relighter (headless GL)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from types import SimpleNamespace

import numpy as np
import pytest

from lumifolia.daylight.clock import parse_time
from lumifolia.daylight.place import make_place
from lumifolia.daylight.slider import Relighter, TimeOfDay, start_time
from lumifolia.sky import solar_position
from lumifolia.viewer.state import KEYMAP, ViewerState, help_lines

HEIDELBERG = (49.41, 8.69)


@pytest.fixture(scope="module")
def place():
    return make_place(*HEIDELBERG)


def test_time_keys_move_hours_and_days_and_are_in_the_help():
    st = ViewerState()
    for key in ("PERIOD", "PERIOD", "COMMA", "M", "M", "N", "period"):
        st.press(key)
    assert st.time_hours == 2.0 and st.time_days == 1
    assert st.log[-1] == "hour_forward"
    text = "\n".join(help_lines())
    for shown in (",  time of day", ".  time of day +1 h", "N  date −1 day", "M  date +1 day"):
        assert shown in text, shown
    # the old keys are unchanged ([ ] stay LOD quality)
    assert KEYMAP["LEFT_BRACKET"][0] == "quality_down" and KEYMAP["P"][0] == "screenshot"


def test_clock_hours_are_real_hours_and_days_keep_the_clock_time(place):
    c = TimeOfDay(place, parse_time("2026-03-28T12:00", place), like=None, sky_width=64)
    c.shift(days=1)  # over the spring DST change: 12:00 CET → 12:00 CEST, 23 real hours
    assert c.when.isoformat() == "2026-03-29T12:00:00+02:00"
    assert c.when.astimezone(UTC) - c.start.astimezone(UTC) == timedelta(hours=23)
    c.when = parse_time("2026-03-29T01:00", place)
    c.shift(hours=1)
    assert c.when.isoformat() == "2026-03-29T03:00:00+02:00"  # 02:00 does not exist that day
    c.shift(hours=-2)
    assert c.when.isoformat() == "2026-03-29T00:00:00+01:00"


def test_the_sun_follows_the_clock(place):
    c = TimeOfDay(place, parse_time("2026-06-21T12:00", place), like=None, sky_width=64)
    noon = c.sky()
    az, el = solar_position("2026-06-21T10:00Z", *HEIDELBERG)
    assert noon.elevation_deg == pytest.approx(el, abs=0.05)
    assert noon.azimuth_deg == pytest.approx(az, abs=0.05)
    c.shift(hours=6)
    late = c.sky()
    # 12:00 CEST is 1.4 h before solar noon (59°); 18:00 CEST: 32°, due west
    assert late.elevation_deg < noon.elevation_deg - 20 and 260 < late.azimuth_deg < 280
    assert "2026-06-21 18:00 CEST" in c.line() and "sun" in c.line()
    c.shift(hours=6)  # midnight: no sun
    assert c.sky().sky.sun is None and "no sun light" in c.line()


def test_start_time_is_the_scenes_sky_time_else_the_current_hour(place):
    sky = SimpleNamespace(meta={"physical": {"time": "2026-06-21T10:00"}})  # naive = UTC
    assert start_time(SimpleNamespace(sky=sky), place).isoformat() == "2026-06-21T12:00:00+02:00"
    now = datetime(2026, 1, 5, 9, 41, 7, tzinfo=UTC)
    got = start_time(SimpleNamespace(sky=SimpleNamespace(meta={})), place, now)
    assert got.isoformat() == "2026-01-05T10:00:00+01:00"


def test_relighter_relights_the_frame_and_times_it(place, tmp_path):
    """A real (draft) bake with local environments: a relit frame per slider step, the GPU
    upload kept (only the sky's data swapped), noon brighter than 21:00, ms per change."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from daylight.scenes import write_scene
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.render.frame import default_renderer
    from lumifolia.render.settings import RenderSettings
    from lumifolia.scene import load_scene

    scene = load_scene(write_scene(tmp_path, "2026-06-21T12:00+02:00"))
    baked = bake(scene, BakeSettings.draft(lod=False, relight=True))  # as the viewer bakes
    r = default_renderer()  # the process's renderer, as render/animate use it
    cam = next(iter(scene.cameras.values()))
    settings = RenderSettings(msaa=1)
    r.render(baked, cam, 96, 64, settings)
    gpu = r._gpu
    rel = Relighter(baked, r)
    clock = TimeOfDay(place, start_time(scene, place), like=scene.sky)
    means = {}
    for hours in (0, 3, 6, 9):
        clock.when = clock.start
        clock.shift(hours=hours)
        lit = rel.at(clock)
        means[hours] = float(r.render(lit, cam, 96, 64, settings).mean())
        assert r._gpu is gpu  # no re-upload
    assert all(p["swapped"] for p in rel.parts_ms)
    assert not np.allclose(lit.env_sh["plant"], baked.env_sh["plant"])
    assert means[0] > 2.0 * means[9]  # 12:00 vs 21:00 CEST (sun ≈ +2°)
    assert means[0] > means[3] > means[6] > means[9]
    assert len(rel.ms) == 4 and all(ms > 0 for ms in rel.ms)
    print("relight ms per slider step:", [round(m, 1) for m in rel.ms], rel.parts_ms[-1])
