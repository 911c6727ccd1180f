"""Ground to the horizon: a far skirt around a terrain grid and the horizon plane beyond it.

The skirt is a ring of coarse triangles from the terrain's edge outwards (rings spaced
geometrically out to ``reach`` metres), its heights extrapolated from the edge: each
radial line starts at its edge vertex's height and eases to the mean edge height, so a
ridge cut by the grid's edge slopes away instead of ending in a cliff. Albedo and ground
class weights ease the same way towards the edge means. Beyond the skirt (and beyond the
camera's far plane) the sky pass draws the horizon plane analytically at the skirt's outer
height with the same mean albedo (:class:`HorizonPlane`), so no sky shows below the horizon
at any distance.

The skirt is drawn by the renderer only: the bake never sees it, so it changes no plant's
environment and no terrain transfer (it is open ground lit by the open sky).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.ground.blend import weights_from_slope
from lumifolia.scene.types import Terrain

DEFAULT_REACH_M = 6000.0  # skirt width beyond the grid's edge
DEFAULT_RINGS = 14


@dataclass(frozen=True)
class HorizonPlane:
    """The ground beyond the skirt: a plane at ``height`` of ``albedo`` (linear RGB)."""

    height: float
    albedo: tuple[float, float, float]


@dataclass
class Skirt:
    """The skirt mesh (a Terrain without a height grid of its own) and its class weights."""

    terrain: Terrain
    weights: np.ndarray  # (V, 4) ground-class weights per vertex
    horizon: HorizonPlane


def edge_loop(terrain: Terrain) -> np.ndarray:
    """Indices of the grid's boundary vertices, counter-clockwise seen from above (+y):
    the first row left to right, down the last column, the last row back, up the first
    column. The terrain's vertices are row-major (row = z, column = x)."""
    rows, cols = terrain.heights.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    return np.concatenate([idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]]).astype(
        np.int64
    )


def _ease(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def terrain_weights(terrain: Terrain) -> np.ndarray:
    """(V, 4) class weights of the terrain's vertices: the land-cover raster's where the
    scene gave one (``terrain.ground_weights``), else from slope."""
    if terrain.ground_weights is not None:
        return np.asarray(terrain.ground_weights, np.float64)
    from lumifolia.terrain import slope_degrees

    p = np.asarray(terrain.positions, np.float64)
    return weights_from_slope(slope_degrees(terrain, p[:, 0], p[:, 2]))


def build_skirt(
    terrain: Terrain, reach: float = DEFAULT_REACH_M, rings: int = DEFAULT_RINGS
) -> Skirt:
    """The skirt around ``terrain`` out to ``reach`` metres beyond its edge.

    Ring k lies at s_k = first·(reach/first)^((k-1)/(rings-1)) beyond the edge along the
    direction from the grid's centre through the edge vertex (the grid is convex, so the
    radial lines never cross), first = 2 grid spacings. Ring 0 is the edge itself (the
    same positions as the terrain's boundary vertices: no crack).
    """
    loop = edge_loop(terrain)
    p_edge = np.asarray(terrain.positions, np.float64)[loop]
    m = p_edge.shape[0]
    rows, cols = terrain.heights.shape
    x0, z0 = float(terrain.origin[0]), float(terrain.origin[1])
    centre = np.array(
        [x0 + (cols - 1) * terrain.spacing / 2, z0 + (rows - 1) * terrain.spacing / 2]
    )
    radial = p_edge[:, [0, 2]] - centre
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-9)
    first = 2.0 * terrain.spacing
    reach = max(float(reach), 2.0 * first)
    s = np.concatenate([[0.0], first * (reach / first) ** np.linspace(0.0, 1.0, rings)])
    ease = _ease(s / reach * 2.0)  # reaches the means at half the reach, flat beyond
    h_edge = p_edge[:, 1]
    h_mean = float(h_edge.mean())
    alb_edge = np.asarray(terrain.albedo, np.float64)[loop]
    alb_mean = alb_edge.mean(0)
    w_edge = terrain_weights(terrain)[loop]
    w_mean = w_edge.mean(0)

    k = s.size
    xz = p_edge[None, :, [0, 2]] + s[:, None, None] * radial[None]  # (k, m, 2)
    y = h_edge[None] * (1 - ease[:, None]) + h_mean * ease[:, None]
    pos = np.concatenate([xz[..., :1], y[..., None], xz[..., 1:]], -1).reshape(-1, 3)
    albedo = (alb_edge[None] * (1 - ease[:, None, None]) + alb_mean * ease[:, None, None]).reshape(
        -1, 3
    )
    weights = (w_edge[None] * (1 - ease[:, None, None]) + w_mean * ease[:, None, None]).reshape(
        -1, 4
    )
    # quads between ring r and r + 1, edge vertex i and i + 1 (the loop wraps)
    r, i = np.meshgrid(np.arange(k - 1), np.arange(m), indexing="ij")
    a = (r * m + i).ravel()
    b = (r * m + (i + 1) % m).ravel()
    c = a + m
    d = b + m
    # the loop runs counter-clockwise seen from above, rings go outwards: (a, c, b) and
    # (b, c, d) turn counter-clockwise seen from +y like the terrain's own triangles
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)]).astype(np.int32)
    normals = _vertex_normals(pos, faces)
    weights = weights.astype(np.float32)
    t = Terrain(
        positions=pos.astype(np.float32),
        normals=normals.astype(np.float32),
        faces=faces,
        albedo=albedo.astype(np.float32),
        heights=terrain.heights,
        origin=terrain.origin,
        spacing=terrain.spacing,
        uvs=None,
        ground_weights=weights,  # TerrainGPU uploads these instead of slope weights
        meta={"skirt": {"reach_m": reach, "rings": int(rings), "edge_vertices": int(m)}},
    )
    plane = HorizonPlane(h_mean, tuple(float(c) for c in alb_mean))
    return Skirt(t, weights, plane)


def _vertex_normals(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, oriented up (+y)."""
    v0, v1, v2 = (pos[faces[:, j]] for j in range(3))
    fn = np.cross(v1 - v0, v2 - v0)
    fn[fn[:, 1] < 0] *= -1.0
    n = np.zeros_like(pos)
    for j in range(3):
        np.add.at(n, faces[:, j], fn)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return n
