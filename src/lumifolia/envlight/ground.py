"""Terrain transfer: per terrain vertex, the SH transfer of sky light occluded by plants, terrain.

T_v = Σ_k T(d_k) max(n_v·d_k, 0) Y(d_k) · 2π/K over K directions of a Fibonacci
hemisphere about +y (default 64), T the transmittance towards d_k (terrain opaque, each crown proxy
crossed lets 1 − α through), so E_v = T_v · L_sky is the vertex's irradiance from the
residual sky with the plants' and the terrain's shadowing: the ground under a tree
is darker in indirect light too. Visibility only — light bounced from plants onto the
ground is left out (it is small next to the open sky it replaces). Directions below the
horizon carry no weight; on slopes the lower side of the normal's hemisphere hits terrain
anyway. The sun's direct light on the ground is the renderer's shadow map.

Per-vertex values are *hat-weighted averages*, not point samples: the renderer interpolates
T_v linearly across each triangle, so a vertex's value stands for the whole region its hat
function φ_v covers. T_v = ∫ φ_v T dA / ∫ φ_v dA, by a piecewise-linear quadrature on an
m × m barycentric lattice per triangle (m = ⌈longest edge / h⌉, h ≈ half the smallest
crown radius, extra points capped near the vertex count). Where triangles are small next
to the crowns (m = 1) this is the point sample at the vertex, as before; on a coarse mesh
it keeps a crown's small shadow from being smeared over the whole triangle fan
(backlit-shrub: a 3×3 vertex ground of 30 m with the shrub on the centre vertex lost
10–13 % of the open sky over most of the visible ground). It conserves ∫ E dA over the
terrain. Flat (+y) normals get an exact clamped-cosine control variate (see
:func:`_point_transfer`).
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


# Lattice points beyond the vertices: at most max(EXTRA_PER_VERTEX × V, MIN_EXTRA_POINTS), so
# the quadrature costs at most about twice the vertex samples (the default meadow's 2 m grid
# with 0.25 m grass would want 7M: it stays at vertex samples, m = 1; a 3×3 test ground of
# 30 m gets the full lattice, ~7k points, 0.5 s).
EXTRA_PER_VERTEX = 1.0
MIN_EXTRA_POINTS = 20_000


def sample_spacing(occ: OcclusionScene, min_h: float = 0.25) -> float:
    """Lattice spacing h: half the smallest world crown radius (no plants: ∞, vertices only)."""
    if occ.n_instances == 0:
        return float("inf")
    return max(min_h, 0.5 * float(np.min(np.minimum(occ.a, occ.b))))


def _lattice(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric lattice (i/m, j/m, k/m), i+j+k = m, without the 3 corners, and its
    piecewise-linear quadrature weights / triangle area (6, 3 incident sub-triangles
    for interior, edge points; each gives 1/(3m²))."""
    ij = [(i, j) for i in range(m + 1) for j in range(m + 1 - i)]
    b = np.array([(i, j, m - i - j) for i, j in ij], np.float64) / m
    corner = (b == 1.0).any(1)
    b = b[~corner]
    interior = (b > 0).all(1)
    w = np.where(interior, 6.0, 3.0) / (3.0 * m * m)
    return b, w


def lattice_points(tri, nrms, faces, area, m) -> tuple[list, list, list, list, list]:
    """The lattice points of every face subdivided m > 1 times, one array per subdivision:
    (positions, normals interpolated from the vertices', quadrature weights, face index,
    barycentrics) lists."""
    sp, sn, sw, sf, sb = [], [], [], [], []
    for mm in np.unique(m[m > 1]):
        fi = np.flatnonzero(m == mm)
        b, w = _lattice(int(mm))
        sp.append(np.einsum("pk,fkc->fpc", b, tri[fi]).reshape(-1, 3))
        nn = np.einsum("pk,fkc->fpc", b, nrms[faces[fi]]).reshape(-1, 3)
        sn.append(nn / np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12))
        sw.append((area[fi, None] * w[None]).ravel())
        sf.append(np.repeat(fi, len(b)))
        sb.append(np.tile(b, (len(fi), 1)))
    return sp, sn, sw, sf, sb


def terrain_transfer_with(
    occ: OcclusionScene,
    scene: Scene,
    order: int = 5,
    n_dirs: int = 64,
    chunk: int = 8192,
    threads: int | None = None,
    spacing: float | None = None,
    max_extra_points: int | None = None,
) -> np.ndarray:
    """(V, n²) float32 hat-weighted transfer vectors of the terrain vertices (see module
    docstring). ``spacing``: lattice spacing h (default :func:`sample_spacing`)."""
    t = scene.terrain
    if t is None:
        return np.zeros((0, order * order), np.float32)
    pts = t.positions.astype(np.float64)
    nrms = t.normals.astype(np.float64)
    point = _point_transfer(occ, pts, nrms, order, n_dirs, chunk, threads)
    h = sample_spacing(occ) if spacing is None else float(spacing)
    faces = t.faces.astype(np.int64)
    tri = pts[faces]  # (F, 3, 3)
    edge = np.max(
        np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1
    )  # longest edge per face
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    m = np.ones(len(faces), np.int64) if not np.isfinite(h) else np.ceil(edge / h).astype(np.int64)
    m = np.maximum(m, 1)
    if max_extra_points is None:
        max_extra_points = max(int(EXTRA_PER_VERTEX * len(pts)), MIN_EXTRA_POINTS)
    extra = lambda mm: ((mm + 1) * (mm + 2) // 2 - 3).sum()  # noqa: E731
    if extra(m) > max_extra_points:  # coarsen uniformly to stay in budget
        f = np.sqrt(max_extra_points / max(extra(m), 1))
        m = np.maximum(np.floor(m * f).astype(np.int64), 1)
    if (m == 1).all():
        return point
    # hat-weighted sums: Σ_p w_p λ_v(p) T(p), denominators ∫φ_v = Σ_t A_t / 3
    num = np.zeros_like(point, dtype=np.float64)
    den = np.zeros(len(pts), np.float64)
    np.add.at(den, faces.ravel(), np.repeat(area / 3.0, 3))
    w_corner = area[:, None] / (3.0 * m[:, None] ** 2)  # (F, 1): a corner's own sub-triangle
    np.add.at(num, faces.ravel(), (np.repeat(w_corner.ravel(), 3)[:, None] * point[faces.ravel()]))
    sp, sn, sw, sf, sb = lattice_points(tri, nrms, faces, area, m)
    tp = _point_transfer(occ, np.concatenate(sp), np.concatenate(sn), order, n_dirs, chunk, threads)
    sw_, sf_, sb_ = np.concatenate(sw), np.concatenate(sf), np.concatenate(sb)
    for k in range(3):
        np.add.at(num, faces[sf_, k], (sw_ * sb_[:, k])[:, None] * tp)
    # corners of m = 1 faces were counted with weight A/3 above (w_corner, m = 1): consistent
    return (num / np.maximum(den, 1e-30)[:, None]).astype(np.float32)


def _point_transfer(
    occ: OcclusionScene,
    pos: np.ndarray,
    nrm: np.ndarray,
    order: int,
    n_dirs: int,
    chunk: int,
    threads: int | None,
) -> np.ndarray:
    """(P, n²) point-sampled transfer at surface points ``pos`` with normals ``nrm``."""
    dirs = fibonacci_hemisphere(n_dirs)
    ybasis = sh.eval_basis(dirs, order)  # (K, n²)
    v = len(pos)
    out = np.zeros((v, order * order), np.float32)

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
    # Control variate where the normal is +y (the sampled hemisphere is then exactly the
    # cosine lobe's): T = CC(n) − Σ (1 − T_k) cos Y w, i.e. add the quadrature error of the
    # unoccluded lobe, so open flat ground gets the clamped cosine exactly (64 directions
    # alone: 0.01 in the coefficients, 5e-4 in irradiance). Tilted normals keep Σ T_k cos Y w
    # (their lobe reaches below the horizon, which carries no weight).
    flat = nrm[:, 1] > 1.0 - 1e-9
    if flat.any():
        up = np.array([[0.0, 1.0, 0.0]])
        lobe = (np.maximum(dirs @ up[0], 0.0) @ ybasis) * (2 * np.pi / n_dirs)
        out[flat] += (sh.clamped_cosine_coeffs(up, order)[0] - lobe).astype(np.float32)
    return out
