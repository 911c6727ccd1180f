"""LOD-aware frame orchestration for large scenes: cull → select → per-level instance
buffers → shadow map → terrain, meshes, impostors → sky, into an HDR target.

Every instance gets a (level, fade) each frame (lumifolia.lod.select); the per-level
instance buffers are rebuilt with numpy gathers (no per-instance Python), and each
species × level is one instanced draw per material part. Levels:

0  full mesh: Schlick gloss, normal maps, translucency, per-instance SH irradiance
   (the renderer's per-vertex PRT is the goal for this level; see docs/lod_viewer.md);
1  simplified mesh (plants.simplify), per-instance SH irradiance, no gloss/normal maps;
2  octahedral impostor (lumifolia.lod.impostor), lit by the same sun + SH code.

Shadows: one sun shadow map fitted around the viewer out to ``shadow_distance``; the
plants inside it cast at their level (meshes at ≥ level 1, impostors as billboards
facing the sun); beyond it nothing casts, so the shadow cost is bounded by the area
of the shadow box, not by the scene size.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from lumifolia.lod import shaders
from lumifolia.lod.cull import cull_spheres
from lumifolia.lod.impostor import (
    IMPOSTOR_ALPHA_CUTOFF,
    ImpostorAtlas,
    bounding_sphere,
    material_cutoff,
)
from lumifolia.lod.irradiance import quad_irradiance
from lumifolia.lod.levels import mesh_levels
from lumifolia.lod.select import LodSettings, draw_lists, projected_size_px, select_lod
from lumifolia.lod.transforms import gl_bytes, look_at, orthographic, perspective
from lumifolia.plants.model import PlantModel
from lumifolia.render.impostor_capture import bake_impostor
from lumifolia.render.impostor_textures import atlas_textures
from lumifolia.render.mipmaps import mipmapped_texture
from lumifolia.scene.types import Camera, Scene

IRR_WIDTH = 4096
FLOATS_PER_INSTANCE = 20  # mat4 columns + (id, fade, side, level)
U_COLOR, U_NORMAL, U_SHADOW, U_IRR, U_ALBEDO, U_IMP_NORMAL, U_TRANSMIT, U_SKY, U_TRANSFER, U_ENV = (
    range(10)
)


@dataclass
class FrameFlags:
    """Lighting terms (the viewer's toggles)."""

    shadows: bool = True
    prt: bool = True  # level 0 indirect light by PRT (else unshadowed SH irradiance)
    indirect_sh: bool = True  # per-instance SH environment (False: flat sky ambient, baseline)
    translucency: bool = True
    normal_maps: bool = True
    schlick: bool = True
    lod_colors: bool = False
    sky: bool = True

    @classmethod
    def from_dict(cls, d: dict) -> FrameFlags:
        return cls(**{k: bool(v) for k, v in d.items() if k in cls.__dataclass_fields__})


@dataclass
class FrameStats:
    per_level: list[int]
    visible: int
    total: int
    shadow_casters: int
    cpu_ms: float
    triangles: int = 0
    extra: dict = field(default_factory=dict)


def _u(prog: moderngl.Program, name: str, value) -> None:
    m = prog.get(name, None)
    if m is None:
        return
    if isinstance(value, bytes):
        m.write(value)
    else:
        m.value = int(value) if isinstance(value, bool) else value


def _fmt(prog: moderngl.Program, attrs: list[tuple[str, int]], suffix: str = "") -> tuple:
    """moderngl buffer format for float attributes, padding over those the program dropped."""
    fmt, used = [], []
    for name, k in attrs:
        if name in prog:
            fmt.append(f"{k}f")
            used.append(name)
        else:
            fmt.append(f"{4 * k}x")
    return (" ".join(fmt) + suffix, *used)


def _tex(ctx, img: np.ndarray | None, comps: int) -> moderngl.Texture | None:
    if img is None:
        return None
    a = np.asarray(img, np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] < comps:
        pad = np.ones(a.shape[:2] + (comps - a.shape[-1],), np.float32)
        a = np.concatenate(
            [a if a.shape[-1] != 1 else np.repeat(a, 3, -1)[..., : comps - 1], pad], -1
        )[..., :comps]
    a = np.nan_to_num(np.ascontiguousarray(a[..., :comps]), nan=0.0, posinf=0.0, neginf=0.0)
    t = ctx.texture((a.shape[1], a.shape[0]), comps, a.astype(np.float16).tobytes(), dtype="f2")
    t.build_mipmaps()
    t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return t


class _Stream:
    """A growable per-instance buffer; ``version`` changes when it is reallocated."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx, self.capacity, self.version = ctx, 0, 0
        self.buffer: moderngl.Buffer | None = None

    def write(self, data: np.ndarray) -> None:
        b = np.ascontiguousarray(data, np.float32).tobytes()
        if len(b) > self.capacity or self.buffer is None:
            if self.buffer is not None:
                self.buffer.release()
            self.capacity = max(1024, 2 * len(b))
            self.buffer = self.ctx.buffer(reserve=self.capacity, dynamic=True)
            self.version += 1
        if b:
            self.buffer.write(b)


class _PartGPU:
    def __init__(self, ctx, part, vertex_offset: int = 0):
        self.vertex_offset = int(vertex_offset)
        n = part.n_vertices
        tang = (
            part.tangents
            if part.tangents is not None and len(part.tangents) == n
            else np.tile([1, 0, 0, 1], (n, 1))
        )
        uvs = part.uvs if part.uvs is not None and len(part.uvs) == n else np.zeros((n, 2))
        self.vbo = ctx.buffer(
            np.hstack([part.positions, part.normals, tang, uvs]).astype("f4").tobytes()
        )
        self.ibo = ctx.buffer(np.ascontiguousarray(part.faces, np.int32).tobytes())
        m = part.material
        self.material = m
        self.color = (  # coverage-preserving alpha mips (else distant cut-out leaves vanish)
            None
            if m.color_texture is None
            else mipmapped_texture(ctx, m.color_texture, 4, material_cutoff(m))
        )
        self.normal = _tex(ctx, m.normal_texture, 3)
        self.cutoff = material_cutoff(m)
        self.two_sided = bool(m.double_sided or m.kind == "leaf")
        self.n_tri = part.n_triangles

    def release(self):
        for o in (self.vbo, self.ibo, self.color, self.normal):
            if o is not None:
                o.release()


class _SpeciesGPU:
    def __init__(
        self, ctx, name: str, model: PlantModel, atlas: ImpostorAtlas, preserve_coverage=True
    ):
        self.name = name
        self.levels = []
        cache: dict[int, list[_PartGPU]] = {}
        for m in mesh_levels(model):
            if id(m) not in cache:
                offs = m.vertex_offsets()
                cache[id(m)] = [
                    _PartGPU(ctx, p, offs[i]) for i, p in enumerate(m.parts) if p.n_triangles > 0
                ]
            self.levels.append(cache[id(m)])
        self.atlas = atlas
        self.center, self.radius = bounding_sphere(model)
        # coverage-preserving alpha mips per view tile (else far crowns thin out); the chain
        # stops while each tile keeps >= MIN_TILE_TEXELS texels, so views don't bleed
        self.tex = atlas_textures(ctx, atlas, preserve_coverage)
        f, r, u = atlas.frames
        self.frames = [np.ascontiguousarray(a, np.float32).tobytes() for a in (f, r, u)]
        self.prt = None  # (renderer ModelGPU with the transfer texture, SH order) for level 0
        self.streams = [_Stream(ctx) for _ in range(3)]
        self.shadow_streams = [_Stream(ctx) for _ in range(3)]

    def release(self):
        seen = set()
        for parts in self.levels:
            for p in parts:
                if id(p) not in seen:
                    p.release()
                    seen.add(id(p))
        for t in self.tex:
            t.release()


class LodRenderer:
    """Draws a Scene with LOD; build once per scene, then ``render`` per frame."""

    def __init__(
        self,
        ctx: moderngl.Context,
        scene: Scene,
        impostor_grid: int = 8,
        impostor_px: int = 128,
        shadow_map_size: int = 2048,
        shadow_distance: float = 120.0,
        progress: bool = False,
        prt: bool = True,
        prt_settings=None,
        coverage_mips: bool = True,
    ):
        self.ctx, self.scene = ctx, scene
        self.shadow_distance = float(shadow_distance)
        self.prog_mesh = shaders.program(ctx, "mesh.vert", "mesh.frag")
        self.prog_terrain = shaders.program(ctx, "mesh.vert", "mesh.frag", ("TERRAIN",))
        self.prog_imp = shaders.program(ctx, "impostor.vert", "impostor.frag")
        self.prog_imp_shadow = shaders.program(ctx, "impostor.vert", "impostor.frag", ("SHADOW",))
        self.prog_shadow = shaders.program(ctx, "shadow_mesh.vert", "shadow_mesh.frag")
        self.prog_sky = shaders.program(ctx, "sky.vert", "sky.frag")
        self.prog_tonemap = shaders.program(ctx, "sky.vert", "tonemap.frag")
        self.empty_vao = ctx.vertex_array(self.prog_sky, [])
        self.empty_vao_tm = ctx.vertex_array(self.prog_tonemap, [])
        self._vaos: dict[tuple, moderngl.VertexArray] = {}

        species = [s for s in scene.species if s.count > 0]
        self.species: list[_SpeciesGPU] = []
        atlases: dict[int, ImpostorAtlas] = {}
        it = species
        if progress:
            from tqdm import tqdm

            it = tqdm(species, desc="impostors", unit="species", file=None)
        for s in it:
            if id(s.model) not in atlases:
                atlases[id(s.model)] = bake_impostor(
                    s.model, None, impostor_grid, impostor_px, ctx=ctx
                )
            self.species.append(
                _SpeciesGPU(ctx, s.name, s.model, atlases[id(s.model)], coverage_mips)
            )

        self.prog_mesh_prt: dict[int, moderngl.Program] = {}
        if prt:
            self._attach_prt(species, prt_settings)

        # Global per-instance arrays (scene order: species by species).
        mats = [np.asarray(s.world_from_object, np.float32).reshape(-1, 4, 4) for s in species]
        self.world_from_object = np.concatenate(mats) if mats else np.zeros((0, 4, 4), np.float32)
        n = self.world_from_object.shape[0]
        self.n = n
        self.species_of = (
            np.concatenate([np.full(m.shape[0], i, np.int32) for i, m in enumerate(mats)])
            if mats
            else np.zeros(0, np.int32)
        )
        self.offsets = np.concatenate([[0], np.cumsum([m.shape[0] for m in mats])]).astype(np.int64)
        cols = self.world_from_object.transpose(0, 2, 1).reshape(n, 16)
        self.inst = np.zeros((n, FLOATS_PER_INSTANCE), np.float32)
        self.inst[:, :16] = cols
        self.inst[:, 16] = np.arange(n, dtype=np.float32)
        centers_obj = (
            np.array([g.center for g in self.species]) if self.species else np.zeros((0, 3))
        )
        radii_obj = np.array([g.radius for g in self.species]) if self.species else np.zeros(0)
        m = self.world_from_object.astype(np.float64)
        c_obj = centers_obj[self.species_of] if n else np.zeros((0, 3))
        self.centers = (
            np.einsum("nij,nj->ni", m[:, :3, :3], c_obj) + m[:, :3, 3] if n else np.zeros((0, 3))
        )
        scale = np.linalg.norm(m[:, :3, 0], axis=1) if n else np.zeros(0)
        self.radii = radii_obj[self.species_of] * scale if n else np.zeros(0)

        # Per-instance SH irradiance (quadratic form) in a flat RGB32F texture.
        q = []
        for s in species:
            env = scene.env_sh.get(s.name) if scene.env_sh else None
            if env is None:
                env = np.broadcast_to(scene.sky.sh, (s.count,) + np.asarray(scene.sky.sh).shape)
            q.append(quad_irradiance(np.asarray(env)))
        q = np.concatenate(q).reshape(-1, 3) if q else np.zeros((1, 3), np.float32)
        rows = -(-q.shape[0] // IRR_WIDTH)
        flat = np.zeros((rows * IRR_WIDTH, 3), np.float32)
        flat[: q.shape[0]] = q
        self.irr_tex = ctx.texture((IRR_WIDTH, rows), 3, flat.tobytes(), dtype="f4")
        self.irr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.sky_q = quad_irradiance(np.asarray(scene.sky.sh))  # (10, 3)
        l00 = float(np.asarray(scene.sky.sh)[0].mean()) if np.asarray(scene.sky.sh).size else 0.0
        self.flat_ambient = np.pi * np.asarray(scene.sky.sh)[0] * 0.28209479177387814
        del l00

        sun = scene.sky.sun
        self.sun_dir = (
            np.asarray(sun.direction, np.float64) if sun is not None else np.array([0.0, 1.0, 0.0])
        )
        self.sun_dir = self.sun_dir / np.linalg.norm(self.sun_dir)
        self.sun_irr = np.asarray(sun.irradiance, np.float64) if sun is not None else np.zeros(3)
        self.sun_radiance = np.asarray(sun.radiance, np.float64) if sun is not None else np.zeros(3)
        self.sun_cos = float(np.cos(sun.angular_radius)) if sun is not None else 2.0
        res = np.ascontiguousarray(np.asarray(scene.sky.residual, np.float32)[..., :3])
        res = np.nan_to_num(res, nan=0.0, posinf=0.0, neginf=0.0)
        self.sky_tex = ctx.texture((res.shape[1], res.shape[0]), 3, res.tobytes(), dtype="f4")
        self.sky_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.sky_tex.repeat_x, self.sky_tex.repeat_y = True, False

        self.terrain_vbo = self.terrain_ibo = None
        t = scene.terrain
        if t is not None:
            data = np.hstack([t.positions, t.normals, t.albedo]).astype("f4")
            self.terrain_vbo = ctx.buffer(data.tobytes())
            self.terrain_ibo = ctx.buffer(np.ascontiguousarray(t.faces, np.int32).tobytes())
            ident = np.zeros(FLOATS_PER_INSTANCE, np.float32)
            ident[:16] = np.eye(4, dtype=np.float32).T.ravel()
            ident[16:] = (-1.0, 0.0, 0.0, -1.0)
            self.terrain_inst = ctx.buffer(ident.tobytes())
            self.terrain_tris = int(t.faces.shape[0])

        pts = [
            self.centers + self.radii[:, None] * self.sun_dir,
            self.centers - self.radii[:, None] * self.sun_dir,
        ]
        if t is not None:
            pts.append(np.asarray(t.positions, np.float64))
        proj_s = np.concatenate(pts) @ self.sun_dir if self.n or t is not None else np.zeros(1)
        self._s_range = (float(proj_s.min()), float(proj_s.max())) if proj_s.size else (0.0, 1.0)
        self.shadow_bias = 1e-4
        self.corner_vbo = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], np.float32).tobytes())
        self.shadow_tex = ctx.depth_texture((shadow_map_size, shadow_map_size))
        self.shadow_tex.compare_func = "<="
        self.shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_tex.repeat_x = self.shadow_tex.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_tex)
        self._target: tuple | None = None
        self.light_from_world = np.eye(4)

    def _attach_prt(self, species, settings=None) -> None:
        """Level 0 gets the renderer's per-vertex PRT where the transfer stage has one (cached)."""
        try:
            from lumifolia.render.resources import ModelGPU
            from lumifolia.render.settings import RenderSettings
            from lumifolia.render.transfers import transfers_for
        except ImportError:
            return
        settings = settings or RenderSettings.draft()
        transfers = transfers_for(self.scene, settings, progress=True)
        gpus: dict[int, object] = {}
        for s, g in zip(species, self.species):
            t = transfers.get(s.name)
            if t is None:
                continue
            if id(t) not in gpus:
                gpus[id(t)] = ModelGPU(self.ctx, s.model, t, settings.sh_order)
            mg = gpus[id(t)]
            g.prt = (mg, mg.order)
            if mg.order not in self.prog_mesh_prt:
                defs = ("PRT", f"SH_N {mg.order * mg.order}")
                self.prog_mesh_prt[mg.order] = shaders.program(
                    self.ctx, "mesh.vert", "mesh.frag", defs
                )

    # ------------------------------------------------------------------ resources
    def target(self, width: int, height: int) -> moderngl.Framebuffer:
        if self._target is None or self._target[0] != (width, height):
            if self._target is not None:
                from lumifolia.render.context import park

                # moderngl re-binds ctx.fbo when creating the next framebuffer: a released
                # one still bound there is GL_INVALID_OPERATION (resizing 192² → 24²)
                park(self.ctx)
                for o in self._target[1:]:
                    o.release()
            color = self.ctx.texture((width, height), 4, dtype="f4")
            depth = self.ctx.depth_renderbuffer((width, height))
            fbo = self.ctx.framebuffer([color], depth)
            self._target = ((width, height), fbo, color, depth)
        return self._target[1]

    @property
    def hdr_texture(self) -> moderngl.Texture:
        return self._target[2]

    def _mesh_vao(
        self, prog, part: _PartGPU, stream: _Stream, shadow: bool
    ) -> moderngl.VertexArray:
        key = (id(prog), id(part), id(stream), stream.version)
        vao = self._vaos.get(key)
        if vao is None:
            names = [("in_pos", 3), ("in_normal", 3), ("in_tangent", 4), ("in_uv", 2)]
            fmt, used = [], []
            for nm, k in names:
                if nm in prog:
                    fmt.append(f"{k}f")
                    used.append(nm)
                else:
                    fmt.append(f"{4 * k}x")
            inst_fmt = "4f 4f 4f 4f 16x/i" if shadow else "4f 4f 4f 4f 4f/i"
            inst_names = ["i_m0", "i_m1", "i_m2", "i_m3"] + ([] if shadow else ["i_extra"])
            vao = self.ctx.vertex_array(
                prog,
                [(part.vbo, " ".join(fmt), *used), (stream.buffer, inst_fmt, *inst_names)],
                index_buffer=part.ibo,
                index_element_size=4,
            )
            self._vaos[key] = vao
        return vao

    def _imp_vao(self, prog, stream: _Stream) -> moderngl.VertexArray:
        key = (id(prog), "imp", id(stream), stream.version)
        vao = self._vaos.get(key)
        if vao is None:
            inst = _fmt(
                prog, [("i_m0", 4), ("i_m1", 4), ("i_m2", 4), ("i_m3", 4), ("i_extra", 4)], "/i"
            )
            vao = self.ctx.vertex_array(
                prog, [(self.corner_vbo, "2f", "in_corner"), (stream.buffer, *inst)]
            )
            self._vaos[key] = vao
        return vao

    def _terrain_vao(self, prog, shadow: bool) -> moderngl.VertexArray:
        key = (id(prog), "terrain")
        vao = self._vaos.get(key)
        if vao is None:
            vfmt = "3f 24x" if shadow else "3f 3f 3f"
            vnames = ("in_pos",) if shadow else ("in_pos", "in_normal", "in_color")
            ifmt = "4f 4f 4f 4f 16x/i" if shadow else "4f 4f 4f 4f 4f/i"
            inames = ["i_m0", "i_m1", "i_m2", "i_m3"] + ([] if shadow else ["i_extra"])
            vao = self.ctx.vertex_array(
                prog,
                [(self.terrain_vbo, vfmt, *vnames), (self.terrain_inst, ifmt, *inames)],
                index_buffer=self.terrain_ibo,
                index_element_size=4,
            )
            self._vaos[key] = vao
        return vao

    # ------------------------------------------------------------------ per frame
    def _lists_by_species(self, lists, n_levels):
        """Per level, per species (indices, fade, side): numpy sort/split, no instance loop."""
        out = []
        for dl in lists:
            sp = self.species_of[dl.indices]
            order = np.argsort(sp, kind="stable")
            idx, f, sd = dl.indices[order], dl.fade[order], dl.side[order]
            bounds = np.searchsorted(sp[order], np.arange(len(self.species) + 1))
            out.append([(idx[a:b], f[a:b], sd[a:b]) for a, b in zip(bounds[:-1], bounds[1:])])
        return out

    def _instance_data(self, idx, fade, side, level: int) -> np.ndarray:
        d = self.inst[idx]
        d[:, 17] = fade
        d[:, 18] = side
        d[:, 19] = level
        return d

    def _light_matrix(self, eye: np.ndarray, forward: np.ndarray) -> np.ndarray:
        """Sun-view orthographic box: ``shadow_distance`` around the viewer (mostly ahead),
        depth range just covering the scene along the sun (tight depth → small bias)."""
        r = self.shadow_distance * 0.6
        fh = np.array([forward[0], 0.0, forward[2]])
        fh = fh / max(np.linalg.norm(fh), 1e-9)
        center = eye + fh * self.shadow_distance * 0.4
        up = (0.0, 0.0, -1.0) if abs(self.sun_dir[1]) > 0.999 else (0.0, 1.0, 0.0)
        s_c = float(center @ self.sun_dir)
        dist = self._s_range[1] - s_c + 10.0  # light eye 10 m beyond the highest point
        near, far = 5.0, dist + (s_c - self._s_range[0]) + 5.0
        view = look_at(center + self.sun_dir * dist, center, up)
        # Snap the box to whole shadow texels so the map does not shimmer as the viewer moves.
        texel = 2 * r / self.shadow_tex.size[0]
        c_ls = view[:3, :3] @ center + view[:3, 3]
        off = np.round(c_ls[:2] / texel) * texel
        proj = orthographic(off[0] - r, off[0] + r, off[1] - r, off[1] + r, near, far)
        self.shadow_bias = 0.03 / (far - near)  # 3 cm in [0, 1] depth units
        return proj @ view

    def render(
        self,
        camera: Camera,
        width: int,
        height: int,
        flags: FrameFlags | None = None,
        lod: LodSettings | None = None,
        fbo: moderngl.Framebuffer | None = None,
    ) -> FrameStats:
        """Render one frame into the HDR target (or ``fbo``); returns counts and CPU time."""
        t0 = time.perf_counter()
        flags = flags or FrameFlags()
        lod = lod or LodSettings()
        ctx = self.ctx
        eye = np.asarray(camera.eye, np.float64)
        fwd = np.asarray(camera.target, np.float64) - eye
        fwd /= np.linalg.norm(fwd)
        view = look_at(eye, eye + fwd, camera.up)
        proj = perspective(camera.fov_y_deg, width / height, camera.near, camera.far)
        clip = proj @ view
        n_levels = 3
        lod = LodSettings(
            tuple(lod.thresholds_px[: n_levels - 1]), lod.band, lod.quality, lod.min_px
        )

        visible = cull_spheres(clip, self.centers, self.radii) if self.n else np.zeros(0, bool)
        size = (
            projected_size_px(self.centers, self.radii, eye, camera.fov_y_deg, height)
            if self.n
            else np.zeros(0)
        )
        choice = select_lod(size, lod)
        lists = draw_lists(choice, n_levels, visible)
        by_sp = self._lists_by_species(lists, n_levels)

        # ---- shadow casters: inside the light box, at their level (meshes at ≥ 1)
        casters = 0
        self.light_from_world = self._light_matrix(eye, fwd)
        use_shadows = flags.shadows and float(self.sun_irr.sum()) > 0
        if use_shadows:
            in_light = cull_spheres(self.light_from_world, self.centers, self.radii) & (
                choice.level >= 0
            )
            lvl = np.maximum(choice.level.astype(np.int32), 1)
            idx_l = np.flatnonzero(in_light)
            casters = int(idx_l.size)
            self.shadow_fbo.use()
            self.shadow_fbo.clear(depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.CULL_FACE)
            ctx.polygon_offset = 2.0, 4.0
            if self.terrain_vbo is not None:
                _u(self.prog_shadow, "u_clip_from_world", gl_bytes(self.light_from_world))
                _u(self.prog_shadow, "u_has_color_tex", False)
                self._terrain_vao(self.prog_shadow, True).render(moderngl.TRIANGLES)
            for si, g in enumerate(self.species):
                sel = idx_l[self.species_of[idx_l] == si]
                for level in (1, 2):
                    ids = sel[lvl[sel] == level]
                    if ids.size == 0:
                        continue
                    data = self._instance_data(ids, 0.0, 0.0, level)
                    stream = g.shadow_streams[level]
                    stream.write(data)
                    if level == 1:
                        self._draw_mesh_shadow(g, ids.size, stream)
                    else:
                        self._draw_impostor(
                            self.prog_imp_shadow,
                            g,
                            ids.size,
                            stream,
                            self.light_from_world,
                            eye,
                            ortho_dir=self.sun_dir,
                            flags=flags,
                        )
            ctx.polygon_offset = 0.0, 0.0

        # ---- main pass
        target = fbo or self.target(width, height)
        target.use()
        target.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self.shadow_tex.use(U_SHADOW)
        self.irr_tex.use(U_IRR)
        tris = 0
        for prog in (
            self.prog_mesh,
            self.prog_terrain,
            self.prog_imp,
            *self.prog_mesh_prt.values(),
        ):
            self._frame_uniforms(prog, clip, eye, flags, use_shadows)
        if self.terrain_vbo is not None:
            ctx.disable(moderngl.CULL_FACE)
            _u(self.prog_terrain, "u_base_color", (1.0, 1.0, 1.0))
            _u(self.prog_terrain, "u_transmit", (0.0, 0.0, 0.0))
            _u(self.prog_terrain, "u_has_color_tex", False)
            _u(self.prog_terrain, "u_has_normal_tex", False)
            _u(self.prog_terrain, "u_alpha_cutoff", -1.0)
            _u(self.prog_terrain, "u_f0", 0.0)
            _u(self.prog_terrain, "u_two_sided", True)
            self._terrain_vao(self.prog_terrain, False).render(moderngl.TRIANGLES)
            tris += self.terrain_tris
        per_level = [0] * n_levels
        for level in range(n_levels):
            for si, g in enumerate(self.species):
                idx, f, sd = by_sp[level][si]
                if idx.size == 0:
                    continue
                per_level[level] += int(idx.size)
                stream = g.streams[level]
                stream.write(self._instance_data(idx, f, sd, level))
                if level == 0 and g.prt is not None and flags.prt and flags.indirect_sh:
                    tris += self._draw_prt(g, si, idx, stream, flags)
                elif level < 2:
                    tris += self._draw_mesh(g, level, idx.size, stream, flags)
                else:
                    self._draw_impostor(self.prog_imp, g, idx.size, stream, clip, eye, None, flags)
                    tris += 2 * int(idx.size)
        if flags.sky:
            ctx.depth_func = "<="
            self.sky_tex.use(U_SKY)
            _u(self.prog_sky, "u_sky", U_SKY)
            _u(self.prog_sky, "u_world_from_clip", gl_bytes(np.linalg.inv(clip)))
            _u(self.prog_sky, "u_sun_dir", tuple(self.sun_dir))
            _u(self.prog_sky, "u_sun_radiance", tuple(self.sun_radiance))
            _u(self.prog_sky, "u_sun_cos", self.sun_cos)
            self.empty_vao.render(moderngl.TRIANGLES, vertices=3)
            ctx.depth_func = "<"
        return FrameStats(
            per_level,
            int(visible.sum()),
            self.n,
            casters,
            (time.perf_counter() - t0) * 1000.0,
            tris,
        )

    def _frame_uniforms(self, prog, clip, eye, flags: FrameFlags, use_shadows: bool) -> None:
        _u(prog, "u_clip_from_world", gl_bytes(clip))
        _u(prog, "u_eye", tuple(map(float, eye)))
        _u(prog, "u_sun_dir", tuple(map(float, self.sun_dir)))
        _u(prog, "u_sun_irr", tuple(map(float, self.sun_irr)))
        _u(prog, "u_shadows", use_shadows)
        _u(prog, "u_use_sh", flags.indirect_sh)
        _u(prog, "u_translucency", flags.translucency)
        _u(prog, "u_schlick", flags.schlick)
        _u(prog, "u_lod_colors", flags.lod_colors)
        _u(prog, "u_normal_maps", flags.normal_maps)
        _u(prog, "u_light_from_world", gl_bytes(self.light_from_world))
        _u(prog, "u_shadow_bias", float(self.shadow_bias))
        _u(prog, "u_shadow_map", U_SHADOW)
        _u(prog, "u_irr_tex", U_IRR)
        _u(prog, "u_irr_width", IRR_WIDTH)
        _u(prog, "u_flat_ambient", tuple(map(float, self.flat_ambient)))
        sky_q = np.zeros((10, 4), np.float32)
        sky_q[:, :3] = self.sky_q
        _u(prog, "u_sky_q", sky_q.tobytes())
        _u(prog, "u_ortho", False)
        _u(prog, "u_color_tex", U_COLOR)
        _u(prog, "u_normal_tex", U_NORMAL)

    def _draw_prt(self, g: _SpeciesGPU, si: int, idx: np.ndarray, stream: _Stream, flags) -> int:
        """Level 0 with PRT: this frame's level-0 instances' environments, in draw order."""
        from lumifolia.render.environment import instance_env_texels
        from lumifolia.render.resources import flat_texture

        mg, order = g.prt
        local = idx - self.offsets[si]
        env = self.scene.env_sh.get(g.name) if self.scene.env_sh else None
        texels = instance_env_texels(
            self.world_from_object[idx], self.scene.sky, order, None if env is None else env[local]
        )
        env_tex = flat_texture(self.ctx, texels)
        try:
            prog = self.prog_mesh_prt[order]
            mg.transfer_tex.use(U_TRANSFER)
            env_tex.use(U_ENV)
            _u(prog, "u_transfer", U_TRANSFER)
            _u(prog, "u_env", U_ENV)
            _u(prog, "u_instance_base", 0)
            return self._draw_mesh(g, 0, idx.size, stream, flags, prog)
        finally:
            env_tex.release()

    def _draw_mesh(
        self,
        g: _SpeciesGPU,
        level: int,
        count: int,
        stream: _Stream,
        flags: FrameFlags,
        prog: moderngl.Program | None = None,
    ) -> int:
        prog, ctx, tris = prog or self.prog_mesh, self.ctx, 0
        for p in g.levels[level]:
            m = p.material
            _u(prog, "u_base_color", tuple(float(x) for x in np.asarray(m.base_color)[:3]))
            _u(prog, "u_transmit", tuple(float(x) for x in m.transmittance[:3]))
            _u(prog, "u_has_color_tex", p.color is not None)
            _u(prog, "u_has_normal_tex", p.normal is not None and level == 0)
            _u(prog, "u_alpha_cutoff", p.cutoff)
            _u(prog, "u_two_sided", p.two_sided)
            _u(prog, "u_roughness", float(max(m.schlick.roughness, 1e-3)))
            _u(prog, "u_f0", float(m.schlick.f0) if level == 0 else 0.0)
            _u(prog, "u_vertex_offset", p.vertex_offset)
            if p.color is not None:
                p.color.use(U_COLOR)
            if p.normal is not None:
                p.normal.use(U_NORMAL)
            if p.two_sided:
                ctx.disable(moderngl.CULL_FACE)
            else:
                ctx.enable(moderngl.CULL_FACE)
            self._mesh_vao(prog, p, stream, False).render(moderngl.TRIANGLES, instances=count)
            tris += p.n_tri * count
        ctx.disable(moderngl.CULL_FACE)
        return tris

    def _draw_mesh_shadow(self, g: _SpeciesGPU, count: int, stream: _Stream) -> None:
        prog = self.prog_shadow
        _u(prog, "u_clip_from_world", gl_bytes(self.light_from_world))
        for p in g.levels[1]:
            _u(prog, "u_has_color_tex", p.color is not None)
            _u(prog, "u_alpha_cutoff", p.cutoff)
            _u(prog, "u_color_tex", U_COLOR)
            if p.color is not None:
                p.color.use(U_COLOR)
            self._mesh_vao(prog, p, stream, True).render(moderngl.TRIANGLES, instances=count)

    def _draw_impostor(
        self, prog, g: _SpeciesGPU, count: int, stream: _Stream, clip, eye, ortho_dir, flags
    ) -> None:
        if ortho_dir is not None:
            _u(prog, "u_clip_from_world", gl_bytes(clip))
            _u(prog, "u_ortho", True)
            _u(prog, "u_view_dir", tuple(map(float, ortho_dir)))
            _u(prog, "u_eye", tuple(map(float, eye)))
        else:
            _u(prog, "u_ortho", False)
        _u(prog, "u_center", tuple(map(float, g.center)))
        _u(prog, "u_radius", float(g.radius))
        _u(prog, "u_grid", int(g.atlas.grid))
        _u(prog, "u_frame_dir", g.frames[0])
        _u(prog, "u_frame_right", g.frames[1])
        _u(prog, "u_frame_up", g.frames[2])
        _u(prog, "u_alpha_cutoff", IMPOSTOR_ALPHA_CUTOFF)
        for unit, name, t in zip(
            (U_ALBEDO, U_IMP_NORMAL, U_TRANSMIT), ("u_albedo", "u_normal", "u_transmit"), g.tex
        ):
            t.use(unit)
            _u(prog, name, unit)
        self.ctx.disable(moderngl.CULL_FACE)
        self._imp_vao(prog, stream).render(moderngl.TRIANGLE_STRIP, instances=count)

    def gpu_bytes(self) -> int:
        """GPU memory this renderer allocated (buffers and textures it owns), bytes."""
        total = (
            self.irr_tex.width * self.irr_tex.height * 12
            + self.sky_tex.width * self.sky_tex.height * 12
        )
        total += self.shadow_tex.width * self.shadow_tex.height * 4
        seen = set()
        for g in self.species:
            total += sum(int(t.width * t.height * 4 * 4 / 3) for t in g.tex)
            total += sum(s.capacity for s in g.streams + g.shadow_streams)
            for parts in g.levels:
                for p in parts:
                    if id(p) not in seen:
                        seen.add(id(p))
                        total += p.vbo.size + p.ibo.size
                        for t in (p.color, p.normal):
                            if t is not None:
                                total += int(t.width * t.height * t.components * 2 * 4 / 3)
        if self.terrain_vbo is not None:
            total += self.terrain_vbo.size + self.terrain_ibo.size
        if self._target is not None:
            w, h = self._target[0]
            total += w * h * (16 + 4)
        return int(total)

    # ------------------------------------------------------------------ output
    def read_hdr(self) -> np.ndarray:
        """The HDR target as (H, W, 3) float32, row 0 = top."""
        (w, h), _, color, _ = self._target
        img = np.frombuffer(color.read(), np.float32).reshape(h, w, 4)[::-1, :, :3]
        return np.ascontiguousarray(img)

    def display(
        self, fbo: moderngl.Framebuffer, exposure: float, overlay: moderngl.Texture | None = None
    ) -> None:
        """Tone-map the HDR target onto ``fbo`` (the window), with an optional RGBA overlay."""
        fbo.use()
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.hdr_texture.use(0)
        _u(self.prog_tonemap, "u_hdr", 0)
        _u(self.prog_tonemap, "u_exposure", float(exposure))
        _u(self.prog_tonemap, "u_has_overlay", overlay is not None)
        if overlay is not None:
            overlay.use(1)
            _u(self.prog_tonemap, "u_overlay", 1)
        self.empty_vao_tm.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.enable(moderngl.DEPTH_TEST)

    def release(self) -> None:
        from lumifolia.render.context import park

        park(self.ctx)  # never leave a released fbo bound
        for v in self._vaos.values():
            v.release()
        for g in self.species:
            g.release()
        prts = {id(g.prt[0]): g.prt[0] for g in self.species if g.prt is not None}
        for mg in prts.values():
            mg.release()
        for o in (self.irr_tex, self.sky_tex, self.shadow_tex, self.shadow_fbo, self.corner_vbo):
            o.release()
        if self._target is not None:
            for o in self._target[1:]:
                o.release()
