"""Terrain transfer: per terrain vertex, the SH transfer of sky light occluded by plants, terrain.

T_v = Σ_k T(d_k) max(n_v·d_k, 0) Y(d_k) · 2π/K over K directions of a Fibonacci
hemisphere about +y (default 64), T the transmittance towards d_k (terrain opaque, each crown proxy
crossed lets 1 − α through), so E_v = T_v · L_sky is the vertex's irradiance from the
residual sky with the plants' and the terrain's shadowing: the ground under a tree
is darker in indirect light too. Visibility only — light bounced from plants onto the
ground is left out (it is small next to the open sky it replaces). Directions below the
horizon carry no weight; on slopes the lower side of the normal's hemisphere hits terrain
anyway. The sun's direct light on the ground is the renderer's shadow map.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from lumifolia import sh
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.scene.types import Scene


def fibonacci_hemisphere(k: int) -> np.ndarray:
    """k nearly uniform directions on the upper (+y) hemisphere, (k, 3)."""
    i = np.arange(k) + 0.5
    y = 1.0 - i / k
    r = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    ang = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(ang), y, r * np.sin(ang)], axis=-1)


def terrain_transfer_with(
    occ: OcclusionScene,
    scene: Scene,
    order: int = 5,
    n_dirs: int = 64,
    chunk: int = 8192,
    threads: int | None = None,
) -> np.ndarray:
    """(V, n²) float32 transfer vectors of the terrain vertices (see module docstring)."""
    t = scene.terrain
    if t is None:
        return np.zeros((0, order * order), np.float32)
    dirs = fibonacci_hemisphere(n_dirs)
    ybasis = sh.eval_basis(dirs, order)  # (K, n²)
    v = len(t.positions)
    out = np.zeros((v, order * order), np.float32)
    pos = t.positions.astype(np.float64)
    nrm = t.normals.astype(np.float64)

    def work(s: int) -> tuple[int, np.ndarray]:
        e = min(s + chunk, v)
        m = e - s
        o = np.repeat(pos[s:e] + nrm[s:e] * max(occ.eps * 8, 1e-3), n_dirs, axis=0)
        d = np.tile(dirs, (m, 1))
        # expected transmittance through the crown proxies (1 − α per crossing), terrain opaque
        vis = occ.march(
            o, d, np.full(m * n_dirs, -1, np.int64), np.ones((m * n_dirs, 1), np.float32), None
        )[:, 0].reshape(m, n_dirs)
        cos = np.maximum(nrm[s:e] @ dirs.T, 0.0)  # (m, K)
        return s, ((vis * cos) @ ybasis) * (2 * np.pi / n_dirs)

    with ThreadPoolExecutor(max_workers=threads or min(os.cpu_count() or 1, 8)) as pool:
        for s, tv in pool.map(work, range(0, v, chunk)):
            out[s : s + len(tv)] = tv
    return out
