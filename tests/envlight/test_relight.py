"""Relightable environments: the linear operator from sky SH (+ sun irradiance) to every
instance's and every cluster's environment reproduces freshly baked ones."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia.envlight.cluster import cluster_environments
from lumifolia.envlight.interpolate import interpolation_weights
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.prepare import choose_mode, scene_proxies
from lumifolia.envlight.relight import cluster_operator, instance_operator, relight_instances
from lumifolia.sky import load_skylight

ORDER, DIRS = 3, 48


def _fresh(scene, sky_sh, sun, clamp=True):
    s = replace(scene, sky=replace(scene.sky, sh=np.asarray(sky_sh, np.float32), sun=sun))
    return local_environments_flat(
        s, scene_proxies(s), ORDER, DIRS, choose_mode(s), progress=False, clamp=clamp
    ).astype(np.float64)


@pytest.fixture(scope="module")
def setup(shared_data):
    """A 4×3 stand of leaf balls (rows of different crowding) under a captured sky + sun."""
    sky = load_skylight(
        shared_data / "skies" / "kloofendal_48d_partly_cloudy_puresky_1k.hdr", sh_order=ORDER
    )
    assert sky.sun is not None
    xz = np.stack(np.meshgrid(np.arange(4) * 2.5, np.arange(3) * 4.0), -1).reshape(-1, 2)
    s = flat_scene(xz, leaf_ball(n_leaves=150), size=60.0, spacing=3.0, order=ORDER)
    s = replace(s, sky=sky)
    return s, instance_operator(s, ORDER, DIRS)


@pytest.mark.parametrize("j", [0, 2, 3, 6])
def test_one_basis_function_sky(setup, j):
    scene, op = setup
    basis = np.zeros((ORDER**2, 3))
    basis[j] = 1.0
    # the constant sky's irradiance is positive everywhere: the default (clamped) bake; the
    # others ring negative on some normals, so the fresh bake is the unclamped, linear one
    fresh = _fresh(scene, basis, None, clamp=(j == 0))
    relit = op.apply(basis)
    assert np.abs(fresh).max() > 1e-3  # the basis sky does light the plants
    np.testing.assert_allclose(relit, fresh, rtol=1e-4, atol=1e-5 * np.abs(fresh).max())


def test_a_new_real_sky_and_sun(setup, shared_data):
    """Relit under another captured sky (its SH and sun irradiance, the baked sun direction)
    = a fresh, clamped bake under that sky: exact, since a real sky's irradiance is ≥ 0."""
    scene, op = setup
    other = load_skylight(shared_data / "skies" / "noon_grass_1k.hdr", sh_order=ORDER)
    sun = replace(scene.sky.sun, irradiance=other.sun.irradiance)
    fresh = _fresh(scene, other.sh, sun)
    relit = op.apply(other.sh, other.sun.irradiance)
    np.testing.assert_allclose(relit, fresh, rtol=1e-4, atol=1e-5 * np.abs(fresh).max())
    # and it differs from the baked sky's environments (the test can fail)
    baked = _fresh(scene, scene.sky.sh, scene.sky.sun)
    assert np.abs(baked - fresh).max() > 0.05 * np.abs(fresh).max()


def test_cluster_operator_and_interpolation(setup, shared_data):
    scene, op = setup
    pos = scene.species[0].positions.astype(np.float64)
    baked = _fresh(scene, scene.sky.sh, scene.sky.sun)
    cl = cluster_environments(
        pos, baked.astype(np.float32), 0.01, high_band_factor=2.0, low_order=2
    )
    assert 1 < cl.n_clusters < len(pos) and cl.high is not None
    cop = cluster_operator(op, cl)
    # the operator reproduces the baked maps themselves
    np.testing.assert_allclose(
        cop.apply(scene.sky.sh, scene.sky.sun.irradiance), cl.maps, rtol=1e-4, atol=1e-5
    )
    other = load_skylight(shared_data / "skies" / "quarry_01_1k.hdr", sh_order=ORDER)
    sun = replace(scene.sky.sun, irradiance=other.sun.irradiance)
    fresh = _fresh(scene, other.sh, sun)
    # a new sky's cluster maps: the member means, low bands by fine, high by coarse clusters
    lo = cl.low_order**2
    want = np.stack([fresh[cl.labels == c].mean(0) for c in range(cl.n_clusters)])
    want_hi = np.stack([fresh[cl.high.labels == c].mean(0) for c in range(cl.high.n_clusters)])
    want[:, lo:] = want_hi[cl.high_of_cluster, lo:]
    maps = cop.apply(other.sh, other.sun.irradiance)
    np.testing.assert_allclose(maps, want, rtol=1e-4, atol=1e-5 * np.abs(want).max())
    idx, w = interpolation_weights(cl, pos, labels=cl.labels)
    relit = relight_instances(cop, idx, w, other.sh, other.sun.irradiance)
    np.testing.assert_allclose(
        relit, np.einsum("pk,pkac->pac", w, want[idx]), rtol=1e-4, atol=1e-5 * np.abs(want).max()
    )
    # per cluster: n⁴·3 floats instead of per instance
    assert cop.nbytes() < op.nbytes()
