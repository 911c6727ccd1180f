"""transfer.seen: what a viewer around the plant sees of each vertex, per side."""

from __future__ import annotations

import numpy as np
from meshes import leaf, model, quad

from lumifolia.transfer.seen import RAYS, seen_weights, view_directions


def test_a_card_is_seen_by_its_projected_area_on_the_side_facing_the_view():
    # An opaque square of side 1 facing +y, in a sphere of radius 2: each view's rays over the
    # 4×4 square meet it on |cos θ|/16 of their grid; views from above meet side 0, from below
    # side 1 (y ≥ −15° only). Barycentric weights sum to one ray per hit.
    card = model([quad((0, 0, 0), 0.5, "+y", leaf(), grid=3)])
    w = seen_weights(card, np.zeros(3), 2.0)
    d = view_directions()
    per_view = np.abs(d[:, 1]) / 16.0 * RAYS * RAYS
    np.testing.assert_allclose(w[:, 0].sum(), per_view[d[:, 1] > 0].sum(), rtol=0.02)
    # from below only grazing views (≤ 15°): the card is a strip a few rays tall (measured −6 %)
    np.testing.assert_allclose(w[:, 1].sum(), per_view[d[:, 1] < 0].sum(), rtol=0.1)
    assert w[:, 1].sum() < 0.2 * w[:, 0].sum()  # few views from below the horizon
    # a uniform grid: inner vertices (shared by more faces) are seen more than the corners
    assert w[:, 0].max() > 2 * w[:, 0].min()


def test_a_card_hidden_under_another_is_seen_only_from_the_side():
    top = quad((0, 1, 0), 1.0, "+y", leaf(), grid=1)
    # 0.1 below the 2-wide top card: only views within atan(0.1 / 2) ≈ 3° of the horizon
    # (and from below) see the lower card's top side
    low = quad((0, 0.9, 0), 1.0, "+y", leaf(), grid=1)
    w = seen_weights(model([top, low]), np.array([0.0, 0.95, 0.0]), 1.5)
    n = top.n_vertices
    assert w[:n, 0].sum() > 10 * w[n:, 0].sum()
