"""Cut-out faces cropped to their opaque texels, for the ray caster only.

Why: a leaf card is mostly transparent texels (the procedural broadleaf's atlas: 74 %), and
every ray that lands on one costs a full closest-hit re-cast, because embreex exposes no
any-hit filter to skip it inside Embree. Real-time foliage tools crop cards to the alpha
outline for the same reason (overdraw). Here each cut-out face is replaced, in the Embree scene
only, by a fan of a few triangles over a convex polygon that contains every opaque texel of the
face (texel squares grown by ``MARGIN``), clipped to the face. Hits on the crop still take the
alpha test, so the result is exact: a ray that misses the crop would have passed a transparent
texel anyway. Faces with no opaque texel leave the scene; faces whose UVs cross a wrap-around
seam, or have no UV area, stay whole.

Polygons are computed once per distinct (mask, UV triangle): a procedural leaf atlas has eight
(four cells × two triangles), so the cost is a few milliseconds however many leaves there are.

    scene = crop_cutout_faces(positions, faces, uvs, face_mask, masks)
    scene.positions, scene.faces, scene.uvs, scene.face_mask  # the Embree scene
    scene.parent, scene.bary_map                              # scene face → input face

Barycentric map: (u, v) on input face ``parent[i]`` = bary_map[i, 0:2] + u'·bary_map[i, 2:4]
+ v'·bary_map[i, 4:6] for a hit (u', v') on scene face i (Embree's convention).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

# Texel squares are grown by this many texels before the hull is taken: the crop then covers
# every opaque texel with room for float32 round-off in the barycentric mapping.
MARGIN = 0.25
# Most vertices of a crop polygon (before the clip to its face): more hug the outline better
# but make more triangles (measured on the broadleaf: 4–8 trace alike; 6 re-casts 3 % of rays).
MAX_POLYGON_VERTICES = 6
# Distinct (mask, UV triangle) pairs cropped; faces beyond this (most frequent first) stay whole.
MAX_DISTINCT = 4096


@dataclass
class CroppedScene:
    positions: np.ndarray  # (P, 3) float32
    faces: np.ndarray  # (F', 3) int32
    uvs: np.ndarray  # (P, 2) float32
    face_mask: np.ndarray  # (F',) int32, -1 = opaque
    parent: np.ndarray  # (F',) int32 input face of each scene face
    bary_map: np.ndarray  # (F', 6) float32
    stats: dict


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull vertices of (N, 2) points (scipy's Qhull)."""
    from scipy.spatial import ConvexHull

    return points[ConvexHull(points).vertices]


def _clip(poly: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman: convex polygon ∩ triangle (both counter-clockwise)."""
    out = poly
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        if out.shape[0] == 0:
            break
        side = _cross(b - a, out - a)  # ≥ 0 inside
        nxt = np.roll(out, -1, axis=0)
        sn = np.roll(side, -1)
        pts = []
        for k in range(out.shape[0]):
            if side[k] >= 0:
                pts.append(out[k])
            if (side[k] >= 0) != (sn[k] >= 0):
                t = side[k] / (side[k] - sn[k])
                pts.append(out[k] + t * (nxt[k] - out[k]))
        out = np.array(pts).reshape(-1, 2)
    return out


def _enclosing(poly: np.ndarray, k: int) -> np.ndarray:
    """A convex polygon of ≤ k vertices containing the convex ``poly`` (greedy, small area).

    Removing edge (p_i, p_i+1) extends its two neighbours to their meeting point X; the added
    area is the triangle p_i X p_i+1. The cheapest removable edge goes first.
    """
    p = [np.asarray(q, np.float64) for q in poly]
    while len(p) > k:
        n = len(p)
        best, best_x, best_area = -1, None, np.inf
        for i in range(n):
            p0, p1, p2, p3 = p[i - 1], p[i], p[(i + 1) % n], p[(i + 2) % n]
            a, b, e = p1 - p0, p3 - p2, p2 - p1
            den = _cross(a, b)
            if den <= 1e-12:
                continue  # the neighbours diverge: the edge cannot go
            x = p1 + (_cross(e, b) / den) * a
            area = 0.5 * abs(_cross(e, x - p1))
            if area < best_area:
                best, best_x, best_area = i, x, area
        if best < 0:
            break
        p[best] = best_x
        del p[(best + 1) % n]
    return np.array(p)


# Crops made in this process, by (mask digest, mask shape, rounded UV triangle, polygon size):
# the levels of one species and the species sharing a leaf texture reuse them (a few ms each
# in numpy, most of a small plant's setup).
_FAN_MEMO: dict = {}
_FAN_MEMO_SIZE = 1 << 16
_MISSING = object()


def _crop_polygon(tri_uv: np.ndarray, mask: np.ndarray, k: int):
    """Crop of one UV triangle over one mask, in barycentric (u, v) of the face, as a fan.

    Returns (T, 3, 2) float64 barycentric corners, (0, 3, 2) when no texel is opaque, or None
    when the face should stay whole.
    """
    h, w = mask.shape
    t = tri_uv.astype(np.float64) * [w, h]  # texel space: x = u·W (column), y = v·H (row)
    e1, e2 = t[1] - t[0], t[2] - t[0]
    det = _cross(e1, e2)
    if abs(det) < 1e-9:
        return None
    tri = t if det > 0 else t[[0, 2, 1]]
    lo, hi = tri.min(axis=0), tri.max(axis=0)
    c0, c1 = max(int(np.floor(lo[0])) - 1, 0), min(int(np.floor(hi[0])) + 1, w - 1)
    r0, r1 = max(int(np.floor(lo[1])) - 1, 0), min(int(np.floor(hi[1])) + 1, h - 1)
    rr, cc = np.nonzero(mask[r0 : r1 + 1, c0 : c1 + 1])
    if rr.size == 0:
        return np.zeros((0, 3, 2))
    # Texel squares [c, c+1] × [r, r+1] grown by MARGIN; keep those overlapping the triangle
    # (separating axes: the triangle's edge normals; the box axes are the bounding box above).
    cx, cy = cc + c0 + 0.5, rr + r0 + 0.5
    half = 0.5 + MARGIN
    keep = np.ones(rr.size, bool)
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        nrm = np.array([-(b - a)[1], (b - a)[0]])  # inward for a counter-clockwise triangle
        reach = half * (abs(nrm[0]) + abs(nrm[1]))
        keep &= (cx - a[0]) * nrm[0] + (cy - a[1]) * nrm[1] >= -reach
    if not keep.any():
        return np.zeros((0, 3, 2))
    cx, cy = cx[keep], cy[keep]
    # Only each row's first and last kept texel can be on the hull.
    row = cy.astype(np.int64)
    order = np.lexsort((cx, row))
    row, cxs, cys = row[order], cx[order], cy[order]
    ends = np.flatnonzero(np.diff(row)) if row.size > 1 else np.zeros(0, np.int64)
    ext = np.unique(np.concatenate([[0], ends, ends + 1, [row.size - 1]]))
    cx, cy = cxs[ext], cys[ext]
    corners = np.concatenate(
        [np.stack([cx + sx * half, cy + sy * half], 1) for sx in (-1, 1) for sy in (-1, 1)]
    )
    poly = _clip(_convex_hull(corners), tri)
    if poly.shape[0] < 3:
        return np.zeros((0, 3, 2))
    poly = _clip(_enclosing(poly, k), tri)
    if poly.shape[0] < 3:
        return np.zeros((0, 3, 2))
    # Texel space → barycentrics of the face as given (t, not the re-wound tri).
    inv = np.linalg.inv(np.stack([e1, e2], axis=1))
    bary = (poly - t[0]) @ inv.T  # (P, 2): (u, v) with x = t0 + u·e1 + v·e2
    if _cross(bary[1] - bary[0], bary[2] - bary[0]) < 0:
        bary = bary[::-1]  # keep the face's winding
    fan = np.stack([np.repeat(bary[:1], bary.shape[0] - 2, 0), bary[1:-1], bary[2:]], axis=1)
    return fan


def crop_cutout_faces(
    positions: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray,
    face_mask: np.ndarray,
    masks,
    max_vertices: int = MAX_POLYGON_VERTICES,
) -> CroppedScene:
    """The Embree scene with every croppable cut-out face replaced by its crop (module doc)."""
    pos = np.asarray(positions, np.float32)
    fcs = np.asarray(faces, np.int64)
    uv = np.asarray(uvs, np.float64)
    fm = np.asarray(face_mask, np.int32)
    cut = np.nonzero(fm >= 0)[0]
    fuv = uv[fcs[cut]]  # (C, 3, 2)
    shift = np.floor(fuv.min(axis=1, keepdims=True))
    fuv = fuv - shift
    inside = fuv.max(axis=(1, 2)) <= 1.0 + 1e-6
    # Distinct (mask, UV triangle), by UVs rounded to 2⁻²⁰.
    key = np.concatenate(
        [fm[cut, None].astype(np.int64), np.round(fuv.reshape(-1, 6) * 2**20).astype(np.int64)],
        axis=1,
    )
    key[~inside, 0] = -1
    keys, first, inverse, counts = np.unique(
        key, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    inverse = inverse.reshape(-1)
    fans: dict[int, np.ndarray | None] = {}
    digests: dict[int, bytes] = {}
    for j in np.argsort(-counts, kind="stable")[:MAX_DISTINCT]:
        if keys[j, 0] < 0:
            continue
        mi = int(keys[j, 0])
        if mi not in digests:
            digests[mi] = hashlib.blake2b(np.packbits(masks[mi]).tobytes(), digest_size=16).digest()
        memo_key = (digests[mi], masks[mi].shape, keys[j, 1:].tobytes(), int(max_vertices))
        fan = _FAN_MEMO.get(memo_key, _MISSING)
        if fan is _MISSING:
            fan = _crop_polygon(fuv[first[j]], masks[mi], max_vertices)
            if len(_FAN_MEMO) >= _FAN_MEMO_SIZE:
                _FAN_MEMO.clear()
            _FAN_MEMO[memo_key] = fan
        fans[int(j)] = fan

    whole = np.ones(fcs.shape[0], bool)
    new_pos, new_uv, new_fm, parent, bmap = [], [], [], [], []
    base = pos.shape[0]
    dropped = 0
    for j, fan in fans.items():
        if fan is None:
            continue
        sel = cut[inverse == j]
        whole[sel] = False
        if fan.shape[0] == 0:
            dropped += sel.size
            continue
        b = fan.reshape(-1, 2)  # (3T, 2)
        w3 = np.stack([1.0 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]], axis=1)  # (3T, 3)
        corners = pos[fcs[sel]].astype(np.float64)  # (G, 3, 3)
        new_pos.append(np.einsum("pk,gkx->gpx", w3, corners).reshape(-1, 3))
        new_uv.append(np.einsum("pk,gkx->gpx", w3, uv[fcs[sel]]).reshape(-1, 2))
        nt = fan.shape[0]
        new_fm.append(np.repeat(fm[sel], nt))
        parent.append(np.repeat(sel, nt))
        m = np.concatenate([fan[:, 0], fan[:, 1] - fan[:, 0], fan[:, 2] - fan[:, 0]], axis=1)
        bmap.append(np.tile(m, (sel.size, 1)))
    keep = np.nonzero(whole)[0]
    n_sub = sum(p.shape[0] for p in parent)
    sub_faces = base + np.arange(3 * n_sub).reshape(-1, 3)
    ident = np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 1.0], (keep.size, 1))
    cat = np.concatenate
    return CroppedScene(
        positions=cat([pos] + [p.astype(np.float32) for p in new_pos]),
        faces=cat([fcs[keep], sub_faces]).astype(np.int32),
        uvs=cat([uv.astype(np.float32)] + [u.astype(np.float32) for u in new_uv]),
        face_mask=cat([fm[keep]] + new_fm).astype(np.int32),
        parent=cat([keep] + parent).astype(np.int32),
        bary_map=cat([ident] + bmap).astype(np.float32),
        stats={
            "cut_faces": int(cut.size),
            "distinct_uv_triangles": int(keys.shape[0]),
            "cropped_faces": int(cut.size - int(whole[cut].sum()) - dropped),
            "dropped_faces": int(dropped),
            "whole_faces": int(whole[cut].sum()),
            "crop_triangles": int(n_sub),
        },
    )
