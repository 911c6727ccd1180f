"""Dense ground cover near the viewer (issue 14 item 3), the GPU half.

A few grass-and-herb patches (:mod:`lumifolia.ground.cover`) uploaded once per scene, each
with its PRT (computed on 3 × 3 copies over soil, cached like every transfer), instanced
on a 1 m grid within ``CoverSettings.radius`` of the eye every frame, and drawn through the
forward pass's own mesh program: the same leaf shading (Schlick two layers, translucency,
shadows, PRT, aerial perspective) as every plant. Their environment is the ground's: the
open sky scaled by the terrain's sky visibility at the patch (its baked transfer against
the open plane's), quantised to 16 levels × the 4 quarter turns = 64 environments.
Level code 3 in the level image.
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia import sh
from lumifolia.ground.cover import (
    CoverPlacement,
    CoverSettings,
    patch_model,
    place_cover,
    tiled_for_transfer,
)
from lumifolia.ground.skirt import terrain_weights
from lumifolia.lod.cull import cull_spheres
from lumifolia.lod.sun import SUN_GRID
from lumifolia.render import forward_pass
from lumifolia.render.environment import instance_env_texels
from lumifolia.render.forward_pass import FrameLights, Programs, _material
from lumifolia.render.resources import FlatArray, ModelGPU
from lumifolia.render.scene_gpu import Stream, part_vao
from lumifolia.render.shader_units import UNIT_ENV, UNIT_TRANSFER
from lumifolia.render.shaderlib import set_uniform, set_uniform_bytes
from lumifolia.transfer.types import Transfer

COVER_ORDER = 3  # SH order of the patches' PRT and environments (small on screen)
COVER_LEVEL = 3  # level code in the level image
VIS_LEVELS = 16
PRT = {"order": COVER_ORDER, "samples": 64, "bounces": 1}
# aerial perspective segments per cover vertex (aerial.glsl's default 16 is for rays to the
# horizon): along ≤ 30 m the air's density changes by < 3 % (scale heights ≥ 1.2 km), and the
# energy-conserving segment sum is exact for a constant density, so 2 segments are within
# 1e-4 of 16 (tests/look/test_ground_cover.py)
COVER_AERIAL_STEPS = 2


def cover_settings(scene) -> CoverSettings:
    """The scene's ``meta["ground_cover"]`` (scene file ``[ground_cover]``) or the defaults."""
    spec = (scene.meta or {}).get("ground_cover")
    if isinstance(spec, CoverSettings):
        return spec
    return CoverSettings(**spec) if spec else CoverSettings()


def patch_transfer(model, progress: bool = False) -> Transfer:
    """The patch's PRT inside a meadow: computed on 3 × 3 copies over soil, the centre's kept."""
    from lumifolia.transfer import compute_transfer

    tiled = tiled_for_transfer(model)
    tr = compute_transfer(tiled, progress=progress, **PRT)
    v = model.parts[0].n_vertices
    centre = slice(4 * v, 5 * v)
    return Transfer(
        order=tr.order,
        shadowed=np.ascontiguousarray(tr.shadowed[centre]),
        interreflected=np.ascontiguousarray(tr.interreflected[centre]),
        part_offsets=model.vertex_offsets(),
        settings={**tr.settings, "ground_cover": "centre of 3 x 3 over soil"},
        input_hash=tr.input_hash,
    )


def cover_irradiance(tr: Transfer, sky) -> np.ndarray:
    """(V, 16, 4) per vertex, quarter turn t and side s: texels 4t + 2s = A, 4t + 2s + 1 = B
    (rgb), the side's irradiance at terrain visibility v being max(v·A + B, 0): A the residual
    sky through the transfer (shadowed + interreflected), B the sun's interreflected part (the
    environments scale the residual sky by v, not the sun: GroundCoverGPU's env)."""
    n2 = COVER_ORDER * COVER_ORDER
    L = np.asarray(sky.sh, np.float64)[None, :n2]
    tex = instance_env_texels(_turns(), sky, COVER_ORDER, np.repeat(L, 4, axis=0))
    res = tex[:, :n2, :3].astype(np.float64)  # (4, n², 3) rotated into each turn's frame
    sun = tex[:, n2:, :3].astype(np.float64) - res
    sh_ = np.asarray(tr.shadowed, np.float64)[:, :, :n2]  # (V, 2, n²)
    ir = np.asarray(tr.interreflected, np.float64)[:, :, :n2]  # (V, 2, n², 3)
    a = np.einsum("vsk,tkc->vtsc", sh_, res) + np.einsum("vskc,tkc->vtsc", ir, res)
    b = np.einsum("vskc,tkc->vtsc", ir, sun)
    out = np.zeros((sh_.shape[0], 4, 2, 2, 4), np.float32)
    out[..., 0, :3] = a
    out[..., 1, :3] = b
    return out.reshape(sh_.shape[0], 16, 4)


def _turns() -> np.ndarray:
    m = np.tile(np.eye(4), (4, 1, 1))
    for t in range(4):
        c, s = np.cos(t * np.pi / 2), np.sin(t * np.pi / 2)
        m[t, 0, 0], m[t, 0, 2], m[t, 2, 0], m[t, 2, 2] = c, s, -s, c
    return m


def terrain_visibility(baked) -> np.ndarray:
    """(V,) the terrain vertices' sky irradiance over an open plane's (luminance, 0..1):
    1 without a baked terrain transfer."""
    t = baked.scene.terrain
    tt = baked.terrain_transfer
    if tt is None:
        return np.ones(t.positions.shape[0])
    # the transfer's and the sky's orders may differ (a relit bake): the common bands
    L = np.asarray(baked.scene.sky.sh, np.float64)
    n2 = min(tt.shape[1], L.shape[0])
    order = int(round(np.sqrt(n2)))
    L = L[:n2]
    lum = np.array([0.2126, 0.7152, 0.0722])
    e = (np.asarray(tt, np.float64)[:, :n2] @ L) @ lum
    e_open = (sh.clamped_cosine_coeffs(np.asarray(t.normals, np.float64), order) @ L) @ lum
    return np.clip(e / np.maximum(e_open, 1e-9), 0.0, 1.0)


class CoverGround:
    """Where the cover stands (numpy): the terrain's heights, slopes and ground-class weights
    (the land-cover raster's where the scene drapes one, else slope) looked up per cell, and
    the frame's placement (lumifolia.ground.cover.place_cover)."""

    def __init__(self, terrain):
        t = terrain
        self.terrain = t
        self.weights = terrain_weights(t)
        self.grad = np.gradient(t.heights.astype(np.float64), t.spacing)  # (d/dz, d/dx)

    def grid_index(self, x, z):
        t = self.terrain
        rows, cols = t.heights.shape
        c = np.clip(np.round((np.asarray(x) - t.origin[0]) / t.spacing).astype(int), 0, cols - 1)
        r = np.clip(np.round((np.asarray(z) - t.origin[1]) / t.spacing).astype(int), 0, rows - 1)
        return r, c

    def gradient_at(self, x, z):
        r, c = self.grid_index(x, z)
        return self.grad[1][r, c], self.grad[0][r, c]

    def weights_at(self, x, z) -> np.ndarray:
        """(N, 4) ground-class weights at the nearest grid vertex."""
        t = self.terrain
        if t.positions.shape[0] != t.heights.size:  # not a plain grid mesh: slope weights
            from lumifolia.ground.blend import weights_from_slope
            from lumifolia.terrain import slope_degrees

            return weights_from_slope(slope_degrees(t, x, z))
        r, c = self.grid_index(x, z)
        return self.weights[r * t.heights.shape[1] + c]

    def place(
        self, eye: np.ndarray, settings: CoverSettings, view_proj: np.ndarray | None = None
    ) -> CoverPlacement:
        """The patches around ``eye`` (view_proj None: the whole disk, no frustum culling)."""

        def visible(centres, radius):
            return cull_spheres(view_proj, centres, radius)

        cull = visible if view_proj is not None else None
        t = self.terrain
        return place_cover(eye, settings, t.height_at, self.gradient_at, self.weights_at, cull)


class GroundCoverGPU:
    """The patches, their transfers and environments for one baked scene."""

    def __init__(self, ctx: moderngl.Context, baked, settings: CoverSettings | None = None):
        self.ctx = ctx
        self.baked = baked
        scene = baked.scene
        self.terrain = scene.terrain
        self.settings = settings or cover_settings(scene)
        cs = self.settings
        # ring r, variant k → model r·variants + k (each ring's patch nested in the densest)
        self.models = []
        self.model_blades = []
        transfers = []
        for keep, width, segments in cs.ring_patches():
            for k in range(cs.variants):
                model = patch_model(k, cs.blades_max(), cs.herbs, cs.seed, keep, width, segments)
                transfers.append(patch_transfer(model))
                self.models.append(ModelGPU(ctx, model, transfers[-1], COVER_ORDER))
                self.model_blades.append(keep)
        self.last_blades = 0
        self.streams = [Stream(ctx) for _ in self.models]
        # environments: quarter turn t, visibility level v → index t·VIS_LEVELS + v
        vis = (np.arange(VIS_LEVELS) + 0.5) / VIS_LEVELS
        vis[-1] = 1.0
        L = np.asarray(scene.sky.sh, np.float64)[: COVER_ORDER**2]
        env = np.concatenate([vis[:, None, None] * L[None]] * 4)
        mats = np.repeat(_turns(), VIS_LEVELS, axis=0)
        self.env = FlatArray(ctx, instance_env_texels(mats, scene.sky, COVER_ORDER, env))
        # the transfer folded with the 4 turns' sky per vertex (cover_irradiance: 4 texel reads
        # a vertex in the shader instead of the PRT's 36; the cover's cost is per vertex)
        self.irradiance = [
            FlatArray(ctx, cover_irradiance(tr, scene.sky)) for tr in transfers
        ]
        self.precomputed = True  # False: the PRT per vertex (tests: the two agree)
        self.vis = terrain_visibility(baked)
        self.ground = CoverGround(self.terrain)
        self.last: CoverPlacement | None = None
        # the cover's own program (cover.vert/.frag: the leaf light per vertex + the sward's
        # self-shadowing) in full mode; False = the forward pass's mesh program (as before)
        self.per_vertex = True
        self.self_shadow = True
        self.aerial_steps = COVER_AERIAL_STEPS  # benchmarks: aerial.glsl's 16 beside it
        self._programs: dict[tuple, moderngl.Program] = {}

    def program(self, folded: bool = True) -> moderngl.Program:
        """The cover's own program; folded: it reads cover_irradiance's records (COVER_FOLDED)
        instead of the PRT."""
        key = (int(self.aerial_steps), bool(folded))
        if key not in self._programs:
            from lumifolia.render.shaderlib import build_program

            n2 = COVER_ORDER * COVER_ORDER
            defines = {"SH_N": n2, "ENV_N": n2, "AERIAL_STEPS": key[0], "VIS_LEVELS": VIS_LEVELS}
            if folded:
                defines["COVER_FOLDED"] = True
            self._programs[key] = build_program(self.ctx, "cover.vert", "cover.frag", defines)
        return self._programs[key]

    def place(self, eye: np.ndarray, view_proj: np.ndarray | None) -> CoverPlacement:
        """This frame's patches (view_proj None: the whole disk, no frustum culling)."""
        self.last = self.ground.place(eye, self.settings, view_proj)
        return self.last

    def env_index(self, p: CoverPlacement) -> np.ndarray:
        t = self.terrain
        if p.matrices.shape[0] == 0:
            return np.zeros(0, np.int64)
        if t.positions.shape[0] == t.heights.size:
            r, c = self.ground.grid_index(p.matrices[:, 0, 3], p.matrices[:, 2, 3])
            v = self.vis[r * t.heights.shape[1] + c]
        else:
            v = np.ones(p.matrices.shape[0])
        level = np.clip((v * VIS_LEVELS).astype(int), 0, VIS_LEVELS - 1)
        return p.turn * VIS_LEVELS + level

    def draw(
        self,
        programs: Programs,
        gpu,
        lights: FrameLights,
        setup,
        white: moderngl.Texture,
        prt: bool = True,
        full: bool = True,
    ) -> int:
        """Place and draw this frame's patches (the HDR target bound, depth test on);
        ``full``: the full light model (the cover's own per-vertex program), else the
        forward pass's mesh program (the baseline mode)."""
        ctx = self.ctx
        p = self.place(lights.eye, lights.view_proj)
        if p.matrices.shape[0] == 0:
            return 0
        own = full and self.per_vertex
        folded = own and prt and self.precomputed
        if own:
            prog = self.program(folded)
        else:
            prog = programs.get(COVER_ORDER, "mesh", False, COVER_ORDER)
        setup(prog)
        set_uniform(prog, "u_cover_self_shadow", self.self_shadow)
        if not own:
            # the mesh program scales the sun by a level-of-detail gain table (lod.sun) that
            # only species draws set: the cover is level 0 of itself, its gains are ones
            ones = np.ones(2 * SUN_GRID * SUN_GRID, np.float32)
            set_uniform_bytes(prog, "u_lod_sun_gain", ones.tobytes())
            set_uniform(prog, "u_sun_grid", SUN_GRID)
        # no crown volume on the patches: its stand-in samplers bound on their own units
        forward_pass._volume(prog, gpu, None, False)
        self.env.use(UNIT_ENV)
        idx = self.env_index(p)
        cols = np.ascontiguousarray(p.matrices.transpose(0, 2, 1).reshape(-1, 16))
        tris = 0
        ctx.disable(moderngl.CULL_FACE)
        model_of = p.ring * self.settings.variants + p.variant
        self.last_blades = 0
        # near to far within each draw: blades in front are drawn first, so the depth test
        # rejects what they hide wherever the rasteriser tests depth before shading
        near_first = np.argsort(np.linalg.norm(p.matrices[:, :3, 3] - lights.eye, axis=1))
        for k, mg in enumerate(self.models):
            sel = near_first[model_of[near_first] == k]
            n = int(sel.size)
            self.last_blades += n * self.model_blades[k]
            if n == 0:
                continue
            rec = np.empty((n, 20), np.float32)
            rec[:, :16] = cols[sel]
            rec[:, 16] = idx[sel]
            fading = p.fade[sel] < 1.0
            rec[:, 17] = np.where(fading, p.fade[sel], 0.0)
            rec[:, 18] = fading.astype(np.float32)
            rec[:, 19] = COVER_LEVEL
            stream = self.streams[k]
            stream.write(rec)
            if folded:
                self.irradiance[k].use(UNIT_TRANSFER)
            else:
                (mg.transfer_tex if prt else mg.fallback_transfer_tex()).use(UNIT_TRANSFER)
            for part in mg.parts:
                _material(prog, part, white)
                set_uniform(prog, "u_vertex_offset", part.vertex_offset)
                part_vao(ctx, prog, part.vbo, part.ibo, stream, False).render(
                    moderngl.TRIANGLES, instances=n
                )
                tris += part.n_triangles * n
        return tris

    def release(self) -> None:
        for prog in self._programs.values():
            prog.release()
        self._programs = {}
        for m in self.models:
            m.release()
        for s in self.streams:
            s.release()
        for f in self.irradiance:
            f.release()
        self.env.release()


# --- the sward BRDF's measurement (lumifolia.ground.sward) ----------------------------------

MEASURE_EYES = ((1.6, -10.0), (5.0, -10.0), (15.0, -6.0))  # eye height, target z (looking -z)
MEASURE_SUN_AZ = (0.0, 45.0, 90.0, 135.0, 180.0)  # sun azimuth from the view direction


def _tent(nodes, x):
    """(len(nodes), N) tent weights of samples x on the non-uniform nodes (sum 1 inside)."""
    nodes = np.asarray(nodes, np.float64)
    x = np.clip(np.asarray(x, np.float64), nodes[0], nodes[-1])
    w = np.zeros((len(nodes), x.size))
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    f = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    w[i, np.arange(x.size)] = 1 - f
    w[i + 1, np.arange(x.size)] += f
    return w


def _fill_empty(values: np.ndarray, weight: np.ndarray, axis: int) -> np.ndarray:
    """Nodes without samples take the nearest measured node's value along ``axis``."""
    v = np.moveaxis(values, axis, -1).copy()
    w = np.moveaxis(weight, axis, -1)
    for idx in np.ndindex(v.shape[:-1]):
        ok = np.flatnonzero(w[idx] > 0)
        if ok.size == 0:
            continue
        for j in np.flatnonzero(w[idx] <= 0):
            v[idx + (j,)] = v[idx + (ok[np.argmin(np.abs(ok - j))],)]
    return np.moveaxis(v, -1, axis)


def measure_sward(ctx, width: int = 240, height: int = 180, progress: bool = True):
    """Measure the cover's mean blade radiance over a Lambertian plane's, per pixel binned by
    (sun elevation, view elevation, azimuth between them), through this renderer (the cover's
    own program, its self-shadowing on): a flat grass plane under a sun alone (a black sky) and
    under a constant sky alone, the default cover's outermost ring (the one that dissolves)
    within 30 m (no dissolve), three eye heights. Returns a ``lumifolia.ground.sward.SwardTable``.

    The plane's radiance is the frame's mean over ground pixels with the cover off (flat, open,
    no shadows: uniform up to the detail texture, whose mean is the class mean)."""
    from dataclasses import replace

    from tqdm import tqdm

    from lumifolia.baked import BakedScene, BakeSettings
    from lumifolia.ground import sward
    from lumifolia.render.camera import camera_matrices
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings
    from lumifolia.render.stage import ground_plane
    from lumifolia.scene.types import Camera, Scene
    from lumifolia.sky import skylight_from_image
    from lumifolia.sky.types import Sun

    lum = np.array([0.2126, 0.7152, 0.0722])
    # the cover where it dissolves is its outermost ring: that ring's patch over the whole disk
    outer = tuple(CoverSettings().rings[-1][1:])  # blades × base, [segments]
    cs = CoverSettings(radius=30.0, fade_start=29.5, rings=((1.0, *outer),))
    rs = RenderSettings(msaa=1, shadow_map_size=512, lod=None, ground_detail=True, sky=False)
    fr = FrameRenderer(ctx)
    up = np.array([0.0, 1.0, 0.0])

    def baked_for(sky_value, sun_dir, irradiance):
        sky = skylight_from_image(np.full((32, 64, 3), sky_value, np.float32), sh_order=3)
        r = np.radians(0.27)
        sun = Sun(
            np.asarray(sun_dir, np.float64), np.full(3, irradiance), r, 2 * np.pi * (1 - np.cos(r))
        )
        scene = Scene(
            "sward",
            replace(sky, sun=sun),
            ground_plane(80.0, cells=32),
            [],
            {},
            meta={"ground_cover": cs},
        )
        return BakedScene(scene, BakeSettings(sh_order=3, terrain_prt=False, lod=False), {})

    def samples(baked):
        """(view elevation, towards-eye vectors, blade/plane ratio) of every cover pixel."""
        out_e, out_v, out_r = [], [], []
        for eye_h, tz in MEASURE_EYES:
            eye = np.array([0.0, eye_h, 0.0])
            cam = Camera("m", eye=eye, target=np.array([0.0, 0.0, tz]), fov_y_deg=60, far=300)
            off = fr.render(baked, cam, width, height, rs)
            ground = fr.level_image() != 255
            plane = float((off[ground] @ lum).mean())
            on = fr.render(baked, cam, width, height, rs.with_(ground_cover=True))
            cover = fr.level_image() == COVER_LEVEL
            view, proj = camera_matrices(cam, width / height)
            inv = np.linalg.inv(proj @ view)
            ys, xs = np.mgrid[0:height, 0:width]
            ndc = np.stack(
                [
                    (xs + 0.5) / width * 2 - 1,
                    1 - (ys + 0.5) / height * 2,
                    np.ones_like(xs),
                    np.ones_like(xs),
                ],
                -1,
            )
            far = ndc @ inv.T
            d = far[..., :3] / far[..., 3:] - eye
            d /= np.linalg.norm(d, axis=-1, keepdims=True)
            t = eye_h / np.maximum(-d[..., 1], 1e-9)
            keep = cover & (d[..., 1] < 0) & (t * np.hypot(d[..., 0], d[..., 2]) < 28.0)
            keep &= t * np.hypot(d[..., 0], d[..., 2]) > 2.0
            v = -d[keep]
            out_e.append(np.degrees(np.arcsin(v[:, 1])))
            out_v.append(v)
            out_r.append((on[keep] @ lum) / max(plane, 1e-12))
        return np.concatenate(out_e), np.concatenate(out_v), np.concatenate(out_r)

    jobs = [(e, a) for e in sward.SUN_E for a in MEASURE_SUN_AZ]
    bar = tqdm(total=len(jobs) + 1, desc="sward table", disable=not progress)
    ns, nv, nph = len(sward.SUN_E), len(sward.VIEW_E), len(sward.PHI)
    acc = np.zeros((ns, nv, nph))
    wsum = np.zeros((ns, nv, nph))
    try:
        e_v, _, r = samples(baked_for(0.3, up, 0.0))
        wv = _tent(sward.VIEW_E, e_v)
        sky_w = wv.sum(1)
        sky_gain = (wv @ r) / np.maximum(sky_w, 1e-12)
        sky_gain = _fill_empty(sky_gain[None], sky_w[None], 1)[0]
        bar.update()
        for e_s, az in jobs:
            es, a = np.radians(e_s), np.radians(az)
            # the camera looks along -z; azimuth 0 = the sun straight ahead (back-lit)
            l = np.array([np.sin(a) * np.cos(es), np.sin(es), -np.cos(a) * np.cos(es)])
            e_v, v, r = samples(baked_for(0.0, l, 3.0))
            _, _, phi = sward.angles(up, l[None], v)
            if e_s >= 89.0:
                phi = np.zeros_like(phi)  # no azimuth: every bin alike
            w = _tent(sward.VIEW_E, e_v)[:, None, :] * _tent(sward.PHI, phi)[None, :, :]
            i = sward.SUN_E.index(e_s)
            acc[i] += w @ r
            wsum[i] += w.sum(-1)
            bar.update()
    finally:
        bar.close()
        fr.release()
    sun_gain = acc / np.maximum(wsum, 1e-12)
    top = len(sward.SUN_E) - 1  # sun at the zenith: azimuth means nothing
    sun_gain[top] = sun_gain[top, :, :1]
    wsum[top] = wsum[top, :, :1]
    sun_gain = _fill_empty(
        _fill_empty(sun_gain, wsum, 2), wsum.sum(2, keepdims=True) * np.ones_like(wsum), 1
    )
    return sward.SwardTable(sun=sun_gain, sky=sky_gain)
