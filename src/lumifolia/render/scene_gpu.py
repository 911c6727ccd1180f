"""Everything a BakedScene needs on the GPU, built once and reused for every frame of it.

Per species: one ModelGPU per LOD level mesh (each with the transfer baked for its own
vertices), the impostor atlas textures, the per-instance SH environments of *all* its
instances (a flat texture indexed by the species-local instance index that every draw
carries), and per-frame instance streams the renderer fills from the LOD plan.
Nothing here changes the BakedScene or its Scene.
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia import sh
from lumifolia.baked import BakedScene, BakedSpecies
from lumifolia.errors import LumifoliaError
from lumifolia.lod.impostor import IMPOSTOR_ALPHA_CUTOFF, ImpostorAtlas, bounding_sphere
from lumifolia.lod.plan import InstanceBounds
from lumifolia.lod.reproject import nearest_vertex_transfer
from lumifolia.render.context import park
from lumifolia.render.environment import instance_env_texels
from lumifolia.render.impostor_capture import TRANSFER_DIVISOR, fill_empty
from lumifolia.render.impostor_textures import atlas_textures, sun_texture, transfer_texture
from lumifolia.render.resources import FlatArray, ModelGPU, SkyTexture, TerrainGPU
from lumifolia.transfer.types import Transfer

COARSE_LEVEL_ORDER = 3  # SH order of the PRT at levels ≥ 1
# Texture units of the crown volume's three 3-D textures (prt.glsl u_vol0..2); above
# shader_units.py's so no pass collides (to move there: a file of the render engineer's).
UNIT_VOLUME = (20, 21, 22)
FLOATS_PER_INSTANCE = 20  # world_from_object columns + (index, fade, side, level)
TERRAIN_LEVEL = 254


class Stream:
    """A growable per-instance buffer; the VAOs built on it are dropped when it grows."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx, self.capacity = ctx, 0
        self.buffer: moderngl.Buffer | None = None
        self.vaos: dict[tuple, moderngl.VertexArray] = {}

    def write(self, data: np.ndarray) -> None:
        b = np.ascontiguousarray(data, np.float32).tobytes()
        if self.buffer is None or len(b) > self.capacity:
            self._drop()
            self.capacity = max(4096, 2 * len(b))
            self.buffer = self.ctx.buffer(reserve=self.capacity, dynamic=True)
        if b:
            self.buffer.write(b)

    def _drop(self) -> None:
        for v in self.vaos.values():
            v.release()
        self.vaos.clear()
        if self.buffer is not None:
            self.buffer.release()
            self.buffer = None

    def release(self) -> None:
        self._drop()


def truncate(tr: Transfer | None, order: int) -> Transfer | None:
    """The transfer's first order² coefficients (SH bands are ordered: a plain prefix)."""
    if tr is None or tr.order <= order:
        return tr
    n2 = order * order
    ir = None if tr.interreflected is None else tr.interreflected[:, :, :n2]
    return Transfer(order, tr.shadowed[:, :, :n2], ir, tr.part_offsets, tr.settings, tr.input_hash)


def coverage_cutoff(atlas: ImpostorAtlas) -> float:
    """The alpha threshold at which the atlas covers as much as the plant does: the capture's
    alpha is the covered fraction of each texel (supersampled), so the threshold whose
    alpha-tested area equals the mean alpha keeps the plant's area (a fixed 0.35 fattened
    the stand-in tree's crown by 11 %). Clamped to [0.2, 0.8]; IMPOSTOR_ALPHA_CUTOFF when
    the atlas is empty."""
    a = atlas.albedo[..., 3].astype(np.float64).ravel() / 255.0
    if not (a > 0).any():
        return IMPOSTOR_ALPHA_CUTOFF
    target = a.mean()  # area the plant covers, in texels
    c = float(np.quantile(a, 1.0 - target))
    return float(np.clip(c, 0.2, 0.8))


def _leaf_material(model):
    """The material an impostor's texels are shaded with: the leaf material with the most
    triangles (a crown seen from afar is leaves), else the model's largest part's."""
    parts = [p for p in model.parts if p.n_triangles > 0]
    leaves = [p for p in parts if p.material.kind == "leaf"] or parts
    return max(leaves, key=lambda p: p.n_triangles).material


def unshadowed_atlas_transfer(atlas: ImpostorAtlas, order: int = 3) -> np.ndarray:
    """Per-texel clamped-cosine transfer from the atlas normals (prt off, or no transfer
    captured): (h, w, 2, 2, n²) like ImpostorAtlas.transfer, at a quarter of the atlas
    resolution: coverage-weighted box average of the coefficients (linear in the texels),
    empty texels filled from their nearest covered neighbour as in the capture."""
    a = atlas.albedo[..., 3].astype(np.float64) / 255.0
    n = atlas.normal[..., :3].astype(np.float64) / 255.0
    covered = a > 1e-3
    n = np.where(covered[..., None], n / np.maximum(a[..., None], 1e-3), 1.0) * 2.0 - 1.0
    length = np.linalg.norm(n, axis=-1)
    # uncovered texels, and 8-bit normals of faint texels that quantise to zero length
    n[~covered | (length < 1e-3)] = (0.0, 1.0, 0.0)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    h, w = a.shape
    f = TRANSFER_DIVISOR
    n2 = order * order
    front = sh.clamped_cosine_coeffs(n.reshape(-1, 3), order).reshape(h, w, n2)
    # the far side: the clamped cosine about −n (Y_lm(−n) = (−1)^l Y_lm(n))
    parity = np.array([(-1.0) ** band for band in range(order) for _ in range(2 * band + 1)])
    vals = np.zeros((h, w, 2, 2, n2))
    vals[:, :, 0, 0] = front
    vals[:, :, 1, 0] = front * parity
    vals = vals.reshape(h, w, -1) * a[..., None]
    box = vals.reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))
    cover = a.reshape(h // f, f, w // f, f).mean(axis=(1, 3))
    out = fill_empty(box, cover, atlas.grid, atlas.frame_px // f)
    return out.reshape(h // f, w // f, 2, 2, n2).astype(np.float16)


class ImpostorGPU:
    """An ImpostorAtlas's textures, view bases and the material its texels are shaded with."""

    def __init__(self, ctx: moderngl.Context, atlas: ImpostorAtlas, model):
        self.atlas = atlas
        self.cutoff = coverage_cutoff(atlas)
        self.textures = atlas_textures(ctx, atlas, cutoff=self.cutoff)
        self.transfer = transfer_texture(ctx, atlas) if atlas.transfer is not None else None
        fallback = ImpostorAtlas(**{**atlas.__dict__, "transfer": unshadowed_atlas_transfer(atlas)})
        self.unshadowed = transfer_texture(ctx, fallback)
        self.sun = sun_texture(ctx, atlas)  # level 0's sun visibility per texel (lod.sun)
        self.has_sun = atlas.sun_vis is not None
        self.frames = []
        for x in atlas.frames:  # padded to the shader's 64 views (grid ≤ 8)
            pad = np.zeros((64, 3), np.float32)
            pad[: len(x)] = x
            self.frames.append(pad.tobytes())
        self.material = _leaf_material(model)
        self.corners = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], np.float32).tobytes())

    def rebuild_mips(self, ctx: moderngl.Context, preserve_coverage: bool) -> None:
        """Atlas mips with or without Castaño's coverage preservation (for measuring it)."""
        for t in self.textures:
            t.release()
        self.textures = atlas_textures(ctx, self.atlas, preserve_coverage, self.cutoff)

    def transfer_for(self, prt: bool):
        return self.transfer if (prt and self.transfer is not None) else self.unshadowed

    def release(self) -> None:
        for t in self.textures:
            t.release()
        for t in (self.transfer, self.unshadowed, self.sun, self.corners):
            if t is not None:
                t.release()


class VolumeGPU:
    """A TransferVolume as three RGBA16F 3-D textures (order-3 SH, 4 coefficients each), linear,
    clamped to the edge (cell centres are texel centres: transfer/volume.py's layout)."""

    def __init__(self, ctx: moderngl.Context, volume):
        from lumifolia.render.environment import resize_order

        if volume.order != 3:  # the shader holds 9 coefficients: truncate or pad (orthonormal)
            c = resize_order(volume.coeffs[..., None], 3)[..., 0]
            volume = type(volume)(3, c.astype(np.float32), volume.box)
        self.box = np.asarray(volume.box, np.float32)
        self.cell = float(volume.cell_size())
        self.textures = []
        for arr in volume.texture_slices():
            nz, ny, nx, _ = arr.shape
            tex = ctx.texture3d((nx, ny, nz), 4, arr.tobytes(), dtype="f2")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = tex.repeat_z = False
            self.textures.append(tex)

    @staticmethod
    def dummy(ctx: moderngl.Context) -> list[moderngl.Texture3D]:
        """1³ textures for programs drawn without a volume (a sampler3D must not share the
        colour map's unit, or the draw fails)."""
        return [ctx.texture3d((1, 1, 1), 4, bytes(8), dtype="f2") for _ in UNIT_VOLUME]

    def release(self) -> None:
        for t in self.textures:
            t.release()
        self.textures = []


class SpeciesGPU:
    """One species: its level chain on the GPU, all instances' environments, streams."""

    def __init__(
        self,
        ctx: moderngl.Context,
        baked: BakedScene,
        bs: BakedSpecies,
        order: int,
        models: dict[tuple[int, int], ModelGPU],
        impostors: dict[int, ImpostorGPU],
    ):
        sp = next(s for s in baked.scene.species if s.name == bs.name)
        self.name = bs.name
        self.species = sp
        self.levels: list[ModelGPU] = []
        self.reprojected: list[int] = []  # levels whose transfer was taken from level 0
        for k, mesh in enumerate(bs.levels):
            tr = bs.transfers[k] if k < len(bs.transfers) else None
            if tr is None and k > 0 and bs.transfers[0] is not None and mesh is not bs.levels[0]:
                tr = nearest_vertex_transfer(bs.levels[0], bs.transfers[0], mesh)
                self.reprojected.append(k)
            elif tr is None and k > 0 and mesh is bs.levels[0]:
                tr = bs.transfers[0]
            # coarser levels evaluate their PRT at order ≤ 3 (9 coefficients, not 25, per
            # vertex): irradiance is nearly band-limited to order 3 (Ramamoorthi & Hanrahan
            # 2001) and the simplified crowns are small on screen
            k_order = order if k == 0 else min(order, COARSE_LEVEL_ORDER)
            key = (id(mesh), id(tr), k_order)
            if key not in models:
                models[key] = ModelGPU(ctx, mesh, truncate(tr, k_order), k_order)
            self.levels.append(models[key])
        self.impostor = None
        if bs.impostor is not None:
            if id(bs.impostor) not in impostors:
                impostors[id(bs.impostor)] = ImpostorGPU(ctx, bs.impostor, bs.levels[0])
            self.impostor = impostors[id(bs.impostor)]
        self.n_levels = len(self.levels) + (self.impostor is not None)
        # per mesh level (2, SUN_GRID²) sun-term gains against level 0 (lod.sun), or None
        self.sun_gain = getattr(bs, "sun_gain", None)
        vol = getattr(bs, "volume", None)
        self.volume = VolumeGPU(ctx, vol) if vol is not None else None
        m = np.asarray(sp.world_from_object, np.float32).reshape(-1, 4, 4)
        self.count = int(m.shape[0])
        self.columns = np.ascontiguousarray(m.transpose(0, 2, 1).reshape(-1, 16))
        env = baked.environment(bs.name) if baked.env_sh is not None else None
        texels = instance_env_texels(m, baked.scene.sky, order, env)
        self.env = FlatArray(ctx, texels)
        self.center, self.radius = bounding_sphere(bs.levels[0])
        self.streams: dict[tuple[str, int], Stream] = {}

    def stream(self, ctx: moderngl.Context, kind: str, level: int) -> Stream:
        key = (kind, level)
        if key not in self.streams:
            self.streams[key] = Stream(ctx)
        return self.streams[key]

    def instance_data(
        self, indices: np.ndarray, fade: np.ndarray, side: np.ndarray, level: int
    ) -> np.ndarray:
        out = np.empty((indices.size, FLOATS_PER_INSTANCE), np.float32)
        out[:, :16] = self.columns[indices]
        out[:, 16] = indices
        out[:, 17] = fade
        out[:, 18] = side
        out[:, 19] = level
        return out

    def release(self) -> None:
        self.env.release()
        if self.volume is not None:
            self.volume.release()
        for s in self.streams.values():
            s.release()


class SceneGPU:
    """Model uploads (one per distinct mesh + transfer), species, terrain, sky, bounds."""

    def __init__(self, ctx: moderngl.Context, baked: BakedScene):
        self.ctx = ctx
        self.baked = baked
        scene = baked.scene
        self.order = int(baked.settings.sh_order)
        self.models: dict[tuple[int, int], ModelGPU] = {}
        self.impostors: dict[int, ImpostorGPU] = {}
        self.species: list[SpeciesGPU] = []
        for sp in scene.species:
            if sp.count == 0:
                continue
            bs = baked.species.get(sp.name)
            if bs is None:
                raise LumifoliaError(f"the bake has no species {sp.name!r}: bake the scene again")
            self.species.append(SpeciesGPU(ctx, baked, bs, self.order, self.models, self.impostors))
        self.bounds = InstanceBounds.build(
            [s.species.world_from_object for s in self.species],
            [s.center for s in self.species],
            [s.radius for s in self.species],
            [s.n_levels for s in self.species],
        )
        self.terrain: TerrainGPU | None = None
        self.terrain_stream: Stream | None = None
        self.terrain_env: FlatArray | None = None
        if scene.terrain is not None:
            tt = baked.terrain_transfer
            t_order = self.order
            if tt is not None:
                t_order = int(round(np.sqrt(tt.shape[1])))
            self.terrain = TerrainGPU(ctx, scene.terrain, tt, t_order)
            ident = np.eye(4, dtype=np.float32)[None]
            self.terrain_env = FlatArray(ctx, instance_env_texels(ident, scene.sky, t_order))
            self.terrain_stream = Stream(ctx)
            rec = np.zeros(FLOATS_PER_INSTANCE, np.float32)
            rec[:16] = np.eye(4, dtype=np.float32).T.ravel()
            rec[19] = TERRAIN_LEVEL
            self.terrain_stream.write(rec[None])
        self.sky = SkyTexture(ctx, scene.sky.residual)
        self.no_volume = VolumeGPU.dummy(ctx)
        self.n_instances = int(self.bounds.centers.shape[0])

    def impostors_coverage_mips(self, preserve: bool) -> None:
        """Rebuild every impostor's mip chain with/without coverage preservation."""
        for imp in self.impostors.values():
            imp.rebuild_mips(self.ctx, preserve)

    def release(self) -> None:
        park(self.ctx)
        for s in self.species:
            s.release()
        for m in self.models.values():
            m.release()
        for imp in self.impostors.values():
            imp.release()
        if self.terrain is not None:
            self.terrain.release()
            self.terrain_env.release()
            self.terrain_stream.release()
        self.sky.release()
        for t in self.no_volume:
            t.release()


def part_vao(
    ctx: moderngl.Context, prog: moderngl.Program, vbo, ibo, stream: Stream, terrain: bool
) -> moderngl.VertexArray:
    """VAO with only the attributes the program uses (moderngl's 'x' padding for the rest),
    cached on the stream (dropped when it grows)."""
    key = (id(prog), id(vbo))
    vao = stream.vaos.get(key)
    if vao is not None:
        return vao
    extra = ["in_color", "in_weights"] if terrain else []
    names = ["in_position", "in_normal", "in_tangent", "in_uv"] + extra
    sizes = [3, 3, 4, 2] + ([3, 4] if terrain else [])
    fmt, used = [], []
    for name, size in zip(names, sizes, strict=True):
        if name in prog:
            fmt.append(f"{size}f")
            used.append(name)
        else:
            fmt.append(f"{4 * size}x")
    content = [(vbo, " ".join(fmt), *used), _instance_content(prog, stream)]
    vao = ctx.vertex_array(prog, content, index_buffer=ibo, index_element_size=4)
    stream.vaos[key] = vao
    return vao


def impostor_vao(
    ctx: moderngl.Context, prog: moderngl.Program, corners, stream: Stream
) -> moderngl.VertexArray:
    key = (id(prog), id(corners))
    vao = stream.vaos.get(key)
    if vao is None:
        vao = ctx.vertex_array(
            prog, [(corners, "2f", "in_corner"), _instance_content(prog, stream)]
        )
        stream.vaos[key] = vao
    return vao


def _instance_content(prog: moderngl.Program, stream: Stream) -> tuple:
    names = ("i_m0", "i_m1", "i_m2", "i_m3", "i_extra")
    fmt = " ".join("4f" if n in prog else "16x" for n in names) + "/i"
    return (stream.buffer, fmt, *[n for n in names if n in prog])
