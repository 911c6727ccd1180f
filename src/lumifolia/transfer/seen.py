"""How much of each vertex's surface a viewer around the plant sees, per side (Embree).

Orthographic rays from VIEWS directions (y ≥ MIN_ELEVATION: plants are seen from above and a
little below the horizon) through the square of the plant's bounding sphere, alpha cut-outs
tested by the PRT's own ray caster; each first hit adds its barycentric weights to its face's
three vertices, on the side the ray meets (side 0 = the normal's side). The result is what a
screen average over those views weighs each vertex's light by: the mean of a vertex quantity
over what is seen is Σ w·x / Σ w. Used to match a simplified level's transfer to level 0's
over what the eye sees (transfer.reproject), not over the whole crown's area: the two differ
where a coarser level shows other parts of the crown than level 0 (its outer leaves).
"""

from __future__ import annotations

import numpy as np

from lumifolia.plants.model import PlantModel
from lumifolia.transfer.directions import fibonacci_sphere

VIEWS = 32
RAYS = 72  # per side of each view's square
MIN_ELEVATION = -0.26  # sin(−15°)


def view_directions(n: int = VIEWS) -> np.ndarray:
    """n unit directions towards the viewer with y ≥ MIN_ELEVATION (Fibonacci, evenly picked)."""
    d = fibonacci_sphere(int(4 * n)).astype(np.float64)
    d = d[d[:, 1] >= MIN_ELEVATION]
    return d[np.linspace(0, d.shape[0] - 1, n).round().astype(int)]


def view_rays(center: np.ndarray, radius: float, views: int = VIEWS, rays: int = RAYS):
    """(origins, dirs) float32 of ``rays``² orthographic rays per view through the square of
    the sphere (center, radius), starting 2 radii out towards the viewer."""
    g = (np.arange(rays) + 0.5) / rays * 2.0 - 1.0
    gu, gv = (x.reshape(-1, 1) for x in np.meshgrid(g, g))
    origins, dirs = [], []
    for w in view_directions(views):
        up = np.array([0.0, 0.0, 1.0]) if abs(w[1]) > 0.99 else np.array([0.0, 1.0, 0.0])
        r = np.cross(up, w)
        r /= np.linalg.norm(r)
        u = np.cross(w, r)
        o = np.asarray(center, np.float64) + 2.0 * radius * w + radius * (gu * r + gv * u)
        origins.append(o)
        dirs.append(np.broadcast_to(-w, o.shape))
    return np.concatenate(origins).astype(np.float32), np.concatenate(dirs).astype(np.float32)


def bounding_sphere_of(model: PlantModel) -> tuple[np.ndarray, float]:
    """Centre of the vertices' box and the largest distance from it (all parts)."""
    pos = np.concatenate([np.asarray(p.positions, np.float64).reshape(-1, 3) for p in model.parts])
    c = 0.5 * (pos.min(0) + pos.max(0))
    return c, float(np.linalg.norm(pos - c, axis=1).max()) or 1.0


def seen_weights(
    model: PlantModel,
    center: np.ndarray | None = None,
    radius: float | None = None,
    views: int = VIEWS,
    rays: int = RAYS,
) -> np.ndarray:
    """(V, 2) float64: the rays whose first hit is near each vertex, per side (module doc)."""
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.raycast import caster_for_mesh

    if center is None or radius is None:
        center, radius = bounding_sphere_of(model)
    mesh = flatten(model)
    o, d = view_rays(np.asarray(center, np.float64), float(radius), views, rays)
    hits = caster_for_mesh(mesh).intersect(o, d)
    ok = hits.prim >= 0
    prim = hits.prim[ok].astype(np.int64)
    u = hits.u[ok].astype(np.float64)
    v = hits.v[ok].astype(np.float64)
    faces = np.asarray(mesh.faces, np.int64)[prim]
    tri = np.asarray(mesh.positions, np.float64)[np.asarray(mesh.faces, np.int64)[prim]]
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    # the side the ray meets: the vertex normals' side when it faces the ray, else the other
    nv = np.asarray(mesh.normals, np.float64)[faces].sum(axis=1)
    ng *= np.sign(np.einsum("fj,fj->f", ng, nv))[:, None]
    side = (np.einsum("fj,fj->f", ng, d[ok].astype(np.float64)) > 0.0).astype(np.int64)
    out = np.zeros((mesh.positions.shape[0], 2))
    for k, b in enumerate((1.0 - u - v, u, v)):
        np.add.at(out, (faces[:, k], side), b)
    return out
