"""The sky-independent clustering signature of relightable bakes (envlight/signature.py):
its analytic open-ground values, the same clusters and weights under any sky (also a
twilight sky without sun), its cache keyed by geometry only, and a damaged entry healing."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from envlight.standins import flat_scene, leaf_ball
from lumifolia.envlight.prepare import (
    interpolation_tables,
    prepare_scene_lighting,
    scene_signature,
)
from lumifolia.envlight.signature import SKY_GRADIENTS, n_groups, signature_directions
from lumifolia.scene.loader import uniform_sky
from lumifolia.sky import load_skylight

KLOOF = "kloofendal_48d_partly_cloudy_puresky_1k.hdr"


def _stand(n=5, step=2.2):
    xz = np.stack(np.meshgrid(np.arange(n) * step, np.arange(n) * step), -1).reshape(-1, 2)
    xz[::3] += 0.7  # not a lattice: neighbours differ
    return flat_scene(xz, leaf_ball(n_leaves=60), size=40.0, spacing=2.0, order=3)


def test_open_ground_signature_is_analytic(tmp_path):
    """Plants 40 m apart on flat ground of albedo ρ: under the constant unit sky (group 0)
    the irradiance is π up, πρ down, π(1 + ρ)/2 sideways; under the zenith-bright sky
    1 + 0.8 d_y (group 1) the ground receives E = π(1 + 0.8·2/3), as does an upward
    normal, and a downward one sees the ground's ρE/π: ρE.
    """
    rho = 0.3
    xz = np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 40.0]])
    s = flat_scene(xz, leaf_ball(n_leaves=60), size=400.0, spacing=20.0, ground_albedo=rho)
    feat, groups, _, cached = scene_signature(s, 256, cache_dir=tmp_path)
    assert not cached and groups == n_groups() == len(SKY_GRADIENTS) + 57
    assert feat.shape == (3, 6 * groups)
    f = feat.reshape(3, groups, 6)
    side = np.pi * (1 + rho) / 2
    np.testing.assert_allclose(
        f[:, 0], np.broadcast_to([side, side, np.pi, np.pi * rho, side, side], (3, 6)), rtol=0.03
    )
    e_up = np.pi * (1 + 0.8 * 2 / 3)
    np.testing.assert_allclose(f[:, 1, 2], e_up, rtol=0.03)
    np.testing.assert_allclose(f[:, 1, 3], rho * e_up, rtol=0.05)
    # a sun adds to the lightings with the dome: every sun group is brighter below than
    # the dome alone would be (ρ·E_sun·sin(elevation) bounced up from lit ground)
    assert (f[:, len(SKY_GRADIENTS) :, 3] > f[:, :1, 3]).all()


def _skies(shared_data):
    kloof = load_skylight(shared_data / "skies" / KLOOF, sh_order=3)
    quarry = load_skylight(shared_data / "skies" / "quarry_01_1k.hdr", sh_order=3)
    return {
        "uniform": uniform_sky(1.0, 3),
        "kloofendal": kloof,
        "quarry": quarry,
        "twilight": replace(kloof, sun=None),
    }


def test_clusters_and_weights_ignore_the_sky(shared_data, tmp_path):
    """A relightable lighting part gives the same labels, cluster centroids and
    interpolation tables under four skies (uniform, two captured, twilight without sun),
    with the signature computed once; a sky-tuned one does not (so the test can fail)."""
    s = _stand()
    runs, tuned = {}, {}
    for name, sky in _skies(shared_data).items():
        sc = replace(s, sky=sky)
        r = prepare_scene_lighting(
            sc, 3, n_dirs=48, cache_dir=tmp_path, progress=False, relightable=True
        )
        runs[name] = (r.clustering, interpolation_tables(r.clustering, r.positions))
        tuned[name] = prepare_scene_lighting(sc, 3, n_dirs=48, cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("signature-*.npz"))) == 1
    cl0, (i0, w0) = runs["uniform"]
    assert 1 < cl0.n_clusters < len(cl0.labels)
    for cl, (i, w) in runs.values():
        assert np.array_equal(cl.labels, cl0.labels)
        assert np.array_equal(cl.centroids, cl0.centroids)
        assert np.array_equal(i, i0) and np.array_equal(w, w0)
    differ = [
        not np.array_equal(t.clustering.labels, tuned["uniform"].clustering.labels)
        for t in tuned.values()
    ]
    assert any(differ)


def test_signature_directions_are_stored_ones():
    """Every stored sun direction (relit suns are blends of them), the zenith last."""
    from lumifolia.envlight.sundirs import SunDirections

    sd = SunDirections()
    idx = signature_directions(sd)
    assert np.array_equal(idx, np.arange(sd.count))


def test_damaged_signature_cache_heals(tmp_path, caplog):
    s = _stand(3)
    first, *_ = scene_signature(s, 32, cache_dir=tmp_path)
    (path,) = tmp_path.glob("signature-*.npz")
    again, _, _, cached = scene_signature(s, 32, cache_dir=tmp_path)
    assert cached and np.array_equal(again, first)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with caplog.at_level(logging.WARNING, logger="lumifolia.cache"):
        healed, _, _, cached = scene_signature(s, 32, cache_dir=tmp_path)
    assert not cached and np.array_equal(healed, first)
    assert any("signature" in r.getMessage() for r in caplog.records)
    assert path.is_file()


def test_tiled_path_helpers(tmp_path):
    """What the tiled lighting calls: per-tile signature rows equal the whole scene's,
    merged clusterings keep the clusters' signatures (also through the npz arrays), and an
    interpolation view carrying them weighs exactly like the merged clustering."""
    from dataclasses import replace as dc_replace

    from lumifolia.envlight.cluster import (
        cluster_environments,
        clustering_from_arrays,
        clustering_to_arrays,
        features_from_view,
        features_view,
        merge_clusterings,
    )
    from lumifolia.envlight.interpolate import interpolation_weights
    from lumifolia.envlight.local import local_environments_flat
    from lumifolia.envlight.prepare import clustering_features, instance_positions, scene_proxies

    s = _stand()
    settings = {"n_dirs": 32, "mode": "proxy", "multi_point": True, "relightable": True}
    assert clustering_features(s, {**settings, "relightable": False}) == {}
    n = s.n_instances
    whole = clustering_features(s, settings, np.arange(n), tmp_path)
    pos = instance_positions(s)
    env = local_environments_flat(s, scene_proxies(s), 3, 32, "proxy", progress=False)
    halves = [np.flatnonzero(pos[:, 0] < 4.0), np.flatnonzero(pos[:, 0] >= 4.0)]
    parts = []
    for m in halves:
        kw = clustering_features(s, settings, m, tmp_path)
        assert np.array_equal(kw["features"], whole["features"][m])
        parts.append(cluster_environments(pos[m], env[m], 0.05, "max", 100.0, **kw))
    merged = merge_clusterings(parts, halves, n)
    assert merged.features.shape == (merged.n_clusters, 6 * n_groups())
    back = clustering_from_arrays(clustering_to_arrays(merged))
    assert np.array_equal(back.features, merged.features) and back.feature_groups == n_groups()
    view = dc_replace(merged, features=None, feature_groups=1)
    view = dc_replace(view, **features_from_view(features_view(merged)))
    i0, w0 = interpolation_weights(merged, pos, labels=merged.labels)
    i1, w1 = interpolation_weights(view, pos, labels=merged.labels)
    assert np.array_equal(i0, i1) and np.array_equal(w0, w1)
    # without the signature the weights are the maps' (another similarity): they differ
    _, w2 = interpolation_weights(dc_replace(merged, features=None), pos, labels=merged.labels)
    assert not np.array_equal(w0, w2)
