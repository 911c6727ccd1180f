"""Interreflection as a sparse linear operator over vertex sides (Sloan et al. 2002, §5).

A ray from vertex p (side s_p) in direction ω that hits surface point q brings p
the radiance q sends back along -ω. q is diffuse, so that radiance is, per colour
channel c,

    L_q = ρ_q/π · E_(side of q facing p)(q) + τ_q/π · E_(other side)(q)

(reflection on the side the ray arrives from, diffuse transmission through a
leaf from the other side). In transfer form, with T the previous bounce's
transfer interpolated at q from its triangle's vertices, the next bounce is

    T_b[p, s_p] = Σ_hits  w_k |n_p·ω_k| · Σ_j β_j O_(b-1)[q_j, s_q],
    O[v, s]     = ρ_v/π · T[v, s] + τ_v/π · T[v, 1-s],

with w_k = 4π/S the quadrature weight and β the barycentrics. The hit records
(which vertex-side each ray lands on, with which weight) do not change between
bounces, so they are stored once as a sparse matrix W (2V × 2V, row 2p+s) and
each bounce is one sparse-times-dense product W @ O with O of shape (2V, n²·3).

Barycentric interpolation can be kept exact (3 entries per hit) or replaced by
picking one corner with probability β_j (1 entry per hit; an unbiased estimate of
the same interpolation, 3× less memory and work; the default, see docs/prt.md).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp


def operator(
    rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n_vertices: int
) -> sp.csr_matrix:
    """W from hit entries sorted by row (duplicates allowed: the product sums them)."""
    n = 2 * int(n_vertices)
    rows = np.asarray(rows, np.int64)
    if rows.size and np.any(rows[1:] < rows[:-1]):
        order = np.argsort(rows, kind="stable")
        rows, cols, vals = rows[order], np.asarray(cols)[order], np.asarray(vals)[order]
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return sp.csr_matrix(
        (np.asarray(vals, np.float32), np.asarray(cols, np.int32), indptr), shape=(n, n)
    )


def operator_from_rows(
    row_counts: np.ndarray, cols: np.ndarray, vals: np.ndarray, n_vertices: int
) -> sp.csr_matrix:
    """W from its CSR row lengths (2V,) and the entries in row order (no sort, no row array)."""
    n = 2 * int(n_vertices)
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.asarray(row_counts, np.int64), out=indptr[1:])
    return sp.csr_matrix(
        (np.asarray(vals, np.float32), np.asarray(cols, np.int32), indptr), shape=(n, n)
    )


def outgoing(transfer: np.ndarray, albedo: np.ndarray, transmittance: np.ndarray) -> np.ndarray:
    """O[v, s] = ρ_v/π T[v, s] + τ_v/π T[v, 1-s].

    transfer (V, 2, C) scalar or (V, 2, C, 3) RGB; albedo, transmittance (V, 3)
    → (V, 2, C, 3) float32.
    """
    t = np.asarray(transfer, np.float32)
    rho = (np.asarray(albedo, np.float32) / np.pi)[:, None, None, :]
    tau = (np.asarray(transmittance, np.float32) / np.pi)[:, None, None, :]
    if t.ndim == 3:
        t = t[..., None]
    return rho * t + tau * t[:, ::-1]


def _row_blocks(w: sp.csr_matrix, threads: int) -> list[sp.csr_matrix]:
    """W cut into one row block per thread with equal entry counts, as views (no copy)."""
    n = w.shape[0]
    if threads <= 1 or n < 1024:
        return [w]
    cuts = np.searchsorted(w.indptr, np.linspace(0, w.nnz, threads + 1)).clip(0, n)
    cuts[0], cuts[-1] = 0, n
    out = []
    for r0, r1 in zip(cuts[:-1], cuts[1:]):
        p0, p1 = w.indptr[r0], w.indptr[r1]
        out.append(
            sp.csr_matrix(
                (w.data[p0:p1], w.indices[p0:p1], w.indptr[r0 : r1 + 1] - p0),
                shape=(int(r1 - r0), w.shape[1]),
                copy=False,
            )
        )
    return out


def _matmul(blocks: list[sp.csr_matrix], x: np.ndarray) -> np.ndarray:
    if len(blocks) == 1:
        return np.asarray(blocks[0] @ x)
    # scipy's sparse product releases the GIL: one row block per thread.
    with ThreadPoolExecutor(len(blocks)) as ex:
        parts = list(ex.map(lambda b: np.asarray(b @ x), blocks))
    return np.concatenate(parts)


def apply_bounces(
    w: sp.csr_matrix,
    first: np.ndarray,
    albedo: np.ndarray,
    transmittance: np.ndarray,
    bounces: int,
    threads: int = 2,
) -> list[np.ndarray]:
    """Transfer of each bounce 1..bounces, (V, 2, n², 3) float32 each.

    ``first`` is the light that reached each side straight from the environment
    (the shadowed transfer, (V, 2, n²)); bounce b is W @ O(bounce b-1).
    """
    v = first.shape[0]
    prev = np.asarray(first, np.float32)
    out = []
    blocks = _row_blocks(w, threads) if bounces > 0 else []
    for _ in range(int(bounces)):
        o = outgoing(prev, albedo, transmittance)  # (V, 2, n², 3)
        c = o.shape[2] * o.shape[3]
        nxt = _matmul(blocks, o.reshape(2 * v, c)).reshape(o.shape).astype(np.float32, copy=False)
        out.append(nxt)
        prev = nxt
    return out
