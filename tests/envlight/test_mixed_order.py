"""The mixed-order cluster store: bands l ≤ 2 per cluster, bands 3–4 from a coarser clustering."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import ring_stand
from lumifolia.envlight.cluster import cluster_environments
from lumifolia.envlight.interpolate import interpolate_environments
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error


@pytest.fixture(scope="module")
def stand():
    """A clearing surrounded by a ring-shaped stand: environments vary with position."""
    return ring_stand(5, 30.0, 28, 12)


def test_mixed_store_is_nested_and_counts_what_it_keeps(stand):
    pos, env = stand
    th = 0.03
    cl = cluster_environments(pos, env, th, feature_weight=100.0, high_band_factor=2.0)
    single = cluster_environments(pos, env, th, feature_weight=100.0)
    coarse = cluster_environments(pos, env, 2 * th, feature_weight=100.0)
    assert cl.high is not None and cl.low_order == 3
    # the fine partition is the single-order one; the high bands' partition is the coarse one
    assert np.array_equal(cl.labels, single.labels)
    assert np.array_equal(cl.high.labels, coarse.labels)
    assert 1 < cl.high.n_clusters < cl.n_clusters
    # nested: every member of a fine cluster lies in the one coarse cluster of the table
    assert np.array_equal(cl.high_of_cluster[cl.labels], cl.high.labels)
    # low bands are the fine cluster's mean, high bands the coarse cluster's mean
    np.testing.assert_allclose(cl.maps[:, :9], single.maps[:, :9], rtol=0, atol=1e-7)
    np.testing.assert_allclose(
        cl.maps[:, 9:], coarse.maps[cl.high_of_cluster, 9:], rtol=0, atol=1e-7
    )
    # storage: 9 of 25 coefficients per fine cluster + 16 per coarse one, centroids + radii of
    # both, a uint16 index per instance and a uint16 table fine → coarse
    c, h, n = cl.n_clusters, cl.high.n_clusters, len(pos)
    expect = c * (9 * 12 + 16 + 2) + h * (16 * 12 + 16) + n * 2
    assert cl.storage_bytes() == expect < single.storage_bytes()


def test_mixed_store_threshold_zero_exact_and_error_close(stand):
    pos, env = stand
    cl0 = cluster_environments(pos, env, 0.0, feature_weight=100.0, high_band_factor=2.0)
    rec0 = interpolate_environments(cl0, pos, labels=cl0.labels)
    assert np.abs(rec0 - env).max() <= 1e-6 * np.abs(env).max()
    # irradiance hardly depends on bands 3–4: coarser high bands cost < 15 % more error
    fe = irradiance_features(env)
    errs = []
    for hb in (None, 2.0):
        cl = cluster_environments(pos, env, 0.03, feature_weight=100.0, high_band_factor=hb)
        rec = interpolate_environments(cl, pos, labels=cl.labels)
        errs.append(irradiance_rel_error(irradiance_features(rec), fe).mean())
    assert errs[0] > 0.002
    assert errs[1] <= 1.15 * errs[0], errs
