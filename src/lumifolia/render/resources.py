"""GPU resources: uploaded once per PlantModel / terrain / sky and reused every frame.

- ``ModelGPU``: per MeshPart an interleaved vertex buffer and an index buffer, the
  material's colour and normal textures (with mipmaps), and the model's transfer
  vectors in a float texture used as a flat array (indexed by gl_VertexID + part offset
  in the vertex shader, so SH order is not capped by vertex attribute slots).
- ``InstanceSet``: the per-instance transform buffer (instanced attributes) and the
  per-instance SH environment texture (indexed by gl_InstanceID).
- ``TerrainGPU``: the terrain mesh with per-vertex albedo and its transfer.
- ``SkyTexture``: the residual equirect map (row 0 = zenith = texture t = 0).
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia import sh
from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart, PlantModel
from lumifolia.render.mipmaps import mipmapped_texture
from lumifolia.scene.types import Terrain
from lumifolia.transfer.types import Transfer

FLAT_WIDTH = 4096  # width of float textures used as flat arrays
VERTEX_FORMAT = "3f 3f 4f 2f"
VERTEX_ATTRS = ("in_position", "in_normal", "in_tangent", "in_uv")
INSTANCE_FORMAT = "4f 4f 4f 4f/i"
INSTANCE_ATTRS = ("i_m0", "i_m1", "i_m2", "i_m3")


class FlatArray:
    """A flat array of vec4 records for shaders (a float texture read with texelFetch).

    Shader storage buffers (GL 4.3) were measured too: on llvmpipe they were 10–30 % slower
    for the per-vertex PRT than this texture path, so GL 3.3's texture is the only path.
    """

    def __init__(self, ctx: moderngl.Context, texels: np.ndarray):
        self.obj = flat_texture(ctx, texels)

    def use(self, unit: int) -> None:
        self.obj.use(unit)

    def release(self) -> None:
        self.obj.release()


def flat_texture(ctx: moderngl.Context, texels: np.ndarray, record: int = 1) -> moderngl.Texture:
    """RGBA32F texture holding ``texels`` (N, 4) row by row (see fetch_linear / flat_coord).

    The width is a multiple of ``record`` (≤ FLAT_WIDTH) so records of that many texels never
    straddle two rows.
    """
    t = np.asarray(texels, np.float32)
    if t.ndim == 3:  # (records, texels per record, 4)
        record = t.shape[1]
    t = np.ascontiguousarray(t).reshape(-1, 4)
    n = max(t.shape[0], 1)
    width = min(max(FLAT_WIDTH // record, 1) * record, -(-n // record) * record)
    height = -(-n // width)
    padded = np.zeros((width * height, 4), np.float32)
    padded[: t.shape[0]] = t
    if height > ctx.info["GL_MAX_TEXTURE_SIZE"]:
        raise RuntimeError(f"flat array of {n} texels exceeds the GL texture size limit")
    tex = ctx.texture((width, height), 4, padded.tobytes(), dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


def transfer_texels(shadowed: np.ndarray, interreflected: np.ndarray | None) -> np.ndarray:
    """Per vertex, side, coefficient: (interreflected rgb, shadowed) → (V, 2·n², 4) records."""
    v, sides, n2 = shadowed.shape
    out = np.zeros((v, sides, n2, 4), np.float32)
    out[..., 3] = shadowed
    if interreflected is not None:
        out[..., :3] = interreflected
    return out.reshape(v, sides * n2, 4)


def unshadowed_transfer(normals: np.ndarray, order: int) -> np.ndarray:
    """Fallback transfer (V, 2, n²): the clamped cosine about ±n (no occlusion, no bounce)."""
    n = np.asarray(normals, np.float64)
    front = sh.clamped_cosine_coeffs(n, order)
    back = sh.clamped_cosine_coeffs(-n, order)
    return np.stack([front, back], axis=1).astype(np.float32)


def image_texture(
    ctx: moderngl.Context, img: np.ndarray, components: int, alpha_cutoff: float | None = None
) -> moderngl.Texture:
    """Half-float texture with mipmaps from a linear float image (row 0 = v 0).

    ``alpha_cutoff``: the texture is alpha-tested, so its mip levels keep level 0's coverage
    (lumifolia.render.mipmaps; a plain box chain makes small cut-out leaves vanish).
    """
    tex = mipmapped_texture(
        ctx, np.asarray(img, np.float32)[..., :components], components, alpha_cutoff
    )
    # anisotropic filtering on GPUs; llvmpipe does it in software at ~1000× the cost of trilinear
    software = "llvmpipe" in ctx.info.get("GL_RENDERER", "") or "softpipe" in ctx.info.get(
        "GL_RENDERER", ""
    )
    tex.anisotropy = 1.0 if software else min(8.0, ctx.max_anisotropy)
    return tex


class PartGPU:
    """One MeshPart on the GPU."""

    def __init__(self, ctx: moderngl.Context, part: MeshPart, vertex_offset: int):
        self.material: Material = part.material
        self.vertex_offset = vertex_offset
        self.n_indices = int(part.faces.size)
        self.n_triangles = int(part.faces.shape[0])
        tangents = part.tangents
        if tangents is None or len(tangents) != part.n_vertices:
            tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (part.n_vertices, 1))
        uvs = (
            part.uvs
            if part.uvs is not None and len(part.uvs) == part.n_vertices
            else np.zeros((part.n_vertices, 2))
        )
        data = np.hstack([part.positions, part.normals, tangents, uvs]).astype(np.float32)
        self.vbo = ctx.buffer(data.tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(part.faces, np.int32).tobytes())
        m = part.material
        cut = float(m.alpha_cutoff) if m.alpha_mode in ("MASK", "BLEND") else None
        self.color_tex = (
            image_texture(ctx, _rgba(m.color_texture), 4, cut)
            if m.color_texture is not None
            else None
        )
        self.normal_tex = (
            image_texture(ctx, m.normal_texture, 3) if m.normal_texture is not None else None
        )
        self.alpha_test = m.alpha_mode in ("MASK", "BLEND") and self.color_tex is not None
        self.two_sided = bool(m.double_sided or m.kind == "leaf")

    def release(self) -> None:
        for o in (self.vbo, self.ibo, self.color_tex, self.normal_tex):
            if o is not None:
                o.release()


def _rgba(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img, np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] == 1:
        a = np.repeat(a, 3, axis=-1)
    if a.shape[-1] == 3:
        a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], axis=-1)
    return a


class ModelGPU:
    """A PlantModel's parts, textures and transfer on the GPU (uploaded once)."""

    def __init__(
        self, ctx: moderngl.Context, model: PlantModel, transfer: Transfer | None, order: int
    ):
        self.ctx = ctx
        self.model = model
        offsets = model.vertex_offsets()
        self.parts = [PartGPU(ctx, p, int(offsets[i])) for i, p in enumerate(model.parts)]
        self.has_transfer = transfer is not None
        normals = np.concatenate([p.normals for p in model.parts])
        self.order = transfer.order if transfer is not None else order
        if transfer is not None:
            if transfer.shadowed.shape[0] != model.n_vertices:
                from lumifolia.errors import LumifoliaError

                raise LumifoliaError(
                    f"transfer of {model.name!r} has {transfer.shadowed.shape[0]} vertices, "
                    f"the model {model.n_vertices}: recompute it"
                )
            self.transfer_tex = FlatArray(
                ctx, transfer_texels(transfer.shadowed, transfer.interreflected)
            )
        else:
            self.transfer_tex = FlatArray(
                ctx, transfer_texels(unshadowed_transfer(normals, self.order), None)
            )
        self._normals = normals
        self._fallback: FlatArray | None = None if transfer is not None else self.transfer_tex

    def fallback_transfer_tex(self) -> FlatArray:
        """Clamped-cosine transfer (unshadowed SH irradiance) for prt=False, built on first use."""
        if self._fallback is None:
            self._fallback = FlatArray(
                self.ctx, transfer_texels(unshadowed_transfer(self._normals, self.order), None)
            )
        return self._fallback

    @property
    def n_triangles(self) -> int:
        return sum(p.n_triangles for p in self.parts)

    def release(self) -> None:
        for p in self.parts:
            p.release()
        self.transfer_tex.release()
        if self._fallback is not None and self._fallback is not self.transfer_tex:
            self._fallback.release()


class InstanceSet:
    """Per-instance transforms (instanced vertex attributes) and SH environments (texture)."""

    def __init__(
        self, ctx: moderngl.Context, world_from_object: np.ndarray, env_texels: np.ndarray
    ):
        m = np.asarray(world_from_object, np.float32).reshape(-1, 4, 4)
        self.count = int(m.shape[0])
        # column vectors: attribute i_mj is column j of the matrix
        self.buffer = ctx.buffer(np.ascontiguousarray(m.transpose(0, 2, 1)).tobytes())
        self.env_tex = FlatArray(ctx, env_texels)

    def release(self) -> None:
        self.buffer.release()
        self.env_tex.release()


def ground_weights(terrain: Terrain) -> np.ndarray:
    """(V, 4) ground-class weights per terrain vertex (lumifolia.ground.blend): the
    land-cover raster's where the scene gave one (``terrain.ground_weights``), else slope."""
    from lumifolia.ground.skirt import terrain_weights

    return terrain_weights(terrain)


class TerrainGPU:
    """The terrain mesh: vertices with albedo, its transfer, one identity instance."""

    def __init__(
        self, ctx: moderngl.Context, terrain: Terrain, transfer: np.ndarray | None, order: int
    ):
        v = terrain.positions.shape[0]
        uvs = terrain.uvs if terrain.uvs is not None else np.zeros((v, 2), np.float32)
        tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (v, 1))
        data = np.hstack(
            [
                terrain.positions,
                terrain.normals,
                tangents,
                uvs,
                terrain.albedo,
                ground_weights(terrain),
            ]
        ).astype(np.float32)
        self.vbo = ctx.buffer(data.tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(terrain.faces, np.int32).tobytes())
        self.n_indices = int(terrain.faces.size)
        self.n_triangles = int(terrain.faces.shape[0])
        self.color_tex = (
            image_texture(ctx, _rgba(terrain.color_texture), 4)
            if terrain.color_texture is not None
            else None
        )
        self.order = order
        self.has_transfer = transfer is not None
        unocc = unshadowed_transfer(terrain.normals, order)
        if transfer is not None:
            t = np.zeros((v, 2, order * order), np.float32)
            t[:, 0] = np.asarray(transfer, np.float32)[:, : order * order]
            self.transfer_tex = FlatArray(ctx, transfer_texels(t, None))
        else:
            self.transfer_tex = FlatArray(ctx, transfer_texels(unocc, None))
        self.fallback_tex = (
            FlatArray(ctx, transfer_texels(unocc, None))
            if transfer is not None
            else self.transfer_tex
        )

    def release(self) -> None:
        for o in (self.vbo, self.ibo, self.color_tex, self.transfer_tex):
            if o is not None:
                o.release()
        if self.fallback_tex is not self.transfer_tex:
            self.fallback_tex.release()


class SkyTexture:
    """The residual sky map as an RGB32F texture with the lumifolia.sky.mapping layout."""

    def __init__(self, ctx: moderngl.Context, residual: np.ndarray):
        img = np.ascontiguousarray(np.asarray(residual, np.float32)[..., :3])
        h, w = img.shape[:2]
        self.tex = ctx.texture((w, h), 3, img.tobytes(), dtype="f4")
        self.tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.tex.repeat_x = True
        self.tex.repeat_y = False

    def release(self) -> None:
        self.tex.release()
