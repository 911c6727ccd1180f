"""The terrain transfer per tile: memory bounded by a tile, not by the landscape.

``envlight.ground.terrain_transfer_with`` traces every terrain sample (the vertices and the
hat-function lattice points) in one occlusion scene holding every plant's crown proxy: on
meadow_1m that is 20M proxy triangles in one process (3.4 GiB), growing with the instances.
Here the samples are cut into square tiles of ``TILE_SIZE`` metres (on a grid anchored at the
terrain's lower corner); a tile task traces its own samples in an occlusion scene of the
terrain (whole: it is the same for every tile and small next to the plants) plus the plants
within ``HALO`` metres of the tile, and caches its samples' point transfers in
``<cache>/envlight/terrain-tile-<hash>.npz``. The driver reduces the point transfers to the
per-vertex hat-weighted averages exactly as ``terrain_transfer_with`` does (the same lattice,
the same sums in the same order: :func:`samples` and :func:`assemble` mirror it line for line,
because ``ground.py`` computes its samples and sums inside one function that also traces).

The tiling is part of the algorithm: whichever engine runs the tasks, the same tiles give the
same arrays. Against the untiled transfer it differs only by the plants beyond the halo (a ray
that would have crossed a far crown sees the sky): measured in docs/scaling.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, load_npz_or_heal
from lumifolia.envlight import tiles as tl
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.envlight.ground import (
    EXTRA_PER_VERTEX,
    MIN_EXTRA_POINTS,
    _point_transfer,
    lattice_points,
)
from lumifolia.envlight.prepare import TERRAIN_VERSION
from lumifolia.scene.types import Scene

VERSION = "terrain-tiles-1"
TILE_SIZE = 200.0  # metres, as the lighting's tiles
# metres of plants around a tile. Measured against the untiled transfer on the default meadow
# (100 m tiles; vertices' irradiance under a uniform sky, relative; docs/bake.md,
# benchmarks/bench_scaling.py terrain-halo): mean / p99 / max 19 / 150 / 380 % with no halo,
# 1.1 / 6.0 / 14 % at 25 m, 0.15 / 1.1 / 4.0 % at 50 m, 0.011 / 0.23 / 1.3 % at 100 m. Missing
# crowns only let sky in (brighter, never darker). 50 m, the lighting's halo: a tenth of the 64
# directions' own error (64 vs 256: mean 2.9 %, p99 13 %), at 2.25× the tile's plants in its
# occlusion scene (100 m: 4×). meadow_100k (200 m tiles): 1.2 / 32 / 46 % with no halo,
# 0.094 / 0.80 / 1.1 % at 50 m, 0.024 / 0.31 / 0.93 % at 100 m.
HALO = 50.0
CHUNK = 8192  # rays are traced in chunks of this many samples (as terrain_transfer_with)


@dataclass
class Samples:
    """Every point the terrain transfer traces: the V vertices first, then the lattice points
    of faces subdivided m > 1 times (``sw`` their quadrature weights, ``sf`` their face,
    ``sb`` their barycentric coordinates), with what the hat-weighted reduction needs."""

    pts: np.ndarray  # (P, 3) float64
    nrm: np.ndarray  # (P, 3) float64, unit
    n_vertices: int
    faces: np.ndarray  # (F, 3) int64
    area: np.ndarray  # (F,)
    m: np.ndarray  # (F,) subdivisions per face
    sw: np.ndarray
    sf: np.ndarray
    sb: np.ndarray


def sample_spacing(scene: Scene, proxies: dict, min_h: float = 0.25) -> float:
    """``ground.sample_spacing`` of the whole scene's occlusion scene, from the transforms alone
    (half the smallest world crown radius; no plants: ∞), so no task builds the whole scene."""
    smallest = np.inf
    for ps in scene.species:
        if ps.count == 0:
            continue
        pr = proxies[ps.name]
        s = np.linalg.norm(ps.world_from_object.astype(np.float64)[:, :3, 0], axis=1)
        smallest = min(smallest, float(np.min(np.minimum(s * pr.a, s * pr.b))))
    if not np.isfinite(smallest):
        return float("inf")
    return max(min_h, 0.5 * smallest)


def samples(scene: Scene, h: float, max_extra_points: int | None = None) -> Samples:
    """The sample points of ``terrain_transfer_with`` for lattice spacing ``h`` (its code)."""
    t = scene.terrain
    pts = t.positions.astype(np.float64)
    nrms = t.normals.astype(np.float64)
    faces = t.faces.astype(np.int64)
    tri = pts[faces]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    m = np.ones(len(faces), np.int64) if not np.isfinite(h) else np.ceil(edge / h).astype(np.int64)
    m = np.maximum(m, 1)
    if max_extra_points is None:
        max_extra_points = max(int(EXTRA_PER_VERTEX * len(pts)), MIN_EXTRA_POINTS)
    extra = lambda mm: ((mm + 1) * (mm + 2) // 2 - 3).sum()  # noqa: E731
    if extra(m) > max_extra_points:
        f = np.sqrt(max_extra_points / max(extra(m), 1))
        m = np.maximum(np.floor(m * f).astype(np.int64), 1)
    sp, sn, sw, sf, sb = lattice_points(tri, nrms, faces, area, m)
    sp, sn = [pts] + sp, [nrms] + sn  # the vertices first, then the lattice
    cat = lambda xs, shape, dt: np.concatenate(xs) if xs else np.zeros(shape, dt)  # noqa: E731
    return Samples(
        np.concatenate(sp),
        np.concatenate(sn),
        len(pts),
        faces,
        area,
        m,
        cat(sw, (0,), np.float64),
        cat(sf, (0,), np.int64),
        cat(sb, (0, 3), np.float64),
    )


def assemble(s: Samples, values: np.ndarray) -> np.ndarray:
    """(V, n²) float32 hat-weighted transfer from the samples' point transfers ``values``
    (P, n²): the reduction of ``terrain_transfer_with``, in its order."""
    point = values[: s.n_vertices]
    if (s.m == 1).all():
        return point.astype(np.float32)
    tp = values[s.n_vertices :]
    faces, area, m = s.faces, s.area, s.m
    num = np.zeros_like(point, dtype=np.float64)
    den = np.zeros(s.n_vertices, np.float64)
    np.add.at(den, faces.ravel(), np.repeat(area / 3.0, 3))
    w_corner = area[:, None] / (3.0 * m[:, None] ** 2)
    np.add.at(num, faces.ravel(), (np.repeat(w_corner.ravel(), 3)[:, None] * point[faces.ravel()]))
    for k in range(3):
        np.add.at(num, faces[s.sf, k], (s.sw * s.sb[:, k])[:, None] * tp)
    return (num / np.maximum(den, 1e-30)[:, None]).astype(np.float32)


@dataclass
class TerrainTile:
    """One tile: ``index`` (ix, iz); ``samples`` its sample points (indices into
    ``Samples.pts``, ascending); ``members`` the instances within the halo (flat scene order)."""

    index: tuple[int, int]
    samples: np.ndarray
    members: np.ndarray


def plan(
    pts: np.ndarray,
    instance_xz: np.ndarray,
    origin: np.ndarray,
    tile_size: float = TILE_SIZE,
    halo: float = HALO,
) -> list[TerrainTile]:
    """Non-empty tiles of the sample points ``pts`` (P, 3) on a grid anchored at ``origin``
    (x, z), in (iz, ix) order, each with the instances (N, 2 positions) within ``halo``."""
    if halo < 0 or halo > tile_size:
        raise ValueError(f"halo {halo} m must lie in [0, tile size {tile_size} m]")
    xz = np.asarray(pts, np.float64)[:, [0, 2]]
    ij = np.floor((xz - origin) / tile_size).astype(np.int64)
    # samples on the far edge (a terrain of whole tiles) belong to the last tile, not a new one
    last = np.maximum(np.ceil((xz.max(0) - origin) / tile_size).astype(np.int64) - 1, 0)
    ij = np.clip(ij, 0, last)
    # instances binned on the same grid
    # (clamped at −1: an instance further below the origin is beyond any halo ≤ tile_size, and
    # the bounds test below drops it)
    iij = np.maximum(np.floor((instance_xz - origin) / tile_size).astype(np.int64), -1)
    nx = int(max(ij[:, 0].max(initial=0), iij[:, 0].max(initial=0))) + 2
    off = 1  # bins shifted by one so that instances just below the origin have a bin
    flat_i = (iij[:, 1] + off) * (nx + off) + iij[:, 0] + off
    order = np.argsort(flat_i, kind="stable")
    keys, starts = np.unique(flat_i[order], return_index=True)
    ends = np.append(starts[1:], len(order))
    bins = {int(k): order[s:e] for k, s, e in zip(keys, starts, ends)}
    flat = ij[:, 1] * nx + ij[:, 0]
    sorder = np.argsort(flat, kind="stable")
    skeys, sstarts = np.unique(flat[sorder], return_index=True)
    sends = np.append(sstarts[1:], len(sorder))
    tiles = []
    for k, s, e in zip(skeys, sstarts, sends):
        ix, iz = int(k) % nx, int(k) // nx
        near = [
            bins[b]
            for dz in (-1, 0, 1)
            for dx in (-1, 0, 1)
            if (b := (iz + dz + off) * (nx + off) + ix + dx + off) in bins
        ]
        cand = np.concatenate(near) if near else np.zeros(0, np.int64)
        x0, z0 = origin + np.array([ix, iz]) * tile_size
        p = instance_xz[cand]
        inside = (
            (p[:, 0] >= x0 - halo)
            & (p[:, 0] <= x0 + tile_size + halo)
            & (p[:, 1] >= z0 - halo)
            & (p[:, 1] <= z0 + tile_size + halo)
        )
        tiles.append(TerrainTile((ix, iz), np.sort(sorder[s:e]), np.sort(cand[inside])))
    return tiles


def base_key(base: Scene, proxies: dict, order: int, n_dirs: int, tile_size, halo) -> str:
    """Hash of what every terrain tile shares: settings, terrain, the species' proxies."""
    h = Hasher().add_json(
        {
            "version": VERSION,
            "terrain_version": TERRAIN_VERSION,
            "order": order,
            "n_dirs": n_dirs,
            "tile_size": tile_size,
            "halo": halo,
            "chunk": CHUNK,
        }
    )
    t = base.terrain
    for a in (t.positions, t.faces, t.normals):
        h.add_array(a)
    for ps in base.species:
        pr = proxies[ps.name]
        h.add_json([ps.name, pr.center.tolist(), pr.a, pr.b, pr.opacity])
    return h.hexdigest()


def tile_key(key0: str, xforms: list[np.ndarray], pts: np.ndarray, nrm: np.ndarray) -> str:
    h = Hasher().add_json(key0)
    for x in xforms:
        h.add_array(np.asarray(x, np.float32))
    return h.add_array(pts).add_array(nrm).hexdigest()


def compute_tile(
    base: Scene,
    proxies: dict,
    xforms: list[np.ndarray],
    pts: np.ndarray,
    nrm: np.ndarray,
    order: int,
    n_dirs: int,
    key: str,
    cache_dir: str,
    threads: int | None = None,
) -> dict:
    """One terrain tile task: the point transfers (S, n²) float32 of its samples, cached.

    Its occlusion scene is the terrain and the tile's members (``xforms`` per species): the
    memory is the tile's, whatever the landscape's size."""
    from pathlib import Path

    path = Path(cache_dir) / f"terrain-tile-{key[:32]}.npz"
    data = load_npz_or_heal(path, "terrain tile cache")
    if data is not None and "hash" in data and str(data["hash"]) == key and "transfer" in data:
        return {"transfer": data["transfer"], "cached": True, "path": str(path)}
    occ = OcclusionScene(tl.tile_scene(base, xforms), proxies, "proxy")
    if occ.n_instances == 0:
        # OcclusionScene (proxy mode) indexes its per-instance opacity at every hit, also the
        # terrain's (with instance 0): with no plants that array is empty. Its value is never
        # used for terrain hits, so one entry makes the empty tile work (fix belongs in
        # envlight/geometry.py, reported).
        occ.opacity = np.ones(1)
    tv = _point_transfer(occ, pts, nrm, order, n_dirs, CHUNK, threads)
    atomic_save_npz(path, transfer=tv, hash=np.array(key))
    return {"transfer": tv, "cached": False, "path": str(path)}
