"""Each plant's environment from nearby cluster maps: convex Gaussian weights over similar clusters.

For a plant at p in cluster c₀ (found from p by the BSP tree), the candidates are c₀ and
the k nearest cluster centroids (a KD-tree). A candidate j takes part only if its map is
*similar* to c₀'s — the relative irradiance difference of the two maps is at most the
clustering threshold — so a border plant (its own small cluster, lit from the open side)
is never averaged with the interior clusters next to it, while plants between similar
clusters are blended smoothly instead of jumping at the cluster border. Weights
w_j = exp(−|p − c_j|² / (2σ²)), σ = c₀'s RMS radius; they are positive and normalised, so the
result is a convex combination and never leaves the range of the maps it blends.
"""

from __future__ import annotations

import numpy as np

from lumifolia.envlight.cluster import Clustering
from lumifolia.envlight.metrics import grouped_rel_error, irradiance_features


def interpolation_weights(
    clustering: Clustering,
    positions: np.ndarray,
    k: int = 8,
    similarity: float | None = None,
    labels: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(idx (P, k+1) cluster ids, w (P, k+1) convex weights); unused slots have weight 0."""
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, np.float64)
    c = clustering.n_clusters
    if labels is None:
        labels = clustering.locate(pos) if clustering.positional else clustering.labels
    own = np.asarray(labels)
    kk = min(k, c)
    if kk > 0 and c > 1:
        _, nn = cKDTree(clustering.centroids).query(pos, k=kk)
        nn = nn.reshape(len(pos), kk)
        idx = np.concatenate([own[:, None], nn], axis=1)
    else:
        idx = own[:, None]
    sim = 0.5 * clustering.threshold if similarity is None else similarity
    # similarity on what the clustering split on: the maps' irradiance, or (a relightable
    # bake) the clusters' sky-independent signature, so the weights do not depend on the sky
    if clustering.features is not None:
        feat, groups = np.asarray(clustering.features, np.float64), clustering.feature_groups
    else:
        feat, groups = irradiance_features(clustering.maps), 1  # (C, 6)
    diff = grouped_rel_error(
        feat[idx].reshape(-1, feat.shape[1]), np.repeat(feat[own], idx.shape[1], axis=0), groups
    ).reshape(idx.shape)
    ok = diff <= sim + 1e-12
    ok[:, 1:] &= idx[:, 1:] != own[:, None]  # own cluster counted once
    ok[:, 0] = True
    sigma = np.maximum(clustering.radius[own], 1e-6)
    d2 = ((pos[:, None, :] - clustering.centroids[idx]) ** 2).sum(-1)
    w = np.exp(-d2 / (2 * sigma[:, None] ** 2)) * ok
    # the own cluster always keeps a weight (also when the plant is far from its centroid)
    w[:, 0] = np.maximum(w[:, 0], 1e-6)
    w /= w.sum(axis=1, keepdims=True)
    return idx, w


def interpolate_environments(
    clustering: Clustering,
    positions: np.ndarray,
    k: int = 8,
    similarity: float | None = None,
    labels: np.ndarray | None = None,
    chunk: int = 16384,
) -> np.ndarray:
    """Reconstructed environments (P, n², 3) float32 (see the module docstring)."""
    p = len(positions)
    out = np.empty((p,) + clustering.maps.shape[1:], np.float32)
    if p == 0:
        return out
    for s in range(0, p, chunk):
        e = min(s + chunk, p)
        idx, w = interpolation_weights(
            clustering, positions[s:e], k, similarity, None if labels is None else labels[s:e]
        )
        out[s:e] = np.einsum("pk,pkac->pac", w, clustering.maps[idx], optimize=True)
    return out
