"""Opaque share of a material's UV area: its UV triangles rasterised over the alpha map.

``opaque_fraction`` (reported by `plant info`) = Σ over the material's triangles of the texels
whose centres lie inside the triangle in texture space and pass the alpha test, divided by
all texels inside them — the share of the UV area the cut-out keeps, each triangle weighted
by its texture-space area (overlapping UVs, e.g. every leaf card on one atlas cell, count
once per triangle). Triangles smaller than a texel contribute their centroid's texel, weighted
by their area in texels. UVs wrap (REPEAT, the glTF default). Identical UV triangles (leaf
cards sharing an atlas cell) are rasterised once and weighted by their count; when the
triangles would still need more than MAX_TEXELS texel tests, a coarser mip of the pass mask
(the share of passing texels per coarse texel) is used.

A small Numba kernel: no library rasterises "count covered texels passing a test" per
triangle (PIL/skimage draw fill masks, losing overlaps), and a Python loop over 20 000 leaf
triangles would take seconds.
"""

from __future__ import annotations

import numba
import numpy as np

#: Texel tests per call before the mask is taken one mip level coarser.
MAX_TEXELS = 30_000_000


@numba.njit(cache=False, inline="always")
def _in(e: float, ex: float, ey: float) -> bool:
    """Inside an edge; a texel centre exactly on it counts for one of the two triangles that
    share it (they run the edge in opposite directions): a fill rule, so no texel counts
    twice."""
    return e > 0 or (e == 0 and (ey > 0 or (ey == 0 and ex > 0)))


@numba.njit(cache=False, nogil=True)
def _count(uv_px: np.ndarray, weight: np.ndarray, opaque: np.ndarray) -> tuple[float, float]:
    h, w = opaque.shape
    inside_total = 0.0
    pass_total = 0.0
    for t in range(uv_px.shape[0]):
        x0, y0 = uv_px[t, 0, 0], uv_px[t, 0, 1]
        x1, y1 = uv_px[t, 1, 0], uv_px[t, 1, 1]
        x2, y2 = uv_px[t, 2, 0], uv_px[t, 2, 1]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 == 0.0:
            continue
        sgn = 1.0 if area2 > 0 else -1.0
        cx0 = int(np.floor(min(x0, x1, x2)))
        cx1 = int(np.ceil(max(x0, x1, x2)))
        cy0 = int(np.floor(min(y0, y1, y2)))
        cy1 = int(np.ceil(max(y0, y1, y2)))
        n_in = 0
        n_pass = 0.0
        for yy in range(cy0, cy1 + 1):
            py = yy + 0.5
            for xx in range(cx0, cx1 + 1):
                px = xx + 0.5
                e0 = ((x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)) * sgn
                e1 = ((x2 - x1) * (py - y1) - (y2 - y1) * (px - x1)) * sgn
                e2 = ((x0 - x2) * (py - y2) - (y0 - y2) * (px - x2)) * sgn
                if (
                    _in(e0, (x1 - x0) * sgn, (y1 - y0) * sgn)
                    and _in(e1, (x2 - x1) * sgn, (y2 - y1) * sgn)
                    and _in(e2, (x0 - x2) * sgn, (y0 - y2) * sgn)
                ):
                    n_in += 1
                    n_pass += opaque[yy % h, xx % w]
        if n_in > 0:
            inside_total += n_in * weight[t]
            pass_total += n_pass * weight[t]
        else:  # sub-texel triangle: its centroid's texel, weighted by its area in texels
            a = abs(area2) * 0.5
            cx = int(np.floor((x0 + x1 + x2) / 3.0)) % w
            cy = int(np.floor((y0 + y1 + y2) / 3.0)) % h
            inside_total += a * weight[t]
            pass_total += a * opaque[cy, cx] * weight[t]
    return inside_total, pass_total


def opaque_fraction(
    uvs: list[np.ndarray], faces: list[np.ndarray], alpha: np.ndarray | None, cutoff: float
) -> float:
    """Share of the UV area of the given (uvs, faces) pairs whose texels have alpha ≥ cutoff;
    1.0 without an alpha map."""
    if alpha is None:
        return 1.0
    tris = [uv.astype(np.float64)[f] for uv, f in zip(uvs, faces) if f.size]
    if not tris:
        return 1.0
    tri = np.concatenate(tris)  # (T, 3, 2)
    # leaf cards share UVs (the beech's 7456 triangles are a few atlas triangles): each
    # distinct UV triangle is rasterised once and weighted by how often it occurs
    tri = tri - np.floor(tri.min(axis=1, keepdims=True))  # REPEAT: into the first tile
    uniq, count = np.unique(np.round(tri.reshape(-1, 6), 7), axis=0, return_counts=True)
    tri = uniq.reshape(-1, 3, 2)
    opaque = (alpha >= cutoff).astype(np.float64)
    # bound the work: at most ~MAX_TEXELS texel tests, on a coarser mip of the mask (each
    # coarse texel = the share of its fine texels that pass) when the triangles are large
    area = 0.5 * np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    texels = float(area.sum()) * opaque.size
    while texels > MAX_TEXELS and min(opaque.shape) >= 2:
        h2, w2 = opaque.shape[0] // 2 * 2, opaque.shape[1] // 2 * 2
        o = opaque[:h2, :w2]
        opaque = 0.25 * (o[0::2, 0::2] + o[1::2, 0::2] + o[0::2, 1::2] + o[1::2, 1::2])
        texels /= 4
    h, w = opaque.shape
    px = np.ascontiguousarray(tri * np.array([w, h], np.float64))
    inside, passed = _count(px, count.astype(np.float64), np.ascontiguousarray(opaque))
    return float(passed / inside) if inside > 0 else 1.0


def material_alpha(m) -> np.ndarray | None:
    """The alpha map that the cut-out tests (None when the material is not cut out)."""
    tex = m.color_texture
    if tex is None or tex.shape[-1] != 4 or m.alpha_mode != "MASK":
        return None
    return tex[..., 3]
