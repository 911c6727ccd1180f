"""LOD selection: monotone in distance, continuous across bands, right counts per level."""

from __future__ import annotations

import numpy as np
import pytest

from lumifolia.errors import LumifoliaError
from lumifolia.lod.select import LodSettings, draw_lists, projected_size_px, select_lod


def _line_of_plants(n=4000, d0=1.0, d1=3000.0):
    d = np.geomspace(d0, d1, n)
    centers = np.stack([np.zeros(n), np.full(n, 5.0), -d], axis=1)
    return d, centers, np.full(n, 5.0)


def test_projected_size_matches_pinhole_formula():
    # r = 1, d = 10, fov 90° (tan = 1), H = 1000 → 100 px diameter.
    s = projected_size_px(np.array([[0.0, 0.0, -10.0]]), np.array([1.0]), np.zeros(3), 90.0, 1000)
    assert s[0] == pytest.approx(100.0, rel=1e-6)
    # Eye inside the sphere: clamped to distance = radius, still finite.
    s = projected_size_px(np.zeros((1, 3)), np.array([2.0]), np.zeros(3), 60.0, 500)
    assert np.isfinite(s[0]) and s[0] == pytest.approx(500 / np.tan(np.radians(30)), rel=1e-5)


@pytest.mark.parametrize("band", [0.0, 0.25, 0.4])
def test_lod_is_monotone_in_distance(band):
    d, c, r = _line_of_plants()
    settings = LodSettings(thresholds_px=(400.0, 100.0, 20.0), band=band)
    ch = select_lod(projected_size_px(c, r, np.array([0.0, 5.0, 0.0]), 60.0, 976), settings)
    assert np.all(np.diff(ch.level.astype(int)) >= 0), "level must never get finer farther away"
    assert np.all(np.diff(ch.effective) >= -1e-6), "level + fade must be monotone"
    assert ch.level[0] == 0 and ch.level[-1] == 3
    assert set(np.unique(ch.level)) == {0, 1, 2, 3}
    if band > 0:
        # Continuous: no jump in the effective level between neighbours 0.2 % apart in distance.
        assert np.max(np.diff(ch.effective)) < 0.1
        assert np.all((ch.fade >= 0) & (ch.fade <= 1)) and ch.fade.max() > 0.95
    else:
        assert np.all(ch.fade == 0)


def test_band_edges_and_quality():
    s = LodSettings(thresholds_px=(100.0,), band=0.25)
    sizes = np.array([200.0, 125.01, 100.0, 80.01, 79.0])
    ch = select_lod(sizes, s)
    assert list(ch.level) == [0, 0, 0, 0, 1]
    np.testing.assert_allclose(ch.fade, [0, 0, 0.5, 1.0, 0], atol=2e-3)
    # quality 2 → a plant of 60 px is treated like 120 px: back at level 0.
    ch2 = select_lod(np.array([60.0]), LodSettings(thresholds_px=(100.0,), band=0.0, quality=2.0))
    assert ch2.level[0] == 0


def test_min_px_fades_out_and_drops():
    s = LodSettings(thresholds_px=(100.0,), band=0.2, min_px=2.0)
    ch = select_lod(np.array([50.0, 2.0, 1.0]), s)
    assert list(ch.level) == [1, 1, -1]
    assert ch.fade[1] == pytest.approx(0.5, abs=1e-3)
    lists = draw_lists(ch, s.n_levels)
    assert lists[1].count == 2 and lists[0].count == 0  # the fading plant has no level 2 to go to


def test_draw_lists_pair_complementary_sides():
    s = LodSettings(thresholds_px=(100.0, 20.0), band=0.25)
    sizes = np.array([300.0, 100.0, 50.0, 20.0, 5.0])
    ch = select_lod(sizes, s)
    visible = np.array([True, True, True, True, False])
    lists = draw_lists(ch, s.n_levels, visible)
    assert [dl.count for dl in lists] == [2, 3, 1]
    # The plant at 100 px is in level 0 (side 0) and level 1 (side 1) with the same fade.
    l0 = dict(zip(lists[0].indices.tolist(), zip(lists[0].fade, lists[0].side)))
    l1 = dict(zip(lists[1].indices.tolist(), zip(lists[1].fade, lists[1].side)))
    assert l0[1][1] == 0 and l1[1][1] == 1 and l0[1][0] == pytest.approx(l1[1][0])
    assert 4 not in l1 and 4 not in dict.fromkeys(lists[2].indices.tolist())


def test_bad_settings_are_user_errors():
    with pytest.raises(LumifoliaError):
        LodSettings(thresholds_px=(100.0, 90.0), band=0.25)  # bands overlap
    with pytest.raises(LumifoliaError):
        LodSettings(thresholds_px=(float("nan"),))
    with pytest.raises(LumifoliaError):
        LodSettings(quality=0.0)


def test_selection_is_vectorised_fast():
    # 100k instances must select in well under a frame budget (measured generously).
    import time

    rng = np.random.default_rng(0)
    c = rng.uniform(-1000, 1000, (100_000, 3))
    t = time.perf_counter()
    ch = select_lod(projected_size_px(c, np.full(100_000, 6.0), np.zeros(3), 60, 976))
    lists = draw_lists(ch, 3)
    assert time.perf_counter() - t < 1.0
    assert sum(dl.count for dl in lists) >= 100_000
