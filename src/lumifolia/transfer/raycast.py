"""A small reusable ray-casting layer over Embree (embreex): batched, threaded, alpha-tested.

Why this shape: embreex's ``EmbreeScene.run`` traces a whole numpy batch in C and
releases the GIL, so a thread pool over batches uses every core and no Python
runs per ray. Cut-out leaves (alpha MASK textures) are handled by re-casting, in
batches, the rays whose closest hit lands on a transparent texel, from just past
that hit, until every ray is opaque-hit or escaped.

    caster = RayCaster(positions, faces, uvs=uvs, face_mask=face_mask, masks=masks)
    hits = caster.intersect(origins, dirs)          # Hits(prim, u, v, t), prim -1 = miss
    blocked = caster.occluded(origins, dirs, tmax)  # bool per ray

``alpha_subdivide=k`` (off by default) splits cut-out faces into k² sub-triangles and drops
the ones over transparent texels only: fewer re-casts, but a larger scene; measured no net
gain on the broadleaf (docs/prt.md, Performance). Hits always refer to the input faces.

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
        alpha_subdivide: int = 0,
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
            if int(alpha_subdivide) > 1:
                scene_pos, scene_faces, uvs, fm = self._subdivide(
                    pos, fcs, uvs, fm, masks, int(alpha_subdivide)
                )
                fcs = scene_faces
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
            fuv = np.asarray(uvs, np.float32)[fcs]  # (F, 3, 2)
            # (F, 6) float32: uv0, uv1 - uv0, uv2 - uv0.
            self._face_uv = np.ascontiguousarray(
                np.concatenate([fuv[:, 0], fuv[:, 1] - fuv[:, 0], fuv[:, 2] - fuv[:, 0]], axis=1)
            )
            self._mask_flat = np.concatenate([np.asarray(m, bool).reshape(-1) for m in masks])
        self.scene_triangles = int(scene_faces.shape[0])
        self._scene = rtcs.EmbreeScene(robust=robust)
        self._mesh = TriangleMesh(self._scene, scene_pos, scene_faces)

    def _subdivide(self, pos, fcs, uvs, fm, masks, k):
        """Split every cut-out face into k² sub-triangles and classify each against its texels.

        Why: a leaf quad is mostly transparent texels, and each ray that lands on one costs a
        full closest-hit re-cast. A sub-triangle whose texels (its UV bounding box plus one
        texel of margin, so nearest-texel round-off cannot escape it) are all transparent
        is dropped from the scene: rays pass it without a re-cast. One whose texels are all
        opaque becomes an opaque face (no texel look-up). The rest keep the alpha test on
        their own UVs. Hits are mapped back to the original face and its barycentrics, so
        callers see the input mesh. Sub-triangles whose UVs straddle a wrap-around seam stay
        alpha-tested. Exact: a ray through a dropped sub-triangle would have passed anyway.
        """
        cut_idx = np.nonzero(fm >= 0)[0]
        # Barycentric grid of one face: points (i, j) with u = i/k, v = j/k.
        ii, jj = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        ok = ii + jj <= k
        gi, gj = ii[ok], jj[ok]
        gid = -np.ones((k + 1, k + 1), np.int64)
        gid[gi, gj] = np.arange(gi.size)
        tri = []
        for i in range(k):
            for j in range(k - i):
                tri.append((gid[i, j], gid[i + 1, j], gid[i, j + 1]))
                if i + j <= k - 2:
                    tri.append((gid[i + 1, j], gid[i + 1, j + 1], gid[i, j + 1]))
        tri = np.array(tri, np.int64)  # (k², 3) indices into the grid, winding kept
        bu, bv = gi / k, gj / k  # (G,)
        bary = np.stack([1.0 - bu - bv, bu, bv], axis=1)  # (G, 3)
        fp = pos[fcs[cut_idx]].astype(np.float64)  # (C, 3, 3)
        fuv = uvs[fcs[cut_idx]].astype(np.float64)  # (C, 3, 2)
        gpos = np.einsum("gk,ckx->cgx", bary, fp)  # (C, G, 3)
        guv = np.einsum("gk,ckx->cgx", bary, fuv)  # (C, G, 2)
        # Corners exactly on the original vertices (no round-off at shared edges' ends).
        gpos[:, gid[0, 0]], gpos[:, gid[k, 0]], gpos[:, gid[0, k]] = fp[:, 0], fp[:, 1], fp[:, 2]
        ng, ns = gi.size, tri.shape[0]
        suv = guv[:, tri]  # (C, k², 3, 2)
        # Classify each sub-triangle with a summed-area table of its mask's opacity.
        state = np.full((cut_idx.size, ns), 2, np.int8)  # 0 drop, 1 opaque, 2 alpha-tested
        mat = fm[cut_idx]
        for m_i, m in enumerate(masks):
            sel = np.nonzero(mat == m_i)[0]
            if sel.size == 0:
                continue
            h, w = m.shape
            sat = np.zeros((h + 1, w + 1), np.int64)
            sat[1:, 1:] = np.cumsum(np.cumsum(m, axis=0), axis=1)
            t = suv[sel]
            lo, hi = t.min(axis=2), t.max(axis=2)  # (S, k², 2)
            shift = np.floor(lo)
            lo, hi = lo - shift, hi - shift
            inside = hi[..., 0] < 1.0
            inside &= hi[..., 1] < 1.0
            c0 = np.clip(np.floor(lo[..., 0] * w).astype(np.int64) - 1, 0, w - 1)
            c1 = np.clip(np.floor(hi[..., 0] * w).astype(np.int64) + 1, 0, w - 1)
            r0 = np.clip(np.floor(lo[..., 1] * h).astype(np.int64) - 1, 0, h - 1)
            r1 = np.clip(np.floor(hi[..., 1] * h).astype(np.int64) + 1, 0, h - 1)
            opaque = sat[r1 + 1, c1 + 1] - sat[r0, c1 + 1] - sat[r1 + 1, c0] + sat[r0, c0]
            area = (r1 - r0 + 1) * (c1 - c0 + 1)
            st = np.where(opaque == 0, 0, np.where(opaque == area, 1, 2)).astype(np.int8)
            state[sel] = np.where(inside, st, 2)
        # A face with nothing to drop stays one triangle (alpha-tested, or opaque if all its
        # sub-triangles are): more triangles make every Embree ray slower, so split only where
        # the split removes transparent area.
        whole = ~(state == 0).any(axis=1)
        all_opaque = (state == 1).all(axis=1)
        state[whole] = -1
        keep_c, keep_s = np.nonzero(state > 0)
        # New vertices: every face's grid (unused grid points are harmless for Embree).
        base_v = pos.shape[0]
        new_pos = np.concatenate([pos, gpos.reshape(-1, 3).astype(np.float32)])
        new_uvs = np.concatenate([uvs, guv.reshape(-1, 2).astype(np.float32)])
        sub_faces = base_v + keep_c[:, None] * ng + tri[keep_s]
        uncut = np.concatenate([np.nonzero(fm < 0)[0], cut_idx[whole]])
        uncut_fm = np.concatenate(
            [np.full(int((fm < 0).sum()), -1, np.int32), np.where(all_opaque, -1, mat)[whole]]
        )
        faces = np.concatenate([fcs[uncut].astype(np.int64), sub_faces]).astype(np.int32)
        new_fm = np.concatenate(
            [uncut_fm, np.where(state[keep_c, keep_s] == 1, -1, mat[keep_c])]
        ).astype(np.int32)
        parent = np.concatenate([uncut, cut_idx[keep_c]]).astype(np.int32)
        # Barycentric map: (u, v)_parent = c0 + u'·(c1 - c0) + v'·(c2 - c0) of the sub-triangle.
        cb = np.stack([bu, bv], axis=1)[tri[keep_s]]  # (K, 3, 2)
        bmap = np.zeros((faces.shape[0], 6), np.float32)
        bmap[: uncut.size] = (0.0, 0.0, 1.0, 0.0, 0.0, 1.0)
        bmap[uncut.size :, 0:2] = cb[:, 0]
        bmap[uncut.size :, 2:4] = cb[:, 1] - cb[:, 0]
        bmap[uncut.size :, 4:6] = cb[:, 2] - cb[:, 0]
        self._parent = parent
        self._bmap = bmap
        self.subdivision = {
            "k": k,
            "cut_faces": int(cut_idx.size),
            "kept_whole": int(whole.sum()),
            "dropped": int((state == 0).sum()),
            "opaque": int((state == 1).sum()),
            "alpha_tested": int((state == 2).sum()),
        }
        return new_pos, faces, new_uvs, new_fm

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
        row *= tex[:, 0]
        row += col
        row += tex[:, 2]
        out[idx] = ~self._mask_flat[row]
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
        t = np.where(prim >= 0, r["tfar"], np.float32(np.inf)).astype(np.float32)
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
            h = np.nonzero(prim >= 0)[0]
            sp = prim[h]
            bm = self._bmap[sp]
            uh, vh = u[h], v[h]
            u[h] = bm[:, 0] + uh * bm[:, 2] + vh * bm[:, 4]
            v[h] = bm[:, 1] + uh * bm[:, 3] + vh * bm[:, 5]
            prim[h] = self._parent[sp]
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
        scene = self._scene
        if self._parent is not None:
            # The reference is Embree on the input triangles, not on the cut-out-trimmed scene.
            with self._lock:
                if self._plain_scene is None:
                    from embreex import rtcore_scene as rtcs
                    from embreex.mesh_construction import TriangleMesh

                    self._plain_scene = rtcs.EmbreeScene(robust=self._robust)
                    self._plain_mesh = TriangleMesh(self._plain_scene, self._positions, self.faces)
                scene = self._plain_scene
        parts = self._map(
            lambda a, b: scene.run(o[a:b], d[a:b], dists=None, output=True)["primID"],
            o.shape[0],
            threads,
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
