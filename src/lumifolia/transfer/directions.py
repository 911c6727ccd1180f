"""Stratified ray directions: a spherical Fibonacci set turned by a random rotation per vertex.

The Fibonacci set gives equal-area, well-spread points (low discrepancy on the
sphere); a different uniform random rotation per vertex decorrelates the
pattern between neighbouring vertices (no structured banding), and everything
follows from the seed, independent of chunking or thread count.

Because vertex v's directions are R_v d_k, the SH projection over them is
D(R_v) · Σ_k f_k y(d_k) with D the SH rotation matrix, so the basis is evaluated
once on the base set and the per-vertex results are rotated with
``lumifolia.sh.rotate`` (which returns D(R) c).
"""

from __future__ import annotations

import numpy as np


def fibonacci_sphere(n: int) -> np.ndarray:
    """n unit directions (n, 3) float64, equal-area spiral (z-spacing 2/n, golden-angle azimuth)."""
    i = np.arange(n, dtype=np.float64) + 0.5
    y = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=-1)


def random_rotations(n: int, seed: int) -> np.ndarray:
    """n uniform random rotation matrices (n, 3, 3) float64 from unit quaternions (Shoemake)."""
    rng = np.random.default_rng([int(seed), 0x5052_54])  # 'PRT'
    u1, u2, u3 = rng.random((n, 3)).T  # row per vertex: vertex i's rotation does not depend on n
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    x, y = a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2)
    z, w = b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )
