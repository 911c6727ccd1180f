"""relight(baked, sky): the bake under another sky through its operator — equal to a fresh
bake's environments where the clustering is shared, the input BakedScene and its Scene
untouched, the slow re-run only without the operator."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from bake.scenes import TINY, snapshot, stand_scene, two_species_scene
from lumifolia.bake import bake
from lumifolia.bake.parts import ENV_DIRECTIONS
from lumifolia.bake.relight import relight
from lumifolia.envlight import compute_local_environments
from lumifolia.envlight.metrics import irradiance_features, irradiance_rel_error
from lumifolia.envlight.relight import RelightData
from lumifolia.scene.loader import uniform_sky
from lumifolia.sky import load_skylight

SETTINGS = replace(TINY, lod=False, relight=True)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    root = tmp_path_factory.mktemp("relight_bake")
    scene = two_species_scene()
    return bake(scene, SETTINGS, cache_dir=root), root


@pytest.fixture(scope="module")
def baked_sunny(tmp_path_factory, shared_data):
    """The same scene baked under a captured sky with its sun (clusters that tell sunlit
    from shaded plants apart)."""
    root = tmp_path_factory.mktemp("relight_bake_sunny")
    sky = load_skylight(
        shared_data / "skies" / "kloofendal_48d_partly_cloudy_puresky_1k.hdr", sh_order=3
    )
    return bake(replace(two_species_scene(), sky=sky), SETTINGS, cache_dir=root), root


@pytest.fixture(scope="module")
def stand_sunny(tmp_path_factory, shared_data):
    """42 plants (a 6 × 6 stand and grass) baked relightable under kloofendal, every member
    representing its cluster (so the operator is exact at a stored sun direction)."""
    root = tmp_path_factory.mktemp("relight_stand")
    sky = load_skylight(
        shared_data / "skies" / "kloofendal_48d_partly_cloudy_puresky_1k.hdr", sh_order=3
    )
    settings = replace(SETTINGS, relight_members=64)
    return bake(replace(stand_scene(), sky=sky), settings, cache_dir=root), root


def _env_snapshot(b):
    return {k: np.array(v) for k, v in b.env_sh.items()}


def test_bake_keeps_the_operator(baked):
    b, _ = baked
    assert isinstance(b.relight, RelightData)
    assert b.relight.species == tuple((ps.name, ps.count) for ps in b.scene.species)
    # under the baked sky the operator gives back the baked environments
    again = relight(b, b.scene.sky)
    for name, env in b.env_sh.items():
        np.testing.assert_allclose(again.env_sh[name], env, rtol=1e-4, atol=1e-5)
    assert "relight" in b.report["lighting"]


def test_relight_leaves_the_input_alone(baked, shared_data):
    b, _ = baked
    scene_before, env_before, sky_before = snapshot(b.scene), _env_snapshot(b), b.scene.sky
    sky = load_skylight(shared_data / "skies" / "noon_grass_1k.hdr", sh_order=3)
    out = relight(b, sky)
    after = snapshot(b.scene)
    assert after.keys() == scene_before.keys()
    for k in after:
        assert np.array_equal(after[k], scene_before[k]), k
    assert b.scene.sky is sky_before
    for k, v in _env_snapshot(b).items():
        assert np.array_equal(v, env_before[k]), k
    # the result: new sky and environments, everything else shared
    assert out is not b and out.scene is not b.scene and out.scene.sky is sky
    assert out.species is b.species and out.terrain_transfer is b.terrain_transfer
    assert out.relight is b.relight
    changed = max(np.abs(out.env_sh[k] - b.env_sh[k]).max() for k in b.env_sh)
    assert changed > 0.05 * max(np.abs(v).max() for v in out.env_sh.values())


def test_relit_equals_a_fresh_bake(baked, tmp_path):
    """A uniform sky 2.5 × the bake's (and no sun): the fresh bake clusters the same way
    (relative errors ignore scale), so relit and fresh environments agree closely."""
    b, _ = baked
    sky = uniform_sky(2.5, 3)
    t = time.perf_counter()
    out = relight(b, sky)
    t_relight = time.perf_counter() - t
    fresh = bake(replace(b.scene, sky=sky), SETTINGS, cache_dir=tmp_path)
    for name in b.env_sh:
        np.testing.assert_allclose(out.env_sh[name], fresh.env_sh[name], rtol=1e-4, atol=1e-4)
    assert t_relight < 0.5


@pytest.mark.parametrize(
    "name,ring,azimuth", [("noon_grass_1k.hdr", 3, 5), ("quarry_01_1k.hdr", 1, 2)]
)
def test_relightable_bakes_share_clusters_relit_equals_fresh(
    stand_sunny, shared_data, tmp_path, name, ring, azimuth
):
    """Relightable bakes cluster on the sky-independent signature: a fresh bake under
    another captured sky (its sun moved to a stored direction) has the very same clusters
    and interpolation weights as the bake under kloofendal, and relighting that bake to the
    new sky gives the fresh bake's environments to 1e-4 — though the light changed a lot."""
    from lumifolia.envlight.sundirs import SunDirections

    b, _ = stand_sunny
    sky = load_skylight(shared_data / "skies" / name, sh_order=3)
    sd = SunDirections()
    d = sd.directions()[ring * sd.n_azimuth + azimuth].astype(np.float32)
    sky = replace(sky, sun=replace(sky.sun, direction=d))
    fresh = bake(replace(b.scene, sky=sky), b.settings, cache_dir=tmp_path)
    assert fresh.report["lighting"]["clusters"] == b.report["lighting"]["clusters"]
    assert 1 < b.report["lighting"]["clusters"] < 30  # clusters with several members
    assert np.array_equal(fresh.relight.index, b.relight.index)
    assert np.array_equal(fresh.relight.weights, b.relight.weights)
    out = relight(b, sky)
    scale = max(np.abs(v).max() for v in fresh.env_sh.values())
    for k in b.env_sh:
        np.testing.assert_allclose(out.env_sh[k], fresh.env_sh[k], rtol=1e-4, atol=1e-4 * scale)
        assert np.abs(out.env_sh[k] - b.env_sh[k]).max() > 0.05 * scale


def test_bake_with_a_day_path_relights_its_hours_exactly(stand_sunny, shared_data, tmp_path):
    """BakeSettings.relight_suns: a bake that stores a day's sun path (every 20 minutes, 21
    June at Heidelberg) relights that day's 09:00 sun — on the path, between the rings —
    to the fresh bake under it to 1e-4 (same clusters: the signature ignores the paths),
    where the rings' blend alone is further off; the path's directions are in the cache key."""
    from lumifolia.envlight.sundirs import SunDirections
    from lumifolia.sky import physical_skylight

    b, _ = stand_sunny
    day = SunDirections.along_day("2026-06-21", 49.41, 8.69, 20.0, "+02:00")
    settings = replace(b.settings, relight_suns=day.paths)
    pathed = bake(b.scene, settings, cache_dir=tmp_path)
    assert pathed.relight.sun_directions.count == 57 + len(day.paths[0])
    sky = physical_skylight(
        sh_order=3, when="2026-06-21T09:00+02:00", latitude=49.41, longitude=8.69
    )
    w = pathed.relight.sun_directions.weights(sky.sun.direction)
    assert w[:57].sum() == 0 and w.max() == pytest.approx(1.0)  # on a path sample
    fresh = bake(replace(b.scene, sky=sky), b.settings, cache_dir=tmp_path / "fresh")
    assert np.array_equal(fresh.relight.weights, pathed.relight.weights)
    out = relight(pathed, sky)
    rings = relight(b, sky)
    scale = max(np.abs(v).max() for v in fresh.env_sh.values())
    off = 0.0
    for k in b.env_sh:
        np.testing.assert_allclose(out.env_sh[k], fresh.env_sh[k], rtol=1e-4, atol=1e-4 * scale)
        off = max(off, np.abs(rings.env_sh[k] - fresh.env_sh[k]).max() / scale)
    assert off > 1e-3


def _err(a, b):
    return irradiance_rel_error(irradiance_features(a), irradiance_features(b))


@pytest.mark.parametrize("name", ["noon_grass_1k.hdr", "quarry_01_1k.hdr"])
@pytest.mark.parametrize("which", ["baked", "baked_sunny"])
def test_relit_vs_fresh_bake_for_a_captured_sky(request, shared_data, tmp_path, name, which):
    """Another captured sky with its sun (85° and 10° high), from a bake under a uniform sky
    and from one under a captured sky (48°). The fresh bake re-clusters under the new sky,
    and with seven plants in two to four clusters the clusterings' own errors (2–3 % here)
    dominate: relit is within 5 % mean, 10 % max of the fresh bake's per-instance
    environments, and explains ≥ 90 % of the change from the baked ones. (The relight's own
    error, same clusters, is tested to ≤ 1 % in tests/envlight; the shipped scenes are
    measured in docs/relight.md.)"""
    b, _ = request.getfixturevalue(which)
    sky = load_skylight(shared_data / "skies" / name, sh_order=3)
    out = relight(b, sky)
    s2 = replace(b.scene, sky=sky)
    bake(s2, SETTINGS, cache_dir=tmp_path)
    exact, *_ = compute_local_environments(
        s2, 3, n_dirs=ENV_DIRECTIONS, cache_dir=tmp_path / "envlight", progress=False
    )
    flat = lambda x: np.concatenate([x.env_sh[k] for k in b.env_sh])  # noqa: E731
    ours = _err(flat(out), exact)
    before = _err(flat(b), exact)
    assert ours.mean() <= 0.05 and ours.max() <= 0.10, (ours.mean(), ours.max())
    assert ours.mean() <= 0.1 * before.mean(), (ours.mean(), before.mean())


def test_without_the_operator_relight_reruns_the_lighting(baked, shared_data, tmp_path):
    """No operator (an older bake, or relight=False): the lighting part runs again — the
    same environments as a fresh bake under that sky."""
    b, root = baked
    sky = load_skylight(shared_data / "skies" / "noon_grass_1k.hdr", sh_order=3)
    slow = relight(replace(b, relight=None), sky, cache_dir=root)
    assert slow.relight is None
    fresh = bake(replace(b.scene, sky=sky), SETTINGS, cache_dir=tmp_path)
    for name in b.env_sh:
        np.testing.assert_allclose(slow.env_sh[name], fresh.env_sh[name], rtol=1e-5, atol=1e-6)
    assert max(np.abs(slow.env_sh[k] - b.env_sh[k]).max() for k in b.env_sh) > 0.01


def test_bake_without_relight_keeps_none(tmp_path):
    b = bake(two_species_scene(), replace(SETTINGS, relight=False), cache_dir=tmp_path)
    assert b.relight is None and b.env_sh is not None
    assert not list((tmp_path / "envlight").glob("relight-*.npz"))


def test_bake_relight_for_an_outside_clustering(baked, tmp_path):
    """parts.bake_relight (for the tiled engine's merged clustering) builds the same operator
    as the untiled lighting part, from the clustering alone."""
    from lumifolia.bake.parts import bake_relight
    from lumifolia.envlight.prepare import prepare_scene_lighting

    b, root = baked
    cl = prepare_scene_lighting(
        b.scene,
        3,
        n_dirs=ENV_DIRECTIONS,
        cache_dir=root / "envlight",
        progress=False,
        relightable=True,
    ).clustering
    rd = bake_relight(b.scene, SETTINGS, tmp_path, cl)
    assert list(tmp_path.glob("relight-*.npz"))  # computed here, not taken from the bake's
    for a in ("sky_lo", "sun_lo", "index", "weights"):
        np.testing.assert_allclose(getattr(rd, a), getattr(b.relight, a), rtol=1e-6, atol=1e-7)
    assert bake_relight(b.scene, replace(SETTINGS, relight=False), tmp_path, cl) is None
