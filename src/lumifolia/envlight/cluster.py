"""Clustering local environments by iterated partitioning (Pauly, Gross & Kobbelt 2002).

Start with one cluster holding every instance. Repeatedly take the cluster with the
largest error and split it by the plane through its centroid perpendicular to its axis
of largest spread (the principal axis of its members' positions), until every cluster's
error is at most the threshold. Each cluster keeps one SH map (its members' mean) at its
centroid.

The error of a cluster is the mean over its members of the relative irradiance error
(:mod:`lumifolia.envlight.metrics`) made by replacing a member's environment with the
cluster mean (``criterion="mean"``), or the largest such error (``"max"``). Splitting
always the worst cluster first makes the partitions for decreasing thresholds a nested
sequence: a lower threshold only refines.

Splits are planes in *position* space, so the partition is a BSP tree: the renderer (or
anyone) finds a plant's cluster from its position alone by walking the tree — no
per-instance index has to be stored. Where the environment changes quickly (forest
edges, slopes), the error is large and the tree refines there by itself.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from lumifolia.envlight.metrics import FLOOR, grouped_rel_error, irradiance_features


@dataclass
class Clustering:
    """Result of the partitioning.

    centroids (C, 3) world positions; maps (C, n², 3) mean SH; radius (C,) RMS member distance
    to the centroid; errors (C,); labels (N,) cluster of each instance; the BSP tree as
    node_axis (M, 3), node_offset (M,), node_children (M, 2) (−1 for leaves), node_leaf (M,)
    (cluster id of a leaf node, −1 for inner nodes).
    """

    centroids: np.ndarray
    maps: np.ndarray
    radius: np.ndarray
    errors: np.ndarray
    labels: np.ndarray
    node_axis: np.ndarray
    node_offset: np.ndarray
    node_children: np.ndarray
    node_leaf: np.ndarray
    threshold: float
    criterion: str
    positional: bool = True  # splits in position only: locate() finds a plant's cluster by position
    # mixed-order store (see cluster_environments(high_band_factor=...)): the clusters keep
    # only bands l < low_order; bands l ≥ low_order come from the coarser ``high`` clustering,
    # cluster c using high cluster ``high_of_cluster[c]``. ``maps`` is then the expanded view
    # (own low bands + the high cluster's high bands), so every consumer works unchanged.
    low_order: int | None = None
    high: Clustering | None = None
    high_of_cluster: np.ndarray | None = None
    # clustered on other features than the maps' irradiance (a relightable bake's
    # sky-independent signature, envlight/signature.py): each cluster's mean features
    # (C, F), ``feature_groups`` lightings side by side; interpolation's similarity uses them
    features: np.ndarray | None = None
    feature_groups: int = 1

    @property
    def n_clusters(self) -> int:
        return int(len(self.centroids))

    def storage_bytes(self) -> int:
        """Bytes to keep: maps (float32), centroids + radii, and either the BSP tree (positional)
        or one cluster index per instance (uint16 up to 65,536 clusters, else uint32)."""
        c, m = self.n_clusters, len(self.node_offset)
        maps = self.maps[0].size * 4 * c if c else 0
        extra = 0
        if self.high is not None and c:
            # low bands per cluster, plus the high clustering's high bands, its centroids and
            # radii, and a uint16/uint32 table cluster → high cluster
            lo, n2 = self.low_order**2, self.maps.shape[1]
            maps = lo * 3 * 4 * c
            hc = self.high.n_clusters
            extra = (n2 - lo) * 3 * 4 * hc + hc * 4 * 4 + c * (2 if hc <= 65536 else 4)
        if self.positional:
            index = m * (3 * 4 + 4 + 2 * 4 + 4)
        else:
            index = len(self.labels) * (2 if c <= 65536 else 4)
        return int(maps + c * 4 * 4 + index + extra)

    def locate(self, positions: np.ndarray) -> np.ndarray:
        """Cluster of each position by walking the BSP tree (vectorised), (P,)."""
        if not self.positional:
            raise ValueError(
                "this clustering split in feature space too: use its labels, not positions"
            )
        p = np.asarray(positions, np.float64)
        node = np.zeros(len(p), np.int64)
        for _ in range(len(self.node_offset)):
            inner = self.node_leaf[node] < 0
            if not inner.any():
                break
            ni = node[inner]
            side = (p[inner] * self.node_axis[ni]).sum(1) > self.node_offset[ni]
            node[inner] = self.node_children[ni, side.astype(int)]
        return self.node_leaf[node]


_SPLIT_DIMS = 12  # feature dimensions the split planes are chosen in (see cluster_environments)


def _member_errors(feat: np.ndarray, mean: np.ndarray, groups: int = 1) -> np.ndarray:
    if groups > 1:
        return grouped_rel_error(np.broadcast_to(mean[None], feat.shape), feat, groups)
    denom = np.maximum(feat, FLOOR * np.maximum(feat.max(axis=1, keepdims=True), 1e-12))
    return (np.abs(feat - mean[None]) / denom).mean(axis=1)


def _cluster_error(feat: np.ndarray, criterion: str, groups: int = 1) -> tuple[float, np.ndarray]:
    mean = feat.mean(axis=0)
    if len(feat) <= 1:
        return 0.0, mean
    e = _member_errors(feat, mean, groups)
    return float(e.max() if criterion == "max" else e.mean()), mean


def _split_axis(pos: np.ndarray) -> np.ndarray:
    c = pos - pos.mean(axis=0)
    cov = c.T @ c
    w, v = np.linalg.eigh(cov)
    return v[:, -1]


def cluster_environments(
    positions: np.ndarray,
    envs: np.ndarray,
    threshold: float = 0.05,
    criterion: str = "max",
    max_clusters: int | None = None,
    feature_weight: float = 0.0,
    length_scale: float = 50.0,
    high_band_factor: float | None = None,
    low_order: int = 3,
    features: np.ndarray | None = None,
    feature_groups: int = 1,
) -> Clustering:
    """Iterated partitioning of instances at ``positions`` (N, 3) with environments (N, n², 3).

    ``high_band_factor`` (> 0): a mixed-order store. Irradiance — the clustering's error
    measure — depends on bands l ≤ 2 (plus a little of l = 4: the clamped cosine's A₄ = π/24),
    so the clusters keep only bands l < ``low_order``, and bands l ≥ ``low_order`` are kept by
    a second, coarser clustering at threshold ``high_band_factor × threshold``. Worst-first
    splitting with the same split rule makes the coarse partition an ancestor of the fine
    one (nested), so each fine cluster has exactly one coarse cluster. ``storage_bytes``
    counts what is really stored (low bands of the fine clusters, high bands of the coarse
    ones, both centroid sets, the table). Threshold 0 stays exact.

    ``features`` (N, F): cluster on these instead of the environments' irradiance (a
    relightable bake's sky-independent signature, envlight/signature.py): ``feature_groups``
    lightings' irradiance features side by side, a member's error the largest over the
    lightings (each relative to its own light). The maps are still the environments' means.
    """
    if criterion not in ("mean", "max"):
        raise ValueError(f"unknown cluster error criterion {criterion!r} (mean, max)")
    pos = np.asarray(positions, np.float64)
    n = len(pos)
    if features is None:
        feat, groups = irradiance_features(envs), 1
    else:
        feat, groups = np.asarray(features, np.float64), int(feature_groups)
        if feat.shape[0] != n or feat.shape[1] % groups:
            raise ValueError(f"features {feat.shape} for {n} instances in {groups} groups")
    # split space: position / length_scale, plus (feature_weight > 0) log irradiance on the normals
    split_space = pos / length_scale
    if feature_weight > 0 and n:
        logf = np.log(np.maximum(feat, 1e-6 * max(float(feat.max()), 1e-30)))
        if logf.shape[1] > _SPLIT_DIMS:
            # many features (a relightable bake's signature, 19 lightings × 6 normals): split
            # on their leading principal components — each split's axis is an eigenproblem
            # in the split space's dimension, and 117² per split dominated the clustering
            c = logf - logf.mean(axis=0)
            _, _, vt = np.linalg.svd(c, full_matrices=False)
            logf = c @ vt[:_SPLIT_DIMS].T
        split_space = np.concatenate([split_space, feature_weight * logf], axis=1)
    max_clusters = max_clusters or max(n, 1)
    # nodes
    axis, offset, children, leaf_of = [], [], [], []
    members: dict[int, np.ndarray] = {}
    errs: dict[int, float] = {}

    def new_node(idx: np.ndarray) -> int:
        nid = len(offset)
        axis.append(np.zeros(3))
        offset.append(0.0)
        children.append([-1, -1])
        leaf_of.append(-1)
        members[nid] = idx
        errs[nid], _ = _cluster_error(feat[idx], criterion, groups)
        return nid

    heap: list[tuple[float, int]] = []
    if n:
        root = new_node(np.arange(n))
        heapq.heappush(heap, (-errs[root], root))
    n_leaves = 1 if n else 0
    done: list[int] = []
    while heap:
        neg, nid = heapq.heappop(heap)
        idx = members[nid]
        if -neg <= threshold or len(idx) <= 1 or n_leaves >= max_clusters:
            done.append(nid)
            continue
        p = split_space[idx]
        ax = _split_axis(p)
        proj = p @ ax
        off = float(proj.mean())
        right = proj > off
        if right.all() or not right.any():  # degenerate spread: split at the median rank
            order = np.argsort(proj, kind="stable")
            right = np.zeros(len(idx), bool)
            right[order[len(idx) // 2 :]] = True
            if right.all() or not right.any() or np.ptp(proj) == 0:
                done.append(nid)  # identical positions: cannot be split by a plane
                continue
            off = float((proj[order[len(idx) // 2 - 1]] + proj[order[len(idx) // 2]]) / 2)
            right = proj > off
        # world units: (pos/L)·ax > off ⇔ pos·ax > off·L; feature splits can't be walked
        axis[nid] = ax[:3] if feature_weight == 0 else np.zeros(3)
        offset[nid] = off * length_scale if feature_weight == 0 else 0.0
        a, b = new_node(idx[~right]), new_node(idx[right])
        children[nid] = [a, b]
        del members[nid]
        n_leaves += 1
        heapq.heappush(heap, (-errs[a], a))
        heapq.heappush(heap, (-errs[b], b))
    labels = np.full(n, -1, np.int64)
    cents, maps, rad, cerr, cfeat = [], [], [], [], []
    for cid, nid in enumerate(sorted(done)):
        idx = members[nid]
        leaf_of[nid] = cid
        labels[idx] = cid
        c = pos[idx].mean(axis=0)
        cents.append(c)
        maps.append(envs[idx].astype(np.float64).mean(axis=0))
        rad.append(float(np.sqrt(((pos[idx] - c) ** 2).sum(1).mean())))
        cerr.append(errs[nid])
        cfeat.append(feat[idx].mean(axis=0))
    order = envs.shape[1]
    maps_arr = np.asarray(maps, np.float32).reshape(-1, order, 3)
    high, high_of = None, None
    lo = low_order * low_order
    if high_band_factor is not None and high_band_factor > 0 and order > lo and n:
        high = cluster_environments(
            pos,
            envs,
            threshold * high_band_factor,
            criterion,
            max_clusters,
            feature_weight,
            length_scale,
            features=features,
            feature_groups=feature_groups,
        )
        # nested partitions: every member of a fine cluster is in the same coarse cluster;
        # take the most common one (only differs from "the" one when max_clusters cut the run)
        n_c = len(maps_arr)
        pair = labels * high.n_clusters + high.labels
        uniq, cnt = np.unique(pair, return_counts=True)
        best = np.full(n_c, -1, np.int64)
        best_cnt = np.zeros(n_c, np.int64)
        for u, k in zip(uniq, cnt):
            fc = u // high.n_clusters
            if k > best_cnt[fc]:
                best_cnt[fc], best[fc] = k, u % high.n_clusters
        high_of = best
        maps_arr[:, lo:] = high.maps[high_of, lo:]
    return Clustering(
        centroids=np.asarray(cents, np.float64).reshape(-1, 3),
        maps=maps_arr,
        radius=np.asarray(rad),
        errors=np.asarray(cerr),
        labels=labels,
        node_axis=np.asarray(axis, np.float64).reshape(-1, 3),
        node_offset=np.asarray(offset, np.float64),
        node_children=np.asarray(children, np.int64).reshape(-1, 2),
        node_leaf=np.asarray(leaf_of, np.int64),
        threshold=float(threshold),
        criterion=criterion,
        positional=feature_weight == 0,
        low_order=low_order if high is not None else None,
        high=high,
        high_of_cluster=high_of,
        features=None if features is None else np.asarray(cfeat).reshape(-1, feat.shape[1]),
        feature_groups=groups,
    )


# --- clustering per region, then merged (the bake's tiled lighting, envlight/tiles.py) ------

_ARRAYS = (
    "centroids",
    "maps",
    "radius",
    "errors",
    "labels",
    "node_axis",
    "node_offset",
    "node_children",
    "node_leaf",
)


def features_view(cl: Clustering) -> dict[str, np.ndarray]:
    """A relightable clustering's per-cluster signature for a reduced copy of it (the tiled
    interpolation's view, envlight/tiles.py): ``{"features", "feature_groups"}`` or {}.
    Interpolation weighs similarity on these, so they must travel with the maps."""
    if cl.features is None:
        return {}
    return {"features": np.asarray(cl.features), "feature_groups": np.array(cl.feature_groups)}


def features_from_view(v: dict) -> dict:
    """Clustering keyword arguments back from :func:`features_view`'s entries in ``v``."""
    if "features" not in v:
        return {}
    return {"features": np.asarray(v["features"]), "feature_groups": int(v["feature_groups"])}


def clustering_to_arrays(cl: Clustering, prefix: str = "") -> dict[str, np.ndarray]:
    """Every array and setting of ``cl`` as plain arrays (an npz cache entry, a task result);
    the mixed-order store's coarser clustering under ``prefix + "high."``."""
    out = {prefix + k: np.asarray(getattr(cl, k)) for k in _ARRAYS}
    out[prefix + "meta"] = np.array(
        [cl.threshold, 1.0 if cl.criterion == "max" else 0.0, float(cl.positional)]
    )
    out[prefix + "low_order"] = np.array(-1 if cl.low_order is None else cl.low_order)
    if cl.features is not None:
        out[prefix + "features"] = np.asarray(cl.features)
        out[prefix + "feature_groups"] = np.array(cl.feature_groups)
    if cl.high is not None:
        out[prefix + "high_of_cluster"] = np.asarray(cl.high_of_cluster)
        out.update(clustering_to_arrays(cl.high, prefix + "high."))
    return out


def clustering_from_arrays(d, prefix: str = "") -> Clustering:
    """Inverse of :func:`clustering_to_arrays`."""
    meta = np.asarray(d[prefix + "meta"])
    low = int(d[prefix + "low_order"])
    high = None
    if prefix + "high_of_cluster" in d:
        high = clustering_from_arrays(d, prefix + "high.")
    return Clustering(
        **{k: np.asarray(d[prefix + k]) for k in _ARRAYS},
        threshold=float(meta[0]),
        criterion="max" if meta[1] else "mean",
        positional=bool(meta[2]),
        low_order=None if low < 0 else low,
        high=high,
        high_of_cluster=None if high is None else np.asarray(d[prefix + "high_of_cluster"]),
        features=np.asarray(d[prefix + "features"]) if prefix + "features" in d else None,
        feature_groups=int(d[prefix + "feature_groups"]) if prefix + "features" in d else 1,
    )


def merge_clusterings(parts: list[Clustering], members: list[np.ndarray], n: int) -> Clustering:
    """One clustering of ``n`` instances from clusterings of disjoint regions.

    ``parts[r]`` clustered the instances ``members[r]`` (indices into the n, in the order
    its labels are); every instance is in exactly one region. Clusters are concatenated
    region by region (ids offset), labels scattered back to instance order, the mixed-order
    stores' coarser clusterings merged the same way (a fine cluster keeps its region's
    coarse cluster). The regions' BSP trees are kept side by side under a root per region
    (node ids offset) but the merged clustering is not positional: a plant's cluster is its
    label (the regions were cut by tiles, not by the tree's planes).
    """
    if len(parts) != len(members):
        raise ValueError("one member list per region clustering")
    labels = np.full(n, -1, np.int64)
    cents, maps, rad, err = [], [], [], []
    axis, off, child, leaf = [], [], [], []
    c0 = m0 = 0
    for cl, mem in zip(parts, members):
        mem = np.asarray(mem, np.int64)
        if len(mem) != len(cl.labels):
            raise ValueError("a region's members and labels differ in length")
        labels[mem] = cl.labels + c0
        cents.append(cl.centroids)
        maps.append(cl.maps)
        rad.append(cl.radius)
        err.append(cl.errors)
        axis.append(cl.node_axis)
        off.append(cl.node_offset)
        child.append(np.where(cl.node_children >= 0, cl.node_children + m0, -1))
        leaf.append(np.where(cl.node_leaf >= 0, cl.node_leaf + c0, -1))
        c0 += cl.n_clusters
        m0 += len(cl.node_offset)
    if (labels < 0).any():
        raise ValueError("the regions do not cover every instance")
    highs = [cl.high for cl in parts]
    high = high_of = None
    if parts and all(h is not None for h in highs):
        high = merge_clusterings(highs, members, n)
        offs = np.cumsum([0] + [h.n_clusters for h in highs[:-1]])
        high_of = np.concatenate([cl.high_of_cluster + o for cl, o in zip(parts, offs)])
    first = parts[0] if parts else None
    feats = None
    if parts and all(cl.features is not None for cl in parts):
        feats = np.concatenate([cl.features for cl in parts])
    cat = lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape)  # noqa: E731
    return Clustering(
        centroids=cat(cents, (0, 3)),
        maps=cat(maps, (0, 1, 3)),
        radius=cat(rad, (0,)),
        errors=cat(err, (0,)),
        labels=labels,
        node_axis=cat(axis, (0, 3)),
        node_offset=cat(off, (0,)),
        node_children=cat(child, (0, 2)).astype(np.int64),
        node_leaf=cat(leaf, (0,)).astype(np.int64),
        threshold=first.threshold if first else 0.0,
        criterion=first.criterion if first else "max",
        positional=False,
        low_order=first.low_order if (first and high is not None) else None,
        high=high,
        high_of_cluster=high_of,
        features=feats,
        feature_groups=first.feature_groups if (first and feats is not None) else 1,
    )
