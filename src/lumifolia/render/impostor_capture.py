"""Impostor capture: a plant rendered from grid² hemisphere views into an ImpostorAtlas.

The data type and the hemi-octahedral maths are :mod:`lumifolia.lod.impostor` (numpy);
this module is the GL part. Each view is an orthographic render of the bounding sphere's
square, supersampled 2× and box-filtered down. Given the plant's level-0 PRT transfer,
a second capture writes per texel the transfer of the surface seen, truncated to
TRANSFER_ORDER (9 coefficients; SH bands are ordered, so truncation is a plain prefix), at
a quarter of the atlas resolution (transfer varies smoothly over a crown; 16× less memory),
so the impostor is lit with the same occlusion and bounce as the mesh it stands for.

Atlases are cached on disk (npz keyed by the content hash of model, settings and transfer;
written atomically, a damaged entry is removed and baked again).
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
from scipy import ndimage

from lumifolia.cache import atomic_save_npz, default_cache_dir, load_npz_or_heal
from lumifolia.errors import LumifoliaError
from lumifolia.limits import check_limit
from lumifolia.lod.impostor import (
    TRANSFER_ORDER,
    ImpostorAtlas,
    bounding_sphere,
    frame_bases,
    impostor_hash,
    material_cutoff,
    power_of_two,
)
from lumifolia.plants.model import PlantModel
from lumifolia.render.camera import look_at, orthographic
from lumifolia.render.context import park, shared_context
from lumifolia.render.mipmaps import mipmapped_texture
from lumifolia.render.shaderlib import build_program, set_uniform
from lumifolia.transfer.types import Transfer

SUPERSAMPLE = 2
TRANSFER_DIVISOR = 4  # transfer texels per view = frame_px / 4
TRANSFER_VEC4 = 10  # per vertex: 2 sides × (9 shadowed + 9 interreflected + pad + coverage)


def _texture(ctx: moderngl.Context, img: np.ndarray, cutoff: float) -> moderngl.Texture:
    """The material's colour texture with coverage-preserving alpha mips (as the forward
    pass draws it): with plain box mips a crown's small cut-out leaves fall below the
    cutoff at the capture's texel size and vanish (the broadleaf's atlas lost half its
    leaves: impostor coverage 0.56 of level 0)."""
    img = power_of_two(np.asarray(img))
    tex = mipmapped_texture(ctx, img, 4, cutoff if cutoff > 0 else None)
    tex.repeat_x = tex.repeat_y = True
    return tex


# The interreflected transfer is (n², rgb) per vertex but the atlas keeps one value per
# coefficient (its layout is the renderer's). Kept: the luminance-weighted mean of the three, so
# the bounce's luminance is exact under a grey light and close under a real sky; the plain mean
# of rgb made a green crown's bounce a third too dark (green carries 0.72 of luminance and most
# of a leaf's bounce): the shrub's impostor sky term read 0.92 of level 0's.
INTER_WEIGHTS = np.array([0.2126, 0.7152, 0.0722], np.float32)


def transfer_vertex_data(transfer: Transfer, order: int = TRANSFER_ORDER) -> np.ndarray:
    """(V, 40) float32 per-vertex capture attributes: per side [9 shadowed, 9 interreflected
    (luminance-weighted mean of rgb, INTER_WEIGHTS), 0, 1], the last being the coverage the
    box filter averages."""
    n2 = order * order
    sh = np.asarray(transfer.shadowed, np.float32)[:, :, :n2]
    v = sh.shape[0]
    out = np.zeros((v, 2, 20), np.float32)
    out[:, :, :n2] = sh
    if transfer.interreflected is not None:
        inter = np.asarray(transfer.interreflected, np.float32)[:, :, :n2, :]
        out[:, :, n2 : 2 * n2] = inter @ INTER_WEIGHTS
    out[:, :, 19] = 1.0
    return out.reshape(v, 40)


def fill_empty(vals: np.ndarray, cover: np.ndarray, grid: int, tile: int) -> np.ndarray:
    """Straight values (divided by coverage); empty texels take their nearest covered
    neighbour's value within the same view tile, so bilinear taps at a silhouette never
    pull in zeros (the impostor's alpha comes from the albedo atlas, not from here)."""
    out = np.zeros_like(vals)
    for j in range(grid):
        for i in range(grid):
            sl = (slice(j * tile, (j + 1) * tile), slice(i * tile, (i + 1) * tile))
            c = cover[sl]
            v = vals[sl] / np.maximum(c, 1e-6)[..., None]
            empty = c < 1e-3
            if empty.all():
                continue
            if empty.any():
                _, (iy, ix) = ndimage.distance_transform_edt(empty, return_indices=True)
                v = v[iy, ix]
            out[sl] = v
    return out


class _Capture:
    """The GL state of one capture: the model's buffers and a program per variant."""

    def __init__(self, ctx: moderngl.Context, model: PlantModel, tdata: np.ndarray | None):
        self.ctx = ctx
        self.progs = {False: build_program(ctx, "impostor_capture.vert", "impostor_capture.frag")}
        if tdata is not None:
            self.progs[True] = build_program(
                ctx, "impostor_capture.vert", "impostor_capture.frag", {"TRANSFER": True}
            )
        self.parts = []
        offsets = model.vertex_offsets()
        for pi, p in enumerate(model.parts):
            if p.n_triangles == 0:
                continue
            uvs = p.uvs if p.uvs is not None and len(p.uvs) == p.n_vertices else None
            uvs = np.zeros((p.n_vertices, 2)) if uvs is None else uvs
            vbo = ctx.buffer(np.hstack([p.positions, p.normals, uvs]).astype("f4").tobytes())
            tbo = None
            if tdata is not None:
                o = int(offsets[pi])
                tbo = ctx.buffer(np.ascontiguousarray(tdata[o : o + p.n_vertices]).tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(p.faces, np.int32).tobytes())
            vaos = {}
            for variant, prog in self.progs.items():
                content = [(vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")]
                if variant:
                    names = [f"in_t{k}" for k in range(TRANSFER_VEC4)]
                    content.append((tbo, " ".join(["4f"] * TRANSFER_VEC4), *names))
                vaos[variant] = ctx.vertex_array(prog, content, ibo)
            m = p.material
            tex = (
                _texture(ctx, m.color_texture, material_cutoff(m))
                if m.color_texture is not None
                else None
            )
            self.parts.append((vaos, m, tex, (vbo, tbo, ibo)))

    def draw_views(
        self, fbo, variant: bool, grid: int, tile: int, center, radius, group: int = 0
    ) -> None:
        ctx, prog = self.ctx, self.progs[variant]
        fbo.use()
        fbo.clear(0, 0, 0, 0, 1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        set_uniform(prog, "u_center", tuple(map(float, center)))
        set_uniform(prog, "u_radius", float(radius))
        set_uniform(prog, "u_group", group)
        fdirs, _, _ = frame_bases(grid)
        for k, f in enumerate(fdirs):
            i, j = k % grid, k // grid
            eye = center + f * 2.0 * radius
            upref = (0.0, 0.0, -1.0) if abs(f[1]) > 0.999 else (0.0, 1.0, 0.0)
            clip = orthographic(
                -radius, radius, -radius, radius, 0.5 * radius, 3.5 * radius
            ) @ look_at(eye, center, upref)
            fbo.viewport = (i * tile, j * tile, tile, tile)
            prog["u_clip_from_object"].write(np.ascontiguousarray(clip.T, np.float32).tobytes())
            set_uniform(prog, "u_view_dir", tuple(map(float, f)))
            for vaos, m, tex, _ in self.parts:
                set_uniform(prog, "u_base_color", tuple(float(x) for x in m.base_color[:3]))
                set_uniform(prog, "u_transmit", tuple(float(x) for x in m.transmittance[:3]))
                set_uniform(prog, "u_alpha_cutoff", material_cutoff(m))
                set_uniform(prog, "u_has_color_tex", int(tex is not None))
                if tex is not None:
                    tex.use(0)
                    set_uniform(prog, "u_color_tex", 0)
                vaos[variant].render(moderngl.TRIANGLES)

    def release(self) -> None:
        for vaos, _, tex, bufs in self.parts:
            for v in vaos.values():
                v.release()
            for b in bufs:
                if b is not None:
                    b.release()
            if tex is not None:
                tex.release()
        for p in self.progs.values():
            p.release()


def _read_box(att: moderngl.Texture, size: int, ss: int, dtype) -> np.ndarray:
    comps = 4
    img = np.frombuffer(att.read(), dtype).reshape(size * ss, size * ss, comps).astype(np.float32)
    return img.reshape(size, ss, size, ss, comps).mean(axis=(1, 3))


def spread_coverage_ties(planes: list[np.ndarray], ss: int = SUPERSAMPLE) -> list[np.ndarray]:
    """Break the ties of the box-filtered coverage: ``planes`` (albedo, normal, transmit; (h, w,
    4) float in [0, 255], all premultiplied by the albedo's alpha) → the same with each partly
    covered texel's alpha moved by a zero-mean offset of at most half a coverage step (1/ss²),
    and the premultiplied values scaled with it (straight values unchanged).

    Why: with ss² sub-samples the coverage takes ss² + 1 values, so the renderer's alpha
    threshold (the one whose tested area equals the mean coverage, ``coverage_cutoff``) falls on
    a plateau of equal texels that all pass or all fail: the shrub's atlas passed 16.2 % of its
    texels for a covered area of 14.1 % (its impostor 13 % too large on screen). Spread evenly
    over the step, each plateau is cut where the area says. The offsets are a fixed hash of the
    texel (interleaved gradient noise, Jimenez 2014): the capture stays deterministic.
    """
    a = planes[0][..., 3]
    h, w = a.shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    noise = np.modf(52.9829189 * np.modf(0.06711056 * x + 0.00583715 * y)[0])[0]
    step = 255.0 / (ss * ss)
    partial = (a > 0.0) & (a < 255.0)
    room = np.minimum(np.minimum(a, 255.0 - a), 0.5 * step)
    a_new = np.where(partial, a + (noise - 0.5) * 2.0 * room, a)
    scale = np.where(partial, a_new / np.maximum(a, 1e-9), 1.0)[..., None]
    out = [np.clip(pl * scale, 0.0, 255.0) for pl in planes]
    out[0][..., 3] = a_new
    return out


def _capture_colour(cap: _Capture, grid, px, center, radius) -> list[np.ndarray]:
    ctx, ss = cap.ctx, SUPERSAMPLE
    size = grid * px
    atts = [ctx.texture((size * ss, size * ss), 4, dtype="f1") for _ in range(3)]
    depth = ctx.depth_renderbuffer((size * ss, size * ss))
    fbo = ctx.framebuffer(atts, depth)
    try:
        cap.draw_views(fbo, False, grid, px * ss, center, radius)
        planes = spread_coverage_ties([_read_box(a, size, ss, np.uint8) for a in atts], ss)
        return [np.round(pl).astype(np.uint8) for pl in planes]
    finally:
        park(ctx)
        fbo.release(), depth.release()
        for a in atts:
            a.release()


def _capture_transfer(cap: _Capture, grid, tp, center, radius, order) -> np.ndarray:
    ctx, ss = cap.ctx, SUPERSAMPLE
    size = grid * tp
    vec4s: list[np.ndarray] = []
    for group in range(-(-TRANSFER_VEC4 // 4)):
        atts = [ctx.texture((size * ss, size * ss), 4, dtype="f4") for _ in range(4)]
        depth = ctx.depth_renderbuffer((size * ss, size * ss))
        fbo = ctx.framebuffer(atts, depth)
        try:
            cap.draw_views(fbo, True, grid, tp * ss, center, radius, group)
            vec4s += [_read_box(a, size, ss, np.float32) for a in atts]
        finally:
            park(ctx)
            fbo.release(), depth.release()
            for a in atts:
                a.release()
    flat = np.concatenate(vec4s[:TRANSFER_VEC4], axis=-1).reshape(size, size, 2, 20)
    n2 = order * order
    cover = flat[..., 0, 19]  # premultiplied coverage of the seen side (both sides equal)
    vals = np.concatenate([flat[..., 0, : 2 * n2], flat[..., 1, : 2 * n2]], axis=-1)
    straight = fill_empty(vals, cover, grid, tp)
    return straight.reshape(size, size, 2, 2, n2).astype(np.float16)


def bake_impostor(
    model: PlantModel,
    transfer: Transfer | None = None,
    grid: int = 8,
    px: int = 128,
    *,
    ctx: moderngl.Context | None = None,
    progress: bool = False,
    cache_dir: Path | None = None,
) -> ImpostorAtlas:
    """Render ``model`` from grid² hemisphere directions into an ImpostorAtlas (cached).

    ``transfer``: the model's PRT (level 0); when given, the atlas carries it per texel
    (``ImpostorAtlas.transfer``, order TRANSFER_ORDER). ``progress``: a tqdm line on stderr.
    """
    if not 2 <= grid <= 8:
        raise LumifoliaError(f"impostor grid must be 2..8 (64 views at most), not {grid}")
    if px < 8 or px % TRANSFER_DIVISOR:
        raise LumifoliaError(f"impostor view size must be ≥ 8 px and a multiple of 4, not {px}")
    if transfer is not None and transfer.shadowed.shape[0] != model.n_vertices:
        raise LumifoliaError(
            f"impostor of {model.name!r}: transfer has {transfer.shadowed.shape[0]} vertices, "
            f"the model {model.n_vertices}"
        )
    if transfer is not None and transfer.order < TRANSFER_ORDER:
        raise LumifoliaError(f"impostor transfer needs SH order ≥ {TRANSFER_ORDER}")
    check_limit("texture_pixels", (grid * px) ** 2, f"impostor atlas of {model.name!r}")
    key = impostor_hash(model, grid, px, transfer)
    cache = (
        (Path(cache_dir) if cache_dir else default_cache_dir()) / "impostors" / f"{key[:24]}.npz"
    )
    d = load_npz_or_heal(cache, "impostor atlas")
    if d is not None and all(k in d for k in ("center", "radius", "albedo", "normal")):
        t = d.get("transfer")
        atlas = ImpostorAtlas(
            grid,
            px,
            d["center"],
            float(d["radius"]),
            d["albedo"],
            d["normal"],
            d["transmit"],
            key,
            t if transfer is not None else None,
        )
        return _with_sun_visibility(atlas, model, cache.parent) if transfer is not None else atlas
    ctx = ctx if ctx is not None else shared_context()
    center, radius = bounding_sphere(model)
    tdata = transfer_vertex_data(transfer) if transfer is not None else None
    steps = 1 + (transfer is not None)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"impostor {model.name}", unit="pass", leave=False)
    cap = _Capture(ctx, model, tdata)
    try:
        albedo, normal, transmit = _capture_colour(cap, grid, px, center, radius)
        if bar is not None:
            bar.update(1)
        ttex = None
        if tdata is not None:
            ttex = _capture_transfer(
                cap, grid, px // TRANSFER_DIVISOR, center, radius, TRANSFER_ORDER
            )
            if bar is not None:
                bar.update(1)
    finally:
        cap.release()
        if bar is not None:
            bar.close()
    arrays = dict(center=center, radius=np.array(radius), albedo=albedo, normal=normal)
    arrays["transmit"] = transmit
    if ttex is not None:
        arrays["transfer"] = ttex
    atomic_save_npz(cache, **arrays)
    atlas = ImpostorAtlas(grid, px, center, radius, albedo, normal, transmit, key, ttex)
    return _with_sun_visibility(atlas, model, cache.parent) if ttex is not None else atlas


def _with_sun_visibility(atlas: ImpostorAtlas, model: PlantModel, root: Path) -> ImpostorAtlas:
    """The atlas with level 0's self-shadowing of the sun per transfer texel over the sun grid
    (``lod.sun.texel_sun_visibility``: ray cast, no GL), cached beside the atlas under its own
    key so a change of the sun's bake does not re-capture the views."""
    from dataclasses import replace

    from lumifolia.lod import sun

    tp = atlas.frame_px // TRANSFER_DIVISOR
    path = root / f"{atlas.input_hash[:24]}_sun{sun.VERSION}_{sun.SUN_GRID}.npz"
    d = load_npz_or_heal(path, "impostor sun visibility")
    if d is not None and "sun_vis" in d:
        vis = np.asarray(d["sun_vis"])
    else:
        vis = sun.texel_sun_visibility(model, atlas.center, atlas.radius, atlas.grid, tp).astype(
            np.float16
        )
        atomic_save_npz(path, sun_vis=vis)
    return replace(atlas, sun_vis=vis)
