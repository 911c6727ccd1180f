"""A small reusable ray-casting layer over Embree (embreex): batched, threaded, alpha-tested.

Why this shape: embreex's ``EmbreeScene.run`` traces a whole numpy batch in C and
releases the GIL, so a thread pool over batches uses every core and no Python
runs per ray. Cut-out leaves (alpha MASK textures) are handled by re-casting, in
batches, the rays whose closest hit lands on a transparent texel, from just past
that hit, until every ray is opaque-hit or escaped.

    caster = RayCaster(positions, faces, uvs=uvs, face_mask=face_mask, masks=masks)
    hits = caster.intersect(origins, dirs)          # Hits(prim, u, v, t), prim -1 = miss
    blocked = caster.occluded(origins, dirs, tmax)  # bool per ray

Barycentrics follow Embree: hit = (1-u-v)·v0 + u·v1 + v·v2 of face ``prim``.
Texture lookups are nearest-texel with wrap-around; textures are stored top row
first (row = v·H, glTF UV convention, as lumifolia.plants stores them).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from lumifolia.errors import LumifoliaError


@dataclass
class Hits:
    """Closest opaque hit per ray: prim (N,) int32 (-1 = escaped), u, v, t (N,) float32.

    t is inf for rays that escaped.
    """

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0


class RayCaster:
    """Embree scene of one triangle soup with optional alpha-tested faces.

    positions (V, 3), faces (F, 3) int. For cut-outs: ``uvs`` (V, 2), ``face_mask`` (F,) int
    index into ``masks`` (-1 = opaque face) and ``masks``: boolean (H, W) opacity maps
    (True = opaque). ``robust=False`` is Embree's fast mode (~25% faster; we offset ray
    origins ourselves). ``threads`` and ``batch`` set the default parallelism.
    """

    def __init__(
        self,
        positions: np.ndarray,
        faces: np.ndarray,
        *,
        uvs: np.ndarray | None = None,
        face_mask: np.ndarray | None = None,
        masks: Sequence[np.ndarray] = (),
        robust: bool = False,
        threads: int = 2,
        batch: int = 262144,
        max_layers: int = 64,
    ) -> None:
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        pos = np.ascontiguousarray(positions, np.float32).reshape(-1, 3)
        fcs = np.ascontiguousarray(faces, np.int32).reshape(-1, 3)
        if fcs.shape[0] == 0:
            raise LumifoliaError("ray caster: the mesh has no triangles")
        if not np.isfinite(pos).all():
            raise LumifoliaError("ray caster: vertex positions hold NaN/Inf")
        self.faces = fcs
        self.threads = max(1, int(threads))
        self.batch = max(1024, int(batch))
        self.max_layers = int(max_layers)
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        self.scale = float(np.linalg.norm(hi - lo)) or 1.0
        # Step past a transparent hit: far above float32 round-off at the model's size.
        self.pass_eps = 2e-6 * self.scale
        self._scene = rtcs.EmbreeScene(robust=robust)
        self._mesh = TriangleMesh(self._scene, pos, fcs)
        self._lock = threading.Lock()
        self.alpha_recasts = 0  # rays re-cast through transparent texels (all calls)
        self._has_alpha = False
        if face_mask is not None and len(masks) and (np.asarray(face_mask) >= 0).any():
            if uvs is None:
                raise LumifoliaError("ray caster: alpha-tested faces need uvs")
            fm = np.asarray(face_mask, np.int32).reshape(-1)
            if fm.shape[0] != fcs.shape[0]:
                raise LumifoliaError("ray caster: face_mask must have one entry per face")
            self._has_alpha = True
            sizes = np.array([m.shape for m in masks], np.int64)  # (M, 2) rows, cols
            offs = np.concatenate([[0], np.cumsum(sizes[:, 0] * sizes[:, 1])[:-1]])
            cut = fm >= 0
            # Everything per face, so a hit needs one gather per quantity (no double indirection).
            self._face_cut = cut
            # (F, 3) int64: texture width, height, offset into the flat masks.
            self._face_tex = np.stack(
                [
                    np.where(cut, sizes[np.maximum(fm, 0), 1], 1),
                    np.where(cut, sizes[np.maximum(fm, 0), 0], 1),
                    np.where(cut, offs[np.maximum(fm, 0)], 0),
                ],
                axis=1,
            ).astype(np.int64)
            fuv = np.asarray(uvs, np.float32)[fcs]  # (F, 3, 2)
            # (F, 6) float32: uv0, uv1 - uv0, uv2 - uv0.
            self._face_uv = np.ascontiguousarray(
                np.concatenate([fuv[:, 0], fuv[:, 1] - fuv[:, 0], fuv[:, 2] - fuv[:, 0]], axis=1)
            )
            self._mask_flat = np.concatenate([np.asarray(m, bool).reshape(-1) for m in masks])

    @property
    def has_alpha(self) -> bool:
        return self._has_alpha

    # --- alpha -------------------------------------------------------------------------------

    def transparent(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """True where a hit (prim ≥ 0, barycentrics u, v) lands on a cut-out texel."""
        out = np.zeros(prim.shape, bool)
        if not self._has_alpha:
            return out
        idx = np.nonzero(prim >= 0)[0]
        f = prim[idx]
        keep = self._face_cut[f]
        idx, f = idx[keep], f[keep]
        if idx.size == 0:
            return out
        fuv = self._face_uv[f]
        tex = self._face_tex[f]
        bu = u[idx, None]
        bv = v[idx, None]
        uv = fuv[:, 0:2] + bu * fuv[:, 2:4] + bv * fuv[:, 4:6]
        uv -= np.floor(uv)  # wrap (repeat)
        col = np.minimum((uv[:, 0] * tex[:, 0]).astype(np.int64), tex[:, 0] - 1)
        row = np.minimum((uv[:, 1] * tex[:, 1]).astype(np.int64), tex[:, 1] - 1)
        out[idx] = ~self._mask_flat[tex[:, 2] + row * tex[:, 0] + col]
        return out

    # --- single batches (one thread) ---------------------------------------------------------

    def _run(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None) -> dict:
        dists = None if tmax is None else np.ascontiguousarray(tmax, np.float32)
        return self._scene.run(o, d, dists=dists, output=True)

    def _intersect_batch(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None) -> Hits:
        r = self._run(o, d, tmax)
        prim = np.array(r["primID"], np.int32)
        u = np.array(r["u"], np.float32)
        v = np.array(r["v"], np.float32)
        t = np.where(prim >= 0, r["tfar"], np.inf).astype(np.float32)
        if self._has_alpha:
            active = np.arange(prim.shape[0])
            recasts = 0
            for _ in range(self.max_layers):
                tr = self.transparent(prim[active], u[active], v[active])
                active = active[tr]
                if active.size == 0:
                    break
                recasts += active.size
                adv = t[active] + self.pass_eps
                o2 = np.ascontiguousarray(o[active] + adv[:, None] * d[active], np.float32)
                d2 = np.ascontiguousarray(d[active])
                tm = None if tmax is None else np.maximum(tmax[active] - adv, 1e-30)
                r2 = self._run(o2, d2, tm)
                p2 = np.asarray(r2["primID"], np.int32)
                prim[active] = p2
                u[active] = r2["u"]
                v[active] = r2["v"]
                t[active] = np.where(p2 >= 0, adv + r2["tfar"], np.inf)
            # Rays still on a transparent texel after max_layers count as blocked (documented).
            with self._lock:
                self.alpha_recasts += recasts
        return Hits(prim, u, v, t)

    # --- batched, threaded -------------------------------------------------------------------

    def _map(self, fn: Callable, n: int, threads: int | None) -> list:
        starts = list(range(0, n, self.batch))
        k = self.threads if threads is None else max(1, int(threads))
        if k == 1 or len(starts) == 1:
            return [fn(s, min(s + self.batch, n)) for s in starts]
        with ThreadPoolExecutor(k) as ex:
            return list(ex.map(lambda s: fn(s, min(s + self.batch, n)), starts))

    @staticmethod
    def _prepare(origins, dirs, tmax):
        o = np.ascontiguousarray(origins, np.float32).reshape(-1, 3)
        d = np.ascontiguousarray(dirs, np.float32).reshape(-1, 3)
        if o.shape != d.shape:
            raise LumifoliaError(f"ray caster: {o.shape[0]} origins for {d.shape[0]} directions")
        tm = None
        if tmax is not None:
            tm = np.broadcast_to(np.asarray(tmax, np.float32), (o.shape[0],))
        return o, d, tm

    def intersect(
        self,
        origins: np.ndarray,
        dirs: np.ndarray,
        tmax: np.ndarray | float | None = None,
        *,
        threads: int | None = None,
    ) -> Hits:
        """Closest hit on an opaque texel per ray (alpha cut-outs pass rays on)."""
        o, d, tm = self._prepare(origins, dirs, tmax)
        parts = self._map(
            lambda a, b: self._intersect_batch(o[a:b], d[a:b], None if tm is None else tm[a:b]),
            o.shape[0],
            threads,
        )
        if not parts:
            e = np.zeros(0, np.float32)
            return Hits(np.zeros(0, np.int32), e, e.copy(), e.copy())
        return Hits(
            *(np.concatenate([getattr(p, k) for p in parts]) for k in ("prim", "u", "v", "t"))
        )

    def occluded(
        self,
        origins: np.ndarray,
        dirs: np.ndarray,
        tmax: np.ndarray | float | None = None,
        *,
        threads: int | None = None,
    ) -> np.ndarray:
        """True per ray that hits an opaque texel before ``tmax`` (default: infinity)."""
        o, d, tm = self._prepare(origins, dirs, tmax)
        if self._has_alpha:
            return self.intersect(o, d, tm, threads=threads).prim >= 0

        def job(a: int, b: int) -> np.ndarray:
            dists = None if tm is None else np.ascontiguousarray(tm[a:b])
            return np.asarray(self._scene.run(o[a:b], d[a:b], dists=dists, query="OCCLUDED")) != -1

        parts = self._map(job, o.shape[0], threads)
        return np.concatenate(parts) if parts else np.zeros(0, bool)

    def intersect_raw(
        self, origins: np.ndarray, dirs: np.ndarray, *, threads: int | None = None
    ) -> np.ndarray:
        """Plain Embree closest hit (no alpha, no post-processing): the reference rate."""
        o, d, _ = self._prepare(origins, dirs, None)
        parts = self._map(
            lambda a, b: self._run(o[a:b], d[a:b], None)["primID"], o.shape[0], threads
        )
        return np.concatenate(parts) if parts else np.zeros(0, np.int32)


def caster_for_mesh(mesh, **kwargs) -> RayCaster:
    """RayCaster for a transfer.geometry.FlatMesh (alpha cut-outs from its materials)."""
    from lumifolia.transfer.geometry import alpha_masks

    face_mask, masks = alpha_masks(mesh)
    return RayCaster(
        mesh.positions, mesh.faces, uvs=mesh.uvs, face_mask=face_mask, masks=masks, **kwargs
    )


def caster_for_model(model, **kwargs) -> RayCaster:
    """RayCaster for a PlantModel: all parts in one scene; prim indexes the concatenated faces."""
    from lumifolia.transfer.geometry import flatten

    return caster_for_mesh(flatten(model), **kwargs)
