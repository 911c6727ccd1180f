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
from lumifolia.render import forward_pass
from lumifolia.render.environment import instance_env_texels
from lumifolia.render.forward_pass import FrameLights, Programs, _material
from lumifolia.render.resources import FlatArray, ModelGPU
from lumifolia.render.scene_gpu import Stream, part_vao
from lumifolia.render.shader_units import UNIT_ENV, UNIT_TRANSFER
from lumifolia.render.shaderlib import set_uniform
from lumifolia.transfer.types import Transfer

COVER_ORDER = 3  # SH order of the patches' PRT and environments (small on screen)
COVER_LEVEL = 3  # level code in the level image
VIS_LEVELS = 16
PRT = {"order": COVER_ORDER, "samples": 64, "bounces": 1}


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


class GroundCoverGPU:
    """The patches, their transfers and environments for one baked scene."""

    def __init__(self, ctx: moderngl.Context, baked, settings: CoverSettings | None = None):
        self.ctx = ctx
        self.baked = baked
        scene = baked.scene
        self.terrain = scene.terrain
        self.settings = settings or cover_settings(scene)
        cs = self.settings
        self.models = []
        for k in range(cs.variants):
            model = patch_model(k, cs.blades, cs.herbs, cs.seed)
            self.models.append(ModelGPU(ctx, model, patch_transfer(model), COVER_ORDER))
        self.streams = [Stream(ctx) for _ in self.models]
        # environments: quarter turn t, visibility level v → index t·VIS_LEVELS + v
        vis = (np.arange(VIS_LEVELS) + 0.5) / VIS_LEVELS
        vis[-1] = 1.0
        L = np.asarray(scene.sky.sh, np.float64)[: COVER_ORDER**2]
        env = np.concatenate([vis[:, None, None] * L[None]] * 4)
        mats = np.repeat(_turns(), VIS_LEVELS, axis=0)
        self.env = FlatArray(ctx, instance_env_texels(mats, scene.sky, COVER_ORDER, env))
        t = self.terrain
        self.vis = terrain_visibility(baked)
        self.weights = terrain_weights(t)
        self.grad = np.gradient(t.heights.astype(np.float64), t.spacing)  # (d/dz, d/dx)
        self.last: CoverPlacement | None = None

    def _grid_index(self, x, z):
        t = self.terrain
        rows, cols = t.heights.shape
        c = np.clip(np.round((np.asarray(x) - t.origin[0]) / t.spacing).astype(int), 0, cols - 1)
        r = np.clip(np.round((np.asarray(z) - t.origin[1]) / t.spacing).astype(int), 0, rows - 1)
        return r, c

    def place(self, eye: np.ndarray, view_proj: np.ndarray) -> CoverPlacement:
        t = self.terrain
        n_vertices = t.positions.shape[0]
        grid = n_vertices == t.heights.size

        def gradient_at(x, z):
            r, c = self._grid_index(x, z)
            return self.grad[1][r, c], self.grad[0][r, c]

        def weights_at(x, z):
            if not grid:  # not a plain grid mesh: slope weights of the height grid
                from lumifolia.ground.blend import weights_from_slope
                from lumifolia.terrain import slope_degrees

                return weights_from_slope(slope_degrees(t, x, z))
            r, c = self._grid_index(x, z)
            return self.weights[r * t.heights.shape[1] + c]

        def visible(centres, radius):
            return cull_spheres(view_proj, centres, radius)

        self.last = place_cover(eye, self.settings, t.height_at, gradient_at, weights_at, visible)
        return self.last

    def env_index(self, p: CoverPlacement) -> np.ndarray:
        t = self.terrain
        if p.matrices.shape[0] == 0:
            return np.zeros(0, np.int64)
        if t.positions.shape[0] == t.heights.size:
            r, c = self._grid_index(p.matrices[:, 0, 3], p.matrices[:, 2, 3])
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
    ) -> int:
        """Place and draw this frame's patches (the HDR target bound, depth test on)."""
        ctx = self.ctx
        p = self.place(lights.eye, lights.view_proj)
        if p.matrices.shape[0] == 0:
            return 0
        prog = programs.get(COVER_ORDER, "mesh", False, COVER_ORDER)
        setup(prog)
        # no crown volume on the patches: its stand-in samplers bound on their own units
        forward_pass._volume(prog, gpu, None, False)
        self.env.use(UNIT_ENV)
        idx = self.env_index(p)
        cols = np.ascontiguousarray(p.matrices.transpose(0, 2, 1).reshape(-1, 16))
        tris = 0
        ctx.disable(moderngl.CULL_FACE)
        for k, mg in enumerate(self.models):
            sel = p.variant == k
            n = int(sel.sum())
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
        for m in self.models:
            m.release()
        for s in self.streams:
            s.release()
        self.env.release()
