"""Per-instance local environments: the SH radiance a plant receives from outside itself.

For each instance, K directions (a Fibonacci sphere, the same set for every instance) are
shared among its sample points — one point (crown centre) for small plants, seven (centre
and ±½ radius along x, y, z) for plants whose crown is taller than 2 m or wider than 3 m,
where the top, bottom and sides of a crown see very different surroundings (a forest edge,
a slope). Every direction is traced from its point, ignoring the plant itself:

* escaped → the residual sky (its SH, so the estimate stays band-limited);
* terrain → one bounce: ρ/π · (E_sun·T_sun·max(n·s, 0) + E_sky(n)), T_sun the sun
  transmittance from the shared grid (:mod:`lumifolia.envlight.sungrid`), E_sky the sky
  irradiance on the terrain normal (open sky; the sun term dominates under clear skies);
* a neighbour's crown proxy → adds T·α·L_crown and the ray goes on with T·(1 − α), where
  L_crown = ρ/π·(E_sun·T_sun·max(n·s,0) + E_sky(n)) + τ/π·(E_sun·T_sun·max(−n·s,0) +
  (1 − α)·E_sky(−n)) (a leaf's front reflects, its back transmits).

The sun's direct light is not here (it is the shadow-mapped direct term); its bounce is.
The samples are projected with equal weights 4π/K: Σ_k L_k Y(d_k) 4π/K.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from lumifolia import sh
from lumifolia.envlight.geometry import OcclusionScene, Surface
from lumifolia.envlight.proxies import CrownProxy
from lumifolia.envlight.sungrid import SunGrid
from lumifolia.scene.types import Scene


def fibonacci_sphere(k: int) -> np.ndarray:
    """k nearly uniform unit directions (a spherical Fibonacci lattice), (k, 3)."""
    i = np.arange(k) + 0.5
    y = 1.0 - 2.0 * i / k
    r = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    ang = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(ang), y, r * np.sin(ang)], axis=-1)


def sky_coeffs(scene: Scene, order: int) -> np.ndarray:
    """The residual sky's SH at ``order`` (truncated or zero-padded), (n², 3) float64."""
    c = np.asarray(scene.sky.sh, np.float64)
    out = np.zeros((order * order, 3))
    n = min(len(c), order * order)
    out[:n] = c[:n]
    return out


def sample_points(occ: OcclusionScene, multi: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per instance up to 7 world points (N, 7, 3) and how many are used (N,) (1 or 7)."""
    c, a, b = occ.center, occ.a, occ.b
    pts = np.repeat(c[:, None, :], 7, axis=1)
    offs = np.array(
        [[0, 0, 0], [0, 1, 0], [0, -1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]], float
    )
    scale = np.stack([a, b, a], 1) * 0.5
    pts = pts + offs[None] * scale[:, None, :]
    big = (2 * b > 2.0) | (2 * a > 3.0)
    n = np.where(big & multi, 7, 1)
    return pts, n


def _poly2(n: np.ndarray) -> np.ndarray:
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    return np.stack([np.ones_like(x), x, y, z, x * x, y * y, z * z, x * y, y * z, z * x], axis=1)


class _Lighting:
    """Sky SH, sky irradiance (order 3: the clamped cosine is ~band-limited to l ≤ 2), the sun."""

    def __init__(self, scene: Scene, order: int, sun_grid: SunGrid | None, clamp: bool = True):
        # clamp: a real sky's irradiance is ≥ 0 but its band-limited fit can ring below zero
        # on downward normals; the clamp removes that. Off, the environments are exactly
        # linear in the sky's SH (what the relighting operator needs, envlight/relight.py).
        self.clamp = clamp
        self.sky = sky_coeffs(scene, order)
        self.irr3 = sh.convolve_clamped_cosine(sky_coeffs(scene, 3))
        sun = scene.sky.sun
        self.sun_dir = (
            None
            if sun is None
            else np.asarray(sun.direction, np.float64) / np.linalg.norm(sun.direction)
        )
        self.sun_e = None if sun is None else np.asarray(sun.irradiance, np.float64)[:3]
        self.grid = sun_grid

        # Bands l ≤ 2 on the sphere are exactly the polynomials of degree ≤ 2 in (x, y, z): fit
        # them once, then a hit's sky irradiance is 10 multiply-adds instead of an SH evaluation.
        fit_dirs = fibonacci_sphere(64)
        self.poly = np.linalg.lstsq(
            _poly2(fit_dirs), sh.eval_basis(fit_dirs, 3) @ self.irr3, rcond=None
        )[0]

    def sky_irradiance(self, n: np.ndarray) -> np.ndarray:
        e = _poly2(n) @ self.poly
        return np.maximum(e, 0.0) if self.clamp else e

    def shade(self, s: Surface) -> np.ndarray:
        """Radiance a hit sends back along the ray: one bounce of sky + sun (see module doc)."""
        n = s.normal.astype(np.float64)
        rho = s.albedo.astype(np.float64)
        tau = s.transmittance.astype(np.float64)
        e_front = self.sky_irradiance(n)
        has_t = tau.sum(1) > 0
        e_back = np.zeros_like(e_front)
        if has_t.any():
            e_back[has_t] = self.sky_irradiance(-n[has_t]) * (1.0 - s.opacity[has_t, None])
        if self.sun_dir is not None:
            vis = self.grid.lookup(s.point) if self.grid is not None else np.ones(len(n))
            cs = n @ self.sun_dir
            e_sun = self.sun_e[None, :] * vis[:, None]
            e_front += e_sun * np.maximum(cs, 0)[:, None]
            e_back += e_sun * (np.maximum(-cs, 0) * has_t)[:, None]
        return ((rho * e_front + tau * e_back) / np.pi).astype(np.float32)


def _chunk_env(occ, light, dirs, ybasis, pts, npts, ids, order) -> np.ndarray:
    k = len(dirs)
    m = len(ids)
    point_idx = np.arange(k)[None, :] % npts[ids][:, None]  # (m, K): which point casts direction k
    o = pts[ids[:, None], point_idx].reshape(-1, 3)
    d = np.broadcast_to(dirs[None], (m, k, 3)).reshape(-1, 3)
    receiver = np.repeat(ids, k)
    sky_vals = (ybasis @ light.sky).astype(np.float32)  # band-limited residual sky per direction
    esc = np.broadcast_to(sky_vals[None], (m, k, 3)).reshape(-1, 3)
    rad = occ.march(o, d, receiver, esc, light.shade).reshape(m, k, 3).astype(np.float64)
    return np.einsum("ka,mkc->mac", ybasis, rad) * (4.0 * np.pi / k)


def local_environments_flat(
    scene: Scene,
    proxies: dict[str, CrownProxy],
    order: int = 5,
    n_dirs: int = 128,
    mode: str = "proxy",
    multi_point: bool = True,
    chunk: int = 2048,
    threads: int | None = None,
    progress: bool = True,
    occ: OcclusionScene | None = None,
    subset: np.ndarray | None = None,
    rotation: np.ndarray | None = None,
    clamp: bool = True,
    sun_grid: SunGrid | None = None,
) -> np.ndarray:
    """World-frame local environments of all instances in scene order, (N, n², 3) float32.

    ``subset``: only these instance indices (rows in that order); ``rotation`` (3, 3) turns
    the direction set (an independent estimate, e.g. to measure the sampling noise);
    ``clamp=False``: no clamp of the bounce's sky irradiance (exactly linear in the sky SH);
    ``sun_grid``: a sun transmittance grid already built for this geometry and sun direction.
    """
    from tqdm import tqdm

    occ = occ or OcclusionScene(scene, proxies, mode)
    ids_all = np.arange(occ.n_instances) if subset is None else np.asarray(subset, np.int64)
    n = len(ids_all)
    out = np.zeros((n, order * order, 3), np.float32)
    if n == 0:
        return out
    grid = None
    if scene.sky.sun is not None:
        grid = sun_grid or SunGrid(occ, scene, scene.sky.sun.direction)
    light = _Lighting(scene, order, grid, clamp)
    dirs = fibonacci_sphere(n_dirs)
    if rotation is not None:
        dirs = dirs @ np.asarray(rotation, np.float64).T
    ybasis = sh.eval_basis(dirs, order)
    pts, npts = sample_points(occ, multi_point)
    starts = list(range(0, n, chunk))
    threads = threads or min(os.cpu_count() or 1, 8)

    def work(s: int) -> tuple[int, np.ndarray]:
        ids = ids_all[s : min(s + chunk, n)]
        return s, _chunk_env(occ, light, dirs, ybasis, pts, npts, ids, order)

    with (
        ThreadPoolExecutor(max_workers=threads) as pool,
        tqdm(
            total=n, desc="local environments", unit="plant", disable=not progress, leave=False
        ) as bar,
    ):
        for s, env in pool.map(work, starts):
            out[s : s + len(env)] = env
            bar.update(len(env))
    return out


def split_by_species(scene: Scene, flat: np.ndarray) -> dict[str, np.ndarray]:
    out, s = {}, 0
    for ps in scene.species:
        out[ps.name] = flat[s : s + ps.count]
        s += ps.count
    return out


__all__ = ["fibonacci_sphere", "local_environments_flat", "sample_points", "split_by_species"]
