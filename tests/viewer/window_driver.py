"""Drives the real viewer window in its own process (run by test_window.py).

Its own process because Mesa aborts when a GLX window context is created in a process
that already holds an EGL standalone context (the other GL tests). Prints one JSON object
with what the test checks.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lod.standins import scene_with  # noqa: E402
from lumifolia.baked import BakeSettings  # noqa: E402
from lumifolia.daylight.clock import parse_time  # noqa: E402
from lumifolia.daylight.place import make_place  # noqa: E402
from lumifolia.viewer.app import ViewerApp  # noqa: E402


def _ldr(app) -> np.ndarray:
    return app.read_ldr().astype(np.float32)


def main(out_dir: Path) -> dict:
    rng = np.random.default_rng(3)
    pos = np.zeros((40, 3))
    pos[:, 0], pos[:, 2] = rng.uniform(-60, 60, 40), rng.uniform(-80, 5, 40)
    pos[0] = (0.0, 0.0, 0.0)
    # the bake runs on the window's context: no PRT (fast), small impostors, own cache
    settings = BakeSettings(prt_samples=0, local_env=False, impostor_grid=4, impostor_px=32)
    # the stand-in scene has no place of its own: Heidelberg, from noon on the June solstice
    place = make_place(49.41, 8.69)
    app = ViewerApp(
        scene_with(pos),
        width=320,
        height=240,
        out_dir=out_dir,
        bake_settings=settings,
        cache_dir=out_dir / "cache",
        place=place,
        start_time=parse_time("2026-06-21T12:00", place),
    )
    r: dict = {"errors": [app.ctx.error]}
    try:
        r["start_y"] = float(app.camera.position[1])
        for _ in range(3):
            st = app.step(1 / 30)
        r.update(total=st.instances, visible=st.visible, drawn=sum(st.per_level))
        r["errors"].append(app.ctx.error)
        base = _ldr(app)
        r["base_std"] = float(base.std())
        app.send_key("L")
        app.send_key("L", "release")
        r["lod_colors"] = app.state.lod_colors
        app.step(1 / 30)
        r["tint_diff"] = float(np.abs(_ldr(app) - base).mean())
        z0 = float(app.camera.position[2])
        app.send_key("W")
        for _ in range(10):
            app.step(0.1)
        app.send_key("W", "release")
        r["walked"] = z0 - float(app.camera.position[2])
        r["walk_y"] = float(app.camera.position[1])
        # time keys: ',' → 11:00 (the physical sky replaces the stand-in's), then '.' ×9 →
        # 20:00, the sun goes low in the west; 'N' → the day before
        app.send_key("COMMA")
        app.send_key("COMMA", "release")
        app.step(1 / 30)
        r["time_11h"] = app.clock.when.isoformat()
        sun0 = app.baked.scene.sky.sun.direction.copy()
        before = app.read_hdr()
        for _ in range(9):
            app.send_key("PERIOD")
            app.send_key("PERIOD", "release")
        app.step(1 / 30)
        r["time"] = app.clock.when.isoformat()
        r["sun_moved_deg"] = float(
            np.degrees(np.arccos(np.clip(sun0 @ app.baked.scene.sky.sun.direction, -1, 1)))
        )
        r["sun_elevation_20h"] = app.clock.sky().elevation_deg
        r["hdr_ratio_20h"] = float(app.read_hdr().mean() / before.mean())
        r["time_line"] = app.overlay.lines[-1] if app.overlay.lines else ""
        r["gpu_kept"] = bool(app.relighter.parts_ms[-1]["swapped"])
        app.send_key("N")
        app.send_key("N", "release")
        app.step(1 / 30)
        r["time_day_back"] = app.clock.when.isoformat()
        r["relight_ms"] = app.relighter.ms
        r["errors"].append(app.ctx.error)
        app.send_key("H")
        app.step(1 / 30)
        r["help"] = app.state.show_help
        app.send_key("P")
        app.step(1 / 30)
        r["errors"].append(app.ctx.error)
        r["screenshots"] = [str(p) for p in app.screenshots]
        r["shot_vs_base"] = float(np.abs(_ldr(app) - base).mean())
        app.send_key("ESCAPE")
        app.step(1 / 30)
        r["closing"] = bool(app.window.is_closing)
    finally:
        app.close()
    return r


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
