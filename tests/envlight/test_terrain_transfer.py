"""Terrain transfer physics: open ground sees the clamped cosine, a crown only darkens nearby.

Pins the backlit-shrub bug: on a coarse terrain (3 × 3 vertices, 30 m, the shrub on the
centre vertex) the crown's shadow was point-sampled at that vertex and then interpolated
over the whole fan, so open ground 5–12 m away lost 17–58 % of its sky light
(the backlit-shrub render: 10–13 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from envlight.standins import flat_scene, leaf_ball
from lumifolia import sh
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.envlight.ground import terrain_transfer_with
from lumifolia.envlight.prepare import scene_proxies
from lumifolia.sky import load_skylight
from lumifolia.terrain import flat_terrain

UP = np.array([[0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def sky_sh(shared_data) -> np.ndarray:
    """Residual SH (25, 3) of a real Poly Haven sky (sun split off)."""
    return load_skylight(shared_data / "skies" / "noon_grass_1k.hdr", 5).sh


def _transfer(scene, **kw) -> np.ndarray:
    occ = OcclusionScene(scene, scene_proxies(scene), "proxy")
    return terrain_transfer_with(occ, scene, order=5, n_dirs=64, **kw)


def _vertex(terrain, x: float, z: float) -> int:
    p = terrain.positions
    i = int(np.argmin(np.hypot(p[:, 0] - x, p[:, 2] - z)))
    assert np.hypot(p[i, 0] - x, p[i, 2] - z) < 1e-4
    return i


def test_open_flat_terrain_is_the_clamped_cosine_exactly(sky_sh):
    s = flat_scene(np.zeros((0, 2)), size=40.0, spacing=10.0)
    tv = _transfer(s)
    cc = sh.clamped_cosine_coeffs(UP, 5)[0]
    assert np.abs(tv - cc).max() < 1e-5  # float32 round-off (64 directions alone: 0.011)
    e_ref = cc @ sky_sh
    np.testing.assert_allclose(tv @ sky_sh, np.broadcast_to(e_ref, (len(tv), 3)), rtol=1e-5)


def test_far_vertex_sees_open_sky_and_under_the_crown_is_darker(sky_sh):
    # crown radius 1 m, top 2.5 m; terrain 60 m with 2 m spacing
    s = flat_scene(
        [[0.0, 0.0]], leaf_ball(radius=1.0, center_y=1.5, n_leaves=600), 1.0, 0.3, 60.0, 2.0
    )
    tv = _transfer(s)
    e_ref = sh.clamped_cosine_coeffs(UP, 5)[0] @ sky_sh
    far = _vertex(s.terrain, 20.0, -20.0)  # 28 m ≫ 2.5 m away
    np.testing.assert_allclose(tv[far] @ sky_sh, e_ref, rtol=0.02)
    under = _vertex(s.terrain, 0.0, 0.0)
    assert np.all(tv[under] @ sky_sh < 0.85 * e_ref)


def test_coarse_terrain_keeps_a_crown_shadow_local(sky_sh):
    """3 × 3 vertices over 30 m (like reference scene backlit-shrub), one crown on the centre."""
    model = leaf_ball(radius=1.0, center_y=1.0, n_leaves=600)
    s = flat_scene([[0.0, 0.0]], model, 1.0, 0.3, 30.0, 15.0)
    assert len(s.terrain.positions) == 9
    tv = _transfer(s)
    e_ref = sh.clamped_cosine_coeffs(UP, 5)[0] @ sky_sh
    c = _vertex(s.terrain, 0.0, 0.0)
    edge = _vertex(s.terrain, 0.0, -15.0)
    # open ground 5–12 m north of the crown lies on the centre–edge mesh edge: the renderer
    # interpolates linearly between the two vertices (before the fix: 0.42–0.83 × e_ref)
    for dist in (5.0, 8.0, 12.0):
        w = dist / 15.0
        e = ((1 - w) * tv[c] + w * tv[edge]) @ sky_sh
        np.testing.assert_allclose(e, e_ref, rtol=0.02)
    # energy: ∫ E dA of the interpolated field = that of a fine (0.5 m) point-sampled terrain
    fine = flat_scene([[0.0, 0.0]], model, 1.0, 0.3, 30.0, 0.5)
    tf = _transfer(fine, spacing=float("inf"))  # vertices only: point samples
    coarse_w = np.array([_hat_integral(s.terrain, i) for i in range(9)])
    n = int(round(np.sqrt(len(tf))))
    trap = np.ones(n)
    trap[[0, -1]] = 0.5
    fine_w = (np.outer(trap, trap) * 0.25).ravel()  # vertices are row-major on the grid
    e_coarse = (coarse_w @ tv) @ sky_sh
    e_fine = (fine_w @ tf) @ sky_sh
    np.testing.assert_allclose(e_coarse, e_fine, rtol=0.01)
    assert np.all(e_fine < 0.999 * 900.0 * e_ref)  # the crown does remove some light


def _hat_integral(terrain, v: int) -> float:
    """∫ φ_v dA: a third of the area of the triangles around vertex v."""
    f = terrain.faces[(terrain.faces == v).any(1)]
    tri = terrain.positions[f].astype(np.float64)
    a = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return float(a.sum() / 3.0)


def test_lattice_quadrature_reproduces_point_samples_on_a_fine_mesh():
    """Triangles smaller than the spacing: the vertex values are the point samples (m = 1)."""
    s = flat_scene(
        [[0.0, 0.0]], leaf_ball(radius=1.0, center_y=1.5, n_leaves=300), 1.0, 0.3, 8.0, 0.25
    )
    a = _transfer(s)
    b = _transfer(s, spacing=float("inf"))
    np.testing.assert_array_equal(a, b)
    assert flat_terrain(8.0, 0.25).positions.shape == s.terrain.positions.shape
