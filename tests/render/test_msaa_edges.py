"""MSAA edge samples must not extrapolate shading inputs (centroid interpolation)."""

from __future__ import annotations

import numpy as np

from lumifolia.reference import scenes
from lumifolia.render.settings import RenderSettings


def test_no_negative_radiance_at_leaf_edges_with_msaa(renderer):
    """With 4× MSAA, pixels that a leaf triangle only partly covers are shaded at the pixel
    centre unless the inputs are centroid-interpolated; extrapolated PRT/normals there gave
    negative radiance (18 pixels in this scene before the fix). Radiance is never negative."""
    scene = scenes.build("backlit-shrub")
    settings = RenderSettings.draft(msaa=4)
    hdr = renderer.render(scene, next(iter(scene.cameras.values())), 320, 240, settings)
    assert np.isfinite(hdr).all()
    assert int((hdr < 0).any(axis=-1).sum()) == 0, f"min radiance {hdr.min()}"
