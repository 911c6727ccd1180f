"""lod.sun: the sun at the coarser levels from level 0's crown (ray cast; no GL here)."""

from __future__ import annotations

import numpy as np

from lumifolia.lod import sun
from lumifolia.materials import Material, SchlickParams
from lumifolia.plants.model import PlantModel

from .standins import _quad_part

LEAF = Material(
    "leaf", "leaf", np.array([0.5, 0.6, 0.4], np.float32), schlick=SchlickParams(0.5, 1.0, 0.04)
)
UP, NORTH = np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])


def cards(*specs) -> PlantModel:
    """Horizontal opaque square cards: (height, side) each, centred on the y axis."""
    parts = []
    for y, side in specs:
        # _quad_part's card spans [0, 2]·side/2 along "up": centre it
        centre = np.array([[0.0, y, -0.5 * side]])
        parts.append(_quad_part(LEAF, centre, UP, NORTH, side))
    return PlantModel("cards", parts)


def zenith() -> int:
    k = sun.SUN_GRID // 2
    return k * sun.SUN_GRID + k


def test_sun_grid_and_its_interpolation():
    d = sun.sun_directions()
    assert d.shape == (sun.SUN_GRID**2, 3)
    np.testing.assert_allclose(d[zenith()], [0, 1, 0], atol=1e-12)
    assert (d[:, 1] >= -1e-12).all()
    # the lookup returns a table's value at every grid direction and is linear between them
    table = np.arange(sun.SUN_GRID**2, dtype=np.float64)
    for k, dk in enumerate(d):
        assert abs(sun.interpolate(table, dk) - k) < 1e-9
    mid = (d[zenith()] + d[zenith() + 1]) / 2
    assert zenith() < sun.interpolate(table, mid) < zenith() + 1


def test_gain_of_a_card_with_a_quarter_of_the_area(tmp_path):
    # Level 1 = the same horizontal card at half the side: every viewer sees a quarter of
    # the sunlit (or translucent) area, so level 0's seen sun light over level 1's is 4 for
    # every sun above the horizon, shadowed or not (nothing shadows a lone card); level 0
    # against itself is 1.
    big, small = cards((0.0, 1.0)), cards((0.0, 0.5))
    g = sun.sun_gain_table(big, small, tmp_path)
    assert g.shape == (2, sun.SUN_GRID**2)
    up = sun.sun_directions()[:, 1] > 0.3
    np.testing.assert_allclose(g[:, up], 4.0, rtol=0.04)
    np.testing.assert_array_equal(sun.sun_gain_table(big, big, tmp_path), 1.0)
    # cached: the second call reads the file
    assert list((tmp_path / "lod").glob("sun_gain_*.npz"))
    np.testing.assert_array_equal(sun.sun_gain_table(big, small, tmp_path), g)


def test_gain_of_a_missing_shadow(tmp_path):
    # Level 0: a roof over a card of the same size; level 1: the roof alone. Under a zenith
    # sun the lower card lies in the roof's shadow, so what the viewers see lit is the same at
    # both levels (shadowed gain 1); unshadowed, level 0 also shows the card's lit top between
    # the two (gain > 1), and a low sun reaches under the roof (shadowed gain > 1 there).
    lv0, lv1 = cards((0.0, 1.0), (0.6, 1.0)), cards((0.6, 1.0))
    g = sun.sun_gain_table(lv0, lv1, tmp_path)
    z = zenith()
    assert abs(g[0, z] - 1.0) < 0.02, g[:, z]
    assert g[1, z] > 1.1, g[:, z]
    low = int(np.argmin(np.where(sun.sun_directions()[:, 1] > 0.2, sun.sun_directions()[:, 1], 9)))
    assert g[0, low] > 1.05, g[:, low]


def test_texel_visibility_under_a_roof():
    # A roof over a card: from the zenith view every covered texel sees the roof, lit by a
    # zenith sun; from a slanted view some texels see the card under it, in the roof's shadow.
    model = cards((0.0, 1.0), (0.5, 1.2))
    from lumifolia.lod.impostor import bounding_sphere, frame_bases

    c, r = bounding_sphere(model)
    grid, res = 5, 16
    vis, cover = sun.texel_sun_visibility(model, c, r, grid, res, return_cover=True)
    assert vis.shape == (sun.SUN_GRID**2, grid * res, grid * res)
    assert cover.shape == (grid * res, grid * res)
    z = zenith()
    f = frame_bases(grid)[0]
    top = int(np.argmax(f[:, 1]))
    i, j = top % grid, top // grid
    tile = np.s_[j * res : (j + 1) * res, i * res : (i + 1) * res]
    seen = cover[tile] > 0
    assert seen.mean() > 0.3
    assert (vis[z][tile][seen] > 0.95).all()
    # a view 45 degrees up: part of its texels see the lower card, shadowed at noon
    # (measured: 16 of 86 texels more than half covered below 0.05, 70 above 0.95)
    slanted = int(np.argmin(np.abs(f[:, 1] - np.sqrt(0.5))))
    i, j = slanted % grid, slanted // grid
    tile = np.s_[j * res : (j + 1) * res, i * res : (i + 1) * res]
    v = vis[z][tile][cover[tile] > 0.5]
    assert 0.08 < (v < 0.05).mean() < 0.4, np.round(v, 2)
    assert (v > 0.95).mean() > 0.5
    # texels that see nothing read 1 (never drawn; bilinear taps at silhouettes stay lit)
    assert (vis[:, cover == 0] == 1).all()
