"""The relighting operator built in one ray pass (envlight/operator.py) and kept by the bake
(RelightData): relit environments equal freshly computed ones — for skies that are single
SH basis functions, for captured skies with their sun, and for the analytic open ground."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia import sh
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error
from lumifolia.envlight.prepare import (
    choose_mode,
    prepare_scene_lighting,
    scene_lighting_part,
    scene_proxies,
)
from lumifolia.envlight.relight import cluster_operator, instance_operator
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.envlight.sungrid import MAX_COLUMNS
from lumifolia.scene.loader import uniform_sky
from lumifolia.sky import load_skylight

ORDER, DIRS = 5, 48  # order 5: the mixed-order store (bands 3–4 from coarse clusters) is used
KLOOF = "kloofendal_48d_partly_cloudy_puresky_1k.hdr"


def _fresh(scene, sky_sh, sun, clamp=True):
    s = replace(scene, sky=replace(scene.sky, sh=np.asarray(sky_sh, np.float32), sun=sun))
    return local_environments_flat(
        s, scene_proxies(s), ORDER, DIRS, choose_mode(s), progress=False, clamp=clamp
    ).astype(np.float64)


def _through(fresh, cl, rd):
    """Per-instance environments reduced as the bake does: cluster means (high bands from
    the coarse clusters), then the bake's interpolation weights."""
    want = np.stack([fresh[cl.labels == c].mean(0) for c in range(cl.n_clusters)])
    if cl.high is not None:
        lo = cl.low_order**2
        hi = np.stack([fresh[cl.high.labels == c].mean(0) for c in range(cl.high.n_clusters)])
        want[:, lo:] = hi[cl.high_of_cluster, lo:]
    return want, np.einsum("pk,pkac->pac", rd.weights, want[rd.index])


def _irr_err(a, b):
    return irradiance_rel_error(irradiance_features(a), irradiance_features(b))


@pytest.fixture(scope="module")
def stand(shared_data, tmp_path_factory):
    """A 4×3 stand of leaf balls under a captured sky whose sun is moved to a stored sun
    direction (ring 2, azimuth 1), relit data with exact sun grids and every member."""
    sky = load_skylight(shared_data / "skies" / KLOOF, sh_order=ORDER)
    sd = SunDirections()
    sun = replace(sky.sun, direction=sd.directions()[2 * sd.n_azimuth + 1].astype(np.float32))
    xz = np.stack(np.meshgrid(np.arange(4) * 2.5, np.arange(3) * 4.0), -1).reshape(-1, 2)
    s = flat_scene(xz, leaf_ball(n_leaves=150), size=60.0, spacing=3.0, order=ORDER)
    s = replace(s, sky=replace(sky, sun=sun))
    cache = tmp_path_factory.mktemp("relight")
    part = scene_lighting_part(
        s,
        ORDER,
        threshold=0.05,
        n_dirs=DIRS,
        cache_dir=cache,
        progress=False,
        relight_members=100,
        grid_columns=MAX_COLUMNS,
    )
    r = prepare_scene_lighting(
        s, ORDER, threshold=0.05, n_dirs=DIRS, cache_dir=cache, progress=False, relightable=True
    )
    return s, part, r.clustering, cache


def test_operator_reproduces_the_bake(stand):
    scene, part, cl, _ = stand
    rd = part.relight
    assert 1 < cl.n_clusters < 12 and cl.high is not None  # mixed-order store in play
    assert rd.stats["representatives"] == 12  # every member (clusters ≤ 100)
    baked = np.concatenate(list(part.env_sh.values()))
    relit = rd.environments_flat(scene.sky)
    np.testing.assert_allclose(relit, baked, rtol=1e-4, atol=1e-5 * np.abs(baked).max())


@pytest.mark.parametrize("j", [0, 1, 2, 3, 6, 8])
def test_single_basis_function_sky(stand, j):
    """Sky = Y_j (no sun): relit instance environments = fresh ones through the bake's
    clusters. Exact: the fresh run is the unclamped (linear) one for j > 0, whose band-
    limited irradiance rings below zero somewhere (the constant sky needs no clamp)."""
    scene, part, cl, _ = stand
    rd = part.relight
    basis = np.zeros((ORDER**2, 3))
    basis[j] = 1.0
    fresh = _fresh(scene, basis, None, clamp=(j == 0))
    want_maps, want = _through(fresh, cl, rd)
    assert np.abs(fresh).max() > 1e-3
    np.testing.assert_allclose(
        rd.cluster_maps(basis), want_maps, rtol=1e-4, atol=1e-5 * np.abs(want).max()
    )
    relit = rd.environments(replace(scene.sky, sh=basis.astype(np.float32), sun=None))["ball"]
    np.testing.assert_allclose(relit, want, rtol=1e-4, atol=1e-5 * np.abs(want).max())


def test_equals_the_reference_operator(stand):
    """The one-pass operator = the n²+1-run reference operator (envlight/relight.py) reduced
    into the same clusters, sky part and sun part."""
    scene, part, cl, _ = stand
    ref = cluster_operator(instance_operator(scene, ORDER, DIRS), cl)
    rd = part.relight
    q = 2 * rd.sun_directions.n_azimuth + 1
    for j in range(ORDER**2):
        basis = np.zeros((ORDER**2, 3))
        basis[j] = 1.0
        np.testing.assert_allclose(rd.cluster_maps(basis), ref.apply(basis), rtol=1e-4, atol=1e-6)
    sun_lo = rd.sun_lo[:, q]
    np.testing.assert_allclose(sun_lo, ref.sun[:, : sun_lo.shape[1]], rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("name", ["noon_grass_1k.hdr", "quarry_01_1k.hdr"])
def test_new_captured_sky_at_a_stored_sun_direction(stand, shared_data, name):
    """Another captured sky (its SH and sun irradiance; the sun at a stored direction) =
    a fresh, clamped run under it, through the bake's clusters; and it is another light."""
    scene, part, cl, _ = stand
    other = load_skylight(shared_data / "skies" / name, sh_order=ORDER)
    sun = replace(scene.sky.sun, irradiance=other.sun.irradiance)
    fresh = _fresh(scene, other.sh, sun)
    _, want = _through(fresh, cl, part.relight)
    relit = part.relight.environments_flat(replace(other, sun=sun))
    np.testing.assert_allclose(relit, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
    baked = np.concatenate(list(part.env_sh.values()))
    assert np.abs(baked - relit).max() > 0.05 * np.abs(relit).max()


@pytest.mark.parametrize("elev,azim", [(30.0, 75.0), (10.0, 200.0), (62.0, 330.0)])
def test_sun_between_stored_directions(stand, shared_data, elev, azim):
    """A sun between the stored directions: the blend of its neighbours against a fresh run
    with a sun grid for exactly that direction — within 1 % mean, 3 % max irradiance here
    (docs/relight.md measures the shipped scenes)."""
    scene, part, cl, _ = stand
    e, a = np.radians(elev), np.radians(azim)
    d = np.array([np.cos(e) * np.cos(a), np.sin(e), np.cos(e) * np.sin(a)], np.float32)
    sun = replace(scene.sky.sun, direction=d)
    fresh = _fresh(scene, scene.sky.sh, sun)
    _, want = _through(fresh, cl, part.relight)
    relit = part.relight.environments_flat(replace(scene.sky, sun=sun))
    err = _irr_err(relit, want)
    assert err.mean() < 0.01 and err.max() < 0.03, (err.mean(), err.max())
    # the sun's bounce matters here: without it the error is far larger
    no_sun = part.relight.environments_flat(replace(scene.sky, sun=None))
    assert _irr_err(no_sun, want).mean() > 3 * err.mean()


def test_sun_weights():
    sd = SunDirections()
    dirs = sd.directions()
    assert len(dirs) == sd.count == 57
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    for i, d in enumerate(dirs):  # a stored direction is its own blend
        w = sd.weights(d)
        assert w[i] == pytest.approx(1.0) and w.sum() == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        v = rng.standard_normal(3)
        v[1] = abs(v[1]) + 0.2
        w = sd.weights(v)
        assert (w >= 0).all() and np.count_nonzero(w) <= 4 and w.sum() == pytest.approx(1.0)
        # the blend's mean direction lies near the sun (within the ring spacing)
        m = w @ dirs
        cosang = m @ v / np.linalg.norm(m) / np.linalg.norm(v)
        assert cosang > np.cos(np.radians(32))
    low = sd.weights([1.0, np.sin(np.radians(2.0)), 0.0])
    assert low.sum() == pytest.approx(np.sin(np.radians(2)) / np.sin(np.radians(3)), rel=1e-3)
    assert sd.weights([0.0, -0.1, 1.0]).sum() == 0.0


def test_constant_sky_is_the_open_ground_case(shared_data, tmp_path):
    """Plants far apart on open flat ground (albedo ρ), baked under a captured sky with its
    sun, relit to a constant sky L without sun: the upper hemisphere sees L, the lower the
    ground's ρL, so the irradiance is πL facing up, πρL facing down and π(1 + ρ)L/2 facing
    sideways (analytic); and equal to a fresh run under that sky."""
    rho, L = 0.3, 2.0
    sky = load_skylight(shared_data / "skies" / KLOOF, sh_order=5)
    xz = np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 40.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=400.0, spacing=20.0, ground_albedo=rho)
    s = replace(s, sky=sky)
    part = scene_lighting_part(s, 5, n_dirs=256, cache_dir=tmp_path, progress=False)
    const = uniform_sky(L, 5)
    relit = part.relight.environments_flat(const)
    irr = irradiance_features(relit)  # luminance weights sum to 1: a grey sky stays L
    want = np.pi * L * np.array([(1 + rho) / 2] * 2 + [1.0, rho] + [(1 + rho) / 2] * 2)
    np.testing.assert_allclose(irr, np.broadcast_to(want, irr.shape), rtol=0.03)
    fresh = local_environments_flat(
        replace(s, sky=const), scene_proxies(s), 5, 256, choose_mode(s), progress=False
    )
    np.testing.assert_allclose(relit, fresh, rtol=1e-4, atol=1e-4 * L)
    # the SH of the analytic environment (hemisphere step): relit matches it band by band
    dirs = np.random.default_rng(1).standard_normal((200_000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    f = np.where(dirs[:, 1] > 0, L, rho * L)
    step = sh.eval_basis(dirs, 5).T @ f * (4 * np.pi / len(dirs))
    assert np.abs(relit[:, :, 1] - step).max() < 0.06 * L


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _missing_field(path):
    key = np.load(path)["hash"]
    with open(path, "wb") as f:
        np.savez(f, hash=key)


@pytest.mark.parametrize("damage", [_truncate, _missing_field])
def test_damaged_operator_cache_heals(tmp_path, caplog, damage):
    xz = np.stack(np.meshgrid(np.arange(3) * 3.0, np.arange(2) * 3.0), -1).reshape(-1, 2)
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=30.0, spacing=3.0, order=3)
    kw = dict(n_dirs=32, cache_dir=tmp_path, progress=False)
    first = scene_lighting_part(s, 3, **kw)
    assert not first.cached and first.relight is not None
    (path,) = tmp_path.glob("relight-*.npz")
    again = scene_lighting_part(s, 3, **kw)
    assert again.cached and np.array_equal(again.relight.sky_lo, first.relight.sky_lo)
    damage(path)
    with caplog.at_level(logging.WARNING, logger="lumifolia.cache"):
        healed = scene_lighting_part(s, 3, **kw)
    assert any("relight" in r.getMessage() for r in caplog.records)
    assert path.is_file()  # rewritten
    sky = uniform_sky(1.5, 3)
    np.testing.assert_array_equal(
        healed.relight.environments_flat(sky), first.relight.environments_flat(sky)
    )
    assert scene_lighting_part(s, 3, **kw).cached


def test_operator_cache_ignores_the_sky(tmp_path):
    """The operator's file is keyed by geometry and clustering, not the sky: a bake under a
    brighter copy of the sky (same clusters) finds it."""
    xz = np.stack(np.meshgrid(np.arange(3) * 3.0, np.arange(2) * 3.0), -1).reshape(-1, 2)
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=30.0, spacing=3.0, order=3)
    kw = dict(n_dirs=32, cache_dir=tmp_path, progress=False)
    a = scene_lighting_part(s, 3, **kw)
    b = scene_lighting_part(replace(s, sky=uniform_sky(3.0, 3)), 3, **kw)
    assert not b.cached  # the lighting itself is recomputed for the new sky
    assert len(list(tmp_path.glob("relight-*.npz"))) == 1
    assert a.files[-1] == b.files[-1]


def test_operator_refuses_bad_members_and_too_little_memory(monkeypatch, tmp_path):
    from lumifolia.errors import LumifoliaError

    xz = np.array([[0.0, 0.0], [3.0, 0.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=30), size=20.0, spacing=4.0, order=3)
    kw = dict(n_dirs=16, cache_dir=tmp_path, progress=False)
    with pytest.raises(LumifoliaError, match="members"):
        scene_lighting_part(s, 3, relight_members=0, **kw)
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "1")
    # a relightable bake refuses at its first big step (the clustering signature)
    fresh = tmp_path / "fresh"
    with pytest.raises(LumifoliaError, match="clustering signature"):
        scene_lighting_part(s, 3, **{**kw, "cache_dir": fresh})
    assert not list(fresh.glob("signature-*.npz"))  # nothing half-written
    # and the operator pass refuses on its own (a clustering made elsewhere)
    monkeypatch.delenv("LUMIFOLIA_MAX_MEMORY_MB")
    r = prepare_scene_lighting(s, 3, n_dirs=16, cache_dir=tmp_path, progress=False)
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "1")
    from lumifolia.envlight.geometry import OcclusionScene
    from lumifolia.envlight.operator import cluster_operator_pass

    with pytest.raises(LumifoliaError, match="relight operator"):
        cluster_operator_pass(OcclusionScene(s, scene_proxies(s), "full"), s, r.clustering, 3, 16)
    assert not list(tmp_path.glob("relight-*.npz"))


def _direction(elev, azim):
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.sin(e), np.cos(e) * np.sin(a)])


def test_sun_weights_along_a_stored_path():
    """A day's sun path stored after the rings: a sun on a sample takes that sample alone, a
    sun between two samples their blend (its direction within a hundredth of a degree of
    the sun's), a sun off every path the rings' blend; the path survives the cache file."""
    sd = SunDirections.along_day("2026-06-21", 49.41, 8.69, 20.0, "+02:00")
    (path,) = sd.paths
    assert sd.n_grid == 57 and sd.count == 57 + len(path) and 40 < len(path) < 52
    dirs = sd.directions()
    assert (dirs[57:, 1] > 0).all()
    for i in (57, 70, sd.count - 1):
        w = sd.weights(dirs[i])
        assert w[i] == pytest.approx(1.0) and w.sum() == pytest.approx(1.0)
    mid = dirs[70] + dirs[71]
    w = sd.weights(mid)
    assert set(np.flatnonzero(w)) == {70, 71} and w.sum() == pytest.approx(1.0)
    m = w @ dirs
    assert np.degrees(np.arccos(m @ mid / np.linalg.norm(m) / np.linalg.norm(mid))) < 0.01
    from lumifolia.sky import mapping

    high = sd.weights(_direction(80.0, 30.0))  # above the top ring: ring 70° and the zenith
    assert high[56] > 0 and high[57:].sum() == 0 and high.sum() == pytest.approx(1.0)
    north = mapping.direction_from_azimuth_elevation(0.0, np.radians(45.0))  # never the sun's
    assert (dirs[57:] @ north).max() < np.cos(np.radians(20))
    w = sd.weights(north)
    assert np.flatnonzero(w).max() < 57 and w.sum() == pytest.approx(1.0)
    # the paths and the basis are kept by RelightData's cache file
    from lumifolia.envlight.relight import RelightData

    rd = RelightData(
        5,
        sd,
        np.zeros((1, 25, 25, 3), np.float32),
        np.zeros((1, 3 * sd.count, 25, 3), np.float32),
        None,
        None,
        None,
        np.zeros((2, 1), np.int32),
        np.ones((2, 1), np.float32),
        (("a", 2),),
        {},
        "vector",
    )
    back = RelightData.from_arrays(rd.to_arrays())
    assert back.sun_directions == sd and back.sun_basis == "vector"


def test_sun_on_a_stored_path_equals_fresh(stand):
    """Directions stored along a path (a day's sun): a sun on a path sample is relit exactly
    (a fresh run with a sun grid for that direction, through the bake's clusters, to 1e-4),
    a sun between two samples 4° apart takes their blend — well within the tolerance the
    rings' blend needs there, and closer than it."""
    from lumifolia.envlight.operator import OperatorOptions
    from lumifolia.envlight.prepare import build_relight, instance_positions

    scene, _, cl, cache = stand
    path = [_direction(33.0, 100.0), _direction(36.0, 108.0), _direction(39.0, 116.0)]
    sd = SunDirections.with_paths([path])
    kw = dict(members=100, grid_columns=MAX_COLUMNS, use_cache=False)
    args = (scene, scene_proxies(scene), cl, instance_positions(scene), ORDER, DIRS)
    args += (choose_mode(scene), 8, cache)
    fine = OperatorOptions(path_grid=(MAX_COLUMNS, 16, MAX_COLUMNS))
    rd, *_ = build_relight(*args, sun_directions=sd, options=fine, **kw)
    rings, *_ = build_relight(*args, **kw)
    assert rd.sun_lo.shape[1] == 57 + 3
    for d, exact in ((path[0], True), (path[2], True), (path[0] + path[1], False)):
        sun = replace(scene.sky.sun, direction=(d / np.linalg.norm(d)).astype(np.float32))
        _, want = _through(_fresh(scene, scene.sky.sh, sun), cl, rd)
        relit = rd.environments_flat(replace(scene.sky, sun=sun))
        by_rings = _irr_err(rings.environments_flat(replace(scene.sky, sun=sun)), want)
        if exact:
            np.testing.assert_allclose(relit, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
        else:
            err = _irr_err(relit, want)
            assert err.mean() < 0.005 and err.max() < 0.01, (err.mean(), err.max())
            assert err.mean() < 0.5 * by_rings.mean()
        assert by_rings.mean() > 0.003  # the rings alone are further off: a real test


def test_sun_basis_vector_applies_the_new_cosine(tmp_path):
    """Open flat ground (albedo ρ) and three plants far apart under a sun alone: storing each
    direction's bounce with the cosine factored out ("vector") gives back the bounce at a
    stored direction (1e-4), and between the rings 50° and 70° the downward irradiance
    ρ E sin(elevation) (less the plant's own shadow) closer than blending the bounces."""
    from lumifolia.envlight.operator import OperatorOptions
    from lumifolia.envlight.prepare import build_relight
    from lumifolia.sky.types import Sun

    rho, e = 0.3, 10.0
    xz = np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 40.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=400.0, spacing=20.0, ground_albedo=rho)

    def sky(d):
        sun = Sun(np.asarray(d, np.float32), np.full(3, e, np.float32), 0.0047, 6.9e-5)
        return replace(uniform_sky(0.0, 5), sun=sun)

    stored = SunDirections().directions()[4 * 8 + 1]
    s = replace(s, sky=sky(stored))
    r = prepare_scene_lighting(s, 5, n_dirs=128, cache_dir=tmp_path, progress=False)
    args = (s, scene_proxies(s), r.clustering, r.positions, 5, 128, r.mode, 8, tmp_path)
    vec, *_ = build_relight(*args, options=OperatorOptions(sun_basis="vector"), use_cache=False)
    bounce, *_ = build_relight(*args, use_cache=False)
    assert vec.sun_lo.shape[1] == 3 * bounce.sun_lo.shape[1]
    a, b = vec.environments_flat(s.sky), bounce.environments_flat(s.sky)
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4 * np.abs(b).max())
    d = _direction(60.0, 20.0)
    fresh = local_environments_flat(
        replace(s, sky=sky(d)), scene_proxies(s), 5, 128, choose_mode(s), progress=False
    )
    down = irradiance_features(fresh.astype(np.float64))[:, 3]
    assert np.allclose(down, rho * e * np.sin(np.radians(60.0)), rtol=0.1)  # own shadow < 10 %
    err_v = _irr_err(vec.environments_flat(sky(d)), fresh)
    err_b = _irr_err(bounce.environments_flat(sky(d)), fresh)
    assert err_v.mean() < 0.75 * err_b.mean(), (err_v.mean(), err_b.mean())


def test_operator_counts_the_paths_grids_before_building(monkeypatch, tmp_path):
    """The memory check covers the sun grids: a day's path with the bake's own grid per
    direction (48 × 250k × 16 nodes, ~0.8 GB) is refused up front under a limit the rings
    alone pass."""
    from lumifolia.envlight.geometry import OcclusionScene
    from lumifolia.envlight.operator import cluster_operator_pass
    from lumifolia.errors import LumifoliaError

    xz = np.array([[0.0, 0.0], [3.0, 0.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=30), size=20.0, spacing=4.0, order=3)
    r = prepare_scene_lighting(s, 3, n_dirs=16, cache_dir=tmp_path, progress=False)
    occ = OcclusionScene(s, scene_proxies(s), choose_mode(s))
    day = SunDirections.along_day("2026-06-21", 49.41, 8.69, 20.0, "+02:00")
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "500")
    out = cluster_operator_pass(occ, s, r.clustering, 3, 16, threads=2)
    assert out["stats"]["sun_directions"] == 57
    with pytest.raises(LumifoliaError, match="relight operator"):
        cluster_operator_pass(
            occ,
            s,
            r.clustering,
            3,
            16,
            threads=2,
            sun_directions=day,
            path_grid=(MAX_COLUMNS, 16, MAX_COLUMNS),
        )


def test_crown_shadow_rays_close_to_the_grid(stand):
    """crown_rays: crown hits trace one shadow ray per stored direction instead of the 3-D
    grid (measured worse on the meadow, docs/relight.md; kept to reproduce that). At a
    stored direction it stays within 1 % mean / 2 % max of the fresh run, whose crown hits
    read the bake's fine grid, and it traced rays for every direction."""
    from lumifolia.envlight.operator import OperatorOptions
    from lumifolia.envlight.prepare import build_relight, instance_positions

    scene, part, cl, cache = stand
    args = (scene, scene_proxies(scene), cl, instance_positions(scene), ORDER, DIRS)
    args += (choose_mode(scene), 8, cache)
    rd, *_ = build_relight(
        *args, members=100, use_cache=False, options=OperatorOptions(crown_rays=True)
    )
    rays = rd.stats["crown_shadow_rays"]
    assert rays > 0 and rays % 57 == 0
    _, want = _through(_fresh(scene, scene.sky.sh, scene.sky.sun), cl, rd)
    err = _irr_err(rd.environments_flat(scene.sky), want)
    assert err.mean() < 0.01 and err.max() < 0.02, (err.mean(), err.max())
