"""A small reusable ray-casting layer over Embree (embreex): batched, threaded, alpha-tested.

Why this shape: embreex's ``EmbreeScene.run`` traces a whole numpy batch in C and
releases the GIL, so a thread pool over batches uses every core and no Python
runs per ray. Cut-out leaves (alpha MASK textures) are handled by re-casting, in
batches, the rays whose closest hit lands on a transparent texel, from just past
that hit, until every ray is opaque-hit or escaped.

    caster = RayCaster(positions, faces, uvs=uvs, face_mask=face_mask, masks=masks)
    hits = caster.intersect(origins, dirs)          # Hits(prim, u, v, t), prim -1 = miss
    blocked = caster.occluded(origins, dirs, tmax)  # bool per ray

With ``alpha_crop`` (the default) each cut-out face is traced as a fan of a few triangles
over a convex polygon holding all its opaque texels (alpha_crop.py): on the broadleaf the
re-casts fall from 1.2 to 0.04 per ray. Hits always refer to the input faces.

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
from lumifolia.transfer import kernels
from lumifolia.transfer.alpha_crop import crop_cutout_faces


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
        alpha_crop: bool = True,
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
        self._positions = pos
        self.threads = max(1, int(threads))
        self.batch = max(1024, int(batch))
        self.max_layers = int(max_layers)
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        self.scale = float(np.linalg.norm(hi - lo)) or 1.0
        # Step past a transparent hit: far above float32 round-off at the model's size.
        self.pass_eps = 2e-6 * self.scale
        self._robust = bool(robust)
        self._lock = threading.Lock()
        self.alpha_recasts = 0  # rays re-cast through transparent texels (all calls)
        self._has_alpha = False
        # Sub-triangle → original face and barycentric map (None: the scene is the input mesh).
        self._parent: np.ndarray | None = None
        self.crop_stats: dict | None = None  # alpha_crop.CroppedScene.stats when cropped
        self._plain_scene = None
        scene_pos, scene_faces = pos, fcs
        if face_mask is not None and len(masks) and (np.asarray(face_mask) >= 0).any():
            if uvs is None:
                raise LumifoliaError("ray caster: alpha-tested faces need uvs")
            fm = np.asarray(face_mask, np.int32).reshape(-1)
            if fm.shape[0] != fcs.shape[0]:
                raise LumifoliaError("ray caster: face_mask must have one entry per face")
            self._has_alpha = True
            masks = [np.asarray(m, bool) for m in masks]
            uvs = np.asarray(uvs, np.float32).reshape(-1, 2)
            if alpha_crop:
                crop = crop_cutout_faces(pos, fcs, uvs, fm, masks)
                scene_pos, scene_faces = crop.positions, crop.faces
                uvs, fm = crop.uvs, crop.face_mask
                fcs = scene_faces
                self._parent, self._bmap = crop.parent, crop.bary_map
                self.crop_stats = crop.stats
            sizes = np.array([m.shape for m in masks], np.int64)  # (M, 2) rows, cols
            offs = np.concatenate([[0], np.cumsum(sizes[:, 0] * sizes[:, 1])[:-1]])
            cut = fm >= 0
            # Everything per face, so a hit needs one gather per quantity (no double indirection).
            self._face_cut = cut
            # (F, 3) int32: texture width, height, offset into the flat masks.
            self._face_tex = np.stack(
                [
                    np.where(cut, sizes[np.maximum(fm, 0), 1], 1),
                    np.where(cut, sizes[np.maximum(fm, 0), 0], 1),
                    np.where(cut, offs[np.maximum(fm, 0)], 0),
                ],
                axis=1,
            ).astype(np.int32)
            fuv = np.asarray(uvs, np.float64)[fcs]  # (F, 3, 2)
            fuv -= np.floor(fuv.min(axis=1, keepdims=True))  # same texels, smaller numbers
            wh = self._face_tex[:, :2].astype(np.float64)[:, None, :]
            fx = fuv * wh  # texel units: x = u·W (column), y = v·H (row)
            # (F, 6) float32: x0, x1 - x0, x2 - x0, y0, y1 - y0, y2 - y0.
            self._face_texel = np.ascontiguousarray(
                np.stack(
                    [
                        fx[:, 0, 0],
                        fx[:, 1, 0] - fx[:, 0, 0],
                        fx[:, 2, 0] - fx[:, 0, 0],
                        fx[:, 0, 1],
                        fx[:, 1, 1] - fx[:, 0, 1],
                        fx[:, 2, 1] - fx[:, 0, 1],
                    ],
                    axis=1,
                ).astype(np.float32)
            )
            self._mask_flat = np.concatenate([np.asarray(m, bool).reshape(-1) for m in masks])
        self.scene_triangles = int(scene_faces.shape[0])
        self._scene = rtcs.EmbreeScene(robust=robust)
        self._mesh = TriangleMesh(self._scene, scene_pos, scene_faces)

    @property
    def has_alpha(self) -> bool:
        return self._has_alpha

    # --- alpha -------------------------------------------------------------------------------

    def transparent(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """True where a hit (prim ≥ 0 a face of the traced scene, barycentrics u, v) lands on a
        cut-out texel."""
        out = np.zeros(prim.shape, bool)
        if self._has_alpha and prim.size:
            kernels.transparent(
                np.ascontiguousarray(prim, np.int32),
                np.ascontiguousarray(u, np.float32),
                np.ascontiguousarray(v, np.float32),
                self._face_cut,
                self._face_texel,
                self._face_tex,
                self._mask_flat,
                out,
            )
        return out

    # --- single batches (one thread) ---------------------------------------------------------

    def _run(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None) -> dict:
        dists = None if tmax is None else np.ascontiguousarray(tmax, np.float32)
        return self._scene.run(o, d, dists=dists, output=True)

    def _intersect_batch(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None) -> Hits:
        r = self._run(o, d, tmax)
        # embreex hands back fresh arrays: use them in place.
        prim = np.asarray(r["primID"], np.int32)
        u = np.asarray(r["u"], np.float32)
        v = np.asarray(r["v"], np.float32)
        t = np.asarray(r["tfar"], np.float32)
        t[prim < 0] = np.inf
        if self._has_alpha:
            # Only the rays on a transparent texel are re-cast; their origin, direction and tmax
            # are compacted once per layer from the previous layer's (shrinking) arrays, never
            # gathered again from the whole batch.
            active = np.nonzero(self.transparent(prim, u, v))[0]
            oc, dc = o[active], d[active]
            tc = None if tmax is None else tmax[active]
            tact = t[active]
            recasts = 0
            layers = 0
            while active.size and layers < self.max_layers:
                layers += 1
                recasts += active.size
                adv = tact + np.float32(self.pass_eps)
                o2 = oc + adv[:, None] * dc
                tm = None if tc is None else np.maximum(tc - adv, np.float32(1e-30))
                r2 = self._run(o2, dc, tm)
                p2 = np.asarray(r2["primID"], np.int32)
                u2 = np.asarray(r2["u"], np.float32)
                v2 = np.asarray(r2["v"], np.float32)
                t2 = np.where(p2 >= 0, adv + r2["tfar"], np.float32(np.inf)).astype(np.float32)
                # Rays still on a transparent texel after max_layers count as blocked (documented).
                again = self.transparent(p2, u2, v2) if layers < self.max_layers else None
                if again is None or not again.any():
                    prim[active], u[active], v[active], t[active] = p2, u2, v2, t2
                    break
                done = ~again
                fin = active[done]
                prim[fin], u[fin], v[fin], t[fin] = p2[done], u2[done], v2[done], t2[done]
                active, oc, dc, tact = active[again], oc[again], dc[again], t2[again]
                if tc is not None:
                    tc = tc[again]
            with self._lock:
                self.alpha_recasts += recasts
        if self._parent is not None:
            kernels.map_to_parent(prim, u, v, self._parent, self._bmap)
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
        self,
        origins: np.ndarray,
        dirs: np.ndarray,
        *,
        threads: int | None = None,
        input_mesh: bool = False,
    ) -> np.ndarray:
        """Plain Embree closest hit (no alpha test, no post-processing): the reference rate.

        On the scene this caster traces (with cut-out faces cropped), or with ``input_mesh`` on
        the input triangles as given (whose transparent texels then stop rays early).
        """
        o, d, _ = self._prepare(origins, dirs, None)
        scene = self._scene if not input_mesh else self.input_scene()
        parts = self._map(
            lambda a, b: scene.run(o[a:b], d[a:b], dists=None, output=True)["primID"],
            o.shape[0],
            threads,
        )
        return np.concatenate(parts) if parts else np.zeros(0, np.int32)

    def input_scene(self):
        """Embree scene of the input triangles (the traced one when nothing was cropped)."""
        if self._parent is None:
            return self._scene
        with self._lock:
            if self._plain_scene is None:
                from embreex import rtcore_scene as rtcs
                from embreex.mesh_construction import TriangleMesh

                self._plain_scene = rtcs.EmbreeScene(robust=self._robust)
                self._plain_mesh = TriangleMesh(self._plain_scene, self._positions, self.faces)
        return self._plain_scene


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
