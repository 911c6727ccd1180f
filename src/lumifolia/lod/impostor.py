"""Octahedral impostors: a plant baked from N×N directions over the upper hemisphere.

Views lie on the vertices of a hemi-octahedral grid (Brucks 2018, after the N-view
impostors of Deussen et al. 2002): direction d (d.y ≥ 0) ↔ u = (x + z)/|d|₁,
v = (x − z)/|d|₁ in [−1, 1]², so view (i, j) looks from hemi_oct_decode(−1 + 2i/(N−1), …).
Each frame is an orthographic render of the bounding sphere's square into three
atlases: albedo (rgb, premultiplied by coverage; a = coverage), object-frame normal
facing that view (rgb) with depth along the view (a, [−1, 1] of the radius), and
transmittance. The impostor shader blends the 4 views nearest to the current one and
lights the result with the same sun + SH code as the meshes, so a far plant is lit
like the plant (and shadowed, and its shadow cast from the impostor in the sun's view).

Bakes are cached on disk (npz, content hash of the model and settings).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import moderngl
import numpy as np

from lumifolia.cache import Hasher, atomic_save_npz, default_cache_dir, load_npz
from lumifolia.lod import shaders
from lumifolia.lod.transforms import look_at, orthographic
from lumifolia.plants.model import PlantModel
from lumifolia.render.mipmaps import mip_chain

BAKE_VERSION = 1


def hemi_oct_decode(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Grid coordinates in [−1, 1]² → unit directions (…, 3) with y ≥ 0."""
    x = (np.asarray(u) + np.asarray(v)) / 2.0
    z = (np.asarray(u) - np.asarray(v)) / 2.0
    y = 1.0 - np.abs(x) - np.abs(z)
    d = np.stack([x, y, z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def hemi_oct_encode(d: np.ndarray) -> np.ndarray:
    """Directions (…, 3) → grid coordinates (…, 2) (below-horizon folded onto the horizon)."""
    d = np.asarray(d, np.float64).copy()
    d[..., 1] = np.maximum(d[..., 1], 0.0)
    d /= np.abs(d).sum(axis=-1, keepdims=True)
    return np.stack([d[..., 0] + d[..., 2], d[..., 0] - d[..., 2]], axis=-1)


def frame_bases(grid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per view k = j·N + i: direction, right and up (N², 3) each (as in impostor.vert)."""
    a = -1.0 + 2.0 * np.arange(grid) / (grid - 1)
    uu, vv = np.meshgrid(a, a, indexing="xy")  # [j, i]
    f = hemi_oct_decode(uu.ravel(), vv.ravel())
    upref = np.where(np.abs(f[:, 1:2]) > 0.999, [[0.0, 0.0, -1.0]], [[0.0, 1.0, 0.0]])
    r = np.cross(upref, f)
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    u = np.cross(f, r)
    return f, r, u


def bounding_sphere(model: PlantModel) -> tuple[np.ndarray, float]:
    """Centre of the bounding box and the radius enclosing every vertex (object frame)."""
    pts = np.concatenate([p.positions for p in model.parts]).astype(np.float64)
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return c, float(np.linalg.norm(pts - c, axis=1).max()) * 1.01 + 1e-6


@dataclass
class ImpostorAtlas:
    grid: int
    frame_px: int
    center: np.ndarray  # (3,) object frame
    radius: float
    albedo: np.ndarray  # (H, W, 4) uint8, row 0 = bottom (GL order)
    normal: np.ndarray
    transmit: np.ndarray
    input_hash: str = ""

    @property
    def frames(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return frame_bases(self.grid)

    def coverage(self) -> float:
        return float((self.albedo[..., 3] > 127).mean())


def _model_hash(model: PlantModel, grid: int, frame_px: int) -> str:
    h = Hasher().add_json({"v": BAKE_VERSION, "grid": grid, "px": frame_px})
    for p in model.parts:
        m = p.material
        h.add_array(p.positions).add_array(p.normals).add_array(p.uvs).add_array(p.faces)
        h.add_json(
            [
                m.name,
                m.kind,
                list(map(float, m.base_color)),
                m.alpha_mode,
                m.alpha_cutoff,
                list(map(float, m.transmittance)),
            ]
        )
        if m.color_texture is not None:
            h.add_array(m.color_texture)
    return h.hexdigest()


def _texture(ctx: moderngl.Context, img: np.ndarray) -> moderngl.Texture:
    img = np.ascontiguousarray(img, np.float32)
    comps = img.shape[2] if img.ndim == 3 else 1
    tex = ctx.texture((img.shape[1], img.shape[0]), comps, img.tobytes(), dtype="f4")
    tex.build_mipmaps()
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = True
    return tex


IMPOSTOR_ALPHA_CUTOFF = 0.35  # the impostor shader's alpha test on the blended albedo alpha
MIN_TILE_TEXELS = 8  # coarsest mip level: each view tile keeps at least this many texels


def atlas_mip_levels(
    atlas: ImpostorAtlas,
    cutoff: float = IMPOSTOR_ALPHA_CUTOFF,
    min_tile: int = MIN_TILE_TEXELS,
    preserve_coverage: bool = True,
) -> list[list[np.ndarray]]:
    """Mip levels of the three atlases, ``[albedo, normal, transmit]`` each a list of (h, w, 4)
    float32 arrays in [0, 1], level 0 first, all three with the same number of levels.

    Plain box-filtered mips average a sub-texel leaf's coverage with its empty surround, so
    a far crown loses the texels that pass the alpha test (it thins out, its shadow turns
    lacy). With ``preserve_coverage`` each view tile's alpha is rescaled per level by the
    renderer's coverage-preserving chain (:func:`lumifolia.render.mipmaps.mip_chain`,
    Castaño 2010) so the tile keeps level 0's alpha-tested coverage. The atlases hold
    values premultiplied by coverage (normal+depth and transmittance too), so every atlas
    gets the same per-texel factor a_castaño / a_box: the shader's divisions by alpha
    (normal, depth, albedo) return the same alpha-weighted averages as before, only the
    alpha test sees more coverage.

    Tiles never mix: each tile has its own chain, and the chain stops before a tile would
    drop below ``min_tile`` texels or become odd (box texels then straddle no tile border;
    bilinear taps at the coarsest level read at most half a texel across it).
    """
    g, px = atlas.grid, atlas.frame_px
    n_levels = 1
    while px % (2**n_levels) == 0 and px // (2**n_levels) >= min_tile:
        n_levels += 1
    alb = atlas.albedo.astype(np.float32) / 255.0
    stack = np.concatenate(
        [alb, atlas.normal.astype(np.float32) / 255.0, atlas.transmit.astype(np.float32) / 255.0],
        axis=-1,
    )  # (H, W, 12), all premultiplied by coverage
    tiles = {}
    for j in range(g):
        for i in range(g):
            sl = (slice(j * px, (j + 1) * px), slice(i * px, (i + 1) * px))
            plain = mip_chain(stack[sl])  # box chain of the premultiplied data
            alphas = [lvl[..., 3] for lvl in plain]
            if preserve_coverage:
                a = alb[sl][..., 3:]
                straight = np.where(a > 1e-6, alb[sl][..., :3] / np.maximum(a, 1e-6), 0.0)
                keep = mip_chain(np.concatenate([straight, a], axis=-1), cutoff, min_size=min_tile)
                alphas = [lvl[..., 3] for lvl in keep]
            tiles[i, j] = (plain, alphas)
    n_levels = min([n_levels] + [len(a) for _, a in tiles.values()])
    out: list[list[np.ndarray]] = [[], [], []]
    for k in range(n_levels):
        t = px >> k
        full = np.zeros((g * t, g * t, 12), np.float32)
        for (i, j), (plain, alphas) in tiles.items():
            box = plain[k]
            ratio = np.where(box[..., 3] > 1e-6, alphas[k] / np.maximum(box[..., 3], 1e-6), 0.0)
            full[j * t : (j + 1) * t, i * t : (i + 1) * t] = np.clip(box * ratio[..., None], 0, 1)
        for m in range(3):
            out[m].append(full[..., 4 * m : 4 * m + 4])
    return out


def atlas_textures(
    ctx: moderngl.Context, atlas: ImpostorAtlas, preserve_coverage: bool = True
) -> list[moderngl.Texture]:
    """Albedo, normal+depth and transmittance textures (RGBA8, trilinear, clamped) with the
    levels of :func:`atlas_mip_levels`."""
    texs = []
    for levels in atlas_mip_levels(atlas, preserve_coverage=preserve_coverage):
        q = [np.ascontiguousarray(np.round(lv * 255.0).astype(np.uint8)) for lv in levels]
        t = ctx.texture((q[0].shape[1], q[0].shape[0]), 4, q[0].tobytes())
        t.build_mipmaps(0, len(q) - 1)  # allocates the levels, sets MAX_LEVEL; overwritten
        for k, lv in enumerate(q[1:], start=1):
            t.write(lv.tobytes(), level=k)
        t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        t.repeat_x = t.repeat_y = False
        texs.append(t)
    return texs


def material_cutoff(material) -> float:
    """Alpha threshold the shaders use (−1 = no test)."""
    if material.color_texture is None or material.color_texture.shape[-1] < 4:
        return -1.0
    if material.alpha_mode == "OPAQUE" and material.kind != "leaf":
        return -1.0
    return float(material.alpha_cutoff)


_PARKING: dict[int, moderngl.Framebuffer] = {}


def _parking_fbo(ctx: moderngl.Context) -> moderngl.Framebuffer:
    """A 1×1 framebuffer to leave bound on a context without a default one (standalone EGL):
    moderngl re-binds the current framebuffer after creating others, and re-binding the
    released bake framebuffer would be GL_INVALID_OPERATION."""
    fbo = _PARKING.get(id(ctx))
    if fbo is None or fbo.ctx is not ctx:
        fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((1, 1))])
        _PARKING[id(ctx)] = fbo
    return fbo


def bake_impostor(
    ctx: moderngl.Context,
    model: PlantModel,
    grid: int = 8,
    frame_px: int = 128,
    cache_dir: Path | None = None,
) -> ImpostorAtlas:
    """Render ``model`` from grid² hemisphere directions into atlases (cached by content hash)."""
    if not 2 <= grid <= 8:
        raise ValueError("impostor grid must be 2..8 (64 frames max in the shader)")
    key = _model_hash(model, grid, frame_px)
    cache = (
        (Path(cache_dir) if cache_dir else default_cache_dir()) / "impostors" / f"{key[:24]}.npz"
    )
    center, radius = bounding_sphere(model)
    if cache.exists():
        try:
            d = load_npz(cache)
            return ImpostorAtlas(
                grid,
                frame_px,
                d["center"],
                float(d["radius"]),
                d["albedo"],
                d["normal"],
                d["transmit"],
                key,
            )
        except (OSError, KeyError, ValueError):
            pass  # unreadable cache: bake again
    size = grid * frame_px
    ss = 2  # supersample the bake, then box-filter down (cleaner silhouettes)
    atts = [ctx.texture((size * ss, size * ss), 4, dtype="f1") for _ in range(3)]
    depth = ctx.depth_renderbuffer((size * ss, size * ss))
    fbo = ctx.framebuffer(atts, depth)
    prog = shaders.program(ctx, "bake.vert", "bake.frag")
    previous = ctx.fbo  # restored below: a released framebuffer must not stay bound
    fbo.use()
    fbo.clear(0, 0, 0, 0, 1.0)
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.disable(moderngl.CULL_FACE)
    parts = []
    for p in model.parts:
        vbo = ctx.buffer(np.hstack([p.positions, p.normals, p.uvs]).astype("f4").tobytes())
        ibo = ctx.buffer(p.faces.astype("i4").tobytes())
        vao = ctx.vertex_array(prog, [(vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")], ibo)
        m = p.material
        tex = _texture(ctx, m.color_texture) if m.color_texture is not None else None
        parts.append((vao, m, tex, vbo, ibo))
    fdirs, _, _ = frame_bases(grid)
    prog["u_center"].value = tuple(center)
    prog["u_radius"].value = radius
    for k, f in enumerate(fdirs):
        i, j = k % grid, k // grid
        eye = center + f * 2.0 * radius
        upref = (0.0, 0.0, -1.0) if abs(f[1]) > 0.999 else (0.0, 1.0, 0.0)
        clip = orthographic(-radius, radius, -radius, radius, 0.5 * radius, 3.5 * radius) @ look_at(
            eye, center, upref
        )
        fbo.viewport = (i * frame_px * ss, j * frame_px * ss, frame_px * ss, frame_px * ss)
        prog["u_clip_from_object"].write(np.ascontiguousarray(clip.T, np.float32).tobytes())
        prog["u_view_dir"].value = tuple(f)
        for vao, m, tex, _, _ in parts:
            prog["u_base_color"].value = tuple(float(x) for x in m.base_color[:3])
            prog["u_transmit"].value = tuple(float(x) for x in m.transmittance[:3])
            prog["u_alpha_cutoff"].value = material_cutoff(m)
            prog["u_has_color_tex"].value = int(tex is not None)
            if tex is not None:
                tex.use(0)
                prog["u_color_tex"].value = 0
            vao.render(moderngl.TRIANGLES)
    out = []
    for a in atts:
        img = np.frombuffer(a.read(), np.uint8).reshape(size * ss, size * ss, 4).astype(np.float32)
        img = img.reshape(size, ss, size, ss, 4).mean(axis=(1, 3))
        out.append(np.round(img).astype(np.uint8))
    for vao, _, tex, vbo, ibo in parts:
        vao.release(), vbo.release(), ibo.release()
        if tex is not None:
            tex.release()
    for a in atts:
        a.release()
    (previous or _parking_fbo(ctx)).use()
    depth.release(), fbo.release(), prog.release()
    atlas = ImpostorAtlas(grid, frame_px, center, radius, out[0], out[1], out[2], key)
    atomic_save_npz(
        cache, center=center, radius=np.array(radius), albedo=out[0], normal=out[1], transmit=out[2]
    )
    return atlas
