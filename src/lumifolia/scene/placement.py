"""Placing plants: grid-accelerated, vectorised Poisson-disk sampling and instance transforms.

Poisson disk (min spacing r) by parallel dart throwing on a background grid of cell size
r/√2 (at most one point per cell). Cells are processed in 9 phases (cell index mod 3 in
x and z): candidates of one phase are ≥ 2 cells = √2·r apart, so they never conflict with
each other and each phase is one vectorised test against the accepted points in the 5×5
neighbouring cells. A few rounds give a near-maximal set; the requested density is then
reached by a random subset (a subset keeps the spacing). 100k points take well under a second.
"""

from __future__ import annotations

import numpy as np


def poisson_disk(
    rect: tuple[float, float, float, float],
    spacing: float,
    rng: np.random.Generator,
    rounds: int = 12,
    target: int | None = None,
    max_failures: int = 6,
) -> np.ndarray:
    """Near-maximal Poisson-disk points (M, 2) as (x, z) in rect = (x0, x1, z0, z1).

    Stops after the first full round that holds at least ``target`` points (a caller that
    wants fewer takes a random subset); a cell that failed ``max_failures`` times is taken
    as covered and not tried again.
    """
    x0, x1, z0, z1 = rect
    cell = spacing / np.sqrt(2.0)
    nx = max(int(np.ceil((x1 - x0) / cell)), 1)
    nz = max(int(np.ceil((z1 - z0) / cell)), 1)
    if nx * nz > 60_000_000:
        raise ValueError(f"placement grid too fine ({nx}×{nz} cells): raise the spacing")
    gx = np.full((nz + 4, nx + 4), np.nan, np.float64)  # 2-cell border of empty cells
    gz = np.full((nz + 4, nx + 4), np.nan, np.float64)
    ci, cj = np.meshgrid(np.arange(nz), np.arange(nx), indexing="ij")
    # the 5×5 block without its centre and corners: corner cells are ≥ r away anyway
    offsets = [
        (di, dj)
        for di in range(-2, 3)
        for dj in range(-2, 3)
        if (di, dj) != (0, 0) and abs(di) + abs(dj) < 4
    ]
    r2 = spacing * spacing
    phases = []
    for pi in range(3):
        for pj in range(3):
            sel = (ci % 3 == pi) & (cj % 3 == pj)
            phases.append([ci[sel] + 2, cj[sel] + 2, np.zeros(int(sel.sum()), np.int8)])
    total = 0
    for _ in range(rounds):
        placed = 0
        for ph in phases:
            ii, jj, fails = ph
            if ii.size == 0:
                continue
            px = x0 + (jj - 2 + rng.random(ii.size)) * cell
            pz = z0 + (ii - 2 + rng.random(ii.size)) * cell
            ok = (px <= x1) & (pz <= z1)
            for di, dj in offsets:
                qx = gx[ii + di, jj + dj]
                qz = gz[ii + di, jj + dj]
                ok &= ~(((qx - px) ** 2 + (qz - pz) ** 2) < r2)  # NaN (empty) compares False
            gx[ii[ok], jj[ok]] = px[ok]
            gz[ii[ok], jj[ok]] = pz[ok]
            placed += int(ok.sum())
            fails = fails + (~ok).astype(np.int8)
            keep = ~ok & (fails < max_failures)
            ph[0], ph[1], ph[2] = ii[keep], jj[keep], fails[keep]
        total += placed
        if placed == 0 or (target is not None and total >= target):
            break
    inner = (slice(2, -2), slice(2, -2))
    pts = np.stack([gx[inner].ravel(), gz[inner].ravel()], axis=1)
    return pts[~np.isnan(pts[:, 0])]


def instance_transforms(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, rotation_rad: np.ndarray, scale: np.ndarray
) -> np.ndarray:
    """world_from_object (N, 4, 4) float32: translate · rotate about +y · uniform scale."""
    n = len(x)
    c, s = np.cos(rotation_rad), np.sin(rotation_rad)
    m = np.zeros((n, 4, 4), np.float64)
    m[:, 0, 0] = c * scale
    m[:, 0, 2] = s * scale
    m[:, 1, 1] = scale
    m[:, 2, 0] = -s * scale
    m[:, 2, 2] = c * scale
    m[:, 0, 3], m[:, 1, 3], m[:, 2, 3] = x, y, z
    m[:, 3, 3] = 1.0
    return m.astype(np.float32)


def min_pairwise_distance(points: np.ndarray) -> float:
    """Smallest distance between two of the points (KD-tree), inf for fewer than two."""
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return float("inf")
    d, _ = cKDTree(points).query(points, k=2)
    return float(d[:, 1].min())
