"""Mitsuba's camera sees what ours sees: same projection, orientation and handedness."""

from __future__ import annotations

import numpy as np

from lumifolia.materials import Material, SchlickParams
from lumifolia.reference import mitsuba_export as X
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera

W, H = 64, 48


def test_off_centre_quad_lands_on_the_same_pixels_in_both_renderers(mi):
    from lumifolia.bake import bake
    from lumifolia.baked import BakeSettings
    from lumifolia.render import RenderSettings, render_scene

    dark = Material(
        "q",
        kind="other",
        base_color=np.full(3, 0.02, np.float32),
        schlick=SchlickParams(1.0, 1.0, 0.0),
    )
    xf = np.eye(4, dtype=np.float32)[None].copy()
    xf[0, :3, 3] = [0.6, 0.3, 0.0]  # right of and above the view axis
    cam = Camera("c", eye=np.array([0.0, 0.0, 4.0]), target=np.zeros(3), fov_y_deg=30)
    scene = P.single_object_scene(
        [P.quad_part(dark, 0.4, "z")], P.constant_sky((1, 1, 1)), cam, transforms=xf
    )
    ref = np.array(mi.render(mi.load_dict(X.export_scene(scene, cam, W, H, spp=16)), spp=16))
    baked = bake(scene, BakeSettings.draft(lod=False))
    ours = np.asarray(render_scene(baked, cam, W, H, RenderSettings(mode="full", msaa=1)))
    m_ref = ref.mean(-1) < 0.5
    m_ours = ours.mean(-1) < 0.5
    iou = (m_ref & m_ours).sum() / (m_ref | m_ours).sum()
    assert iou > 0.85
    # analytic: centre at x = 0.6, y = 0.3 at 4 m; focal length in pixels H/2 / tan(15°)
    f = H / 2 / np.tan(np.radians(15))
    rows, cols = np.nonzero(m_ref)
    assert abs(cols.mean() + 0.5 - (W / 2 + 0.6 / 4 * f)) < 0.75
    assert abs(rows.mean() + 0.5 - (H / 2 - 0.3 / 4 * f)) < 0.75
    rows, cols = np.nonzero(m_ours)
    assert abs(cols.mean() + 0.5 - (W / 2 + 0.6 / 4 * f)) < 0.75
    assert abs(rows.mean() + 0.5 - (H / 2 - 0.3 / 4 * f)) < 0.75
