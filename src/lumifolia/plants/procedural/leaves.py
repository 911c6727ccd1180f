"""Leaves as cut-out quads along twigs.

Each leaf is one quad (two triangles) whose texture cell holds one leaf outline
in alpha. Leaves sit along the outer part of a twig, alternating sides with a
little jitter (distichous, as in beech) and leaning away from the twig by the
petiole angle; the blade is turned to face up and out of the crown (leaves
orient towards light), with seeded random tilt.
"""

from __future__ import annotations

import numpy as np

from lumifolia.plants.procedural.stems import UP, StemBatch, _norm, child_directions, sample_along
from lumifolia.plants.textures import atlas_cell_uv


def leaf_quads(
    twigs: StemBatch,
    rng: np.random.Generator,
    *,
    per_twig: float,
    size: float,
    size_v: float = 0.2,
    start: float = 0.2,
    petiole_angle: float = 50.0,
    azimuth_step: float = 180.0,
    up_bias: float = 1.0,
    outward_bias: float = 0.6,
    tilt_noise: float = 0.5,
    center=(0.0, 0.0, 0.0),
    aspect: float = 1.0,
    cells: int = 4,
    cell_uv: bool = True,
):
    """Positions, normals, uvs, faces and quad areas of all leaves on a batch of twigs.

    ``size`` is the quad length (m); the quad is ``aspect × size`` wide. With ``cell_uv``
    each quad maps to one random cell of a 2×2 atlas (tip at the cell top), else to [0,1]².
    """
    rel = twigs.lengths / max(float(twigs.lengths.max()), 1e-12)
    k = np.floor(per_twig * rel + rng.uniform(0, 1, twigs.count)).astype(int)
    pidx = np.repeat(np.arange(twigs.count), np.maximum(k, 0))
    m = pidx.size
    if m == 0:
        z3, z2 = np.zeros((0, 3), np.float32), np.zeros((0, 2), np.float32)
        return z3, z3, z2, np.zeros((0, 3), np.int64), np.zeros(0)
    first = np.repeat(np.cumsum(k) - k, k)
    i = np.arange(m) - first
    kk = np.repeat(k, k)
    t = start + (1.0 - start) * (i + 0.5 + rng.uniform(-0.3, 0.3, m)) / kk
    P, T, N, _ = sample_along(twigs, pidx, np.clip(t, 0.0, 1.0))
    az = i * azimuth_step + rng.uniform(-25, 25, m) + np.repeat(rng.uniform(0, 360, twigs.count), k)
    a = child_directions(T, N, az, petiole_angle + rng.uniform(-15, 15, m))
    outward = P - np.asarray(center)[None, :]
    outward[:, 1] = 0.0
    outward = _norm(outward)
    want = up_bias * UP + outward_bias * outward + tilt_noise * rng.standard_normal((m, 3))
    n = want - np.sum(want * a, axis=1, keepdims=True) * a
    n = _norm(np.where(np.linalg.norm(n, axis=1, keepdims=True) < 1e-6, _norm(np.cross(a, N)), n))
    side = np.cross(a, n)
    L = size * (1.0 + size_v * rng.uniform(-1, 1, m))[:, None]
    W = aspect * L
    c0 = P - side * W / 2
    c1 = P + side * W / 2
    c2 = c1 + a * L
    c3 = c0 + a * L
    pos = np.stack([c0, c1, c2, c3], axis=1).reshape(-1, 3)
    nrm = np.repeat(n, 4, axis=0)
    if cell_uv:
        cell = rng.integers(0, cells, m)
        o = atlas_cell_uv(cell)
        h = 0.5
    else:
        o = np.zeros((m, 2), np.float32)
        h = 1.0
    local = np.array([[0, h], [h, h], [h, 0], [0, 0]], np.float32)
    uv = (o[:, None, :] + local[None]).reshape(-1, 2)
    base = (np.arange(m) * 4)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=0)
    faces = faces.reshape(2, m, 3).transpose(1, 0, 2).reshape(-1, 3)
    area = (L * W)[:, 0]
    return pos, nrm, uv, faces, area
