"""The forward pass (and the depth-only draws of the shadow and depth passes).

Every draw goes through one shader family, ``forward.vert``/``forward.frag``, compiled per
SH order and variant: plant meshes at any LOD level, TERRAIN, IMPOSTOR; DEPTH_ONLY for
the shadow cascades and the depth mode. A draw is one LOD plan batch (species × level):
its instances are streamed per frame as (transform, index, fade, side, level) records.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.lod.impostor import TRANSFER_ORDER
from lumifolia.lod.plan import Batch
from lumifolia.lod.sun import SUN_GRID
from lumifolia.render import schlick
from lumifolia.render.cascades import Cascade
from lumifolia.render.scene_gpu import (
    UNIT_VOLUME,
    SceneGPU,
    SpeciesGPU,
    impostor_vao,
    part_vao,
)
from lumifolia.render.settings import RenderSettings
from lumifolia.render.shader_units import (
    UNIT_COLOR,
    UNIT_ENV,
    UNIT_GROUND_ALBEDO,
    UNIT_GROUND_NORMAL,
    UNIT_IMP_ALBEDO,
    UNIT_IMP_NORMAL,
    UNIT_IMP_SUN,
    UNIT_IMP_TRANSFER,
    UNIT_IMP_TRANSMIT,
    UNIT_NORMAL,
    UNIT_SHADOW,
    UNIT_TRANSFER,
)
from lumifolia.render.shaderlib import (
    GLSL_VERSION,
    build_program,
    set_uniform,
    set_uniform_bytes,
)

GL_SAMPLE_ALPHA_TO_COVERAGE = 0x809E
# Impostor shadow casters are pushed back along the sun by this many atlas texels: their
# depth is reconstructed from the coarse baked depth and blended views, and gl_FragDepth
# skips the polygon offset. Measured on the stand-in tree (level-2 / level-0 luminance
# with shadows, total over the covered pixels): 8 → 0.98, 10 → 1.04, 12 → 1.10, 16 → 1.22.
IMPOSTOR_SHADOW_BIAS_TEXELS = 8.0


def mat_bytes(m: np.ndarray) -> bytes:
    """A 4×4 numpy matrix (column vectors) as GLSL mat4 bytes (column-major)."""
    return np.asarray(m, np.float32).T.tobytes()


@dataclass
class FrameLights:
    """Per-frame uniforms shared by every draw."""

    view: np.ndarray
    view_proj: np.ndarray
    eye: np.ndarray
    sun_dir: np.ndarray
    sun_irradiance: np.ndarray
    ambient_irradiance: np.ndarray


def scene_atmosphere(scene):
    """The air of aerial perspective: the physical sky's turbidity (else 3), world y = 0 at
    sea level (scene heights are relative; the altitude term is a small correction)."""
    from lumifolia.atmosphere import atmosphere_from_turbidity

    meta = getattr(scene.sky, "meta", None) or {}
    phys = meta.get("physical") if isinstance(meta.get("physical"), dict) else {}
    t = phys.get("turbidity", meta.get("turbidity", 3.0))
    return atmosphere_from_turbidity(float(t))


def scene_aerial_uniforms(scene) -> dict:
    """``u_aerial.*`` for the scene's sun and sky, the light's gain matched to the sky's
    horizon (distant terrain fades to the horizon colour of the sky that lights it)."""
    from lumifolia.atmosphere import AerialLight, aerial_uniforms

    atm = scene_atmosphere(scene)
    light = AerialLight.from_skylight(scene.sky)
    try:
        light = light.matched_to_horizon(atm, scene.sky)
    except LumifoliaError:  # a sky map too coarse for a horizon band: plain single scattering
        pass
    return aerial_uniforms(atm, light)


class GroundGPU:
    """The ground material's texture arrays (lumifolia.ground.ground_textures), uploaded once."""

    def __init__(self, ctx: moderngl.Context, size: int = 256):
        from lumifolia.ground import ground_textures

        gt = ground_textures(size)
        n = gt.albedo.shape[1]
        layers = gt.albedo.shape[0]
        self.textures = []
        for arr in (gt.albedo, gt.normal):
            tex = ctx.texture_array((n, n, layers), 3, arr.astype(np.float16).tobytes(), dtype="f2")
            tex.repeat_x = tex.repeat_y = True
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.build_mipmaps()
            self.textures.append(tex)
        self.mean = np.asarray(gt.mean, np.float32)
        self.tile = np.array([c.tile_size_m for c in gt.classes], np.float32)

    def bind(self, prog: moderngl.Program) -> None:
        self.textures[0].use(UNIT_GROUND_ALBEDO)
        self.textures[1].use(UNIT_GROUND_NORMAL)
        set_uniform(prog, "u_ground_albedo", UNIT_GROUND_ALBEDO)
        set_uniform(prog, "u_ground_normal", UNIT_GROUND_NORMAL)
        set_uniform_bytes(prog, "u_ground_mean", self.mean.tobytes())
        set_uniform_bytes(prog, "u_ground_tile", self.tile.tobytes())

    def release(self) -> None:
        for t in self.textures:
            t.release()
        self.textures = []


class Programs:
    """forward.* compiled per (SH order, variant, depth only), on first use."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._progs: dict[tuple, moderngl.Program] = {}

    def get(
        self, order: int, variant: str, depth_only: bool = False, env_order: int | None = None
    ) -> moderngl.Program:
        """``order``: the transfer's; ``env_order``: the environments' (default the same)."""
        env_order = order if env_order is None else env_order
        key = (order, variant, depth_only, env_order)
        if key not in self._progs:
            n2 = order * order
            defines: dict[str, object] = {"SH_N": n2, "ENV_N": env_order * env_order}
            if variant == "terrain":
                defines["TERRAIN"] = True
            elif variant == "impostor":
                t2 = TRANSFER_ORDER * TRANSFER_ORDER
                defines.update(
                    IMPOSTOR=True,
                    IMP_STRIDE=t2,
                    IMP_TN=min(t2, n2),
                    IMP_LAYERS=t2,  # 4 kinds·sides × t2 floats, 4 a layer
                )
            if depth_only:
                defines["DEPTH_ONLY"] = True
            version = GLSL_VERSION
            if variant == "impostor" and not depth_only:
                # gl_SampleMask: the impostor's coverage as an unbiased sample count
                # (impostor.glsl impostor_sample_mask); "enable": the vertex stage ignores it
                version += "\n#extension GL_ARB_sample_shading : enable"
                defines["IMP_SAMPLE_MASK"] = True
            self._progs[key] = build_program(
                self.ctx, "forward.vert", "forward.frag", defines, version
            )
        return self._progs[key]

    def all(self) -> list[moderngl.Program]:
        return list(self._progs.values())


def _top_layer(prog: moderngl.Program, m) -> None:
    """The material's top-layer tables of the glossy indirect term (schlick.top_lut / lobe_bands,
    cached per (r, f0); isotropic: the atlas has no tangents and the shipped materials are)."""
    r, f0 = float(m.schlick.roughness), float(m.schlick.f0)
    set_uniform_bytes(prog, "u_top_lut", schlick.top_lut(r, f0).tobytes())
    set_uniform(prog, "u_lobe", tuple(float(x) for x in schlick.lobe_bands(r, f0, 3)))


def _material(prog: moderngl.Program, part, white: moderngl.Texture) -> None:
    m = part.material
    (part.color_tex or white).use(UNIT_COLOR)
    (part.normal_tex or white).use(UNIT_NORMAL)
    set_uniform(prog, "u_has_color_tex", part.color_tex is not None)
    set_uniform(prog, "u_has_normal_tex", part.normal_tex is not None)
    set_uniform(prog, "u_alpha_test", part.alpha_test)
    set_uniform(prog, "u_alpha_cutoff", float(m.alpha_cutoff))
    set_uniform(prog, "u_base_color", tuple(float(x) for x in np.asarray(m.base_color)[:3]))
    set_uniform(prog, "u_lambert", False)
    set_uniform(prog, "u_transmittance", tuple(float(x) for x in m.transmittance[:3]))
    set_uniform(prog, "u_roughness", float(m.schlick.roughness))
    set_uniform(prog, "u_isotropy", float(m.schlick.isotropy))
    set_uniform(prog, "u_f0", float(m.schlick.f0))
    _top_layer(prog, m)


def _impostor_uniforms(prog: moderngl.Program, s: SpeciesGPU, prt: bool) -> None:
    imp = s.impostor
    a = imp.atlas
    set_uniform(prog, "u_imp_center", tuple(map(float, s.center)))
    set_uniform(prog, "u_imp_radius", float(s.radius))
    set_uniform(prog, "u_grid", int(a.grid))
    set_uniform_bytes(prog, "u_frame_dir", imp.frames[0])
    set_uniform_bytes(prog, "u_frame_right", imp.frames[1])
    set_uniform_bytes(prog, "u_frame_up", imp.frames[2])
    set_uniform(prog, "u_imp_cutoff", float(imp.cutoff))
    texel = 2.0 * s.radius / a.frame_px  # object frame
    set_uniform(prog, "u_imp_depth_bias", IMPOSTOR_SHADOW_BIAS_TEXELS * texel)
    for unit, name, tex in zip(
        (UNIT_IMP_ALBEDO, UNIT_IMP_NORMAL, UNIT_IMP_TRANSMIT),
        ("u_imp_albedo", "u_imp_normal", "u_imp_transmit"),
        imp.textures,
        strict=True,
    ):
        tex.use(unit)
        set_uniform(prog, name, unit)
    imp.transfer_for(prt).use(UNIT_IMP_TRANSFER)
    set_uniform(prog, "u_imp_transfer", UNIT_IMP_TRANSFER)
    imp.sun.use(UNIT_IMP_SUN)  # level 0's self-shadowing per texel (lod.sun), with the PRT
    set_uniform(prog, "u_imp_sun", UNIT_IMP_SUN)
    set_uniform(prog, "u_imp_has_sun", bool(prt and imp.has_sun))
    set_uniform(prog, "u_sun_grid", SUN_GRID)
    m = imp.material
    set_uniform(prog, "u_alpha_test", False)
    set_uniform(prog, "u_has_color_tex", False)
    set_uniform(prog, "u_has_normal_tex", False)
    set_uniform(prog, "u_lambert", False)
    set_uniform(prog, "u_roughness", float(m.schlick.roughness))
    set_uniform(prog, "u_isotropy", 1.0)  # no tangent frame in the atlas
    set_uniform(prog, "u_f0", float(m.schlick.f0))
    _top_layer(prog, m)


def _sun_gain(prog: moderngl.Program, s: SpeciesGPU, level: int) -> None:
    """The level's sun-term gain table over sun directions (lod.sun.sun_gain_table: level 0's
    seen sun light over this level's, ray cast; [0] shadowed, [1] unshadowed); ones without."""
    g = s.sun_gain
    if g is None or level >= len(g):
        table = np.ones((2, SUN_GRID * SUN_GRID), np.float32)
    else:
        table = np.asarray(g[level], np.float32)
    set_uniform_bytes(prog, "u_lod_sun_gain", np.ascontiguousarray(table).tobytes())
    set_uniform(prog, "u_sun_grid", SUN_GRID)


def _volume(prog: moderngl.Program, gpu: SceneGPU, s: SpeciesGPU | None, on: bool) -> None:
    """Bind the species' crown volume (or the 1³ stand-ins: the samplers need their own units
    either way) and switch its ratio on or off."""
    vol = s.volume if (s is not None and on) else None
    for unit, name, tex in zip(
        UNIT_VOLUME, ("u_vol0", "u_vol1", "u_vol2"), vol.textures if vol else gpu.no_volume,
        strict=True,
    ):  # fmt: skip
        tex.use(unit)
        set_uniform(prog, name, unit)
    set_uniform(prog, "u_use_volume", vol is not None)
    if vol is not None:
        set_uniform(prog, "u_vol_min", tuple(map(float, vol.box[0])))
        set_uniform(prog, "u_vol_max", tuple(map(float, vol.box[1])))
        set_uniform(prog, "u_vol_cell", vol.cell)


def draw_batches(
    ctx: moderngl.Context,
    programs: Programs,
    gpu: SceneGPU,
    batches: list[Batch],
    white: moderngl.Texture,
    *,
    depth_only: bool,
    prt: bool = True,
    setup=None,
    stream_kind: str = "camera",
    volume: bool = False,
) -> int:
    """Draw the batches (stream their instances, one instanced draw per part); returns the
    triangles drawn. ``setup(prog)`` sets the pass's per-frame uniforms on first use;
    ``volume``: apply each species' crown volume (full mode, RenderSettings.crown_volume)."""
    ready: set[int] = set()
    tris = 0

    def use(prog: moderngl.Program) -> moderngl.Program:
        if id(prog) not in ready:
            if setup is not None:
                setup(prog)
            ready.add(id(prog))
        return prog

    for b in batches:
        s = gpu.species[b.species]
        stream = s.stream(ctx, stream_kind, b.level)
        stream.write(s.instance_data(b.indices, b.fade, b.side, b.level))
        s.env.use(UNIT_ENV)
        if b.level < len(s.levels):
            mg = s.levels[b.level]
            prog = use(programs.get(mg.order, "mesh", depth_only, gpu.order))
            (mg.transfer_tex if prt else mg.fallback_transfer_tex()).use(UNIT_TRANSFER)
            _volume(prog, gpu, s, volume and prt and not depth_only)
            if not depth_only:
                _sun_gain(prog, s, b.level)
            for part in mg.parts:
                if depth_only:
                    (part.color_tex or white).use(UNIT_COLOR)
                    set_uniform(prog, "u_alpha_test", part.alpha_test)
                    set_uniform(prog, "u_alpha_cutoff", float(part.material.alpha_cutoff))
                    set_uniform(prog, "u_has_color_tex", part.color_tex is not None)
                    ctx.disable(moderngl.CULL_FACE)  # two-sided leaves cast from both sides
                else:
                    _material(prog, part, white)
                    if part.two_sided:
                        ctx.disable(moderngl.CULL_FACE)
                    else:
                        ctx.enable(moderngl.CULL_FACE)
                        ctx.cull_face = "back"
                set_uniform(prog, "u_vertex_offset", part.vertex_offset)
                part_vao(ctx, prog, part.vbo, part.ibo, stream, False).render(
                    moderngl.TRIANGLES, instances=b.count
                )
                tris += part.n_triangles * b.count
        elif s.impostor is not None:
            prog = use(programs.get(gpu.order, "impostor", depth_only))
            _impostor_uniforms(prog, s, prt)
            _volume(prog, gpu, None, False)  # the atlas has no vertices to take a ratio to
            ctx.disable(moderngl.CULL_FACE)
            impostor_vao(ctx, prog, s.impostor.corners, stream).render(
                moderngl.TRIANGLE_STRIP, instances=b.count
            )
            tris += 2 * b.count
    ctx.disable(moderngl.CULL_FACE)
    return tris


def draw_terrain(
    ctx,
    programs: Programs,
    gpu: SceneGPU,
    white,
    *,
    depth_only: bool,
    prt: bool,
    setup,
    ground: GroundGPU | None = None,
) -> int:
    """``ground``: the ground material to bind (None = off)."""
    t = gpu.terrain
    if t is None:
        return 0
    prog = programs.get(t.order, "terrain", depth_only)
    if setup is not None:
        setup(prog)
    (t.transfer_tex if prt else t.fallback_tex).use(UNIT_TRANSFER)
    _volume(prog, gpu, None, False)
    gpu.terrain_env.use(UNIT_ENV)
    (t.color_tex or white).use(UNIT_COLOR)
    white.use(UNIT_NORMAL)
    set_uniform(prog, "u_has_color_tex", t.color_tex is not None)
    set_uniform(prog, "u_has_normal_tex", False)
    set_uniform(prog, "u_alpha_test", False)
    set_uniform(prog, "u_base_color", (1.0, 1.0, 1.0))
    set_uniform(prog, "u_lambert", True)
    set_uniform(prog, "u_transmittance", (0.0, 0.0, 0.0))
    set_uniform(prog, "u_roughness", 1.0)
    set_uniform(prog, "u_isotropy", 1.0)
    set_uniform(prog, "u_f0", 0.0)
    set_uniform(prog, "u_vertex_offset", 0)
    set_uniform(prog, "u_use_ground", ground is not None)
    # the array samplers on their own units even when off: two sampler types on one unit
    # (the default 0 is the colour texture's) fail the draw
    set_uniform(prog, "u_ground_albedo", UNIT_GROUND_ALBEDO)
    set_uniform(prog, "u_ground_normal", UNIT_GROUND_NORMAL)
    if ground is not None:
        ground.bind(prog)
    ctx.disable(moderngl.CULL_FACE)
    part_vao(ctx, prog, t.vbo, t.ibo, gpu.terrain_stream, True).render(moderngl.TRIANGLES)
    return t.n_triangles


class ForwardPass:
    """Shades the plan's camera batches and the terrain into the HDR target."""

    def __init__(self, ctx: moderngl.Context, programs: Programs):
        self.ctx = ctx
        self.programs = programs
        self._ground: GroundGPU | None = None
        self._aerial: tuple[object, dict] | None = None  # (the scene, its u_aerial values)

    def ground(self) -> GroundGPU:
        if self._ground is None:
            self._ground = GroundGPU(self.ctx)
        return self._ground

    def aerial_values(self, scene) -> dict:
        if self._aerial is None or self._aerial[0] is not scene:
            self._aerial = (scene, scene_aerial_uniforms(scene))
        return self._aerial[1]

    def release(self) -> None:
        if self._ground is not None:
            self._ground.release()
            self._ground = None

    def _frame_uniforms(
        self,
        prog: moderngl.Program,
        lights: FrameLights,
        cascades: list[Cascade],
        atlas_size: int,
        settings: RenderSettings,
    ) -> None:
        set_uniform_bytes(prog, "u_view_proj", mat_bytes(lights.view_proj))
        set_uniform_bytes(prog, "u_view", mat_bytes(lights.view))
        set_uniform(prog, "u_eye", tuple(map(float, lights.eye)))
        set_uniform(prog, "u_ortho", 0)
        set_uniform(prog, "u_sun_dir", tuple(map(float, lights.sun_dir)))
        set_uniform(prog, "u_sun_irradiance", tuple(map(float, lights.sun_irradiance)))
        set_uniform(prog, "u_ambient_irradiance", tuple(map(float, lights.ambient_irradiance)))
        set_uniform(prog, "u_mode", 0 if settings.mode == "full" else 1)
        full = settings.mode == "full"
        set_uniform(prog, "u_use_shadows", settings.shadows and bool(cascades))
        set_uniform(prog, "u_use_translucency", full and settings.translucency)
        set_uniform(prog, "u_use_normal_maps", full and settings.normal_maps)
        set_uniform(prog, "u_use_indirect", full)
        set_uniform(prog, "u_use_glossy", full and settings.glossy_indirect)
        set_uniform(prog, "u_lod_colors", settings.lod_colors)
        set_uniform(prog, "u_phong_exponent", float(settings.phong_exponent))
        set_uniform(prog, "u_alpha_to_coverage", settings.msaa > 1)
        set_uniform(prog, "u_imp_coverage", True)  # impostor.glsl: its coverage as a sample mask
        set_uniform(prog, "u_color_tex", UNIT_COLOR)
        set_uniform(prog, "u_normal_tex", UNIT_NORMAL)
        set_uniform(prog, "u_transfer", UNIT_TRANSFER)
        set_uniform(prog, "u_env", UNIT_ENV)
        set_uniform(prog, "u_shadow_atlas", UNIT_SHADOW)
        n = len(cascades)
        set_uniform(prog, "u_cascade_count", max(n, 1))
        if n:
            mats = np.zeros((4, 4, 4), np.float32)
            splits = np.full(4, 1e30, np.float32)
            texel = np.zeros(4, np.float32)
            rects = np.zeros((4, 4), np.float32)
            for i, c in enumerate(cascades):
                mats[i] = np.asarray(c.atlas_matrix, np.float32).T
                splits[i] = c.split_far
                texel[i] = c.texel_world
                rects[i] = c.tile
            set_uniform_bytes(prog, "u_cascade_matrix", mats.tobytes())
            set_uniform_bytes(prog, "u_cascade_splits", splits.tobytes())
            set_uniform_bytes(prog, "u_cascade_texel", texel.tobytes())
            set_uniform_bytes(prog, "u_tile_rect", rects.tobytes())
            set_uniform(prog, "u_atlas_texel", (1.0 / atlas_size, 1.0 / atlas_size))
            set_uniform(prog, "u_normal_offset", float(settings.normal_offset_texels))

    def render(
        self,
        gpu: SceneGPU,
        batches: list[Batch],
        lights: FrameLights,
        cascades: list[Cascade],
        atlas: moderngl.Texture | None,
        settings: RenderSettings,
        white: moderngl.Texture,
    ) -> int:
        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        atlas_size = atlas.size[0] if atlas is not None else 1
        if atlas is not None:
            atlas.use(UNIT_SHADOW)

        aerial = self.aerial_values(gpu.baked.scene) if settings.aerial else None

        def setup(prog):
            self._frame_uniforms(prog, lights, cascades, atlas_size, settings)
            set_uniform(prog, "u_use_aerial", aerial is not None)
            for k, v in (aerial or {}).items():
                set_uniform(prog, k, v)

        prt = settings.prt
        a2c = settings.msaa > 1
        if a2c:
            ctx.enable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
        try:
            tris = draw_batches(
                ctx,
                self.programs,
                gpu,
                batches,
                white,
                depth_only=False,
                prt=prt,
                setup=setup,
                volume=settings.mode == "full" and settings.crown_volume,
            )
            ground = self.ground() if settings.ground_detail and gpu.terrain is not None else None
            tris += draw_terrain(
                ctx,
                self.programs,
                gpu,
                white,
                depth_only=False,
                prt=prt,
                setup=setup,
                ground=ground,
            )
        finally:
            if a2c:
                ctx.disable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
            ctx.disable(moderngl.CULL_FACE)
        return tris
