"""Full-mode leaves under a uniform sky: PRT side selection and per-part transfer offsets.

The path-traced comparison (front-tree) showed full-mode leaves nearly black where baseline
showed them grey-green. Cause: the cut-out mip chain made the outer leaves vanish, so the
image showed the crown's interior leaves, whose (correct) PRT visibility is low. These tests
pin the parts of the chain that could also darken leaves: a leaf that is the *second* part
of its model (non-zero vertex offset) seen from its front and from its back must get
ρ/π·E_near + τ/π·E_far with the right side's transfer — never the bark's zero back side.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from render_standins import (
    constant_sky,
    leaf_material,
    look_camera,
    quad_part,
    single_model_scene,
    unoccluded_transfer,
)

from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel
from lumifolia.render.settings import RenderSettings

RHO = np.array([0.3, 0.5, 0.2])
TAU = np.array([0.2, 0.3, 0.1])
L = np.array([1.2, 1.0, 0.8])
V_FRONT, V_BACK = 0.8, 0.4  # sky visibility of the leaf's two sides in the test transfer


def _model() -> PlantModel:
    bark = Material(name="bark", kind="bark", base_color=np.array([0.3, 0.2, 0.1], np.float32))
    leaf = leaf_material(albedo=RHO, translucency=1.0, trans_color=TAU)
    return PlantModel(
        name="two-part",
        parts=[
            quad_part(bark, centre=(-3.0, 0, 0), normal=(0, 0, 1), size=0.5, cells=3),
            quad_part(leaf, centre=(0, 0, 0), normal=(0, 0, 1), size=1.0),
        ],
    )


def _transfer(model: PlantModel):
    """Unoccluded cosines scaled by per-side visibility; the bark part is all zeros (so a
    wrong part offset would read zeros and render the leaf black)."""
    t = unoccluded_transfer(model)
    sh_ = t.shadowed.copy()
    o = int(t.part_offsets[1])
    sh_[:o] = 0.0
    sh_[o:, 0] *= V_FRONT
    sh_[o:, 1] *= V_BACK
    return dataclasses.replace(t, shadowed=sh_)


def _centre(renderer, model, transfer, eye) -> np.ndarray:
    cam = look_camera(eye, (0, 0, 0), fov=30)
    scene = single_model_scene(model, constant_sky(L), cam)
    settings = RenderSettings(msaa=1, sky=False, shadows=False)
    hdr = renderer.render(scene, cam, 64, 48, settings, {model.name: transfer})
    return hdr[18:30, 26:38].reshape(-1, 3).mean(axis=0)


def test_leaf_prt_uses_its_own_transfer_and_the_viewed_side(renderer):
    """Front: ρL·V_front + τL·V_back; back: ρL·V_back + τL·V_front (1 %)."""
    model = _model()
    tr = _transfer(model)
    front = _centre(renderer, model, tr, (0, 0, 3.0))
    back = _centre(renderer, model, tr, (0, 0, -3.0))
    np.testing.assert_allclose(front, RHO * L * V_FRONT + TAU * L * V_BACK, rtol=0.01)
    np.testing.assert_allclose(back, RHO * L * V_BACK + TAU * L * V_FRONT, rtol=0.01)


def test_leaf_with_real_prt_under_uniform_sky_is_rho_plus_tau_times_l(renderer):
    """With lumifolia.transfer's PRT (a lone leaf, a small bark quad 3 m away: nearly the
    whole sphere visible) the leaf's radiance is (ρ + τ)·L from either side, within 5 %
    (Monte Carlo PRT with 256 samples, one bounce off the small far quad) — not near 0."""
    from lumifolia.transfer import compute_transfer

    model = _model()
    tr = compute_transfer(model, order=5, samples=256, bounces=1, progress=False)
    for eye in ((0, 0, 3.0), (0, 0, -3.0)):
        np.testing.assert_allclose(_centre(renderer, model, tr, eye), (RHO + TAU) * L, rtol=0.05)
