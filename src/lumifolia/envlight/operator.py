"""The relighting operator, built in one ray pass and reduced straight into the clusters.

For fixed geometry the local environment (envlight/local.py) is linear in the residual
sky's SH L and, for a fixed sun direction s, in the sun's irradiance E (issue 17): per
colour channel c, env[a, c] = Σ_j A[a, j, c] L[j, c] + B_s[a, c] E[c]. Every term of a
ray's radiance is such a product, so one march with *vector-valued* radiance yields every
column at once (instead of n² + 1 marches, envlight/relight.py's ``instance_operator``):

* an escaped ray carries T · Y_j(d) for j < n² (its sky, a column per coefficient);
* a hit carries the bounce of the sky, (ρ_c Â_j Y_j(n) + τ_c (1 − α) Â_j Y_j(−n)) / π for
  j < 9 (the sky's irradiance on the hit's normal, bands l ≤ 2 as in local.py);
* and the bounce of a unit sun from each stored direction s_q (envlight/sundirs.py),
  T_q(p) (ρ_c max(n·s_q, 0) + τ_c max(−n·s_q, 0)) / π, with T_q from two sun grids per
  direction: ground hits from a one-layer grid at ground level (``GROUND_COLUMNS``, close
  to the bake's resolution: the shadows on the ground under and around a plant are most of
  its sun bounce), crown hits from a coarse 3-D grid (``GRID_COLUMNS`` × ``GRID_LAYERS``).
  The sun grids are what this costs; docs/relight.md measures the error.

Projected like local.py's environments (Σ_k Y_a(d_k) rad_k 4π/K) that is each instance's
operator (n², n² + 27 + 3S). It is never kept per instance: a cluster's map is its
members' mean, so each instance's operator is added straight into its cluster's with
weight 1/members (bands l < low_order into the fine clusters, the rest into the coarse
high-band clusters, as the mixed-order store keeps them). Big clusters are represented by
up to ``members`` of their instances (evenly spread over the member list): their mean
estimates the cluster's; a cluster of at most ``members`` instances is exact. The ray pass
thus costs about representatives/N of a lighting run plus the S sun grids.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from lumifolia import sh
from lumifolia.envlight.cluster import Clustering
from lumifolia.envlight.geometry import OcclusionScene, Surface
from lumifolia.envlight.local import fibonacci_sphere, sample_points
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.envlight.sungrid import MAX_COLUMNS, SunGrid
from lumifolia.errors import LumifoliaError
from lumifolia.limits import check_memory
from lumifolia.scene.types import Scene

# Columns and layers of each sun direction's transmittance grid (the bake's own grid has up
# to 250k × 16): 61 × and 2 × fewer, so the S grids together cost about one of the bake's;
# docs/relight.md: 16k × 16 changed the error by < 0.1 % on the default meadow.
GRID_COLUMNS = 4096
GRID_LAYERS = 8
# the ground-level grid: 65k columns (the bake's has up to 250k; docs/relight.md: on the
# meadow under a strong sun the coarse grid alone is 5.5 % off a fine one, with this 2.8 %)
GROUND_COLUMNS = 65_536
# the grids of the stored paths' directions (a day's sun, a captured sky's): (crown
# columns, layers, ground columns) — the bake's own (sungrid.MAX_COLUMNS × 16), so a sun on
# a path sample is relit as a fresh bake lights it (docs/relight.md: the four captured suns
# stored so 0.03–0.08 % mean, with the rings' coarse grids 0.2–2.7 %); one such grid costs
# what a fresh bake's costs (the meadow: 401 × 401 × 16 rays)
PATH_GRID = (MAX_COLUMNS, 16, MAX_COLUMNS)
# docs/relight.md: 2 → 4 → all members per cluster took the meadow's error from 1.25 % to
# 0.64 % to 0.28 % (mean, the baked sky); 8 keeps the pass under one lighting run at 100k.
DEFAULT_MEMBERS = 8
IRR_N2 = 9  # the bounce uses the sky's irradiance from bands l ≤ 2 (local.py)
_FLOATS_PER_CHUNK = 1 << 22  # rays × channels held by one march (16 MB of float32)
# what is stored per sun direction: "bounce", the unit sun's bounce (3 colours), or
# "vector", the bounce with the cosine factored out (3 axes × 3 colours: the new sun's exact
# cosine is applied when relighting, only the shadows are blended; docs/relight.md)
SUN_BASES = ("bounce", "vector")


@dataclass(frozen=True)
class OperatorOptions:
    """How the operator pass resolves the sun (defaults: what docs/relight.md chose).

    grid_layers: layers of the crown-hit grid (its columns are ``grid_columns``);
    ground_columns: columns of the ground-level grid; sun_basis: ``SUN_BASES``;
    crown_rays: crown hits trace a shadow ray per stored direction instead of the grid."""

    grid_layers: int = GRID_LAYERS
    ground_columns: int = GROUND_COLUMNS
    sun_basis: str = "bounce"
    crown_rays: bool = False
    path_grid: tuple[int, int, int] = PATH_GRID


def representatives(
    labels: np.ndarray, n_clusters: int, members: int
) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``members`` instances per cluster, evenly spread over its sorted members:
    (instance ids (R,), how many represent each cluster (C,))."""
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=n_clusters)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    take = np.minimum(counts, members)
    ids = []
    for c in np.flatnonzero(counts):
        pick = np.linspace(0, counts[c] - 1, take[c]).round().astype(np.int64)
        ids.append(order[starts[c] + pick])
    ids = np.sort(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
    return ids, take


class _Shader:
    """Vector-valued shading: the hit's part of every operator column (see module doc)."""

    def __init__(
        self,
        n_esc: int,
        grids,
        sun_dirs: np.ndarray,
        sun_basis: str = "bounce",
        occ: OcclusionScene | None = None,
    ):
        self.n_esc = n_esc
        # groups of directions sharing grid geometries: [(slice of sun_dirs, (crown grid,
        # values), (ground grid, values))] — the rings', and the stored paths' (finer)
        self.groups = grids
        self.sun_dirs = sun_dirs
        self.sun_basis = sun_basis
        self.occ = occ  # given: crown hits trace a shadow ray per direction (no 3-D grid)
        self.a_hat = sh.expand_bands(sh.clamped_cosine_bands(3))
        parity = np.array([1, -1, -1, -1, 1, 1, 1, 1, 1], np.float64)  # Y(−n) = (−1)^l Y(n)
        self.parity = parity
        self.width = n_esc + IRR_N2 * 3 + sun_channels(len(sun_dirs), sun_basis)
        self.shadow_rays = 0

    def _crown_visibility(self, p: np.ndarray) -> np.ndarray:
        """(H, S) transmittance towards every stored sun from crown hits, one ray each."""
        h, ns = len(p), len(self.sun_dirs)
        o = np.repeat(p.astype(np.float32), ns, axis=0)
        d = np.tile(self.sun_dirs.astype(np.float32), (h, 1))
        t = self.occ.march(
            o, d, np.full(h * ns, -1, np.int64), np.ones((h * ns, 1), np.float32), None
        )
        self.shadow_rays += h * ns
        return t[:, 0].reshape(h, ns).astype(np.float64)

    def __call__(self, s: Surface) -> np.ndarray:
        n = s.normal.astype(np.float64)
        h = len(n)
        rho = s.albedo.astype(np.float64)
        tau = s.transmittance.astype(np.float64)
        has_t = (tau.sum(1) > 0).astype(np.float64)
        yf = sh.eval_basis(n, 3) * self.a_hat  # (H, 9): irradiance of Y_j on the normal
        back = has_t * (1.0 - s.opacity.astype(np.float64))
        g = (
            rho[:, None, :] * yf[:, :, None]
            + (tau * back[:, None])[:, None, :] * (yf * self.parity)[:, :, None]
        )
        out = np.zeros((h, self.width), np.float32)
        out[:, self.n_esc : self.n_esc + 27] = (g / np.pi).reshape(h, 27)
        if len(self.sun_dirs):
            vis = np.empty((h, len(self.sun_dirs)))
            t = s.terrain
            if (~t).any() and self.occ is not None:
                vis[~t] = self._crown_visibility(s.point[~t])
            for sl, (grid, values), (ground, gvalues) in self.groups:
                if (~t).any() and self.occ is None:
                    vis[~t, sl] = grid.lookup_many(values, s.point[~t]).T  # (H, S)
                if t.any():
                    vis[t, sl] = ground.lookup_many(gvalues, s.point[t]).T
            cs = n @ self.sun_dirs.T
            if self.sun_basis == "vector":
                # the cosine factored out: per direction T_q (ρ n [n·s_q > 0] − τ n [n·s_q < 0])
                # / π per axis, so relighting applies the new sun's own cosine (V_q · s) and
                # blends only the shadows; at s = s_q it is the bounce exactly
                fw = (cs > 0) * vis
                bw = (cs < 0) * vis * has_t[:, None]
                sun = (
                    rho[:, None, None, :] * (fw[:, :, None] * n[:, None, :])[..., None]
                    - tau[:, None, None, :] * (bw[:, :, None] * n[:, None, :])[..., None]
                )  # (H, S, 3 axes, 3 colours)
            else:
                front = np.maximum(cs, 0.0) * vis
                behind = np.maximum(-cs, 0.0) * vis * has_t[:, None]
                sun = rho[:, None, :] * front[:, :, None] + tau[:, None, :] * behind[:, :, None]
            out[:, self.n_esc + 27 :] = (sun / np.pi).reshape(h, -1)
        return out


def sun_channels(n_dirs: int, sun_basis: str = "bounce") -> int:
    """March channels of the sun part: 3 colours per direction, × 3 axes for "vector"."""
    if sun_basis not in SUN_BASES:
        raise LumifoliaError(f"relight sun basis {sun_basis!r}: one of {', '.join(SUN_BASES)}")
    return 3 * n_dirs * (3 if sun_basis == "vector" else 1)


def sun_grids(
    occ: OcclusionScene,
    scene: Scene,
    sun_dirs: np.ndarray,
    columns: int = GRID_COLUMNS,
    layers: int = GRID_LAYERS,
) -> tuple[SunGrid | None, np.ndarray | None]:
    """One transmittance grid per stored sun direction, all of one geometry: (the first
    grid (for its geometry), values (S, nl, nz, nx)). ``layers=1``: the ground level only."""
    if not len(sun_dirs):
        return None, None
    grids = [SunGrid(occ, scene, d, max_columns=columns, max_layers=layers) for d in sun_dirs]
    return grids[0], np.stack([g.values for g in grids])


def cluster_operator_pass(
    occ: OcclusionScene,
    scene: Scene,
    clustering: Clustering,
    order: int,
    n_dirs: int,
    multi_point: bool = True,
    members: int = DEFAULT_MEMBERS,
    sun_directions: SunDirections | None = None,
    grid_columns: int = GRID_COLUMNS,
    grid_layers: int = GRID_LAYERS,
    ground_columns: int = GROUND_COLUMNS,
    threads: int | None = None,
    progress: bool = False,
    grids: dict | None = None,
    sun_basis: str = "bounce",
    crown_rays: bool = False,
    path_grid: tuple[int, int, int] | None = None,
) -> dict:
    """Per-cluster operators in the layout of :class:`lumifolia.envlight.relight.RelightData`
    (``sky_lo``, ``sun_lo``, ``sky_hi``, ``sun_hi``) plus numbers for the report.
    ``grids``: a dict holding the sun grids already built for this geometry (the clustering
    signature's, envlight/signature.py ``stored_grids``), used when the settings match.
    ``sun_basis``: what is stored per sun direction (``SUN_BASES``); ``crown_rays``: crown
    hits trace one shadow ray per stored direction instead of the coarse 3-D grid;
    ``path_grid``: (columns, layers, ground columns) of the stored paths' grids (default
    ``PATH_GRID``)."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    path_grid = path_grid or PATH_GRID
    sd = sun_directions or SunDirections()
    sdirs = sd.directions()
    n2 = order * order
    n_in = max(n2, IRR_N2)
    nsun = sun_channels(len(sdirs), sun_basis)
    w = n2 + IRR_N2 * 3 + nsun  # the shader's channels (see _Shader)
    c = clustering.n_clusters
    if isinstance(members, bool) or int(members) != members or members < 1:
        raise LumifoliaError(f"relight members per cluster {members!r}: must be an integer ≥ 1")
    rows_hi = n2 - min(clustering.low_order**2, n2) if clustering.high is not None else 0
    ch = clustering.high.n_clusters if clustering.high is not None else 0
    threads = threads or min(os.cpu_count() or 1, 8)
    # accumulators (float64) + the result (float32) + the marches in flight (rays × channels,
    # about three copies each: escape rows, radiance, shading) — refused up front if too big
    need = (c * (n2 - rows_hi) + ch * rows_hi) * (w * 8 + (n_in * 3 + nsun) * 4)
    need += threads * 3 * 4 * _FLOATS_PER_CHUNK
    # and the sun grids (float32 per node, every direction held at once): the rings' and
    # the paths' (the bake's own 250k × 16 per direction is 16 MB; a day's 48 of them 770 MB)
    n_rings = sd.n_grid
    cells = lambda cols, layers: (cols + 2 * np.sqrt(cols) + 1) * layers * 4  # noqa: E731
    need += n_rings * (
        cells(grid_columns, grid_layers) * (not crown_rays) + cells(ground_columns, 1)
    )
    pc, pl, pg = path_grid
    need += (len(sdirs) - n_rings) * (cells(pc, pl) * (not crown_rays) + cells(pg, 1))
    check_memory(int(need), f"relight operator ({c} clusters, {len(sdirs)} sun directions)")
    from lumifolia.envlight.signature import stored_grids  # it imports this module

    rings = SunDirections(sd.elevations, sd.n_azimuth, (), sd.path_tolerance)
    rdirs = rings.directions()
    if (grid_columns, grid_layers, ground_columns) == (GRID_COLUMNS, GRID_LAYERS, GROUND_COLUMNS):
        (grid, values), ground = stored_grids(occ, scene, rings, grids)  # the signature's
    else:
        grid, values = (
            (None, None) if crown_rays else sun_grids(occ, scene, rdirs, grid_columns, grid_layers)
        )
        ground = sun_grids(occ, scene, rdirs, ground_columns, 1)
    groups = [(slice(0, len(rdirs)), (grid, values), ground)]
    if len(sdirs) > len(rdirs):  # the stored paths' directions: their own (finer) grids
        pdirs = sdirs[len(rdirs) :]
        pc, pl, pg = path_grid
        pgrid = (None, None) if crown_rays else sun_grids(occ, scene, pdirs, pc, pl)
        groups.append((slice(len(rdirs), len(sdirs)), pgrid, sun_grids(occ, scene, pdirs, pg, 1)))
    t_grid = time.perf_counter() - t0
    shader = _Shader(n2, groups, sdirs, sun_basis, occ if crown_rays else None)
    assert shader.width == w
    k = n_dirs
    dirs = fibonacci_sphere(k)
    ybasis = sh.eval_basis(dirs, order)
    esc_rows = np.zeros((k, w), np.float32)
    esc_rows[:, :n2] = ybasis
    pts, npts = sample_points(occ, multi_point)
    ids, take = representatives(clustering.labels, c, members)
    lo = n2
    hi = None
    if clustering.high is not None and clustering.low_order is not None:
        lo = min(clustering.low_order**2, n2)
        hi = clustering.high
    acc_lo = np.zeros((c, lo, w))
    wt_lo = 1.0 / np.maximum(take, 1)
    if hi is not None:
        acc_hi = np.zeros((hi.n_clusters, n2 - lo, w))
        counts = np.bincount(clustering.labels, minlength=c).astype(np.float64)
        hcounts = np.bincount(hi.labels, minlength=hi.n_clusters).astype(np.float64)
        # a representative stands for count/take members of its fine cluster, which is
        # nested in one coarse cluster: weights that make each coarse sum a member mean
        wt_hi = counts / np.maximum(take, 1) / np.maximum(hcounts[clustering.high_of_cluster], 1)

    chunk = max(1, _FLOATS_PER_CHUNK // (k * w))
    starts = list(range(0, len(ids), chunk))

    def work(s: int) -> tuple[np.ndarray, np.ndarray]:
        sub = ids[s : s + chunk]
        m = len(sub)
        point_idx = np.arange(k)[None, :] % npts[sub][:, None]
        o = pts[sub[:, None], point_idx].reshape(-1, 3)
        d = np.broadcast_to(dirs[None], (m, k, 3)).reshape(-1, 3)
        esc = np.broadcast_to(esc_rows[None], (m, k, w)).reshape(-1, w)
        rad = occ.march(o, d, np.repeat(sub, k), esc, shader).reshape(m, k, w)
        return sub, np.einsum("ka,mkw->maw", ybasis, rad, optimize=True) * (4.0 * np.pi / k)

    with (
        ThreadPoolExecutor(max_workers=threads) as pool,
        tqdm(
            total=len(ids), desc="relight operator", unit="plant", disable=not progress, leave=False
        ) as bar,
    ):
        for sub, op in pool.map(work, starts):
            lab = clustering.labels[sub]
            np.add.at(acc_lo, lab, op[:, :lo] * wt_lo[lab][:, None, None])
            if hi is not None:
                np.add.at(
                    acc_hi,
                    clustering.high_of_cluster[lab],
                    op[:, lo:] * wt_hi[lab][:, None, None],
                )
            bar.update(len(sub))

    def split(acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = acc.shape[1]
        sky = np.zeros((len(acc), rows, n_in, 3), np.float32)
        sky[:, :, :n2, :] = acc[:, :, :n2, None]
        sky[:, :, :IRR_N2, :] += acc[:, :, n2 : n2 + 27].reshape(len(acc), rows, IRR_N2, 3)
        # (M, rows, S', 3) → (M, S', rows, 3); S' = S, or 3 S (direction-major, then axis)
        sun = acc[:, :, n2 + 27 :].reshape(len(acc), rows, nsun // 3, 3)
        return sky, np.ascontiguousarray(sun.transpose(0, 2, 1, 3), dtype=np.float32)

    sky_lo, sun_lo = split(acc_lo)
    out = {"sky_lo": sky_lo, "sun_lo": sun_lo, "sky_hi": None, "sun_hi": None}
    if hi is not None:
        out["sky_hi"], out["sun_hi"] = split(acc_hi)
    out["stats"] = {
        "representatives": int(len(ids)),
        "members_per_cluster": int(members),
        "sun_directions": int(len(sdirs)),
        "sun_basis": sun_basis,
        "crown_shadow_rays": int(shader.shadow_rays) if crown_rays else None,
        "path_grid": list(path_grid) if len(groups) > 1 else None,
        "sun_grid_columns": int(grid.nx * grid.nz) if grid is not None else 0,
        "sun_grid_layers": int(grid.nl) if grid is not None else 0,
        "sun_ground_grid_columns": (
            int(ground[0].nx * ground[0].nz) if ground[0] is not None else 0
        ),
        "seconds_sun_grids": t_grid,
        "seconds": time.perf_counter() - t0,
    }
    return out
