"""Per-vertex frames: normals from faces, MikkTSpace-style tangents from UVs.

UV convention (all of lumifolia): glTF's — u to the right, v *down* the image,
texel row = v · H, so a texture array's row 0 is v = 0. The tangent frame is
T = ∂p/∂u, B = ∂p/∂v (v increasing = down the image), stored as tangent.xyz = T
and tangent.w = sign(dot(cross(N, T), B)), so that B = w · cross(N, T). Normal
maps made by :func:`lumifolia.plants.normalmap.normal_map_from_color` use this frame.
"""

from __future__ import annotations

import numpy as np


def _normalize(v: np.ndarray, eps: float = 1e-20) -> tuple[np.ndarray, np.ndarray]:
    """Rows of v scaled to unit length, and a mask of rows that had a usable length."""
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    ok = n > eps
    out = v * (ok / np.where(ok, n, 1.0))[:, None]
    return out, ok


def _any_perpendicular(n: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each row of n (for frames where UVs say nothing)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t = np.cross(n, a)
    t, _ = _normalize(t)
    return t


def scatter_add(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """out[index[i]] += values[i] for (N, C) values; np.bincount per column (≫ np.add.at)."""
    v = values.reshape(values.shape[0], int(np.prod(values.shape[1:])))
    out = np.empty((n, v.shape[1]))
    for c in range(v.shape[1]):
        out[:, c] = np.bincount(index, weights=v[:, c], minlength=n)
    return out.reshape((n,) + values.shape[1:])


def face_normals(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unnormalised face normals (length = 2 × area) and unit face normals."""
    p = positions.astype(np.float64)
    e1 = p[faces[:, 1]] - p[faces[:, 0]]
    e2 = p[faces[:, 2]] - p[faces[:, 0]]
    cross = np.cross(e1, e2)
    unit, _ = _normalize(cross)
    return cross, unit


def triangle_areas(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    cross, _ = face_normals(positions, faces)
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, unit length (float32). Isolated vertices get +y."""
    cross, _ = face_normals(positions, faces)
    f = np.asarray(faces, np.int64)
    acc = scatter_add(f.T.ravel(), np.tile(cross, (3, 1)), positions.shape[0])
    n, ok = _normalize(acc)
    n[~ok] = (0.0, 1.0, 0.0)
    return n.astype(np.float32)


def unit_normals(normals: np.ndarray, positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Normalise given normals; rows that are zero or non-finite fall back to face-derived ones."""
    n = np.asarray(normals, np.float64)
    bad = ~np.isfinite(n).all(axis=1)
    n = np.where(bad[:, None], 0.0, n)
    n, ok = _normalize(n)
    if not ok.all():
        fallback = vertex_normals(positions, faces).astype(np.float64)
        n[~ok] = fallback[~ok]
    return n.astype(np.float32)


def compute_tangents(
    positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """Per-vertex tangents (V, 4) float32: xyz unit and ⟂ normal, w = ±1 handedness.

    MikkTSpace-style: each triangle's ∂p/∂u and ∂p/∂v (from its UV parallelogram)
    are accumulated at its corners weighted by the corner angle, then T is
    Gram–Schmidt orthogonalised against the vertex normal and w is the sign of
    dot(cross(N, T), B). Vertices whose triangles have degenerate UVs get an
    arbitrary tangent perpendicular to N with w = +1.
    """
    p = np.asarray(positions, np.float64)
    n = np.asarray(normals, np.float64)
    uv = np.asarray(uvs, np.float64)
    f = np.asarray(faces, np.int64)
    V = p.shape[0]
    if f.size == 0:
        t = _any_perpendicular(n) if V else np.zeros((0, 3))
        return np.concatenate([t, np.ones((V, 1))], axis=1).astype(np.float32)
    p0, p1, p2 = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    w0, w1, w2 = uv[f[:, 0]], uv[f[:, 1]], uv[f[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = w1 - w0, w2 - w0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    good = np.abs(det) > 1e-20
    r = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r[:, None]
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r[:, None]
    # Normalise per face so that UV scale does not weight triangles, then weight by corner angle.
    sdir, _ = _normalize(sdir)
    tdir, _ = _normalize(tdir)
    idx, vals = [], []
    corners = [(0, p1 - p0, p2 - p0), (1, p2 - p1, p0 - p1), (2, p0 - p2, p1 - p2)]
    for k, a, b in corners:
        a, _ = _normalize(a)
        b, _ = _normalize(b)
        ang = np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0))[:, None]
        idx.append(f[:, k])
        vals.append(np.concatenate([sdir * ang, tdir * ang], axis=1))
    acc = scatter_add(np.concatenate(idx), np.concatenate(vals), V)
    acc_t, acc_b = acc[:, :3], acc[:, 3:]
    t = acc_t - n * np.einsum("ij,ij->i", acc_t, n)[:, None]
    t, ok = _normalize(t, eps=1e-12)
    if not ok.all():
        t[~ok] = _any_perpendicular(n[~ok])
    w = np.where(np.einsum("ij,ij->i", np.cross(n, t), acc_b) < 0.0, -1.0, 1.0)
    return np.concatenate([t, w[:, None]], axis=1).astype(np.float32)


def planar_uvs(positions: np.ndarray) -> np.ndarray:
    """UVs by projecting onto the two largest bounding-box axes, scaled to [0, 1]."""
    p = np.asarray(positions, np.float64)
    if p.shape[0] == 0:
        return np.zeros((0, 2), np.float32)
    lo, hi = p.min(axis=0), p.max(axis=0)
    ext = hi - lo
    axes = np.argsort(-ext)[:2]
    size = max(float(ext[axes[0]]), 1e-12)
    uv = (p[:, axes] - lo[axes]) / size
    return uv.astype(np.float32)
