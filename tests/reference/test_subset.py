"""The cut-down scene a big-scene reference uses: plants in view, nearest first."""

from __future__ import annotations

import numpy as np

from envlight.standins import flat_scene, leaf_ball
from lumifolia.reference.levels import instance_spheres
from lumifolia.reference.subset import visible_mask, visible_nearest
from lumifolia.scene.types import Camera


def _scene():
    # a line of plants along -z in front of the eye, plus a few behind it and far to the side
    xz = [[0.0, z] for z in (15.0, 10.0, 0.0, -10.0, -30.0)] + [[0.0, 30.0], [60.0, 18.0]]
    s = flat_scene(np.array(xz), leaf_ball(n_leaves=20), size=200.0, spacing=20.0)
    s.cameras["main"] = Camera(
        "main", eye=np.array([0.0, 1.5, 20.0]), target=np.array([0.0, 1.5, 0.0]), fov_y_deg=40
    )
    return s


def test_visible_mask_is_the_view_cone():
    s = _scene()
    c, r = instance_spheres(s)
    seen = visible_mask(c, r, s.cameras["main"], 4 / 3)
    # ahead: seen; behind the eye (z = 30) and 60 m to the side at 2 m ahead: not
    assert seen.tolist() == [True] * 5 + [False, False]
    # a wider lens sees the side plant (atan(60/2) ≈ 88° off axis needs a very wide view)
    wide = Camera("w", eye=s.cameras["main"].eye, target=s.cameras["main"].target, fov_y_deg=179)
    assert visible_mask(c, r, wide, 4 / 3)[6]


def test_visible_nearest_keeps_the_nearest_in_view_and_copies():
    s = _scene()
    before = s.species[0].world_from_object.copy()
    sub = visible_nearest(s, s.cameras["main"], 320, 240, 3)
    assert sub is not s and sub.n_instances == 3
    np.testing.assert_array_equal(s.species[0].world_from_object, before)  # input unchanged
    z = sorted(sub.species[0].world_from_object[:, 2, 3].tolist())
    assert z == [0.0, 10.0, 15.0]  # the three nearest ahead, not the one behind the eye
    assert sub.meta["subset"] == {
        "of": 7,
        "kept": 3,
        "visible": 5,
        "rule": "visible from the camera, nearest first",
    }
    assert "3 nearest visible of 7" in sub.name
    # a limit above the count keeps the scene as it is
    assert visible_nearest(s, s.cameras["main"], 320, 240, 100) is s
