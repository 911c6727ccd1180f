"""Transfer for a simplified level of detail, taken from level 0's transfer (no new trace).

Each vertex of the simplified mesh (level 1) averages the transfer of its k nearest level-0
vertices of the same kind (two-sided leaf vertices from leaves, one-sided bark from bark),
weighted by distance and by how well their normals agree:

    w_k = exp(-(d_k / h)²) · a_k,   h = distance to the k-th neighbour (≥ 1e-6 · diagonal)
    a_k = |n·n_k| for two-sided vertices, max(n·n_k, 0) for one-sided ones (+1e-3, so a vertex
    whose neighbours all face away still gets its nearest one's light)

A vertex that level 1 kept in place (a level-0 vertex within 10⁻⁶ of the diagonal, normals
within 2.6°) takes that vertex's transfer unchanged.

Then (``match_mean=True``, the default) each kind's vectors are shifted by one constant vector
so that their mean over what a viewer sees equals level 0's, per side (``weights="seen"``: each
vertex weighted by the alpha-tested rays from 32 views around the plant that first meet it,
transfer.seen; ``"area"``: by its area, the whole crown's mean): the seen crown's mean
irradiance then equals level 0's under every sky (the transfer is linear in L). Why seen, not
area: a coarser level shows other parts of the crown than level 0 — in ``lod check`` under
noon_grass, level 1's sky term read 0.76 (Tree_3) of level 0's with the area match, 0.995 with
the seen match (Birch_1 1.000, shrub 1.006). Why a match at all: simplifiers keep some
cards and drop others, and which they keep is not neutral — on the Quaternius trees the kept
leaf vertices are 12–15 % brighter than the crown's average, so the gathered transfer alone
draws level 1 brighter than level 0 (measured, docs/prt.md). An attempt to scatter each level-0
vertex's area onto its nearest level-1 vertex instead made it worse (+19–23 %), not kept.

Why this and not a new trace: ``lumifolia.transfer.compute_transfer(level1)`` traces the
simplified crown, which is more open than level 0 (fewer, bigger cards), so it is lit more; this
keeps level 0's occlusion. docs/prt.md measures both against level 0 (the "level-1 study").
KD-tree: scipy's cKDTree (well kept, C); the weighting is a few numpy lines.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lumifolia.errors import LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.transfer.geometry import is_two_sided
from lumifolia.transfer.types import Transfer

NEIGHBOURS = 8
_BLOCK = 8192  # destination vertices per gather (bounds the (B, k, 2, n², 3) temporaries)


def _flat(model: PlantModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pos = np.concatenate([np.asarray(p.positions, np.float64).reshape(-1, 3) for p in model.parts])
    nrm = np.concatenate([np.asarray(p.normals, np.float64).reshape(-1, 3) for p in model.parts])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    two = np.concatenate([np.full(p.n_vertices, is_two_sided(p.material)) for p in model.parts])
    return pos, nrm, two


def neighbour_weights(
    src_pos: np.ndarray,
    src_nrm: np.ndarray,
    src_two: np.ndarray,
    dst_pos: np.ndarray,
    dst_nrm: np.ndarray,
    dst_two: np.ndarray,
    k: int = NEIGHBOURS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(idx (D, k) into src, weights (D, k) summing to 1, flip (D, k) bool: swap the sides)."""
    d_count = dst_pos.shape[0]
    idx = np.zeros((d_count, k), np.int64)
    wts = np.zeros((d_count, k), np.float64)
    flip = np.zeros((d_count, k), bool)
    diag = float(np.linalg.norm(np.ptp(src_pos, axis=0))) or 1.0
    for two in (False, True):
        dst = np.flatnonzero(dst_two == two)
        if dst.size == 0:
            continue
        src = np.flatnonzero(src_two == two)
        if src.size == 0:  # no vertex of that kind at level 0: take any
            src = np.arange(src_pos.shape[0])
        kk = min(k, src.size)
        dist, near = cKDTree(src_pos[src]).query(dst_pos[dst], k=kk)
        dist, near = dist.reshape(dst.size, kk), near.reshape(dst.size, kk)
        h = np.maximum(dist[:, -1:], 1e-6 * diag)
        cos = np.einsum("dkj,dj->dk", src_nrm[src[near]], dst_nrm[dst])
        align = (np.abs(cos) if two else np.maximum(cos, 0.0)) + 1e-3
        w = np.exp(-((dist / h) ** 2)) * align
        # A vertex that level 1 kept where it was (same place, same facing) keeps its transfer.
        same = (dist[:, 0] < 1e-6 * diag) & (np.abs(cos[:, 0]) > 0.999)
        w[same] = 0.0
        w[same, 0] = 1.0
        w /= w.sum(axis=1, keepdims=True)
        idx[dst, :kk] = src[near]
        wts[dst, :kk] = w
        flip[dst, :kk] = two & (cos < 0.0)
    return idx, wts, flip


def _gather(t: np.ndarray, idx: np.ndarray, wts: np.ndarray, flip: np.ndarray) -> np.ndarray:
    """Σ_k w_k t[idx_k] with the two sides swapped where flip: t (V, 2, ...) → (D, 2, ...)."""
    out = np.empty((idx.shape[0],) + t.shape[1:], np.float32)
    for a in range(0, idx.shape[0], _BLOCK):
        b = min(a + _BLOCK, idx.shape[0])
        g = t[idx[a:b]].astype(np.float64)  # (B, k, 2, ...)
        f = flip[a:b]
        g[f] = g[f][:, ::-1]
        out[a:b] = np.einsum("bk,bk...->b...", wts[a:b], g)
    return out


def _match_mean(t1: np.ndarray, area1: np.ndarray, t0: np.ndarray, area0: np.ndarray, k0, k1):
    """Shift t1's rows of one kind so their area-weighted mean equals t0's (in place)."""
    if not (k0.any() and k1.any()):
        return
    m0 = np.tensordot(area0[k0], np.asarray(t0[k0], np.float64), 1) / area0[k0].sum()
    m1 = np.tensordot(area1[k1], np.asarray(t1[k1], np.float64), 1) / area1[k1].sum()
    t1[k1] += (m0 - m1).astype(t1.dtype)


def _match_seen(t1: np.ndarray, w1: np.ndarray, t0: np.ndarray, w0: np.ndarray, k0, k1) -> bool:
    """Shift t1's rows of one kind so that their mean weighted by how much of each vertex is
    seen (transfer.seen, both sides together: a seen leaf shows one side's reflection and the
    other's translucency) equals t0's, per side (in place); False (nothing done) where either
    level shows less than one ray's worth of that kind.

    Per-side weights (each side by the rays meeting it) were tried: Tree_3's level-1 sky term
    in lod check went 0.76 → 1.09, not 1.00 — they leave the translucent side unmatched."""
    s0, s1 = w0[k0].sum(), w1[k1].sum()
    if not (k0.any() and k1.any()) or s0 < 1.0 or s1 < 1.0:
        return False
    m0 = np.tensordot(w0[k0], np.asarray(t0[k0], np.float64), 1) / s0
    m1 = np.tensordot(w1[k1], np.asarray(t1[k1], np.float64), 1) / s1
    t1[k1] += (m0 - m1).astype(t1.dtype)
    return True


def transfer_for_level(
    level0_model: PlantModel,
    level0_transfer: Transfer,
    level_model: PlantModel,
    *,
    match_mean: bool = True,
    weights: str = "seen",
) -> Transfer:
    """Transfer for ``level_model``'s vertices (all parts, part order) from level 0's.

    Both models in the same object frame (``lumifolia.plants.simplify`` and
    ``lumifolia.lod.levels.mesh_levels`` keep it). Two-sided vertices whose level-1 normal
    points the other way take level 0's sides swapped; one-sided (bark) vertices keep side 1
    zero, as compute_transfer does.
    """
    t0 = level0_transfer
    if t0.shadowed.shape[0] != level0_model.n_vertices:
        raise LumifoliaError(
            f"transfer_for_level: the level-0 transfer has {t0.shadowed.shape[0]} vertices, "
            f"the level-0 model {level0_model.name!r} {level0_model.n_vertices}"
        )
    if not level_model.parts or level_model.n_vertices == 0:
        raise LumifoliaError(f"transfer_for_level: level model {level_model.name!r} is empty")
    sp, sn, st = _flat(level0_model)
    dp, dn, dt = _flat(level_model)
    if not (np.isfinite(dp).all() and np.isfinite(dn).all()):
        raise LumifoliaError(f"transfer_for_level: {level_model.name!r} holds NaN/Inf positions")
    idx, wts, flip = neighbour_weights(sp, sn, st, dp, dn, dt)
    shadowed = _gather(np.asarray(t0.shadowed, np.float32), idx, wts, flip)
    inter = _gather(np.asarray(t0.interreflected, np.float32), idx, wts, flip)
    if weights not in ("seen", "area"):
        raise LumifoliaError(
            f"transfer_for_level: weights must be 'seen' or 'area', not {weights!r}"
        )
    if match_mean:
        from lumifolia.transfer.measure import vertex_areas

        a0, a1 = vertex_areas(level0_model), vertex_areas(level_model)
        seen = None
        if weights == "seen":
            from lumifolia.transfer.seen import bounding_sphere_of, seen_weights

            c, r = bounding_sphere_of(level0_model)
            seen = (seen_weights(level0_model, c, r).sum(1), seen_weights(level_model, c, r).sum(1))
        for kind in (False, True):
            for arr, src in ((shadowed, t0.shadowed), (inter, t0.interreflected)):
                k0, k1 = st == kind, dt == kind
                if seen is None or not _match_seen(arr, seen[1], src, seen[0], k0, k1):
                    _match_mean(arr, a1, src, a0, k0, k1)
    shadowed[~dt, 1] = 0.0
    inter[~dt, 1] = 0.0
    settings = dict(t0.settings)
    settings["reprojected_from"] = {
        "vertices": int(level0_model.n_vertices),
        "k": NEIGHBOURS,
        "match_mean": bool(match_mean),
        "weights": weights,
    }
    return Transfer(
        order=t0.order,
        shadowed=shadowed,
        interreflected=inter,
        part_offsets=level_model.vertex_offsets(),
        settings=settings,
        input_hash=t0.input_hash,
    )
