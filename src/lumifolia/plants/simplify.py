"""Simplified versions of a plant for level of detail.

Level 0 is the model itself; every further level has fewer triangles:

* procedural species are rebuilt with the same seed and ``lod=level``: each level
  quarters the number of leaves and doubles their length (same leaf area), and
  divides branch segments and tube sides by 1.5 (twigs vanish at level 3);
* imported models: bark (and other) parts are decimated by quadric edge collapse
  (fast-simplification) to 0.5^level of their triangles, keeping UV seams (see
  :func:`quadric_decimate`; vertex clustering is the fallback); leaf parts are thinned by whole
  leaf cards (connected components): a seeded 0.5^level of the cards is kept and each
  kept card is scaled about its centroid by sqrt(area before / area kept), so the
  geometric leaf area is kept (to float precision). Leaf parts that are one welded
  mesh (fewer than 8 cards) are decimated like bark instead.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.plants.builtin import build_species
from lumifolia.plants.geometry import triangle_areas
from lumifolia.plants.mesh import make_part
from lumifolia.plants.model import MeshPart, PlantModel

MIN_CARDS_FOR_THINNING = 8


def leaf_area(model: PlantModel, *, opaque: bool = False) -> float:
    """One-sided area (m²) of all leaf-kind triangles.

    ``opaque=True`` counts only the part that survives the alpha cut-out: each triangle's
    area × the fraction of its 36 equal-area sub-triangle centroids whose texel alpha ≥
    alpha_cutoff (nearest texel).
    """
    total = 0.0
    for p in model.parts:
        if p.material.kind != "leaf":
            continue
        a = triangle_areas(p.positions, p.faces)
        if opaque:
            a = a * _opaque_fraction(p)
        total += float(a.sum())
    return total


def _subtriangle_centroids(n: int = 6) -> np.ndarray:
    """Barycentric centroids of the n² equal sub-triangles of a regular subdivision."""
    pts = [((i + 1 / 3) / n, (j + 1 / 3) / n) for i in range(n) for j in range(n - i)]
    pts += [((i + 2 / 3) / n, (j + 2 / 3) / n) for i in range(n - 1) for j in range(n - 1 - i)]
    a = np.array(pts)
    return np.column_stack([a, 1.0 - a.sum(axis=1)])


_BARY = _subtriangle_centroids()


def _opaque_fraction(p: MeshPart) -> np.ndarray:
    m = p.material
    tex = m.color_texture
    if tex is None or tex.shape[-1] != 4 or m.alpha_mode != "MASK":
        return np.ones(p.n_triangles)
    uv = np.einsum("bk,fkc->fbc", _BARY, p.uvs[p.faces].astype(np.float64))
    h, w = tex.shape[:2]
    col = np.clip((np.mod(uv[..., 0], 1.0) * w).astype(np.int64), 0, w - 1)
    row = np.clip((np.mod(uv[..., 1], 1.0) * h).astype(np.int64), 0, h - 1)
    return (tex[row, col, 3] >= m.alpha_cutoff).mean(axis=1)


def simplify(model: PlantModel, level: int) -> PlantModel:
    """A coarser version of ``model`` (level 0 = the model unchanged)."""
    level = int(level)
    if level < 0:
        raise LumifoliaError(f"simplify: level must be ≥ 0, got {level}")
    if level == 0:
        return model
    meta = model.meta
    if meta.get("procedural") and meta.get("species"):
        params = dict(meta.get("params", {}))
        params["lod"] = int(params.get("lod", 0)) + level
        out = build_species(meta["species"], meta.get("seed", 0), **params)
        a0, a1 = leaf_area(model), leaf_area(out)
        if a0 > 0 and a1 > 0:  # leaf counts are quantised per twig: restore the exact area
            out.parts = [
                scale_cards(p, a0 / a1) if p.material.kind == "leaf" else p for p in out.parts
            ]
        out.name = model.name
        out.meta["lod_level"] = level
        out.meta["leaf_area_m2"] = leaf_area(out)
        return out
    parts = []
    for p in model.parts:
        if p.material.kind == "leaf":
            parts.append(thin_leaf_cards(p, level))
        else:
            parts.append(cluster_decimate(p, 0.5**level))
    out = PlantModel(name=model.name, parts=parts, source=model.source, meta=dict(meta))
    out.meta["lod_level"] = level
    return out


def _components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of a triangle mesh by shared vertices: (count, label per face)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = faces.astype(np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    g = coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(n_vertices, n_vertices))
    n, labels = connected_components(g, directed=False)
    return n, labels[f[:, 0]]


def scale_cards(p: MeshPart, area_factor: float) -> MeshPart:
    """Scale every leaf card about its centroid so that the part's area changes by
    ``area_factor``."""
    n, label = _components(p.faces, p.n_vertices)
    return _keep_and_scale(p, n, label, np.ones(n, bool), np.sqrt(area_factor))


def thin_leaf_cards(p: MeshPart, level: int, seed: int = 0) -> MeshPart:
    keep_frac = 0.5**level
    n, label = _components(p.faces, p.n_vertices)
    if n < MIN_CARDS_FOR_THINNING:
        return cluster_decimate(p, keep_frac)
    rng = np.random.default_rng(seed)
    n_keep = max(1, int(round(n * keep_frac)))
    kept = np.zeros(n, bool)
    kept[rng.permutation(n)[:n_keep]] = True
    areas = triangle_areas(p.positions, p.faces)
    s = np.sqrt(areas.sum() / max(areas[kept[label]].sum(), 1e-30))
    return _keep_and_scale(p, n, label, kept, s)


def _keep_and_scale(p: MeshPart, n: int, label: np.ndarray, kept: np.ndarray, s: float) -> MeshPart:
    areas = triangle_areas(p.positions, p.faces)
    fmask = kept[label]
    faces = p.faces[fmask]
    used = np.unique(faces)
    remap = -np.ones(p.n_vertices, np.int64)
    remap[used] = np.arange(used.size)
    vlabel = np.empty(p.n_vertices, np.int64)
    vlabel[p.faces.ravel()] = np.repeat(label, 3)
    pos = p.positions.astype(np.float64)
    # centroid of each card (area-weighted triangle centroids)
    tri_c = pos[p.faces].mean(axis=1)
    cen = np.zeros((n, 3))
    w = np.zeros(n)
    np.add.at(cen, label, tri_c * areas[:, None])
    np.add.at(w, label, areas)
    cen /= np.maximum(w, 1e-30)[:, None]
    c = cen[vlabel[used]]
    new_pos = c + (pos[used] - c) * s
    return replace(
        p,
        positions=new_pos.astype(np.float32),
        normals=p.normals[used],
        tangents=p.tangents[used],
        uvs=p.uvs[used],
        faces=remap[faces].astype(np.int32),
    )


def _cluster(p: MeshPart, cell: float):
    pos = p.positions.astype(np.float64)
    lo = pos.min(axis=0)
    key3 = np.floor((pos - lo) / cell).astype(np.int64)
    dims = key3.max(axis=0) + 1
    key = (key3[:, 0] * dims[1] + key3[:, 1]) * dims[2] + key3[:, 2]  # 1-D: fast np.unique
    _, inv = np.unique(key, return_inverse=True)
    inv = inv.ravel()
    f = inv[p.faces]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[ok]
    if f.size:
        k = np.int64(inv.max() + 1)
        s = np.sort(f, axis=1).astype(np.int64)
        _, idx = np.unique((s[:, 0] * k + s[:, 1]) * k + s[:, 2], return_index=True)
        f = f[np.sort(idx)]
    return inv, f


def quadric_decimate(p: MeshPart, keep_frac: float) -> MeshPart | None:
    """Quadric edge-collapse decimation (fast-simplification) that keeps UV seams.

    The part is welded by position first (its seams are vertices split by UV: welded, the
    quadric sees one surface and can reach the target). Then every corner of every kept face
    takes its UV and normal from the original surface *in one UV chart*: the chart (connected
    component of the unwelded part) of the original triangle nearest the face's centroid; the
    corner's UV is that of its closest point on the chart's triangles near it (barycentric),
    or, when none of its 16 nearest triangles is in the chart, the chart triangle's affine UV
    map extended to the corner. So no face interpolates across a seam (no smear from u = 0.98
    to 0.02), and corners shared by faces of two charts become two vertices, as in the source.
    None if the decimation fails (the caller clusters instead).
    """
    import fast_simplification
    import trimesh.triangles as ttri
    from scipy.spatial import cKDTree

    from lumifolia.plants.leafsplit import components

    target = max(1, int(p.n_triangles * keep_frac))
    pos = p.positions.astype(np.float64)
    new_pts = new_faces = None
    for weld_seams in (True, False):  # some meshes collapse further unwelded (seams as borders)
        if weld_seams:
            pts, weld = np.unique(pos, axis=0, return_inverse=True)
            wf = weld.ravel()[p.faces]
            wf = wf[(wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 0] != wf[:, 2])]
        else:
            pts, wf = pos, p.faces
        try:
            out_pts, out_faces = fast_simplification.simplify(
                pts, wf.astype(np.int32), target_count=target, agg=7.0
            )
        except Exception:  # a C++ failure on odd input: try the other way, then cluster
            continue
        if len(out_faces) and (new_faces is None or len(out_faces) < len(new_faces)):
            new_pts, new_faces = np.asarray(out_pts, np.float64), np.asarray(out_faces, np.int64)
        if new_faces is not None and len(new_faces) <= target:
            break
    if new_faces is None or len(new_faces) > target:
        return None
    new_faces = new_faces[triangle_areas(new_pts, new_faces) > 1e-14]
    _, chart = components(p.faces, p.n_vertices)  # UV chart of every original triangle
    tris = pos[p.faces]  # (F, 3, 3)
    tree = cKDTree(tris.mean(axis=1))
    _, anchor = tree.query(new_pts[new_faces].mean(axis=1))
    face_chart = chart[anchor]  # (G,)
    corners = new_pts[new_faces].reshape(-1, 3)  # (3G, 3)
    corner_chart = np.repeat(face_chart, 3)
    k = min(16, p.n_triangles)
    _, cand = tree.query(corners, k=k)
    cand = cand.reshape(len(corners), k)
    in_chart = chart[cand] == corner_chart[:, None]
    cp = ttri.closest_point(tris[cand.ravel()], np.repeat(corners, k, axis=0)).reshape(-1, k, 3)
    dist = np.linalg.norm(cp - corners[:, None, :], axis=2)
    dist = np.where(in_chart, dist, np.inf)
    best = np.argmin(dist, axis=1)
    has = np.isfinite(dist[np.arange(len(corners)), best])
    src = np.where(has, cand[np.arange(len(corners)), best], np.repeat(anchor, 3))
    point = np.where(has[:, None], cp[np.arange(len(corners)), best], corners)
    bary = ttri.points_to_barycentric(tris[src], point)  # affine extension when outside
    bary = np.where(np.isfinite(bary), bary, 1.0 / 3.0)
    fsrc = p.faces[src]
    uv = np.einsum("ck,ckj->cj", bary, p.uvs.astype(np.float64)[fsrc])
    nrm = np.einsum("ck,ckj->cj", bary, p.normals.astype(np.float64)[fsrc])
    # one vertex per (collapsed vertex, chart): split where charts meet, like the source
    key = new_faces.reshape(-1) * (int(chart.max()) + 1) + corner_chart
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    faces = inv.reshape(-1, 3)
    part = make_part(
        p.material,
        corners[first],
        faces,
        nrm[first],
        uv[first],
        source=f"simplify({p.material.name})",
        drop_degenerate=False,
    )
    if part.n_triangles > target:
        return None
    return part


def cluster_decimate(p: MeshPart, keep_frac: float) -> MeshPart:
    """Quadric decimation keeping UV seams (:func:`quadric_decimate`); vertex clustering with
    the cell size bisected so that ≤ keep_frac·F triangles remain if that fails."""
    target = max(1, int(p.n_triangles * keep_frac))
    if p.n_triangles <= 1 or keep_frac >= 1.0:
        return p
    quadric = quadric_decimate(p, keep_frac)
    if quadric is not None:
        return quadric
    ext = float(np.ptp(p.positions, axis=0).max())
    lo_c, hi_c = ext * 1e-5, ext
    best = None
    for _ in range(24):
        mid = np.sqrt(lo_c * hi_c)
        inv, f = _cluster(p, mid)
        if f.shape[0] <= target:
            best, hi_c = (inv, f), mid
        else:
            lo_c = mid
    if best is None:
        best = _cluster(p, hi_c)
    inv, f = best
    k = int(inv.max()) + 1
    cnt = np.bincount(inv, minlength=k).astype(np.float64)[:, None]

    def mean(a):
        out = np.zeros((k, a.shape[1]))
        np.add.at(out, inv, a.astype(np.float64))
        return out / cnt

    used = np.unique(f)
    remap = -np.ones(k, np.int64)
    remap[used] = np.arange(used.size)
    pos, nrm, uv = mean(p.positions)[used], mean(p.normals)[used], mean(p.uvs)[used]
    faces = remap[f]
    faces = faces[triangle_areas(pos, faces) > 1e-14]  # collapsed slivers, silently
    return make_part(
        p.material,
        pos,
        faces,
        nrm,
        uv,
        source=f"simplify({p.material.name})",
        drop_degenerate=False,
    )


# barycentric sample points per face: the centre and three points towards the corners
_ERROR_SAMPLES = np.array(
    [[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]]
)


def texture_space_error(orig, simp, max_samples: int | None = None) -> np.ndarray:
    """How far a simplified part's UVs smear: for points on the simplified surface, the
    distance to where their (interpolated) UV lies on the original surface, ∞ where no
    original triangle has that UV (a smear into the atlas' gaps). A face that interpolates
    across a seam (u 0.98 → 0.02) lands far away. ``max_samples``: a fixed subsample (seed 0)
    for big parts. Used by the simplification tests and benchmark."""
    ps = np.einsum("bk,fkc->fbc", _ERROR_SAMPLES, simp.positions[simp.faces].astype(float))
    us = np.einsum("bk,fkc->fbc", _ERROR_SAMPLES, simp.uvs[simp.faces].astype(float))
    ps, us = ps.reshape(-1, 3), us.reshape(-1, 2)
    if max_samples is not None and len(ps) > max_samples:
        pick = np.random.default_rng(0).choice(len(ps), max_samples, replace=False)
        ps, us = ps[pick], us[pick]
    ou, op = orig.uvs[orig.faces].astype(float), orig.positions[orig.faces].astype(float)
    a, v0, v1 = ou[:, 0], ou[:, 1] - ou[:, 0], ou[:, 2] - ou[:, 0]
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    good = np.abs(den) > 1e-14
    den = np.where(good, den, 1.0)
    err = np.full(len(us), np.inf)
    step = 256  # sample rows per block: bounds the (step × faces) temporaries
    for i in range(0, len(us), step):
        w = us[i : i + step, None, :] - a[None]
        l1 = (w[..., 0] * v1[None, :, 1] - v1[None, :, 0] * w[..., 1]) / den
        l2 = (v0[None, :, 0] * w[..., 1] - w[..., 0] * v0[None, :, 1]) / den
        l0 = 1 - l1 - l2
        inside = good[None] & (l0 >= -1e-6) & (l1 >= -1e-6) & (l2 >= -1e-6)
        P = (
            l0[..., None] * op[None, :, 0]
            + l1[..., None] * op[None, :, 1]
            + l2[..., None] * op[None, :, 2]
        )
        d = np.where(inside, np.linalg.norm(P - ps[i : i + step, None, :], axis=2), np.inf)
        err[i : i + step] = d.min(axis=1)
    return err
