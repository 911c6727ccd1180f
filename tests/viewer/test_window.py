"""The viewer window for real under X (Xvfb in CI): frames, synthetic keys, screenshots.

The window runs in a child process (window_driver.py): Mesa aborts a process that makes
a GLX window context after an EGL standalone one, and the other GL tests use EGL.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from lumifolia.render.image_io import read_exr

DRIVER = Path(__file__).with_name("window_driver.py")


def test_viewer_opens_renders_reacts_to_keys_and_writes_screenshots(x_display, tmp_path):
    env = dict(os.environ, DISPLAY=x_display)
    proc = subprocess.run(
        [sys.executable, str(DRIVER), str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(r["errors"]) == {"GL_NO_ERROR"}
    assert abs(r["start_y"] - 1.7) < 1e-6  # standing on the flat stand-in terrain at eye height
    assert r["total"] == 40 and r["visible"] > 0 and r["drawn"] >= r["visible"]
    assert r["base_std"] > 5.0, "the frame should not be blank"
    # 'L' (colour by LOD) changes the picture; holding 'W' for 1 s walks 2 m north.
    assert r["lod_colors"] and r["tint_diff"] > 1.0
    assert abs(r["walked"] - 2.0) < 0.05 and abs(r["walk_y"] - 1.7) < 1e-6
    assert r["help"] and r["closing"]  # 'H' shows help, Escape quits
    # ',' then '.' ×9: 11:00 → 20:00 CEST; the sun moved and sank to ≈ 11°, the frame darkened;
    # the overlay's time line says so; the GPU upload was kept (only the sky swapped)
    assert r["time_11h"] == "2026-06-21T11:00:00+02:00"
    assert r["time"] == "2026-06-21T20:00:00+02:00"
    from lumifolia.sky import mapping, solar_position

    dirs = [
        mapping.direction_from_azimuth_elevation(*np.radians(solar_position(t, 49.41, 8.69)))
        for t in ("2026-06-21T09:00Z", "2026-06-21T18:00Z")
    ]
    moved = np.degrees(np.arccos(np.clip(dirs[0] @ dirs[1], -1, 1)))
    assert abs(r["sun_moved_deg"] - moved) < 0.1 and 8.0 < r["sun_elevation_20h"] < 15.0
    assert r["hdr_ratio_20h"] < 0.8 and r["gpu_kept"]
    assert r["time_line"].startswith("2026-06-21 20:00 CEST") and "relight" in r["time_line"]
    assert r["time_day_back"] == "2026-06-20T20:00:00+02:00"  # 'N': the day before
    assert len(r["relight_ms"]) == 3
    # 'P' wrote a PNG of the window and an EXR of the HDR frame.
    pngs = [Path(p) for p in r["screenshots"] if p.endswith(".png")]
    exrs = [Path(p) for p in r["screenshots"] if p.endswith(".exr")]
    assert len(pngs) == 1 and len(exrs) == 1
    shot = np.asarray(Image.open(pngs[0]).convert("RGB"), np.float32)
    assert shot.shape == (240, 320, 3) and shot.std() > 5.0
    hdr = read_exr(exrs[0])
    assert hdr.shape == (240, 320, 3) and np.isfinite(hdr).all() and hdr.mean() > 0
    assert r["shot_vs_base"] > 1.0  # moved, tinted, help shown
