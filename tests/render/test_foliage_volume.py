"""Crown-interior occlusion per fragment (issue 13 item 1): the volume's ratio in the shader.

A big leaf card whose four corners see the open sky (so its per-vertex transfer is the open
plane's everywhere) under a small roof that only the volume knows about: the per-fragment
ratio A(p, n) / A(vertices) must darken the middle of the card by what
``TransferVolume.offset_visibility`` says, and leave the open corners alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from baking import baked_scene
from render_standins import (
    constant_sky,
    leaf_material,
    look_camera,
    project,
    quad_part,
    single_model_scene,
    unoccluded_transfer,
)

from lumifolia.materials import Material
from lumifolia.plants.model import PlantModel
from lumifolia.render.frame import FrameRenderer
from lumifolia.render.settings import RenderSettings
from lumifolia.transfer.volume import compute_volume

RHO = 0.5
BOX = np.array([[-1.1, -0.4, -1.1], [1.1, 0.5, 1.1]])


@pytest.fixture(scope="module")
def card_and_volume():
    leaf = leaf_material(albedo=(RHO, RHO, RHO), translucency=0.0)
    card = PlantModel(name="card", parts=[quad_part(leaf, normal=(0, 1, 0), size=2.0)])
    roof_mat = Material("roof", kind="bark", base_color=np.full(3, 0.3, np.float32))
    roof = quad_part(roof_mat, centre=(0.0, 0.25, 0.0), normal=(0, -1, 0), size=0.8)
    with_roof = PlantModel(name="card+roof", parts=[*card.parts, roof])
    vol = compute_volume(
        with_roof, resolution=24, samples=512, box=BOX, progress=False, use_cache=False
    )
    return card, vol


def _barycentric_interp(part, values, point):
    """Values at the part's vertices interpolated at a point on it, triangle by triangle (as
    the rasteriser does)."""
    pos = np.asarray(part.positions, np.float64)
    for f in np.asarray(part.faces):
        a, b, c = pos[f]
        m = np.array([b - a, c - a]).T
        uv, *_ = np.linalg.lstsq(m, point - a, rcond=None)
        w = np.array([1 - uv.sum(), *uv])
        if np.all(w >= -1e-6):
            return float(w @ values[f])
    raise AssertionError("point not on the part")


def test_volume_ratio_darkens_the_card_under_the_roof(gl_ctx, card_and_volume):
    card, vol = card_and_volume
    cam = look_camera((0.0, 6.0, 0.01), (0, 0, 0), fov=24)
    scene = single_model_scene(card, constant_sky((1.0, 1.0, 1.0)), cam)
    baked = baked_scene(scene, {card.name: unoccluded_transfer(card)})
    with_vol = dataclasses.replace(
        baked, species={card.name: dataclasses.replace(baked.species[card.name], volume=vol)}
    )
    settings = RenderSettings(msaa=1, sky=False, shadows=False, lod=None)
    r = FrameRenderer(gl_ctx)
    try:
        plain = np.asarray(r.render(baked, cam, 96, 96, settings))
        dark = np.asarray(r.render(with_vol, cam, 96, 96, settings))
        off = np.asarray(r.render(with_vol, cam, 96, 96, settings.with_(crown_volume=False)))
    finally:
        r.release()
    # without the volume the card is ρL everywhere (open-plane transfer); crown_volume=False
    # and a bake without a volume draw the same
    np.testing.assert_allclose(off, plain, atol=1e-6)
    n = np.array([[0.0, 1.0, 0.0]])
    part = card.parts[0]
    a_vert = vol.offset_visibility(part.positions, np.repeat(n, len(part.positions), 0))
    for point in ([0.0, 0.0, 0.0], [0.15, 0.0, -0.1], [0.85, 0.0, 0.8], [-0.8, 0.0, 0.85]):
        p = np.array(point)
        row, col = project(cam, 96, 96, p[None])[0]
        assert plain[row, col, 1] == pytest.approx(RHO, rel=0.01)
        want = (
            RHO
            * vol.offset_visibility(p[None], n)[0]
            / max(_barycentric_interp(part, a_vert, p), 0.02)
        )
        got = dark[row - 1 : row + 2, col - 1 : col + 2, 1].mean()
        assert got == pytest.approx(want, rel=0.04, abs=0.01), point
    centre = project(cam, 96, 96, np.zeros((1, 3)))[0]
    # under the roof the card sees much less sky; at the corners it stays open
    assert dark[centre[0], centre[1], 1] < 0.6 * RHO
