"""Sky-independent clustering features of a relightable bake (issue 17).

A relightable bake keeps its clusters and interpolation weights under every sky it is
relit to. Clustered on the environments under the *baked* sky, plants that agree under that
sky but not under another sun (ground shadowed around one and not its cluster mates) share
a cluster, and a fresh bake under the other sky (which re-clusters) differs from the relit
one by both clusterings' errors (docs/relight.md: ≈ 4 of the ≈ 5 %). So relightable bakes
cluster on each instance's response to a fixed set of canonical lightings instead — the
same for every sky, so a fresh relightable bake under any sky and a relit one share
clusters and weights, and differ only by the relight's own error.

The responses come from one vector-valued ray march per instance (like the operator's,
envlight/operator.py), luminance only (the lights are white and the clustering's measure is
luminance irradiance, so luminance albedo is exact): an escaped ray carries T·Y_j(d) for
the bands l ≤ 1 (j < 4), a hit the bounce of those four sky bands and of a unit sun from
each of ``SIGNATURE_SUNS`` stored sun directions (the operator's grids: coarse 3-D for
crown hits, ground-level for terrain hits). Projected on bands l ≤ 2 that is per instance
a (9, 4 + 4 + S) response; the features are the luminance irradiance on the six axis normals
(envlight/metrics.py) under each canonical lighting:

* six skies of radiance 1 + g·d (g = 0 and ±0.8 along x and z, +0.8 along y): overcast,
  zenith-bright and side-bright skies (a forest edge's open side);
* per sun direction q: a zenith-bright dome (1 + 0.5 d_y) plus a sun of normal irradiance
  ``SUN_RATIO``·π from q (real clear skies put 3–17× the dome's horizontal irradiance in the
  sun, docs/relight.md) — relative errors under the combined light, so a plant deep in
  shadow under a low sun is not split by noise in a bounce that is a tiny part of its light.

The clustering takes, per instance, the largest of the canonical lightings' relative
errors (``cluster.cluster_environments(features=..., feature_groups=GROUPS)``).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from lumifolia import sh
from lumifolia.cache import atomic_save_npz, load_npz_or_heal
from lumifolia.envlight.geometry import OcclusionScene, Surface
from lumifolia.envlight.local import fibonacci_sphere, sample_points
from lumifolia.envlight.metrics import LUMA, irradiance_matrix
from lumifolia.envlight.operator import GRID_COLUMNS, GRID_LAYERS, GROUND_COLUMNS, sun_grids
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.limits import check_memory
from lumifolia.scene.types import Scene

SIGNATURE_VERSION = "signature-2"  # 2: every stored sun direction (1: 13 of them)
# Every stored sun direction: relit environments are blends of the stored directions'
# bounces, so clusters whose members agree under each of them (with the dome) agree under
# every blend. docs/relight.md: 13 of the 57 (rings 8/24/50° every 90° + zenith) left
# rustig_koppie at 6.7 % mean / 34 % max vs exact with 1 009 clusters on the meadow.
SIGNATURE_RINGS: tuple[int, ...] | None = None  # None: all rings
SIGNATURE_AZIMUTH_STEP = 1
SUN_RATIO = 5.0
SKY_GRADIENTS = (
    (0.0, 0.0, 0.0),
    (0.0, 0.8, 0.0),
    (0.8, 0.0, 0.0),
    (-0.8, 0.0, 0.0),
    (0.0, 0.0, 0.8),
    (0.0, 0.0, -0.8),
)
N_SKY = 4  # sky bands l ≤ 1 carried by the march
_FLOATS_PER_CHUNK = 1 << 22


def signature_directions(sd: SunDirections | None = None) -> np.ndarray:
    """Indices of the stored sun directions the signature uses."""
    sd = sd or SunDirections()
    rings = range(len(sd.elevations)) if SIGNATURE_RINGS is None else SIGNATURE_RINGS
    idx = [
        r * sd.n_azimuth + a
        for r in rings
        if r < len(sd.elevations)
        for a in range(0, sd.n_azimuth, SIGNATURE_AZIMUTH_STEP)
    ]
    return np.asarray([*idx, sd.count - 1], np.int64)


def _sky_coefficients(f) -> np.ndarray:
    """SH (bands l ≤ 1) of a radiance function of direction that is linear in d: a least-
    squares fit on a dense direction set (exact for linear functions)."""
    d = fibonacci_sphere(256)
    return np.linalg.lstsq(sh.eval_basis(d, 2), f(d), rcond=None)[0]


def lightings(n_sun: int) -> np.ndarray:
    """(G, 4 + 4 + n_sun) weights of the march's channels (escape, bounce, suns) for the
    canonical lightings: the six skies, then dome + sun per direction."""
    rows = []
    for g in SKY_GRADIENTS:
        c = _sky_coefficients(lambda d, g=g: 1.0 + d @ np.asarray(g))
        rows.append(np.concatenate([c, c, np.zeros(n_sun)]))
    dome = _sky_coefficients(lambda d: 1.0 + 0.5 * d[:, 1])
    for q in range(n_sun):
        sun = np.zeros(n_sun)
        sun[q] = SUN_RATIO * np.pi
        rows.append(np.concatenate([dome, dome, sun]))
    return np.asarray(rows)


def n_groups(sd: SunDirections | None = None) -> int:
    """How many canonical lightings (six features each) the signature has."""
    return len(SKY_GRADIENTS) + len(signature_directions(sd))


class _Shader:
    """Luminance bounce of the four sky bands and of a unit sun from each direction."""

    def __init__(self, grids, sun_dirs: np.ndarray):
        (self.grid, self.values), (self.ground, self.ground_values) = grids
        self.sun_dirs = sun_dirs
        self.a_hat = sh.expand_bands(sh.clamped_cosine_bands(2))
        self.parity = np.array([1.0, -1.0, -1.0, -1.0])  # Y(−n) = (−1)^l Y(n)
        self.width = 2 * N_SKY + len(sun_dirs)

    def __call__(self, s: Surface) -> np.ndarray:
        n = s.normal.astype(np.float64)
        rho = s.albedo.astype(np.float64) @ LUMA
        tau = s.transmittance.astype(np.float64) @ LUMA
        has_t = (s.transmittance.sum(1) > 0).astype(np.float64)
        back = has_t * (1.0 - s.opacity.astype(np.float64))
        yf = sh.eval_basis(n, 2) * self.a_hat
        out = np.zeros((len(n), self.width), np.float32)
        out[:, N_SKY : 2 * N_SKY] = (
            rho[:, None] * yf + (tau * back)[:, None] * yf * self.parity
        ) / np.pi
        vis = np.empty((len(n), len(self.sun_dirs)))
        t = s.terrain
        if (~t).any():
            vis[~t] = self.grid.lookup_many(self.values, s.point[~t]).T
        if t.any():
            vis[t] = self.ground.lookup_many(self.ground_values, s.point[t]).T
        cs = n @ self.sun_dirs.T
        sun = rho[:, None] * np.maximum(cs, 0.0) + (tau * has_t)[:, None] * np.maximum(-cs, 0.0)
        out[:, 2 * N_SKY :] = sun * vis / np.pi
        return out


def stored_grids(
    occ: OcclusionScene, scene: Scene, sd: SunDirections, cache: dict | None = None
) -> tuple:
    """The operator's sun grids for every stored direction (coarse 3-D, ground level), built
    once per geometry: ``cache`` (a dict the caller keeps, e.g. the bake's ``shared``) hands
    them from the signature to the operator pass (envlight/operator.py), which needs the same
    ones — the grids are most of what either costs."""
    key = ("sun_grids", sd, GRID_COLUMNS, GRID_LAYERS, GROUND_COLUMNS, id(occ))
    if cache is not None and key in cache:
        return cache[key]
    dirs = sd.directions()
    g = (
        sun_grids(occ, scene, dirs, GRID_COLUMNS, GRID_LAYERS),
        sun_grids(occ, scene, dirs, GROUND_COLUMNS, 1),
    )
    if cache is not None:
        cache[key] = g
    return g


def signature_responses(
    occ: OcclusionScene,
    scene: Scene,
    n_dirs: int,
    multi_point: bool = True,
    sun_directions: SunDirections | None = None,
    subset: np.ndarray | None = None,
    threads: int | None = None,
    progress: bool = False,
    grids: dict | None = None,
    reduce=None,
) -> np.ndarray:
    """Per instance (scene order, or ``subset``'s) the (9, 8 + S) luminance response: SH
    bands l ≤ 2 of the environment under each march channel (see the module doc).
    ``reduce``: applied to each chunk's (m, 9, 8 + S) responses, so only its result (e.g.
    :func:`signature_features`) is held for all instances."""
    from tqdm import tqdm

    sd = sun_directions or SunDirections()
    sel = signature_directions(sd)
    sdirs = sd.directions()[sel]
    n_ids = occ.n_instances if subset is None else len(subset)
    threads = threads or min(os.cpu_count() or 1, 8)
    # the result (float32 features, or the raw responses) for every instance, the float64
    # features of all of them once the caller converts, and the marches in flight
    need = n_ids * (6 * n_groups(sd) * 12 + 9 * (2 * N_SKY + len(sel)) * 4)
    need += threads * 3 * 4 * _FLOATS_PER_CHUNK
    check_memory(need, f"clustering signature ({n_ids} instances, {len(sel)} sun directions)")
    g = stored_grids(occ, scene, sd, grids)
    shader = _Shader(((g[0][0], g[0][1][sel]), (g[1][0], g[1][1][sel])), sdirs)
    w = shader.width
    dirs = fibonacci_sphere(n_dirs)
    ybasis = sh.eval_basis(dirs, 3)
    esc_rows = np.zeros((n_dirs, w), np.float32)
    esc_rows[:, :N_SKY] = ybasis[:, :N_SKY]
    pts, npts = sample_points(occ, multi_point)
    ids = np.arange(occ.n_instances) if subset is None else np.asarray(subset, np.int64)
    reduce = reduce or (lambda r: r)
    out = None
    chunk = max(1, _FLOATS_PER_CHUNK // (n_dirs * w))

    def work(s: int) -> tuple[int, np.ndarray]:
        sub = ids[s : s + chunk]
        m = len(sub)
        point_idx = np.arange(n_dirs)[None, :] % npts[sub][:, None]
        o = pts[sub[:, None], point_idx].reshape(-1, 3)
        d = np.broadcast_to(dirs[None], (m, n_dirs, 3)).reshape(-1, 3)
        esc = np.broadcast_to(esc_rows[None], (m, n_dirs, w)).reshape(-1, w)
        rad = occ.march(o, d, np.repeat(sub, n_dirs), esc, shader).reshape(m, n_dirs, w)
        r = np.einsum("ka,mkw->maw", ybasis, rad, optimize=True) * (4.0 * np.pi / n_dirs)
        return s, np.asarray(reduce(r), np.float32)

    with (
        ThreadPoolExecutor(max_workers=threads) as pool,
        tqdm(
            total=len(ids),
            desc="clustering signature",
            unit="plant",
            disable=not progress,
            leave=False,
        ) as bar,
    ):
        for s, r in pool.map(work, range(0, len(ids), chunk)):
            if out is None:
                out = np.zeros((len(ids),) + r.shape[1:], np.float32)
            out[s : s + len(r)] = r
            bar.update(len(r))
    if out is None:
        out = np.asarray(reduce(np.zeros((0, 9, w))), np.float32)
    return out


def signature_features(responses: np.ndarray, sun_directions: SunDirections | None = None):
    """(N, 6 G) luminance irradiance on the six axis normals under each canonical lighting
    (group g = columns 6g … 6g + 5), from :func:`signature_responses`."""
    n_sun = responses.shape[2] - 2 * N_SKY
    mix = lightings(n_sun)  # (G, W)
    env = np.einsum("naw,gw->nga", responses.astype(np.float64), mix)  # (N, G, 9)
    m = irradiance_matrix(3)  # (6, 9)
    return np.einsum("ma,nga->ngm", m, env).reshape(len(responses), -1)


def compute_signature(
    scene: Scene,
    occ,
    key: str,
    n_dirs: int,
    multi_point: bool = True,
    cache_dir: Path | None = None,
    use_cache: bool = True,
    progress: bool = False,
    subset: np.ndarray | None = None,
    grids: dict | None = None,
) -> tuple[np.ndarray, float, bool]:
    """Clustering features (N, 6 G) float64 of ``scene``'s instances, seconds, whether from
    the cache. ``occ``: the OcclusionScene, or a function that builds it (cache misses
    only). ``key``: the geometry's content hash without the sky (the caller's
    ``prepare.signature_key``), so every sky shares the file; features are stored float32
    and always returned from float32, so a recomputed and a cached signature cluster
    identically."""
    t0 = time.perf_counter()
    path = Path(cache_dir) / f"signature-{key[:32]}.npz" if cache_dir is not None else None
    if use_cache and path is not None:
        data = load_npz_or_heal(path, "clustering-signature cache")
        if data is not None:
            if str(data.get("hash", "")) == key and "features" in data:
                return data["features"].astype(np.float64), float(data["seconds"]), True
            if str(data.get("hash", "")) == key:  # right file, missing field: damaged
                import logging

                logging.getLogger("lumifolia.cache").warning(
                    "%s: damaged clustering-signature cache entry: removed, recomputing", path
                )
                path.unlink(missing_ok=True)
    if not isinstance(occ, OcclusionScene):
        occ = occ()  # a factory: the BVH is built only when the cache misses
    feat = signature_responses(
        occ,
        scene,
        n_dirs,
        multi_point,
        subset=subset,
        progress=progress,
        grids=grids,
        reduce=signature_features,
    )
    seconds = time.perf_counter() - t0
    if use_cache and path is not None:
        atomic_save_npz(path, features=feat, hash=np.array(key), seconds=np.array(seconds))
    return feat.astype(np.float64), seconds, False


__all__ = [
    "SIGNATURE_VERSION",
    "compute_signature",
    "n_groups",
    "signature_directions",
    "signature_features",
    "signature_responses",
]
