"""Relightable local environments (issue 17, groundwork): the linear operator from the sky
to every cluster's environment.

For fixed geometry and sun direction the local environment of an instance is linear in the
residual sky's SH coefficients L (escaped rays carry the sky, the bounce off terrain and
crowns carries the sky's irradiance, a linear map of L) and in the sun's irradiance E_sun
(its bounce): per colour channel c,

    env[i, c] = Σ_j A[i, j, c] · L[j, c] + B[i, c] · E_sun[c]

with A (n², n², 3) and B (n², 3) per instance. One exception: the bounce clamps the sky's
band-limited irradiance at zero (local.py), which only acts where a sky's SH ringing goes
negative — never for a sky whose irradiance is positive on every normal (real skies);
the operator is built without the clamp, so it is exact for those.

A is built column by column: with the sky set to Y_j in all three channels (no sun) the
environment computed is column j for every channel at once (the channels never mix); B is
one more run with no sky and a unit sun. That is n² + 1 local-environment runs on one
occlusion scene and one sun grid (the ray marching is what costs; the BVH is shared).

Clusters: a cluster's map is the mean of its members' environments (bands l ≤ 2 from the
fine clusters, bands 3–4 from the coarser nested ones in the mixed-order store), so its
operator is the mean of its members' operators, row block by row block. Per instance the
interpolation weights of the bake (which depend on the baked sky's maps) are kept fixed,
so relit instance environments are the same convex blend of relit cluster maps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lumifolia.envlight.cluster import Clustering
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.prepare import choose_mode, scene_proxies
from lumifolia.envlight.sungrid import SunGrid
from lumifolia.scene.types import Scene


@dataclass
class EnvOperator:
    """sky (M, n², n², 3): env[m, i, c] = Σ_j sky[m, i, j, c] L[j, c]; sun (M, n², 3): the
    environments under a sun of irradiance 1 in each channel from ``sun_direction`` (None:
    the scene had no sun, sun is zero). M = instances or clusters."""

    sky: np.ndarray
    sun: np.ndarray
    sun_direction: np.ndarray | None

    def apply(self, sky_sh: np.ndarray, sun_irradiance=None) -> np.ndarray:
        """(M, n², 3) environments under the sky SH (n², 3) and sun irradiance (3,)."""
        n2 = self.sky.shape[1]
        L = np.zeros((n2, 3))
        c = np.asarray(sky_sh, np.float64)
        L[: min(n2, len(c))] = c[:n2]
        out = np.einsum("mijc,jc->mic", self.sky, L)
        if sun_irradiance is not None:
            out += self.sun * np.asarray(sun_irradiance, np.float64)[None, None, :3]
        return out.astype(np.float32)

    def nbytes(self) -> int:
        return int(self.sky.nbytes + self.sun.nbytes)


def instance_operator(
    scene: Scene,
    order: int = 5,
    n_dirs: int = 128,
    mode: str = "auto",
    multi_point: bool = True,
    progress: bool = False,
) -> EnvOperator:
    """Per-instance operator (scene order) for ``scene``'s geometry and sun direction."""
    from tqdm import tqdm

    mode = choose_mode(scene, mode)
    occ = OcclusionScene(scene, scene_proxies(scene), mode)
    n2 = order * order
    sun = scene.sky.sun
    grid = SunGrid(occ, scene, sun.direction) if sun is not None else None
    cols = []
    for j in tqdm(range(n2), desc="environment operator", disable=not progress, leave=False):
        basis = np.zeros((n2, 3), np.float32)
        basis[j] = 1.0
        s = replace(scene, sky=replace(scene.sky, sh=basis, sun=None))
        cols.append(
            local_environments_flat(
                s, {}, order, n_dirs, mode, multi_point, progress=False, occ=occ, clamp=False
            ).astype(np.float64)
        )
    a = np.stack(cols, axis=2)  # (N, n², n², 3): column j = the basis sky's environment
    if sun is None:
        b = np.zeros((a.shape[0], n2, 3))
    else:
        unit = replace(sun, irradiance=np.ones(3, np.float32))
        s = replace(scene, sky=replace(scene.sky, sh=np.zeros((n2, 3), np.float32), sun=unit))
        b = local_environments_flat(
            s,
            {},
            order,
            n_dirs,
            mode,
            multi_point,
            progress=False,
            occ=occ,
            clamp=False,
            sun_grid=grid,
        ).astype(np.float64)
    direction = None if sun is None else np.asarray(sun.direction, np.float64)
    return EnvOperator(a, b, direction)


def _mean_by(labels: np.ndarray, n: int, x: np.ndarray) -> np.ndarray:
    counts = np.bincount(labels, minlength=n).astype(np.float64)
    out = np.zeros((n,) + x.shape[1:])
    np.add.at(out, labels, x)
    return out / np.maximum(counts, 1).reshape((n,) + (1,) * (x.ndim - 1))


def cluster_operator(op: EnvOperator, clustering: Clustering) -> EnvOperator:
    """The operator of every cluster's map (C, ...): the mean of its members' operators, with
    the mixed-order store's high bands taken from the coarser clusters as the maps are."""
    c = clustering.n_clusters
    sky = _mean_by(clustering.labels, c, op.sky)
    sun = _mean_by(clustering.labels, c, op.sun)
    if clustering.high is not None and clustering.low_order is not None:
        lo = clustering.low_order**2
        h = clustering.high
        hs = _mean_by(h.labels, h.n_clusters, op.sky)
        hb = _mean_by(h.labels, h.n_clusters, op.sun)
        sky[:, lo:] = hs[clustering.high_of_cluster, lo:]
        sun[:, lo:] = hb[clustering.high_of_cluster, lo:]
    return EnvOperator(sky, sun, op.sun_direction)


def relight_instances(
    cluster_op: EnvOperator,
    index: np.ndarray,
    weights: np.ndarray,
    sky_sh: np.ndarray,
    sun_irradiance=None,
) -> np.ndarray:
    """(N, n², 3) instance environments under a new sky from the cluster operator and the
    bake's fixed interpolation (``index``, ``weights`` (N, k) of interpolation_weights)."""
    maps = cluster_op.apply(sky_sh, sun_irradiance)
    return np.einsum("pk,pkac->pac", weights, maps[index]).astype(np.float32)
