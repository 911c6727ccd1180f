"""Crown proxies: what a neighbour looks like to the local-environment rays.

A species is reduced to a vertical spheroid around its foliage (radii a, b, a in the
object frame, centre c), a mean opacity α (the fraction of rays through the spheroid
that the full model stops, alpha cut-outs honoured), and the leaf material's albedo and
transmittance. A ray that meets a proxy is stopped with probability α; whether it is
stopped depends only on (proxy instance, direction index), so neighbouring receivers see
the same "holes" in a crown and their environments stay coherent (that keeps clusters
large) while the expected opacity is still α.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.plants.model import PlantModel


@dataclass
class CrownProxy:
    """Object-frame spheroid (centre, horizontal radius a, vertical radius b) + optics."""

    center: np.ndarray  # (3,)
    a: float
    b: float
    opacity: float
    albedo: np.ndarray  # (3,) leaf reflectance
    transmittance: np.ndarray  # (3,) leaf diffuse transmission
    height: float  # object-frame top of the plant above its origin


def _foliage_parts(model: PlantModel) -> list:
    leaves = [p for p in model.parts if p.material.kind == "leaf" and p.n_triangles]
    return leaves or [p for p in model.parts if p.n_triangles]


def crown_spheroid(model: PlantModel) -> tuple[np.ndarray, float, float]:
    """Spheroid inscribed in the foliage's bounding box (horizontal radius = larger half-width)."""
    parts = _foliage_parts(model)
    pts = np.concatenate([p.positions for p in parts]).astype(np.float64)
    lo, hi = pts.min(0), pts.max(0)
    c = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, 1e-3)
    return c, float(max(half[0], half[2])), float(half[1])


def _alpha_lookup(part, face: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """True where the hit on ``part`` is opaque (alpha ≥ cutoff); parts without alpha are opaque."""
    tex = part.material.color_texture
    if part.material.alpha_mode != "MASK" or tex is None or tex.shape[-1] < 4:
        return np.ones(len(face), bool)
    f = part.faces[face]
    uv = (
        part.uvs[f[:, 0]] * (1 - u - v)[:, None]
        + part.uvs[f[:, 1]] * u[:, None]
        + part.uvs[f[:, 2]] * v[:, None]
    )
    h, w = tex.shape[:2]
    x = np.mod(uv[:, 0], 1.0) * (w - 1)
    y = np.mod(1.0 - uv[:, 1], 1.0) * (h - 1)  # glTF/OBJ v up → image row down
    a = tex[y.round().astype(int), x.round().astype(int), 3]
    return a >= part.material.alpha_cutoff


def measure_opacity(model: PlantModel, n_rays: int = 4096, seed: int = 0) -> float:
    """Mean fraction of rays through the crown spheroid that the full model stops.

    Rays in uniformly random directions, aimed at uniform points of the spheroid's
    projected disk, alpha-tested against cut-out textures (hits on transparent texels
    continue). Returns α in [0, 1].
    """
    from embreex import rtcore_scene as rs
    from embreex.mesh_construction import TriangleMesh

    parts = [p for p in model.parts if p.n_triangles]
    if not parts:
        return 0.0
    c, a, b = crown_spheroid(model)
    scene = rs.EmbreeScene()
    verts = np.concatenate([p.positions for p in parts]).astype(np.float32)
    offs = np.cumsum([0] + [p.n_vertices for p in parts])
    foffs = np.cumsum([0] + [p.n_triangles for p in parts])
    faces = np.concatenate([p.faces + offs[i] for i, p in enumerate(parts)]).astype(np.int32)
    TriangleMesh(scene, verts, faces)
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n_rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # Map to the unit sphere frame (scale y by a/b): a spheroid is a stretched sphere.
    s = np.array([1.0, b / a, 1.0])
    ds = d / s
    ds /= np.linalg.norm(ds, axis=1, keepdims=True)
    # Random point on the unit disk ⟂ ds, start 2 radii back, in sphere space, then stretch back.
    t1 = np.cross(ds, np.where(np.abs(ds[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(ds, t1)
    r = np.sqrt(rng.random(n_rays))
    phi = rng.random(n_rays) * 2 * np.pi
    p_sphere = (r * np.cos(phi))[:, None] * t1 + (r * np.sin(phi))[:, None] * t2 - 2.0 * ds
    o = c + p_sphere * a * s
    dirs = ds * s
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = o.astype(np.float32)
    dirs = dirs.astype(np.float32)
    stopped = np.zeros(n_rays, bool)
    active = np.arange(n_rays)
    for _ in range(16):
        if active.size == 0:
            break
        res = scene.run(o[active], dirs[active], output=1)
        prim = res["primID"]
        hit = prim >= 0
        idx = active[hit]
        if idx.size == 0:
            break
        ph = prim[hit]
        part_of = np.searchsorted(foffs, ph, side="right") - 1
        opaque = np.zeros(idx.size, bool)
        for pi in np.unique(part_of):
            sel = part_of == pi
            opaque[sel] = _alpha_lookup(
                parts[pi], ph[sel] - foffs[pi], res["u"][hit][sel], res["v"][hit][sel]
            )
        stopped[idx[opaque]] = True
        cont = idx[~opaque]
        t = res["tfar"][hit][~opaque]
        o[cont] = o[cont] + dirs[cont] * (t[:, None] + 1e-4 * max(a, b))
        active = cont
    return float(stopped.mean())


def leaf_optics(model: PlantModel) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted mean albedo and transmittance of the foliage materials."""
    parts = _foliage_parts(model)
    w, alb, tr = [], [], []
    for p in parts:
        f = p.faces
        tri = p.positions[f]
        area = (
            0.5
            * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        )
        w.append(area)
        alb.append(p.material.mean_albedo[:3])
        tr.append(p.material.transmittance[:3])
    w = np.asarray(w) / max(sum(w), 1e-12)
    return (w[:, None] * np.asarray(alb)).sum(0).astype(np.float32), (
        w[:, None] * np.asarray(tr)
    ).sum(0).astype(np.float32)


def build_proxy(model: PlantModel, opacity: float | None = None, n_rays: int = 4096) -> CrownProxy:
    c, a, b = crown_spheroid(model)
    alb, tr = leaf_optics(model)
    alpha = measure_opacity(model, n_rays) if opacity is None else float(opacity)
    top = float(max(p.positions[:, 1].max() for p in model.parts if p.n_vertices))
    return CrownProxy(center=c, a=a, b=b, opacity=alpha, albedo=alb, transmittance=tr, height=top)


def icosphere(level: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere (vertices on the sphere, outward CCW faces): level 0: 20, 1: 80 triangles."""
    t = (1 + 5**0.5) / 2
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        np.float64,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        verts = list(v)
        cache: dict[tuple[int, int], int] = {}

        def mid(i: int, j: int, verts: list = verts, cache: dict = cache) -> int:
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        v, f = np.asarray(verts), np.asarray(nf)
    return v, f.astype(np.int32)
