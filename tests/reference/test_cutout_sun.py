"""The sun through a cut-out leaf card: the reference must let it through where alpha is cut.

Mitsuba's `path` integrator stops shadow rays at a `mask` BSDF's transparent texels, so a
fully cut-out card over the ground shadowed it completely (0 instead of ρ/π·E); the exporter
uses `volpath`, which traces shadow rays through null interactions.
"""

from __future__ import annotations

import numpy as np

from lumifolia.materials import Material
from lumifolia.reference import mitsuba_export as X
from lumifolia.reference import primitives as P
from lumifolia.scene.types import Camera


def test_sun_shines_through_the_cut_out_part_of_a_card(mi):
    tex = np.ones((8, 8, 4), np.float32)
    tex[:, :4, 3] = 0.0  # u < 0.5 cut out, the rest opaque
    leaf = Material(
        "leaf", kind="leaf", base_color=np.full(3, 0.3, np.float32), color_texture=tex,
        alpha_mode="MASK", alpha_cutoff=0.5, double_sided=True,
    )  # fmt: skip
    xf = np.eye(4, dtype=np.float32)
    xf[1, 3] = 1.0  # the card 1 m above the ground, facing up
    cam = Camera("c", eye=np.array([0.0, 6.0, 0.01]), target=np.zeros(3), fov_y_deg=50)
    e_sun = np.array([3.0, 3.0, 3.0])
    sky = P.skylight(np.zeros((16, 32, 3), np.float32), P.sun_from(np.array([0, 1.0, 0]), e_sun))
    ground = P.flat_terrain(20.0, (0.5, 0.5, 0.5))
    scene = P.single_object_scene([P.quad_part(leaf, 4.0)], sky, cam, ground, xf[None])
    # a second camera below the card would see its shadow; from above, look past the card's
    # edge instead: the ground under the cut-out half is lit, under the opaque half dark
    hit = mi.load_dict(X.export_scene(scene, cam, 64, 64, spp=16))
    img = np.array(mi.render(hit, spp=16))[..., 1]
    lit = 0.5 / np.pi * e_sun[1]
    # the cut-out half (u < 0.5: −x side, left of the image) shows the lit ground through it
    left = img[24:40, 14:24]
    np.testing.assert_allclose(left.mean(), lit, rtol=0.02)
    # the opaque half shows the leaf itself, lit from above: ρ/π E + its top layer, not ground
    right = img[24:40, 40:50]
    assert abs(right.mean() - lit) > 0.05
