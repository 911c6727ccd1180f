"""``lumifolia render SCENE --time T`` / ``--sky FILE``: the scene's bake relit, not re-baked."""

from __future__ import annotations

import json

import numpy as np
import pytest

from daylight.scenes import HEIDELBERG, write_scene
from lumifolia.cli import main
from lumifolia.render.image_io import read_exr
from lumifolia.sky import solar_position

COMMON = ["--width", "160", "--height", "120", "--msaa", "1", "--quality", "draft", "--json"]


def _render(capfd, *args) -> tuple[int, dict | None, str]:
    rc = main(["render", *args, *COMMON])
    out, err = capfd.readouterr()
    return rc, (json.loads(out) if rc == 0 else None), err


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("render_time")


def test_time_equals_a_scene_whose_sky_names_that_time(folder, capfd):
    """Morning scene relit to 16:00 = the same scene file with its sky at 16:00 (own bake)."""
    t = "2026-06-21T16:00+02:00"
    morning = write_scene(folder, "2026-06-21T09:00+02:00", name="morning")
    afternoon = write_scene(folder, t, name="afternoon")
    rc, relit, err = _render(capfd, str(morning), "--time", t, "--out", str(folder / "a.exr"))
    assert rc == 0, err
    rc, fresh, err = _render(capfd, str(afternoon), "--out", str(folder / "b.exr"))
    assert rc == 0, err
    a, b = read_exr(folder / "a.exr"), read_exr(folder / "b.exr")
    assert a.shape == b.shape == (120, 160, 3)
    lum = lambda x: x @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    rel = np.abs(lum(a) - lum(b)) / np.maximum(lum(b), 1e-3 * lum(b).mean())
    assert rel.mean() < 0.01 and np.percentile(rel, 99) < 0.05
    # and it is not the morning: the sun moved from the east to the west-south-west
    rc, morning_json, err = _render(capfd, str(morning), "--out", str(folder / "m.exr"))
    m = read_exr(folder / "m.exr")
    assert np.abs(lum(m) - lum(b)).mean() > 10 * np.abs(lum(a) - lum(b)).mean()
    # JSON: the old keys and the time's sun (pvlib's SPA) for the relit frame
    for key in ("out", "width", "height", "seconds", "bake_seconds", "triangles", "per_level"):
        assert key in relit
    az, el = solar_position("2026-06-21T14:00Z", *HEIDELBERG)
    assert relit["time"] == "2026-06-21T16:00:00+02:00"
    assert relit["sun_elevation_deg"] == pytest.approx(el, abs=0.01)
    assert relit["sun_azimuth_deg"] == pytest.approx(az, abs=0.01)
    assert fresh["sun_elevation_deg"] == pytest.approx(el, abs=0.01)
    assert morning_json["sun_azimuth_deg"] < 110.0 < relit["sun_azimuth_deg"]
    assert relit["relight_seconds"] is not None and fresh["relight_seconds"] is None


def test_naive_time_is_local_and_night_is_refused(folder, capfd):
    scene = write_scene(folder, "2026-06-21T09:00+02:00", name="night")
    rc, r, err = _render(
        capfd, str(scene), "--time", "2026-06-21T16:00", "--out", str(folder / "n.png")
    )
    assert rc == 0, err
    assert r["time"] == "2026-06-21T16:00:00+02:00" and r["place"]["timezone"] == "Europe/Berlin"
    out = folder / "night.png"
    rc, _, err = _render(capfd, str(scene), "--time", "2026-06-21T01:00", "--out", str(out))
    lines = err.strip().splitlines()
    assert rc == 2 and "below civil twilight" in lines[-1] and "Traceback" not in err
    assert not out.exists()


def test_time_needs_a_place(folder, capfd):
    """The shipped meadow has a file sky and a procedural terrain: no place → a clear error
    naming the options, before any bake; an impossible latitude is refused by the parser."""
    out = folder / "meadow.png"
    rc, _, err = _render(capfd, "--time", "2026-06-21T12:00", "--out", str(out))
    assert rc == 2 and "--latitude and --longitude" in err.strip().splitlines()[-1]
    assert "bake" not in err and not out.exists()
    with pytest.raises(SystemExit) as exc:
        _render(capfd, "--time", "2026-06-21T12:00", "--latitude", "95", "--out", str(out))
    assert exc.value.code == 2 and "--latitude" in capfd.readouterr().err


def test_sky_file_relights_a_scene(folder, capfd, shared_data):
    """SCENE --sky FILE: the bake relit under a captured sky; its sun from the file."""
    from lumifolia.sky import load_skylight, mapping

    sky_file = sorted((shared_data / "skies").glob("*.hdr"))[0]
    scene = write_scene(folder, "2026-06-21T09:00+02:00", name="withfile")
    rc, r, err = _render(capfd, str(scene), "--sky", str(sky_file), "--out", str(folder / "f.exr"))
    assert rc == 0, err
    sky = load_skylight(sky_file, sh_order=4)
    az, el = (np.degrees(a) for a in mapping.azimuth_elevation(sky.sun.direction))
    assert r["sky"] == str(sky_file) and r["time"] is None
    assert r["sun_elevation_deg"] == pytest.approx(el, abs=1e-3)
    rc, _, err = _render(
        capfd,
        str(scene),
        "--sky",
        str(sky_file),
        "--time",
        "2026-06-21T12:00",
        "--out",
        str(folder / "g.exr"),
    )
    assert rc == 2 and "not both" in err
