"""View-frustum culling of bounding spheres, vectorised.

The six planes come from the rows of the clip matrix M = clip_from_world (Gribb &
Hartmann 2001): a point p is inside the OpenGL clip volume iff −w ≤ x, y, z ≤ w with
(x, y, z, w) = M·[p, 1], i.e. (r₃ ± rᵢ)·[p, 1] ≥ 0 for i = 0, 1, 2. Normalising each
plane makes (n·c + d) the signed distance of a sphere centre c, and the sphere is
(possibly) visible iff that distance ≥ −r for all six planes. The test is
conservative at the frustum's corners (a sphere outside near an edge can pass),
which only costs a few extra draws.
"""

from __future__ import annotations

import numpy as np


def frustum_planes(clip_from_world: np.ndarray) -> np.ndarray:
    """(6, 4) normalised planes (n, d), inside where n·p + d ≥ 0.

    Order: left, right, bottom, top, near, far."""
    m = np.asarray(clip_from_world, np.float64)
    r0, r1, r2, r3 = m
    planes = np.stack([r3 + r0, r3 - r0, r3 + r1, r3 - r1, r3 + r2, r3 - r2])
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def spheres_visible(
    planes: np.ndarray, centers: np.ndarray, radii: np.ndarray | float
) -> np.ndarray:
    """Boolean mask (N,): spheres at least partly inside all planes.

    One fused pass per plane (6 planes, not N instances) with plain element-wise numpy:
    a BLAS matrix product here would spin up threads for a (N, 3)·(3, 6) product and cost
    far more than it saves on a busy 2-core machine.
    """
    c = np.asarray(centers, np.float64)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    neg_r = -np.broadcast_to(np.asarray(radii, np.float64), (c.shape[0],))
    vis = np.ones(c.shape[0], bool)
    for a, b, cc, d in planes:
        vis &= (x * a + y * b + z * cc + d) >= neg_r
    return vis


def cull_spheres(
    clip_from_world: np.ndarray, centers: np.ndarray, radii: np.ndarray | float
) -> np.ndarray:
    """Visible mask of bounding spheres for a camera's clip_from_world."""
    return spheres_visible(frustum_planes(clip_from_world), centers, radii)
