"""Relightable local environments (issue 17): the linear operator from the sky to every
cluster's environment, and :class:`RelightData`, what the bake keeps of it.

``RelightData`` (built by envlight/operator.py in one ray pass, cached by
``prepare.scene_lighting_part``) holds per cluster the operator rows and the sun's bounce
for the stored sun directions, plus the bake's interpolation weights per instance:
relighting is the new sky's SH through one product per cluster, a blend of at most four
stored sun directions, and one sparse product (N × C) to the instances.

The rest of this module is the reference the tests check it against: ``instance_operator``
builds the per-instance operator with n² + 1 full local-environment runs for the one sun
direction of the scene (exact, slow, (N, n², n², 3) big).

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

import json
from dataclasses import dataclass, replace

import numpy as np

from lumifolia.envlight.cluster import Clustering
from lumifolia.envlight.geometry import OcclusionScene
from lumifolia.envlight.local import local_environments_flat
from lumifolia.envlight.sundirs import SunDirections
from lumifolia.envlight.sungrid import SunGrid
from lumifolia.scene.types import Scene
from lumifolia.sky.types import SkyLight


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

    from lumifolia.envlight.prepare import choose_mode, scene_proxies  # prepare imports us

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


def _sky_input(sky_sh: np.ndarray, n_in: int) -> np.ndarray:
    c = np.asarray(sky_sh, np.float64)
    out = np.zeros((n_in, 3))
    n = min(n_in, len(c))
    out[:n] = c[:n, :3]
    return out


@dataclass
class RelightData:
    """What a bake keeps to relight its local environments under any sky (issue 17).

    order: the environments' SH order (n² rows); inputs are the sky's first n_in =
    max(n², 9) coefficients (the bounce needs bands l ≤ 2 even at order 2).
    sky_lo (C, r, n_in, 3): rows < r of every fine cluster's map, as a linear map of the sky;
    sun_lo (C, S, r, 3): those rows under a unit sun from each of ``sun_directions``
    (``sun_basis`` "vector": (C, 3 S, r, 3), per direction the rows with the sun's cosine
    factored out, one entry per axis x, y, z — relit with the new sun's exact cosine);
    sky_hi (H, n² − r, n_in, 3), sun_hi (H, S, n² − r, 3): the remaining rows per coarse
    high-band cluster, cluster c using ``high_of_cluster[c]`` (None without the mixed-order
    store, then r = n²);
    index, weights (N, k): the bake's interpolation of instance environments from cluster
    maps (scene instance order); species: (name, count) in scene order; stats: numbers
    for the report.
    """

    order: int
    sun_directions: SunDirections
    sky_lo: np.ndarray
    sun_lo: np.ndarray
    sky_hi: np.ndarray | None
    sun_hi: np.ndarray | None
    high_of_cluster: np.ndarray | None
    index: np.ndarray
    weights: np.ndarray
    species: tuple[tuple[str, int], ...]
    stats: dict
    sun_basis: str = "bounce"

    @property
    def n_clusters(self) -> int:
        return int(len(self.sky_lo))

    @property
    def n_in(self) -> int:
        return int(self.sky_lo.shape[2])

    def nbytes(self) -> int:
        arrs = (self.sky_lo, self.sun_lo, self.sky_hi, self.sun_hi, self.index, self.weights)
        return int(sum(a.nbytes for a in arrs if a is not None))

    def cluster_maps(self, sky_sh: np.ndarray, sun=None) -> np.ndarray:
        """(C, n², 3) cluster maps under a sky's residual SH and its sun (``Sun`` or None)."""
        L = _sky_input(sky_sh, self.n_in).astype(np.float32)
        maps = self._sky_product("sky_lo", L)
        hi = None
        if self.sky_hi is not None:
            hi = self._sky_product("sky_hi", L)
        if sun is not None:
            w = self._sun_weights(sun.direction)
            e = np.asarray(sun.irradiance, np.float64)[:3]
            for q in np.flatnonzero(w):
                maps += self.sun_lo[:, q] * (w[q] * e)
                if hi is not None:
                    hi += self.sun_hi[:, q] * (w[q] * e)
        if hi is not None:
            maps = np.concatenate([maps, hi[self.high_of_cluster]], axis=1)
        return maps.astype(np.float32)

    def _sun_weights(self, direction) -> np.ndarray:
        """Weights of the stored sun entries (``sun_lo``'s axis 1) for a sun towards
        ``direction``: the blend of stored directions, or for the "vector" basis (each
        direction's bounce with the cosine factored out, per axis) the blend times the new
        sun's own direction — so the cosine is exact and only the shadows are blended (no
        sin-ratio scaling below the lowest ring: the cosine carries it)."""
        if self.sun_basis != "vector":
            return self.sun_directions.weights(direction)
        d = np.asarray(direction, np.float64)
        d = d / np.linalg.norm(d)
        w = self.sun_directions.weights(d, scale_low=False)
        return (w[:, None] * d[None, :]).ravel()

    def _sky_product(self, name: str, L: np.ndarray) -> np.ndarray:
        """(M, r, 3) = Σ_j op[m, r, j, c] L[j, c]: per channel one matrix-vector product on
        a channel-major copy made once (einsum over the trailing channel axis was 6× slower
        for the 100k scene's 6 570 clusters)."""
        key = f"_{name}_by_channel"
        t = self.__dict__.get(key)
        if t is None:
            t = np.ascontiguousarray(np.moveaxis(getattr(self, name), 3, 0))
            self.__dict__[key] = t
        m, r, n = t.shape[1:]
        out = np.empty((m, r, 3), np.float32)
        for c in range(3):
            out[:, :, c] = (t[c].reshape(m * r, n) @ L[:, c]).reshape(m, r)
        return out

    def _blend(self):
        """The (N, C) sparse matrix of interpolation weights (built once)."""
        m = self.__dict__.get("_blend_matrix")
        if m is None:
            from scipy.sparse import csr_matrix

            n, k = self.index.shape
            m = csr_matrix(
                (
                    self.weights.ravel().astype(np.float32),
                    self.index.ravel(),
                    np.arange(0, n * k + 1, k),
                ),
                shape=(n, self.n_clusters),
            )
            self.__dict__["_blend_matrix"] = m
        return m

    def environments_flat(self, sky: SkyLight) -> np.ndarray:
        """(N, n², 3) float32 instance environments under ``sky`` (scene instance order)."""
        maps = self.cluster_maps(sky.sh, sky.sun)
        c, n2 = maps.shape[:2]
        return np.asarray(self._blend() @ maps.reshape(c, n2 * 3), np.float32).reshape(-1, n2, 3)

    def environments(self, sky: SkyLight) -> dict[str, np.ndarray]:
        """Instance environments per species name under ``sky`` (what BakedScene.env_sh holds)."""
        flat = self.environments_flat(sky)
        out, s = {}, 0
        for name, count in self.species:
            out[name] = flat[s : s + count]
            s += count
        return out

    # -- the cache file ----------------------------------------------------------------------

    FIELDS = ("sky_lo", "sun_lo", "index", "weights", "meta")

    def to_arrays(self) -> dict[str, np.ndarray]:
        meta = {
            "order": self.order,
            "elevations": list(self.sun_directions.elevations),
            "n_azimuth": self.sun_directions.n_azimuth,
            "paths": [[list(v) for v in p] for p in self.sun_directions.paths],
            "path_tolerance": self.sun_directions.path_tolerance,
            "species": [list(x) for x in self.species],
            "stats": self.stats,
            "sun_basis": self.sun_basis,
        }
        out = {
            "sky_lo": self.sky_lo,
            "sun_lo": self.sun_lo,
            "index": self.index,
            "weights": self.weights,
            "meta": np.array(json.dumps(meta, default=float)),
        }
        if self.sky_hi is not None:
            out.update(sky_hi=self.sky_hi, sun_hi=self.sun_hi, high_of_cluster=self.high_of_cluster)
        return out

    @classmethod
    def from_arrays(cls, data: dict) -> RelightData:
        meta = json.loads(str(data["meta"]))
        return cls(
            order=int(meta["order"]),
            sun_directions=SunDirections(
                tuple(meta["elevations"]),
                int(meta["n_azimuth"]),
                tuple(tuple(tuple(float(x) for x in v) for v in p) for p in meta.get("paths", [])),
                float(meta.get("path_tolerance", SunDirections.path_tolerance)),
            ),
            sky_lo=data["sky_lo"],
            sun_lo=data["sun_lo"],
            sky_hi=data.get("sky_hi"),
            sun_hi=data.get("sun_hi"),
            high_of_cluster=data.get("high_of_cluster"),
            index=data["index"],
            weights=data["weights"],
            species=tuple((str(a), int(b)) for a, b in meta["species"]),
            stats=dict(meta["stats"]),
            sun_basis=str(meta.get("sun_basis", "bounce")),
        )
