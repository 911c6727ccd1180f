"""Issue 14 item 4: aerial perspective "the same in the path-traced reference where it can be,
otherwise switched off there". The Mitsuba reference has no participating medium (its scene
export writes none), so `lumifolia compare` renders ours without the air — and without the
other look features the reference lacks (ground detail maps, skirt, ground cover)."""

from __future__ import annotations

import numpy as np

from lumifolia.reference import compare


class _Recorder:
    def __init__(self):
        self.settings = []

    def render(self, baked, camera, width, height, rs):
        self.settings.append(rs)
        return np.zeros((height, width, 3), np.float32)

    def level_image(self):
        return np.zeros((2, 2), np.uint8)


def test_compare_renders_ours_without_the_air_the_reference_lacks(monkeypatch):
    import lumifolia.render.frame as frame

    rec = _Recorder()
    monkeypatch.setattr(frame, "default_renderer", lambda: rec)
    for mode in compare.MODES:
        compare.default_renderer(None, None, 2, 2, mode)
    compare.default_renderer(None, None, 2, 2, "full", aerial=True)
    plain, base, asked = rec.settings
    for rs in (plain, base):
        assert not rs.aerial and not rs.ground_detail and not rs.skirt and not rs.ground_cover
    assert plain.mode == "full" and base.mode == "baseline"
    assert asked.aerial  # --set aerial=true still reaches the renderer


def test_the_reference_scene_export_has_no_medium():
    """What "switched off there" rests on: the exported Mitsuba scene holds no medium (if one
    is added, compare must switch ours on with the same coefficients)."""
    from pathlib import Path

    import lumifolia.reference as ref

    src = "\n".join(p.read_text() for p in Path(ref.__file__).parent.glob("*.py"))
    assert "homogeneous" not in src and "heterogeneous" not in src
    assert "'medium'" not in src and '"medium"' not in src


def test_compare_tone_maps_both_images_through_the_display_transform():
    """Issue 14 item 1: `lumifolia compare` tone-maps both images the same way, through the
    renderer's display transform (not a copy of the old ACES fit)."""
    from lumifolia.reference.metrics import tonemap_ldr
    from lumifolia.render.tonemap import tonemap

    rng = np.random.default_rng(3)
    img = rng.lognormal(-1.5, 1.5, (16, 16, 3)).astype(np.float32)
    for display in (None, "neutral", "agx", "aces"):
        np.testing.assert_array_equal(
            tonemap_ldr(img, 0.7, display), tonemap(img, exposure=0.7, display=display)
        )
    assert not np.allclose(tonemap_ldr(img, 0.7), tonemap(img, exposure=0.7, display="aces"))
