"""A simplified level's transfer taken from level 0 by nearest vertex (numpy + scipy).

The fallback when the bake gives no transfer for a level (the bake normally computes one
for the level's own vertices). Each vertex of the simplified mesh takes the transfer of
the nearest level-0 vertex among those of the same part and whose normal faces the same
way (leaves are two-sided: a flipped normal would swap the sides), so a crown's inside
stays as dark as at level 0.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lumifolia.plants.model import PlantModel
from lumifolia.transfer.types import Transfer


def nearest_vertex_transfer(full: PlantModel, transfer: Transfer, simple: PlantModel) -> Transfer:
    """Transfer for ``simple``'s vertices from ``full``'s (same object frame)."""
    src_p = np.concatenate([p.positions for p in full.parts]).astype(np.float64)
    src_n = np.concatenate([p.normals for p in full.parts]).astype(np.float64)
    src_kind = np.concatenate(
        [np.full(p.n_vertices, p.material.kind == "leaf") for p in full.parts]
    )
    dst_p = np.concatenate([p.positions for p in simple.parts]).astype(np.float64)
    dst_n = np.concatenate([p.normals for p in simple.parts]).astype(np.float64)
    dst_kind = np.concatenate(
        [np.full(p.n_vertices, p.material.kind == "leaf") for p in simple.parts]
    )
    pick = np.zeros(dst_p.shape[0], np.int64)
    flip = np.zeros(dst_p.shape[0], bool)
    for leaf in (False, True):
        src = np.flatnonzero(src_kind == leaf)
        dst = np.flatnonzero(dst_kind == leaf)
        if dst.size == 0:
            continue
        if src.size == 0:
            src = np.arange(src_p.shape[0])
        tree = cKDTree(src_p[src])
        k = min(8, src.size)
        _, near = tree.query(dst_p[dst], k=k)
        near = np.asarray(near).reshape(dst.size, k)
        # among the k nearest, the one whose normal is best aligned (|cos| for leaves)
        cos = np.einsum("nkj,nj->nk", src_n[src[near]], dst_n[dst])
        best = np.argmax(np.abs(cos) if leaf else cos, axis=1)
        chosen = near[np.arange(dst.size), best]
        pick[dst] = src[chosen]
        flip[dst] = leaf & (cos[np.arange(dst.size), best] < 0)
    sh = transfer.shadowed[pick].copy()
    ir = transfer.interreflected[pick].copy() if transfer.interreflected is not None else None
    sh[flip] = sh[flip][:, ::-1]
    if ir is not None:
        ir[flip] = ir[flip][:, ::-1]
    offsets = np.concatenate([[0], np.cumsum([p.n_vertices for p in simple.parts])])
    return Transfer(
        transfer.order,
        sh,
        ir,
        offsets.astype(np.int64),
        {**transfer.settings, "reprojected_from": transfer.input_hash},
        "",
    )
