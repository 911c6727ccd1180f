"""Poisson-disk placement: minimum spacing, near-maximal packing, slope limit, transforms."""

from __future__ import annotations

import numpy as np

from lumifolia.scene.placement import instance_transforms, min_pairwise_distance, poisson_disk


def test_poisson_min_spacing_and_packing():
    rng = np.random.default_rng(0)
    pts = poisson_disk((0.0, 200.0, -50.0, 50.0), 2.0, rng)
    assert min_pairwise_distance(pts) >= 2.0 - 1e-9
    assert (
        pts[:, 0].min() >= 0
        and pts[:, 0].max() <= 200
        and pts[:, 1].min() >= -50
        and pts[:, 1].max() <= 50
    )
    # a maximal Poisson-disk set of radius r covers the plane: density ≳ 0.5/r² (hex: 1.15/r²)
    density = len(pts) / (200 * 100)
    assert 0.5 / 4 < density < 1.155 / 4


def test_poisson_is_seeded_and_uniform():
    a = poisson_disk((0, 100, 0, 100), 3.0, np.random.default_rng(5))
    b = poisson_disk((0, 100, 0, 100), 3.0, np.random.default_rng(5))
    assert np.array_equal(a, b)
    # no phase-lattice pattern: the four quadrants hold about the same count
    q = np.histogram2d(a[:, 0], a[:, 1], bins=2, range=[[0, 100], [0, 100]])[0]
    assert q.min() > 0.9 * q.max()


def test_instance_transforms():
    m = instance_transforms(
        np.array([1.0]), np.array([2.0]), np.array([3.0]), np.array([np.pi / 2]), np.array([2.0])
    )
    p = m[0] @ np.array([1.0, 1.0, 0.0, 1.0])
    # +x turned 90° about +y goes to -z, scaled by 2, then translated
    assert np.allclose(p[:3], [1.0, 4.0, 1.0], atol=1e-6)
    assert np.allclose(np.linalg.det(m[0, :3, :3]), 8.0, rtol=1e-5)


def test_generated_instances_respect_slope_and_spacing(tmp_path):
    from envlight.standins import model_loader
    from lumifolia.scene.loader import load_scene
    from lumifolia.terrain import slope_degrees

    f = tmp_path / "s.toml"
    f.write_text("""
[sky]
uniform = [1.0, 1.0, 1.0]
[terrain]
procedural = { size = 300.0, spacing = 3.0, amplitude = 40.0, feature_size = 80.0, seed = 2 }
[species.bush]
procedural = "shrub"
[[instances.generate]]
species = "bush"
spacing = 4.0
max_slope = 12.0
scale = [0.5, 1.5]
seed = 1
""")
    s = load_scene(f, model_loader=model_loader)
    pos = s.species[0].positions.astype(float)
    assert s.species[0].count > 300
    assert min_pairwise_distance(pos[:, [0, 2]]) >= 4.0 - 1e-4
    assert slope_degrees(s.terrain, pos[:, 0], pos[:, 2]).max() <= 12.0 + 1e-6
    # y comes from the terrain, scales from [0.5, 1.5]
    assert np.allclose(pos[:, 1], s.terrain.height_at(pos[:, 0], pos[:, 2]), atol=1e-4)
    sc = np.linalg.norm(s.species[0].world_from_object[:, :3, 0], axis=1)
    assert sc.min() >= 0.5 - 1e-6 and sc.max() <= 1.5 + 1e-6
    # the whole terrain (slopes to ~45°) would have had many more places
    slopes_all = slope_degrees(s.terrain, s.terrain.positions[:, 0], s.terrain.positions[:, 2])
    assert (slopes_all > 12.0).mean() > 0.2
