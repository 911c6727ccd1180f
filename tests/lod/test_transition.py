"""Crossing a LOD boundary: no popping.

A plant is rendered while the camera backs away in 0.5 % steps across the level 1 →
impostor boundary. Per step we measure the mean absolute difference between
consecutive frames (averaged over the 4×4 dither tile), relative to the frame mean (no sky
drawn, so the background is black and only the plant counts).

- motion: the same walk with the level frozen (all mesh, then all impostor) — the change
  the camera motion alone causes between two frames;
- pop: the one-step change of a hard switch (band 0) at the boundary;
- fade: the largest step with the dithered cross-fade band.

Criterion (justification): popping is a single frame whose change is far above what the
motion causes. We require the cross-fade's worst step to stay within 2× the worst
motion-only step, while the hard switch's step exceeds it by a clear margin (so the test
can fail, and the images are different enough for the cross-fade to matter).
"""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.lod.select import LodSettings
from lumifolia.scene.types import Camera

from .harness import Harness
from .standins import scene_with

W = H = 160
FOV = 50.0


def _walk(renderer, distances, lod):
    frames = []
    for d in distances:
        cam = Camera(
            "c", eye=np.array([0.0, 4.0, d]), target=np.array([0.0, 4.0, 0.0]), fov_y_deg=FOV
        )
        st = renderer.render(cam, W, H, lod)
        frames.append((renderer.read_hdr(), st.per_level))
    return frames


def _box4(img):
    # Average 4×4 blocks: the dither tile. The eye integrates the screen-door pattern, and
    # sub-block leaf detail that moves by a pixel per step is not what "popping" means.
    h, w = img.shape[0] // 4 * 4, img.shape[1] // 4 * 4
    return img[:h, :w].reshape(h // 4, 4, w // 4, 4, -1).mean(axis=(1, 3))


def _steps(frames):
    imgs = [_box4(f[0]) for f in frames]
    scale = np.mean([im.mean() for im in imgs])
    return np.array([np.abs(a - b).mean() / scale for a, b in zip(imgs[:-1], imgs[1:])])


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    sc = scene_with(np.zeros((1, 3)), terrain=False)
    r = Harness(gl_ctx, sc, impostor_grid=8, impostor_px=96, shadow_map_size=512)
    yield r
    r.release()


def test_crossing_the_impostor_boundary_does_not_pop(renderer):
    radius = float(renderer.gpu.bounds.radii[0])
    t = 60.0  # threshold between level 1 and the impostor, pixels
    d_mid = radius * H / (t * np.tan(np.radians(FOV) / 2))  # distance where size = t
    step = 1.005  # the camera backs off 0.5 % per frame
    distances = d_mid * step ** np.arange(-52, 53)  # covers the band (size ×1.25^±1) and more
    near = d_mid * step ** np.arange(-10, 11)
    fade = _steps(_walk(renderer, distances, LodSettings((400.0, t), band=0.25)))
    hard_frames = _walk(renderer, near, LodSettings((400.0, t), band=0.0))
    hard = _steps(hard_frames)
    # the same walk with the level frozen: what the motion alone changes, step by step
    # (level 1's own steps reach 0.07 where a cut-out's alpha mip or a shadow texel flips)
    mesh = _steps(_walk(renderer, distances, LodSettings((1e5, 1e-3), band=0.0)))
    imp = _steps(_walk(renderer, distances, LodSettings((2e5, 1e5), band=0.0)))
    frozen = np.maximum(mesh, imp)
    motion = frozen.max()
    # The hard switch really switches (level 1 → 2 between two frames) and pops.
    levels = [int(np.argmax(f[1])) for f in hard_frames]
    k = levels.index(2) - 1
    pop = hard[k]
    motion_near = np.maximum(mesh, imp)[42:62].max()  # the frozen walks over `near`
    print(f"motion {motion:.4f}  pop {pop:.4f}  fade max {fade.max():.4f}")
    assert pop > 2.5 * motion_near, "levels differ too little for this test to mean anything"
    assert fade.max() <= 2.0 * motion, f"cross-fade step {fade.max():.4f} vs motion {motion:.4f}"
    # what the cross-fade adds to the worst motion-only step at the same camera positions:
    # within the LodRenderer's worst step before the renderers merged (0.064)
    excess = fade - frozen
    print(f"worst step added by the cross-fade {excess.max():.4f}")
    assert excess.max() <= 0.064
    # Both levels are really drawn inside the band (the dither pairs them).
    mids = _walk(renderer, [d_mid], LodSettings((400.0, t), band=0.25))
    assert mids[0][1][1] == 1 and mids[0][1][2] == 1
