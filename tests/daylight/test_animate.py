"""``lumifolia animate``: bake once, relight per frame, write exactly the frames it claims."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from daylight.scenes import write_scene
from lumifolia.cli import main

SIZE = ["--width", "96", "--height", "64", "--msaa", "1"]


def _animate(capfd, *args) -> tuple[int, dict | None, str]:
    rc = main(["animate", *args, "--json"])
    out, err = capfd.readouterr()
    return rc, (json.loads(out) if rc == 0 else None), err


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return write_scene(tmp_path_factory.mktemp("animate"), "2026-06-21T12:00+02:00")


def _luma(rgb):
    return (np.asarray(rgb, np.float64) / 255.0) @ np.array([0.2126, 0.7152, 0.0722])


def test_video_has_the_frames_it_claims_and_noon_is_brighter_than_dusk(scene, tmp_path, capfd):
    out = tmp_path / "day.mp4"
    # 06:00 … 21:00 local in 6 frames (3 h apart): sunrise side to dusk
    rc, r, err = _animate(
        capfd, str(scene), "--from", "2026-06-21T06:00", "--to", "2026-06-21T21:00",
        "--frames", "6", "--out", str(out), *SIZE,
    )  # fmt: skip
    assert rc == 0, err
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape == (6, 64, 96, 3) and r["frames"] == 6
    assert "animate" in err  # the progress bar went to stderr
    assert not list(tmp_path.glob(".day.*"))  # no temporary file left
    els = r["sun_elevation_deg"]
    assert len(els) == 6 and els[2] == max(els)  # 12:00 is the highest sun of these
    lum = [_luma(f).mean() for f in frames]
    # the same exposure for every frame: noon (12:00) brighter than dusk (21:00, sun ≈ 0°)
    assert lum[2] > 1.5 * lum[5]
    # in radiance (before exposure): 21:00 CEST is ~0.5 h before sunset, sun ≈ +3°
    assert els[5] < 5.0 and r["mean_luminance"][2] > 3.0 * r["mean_luminance"][5]
    # frames differ as the sun moves (more than the codec's noise between equal frames)
    diffs = [np.abs(frames[i + 1].astype(float) - frames[i]).mean() for i in range(5)]
    assert min(diffs) > 1.0
    # per-frame numbers are reported
    assert r["per_frame_ms"] > 0 and set(r["stage_ms"]) >= {"sky", "relight", "render"}


def test_png_sequence_and_folder(scene, tmp_path, capfd):
    pattern = tmp_path / "seq" / "f_%03d.png"
    rc, r, err = _animate(
        capfd, str(scene), "--from", "2026-06-21T09:00", "--to", "2026-06-21T15:00",
        "--frames", "3", "--out", str(pattern), *SIZE, "--ev", "5",
    )  # fmt: skip
    assert rc == 0, err
    files = sorted((tmp_path / "seq").glob("*.png"))
    assert [f.name for f in files] == ["f_000.png", "f_001.png", "f_002.png"]
    assert r["paths"] == [str(f) for f in files]
    imgs = [iio.imread(f) for f in files]
    assert all(i.shape == (64, 96, 3) for i in imgs)
    assert r["exposure"] == pytest.approx(2.0**-5)
    # 09:00 and 15:00 CEST are not mirror images (solar noon ≈ 13:25): the frames differ
    assert np.abs(imgs[0].astype(float) - imgs[2]).mean() > 1.0
    folder = tmp_path / "frames"
    rc, r, err = _animate(
        capfd, str(scene), "--from", "2026-06-21T12:00", "--to", "2026-06-21T12:00",
        "--frames", "2", "--out", str(folder) + "/", *SIZE,
    )  # fmt: skip
    assert rc == 0, err
    got = sorted(Path(folder).glob("frame_*.png"))
    assert len(got) == 2
    a, b = (iio.imread(f).astype(float) for f in got)
    assert np.abs(a - b).max() == 0.0  # the same instant twice: the same frame


def test_limits_and_bad_options_refused_before_work(scene, tmp_path, capfd, monkeypatch):
    out = tmp_path / "x.mp4"
    monkeypatch.setenv("LUMIFOLIA_MAX_ANIMATION_FRAMES", "10")
    with pytest.raises(SystemExit) as exc:
        _animate(capfd, str(scene), "--from", "2026-06-21T06:00", "--to", "2026-06-21T07:00",
                 "--frames", "11", "--out", str(out))  # fmt: skip
    assert exc.value.code == 2 and "LUMIFOLIA_MAX_ANIMATION_FRAMES" in capfd.readouterr().err
    cases = [
        (["--width", "97", "--height", "64"], "even sizes"),
        (["--out", str(tmp_path / "x.jpg")], "--out"),
        (["--out", str(tmp_path / "x.png")], "pattern"),
        (["--to", "2026-06-21T05:00"], "before --from"),
        (["--to", "tomorrow"], "--to"),
    ]
    for extra, words in cases:
        args = ["--from", "2026-06-21T06:00", "--to", "2026-06-21T07:00", "--frames", "2"]
        args += ["--out", str(out), *extra]
        rc, _, err = _animate(capfd, str(scene), *args)
        line = err.strip().splitlines()[-1]
        assert rc == 2 and words in line and "Traceback" not in err, (extra, err)
        assert "bake" not in err  # refused before any work
    assert not out.exists()
