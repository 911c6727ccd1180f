"""Recursive stems after Weber & Penn (1995), generated level by level, vectorised.

A level is a batch of M stems with the same number of segments n: polylines
(M, n+1, 3), radii (M, n+1), unit tangents and a parallel-transported normal
frame. Children of a level are placed along their parents at fractions t with
a phyllotactic azimuth (≈137.5° steps) and a down angle from the parent axis;
each child then grows segment by segment, its direction pulled towards +y by
a tropism term (negative = drooping) plus a seeded random wobble, which gives
curvature. Radii taper linearly from the base; children are thinner than their
parent at the attachment point. Tubes are meshed as rings of ``sides`` vertices
(plus a seam vertex so the bark UVs wrap).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 1.0, 0.0])


@dataclass
class StemBatch:
    points: np.ndarray  # (M, n+1, 3)
    radii: np.ndarray  # (M, n+1)
    tangents: np.ndarray  # (M, n+1, 3)
    normals: np.ndarray  # (M, n+1, 3) transported frame normal
    lengths: np.ndarray  # (M,)
    level: int

    @property
    def count(self) -> int:
        return int(self.points.shape[0])

    @property
    def segments(self) -> int:
        return int(self.points.shape[1] - 1)


@dataclass
class LevelSpec:
    """How one level's stems grow from their parents (angles in degrees).

    count: children per parent of maximal length (scaled by parent length / longest parent).
    start, end: fraction of the parent's length where children grow.
    length: child length relative to the parent's length (× shape factor at level 1).
    down, down_end: down angle from the parent axis at ``start`` and at ``end``.
    tropism: total pull towards +y over the stem (negative droops); wobble: random curvature.
    taper: tip radius = base radius × (1 - taper).
    """

    count: float
    start: float
    end: float
    length: float
    length_v: float = 0.15
    down: float = 50.0
    down_end: float | None = None
    down_v: float = 10.0
    rotate: float = 137.5
    rotate_v: float = 20.0
    tropism: float = 0.3
    wobble: float = 0.25
    segments: int = 4
    sides: int = 6
    radius_ratio: float = 0.8
    taper: float = 0.9
    min_radius: float = 0.003


def _norm(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _perp(d: np.ndarray) -> np.ndarray:
    a = np.where(np.abs(d[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0.0, 0, 1.0]))
    return _norm(np.cross(d, a))


def grow(
    base: np.ndarray,
    direction: np.ndarray,
    length: np.ndarray,
    radius: np.ndarray,
    segments: int,
    tropism: float | np.ndarray,
    wobble: float,
    taper: float,
    rng: np.random.Generator,
    level: int,
    flare: float = 0.0,
) -> StemBatch:
    """Grow M stems from ``base`` (M,3) along ``direction`` (M,3), segment by segment."""
    M, n = base.shape[0], segments
    seg = (length / n)[:, None]
    d = _norm(direction.astype(np.float64))
    trop = np.broadcast_to(np.asarray(tropism, np.float64), (M,))[:, None]
    pts = np.empty((M, n + 1, 3))
    dirs = np.empty((M, n, 3))
    pts[:, 0] = base
    # A persistent random bend direction per stem plus per-segment noise = smooth curvature.
    bend = _norm(np.cross(d, rng.standard_normal((M, 3))))
    for j in range(n):
        noise = _norm(np.cross(d, rng.standard_normal((M, 3))))
        d = _norm(d + trop / n * UP + wobble / np.sqrt(n) * (0.6 * bend + 0.4 * noise))
        dirs[:, j] = d
        pts[:, j + 1] = pts[:, j] + seg * d
    tang = np.empty((M, n + 1, 3))
    tang[:, 0] = dirs[:, 0]
    tang[:, n] = dirs[:, -1]
    if n > 1:
        tang[:, 1:n] = _norm(dirs[:, :-1] + dirs[:, 1:])
    nrm = np.empty_like(tang)
    cur = _perp(tang[:, 0])
    for j in range(n + 1):
        cur = _norm(cur - np.sum(cur * tang[:, j], axis=1, keepdims=True) * tang[:, j])
        nrm[:, j] = cur
    s = np.linspace(0.0, 1.0, n + 1)[None, :]
    rad = radius[:, None] * (1.0 - taper * s)
    if flare > 0:
        rad = rad * (1.0 + flare * np.clip(1.0 - s / 0.08, 0.0, 1.0) ** 2)
    return StemBatch(pts, rad, tang, nrm, np.asarray(length, np.float64), level)


def sample_along(parent: StemBatch, pidx: np.ndarray, t: np.ndarray):
    """Position, tangent, frame normal and radius of parents ``pidx`` at fractions ``t``."""
    n = parent.segments
    x = np.clip(t, 0.0, 1.0) * n
    j = np.minimum(np.floor(x).astype(int), n - 1)
    f = (x - j)[:, None]
    P = parent.points[pidx, j] * (1 - f) + parent.points[pidx, j + 1] * f
    T = _norm(parent.tangents[pidx, j] * (1 - f) + parent.tangents[pidx, j + 1] * f)
    N = parent.normals[pidx, j] * (1 - f) + parent.normals[pidx, j + 1] * f
    N = _norm(N - np.sum(N * T, axis=1, keepdims=True) * T)
    R = parent.radii[pidx, j] * (1 - f[:, 0]) + parent.radii[pidx, j + 1] * f[:, 0]
    return P, T, N, R


def child_directions(
    T: np.ndarray, N: np.ndarray, azimuth: np.ndarray, down_deg: np.ndarray
) -> np.ndarray:
    B = np.cross(T, N)
    phi = np.radians(azimuth)[:, None]
    side = np.cos(phi) * N + np.sin(phi) * B
    a = np.radians(down_deg)[:, None]
    return _norm(np.cos(a) * T + np.sin(a) * side)


def place_children(
    parent: StemBatch, spec: LevelSpec, rng: np.random.Generator, density: float = 1.0
):
    """Parent index, fraction t, and azimuth of each child (counts ∝ parent length)."""
    rel = parent.lengths / max(float(parent.lengths.max()), 1e-12)
    k = np.floor(spec.count * density * rel + rng.uniform(0, 1, parent.count)).astype(int)
    k = np.maximum(k, 0)
    pidx = np.repeat(np.arange(parent.count), k)
    if pidx.size == 0:
        return pidx, np.zeros(0), np.zeros(0)
    # index of each child within its parent, evenly spread with jitter
    first = np.repeat(np.cumsum(k) - k, k)
    i = np.arange(pidx.size) - first
    kk = np.repeat(k, k)
    u = (i + 0.5 + rng.uniform(-0.35, 0.35, pidx.size)) / kk
    t = spec.start + (spec.end - spec.start) * u
    az = (
        i * spec.rotate
        + rng.uniform(-spec.rotate_v, spec.rotate_v, pidx.size)
        + np.repeat(rng.uniform(0, 360, parent.count), k)
    )
    return pidx, t, az


def grow_children(
    parent: StemBatch, spec: LevelSpec, rng: np.random.Generator, length_of, density: float = 1.0
) -> StemBatch | None:
    """The next level: children placed by ``place_children``; ``length_of(pidx, t, rng)``
    gives their lengths in metres."""
    pidx, t, az = place_children(parent, spec, rng, density)
    if pidx.size == 0:
        return None
    P, T, N, R = sample_along(parent, pidx, t)
    down_end = spec.down if spec.down_end is None else spec.down_end
    u = (t - spec.start) / max(spec.end - spec.start, 1e-9)
    down = spec.down + (down_end - spec.down) * u + rng.uniform(-spec.down_v, spec.down_v, t.size)
    D = child_directions(T, N, az, down)
    L = np.maximum(length_of(pidx, t, rng), 1e-3)
    scaled = R * spec.radius_ratio * (L / parent.lengths[pidx]) ** 0.7
    rad = np.minimum(R * 0.85, np.maximum(spec.min_radius, scaled))
    # start slightly inside the parent so that the joint is closed
    base = P - D * (R[:, None] * 0.5)
    return grow(
        base, D, L, rad, spec.segments, spec.tropism, spec.wobble, spec.taper, rng, parent.level + 1
    )


def tube_mesh(b: StemBatch, sides: int):
    """Positions, normals, uvs, faces of all stems of a batch as open tubes.

    u goes once around the stem (0..1), v runs along it in units of 4π·r_base so the bark
    texture (twice as tall as wide) keeps square texels on every stem.
    """
    M, n1 = b.points.shape[:2]
    theta = np.linspace(0.0, 2 * np.pi, sides + 1)
    Bv = np.cross(b.tangents, b.normals)
    c, s = np.cos(theta), np.sin(theta)
    radial = (
        c[None, None, :, None] * b.normals[:, :, None, :]
        + s[None, None, :, None] * Bv[:, :, None, :]
    )  # (M, n+1, sides+1, 3)
    pos = b.points[:, :, None, :] + b.radii[:, :, None, None] * radial
    seglen = np.linalg.norm(np.diff(b.points, axis=1), axis=2)
    arc = np.concatenate([np.zeros((M, 1)), np.cumsum(seglen, axis=1)], axis=1)
    vscale = 1.0 / (4 * np.pi * np.maximum(b.radii[:, :1], 1e-4))
    uv = np.empty((M, n1, sides + 1, 2))
    uv[..., 0] = theta[None, None, :] / (2 * np.pi)
    uv[..., 1] = (arc * vscale)[:, :, None]
    per = n1 * (sides + 1)
    ring = sides + 1
    jj, kk = np.meshgrid(np.arange(n1 - 1), np.arange(sides), indexing="ij")
    a = (jj * ring + kk).ravel()
    quad = np.stack([a, a + 1, a + ring + 1, a + ring], axis=1)
    tris = np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]], axis=0)  # CCW outside
    faces = (tris[None, :, :] + (np.arange(M) * per)[:, None, None]).reshape(-1, 3)
    return (pos.reshape(-1, 3), radial.reshape(-1, 3), uv.reshape(-1, 2), faces)
