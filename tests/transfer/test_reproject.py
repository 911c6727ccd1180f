"""Transfer for a simplified level, taken from level 0 (transfer.reproject)."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bark, leaf, model, quad

from lumifolia.errors import LumifoliaError
from lumifolia.plants import simplify
from lumifolia.transfer import run_transfer
from lumifolia.transfer.measure import crown_means, irradiance_luminance
from lumifolia.transfer.reproject import transfer_for_level
from lumifolia.transfer.types import Transfer


def _linear_transfer(m, order=2, slope=(0.3, -0.2, 0.1)):
    """Transfer whose every coefficient is a linear function of position, side 1 = 2 × side 0."""
    pos = np.concatenate([p.positions for p in m.parts]).astype(np.float64)
    f = 1.0 + pos @ np.asarray(slope)
    n2 = order * order
    sh = np.zeros((pos.shape[0], 2, n2), np.float32)
    sh[:, 0] = f[:, None] * np.arange(1, n2 + 1)
    sh[:, 1] = 2.0 * sh[:, 0]
    ir = np.repeat(0.1 * sh[..., None], 3, axis=3)
    return Transfer(order, sh, ir, m.vertex_offsets())


def test_same_mesh_gives_the_same_transfer():
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=6), quad((0, -1, 0), 1.0, "+y", bark())])
    t = _linear_transfer(m)
    for mm in (False, True):
        out = transfer_for_level(m, t, m, match_mean=mm)
        np.testing.assert_allclose(out.shadowed[:, 0], t.shadowed[:, 0], rtol=1e-6)
        np.testing.assert_allclose(out.interreflected[:49], t.interreflected[:49], rtol=1e-6)
    # Bark (one-sided) keeps side 1 at zero whatever level 0 holds there.
    assert np.all(out.shadowed[49:, 1] == 0.0)


def test_linear_field_on_a_coarser_grid_is_kept_inside():
    fine = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=16)])
    coarse = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=3)])
    t = _linear_transfer(fine)
    out = transfer_for_level(fine, t, coarse, match_mean=False)
    pos = coarse.parts[0].positions.astype(np.float64)
    want = 1.0 + pos @ np.array([0.3, -0.2, 0.1])
    inner = (np.abs(pos[:, 0]) < 0.9) & (np.abs(pos[:, 2]) < 0.9)
    got = out.shadowed[:, 0, 0]
    # Symmetric weights reproduce a linear field exactly up to the grids' misalignment.
    np.testing.assert_allclose(got[inner], want[inner], rtol=0.02)
    # Side 1 stays side 1 (twice side 0) for leaves facing the same way.
    np.testing.assert_allclose(out.shadowed[:, 1], 2.0 * out.shadowed[:, 0], rtol=1e-5)


def test_flipped_leaf_normals_swap_the_sides():
    up = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=4)])
    down = model([quad((0, 0, 0), 1.0, "-y", leaf(), grid=4)])
    t = _linear_transfer(up)
    out = transfer_for_level(up, t, down, match_mean=False)
    # The level-1 vertex faces down: its side 0 is level 0's side 1 (twice as bright).
    np.testing.assert_allclose(out.shadowed[:, 0], 2.0 * out.shadowed[:, 1], rtol=1e-5)


def test_bark_takes_bark_and_leaves_take_leaves():
    # A bark quad and a leaf quad at the same place: each level-1 kind must take its own.
    m0 = model([quad((0, 0, 0), 1.0, "+y", bark(), grid=2), quad((0, 0, 0), 1.0, "+y", leaf())])
    v_b = m0.parts[0].n_vertices
    t = _linear_transfer(m0)
    t.shadowed[:v_b] = 1.0
    t.shadowed[v_b:] = 5.0
    m1 = model([quad((0, 0.01, 0), 1.0, "+y", leaf()), quad((0, 0.01, 0), 1.0, "+y", bark())])
    out = transfer_for_level(m0, t, m1, match_mean=False)
    np.testing.assert_allclose(out.shadowed[:4], 5.0, rtol=1e-6)
    np.testing.assert_allclose(out.shadowed[4:, 0], 1.0, rtol=1e-6)


def test_mismatched_transfer_is_a_user_error():
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=2)])
    t = _linear_transfer(model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=3)]))
    with pytest.raises(LumifoliaError, match="vertices"):
        transfer_for_level(m, t, m)


def test_mean_match_keeps_the_crown_mean_under_any_sky():
    """A level 1 that kept only the bright half of the cards: gathered, its crown is brighter;
    with match_mean its area-weighted mean irradiance equals level 0's for random skies."""
    lo = quad((0, 0, 0), 1.0, "+y", leaf(), grid=1)
    hi = quad((0, 0, 3), 1.0, "+y", leaf(), grid=1)
    m0, m1 = model([lo, hi]), model([quad((0, 0, 3), 1.0, "+y", leaf(), grid=1)])
    t = _linear_transfer(m0, order=3, slope=(0.0, 0.0, 1.0))  # brighter at z = 3
    rng = np.random.default_rng(1)
    for match, want_equal in ((False, False), (True, True)):
        out = transfer_for_level(m0, t, m1, match_mean=match, weights="area")
        for _ in range(3):
            res, sun = rng.normal(size=(9, 3)), np.abs(rng.normal(size=(9, 3)))
            e0 = crown_means(m0, irradiance_luminance(t, res, sun))[0]
            e1 = crown_means(m1, irradiance_luminance(out, res, sun))[0]
            assert np.isclose(e1, e0, rtol=1e-5) == want_equal


def test_real_birch_level1_keeps_level0_crown_irradiance(real_birch, kloofendal):
    """Real Birch, real sky: level 1 (simplify) with reprojected transfer has level 0's crown
    mean (the lod goal is 3 %); without the mean match its kept cards are measurably brighter."""
    res, sun = kloofendal
    kw = dict(order=3, samples=256, bounces=1, use_cache=False, progress=False)
    t0 = run_transfer(real_birch, **kw).transfer
    m1 = simplify(real_birch, 1)
    t1 = transfer_for_level(real_birch, t0, m1, weights="area")
    assert t1.shadowed.shape == (m1.n_vertices, 2, 9)
    e0, b0 = crown_means(real_birch, irradiance_luminance(t0, res, sun))
    e1, b1 = crown_means(m1, irradiance_luminance(t1, res, sun))
    assert e0 > 0 and b0 > 0
    assert abs(e1 / e0 - 1.0) < 0.01 and abs(b1 / b0 - 1.0) < 0.01
    g = transfer_for_level(real_birch, t0, m1, match_mean=False)
    eg = crown_means(m1, irradiance_luminance(g, res, sun))[0]
    assert 1.05 < eg / e0 < 1.3  # docs/prt.md: +12–15 % at order 5 / 1024 directions


def _seen_means(m, e, w):
    """Mean of e (V, 2) weighted by the seen weights w (V,) over the leaves, both sides."""
    two = np.ones(e.shape[0], bool)
    return float((w[two, None] * e[two]).sum() / (2 * w[two].sum()))


def test_seen_match_keeps_what_a_viewer_sees_under_any_sky():
    """Level 0: a lit top card over a dark card hidden under it (seen only from below the
    horizon's 15°); level 1 keeps only the top card but its gather mixes in the dark one. The
    area match lifts it to the whole crown's mean (too dark for what is seen, which is mostly
    the top card); the seen match gives the seen mean of level 0 under random skies."""
    from lumifolia.transfer.seen import bounding_sphere_of, seen_weights

    top = quad((0, 1, 0), 1.0, "+y", leaf(), grid=2)
    low = quad((0, 0.9, 0), 1.0, "+y", leaf(), grid=2)
    m0 = model([top, low])
    m1 = model([quad((0, 0.95, 0), 1.0, "+y", leaf(), grid=1)])
    t = _linear_transfer(m0, order=3, slope=(0.0, 8.0, 0.0))  # y = 1: 9, y = 0.9: 8.2
    c, r = bounding_sphere_of(m0)
    w0 = seen_weights(m0, c, r).sum(1)
    w1 = seen_weights(m1, c, r).sum(1)
    assert w0[: top.n_vertices].sum() > 3 * w0[top.n_vertices :].sum()  # the top card is seen
    rng = np.random.default_rng(3)
    seen = transfer_for_level(m0, t, m1)
    area = transfer_for_level(m0, t, m1, weights="area")
    for _ in range(3):
        res, sun = rng.normal(size=(9, 3)), np.abs(rng.normal(size=(9, 3)))
        e0 = _seen_means(m0, irradiance_luminance(t, res, sun), w0)
        e1 = _seen_means(m1, irradiance_luminance(seen, res, sun), w1)
        ea = _seen_means(m1, irradiance_luminance(area, res, sun), w1)
        assert np.isclose(e1, e0, rtol=1e-5), (e1, e0)
        assert not np.isclose(ea, e0, rtol=1e-3)
    with pytest.raises(LumifoliaError, match="weights"):
        transfer_for_level(m0, t, m1, weights="pixels")
