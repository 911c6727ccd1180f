"""The world as the local-environment rays see it: terrain + neighbours, in one Embree scene.

Neighbours are either crown proxies (vertical spheroids, tessellated as icosahedra of the
same volume, each semi-transparent with opacity α) or the full plant meshes (alpha-tested
cut-outs). Every plant instance also has an analytic
*skip spheroid* that encloses its geometry: a ray that must ignore that instance (the
receiver itself, or the neighbour a shadow ray starts on) jumps to the spheroid's exit
point and is cast again. Embree's one-hit queries are run in a loop (:meth:`march`) that
carries each ray's throughput, until every ray has escaped or stopped on an opaque surface.

Not built on ``lumifolia.transfer.raycast``: that layer (alpha-tested hits on one mesh)
appeared after this was written and has no per-instance skipping or semi-transparent
proxies, which is what this loop is about.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lumifolia.envlight.proxies import CrownProxy, _alpha_lookup, icosphere
from lumifolia.scene.types import Scene

# Proxies are icosahedra (20 triangles: Embree mesh set-up and BVH build cost ~3 µs per
# triangle here, so 100k proxies stay at 2M triangles) scaled so that their volume equals
# the spheroid's: an icosahedron with vertices on the unit sphere has volume 2.536 vs 4.189.
PROXY_LEVEL = 0
PROXY_SCALE = (4.18879 / 2.53615) ** (1.0 / 3.0)


@dataclass
class Surface:
    """Hits handed to a shading function: all arrays have one row per hit."""

    point: np.ndarray  # (H, 3) float32
    normal: np.ndarray  # (H, 3) unit, facing the ray origin
    albedo: np.ndarray  # (H, 3)
    transmittance: np.ndarray  # (H, 3)
    opacity: np.ndarray  # (H,) crown opacity (1 for terrain / full geometry)
    terrain: np.ndarray  # (H,) bool


class OcclusionScene:
    """Terrain + plant instances in Embree, with per-instance skip spheroids and optics."""

    def __init__(self, scene: Scene, proxies: dict[str, CrownProxy], mode: str = "proxy"):
        from embreex import rtcore_scene as rs
        from embreex.mesh_construction import TriangleMesh

        if mode not in ("proxy", "full"):
            raise ValueError(f"unknown neighbour geometry mode {mode!r} (proxy, full)")
        self.mode = mode
        self.terrain = scene.terrain
        verts, faces = [], []
        nv = 0
        if scene.terrain is not None:
            verts.append(scene.terrain.positions.astype(np.float32))
            faces.append(scene.terrain.faces.astype(np.int64))
            nv = len(scene.terrain.positions)
        self.n_terrain_faces = sum(len(f) for f in faces)
        # per-instance arrays, instances numbered species by species in scene order
        centers, ra, rb, opac, alb, trn, skip_c, skip_a, skip_b = [], [], [], [], [], [], [], [], []
        self.species_offsets = [0]
        for ps in scene.species:
            pr = proxies[ps.name]
            m = ps.world_from_object.astype(np.float64)
            s = np.linalg.norm(m[:, :3, 0], axis=1)
            c = np.einsum("nij,j->ni", m[:, :3, :3], pr.center) + m[:, :3, 3]
            centers.append(c)
            ra.append(s * pr.a)
            rb.append(s * pr.b)
            opac.append(np.full(ps.count, pr.opacity))
            alb.append(np.tile(pr.albedo, (ps.count, 1)))
            trn.append(np.tile(pr.transmittance, (ps.count, 1)))
            if mode == "full":
                lo, hi = ps.model.bounds
                bc = (lo + hi) / 2
                half = (hi - lo) / 2
                skip_c.append(np.einsum("nij,j->ni", m[:, :3, :3], bc) + m[:, :3, 3])
                skip_a.append(s * np.sqrt(2.0 * (half[0] ** 2 + half[2] ** 2)) * 1.01 + 1e-3)
                skip_b.append(s * np.sqrt(2.0) * half[1] * 1.01 + 1e-3)
            self.species_offsets.append(self.species_offsets[-1] + ps.count)
        n_inst = self.species_offsets[-1]
        cat = lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape)  # noqa: E731
        self.center = cat(centers, (0, 3))
        self.a, self.b = cat(ra, (0,)), cat(rb, (0,))
        self.opacity = cat(opac, (0,))
        self.albedo, self.transmittance = cat(alb, (0, 3)), cat(trn, (0, 3))
        if mode == "full":
            self.skip_center, self.skip_a, self.skip_b = (
                cat(skip_c, (0, 3)),
                cat(skip_a, (0,)),
                cat(skip_b, (0,)),
            )
        else:
            # the proxy polytope (see below) lies within the spheroid scaled by PROXY_SCALE
            self.skip_center = self.center
            self.skip_a, self.skip_b = self.a * PROXY_SCALE * 1.001, self.b * PROXY_SCALE * 1.001
        self.n_instances = n_inst
        if mode == "proxy" and n_inst:
            sv, sf = icosphere(PROXY_LEVEL)
            self.tris_per_proxy = len(sf)
            r = np.stack([self.a, self.b, self.a], 1) * PROXY_SCALE
            pv = self.center[:, None, :] + sv[None] * r[:, None, :]
            verts.append(pv.reshape(-1, 3).astype(np.float32))
            faces.append(
                (
                    sf[None].astype(np.int64) + nv + len(sv) * np.arange(n_inst)[:, None, None]
                ).reshape(-1, 3)
            )
        elif mode == "full" and n_inst:
            self.parts = []
            prim_inst, prim_part, prim_face = [], [], []
            inst = 0
            for ps in scene.species:
                for part in ps.model.parts:
                    if not part.n_triangles:
                        continue
                    pid = len(self.parts)
                    self.parts.append(part)
                    m = ps.world_from_object.astype(np.float64)
                    pw = (
                        np.einsum("nij,vj->nvi", m[:, :3, :3], part.positions.astype(np.float64))
                        + m[:, None, :3, 3]
                    )
                    k = len(part.positions)
                    verts.append(pw.reshape(-1, 3).astype(np.float32))
                    base = nv + k * np.arange(ps.count)
                    faces.append(
                        (part.faces[None].astype(np.int64) + base[:, None, None]).reshape(-1, 3)
                    )
                    nv += ps.count * k
                    prim_inst.append(np.repeat(np.arange(ps.count) + inst, part.n_triangles))
                    prim_part.append(np.full(ps.count * part.n_triangles, pid))
                    prim_face.append(np.tile(np.arange(part.n_triangles), ps.count))
                inst += ps.count
            self.prim_inst = np.concatenate(prim_inst).astype(np.int64)
            self.prim_part = np.concatenate(prim_part).astype(np.int32)
            self.prim_face = np.concatenate(prim_face).astype(np.int64)
            self.part_albedo = np.array(
                [p.material.mean_albedo[:3] for p in self.parts], np.float32
            )
            self.part_trans = np.array(
                [p.material.transmittance[:3] for p in self.parts], np.float32
            )
        self.vertices = np.concatenate(verts) if verts else np.zeros((0, 3), np.float32)
        self.faces = np.concatenate(faces).astype(np.int32) if faces else np.zeros((0, 3), np.int32)
        self.terrain_scene = None
        if scene.terrain is not None:
            self.terrain_scene = rs.EmbreeScene()
            TriangleMesh(
                self.terrain_scene,
                scene.terrain.positions.astype(np.float32),
                scene.terrain.faces.astype(np.int32),
            )
        self.scene = rs.EmbreeScene()
        if len(self.faces):
            TriangleMesh(self.scene, self.vertices, self.faces)
        ext = np.abs(self.vertices).max() if len(self.vertices) else 1.0
        self.eps = float(max(ext, 1.0) * 2e-6 + 1e-4)
        self.n_triangles = len(self.faces)

    # -- queries ---------------------------------------------------------------------------

    def _instance_of(self, prim: np.ndarray) -> np.ndarray:
        q = prim - self.n_terrain_faces
        if self.mode == "proxy":
            return np.where(
                prim >= self.n_terrain_faces, q // max(getattr(self, "tris_per_proxy", 1), 1), -1
            )
        out = np.full(prim.shape, -1, np.int64)
        sel = q >= 0
        out[sel] = self.prim_inst[q[sel]]
        return out

    def spheroid_exit(self, inst: np.ndarray, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Ray parameter where o + t d leaves instance ``inst``'s skip spheroid (≥ 0)."""
        s = np.stack(
            [
                np.ones_like(self.skip_a[inst]),
                self.skip_a[inst] / self.skip_b[inst],
                np.ones_like(self.skip_a[inst]),
            ],
            1,
        )
        q = (o - self.skip_center[inst]) * s
        e = d * s
        ee = (e * e).sum(1)
        qe = (q * e).sum(1)
        qq = (q * q).sum(1) - self.skip_a[inst] ** 2
        disc = np.maximum(qe * qe - ee * qq, 0.0)
        return np.maximum((-qe + np.sqrt(disc)) / ee, 0.0)

    def march(
        self,
        o: np.ndarray,
        d: np.ndarray,
        skip: np.ndarray,
        escape: np.ndarray,
        shade: Callable[[Surface], np.ndarray] | None,
        min_throughput: float = 0.05,
        max_iter: int = 32,
    ) -> np.ndarray:
        """Expected radiance (R, C) along each ray, ignoring instance ``skip`` (−1 = none).

        Proxy crowns are semi-transparent: a crossing adds T·α·shade(crown) and goes on with
        T·(1 − α), so no random pass-through noise. Terrain and (full-geometry) opaque leaves
        add T·shade and stop; alpha-cut texels are passed. Rays that leave the scene add
        T·escape. ``shade=None`` makes every surface black: the result is then the
        transmittance towards ``escape`` (shadow rays). Once T < ``min_throughput`` the
        crown reached is taken as opaque.
        """
        r = len(o)
        o = np.array(o, np.float32)
        d = np.ascontiguousarray(d, np.float32)
        esc = np.asarray(escape, np.float32)
        ch = esc.shape[1]
        out = np.zeros((r, ch), np.float32)
        tp = np.ones(r, np.float32)
        if self.n_triangles == 0:
            return esc.copy()
        o += d * self.eps  # Embree's tnear is 0: start just off the origin
        active = np.arange(r)
        for _ in range(max_iter):
            if active.size == 0:
                break
            oa, da = o[active], d[active]
            res = self.scene.run(oa, da, output=1)
            prim = res["primID"].astype(np.int64)
            miss = prim < 0
            if miss.any():
                mi = active[miss]
                out[mi] += tp[mi, None] * esc[mi]
            hit = ~miss
            active, prim, oa, da = active[hit], prim[hit], oa[hit], da[hit]
            if active.size == 0:
                break
            t = res["tfar"][hit]
            u, v = res["u"][hit], res["v"][hit]
            inst = self._instance_of(prim)
            p = oa + da * t[:, None]
            plant = inst >= 0
            skipped = plant & (inst == skip[active])
            terr = ~plant
            cont = skipped.copy()
            jump = skipped.copy()
            stop_w = np.zeros(len(active), np.float32)  # weight of shade() added at this hit
            stop_w[terr] = 1.0
            fol = plant & ~skipped
            if self.mode == "proxy":
                a = self.opacity[np.maximum(inst, 0)].astype(np.float32)
                ta = tp[active]
                last = fol & (ta * (1 - a) < min_throughput)
                stop_w[fol] = np.where(last[fol], 1.0, a[fol])
                goes_on = fol & ~last
                cont |= goes_on
                jump |= goes_on
            elif fol.any():
                q = prim[fol] - self.n_terrain_faces
                parts, faces = self.prim_part[q], self.prim_face[q]
                opaque = np.ones(len(q), bool)
                uf, vf = u[fol], v[fol]
                for pid in np.unique(parts):
                    sel = parts == pid
                    opaque[sel] = _alpha_lookup(self.parts[pid], faces[sel], uf[sel], vf[sel])
                fi = np.flatnonzero(fol)
                stop_w[fi[opaque]] = 1.0
                cont[fi[~opaque]] = True  # a cut-out texel: go on just past it
            shaded = np.flatnonzero(stop_w > 0)
            if shaded.size and shade is not None:
                surf = self._surface(
                    prim[shaded],
                    inst[shaded],
                    p[shaded],
                    da[shaded],
                    u[shaded],
                    v[shaded],
                    res,
                    hit,
                    shaded,
                )
                rad = shade(surf)
                out[active[shaded]] += (tp[active[shaded]] * stop_w[shaded])[:, None] * rad
            if self.mode == "proxy":
                tp[active[fol]] *= 1.0 - stop_w[fol]
            nxt = p + da * self.eps
            if jump.any():
                j = np.flatnonzero(jump)
                te = np.maximum(
                    self.spheroid_exit(inst[j], oa[j].astype(np.float64), da[j].astype(np.float64)),
                    t[j],
                )
                adv = te + self.eps
                if self.terrain_scene is not None:
                    # never jump through the ground: a skip spheroid may reach below it
                    gap = np.maximum(adv - t[j], self.eps).astype(np.float32)
                    tt = np.asarray(
                        self.terrain_scene.run(p[j], da[j], dists=gap.copy(), query="DISTANCE")
                    )
                    under = tt < gap
                    adv = np.where(under, t[j] + np.maximum(tt - self.eps, 0.0), adv)
                nxt[j] = oa[j] + da[j] * adv[:, None]
            o[active[cont]] = nxt[cont]
            active = active[cont]
        return out

    def _surface(self, prim, inst, p, d, u, v, res, hit, sel) -> Surface:
        """Position, normal (towards the ray origin), optics of hits."""
        n = np.zeros((len(prim), 3), np.float32)
        albedo = np.zeros((len(prim), 3), np.float32)
        trans = np.zeros((len(prim), 3), np.float32)
        opac = np.ones(len(prim), np.float32)
        terr = inst < 0
        if terr.any():
            f = self.terrain.faces[prim[terr]]
            uu, vv = u[terr][:, None], v[terr][:, None]
            w0 = 1 - uu - vv
            tn, ta = self.terrain.normals, self.terrain.albedo
            n[terr] = tn[f[:, 0]] * w0 + tn[f[:, 1]] * uu + tn[f[:, 2]] * vv
            albedo[terr] = ta[f[:, 0]] * w0 + ta[f[:, 1]] * uu + ta[f[:, 2]] * vv
        pl = ~terr
        if pl.any():
            i2 = inst[pl]
            if self.mode == "proxy":
                g = (p[pl] - self.center[i2]) / np.stack(
                    [self.a[i2] ** 2, self.b[i2] ** 2, self.a[i2] ** 2], 1
                )
                n[pl] = g
                albedo[pl] = self.albedo[i2]
                trans[pl] = self.transmittance[i2]
                opac[pl] = self.opacity[i2]
            else:
                n[pl] = res["Ng"][hit][sel][pl]
                q = prim[pl] - self.n_terrain_faces
                albedo[pl] = self.part_albedo[self.prim_part[q]]
                trans[pl] = self.part_trans[self.prim_part[q]]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        n *= np.where((n * d).sum(1) > 0, -1.0, 1.0)[:, None].astype(np.float32)
        return Surface(p.astype(np.float32), n, albedo, trans, opac, terr)
