"""Frustum culling counts for known frusta."""

from __future__ import annotations

import numpy as np

from lumifolia.lod.cull import cull_spheres, frustum_planes
from lumifolia.lod.transforms import look_at, orthographic, perspective


def test_points_in_90_degree_frustum_match_analytic_count():
    # Camera at origin looking -z, fov 90°, aspect 1, near 1, far 15: inside iff
    # |x| ≤ -z, |y| ≤ -z, 1 ≤ -z ≤ 15. x, y on integers and z on half-integers keeps every
    # point off the planes (no ties decided by rounding).
    a = np.arange(-20.0, 21.0)
    x, y, z = np.meshgrid(a, a, np.arange(-19.5, 20.0), indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    m = perspective(90.0, 1.0, 1.0, 15.0) @ look_at(np.zeros(3), np.array([0, 0, -1.0]))
    vis = cull_spheres(m, pts, 0.0)
    x, y, z = pts.T
    expected = (np.abs(x) <= -z) & (np.abs(y) <= -z) & (-z >= 1) & (-z <= 15)
    assert vis.sum() == expected.sum() > 100
    assert np.array_equal(vis, expected)


def test_sphere_radius_counts_touching_spheres():
    # Orthographic box x,y ∈ [-10, 10], depth 0..50 along -z from eye at origin.
    m = orthographic(-10, 10, -10, 10, 0.0, 50.0) @ look_at(np.zeros(3), np.array([0, 0, -1.0]))
    planes = frustum_planes(m)
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0)
    centers = np.array([[12.0, 0, -5], [12.0, 0, -5], [0, 0, 3.0], [0, 0, -53.0], [0, 0, -25.0]])
    radii = np.array([1.9, 2.1, 2.5, 3.5, 0.0])
    assert cull_spheres(m, centers, radii).tolist() == [False, True, False, True, True]


def test_rotated_camera_half_space_count():
    # Wide frustum looking along +x from origin: of points on a ring around the eye, those
    # within the ±45° horizontal half-angle are visible (aspect 1, fov 90).
    ang = np.radians(np.arange(0.5, 360.0, 1.0))
    pts = np.stack([10 * np.cos(ang), np.zeros_like(ang), 10 * np.sin(ang)], axis=1)
    m = perspective(90.0, 1.0, 0.1, 100.0) @ look_at(np.zeros(3), np.array([1.0, 0, 0]))
    vis = cull_spheres(m, pts, 0.0)
    assert vis.sum() == 90  # 0.5°..44.5° and 315.5°..359.5°
