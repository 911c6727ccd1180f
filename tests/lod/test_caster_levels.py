"""Shadow casters per cascade (lod.plan): a plant shadows itself with its own level's geometry
wherever it spans enough shadow texels; coarser casters only where it is small in the cascade's
texels or the camera does not see it."""

from __future__ import annotations

import numpy as np

from lumifolia.lod.check import forced
from lumifolia.lod.plan import (
    CASTER_COARSE_BELOW_TEXELS,
    CASTER_MIN_LEVEL,
    InstanceBounds,
    caster_texels,
    plan_frame,
)
from lumifolia.render.camera import look_at, orthographic, perspective


def _bounds(xs, radius=2.0, levels=3):
    m = np.repeat(np.eye(4)[None], len(xs), 0)
    m[:, 0, 3] = xs
    return InstanceBounds.build([m], [np.zeros(3)], [radius], [levels])


def _light(half_width: float) -> np.ndarray:
    # sun straight above: light looks down -y; a square box of the given half width
    view = look_at(np.array([0.0, 50.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, -1.0]))
    return orthographic(-half_width, half_width, -half_width, half_width, 0.1, 200.0) @ view


def _camera():
    eye = np.array([0.0, 2.0, 30.0])
    clip = perspective(40.0, 1.0, 0.1, 500.0) @ look_at(eye, np.zeros(3))
    return clip, eye


def _caster_levels(plan, cascade):
    out = {}
    for b in plan.casters[cascade]:
        for i in b.indices:
            out[int(i)] = b.level
    return out


def test_caster_texels_is_the_diameter_in_texels():
    # a box 2·50 m wide over 2048 texels: a 2 m radius sphere spans 4 m = 81.92 texels
    t = caster_texels(_light(50.0), np.array([2.0, 0.5]), 2048)
    np.testing.assert_allclose(t, [4.0 / 100.0 * 2048, 1.0 / 100.0 * 2048], rtol=1e-12)


def test_big_plants_cast_at_their_camera_level_in_every_cascade():
    # Both plants forced to level 1 on screen. In a fine cascade (2 m plant = 205 texels) each
    # casts at level 1 even in cascades whose floor is 2 (impostors): a level-1 crown shadowed
    # by an impostor caster let the sun in (Birch_1 at noon: lod check 1.27 → 0.99).
    clip, eye = _camera()
    lod = forced(1)
    b = _bounds([0.0, 3.0])
    fine = _light(20.0)
    assert caster_texels(fine, b.radii, 2048).min() > CASTER_COARSE_BELOW_TEXELS
    plan = plan_frame(b, clip, eye, 40.0, 480, lod, [fine] * 4)
    for c in range(4):
        assert _caster_levels(plan, c) == {0: 1, 1: 1}, c


def test_small_plants_and_unseen_plants_cast_coarser():
    clip, eye = _camera()
    lod = forced(0)
    # a coarse cascade: 2 m plant over a 2·2000 m box = 2 texels
    coarse = _light(2000.0)
    b = _bounds([0.0, 3.0, 400.0])  # the third is far off to the side: not visible
    plan = plan_frame(b, clip, eye, 40.0, 480, lod, [coarse] * 4)
    for c in range(4):
        lv = _caster_levels(plan, c)
        want = CASTER_MIN_LEVEL[c]
        assert lv[0] == want and lv[1] == want, (c, lv)
        assert lv[2] == max(want, 1), (c, lv)
    # fine cascade: the seen ones at their own level 0, the unseen one still ≥ 1
    plan = plan_frame(b, clip, eye, 40.0, 480, lod, [_light(20.0)] * 4)
    for c in range(4):
        lv = _caster_levels(plan, c)
        if 2 in lv:
            assert lv[2] == max(CASTER_MIN_LEVEL[c], 1)
        assert lv[0] == 0 and lv[1] == 0, (c, lv)
