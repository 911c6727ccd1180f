"""Clustering by iterated partitioning and interpolation from cluster maps."""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import ring_stand
from lumifolia.envlight.cluster import cluster_environments
from lumifolia.envlight.interpolate import interpolate_environments, interpolation_weights
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error, sh_rel_error


@pytest.fixture(scope="module")
def stand():
    """A clearing surrounded by a ring-shaped stand: environments vary with position."""
    return ring_stand(3, 40.0, 38, 15)


@pytest.mark.parametrize("feature_weight", [0.0, 100.0])
def test_threshold_zero_reproduces_every_instance(stand, feature_weight):
    pos, env = stand
    cl = cluster_environments(pos, env, 0.0, feature_weight=feature_weight)
    rec = interpolate_environments(cl, pos, labels=cl.labels)
    assert cl.n_clusters == len(pos)
    assert np.abs(rec - env).max() <= 1e-6 * np.abs(env).max()


@pytest.mark.parametrize("criterion, feature_weight", [("max", 0.0), ("max", 100.0), ("mean", 0.0)])
def test_error_falls_monotonically_as_threshold_falls(stand, criterion, feature_weight):
    pos, env = stand
    fe = irradiance_features(env)
    errs, counts = [], []
    for th in [0.4, 0.2, 0.1, 0.05, 0.02, 0.01, 0.0]:
        cl = cluster_environments(pos, env, th, criterion, feature_weight=feature_weight)
        rec = interpolate_environments(cl, pos, labels=cl.labels)
        errs.append(irradiance_rel_error(irradiance_features(rec), fe).mean())
        counts.append(cl.n_clusters)
        if criterion == "max":  # every cluster is within the threshold
            assert cl.errors.max() <= th + 1e-12
    assert all(b <= a + 1e-9 for a, b in zip(errs, errs[1:])), errs
    assert all(b >= a for a, b in zip(counts, counts[1:])), counts
    assert errs[0] > 0.01 and errs[-1] == 0.0 and counts[0] < counts[-1]


def test_interpolation_stays_within_neighbours(stand):
    pos, env = stand
    cl = cluster_environments(pos, env, 0.05, feature_weight=0.0)
    idx, w = interpolation_weights(cl, pos, k=8, labels=cl.labels)
    assert (w >= 0).all() and np.allclose(w.sum(1), 1.0)
    rec = interpolate_environments(cl, pos, k=8, labels=cl.labels)
    maps = cl.maps[idx]  # (P, k+1, n², 3)
    used = w > 0
    lo = np.where(used[..., None, None], maps, np.inf).min(1)
    hi = np.where(used[..., None, None], maps, -np.inf).max(1)
    assert (rec >= lo - 1e-6).all() and (rec <= hi + 1e-6).all()
    # some plants really are blended from several clusters
    assert (used.sum(1) > 1).mean() > 0.1


def test_positional_tree_locates_clusters(stand):
    pos, env = stand
    cl = cluster_environments(pos, env, 0.05, feature_weight=0.0)
    assert np.array_equal(cl.locate(pos), cl.labels)
    # storage: maps + tree, no per-instance index
    assert cl.storage_bytes() < cl.n_clusters * (env[0].size * 4 + 80)  # (2C−1) tree nodes of 28 B


def test_border_plant_not_averaged_with_interior():
    """Interior plants see A, a row of border plants (lit from the side) sees B: the border
    plants' reconstruction must stay B although interior cluster centroids are close by."""
    rng = np.random.default_rng(0)
    xz = rng.uniform(-20, 20, (600, 2))
    pos = np.c_[xz[:, 0], np.zeros(600), xz[:, 1]]
    border = xz[:, 0] > 17.0
    a = np.zeros((25, 3))
    a[0] = 3.0
    b = a.copy()
    b[3] = 1.5  # brighter towards +x
    env = np.where(border[:, None, None], b, a)[..., :] + rng.normal(0, 0.003, (600, 25, 3))
    env = env.astype(np.float32)
    cl = cluster_environments(pos, env, 0.03, feature_weight=0.0)
    rec = interpolate_environments(cl, pos, labels=cl.labels)
    err = irradiance_rel_error(irradiance_features(rec), irradiance_features(env))
    assert err[border].max() < 0.03 and err[~border].max() < 0.03
    assert cl.n_clusters < 60
    assert sh_rel_error(rec, env).mean() < 0.01
