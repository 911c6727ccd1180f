"""Transfer compression: float16 storage and clustered PCA (Sloan, Hall, Hart & Snyder 2003).

Per vertex side the renderer needs the vector x = [shadowed (n²), interreflected (n²·3)].

- float16: halves storage; the error is round-off relative to each coefficient (≈ 5e-4).
- CPCA: vectors are clustered (k-means), and within each cluster approximated by the
  cluster mean plus M principal components: x ≈ μ_k + Σ_m w_m b_km. Storage per vertex
  side is M weights and a cluster label instead of n²·4 floats; the shading is still a
  dot product per cluster (the renderer can pre-multiply μ_k and b_km with the
  environment once per cluster — Sloan et al.'s point). One refinement pass reassigns
  each vector to the cluster that reconstructs it best, then refits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lumifolia.transfer.types import Transfer


def transfer_vectors(t: Transfer) -> np.ndarray:
    """(V·2, n² + 3n²) float32: per vertex side, shadowed then interreflected (coeff-major)."""
    v, _, n2 = t.shadowed.shape
    return np.concatenate(
        [t.shadowed.reshape(v * 2, n2), t.interreflected.reshape(v * 2, n2 * 3)], axis=1
    ).astype(np.float32)


def from_vectors(x: np.ndarray, like: Transfer) -> Transfer:
    v, _, n2 = like.shadowed.shape
    return Transfer(
        order=like.order,
        shadowed=x[:, :n2].reshape(v, 2, n2).astype(np.float32),
        interreflected=x[:, n2:].reshape(v, 2, n2, 3).astype(np.float32),
        part_offsets=like.part_offsets,
        settings=dict(like.settings),
        input_hash=like.input_hash,
    )


def to_float16(t: Transfer) -> Transfer:
    """The transfer as it comes back from float16 storage."""
    return from_vectors(transfer_vectors(t).astype(np.float16).astype(np.float32), t)


@dataclass
class CPCA:
    labels: np.ndarray  # (N,) int32
    means: np.ndarray  # (K, D) float32
    basis: np.ndarray  # (K, M, D) float32, orthonormal rows per cluster
    weights: np.ndarray  # (N, M) float32

    def reconstruct(self) -> np.ndarray:
        out = np.empty((self.labels.shape[0], self.means.shape[1]), np.float32)
        for c in range(self.means.shape[0]):  # per cluster: no (N, M, D) gather
            idx = np.nonzero(self.labels == c)[0]
            out[idx] = self.means[c] + self.weights[idx] @ self.basis[c]
        return out

    def floats(self) -> int:
        """Stored numbers (weights + labels + per-cluster tables)."""
        return self.weights.size + self.labels.size + self.means.size + self.basis.size


def _fit_clusters(x: np.ndarray, labels: np.ndarray, k: int, m: int):
    d = x.shape[1]
    means = np.zeros((k, d), np.float32)
    basis = np.zeros((k, m, d), np.float32)
    for c in range(k):
        xc = x[labels == c]
        if xc.shape[0] == 0:
            continue
        means[c] = xc.mean(axis=0)
        r = (xc - means[c]).astype(np.float64)
        # Principal axes from the D×D scatter matrix (eigh): far cheaper than an SVD of the rows.
        _, vecs = np.linalg.eigh(r.T @ r)
        top = vecs[:, ::-1][:, : min(m, d)].T
        basis[c, : top.shape[0]] = top
    return means, basis


def _nearest(x: np.ndarray, centres: np.ndarray, chunk: int = 65536) -> np.ndarray:
    """Index of the nearest centre per row (squared distances via one matrix product a chunk)."""
    c2 = np.einsum("kd,kd->k", centres, centres)
    out = np.empty(x.shape[0], np.int64)
    for s in range(0, x.shape[0], chunk):
        xs = x[s : s + chunk]
        out[s : s + chunk] = np.argmin(c2[None, :] - 2.0 * xs @ centres.T, axis=1)
    return out


def cpca_fit(
    x: np.ndarray,
    clusters: int = 64,
    components: int = 8,
    seed: int = 0,
    refine: int = 1,
    sample: int = 20000,
) -> CPCA:
    """Clustered PCA of row vectors x (N, D).

    k-means (scipy, k-means++ start) on a random sample of ``sample`` rows, every row to
    its nearest centre, PCA per cluster; ``refine`` passes then move each row to the cluster
    that reconstructs it best and refit (Sloan et al. 2003's iteration).
    """
    from scipy.cluster.vq import kmeans2

    x = np.asarray(x, np.float32)
    k = int(min(clusters, x.shape[0]))
    rng = np.random.default_rng(seed)
    sub = x[rng.choice(x.shape[0], min(sample, x.shape[0]), replace=False)]
    centres, _ = kmeans2(sub.astype(np.float64), k, minit="++", seed=seed, iter=10)
    labels = _nearest(x, centres.astype(np.float32))
    means, basis = _fit_clusters(x, labels, k, components)
    for _ in range(int(refine)):
        best = np.full(x.shape[0], np.inf)
        new = labels.copy()
        for c in range(k):
            r = x - means[c]
            w = r @ basis[c].T
            err = np.einsum("nd,nd->n", r, r) - np.einsum("nm,nm->n", w, w)
            better = err < best
            best[better] = err[better]
            new[better] = c
        labels = new
        means, basis = _fit_clusters(x, labels, k, components)
    weights = np.zeros((x.shape[0], basis.shape[1]), np.float32)
    for c in range(k):
        idx = np.nonzero(labels == c)[0]
        weights[idx] = (x[idx] - means[c]) @ basis[c].T
    return CPCA(labels.astype(np.int32), means, basis, weights.astype(np.float32))
