"""An ImpostorAtlas on the GPU: coverage-preserving mip levels and the textures."""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.lod.impostor import IMPOSTOR_ALPHA_CUTOFF, MIN_TILE_TEXELS, ImpostorAtlas
from lumifolia.render.mipmaps import mip_chain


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
    gets the same per-texel factor a_castaño / a_box: the shader's divisions by the albedo's
    alpha (normal, depth, albedo, transmittance) return the same alpha-weighted averages as
    before, only the alpha test sees more coverage. The transmittance atlas's alpha alone
    keeps the box chain's coverage: the pixel's covered fraction, for alpha to coverage.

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
            kept = box * ratio[..., None]
            # the transmittance's alpha keeps the plain box coverage (the texel's true covered
            # fraction): the alpha to coverage of the colour pass reads it, the alpha test the
            # albedo's (the shader divides the transmittance by the albedo's alpha)
            kept[..., 11] = box[..., 11]
            full[j * t : (j + 1) * t, i * t : (i + 1) * t] = np.clip(kept, 0, 1)
        for m in range(3):
            out[m].append(full[..., 4 * m : 4 * m + 4])
    return out


def atlas_textures(
    ctx: moderngl.Context,
    atlas: ImpostorAtlas,
    preserve_coverage: bool = True,
    cutoff: float = IMPOSTOR_ALPHA_CUTOFF,
) -> list[moderngl.Texture]:
    """Albedo, normal+depth and transmittance textures (RGBA8, trilinear, clamped) with the
    levels of :func:`atlas_mip_levels` (coverage kept for the shader's alpha ``cutoff``)."""
    texs = []
    for levels in atlas_mip_levels(atlas, cutoff, preserve_coverage=preserve_coverage):
        q = [np.ascontiguousarray(np.round(lv * 255.0).astype(np.uint8)) for lv in levels]
        t = ctx.texture((q[0].shape[1], q[0].shape[0]), 4, q[0].tobytes())
        t.build_mipmaps(0, len(q) - 1)  # allocates the levels, sets MAX_LEVEL; overwritten
        for k, lv in enumerate(q[1:], start=1):
            t.write(lv.tobytes(), level=k)
        t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        t.repeat_x = t.repeat_y = False
        texs.append(t)
    return texs


def transfer_texture(ctx: moderngl.Context, atlas: ImpostorAtlas) -> moderngl.TextureArray:
    """The per-texel transfer as one RGBA16F array texture (one sampler for 36 values),
    bilinear, no mips (smooth, low resolution): layer q holds coefficients 4q..4q+3 of the
    flattened [side, kind, k] vector."""
    t = atlas.transfer
    h, w = t.shape[:2]
    flat = np.asarray(t, np.float16).reshape(h, w, -1)
    n = -(-flat.shape[-1] // 4)
    layers = np.zeros((n, h, w, 4), np.float16)
    for q in range(n):
        chunk = flat[..., 4 * q : 4 * q + 4]
        layers[q, ..., : chunk.shape[-1]] = chunk
    tex = ctx.texture_array((w, h, n), 4, np.ascontiguousarray(layers).tobytes(), dtype="f2")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex


def sun_texture(ctx: moderngl.Context, atlas: ImpostorAtlas) -> moderngl.TextureArray:
    """The per-texel sun visibility (``ImpostorAtlas.sun_vis``) as an R16F array texture, a layer
    per sun direction, bilinear, no mips (it is at the transfer's resolution); a 1×1 layer of
    ones stands in when the atlas has none (the sampler still needs a texture)."""
    v = atlas.sun_vis
    if v is None:
        v = np.ones((1, 1, 1), np.float16)
    n, h, w = v.shape
    tex = ctx.texture_array((w, h, n), 1, np.ascontiguousarray(v, np.float16).tobytes(), dtype="f2")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex
