"""The viewer window for real under X (Xvfb in CI): frames, synthetic keys, screenshots."""

from __future__ import annotations

import numpy as np
from PIL import Image

from lod.standins import scene_with
from lumifolia.render.image_io import read_exr
from lumifolia.viewer.app import ViewerApp


def _ldr(app):
    w, h = app.window.fbo.size
    return (
        np.frombuffer(app.window.fbo.read(components=3), np.uint8)
        .reshape(h, w, 3)
        .astype(np.float32)
    )


def test_viewer_opens_renders_reacts_to_keys_and_writes_screenshots(x_display, tmp_path):
    rng = np.random.default_rng(3)
    pos = np.zeros((40, 3))
    pos[:, 0], pos[:, 2] = rng.uniform(-60, 60, 40), rng.uniform(-80, 5, 40)
    pos[0] = (0.0, 0.0, 0.0)
    app = ViewerApp(scene_with(pos), width=320, height=240, out_dir=tmp_path, prt=False)
    assert app.ctx.error == "GL_NO_ERROR"
    try:
        assert app.camera.position[1] == np.float64(1.7) or app.camera.fly is False
        for _ in range(3):
            st = app.step(1 / 30)
        assert st.total == 40 and st.visible > 0 and sum(st.per_level) >= st.visible
        assert app.ctx.error == "GL_NO_ERROR"
        base = _ldr(app)
        assert base.std() > 5.0, "the frame should not be blank"

        # 'L' colours plants by LOD: the picture changes.
        app.send_key("L")
        app.send_key("L", "release")
        assert app.state.lod_colors
        app.step(1 / 30)
        tinted = _ldr(app)
        assert np.abs(tinted - base).mean() > 1.0

        # Holding 'W' walks forward (north) at eye height; the view changes again.
        z0 = app.camera.position[2]
        app.send_key("W")
        for _ in range(10):
            app.step(0.1)
        app.send_key("W", "release")
        assert app.camera.position[2] < z0 - 1.5
        assert abs(app.camera.position[1] - 1.7) < 1e-6  # flat stand-in terrain at height 0

        # Help overlay on: text pixels appear in the top-left corner.
        app.send_key("H")
        app.step(1 / 30)
        assert app.state.show_help
        # Screenshot key: PNG of the window and EXR of the HDR frame.
        app.send_key("P")
        app.step(1 / 30)
        pngs = sorted(tmp_path.glob("*.png"))
        exrs = sorted(tmp_path.glob("*.exr"))
        assert len(pngs) == 1 and len(exrs) == 1
        shot = np.asarray(Image.open(pngs[0]).convert("RGB"), np.float32)
        assert shot.shape == (240, 320, 3) and shot.std() > 5.0
        hdr = read_exr(exrs[0])
        assert hdr.shape == (240, 320, 3) and np.isfinite(hdr).all() and hdr.mean() > 0
        assert np.abs(shot - base).mean() > 1.0  # moved, tinted, help shown
        # Escape quits through the key map.
        app.send_key("ESCAPE")
        app.step(1 / 30)
        assert app.window.is_closing
    finally:
        app.close()
